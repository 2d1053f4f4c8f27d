"""Glass: equal-mass particles at uniform SPH density without a lattice's preferred directions
(what GADGET's glass files and SWIFT's glassPlane/glassCube provide).

Random positions in a periodic box are moved down the pressure force of an SPH gas of uniform
entropy (density-entropy SPH) until the density is uniform,

    x_i <- x_i + eta a_i dx^2 / c^2,   a_i = -sum_j m (P_i/(F_i rho_i^2) grad W(H_i)
                                                      + P_j/(F_j rho_j^2) grad W(H_j)),

with dx the mean spacing and c^2 = gamma P / rho: a damped relaxation without velocities
(each move is eta dx^2 |grad ln rho|, a fraction of a spacing).  It stops when the rms of
rho / <rho> - 1 has stopped falling.
"""
from __future__ import annotations

import functools

import numpy as np

from galsph import tree as treemod
from galsph.hydro import Hydro, HydroParams
from galsph.particles import Particles

from .lattice import support_radius


# kernel and N_ngb of the relaxation: Wendland kernels have no pairing instability (Dehnen &
# Aly 2012); with the cubic spline and 20 neighbours a 2D relaxation ends in close pairs
# (nearest neighbours at 0.6 spacings on average) at the same density scatter.
RELAX = {2: ("wendland_c4", 30.0), 3: ("wendland_c2", 48.0)}


def relax(pos, box, dim, kernel=None, n_ngb=None, eta=0.5, max_iter=600, tol=2e-3,
          patience=20):
    """Relax `pos` (n, 3) in the periodic box [0, box) to a glass; returns (positions, rms of
    rho/<rho> - 1 before each move).  Stops at rms < tol, after max_iter moves, or when the rms
    has not fallen for `patience` moves (eta = 1 overshoots; 0.5 converges).  Kernel and N_ngb
    default to RELAX."""
    box = np.asarray(box, dtype=np.float64)
    period = np.where(np.arange(3) < dim, box, 0.0)
    n = len(pos)
    volume = float(np.prod(box[:dim]))
    dx = (volume / n) ** (1.0 / dim)
    kernel, n_ngb = kernel or RELAX[dim][0], n_ngb or RELAX[dim][1]
    hp = HydroParams(scheme="density-entropy", kernel=kernel, dim=dim, n_ngb=n_ngb, gamma=2.0,
                     viscosity="constant", alpha=0.0)
    hydro = Hydro(hp, period)
    parts = Particles.gas(pos, np.zeros((n, 3)), np.full(n, 1.0 / n),
                          h=np.full(n, support_radius(n / volume, n_ngb, dim)))
    parts.A[:] = 1.0
    everyone = np.ones(n, np.bool_)
    history, best, best_pos = [], np.inf, parts.pos.copy()
    for _ in range(max_iter):
        for k in range(dim):
            np.mod(parts.pos[:, k], box[k], out=parts.pos[:, k])
        parts.reorder(treemod.sort_order(parts.pos, period))
        tree = treemod.build(parts.pos, parts.h, period)
        hydro.density(parts, tree, everyone)
        scatter = float(np.std(parts.rho) / np.mean(parts.rho))
        history.append(scatter)
        if scatter < best:
            best, best_pos = scatter, parts.pos.copy()
        if scatter < tol or len(history) - 1 - int(np.argmin(history)) >= patience:
            break
        parts.acc[:] = 0.0
        hydro.force(parts, tree, everyone)
        c2 = parts.c ** 2
        parts.pos[:, :dim] += eta * dx * dx * parts.acc[:, :dim] / c2[:, None]
    out = best_pos
    for k in range(dim):
        np.mod(out[:, k], box[k], out=out[:, k])
    return out, np.array(history)


@functools.lru_cache(maxsize=4)
def tile(dim, seed=0):
    """A periodic glass tile in the unit box, 32^2 particles in 2D and 16^3 in 3D, relaxed from
    random positions drawn with `seed` (RELAX).  Tiles are kept small: the longest density
    waves of a relaxation decay as (spacing/box)^2."""
    if dim not in RELAX:
        raise ValueError(f'lattice = "glass" needs [simulation] dimensions = 2 or 3, not {dim}')
    side = {2: 32, 3: 16}[dim]
    n = side ** dim
    pos = np.zeros((n, 3))
    pos[:, :dim] = np.random.default_rng(seed).random((n, dim))
    out, _ = relax(pos, np.ones(3), dim)
    out.setflags(write=False)
    return out


def tiled(lo, hi, spacing, dim):
    """Glass filling [lo, hi) at mean spacing about `spacing`: the unit tile scaled to
    side * spacing, repeated and cut.  Returns (points, volume per point)."""
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    t = tile(dim)
    side = round(len(t) ** (1.0 / dim))
    size = side * spacing
    reps = [int(np.ceil((hi[k] - lo[k]) / size)) if k < dim else 1 for k in range(3)]
    shifts = np.stack(np.meshgrid(*[np.arange(r) for r in reps], indexing="ij"),
                      axis=-1).reshape(-1, 3)
    pts = (t[None, :, :] + shifts[:, None, :]).reshape(-1, 3) * size
    pts[:, :dim] += lo[:dim]
    inside = np.all((pts[:, :dim] >= lo[:dim]) & (pts[:, :dim] < hi[:dim]), axis=1)
    pts = pts[inside]
    return pts, float(np.prod(hi[:dim] - lo[:dim])) / len(pts)
