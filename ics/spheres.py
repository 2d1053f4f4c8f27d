"""Spherical equilibrium models: Plummer (1911) and Hernquist (1990) spheres.

Radii are drawn by inverting the cumulative mass M(<r)/M: Plummer r = a / sqrt(X^(-2/3) - 1),
Hernquist r = a sqrt(X) / (1 - sqrt(X)) (truncated at r_max); directions are isotropic.
Evrard (1988): a cold gas sphere rho = M/(2 pi R^2 r) at rest, made by stretching a cubic
lattice in a sphere radially, r = R (r_l/R)^(3/2), so that M(<r) = M r^2/R^2 without Poisson noise.
Plummer velocities follow its isotropic distribution function f(E) ~ (-E)^(7/2) (Aarseth,
Henon & Wielen 1974): speed q v_esc with q drawn from g(q) = q^2 (1 - q^2)^(7/2) by rejection.
Units: G = 1 unless given.
"""
from __future__ import annotations

import numpy as np

from galsph import kernels
from galsph.config import Key
from galsph.particles import Particles

from .lattice import lattice

PLUMMER_SCHEMA = {
    "problem": Key("str", "plummer"),
    "n": Key("int", 10000, min=10, max=100000000),
    "a": Key("float", 1.0, min=0.0, exclusive_min=True, help="scale radius"),
    "M": Key("float", 1.0, min=0.0, exclusive_min=True),
    "G": Key("float", 1.0, min=0.0, exclusive_min=True,
             help="the G the velocities are drawn for (use the run's [gravity] G)"),
    "r_max": Key("float", 20.0, min=0.0, exclusive_min=True, help="truncation radius / a"),
}

EVRARD_SCHEMA = {
    "problem": Key("str", "evrard"),
    "n": Key("int", 100000, min=100, max=50000000,
             help="about this many particles (cut from a lattice of 1.9 n points)"),
    "R": Key("float", 1.0, min=0.0, exclusive_min=True),
    "M": Key("float", 1.0, min=0.0, exclusive_min=True),
    "u": Key("float", 0.05, min=0.0, exclusive_min=True,
             help="specific internal energy (0.05 G M / R in the standard set-up)"),
}


def _isotropic(rng, n):
    z = rng.uniform(-1.0, 1.0, n)
    phi = rng.uniform(0.0, 2.0 * np.pi, n)
    s = np.sqrt(1.0 - z * z)
    return np.column_stack([s * np.cos(phi), s * np.sin(phi), z])


def plummer(n, a=1.0, M=1.0, G=1.0, r_max=None, seed=1):
    """(pos, vel, mass) of an isotropic Plummer sphere with scale radius a, optionally cut at r_max."""
    rng = np.random.default_rng(seed)
    x_max = 1.0 if r_max is None else (r_max / a) ** 3 / (1.0 + (r_max / a) ** 2) ** 1.5
    X = rng.uniform(0.0, x_max, n)
    X = np.maximum(X, 1e-300)
    r = a / np.sqrt(X ** (-2.0 / 3.0) - 1.0)
    pos = r[:, None] * _isotropic(rng, n)
    q = np.empty(n)
    todo = np.arange(n)
    while todo.size:                       # rejection sampling of g(q) = q^2 (1 - q^2)^3.5
        qt = rng.uniform(0.0, 1.0, todo.size)
        keep = rng.uniform(0.0, 0.1, todo.size) < qt ** 2 * (1.0 - qt ** 2) ** 3.5
        q[todo[keep]] = qt[keep]
        todo = todo[~keep]
    v_esc = np.sqrt(2.0 * G * M / np.sqrt(r * r + a * a))
    vel = (q * v_esc)[:, None] * _isotropic(rng, n)
    return pos, vel, np.full(n, M / n)


def hernquist(n, a=1.0, M=1.0, r_max=100.0, seed=1):
    """(pos, mass) of a Hernquist sphere, M(<r) = M r^2/(r + a)^2, truncated at r_max."""
    rng = np.random.default_rng(seed)
    x_max = (r_max / (r_max + a)) ** 2
    s = np.sqrt(rng.uniform(0.0, x_max, n))
    r = a * s / (1.0 - s)
    return r[:, None] * _isotropic(rng, n), np.full(n, M * x_max / n)


def make_evrard(params, ctx) -> Particles:
    """Evrard collapse: rho = M / (2 pi R^2 r), u uniform, at rest, centred in the box."""
    dim, box = ctx["dim"], ctx["box"]
    if dim != 3:
        raise ValueError("problem = \"evrard\" needs dimensions = 3")
    R, M = params["R"], params["M"]
    m_side = int(round((params["n"] * 6.0 / np.pi) ** (1.0 / 3.0)))
    pts = lattice([-R, -R, -R], [R, R, R], [m_side] * 3, "cubic")
    r_l = np.sqrt(np.sum(pts ** 2, axis=1))
    pts, r_l = pts[r_l < R], r_l[r_l < R]
    r = R * (r_l / R) ** 1.5
    pos = pts * (r / np.maximum(r_l, 1e-300))[:, None] + 0.5 * box
    n = len(pos)
    m = M / n
    rho = M / (2.0 * np.pi * R * R * np.maximum(r, 1e-3 * R))
    h = (ctx["n_ngb"] * m / (kernels.kappa(3) * rho)) ** (1.0 / 3.0)
    parts = Particles.gas(pos, np.zeros((n, 3)), np.full(n, m), h=h)
    parts.extra["u"] = np.full(n, params["u"])
    return parts


def make_plummer(params, ctx) -> Particles:
    """Plummer sphere of collisionless (dark-matter, type 1) particles in equilibrium, centred in
    the box."""
    from galsph.particles import DM
    a = params["a"]
    pos, vel, mass = plummer(params["n"], a=a, M=params["M"], G=params["G"],
                             r_max=params["r_max"] * a, seed=int(ctx.get("seed", 1)))
    pos += 0.5 * ctx["box"]
    parts = Particles.gas(pos, vel, mass)
    parts.ptype[:] = DM
    parts.extra["A"] = np.zeros(len(pos))
    return parts
