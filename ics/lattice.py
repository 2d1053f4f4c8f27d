"""Particle arrangements: cubic and body-centred-cubic lattices filling a box region."""
from __future__ import annotations

import os

import numpy as np

from galsph import kernels

LATTICES = ("cubic", "bcc", "glass")
BYTES_PER_PARTICLE = 250    # the particle store alone (26 per-particle fields)


def _max_particles() -> int:
    """As many particles as the store of this machine's physical memory holds (10^8 if the
    memory size is unknown)."""
    try:
        memory = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):
        return 10 ** 8
    return max(10 ** 6, int(memory) // BYTES_PER_PARTICLE)


MAX_PARTICLES = _max_particles()


class TooManyParticles(ValueError):
    """The parameters ask for more than MAX_PARTICLES particles (str: the count)."""


def check_count(n):
    """Raise TooManyParticles unless the (float) particle count n is at most MAX_PARTICLES."""
    if not n <= MAX_PARTICLES:                  # also nan, inf
        raise TooManyParticles(f"{n:.3g}")


def lattice(lo, hi, counts, kind="cubic"):
    """Points of a lattice with `counts[k]` cells along axis k in the region [lo, hi).

    cubic: one point per cell at the cell centre; bcc: two points per cell, at 1/4 and 3/4 of
    the cell diagonal, so both sub-lattices are symmetric about the region's centre.
    Axes with counts[k] == 0 are unused (coordinate 0).
    """
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    counts = [int(c) for c in counts]
    offsets = [0.5] if kind == "cubic" else [0.25, 0.75]
    axes = []
    for k in range(3):
        if counts[k] == 0:
            axes.append(None)
            continue
        axes.append((lo[k], (hi[k] - lo[k]) / counts[k], counts[k]))
    pts = []
    for off in offsets:
        grids = [np.zeros(1) if a is None else a[0] + (np.arange(a[2]) + off) * a[1] for a in axes]
        X, Y, Z = np.meshgrid(*grids, indexing="ij")
        pts.append(np.column_stack([X.ravel(), Y.ravel(), Z.ravel()]))
    return np.concatenate(pts)


def points_per_cell(kind: str) -> int:
    return 1 if kind == "cubic" else 2


def block(lo, hi, spacing, dim, kind):
    """Lattice filling [lo, hi) with cells of about `spacing` (counts rounded per axis), or a
    glass at that mean spacing (kind "glass", ics/glass.py).  Returns (points, volume each)."""
    check_count(np.prod([max(1.0, (hi[k] - lo[k]) / spacing) for k in range(dim)])
                * (1 if kind == "glass" else points_per_cell(kind)))
    if kind == "glass":
        from .glass import tiled
        return tiled(lo, hi, spacing, dim)
    counts = [0, 0, 0]
    for k in range(dim):
        counts[k] = max(1, int(round((hi[k] - lo[k]) / spacing)))
    pts = lattice(lo, hi, counts, kind)
    cell = np.prod([(hi[k] - lo[k]) / counts[k] for k in range(dim)])
    return pts, cell / points_per_cell(kind)


def support_radius(number_density, n_ngb, dim):
    """H with kappa_d H^d n = N_ngb."""
    return (n_ngb / (kernels.kappa(dim) * number_density)) ** (1.0 / dim)
