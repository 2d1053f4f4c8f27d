"""The hydro force pass: one neighbour loop for both schemes (gather form, r_ij < max(H_i, H_j)).

Both schemes are instances of the general Lagrangian SPH equation of motion (Hopkins 2013 §2,
psph.md §1.1) with weights x, smoothed sums y = sum_j x_j W_ij(H_i), pressures P and grad-h
factors F_i (f_ij = 1 - F_i/x_j, number-density h-constraint):

    dv_i/dt = -(1/m_i) sum_j [x_i (x_j - F_i) P_i/y_i^2 dW_ij(H_i)/dr + x_j (x_i - F_j) P_j/y_j^2 dW_ij(H_j)/dr] r_ij/r
              - sum_j m_j Pi_ij dWbar_ij/dr r_ij/r

with Pi_ij = -(alpha_i + alpha_j)/4 v_sig,ij w_ij / rho_ij for w_ij = v_ij.r_ij/r < 0,
v_sig,ij = c_i + c_j - 3 w_ij, rho_ij = (rho_i + rho_j)/2 (mass densities), dWbar = (dW(H_i) + dW(H_j))/2,
and the viscous heating du_i/dt = 1/2 sum_j m_j Pi_ij w_ij dWbar_ij/dr.  Optional artificial
conductivity (psph.md §3.4, GIZMO's pressure-jump limiter):
du_i/dt += alpha_C sum_j m_j v_u,ij (u_i - u_j) dWbar_ij/dr / rho_ij with
v_u,ij = v_sig,ij |P_i - P_j| / (P_i + P_j), so it acts at pressure jumps (shocks, blips), not
across contacts in pressure equilibrium; it is antisymmetric, so it conserves energy.
Q_i = x_i P_i / y_i^2 is precomputed per particle.  The pass also returns
v_sig,i = max_j v_sig,ij, the CD10 ratio R_i = sum_j sign(div v_j) m_j W_ij(H_i) / rho_i, the
largest time bin (shortest step) among the neighbours r_ij < max(H_i, H_j) and the smallest among
the inactive ones (for the limiter and its wake-ups), and
S_i = sum_j Z_j W_ij(H_j) (self included), which the pressure-entropy scheme needs for its
energy-conserving entropy equation (see psph.py).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..kernels import FASTMATH, w_and_dw
from ..tree import collect_candidates, separation


@njit(cache=True, inline="always")
def _sign(v):
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)


@njit(cache=True, parallel=True, error_model="numpy", fastmath=FASTMATH)
def force_pass(tstart, tcount, first, nchild, tlo, thi, thmax, groups,
               pos, vel, mass, h, x, Q, F, rho, c, alpha, div_v, time_bin, Z, active, period,
               dim, kernel, sigma, u, P, alpha_c, hubble_a2, fac_mu,
               acc, du_visc, v_sig, R, max_ngb_bin, min_inactive_bin, S, gas, track_bins):
    """Hydro accelerations, viscous (+ conductive) heating, v_sig, R, S and neighbour bins
    (active particles; the bins only if track_bins, else the caller fills them).  Comoving:
    w_ij = fac_mu min(v_ij.r_ij + a^2 H r^2, 0) / r (hubble_a2 = a^2 H; 0 and 1 in physical
    time; hydro/__init__.py)."""
    dnorm = np.empty(h.shape[0])            # sigma / H_j^(d+1), for dW(H_j)/dr
    hinv = np.empty(h.shape[0])
    for j in prange(h.shape[0]):
        hinv[j] = 1.0 / h[j]
        dnorm[j] = sigma * hinv[j] ** (dim + 1)
    w0 = w_and_dw(0.0, kernel, dim)[0]
    for gi in prange(groups.shape[0]):
        group = groups[gi]
        s = tstart[group]
        e = s + tcount[group]
        radius = 0.0
        any_active = False
        for i in range(s, e):
            if active[i]:
                any_active = True
                radius = max(radius, h[i])
        if not any_active:
            continue
        cj = np.empty(512, np.int64)
        cx = np.empty((4, 512))
        cj, cx, nc, exact = collect_candidates(tstart, tcount, first, nchild, tlo, thi, thmax,
                                               group, radius, True, period, pos, h, cj, cx,
                                               gas)
        r2b = np.empty(nc)        # r^2 and candidate slot k of the pairs in reach
        lk = np.empty(nc, np.int64)
        for i in range(s, e):
            if not active[i]:
                continue
            Hi = h[i]
            xi = x[i]
            Qi = Q[i]
            Fi = F[i]
            ci = c[i]
            ax = 0.0
            ay = 0.0
            az = 0.0
            du = 0.0
            vs_max = 2.0 * ci
            rsum = 0.0
            ssum = 0.0
            bmax = -1
            bmin_inactive = 127
            minv = 1.0 / mass[i]
            hinv_i = 1.0 / Hi
            norm_i = sigma * hinv_i ** dim
            xi_ = pos[i, 0]
            yi_ = pos[i, 1]
            zi_ = pos[i, 2]
            Hi2 = Hi * Hi
            m = 0
            for k in range(nc):                 # distance scan, branch-free compaction
                dx, dy, dz = separation(cx, k, xi_, yi_, zi_, exact, period)
                r2 = dx * dx + dy * dy + dz * dz
                Hj = cx[3, k]
                lk[m] = k
                r2b[m] = r2
                m += (r2 < Hi2) | (r2 < Hj * Hj)
            for t in range(m):
                k = lk[t]
                r2 = r2b[t]
                Hj = cx[3, k]
                j = cj[k]
                dx, dy, dz = separation(cx, k, xi_, yi_, zi_, exact, period)
                dx = -dx
                dy = -dy
                dz = -dz
                if j == i:
                    rsum += mass[i] * norm_i * w0 * _sign(div_v[i])
                    ssum += Z[i] * norm_i * w0
                    continue
                if r2 == 0.0:
                    continue                    # coincident particles exert no force
                rr = math.sqrt(r2)
                rinv = 1.0 / rr
                dWi = 0.0
                dWj = 0.0
                if rr < Hi:
                    q = rr * hinv_i
                    w, dw = w_and_dw(q, kernel, dim)
                    dWi = norm_i * hinv_i * dw
                    rsum += mass[j] * norm_i * w * _sign(div_v[j])
                if rr < Hj:
                    wj, dwj = w_and_dw(rr * hinv[j], kernel, dim)
                    dWj = dnorm[j] * dwj
                    ssum += Z[j] * dnorm[j] * Hj * wj
                xj = x[j]
                fpair = minv * ((xj - Fi) * Qi * dWi + (xi - F[j]) * Q[j] * dWj)
                # artificial viscosity
                dvx = vel[i, 0] - vel[j, 0]
                dvy = vel[i, 1] - vel[j, 1]
                dvz = vel[i, 2] - vel[j, 2]
                # approaching pairs only (the physical approach speed when comoving)
                w = fac_mu * min((dvx * dx + dvy * dy + dvz * dz + hubble_a2 * r2) * rinv, 0.0)
                vs = ci + c[j] - 3.0 * w
                vs_max = max(vs_max, vs)
                Pi = -0.25 * (alpha[i] + alpha[j]) * vs * w / (0.5 * (rho[i] + rho[j]))
                dWbar = 0.5 * (dWi + dWj)
                fpair += mass[j] * Pi * dWbar
                du += 0.5 * mass[j] * Pi * w * dWbar
                if alpha_c > 0.0:           # conduction, limited to pressure jumps
                    vu = vs * abs(P[i] - P[j]) / (P[i] + P[j])
                    du += alpha_c * vu * mass[j] * (u[i] - u[j]) * dWbar / (0.5 * (rho[i] + rho[j]))
                f = fpair * rinv
                ax -= f * dx
                ay -= f * dy
                az -= f * dz
            if track_bins:              # off when all gas shares one bin (the caller fills in)
                for t in range(m):
                    j = cj[lk[t]]
                    if j != i:
                        bmax = max(bmax, np.int64(time_bin[j]))
                        if not active[j]:
                            bmin_inactive = min(bmin_inactive, np.int64(time_bin[j]))
            acc[i, 0] = ax
            acc[i, 1] = ay
            acc[i, 2] = az
            du_visc[i] = du
            v_sig[i] = vs_max
            R[i] = rsum / rho[i]
            max_ngb_bin[i] = bmax
            min_inactive_bin[i] = bmin_inactive
            S[i] = ssum
