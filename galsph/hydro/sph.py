"""Density-entropy SPH (Springel & Hernquist 2002, GADGET-2): weights x_j = m_j.

    rho_i = sum_j m_j W_ij(H_i),   P_i = A_i rho_i^gamma,   c_i = sqrt(gamma P_i / rho_i),
    F_i = (H_i/(d n_i)) drho_i/dH / (1 + (H_i/(d n_i)) dn_i/dH)   (f_ij = 1 - F_i / m_j).

With the number-density h-constraint used here, f_ij is exact for unequal masses too; for equal
masses it reduces to GADGET-2's f_i = [1 + (H/(d rho)) drho/dH]^-1.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..selection import dense

NAME = "density-entropy"


def weights(mass, A, gamma, x):
    """x_j = m_j into x."""
    x[:] = mass


@njit(cache=True, inline="always")
def _finish(i, rho, A, gamma, P, rho_bar, c):
    rho_bar[i] = rho[i]
    P[i] = A[i] * rho[i] ** gamma
    c[i] = math.sqrt(gamma * P[i] / rho[i])


@njit(cache=True, parallel=True)
def finish_density(y, rho, x, mass, A, gamma, active, rows, P, rho_bar, c):
    """P = A rho^gamma, rho_bar = rho (the thermodynamic density), c; for the active mask, over
    its rows unless DENSE (galsph.selection)."""
    if dense(rows):
        for i in prange(y.shape[0]):
            if active[i]:
                _finish(i, rho, A, gamma, P, rho_bar, c)
    else:
        for q in prange(rows.shape[0]):
            _finish(rows[q], rho, A, gamma, P, rho_bar, c)


def coupling_weights(Q, gamma):
    """Z = 0: rho does not depend on the entropies, so dE/dA_k = m_k rho_k^(gamma-1)/(gamma-1)."""
    return np.zeros_like(Q)


@njit(cache=True, parallel=True, error_model="numpy")
def entropy_rate(du, A, rho_bar, y, P, S, gamma, sel, rows, out):
    """dA/dt = (gamma - 1) rho^(1-gamma) du/dt into out where sel, over its rows unless DENSE."""
    if dense(rows):
        for i in prange(du.shape[0]):
            if sel[i]:
                out[i] = (gamma - 1.0) * du[i] / rho_bar[i] ** (gamma - 1.0)
    else:
        for q in prange(rows.shape[0]):
            i = rows[q]
            out[i] = (gamma - 1.0) * du[i] / rho_bar[i] ** (gamma - 1.0)


@njit(cache=True)
def thermal_energy(mass, A, rho_bar, x_density, y, S, gas, gamma):
    """E_th = sum m A rho^(gamma-1) / (gamma-1)."""
    e = 0.0
    for i in range(mass.shape[0]):
        if gas[i]:
            e += mass[i] * A[i] * rho_bar[i] ** (gamma - 1.0)
    return e / (gamma - 1.0)


def entropy_from_u(u, rho_bar, gamma):
    """A = (gamma - 1) u / rho^(gamma - 1)."""
    return (gamma - 1.0) * u / rho_bar ** (gamma - 1.0)


@njit(cache=True, inline="always")
def _predict(i, div_v, dt, A, gamma, rho, rho_bar, y, P, c):
    rho[i] *= math.exp(min(max(-div_v[i] * dt, -2.0), 2.0))
    rho_bar[i] = rho[i]
    y[i] = rho[i]
    P[i] = A[i] * rho[i] ** gamma
    c[i] = math.sqrt(gamma * P[i] / rho[i])


@njit(cache=True, parallel=True)
def predict(mask, rows, div_v, dt, A, gamma, rho, rho_bar, y, P, c):
    """Drift the density state of particles without a density pass at the new (predicted) A:
    rho *= exp(-div v dt),  rho_bar = y = rho,  P = A rho^gamma,  c; for the mask, over its
    rows unless DENSE."""
    if dense(rows):
        for i in prange(rho.shape[0]):
            if mask[i]:
                _predict(i, div_v, dt, A, gamma, rho, rho_bar, y, P, c)
    else:
        for q in prange(rows.shape[0]):
            _predict(rows[q], div_v, dt, A, gamma, rho, rho_bar, y, P, c)
