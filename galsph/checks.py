"""Validation of initial particle data, from an IC generator or an IC/snapshot file.

Each check raises ValueError with one line naming the quantity, how many particles fail and the
first ids, so the run layer can report it (exit code 2) before anything is written.
"""
from __future__ import annotations

import numpy as np

from .particles import N_TYPES


def _fail(what, bad, ids):
    raise ValueError(f"{what} for {int(np.count_nonzero(bad))} particle(s) "
                     f"(ids {ids[bad][:5].tolist()})")


def check_particles(parts, thermal: dict, *, dim: int, box, periodic: bool) -> None:
    """Finite positions, velocities, masses, support radii and thermal state; mass > 0; u or
    A > 0 for gas; unique ids; known types; periodic positions inside [0, L]; unused
    coordinates of 1D/2D runs zero."""
    n = parts.n
    if n == 0:
        raise ValueError("no particles")
    ids = parts.ids
    if np.any((parts.ptype < 0) | (parts.ptype >= N_TYPES)):
        _fail(f"unknown particle type (allowed 0-{N_TYPES - 1})",
              (parts.ptype < 0) | (parts.ptype >= N_TYPES), ids)
    for name, label in (("pos", "Coordinates"), ("vel", "Velocities"), ("mass", "Masses"),
                        ("h", "SmoothingLength")):
        a = getattr(parts, name)
        ok = np.isfinite(a) if a.ndim == 1 else np.all(np.isfinite(a), axis=1)
        if not np.all(ok):
            _fail(f"non-finite {label}", ~ok, ids)
    if np.any(parts.mass <= 0):
        _fail(f"non-positive mass (min {parts.mass.min():.3g})", parts.mass <= 0, ids)
    gas = parts.ptype == 0
    (key, values), = thermal.items()
    label = {"u": "internal energy", "A": "entropy"}[key]
    v = np.asarray(values)[gas]
    if not np.all(np.isfinite(v)):
        _fail(f"non-finite {label}", ~np.isfinite(v), ids[gas])
    if np.any(v <= 0):
        _fail(f"non-positive {label} (min {v.min():.3g})", v <= 0, ids[gas])
    if np.any(parts.h[gas] < 0):
        _fail("negative SmoothingLength", parts.h[gas] < 0, ids[gas])
    uniq, counts = np.unique(ids, return_counts=True)
    if uniq.size != n:
        dup = uniq[counts > 1]
        raise ValueError(f"duplicate particle ids: {dup.size} id(s) used more than once "
                         f"(e.g. {dup[:5].tolist()})")
    box = np.asarray(box, dtype=np.float64)
    for k in range(3):
        x = parts.pos[:, k]
        axis = "xyz"[k]
        if k >= dim:
            if np.any(x != 0):
                _fail(f"non-zero {axis} coordinate in a {dim}D run", x != 0, ids)
        elif periodic and np.any((x < 0) | (x > box[k])):
            out = (x < 0) | (x > box[k])
            _fail(f"{axis} outside the periodic box [0, {box[k]:g}]", out, ids)
