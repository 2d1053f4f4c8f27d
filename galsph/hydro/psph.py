"""Pressure-entropy SPH (Hopkins 2013): weights x_j = m_j A_j^(1/gamma).

    y_i = sum_j m_j A_j^(1/gamma) W_ij(H_i),   P_bar_i = y_i^gamma,   rho_bar_i = y_i / A_i^(1/gamma),
    c_i = sqrt(gamma P_bar_i / rho_bar_i),     u_i = A_i rho_bar_i^(gamma-1) / (gamma - 1),
    F_i = (H_i/(d n_i)) dy_i/dH / (1 + (H_i/(d n_i)) dn_i/dH)   (f_ij = 1 - F_i / (m_j A_j^(1/gamma))).

Dissipation.  The thermal energy E = sum_i m_i A_i rho_bar_i^(gamma-1)/(gamma-1)
= 1/(gamma-1) sum_i x_i y_i^(gamma-1) depends on A_k through x_k in every neighbour's y_i:

    dE/dAt_k = m_k [y_k^(gamma-1)/(gamma-1) + S_k],   S_k = sum_i x_i y_i^(gamma-2) W_ik(H_i),

(At = A^(1/gamma)), so the entropy rate that turns the viscous heating m_k du_k/dt into exactly
that much thermal energy is dAt_k/dt = du_k/dt / (y_k^(gamma-1)/(gamma-1) + S_k).  In a uniform
medium this is the usual dA/dt = (gamma-1) rho_bar^(1-gamma) du/dt; next to entropy contrasts
(a shock front) the usual form loses energy (Sedov 24^3: -3 %; this form: see the run notes).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..selection import dense

NAME = "pressure-entropy"


@njit(cache=True, parallel=True)
def weights(mass, A, gamma, x):
    """x_j = m_j A_j^(1/gamma) into x."""
    for j in prange(mass.shape[0]):
        x[j] = mass[j] * A[j] ** (1.0 / gamma)


@njit(cache=True, inline="always")
def _finish(i, y, rho, x, mass, gamma, P, rho_bar, c):
    rho_bar[i] = mass[i] * y[i] / x[i]
    P[i] = y[i] ** gamma
    c[i] = math.sqrt(gamma * P[i] / rho_bar[i])


@njit(cache=True, parallel=True)
def finish_density(y, rho, x, mass, A, gamma, active, rows, P, rho_bar, c):
    """P_bar = y^gamma, rho_bar = y / A^(1/gamma) = m y / x (x = m A^(1/gamma), the weights of
    the sums), c; for the active mask, over its rows unless DENSE (galsph.selection)."""
    if dense(rows):
        for i in prange(y.shape[0]):
            if active[i]:
                _finish(i, y, rho, x, mass, gamma, P, rho_bar, c)
    else:
        for q in prange(rows.shape[0]):
            _finish(rows[q], y, rho, x, mass, gamma, P, rho_bar, c)


def coupling_weights(Q, gamma):
    """Z_i = x_i y_i^(gamma-2) = x_i P_bar_i / y_i^2 = Q_i (P_bar = y^gamma), summed by the force
    pass into S_k = sum_i Z_i W_ik(H_i)."""
    return Q


@njit(cache=True, inline="always")
def _entropy_rate(i, du, A, y, P, S, gamma, out):
    dAt = du[i] / (P[i] / y[i] / (gamma - 1.0) + S[i])
    out[i] = gamma * A[i] ** (1.0 - 1.0 / gamma) * dAt


@njit(cache=True, parallel=True, error_model="numpy")
def entropy_rate(du, A, rho_bar, y, P, S, gamma, sel, rows, out):
    """dA/dt = gamma A^(1-1/gamma) du / (y^(gamma-1)/(gamma-1) + S) into out where sel, over
    its rows unless DENSE (y^(gamma-1) = P_bar / y)."""
    if dense(rows):
        for i in prange(du.shape[0]):
            if sel[i]:
                _entropy_rate(i, du, A, y, P, S, gamma, out)
    else:
        for q in prange(rows.shape[0]):
            _entropy_rate(rows[q], du, A, y, P, S, gamma, out)


@njit(cache=True)
def thermal_energy(mass, A, rho_bar, x_density, y, S, gas, gamma):
    """E_th = sum 1/(gamma-1) x_d y^(gamma-1) + m (y^(gamma-1)/(gamma-1) + S) (A^(1/gamma) - x_d/m):
    the sum at the weights x_d of the density pass, carried to the current A to first order."""
    e = 0.0
    for i in range(mass.shape[0]):
        if gas[i]:
            yg = y[i] ** (gamma - 1.0) / (gamma - 1.0)
            e += x_density[i] * yg + mass[i] * (yg + S[i]) * (A[i] ** (1.0 / gamma)
                                                             - x_density[i] / mass[i])
    return e


def entropy_from_u(u, rho_bar, gamma):
    """A = (gamma - 1) u / rho_bar^(gamma - 1)."""
    return (gamma - 1.0) * u / rho_bar ** (gamma - 1.0)


@njit(cache=True, inline="always")
def _predict(i, div_v, dt, A, gamma, rho, rho_bar, y, P, c):
    f = math.exp(min(max(-div_v[i] * dt, -2.0), 2.0))
    rho[i] *= f
    rho_bar[i] *= f
    y[i] = rho_bar[i] * A[i] ** (1.0 / gamma)
    P[i] = y[i] ** gamma
    c[i] = math.sqrt(gamma * P[i] / rho_bar[i])


@njit(cache=True, parallel=True)
def predict(mask, rows, div_v, dt, A, gamma, rho, rho_bar, y, P, c):
    """Drift the density state of particles without a density pass at the new (predicted) A:
    rho, rho_bar *= exp(-div v dt),  y = rho_bar A^(1/gamma),  P_bar = y^gamma,  c; for the
    mask, over its rows unless DENSE."""
    if dense(rows):
        for i in prange(rho.shape[0]):
            if mask[i]:
                _predict(i, div_v, dt, A, gamma, rho, rho_bar, y, P, c)
    else:
        for q in prange(rows.shape[0]):
            _predict(rows[q], div_v, dt, A, gamma, rho, rho_bar, y, P, c)
