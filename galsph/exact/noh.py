"""The Noh (1987) implosion: cold gas streaming into the origin at speed v0.

A shock moves out at v_s = (gamma - 1) v0 / 2 (v0/3 for gamma = 5/3).  Behind it the gas is at
rest with rho = rho0 ((gamma + 1)/(gamma - 1))^d and u = v0^2 / 2; ahead of it the converging flow
compresses geometrically, rho = rho0 (1 + v0 t / r)^(d - 1), v = -v0, P = 0.
"""
from __future__ import annotations

import numpy as np


def noh_shock_radius(t, v0=1.0, gamma=5.0 / 3.0):
    """r_s = (gamma - 1) v0 t / 2."""
    return 0.5 * (gamma - 1.0) * v0 * t


def noh_density(r, t, dim, rho0=1.0, v0=1.0, gamma=5.0 / 3.0):
    """rho(r, t): rho0 ((gamma+1)/(gamma-1))^d inside r_s, rho0 (1 + v0 t/r)^(d-1) outside."""
    r = np.asarray(r, dtype=np.float64)
    inside = r < noh_shock_radius(t, v0, gamma)
    with np.errstate(divide="ignore"):
        outside = rho0 * (1.0 + v0 * t / r) ** (dim - 1)
    return np.where(inside, rho0 * ((gamma + 1.0) / (gamma - 1.0)) ** dim, outside)
