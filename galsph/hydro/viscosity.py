"""Artificial-viscosity switches: Cullen & Dehnen (2010) with its limiter, and Monaghan + Balsara.

Velocity and acceleration gradients come from the least-squares moment matrices of the density
pass:  V = Bv E^-1 (V_ab = dv_a/dx_b),  G = Ba E^-1.  Then

    div v = tr V,   S = (V + V^T)/2 - (div v / d) 1,   d(div v)/dt = tr G - tr(V V)      (CD10 eq. 10)
    xi = |2 (1 - R)^4 div v|^2 / (|2 (1 - R)^4 div v|^2 + S:S)                        (CD10 eq. 17)
    A_i = xi max(-d(div v)/dt, 0) if div v < 0 else 0
    alpha_loc = alpha_max H^2 A / (v_s^2 + H^2 A)                                      (CD10 eq. 13)
    alpha -> alpha_loc if alpha < alpha_loc, else alpha_loc + (alpha - alpha_loc) exp(-2 l v_s dt / H)

with v_s = v_sig/2 ~ c (v_sig = max_j c_i + c_j - 3 min(w_ij, 0)) and R the sign-weighted density
ratio of the last force pass.  Balsara: B = |div v| / (|div v| + |curl v| + 1e-4 c / H).
"""
from __future__ import annotations

import math

from numba import njit, prange

from ..selection import dense


@njit(cache=True, inline="always")
def _inverse(E, dim, Ei):
    """Inverse of the leading dim x dim block of E into Ei; returns False if singular."""
    if dim == 1:
        if E[0, 0] <= 0.0:
            return False
        Ei[0, 0] = 1.0 / E[0, 0]
        return True
    if dim == 2:
        det = E[0, 0] * E[1, 1] - E[0, 1] * E[1, 0]
        if abs(det) <= 1e-12 * (E[0, 0] * E[1, 1]) or det == 0.0:
            return False
        Ei[0, 0] = E[1, 1] / det
        Ei[1, 1] = E[0, 0] / det
        Ei[0, 1] = -E[0, 1] / det
        Ei[1, 0] = -E[1, 0] / det
        return True
    c00 = E[1, 1] * E[2, 2] - E[1, 2] * E[2, 1]
    c01 = E[1, 2] * E[2, 0] - E[1, 0] * E[2, 2]
    c02 = E[1, 0] * E[2, 1] - E[1, 1] * E[2, 0]
    det = E[0, 0] * c00 + E[0, 1] * c01 + E[0, 2] * c02
    scale = E[0, 0] * E[1, 1] * E[2, 2]
    if det == 0.0 or abs(det) <= 1e-12 * abs(scale):
        return False
    Ei[0, 0] = c00 / det
    Ei[1, 0] = c01 / det
    Ei[2, 0] = c02 / det
    Ei[0, 1] = (E[0, 2] * E[2, 1] - E[0, 1] * E[2, 2]) / det
    Ei[1, 1] = (E[0, 0] * E[2, 2] - E[0, 2] * E[2, 0]) / det
    Ei[2, 1] = (E[0, 1] * E[2, 0] - E[0, 0] * E[2, 1]) / det
    Ei[0, 2] = (E[0, 1] * E[1, 2] - E[0, 2] * E[1, 1]) / det
    Ei[1, 2] = (E[0, 2] * E[1, 0] - E[0, 0] * E[1, 2]) / det
    Ei[2, 2] = (E[0, 0] * E[1, 1] - E[0, 1] * E[1, 0]) / det
    return True


@njit(cache=True, inline="always")
def gradient_estimates(E, Bv, Ba, dim, Ei, V, G):
    """(div v, |curl v|, S:S, d(div v)/dt) from V = Bv E^-1 and G = Ba E^-1 (zeros if singular)."""
    if not _inverse(E, dim, Ei):
        return 0.0, 0.0, 0.0, 0.0
    V[:] = 0.0
    G[:] = 0.0
    for a in range(dim):
        for b in range(dim):
            sv = 0.0
            sa = 0.0
            for k in range(dim):
                sv += Bv[a, k] * Ei[k, b]
                sa += Ba[a, k] * Ei[k, b]
            V[a, b] = sv
            G[a, b] = sa
    div = 0.0
    trG = 0.0
    trVV = 0.0
    for a in range(dim):
        div += V[a, a]
        trG += G[a, a]
        for b in range(dim):
            trVV += V[a, b] * V[b, a]
    s2 = 0.0
    for a in range(dim):
        for b in range(dim):
            sab = 0.5 * (V[a, b] + V[b, a])
            if a == b:
                sab -= div / dim
            s2 += sab * sab
    cx = V[2, 1] - V[1, 2]
    cy = V[0, 2] - V[2, 0]
    cz = V[1, 0] - V[0, 1]
    return div, math.sqrt(cx * cx + cy * cy + cz * cz), s2, trG - trVV


@njit(cache=True, inline="always")
def _cd_update(i, alpha, div_v, ddiv_dt, shear2, R, v_sig, h, dt_i, alpha_min, alpha_max,
               decay_length):
    A = 0.0
    if div_v[i] < 0.0 and ddiv_dt[i] < 0.0:
        t = 1.0 - R[i]
        X = 2.0 * t * t * t * t * div_v[i]
        X2 = X * X
        xi = X2 / (X2 + shear2[i]) if X2 + shear2[i] > 0.0 else 0.0
        A = -xi * ddiv_dt[i]
    H = h[i]
    vs = 0.5 * v_sig[i]
    hA = H * H * A
    a_loc = alpha_max * hA / (vs * vs + hA) if hA > 0.0 else 0.0
    a = alpha[i]
    if a < a_loc:
        a = a_loc
    else:
        a = a_loc + (a - a_loc) * math.exp(-2.0 * decay_length * vs * dt_i / H)
    alpha[i] = max(a, alpha_min)


@njit(cache=True, parallel=True)
def cullen_dehnen_update(alpha, div_v, ddiv_dt, shear2, R, v_sig, h, dt, active, rows,
                         alpha_min, alpha_max, decay_length):
    """CD10 alpha update with the limiter xi (see module docstring); dt per particle, or one
    value for all (length 1); for the active mask, over its rows unless DENSE
    (galsph.selection)."""
    one_dt = dt.shape[0] == 1
    if dense(rows):
        for i in prange(alpha.shape[0]):
            if active[i]:
                _cd_update(i, alpha, div_v, ddiv_dt, shear2, R, v_sig, h,
                           dt[0] if one_dt else dt[i], alpha_min, alpha_max, decay_length)
    else:
        for q in prange(rows.shape[0]):
            i = rows[q]
            _cd_update(i, alpha, div_v, ddiv_dt, shear2, R, v_sig, h,
                       dt[0] if one_dt else dt[i], alpha_min, alpha_max, decay_length)


@njit(cache=True, inline="always")
def _balsara(i, div_v, curl_v, c, h, alpha, out):
    ad = abs(div_v[i])
    out[i] = alpha * ad / (ad + curl_v[i] + 1e-4 * c[i] / h[i])


@njit(cache=True, parallel=True)
def balsara(div_v, curl_v, c, h, alpha, active, rows, out):
    """alpha B_i with B = |div v| / (|div v| + |curl v| + 1e-4 c / H); for the active mask, over
    its rows unless DENSE."""
    if dense(rows):
        for i in prange(out.shape[0]):
            if active[i]:
                _balsara(i, div_v, curl_v, c, h, alpha, out)
    else:
        for q in prange(rows.shape[0]):
            _balsara(rows[q], div_v, curl_v, c, h, alpha, out)
