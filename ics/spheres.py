"""Spherical equilibrium models: Plummer (1911) and Hernquist (1990) spheres.

Radii are drawn by inverting the cumulative mass M(<r)/M: Plummer r = a / sqrt(X^(-2/3) - 1),
Hernquist r = a sqrt(X) / (1 - sqrt(X)) (truncated at r_max); directions are isotropic.
Plummer velocities follow its isotropic distribution function f(E) ~ (-E)^(7/2) (Aarseth,
Henon & Wielen 1974): speed q v_esc with q drawn from g(q) = q^2 (1 - q^2)^(7/2) by rejection.
Units: G = 1 unless given.
"""
from __future__ import annotations

import numpy as np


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
