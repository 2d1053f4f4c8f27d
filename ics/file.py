"""Initial conditions from an HDF5 file: a galsph snapshot or a GADGET/GIZMO IC file of another
tool (`[ics] problem = "file"`, and `galsph run RUNDIR --from-snapshot FILE`).

The thermal state is the entropy A when the file is a galsph snapshot of the configured scheme
(bit-compatible), else the internal energy u (converted to A by the run, iterating for
pressure-entropy); `thermal` forces one.  Comoving runs read GADGET's conventions
(galaxy_physics.md §A.7): comoving positions, velocities sqrt(a) dx/dt (returned as peculiar
velocities, as every IC generator gives them), physical InternalEnergy and Entropy.  Missing smoothing lengths are estimated from the
distance to the N_ngb-th nearest neighbour (the support radius of a uniform kernel count).
The datasets of the run's module fields (a galsph snapshot's, e.g. a star's age) are read back.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from galsph.config import REQUIRED, Key, toml_repr
from galsph.io.snapshot import read_snapshot

FILE_SCHEMA = {
    "problem": Key("str", "file"),
    "path": Key("str", REQUIRED, help="HDF5 file, relative to the run directory"),
    "thermal": Key("str", "auto", choices=("auto", "entropy", "internal_energy"),
                   help="auto: Entropy for a galsph file of the same scheme, else InternalEnergy"),
}


class ICFileError(ValueError):
    """Bad IC file: the message names the file (reported as is, exit code 2)."""


def _estimate_h(pos, dim, n_ngb, period):
    """Support radius enclosing n_ngb neighbours (the particle itself included)."""
    x = pos[:, :dim]
    box = None
    if np.all(period[:dim] > 0):
        x = np.mod(x, period[:dim])
        box = period[:dim]
    k = int(min(max(round(n_ngb), 2), len(x)))
    d, _ = cKDTree(x, boxsize=box).query(x, k=k)
    return 1.0001 * d[:, -1]


def make_file(params, ctx):
    path = Path(params["path"])
    if not path.is_absolute():
        path = Path(ctx.get("rundir", ".")) / path
    try:
        what = None if path.is_file() else "is a directory" if path.is_dir() else "no such file"
    except OSError as exc:                      # a name too long, no permission
        what = f"cannot be read ({exc.strerror})"
    if what is not None:                        # reported as [ics] of the config file
        raise ValueError(f"path = {toml_repr(params['path'])}: {what} ({path}); must be an "
                         "HDF5 IC file, relative to the run directory or absolute")
    try:
        parts, hdr = read_snapshot(path, ctx.get("module_fields", ()))
    except OSError as exc:
        raise ICFileError(f"{path}: not a readable HDF5 file ({exc.__class__.__name__})") from None
    except ValueError as exc:
        raise ICFileError(str(exc)) from None
    dim, box = ctx["dim"], np.asarray(ctx["box"])
    file_box = np.asarray(hdr["BoxSizeXYZ"], dtype=np.float64)
    if ctx.get("periodic") and np.any(file_box > 0):
        used = file_box[:dim] if np.any(file_box[dim:] == 0) else np.full(dim, file_box.max())
        if not np.allclose(used, box[:dim], rtol=1e-9, atol=0):
            raise ICFileError(f"{path}: box {used.tolist()} differs from [simulation] box_size "
                              f"= {box[:dim].tolist()}")
    if ctx.get("comoving"):     # GADGET's sqrt(a) dx/dt -> the peculiar velocity sqrt(a) u
        file_a = float(hdr.get("Time", 0.0))
        if int(hdr.get("ComovingIntegrationOn", 1)) == 1 and file_a > 0 and \
                not np.isclose(file_a, ctx["a_begin"], rtol=1e-9, atol=0):
            raise ICFileError(f"{path}: Time = {file_a:.9g} (a scale factor) differs from the "
                              f"run's start a = {ctx['a_begin']:.9g} ([cosmology] a_begin/z_begin)")
        if hdr.get("VelocityConvention", "sqrt(a) dx/dt") == "sqrt(a) dx/dt":
            parts.vel *= np.sqrt(ctx["a_begin"])
    elif int(hdr.get("ComovingIntegrationOn", 0)) == 1:
        raise ICFileError(f"{path}: a comoving snapshot (ComovingIntegrationOn = 1); the run "
                          "needs [cosmology] on = true")
    gas = parts.ptype == 0
    have = set(hdr["present"].get(0, []))
    if gas.any():
        if "Density" in have and np.any(parts.rho[gas] <= 0):
            bad = gas & (parts.rho <= 0)
            raise ICFileError(f"{path}: non-positive Density for {int(bad.sum())} particle(s) "
                              f"(ids {parts.ids[bad][:5].tolist()})")
        same_scheme = hdr.get("Code") == "galsph" and hdr.get("SPHScheme") == ctx.get("scheme")
        choice = params["thermal"]
        if choice == "auto":
            choice = ("entropy" if "Entropy" in have and (same_scheme or "u" not in parts.extra)
                      else "internal_energy")
        if choice == "entropy" and "Entropy" not in have:
            raise ICFileError(f"{path}: missing dataset PartType0/Entropy ([ics] thermal = "
                              '"entropy")')
        if choice == "internal_energy" and "u" not in parts.extra:
            raise ICFileError(f"{path}: missing dataset PartType0/InternalEnergy (gas needs "
                              "InternalEnergy or Entropy)")
        thermal = ("A", parts.A.copy()) if choice == "entropy" else ("u", parts.extra["u"])
        parts.extra.pop("u", None)
        finite = np.all(np.isfinite(parts.pos[gas]))       # else check_particles reports it
        if finite and ("SmoothingLength" not in have or not np.all(parts.h[gas] > 0)):
            parts.h[gas] = _estimate_h(parts.pos[gas], dim, ctx["n_ngb"], np.asarray(
                ctx.get("period", np.zeros(3))))
    else:
        thermal = ("A", np.zeros(parts.n))
        parts.extra.pop("u", None)
    parts.extra[thermal[0]] = np.where(gas, thermal[1], 0.0)
    parts.h[~gas] = 0.0
    keep = ("pos", "vel", "mass", "ids", "ptype", "h")
    for name, arr in parts.arrays().items():     # evolved state is recomputed by the run
        if name not in keep:
            arr[...] = 0
    return parts
