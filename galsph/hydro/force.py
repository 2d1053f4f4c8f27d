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
from ..threads import take, work_counter
from ..tree import (SYMMETRIC, candidate_buffers, collect_candidates, group_boxes,
                    runs_in_reach, separation)


@njit(cache=True, inline="always")
def _sign(v):
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)


# columns of the per-group candidate table (a row per candidate, one copy per group) and rows of
# the per-particle pair table (a column per pair, dense for the vectorised sums)
_X, _F, _Q, _C, _ALPHA, _RHO, _M, _VX, _VY, _VZ, _MSIGN, _ZNORM, _HINV, _DNORM, _P, _U = range(16)
N_CAND = 16
_DX, _DY, _DZ, _R2 = N_CAND, N_CAND + 1, N_CAND + 2, N_CAND + 3
N_PAIR = N_CAND + 4


@njit(cache=True, inline="always")
def _candidate_table(cj, nc, hc, x, F, Q, c, alpha, rho, mass, vel, div_v, Z, P, u, dim, sigma):
    """The neighbour quantities of the candidates, a row each: x, F, Q, c, alpha, rho, m, v,
    m sign(div v), Z sigma/H^d, 1/H, sigma/H^(d+1), P, u (hc: their H)."""
    cb = np.empty((nc, N_CAND))
    for k in range(nc):
        j = cj[k]
        hinv = 1.0 / hc[k]
        norm = sigma
        for _ in range(dim):
            norm *= hinv
        cb[k, _X] = x[j]
        cb[k, _F] = F[j]
        cb[k, _Q] = Q[j]
        cb[k, _C] = c[j]
        cb[k, _ALPHA] = alpha[j]
        cb[k, _RHO] = rho[j]
        cb[k, _M] = mass[j]
        cb[k, _VX] = vel[j, 0]
        cb[k, _VY] = vel[j, 1]
        cb[k, _VZ] = vel[j, 2]
        cb[k, _MSIGN] = mass[j] * _sign(div_v[j])
        cb[k, _ZNORM] = Z[j] * norm
        cb[k, _HINV] = hinv
        cb[k, _DNORM] = norm * hinv
        cb[k, _P] = P[j]
        cb[k, _U] = u[j]
    return cb


@njit(cache=True, parallel=True, error_model="numpy", fastmath=FASTMATH)
def force_pass(tstart, tcount, first, nchild, tlo, thi, thmax, groups, supers, group_lo,
               group_hi, n_threads, pos, vel, mass, h, x, Q, F, rho, c, alpha, div_v, time_bin,
               Z, active, period, dim, kernel, sigma, u, P, alpha_c, hubble_a2, fac_mu,
               acc, du_visc, v_sig, R, max_ngb_bin, min_inactive_bin, S, gas, track_bins):
    """Hydro accelerations, viscous (+ conductive) heating, v_sig, R, S and neighbour bins
    (active particles; the bins only if track_bins, else the caller fills them).  Comoving:
    w_ij = fac_mu min(v_ij.r_ij + a^2 H r^2, 0) / r (hubble_a2 = a^2 H; 0 and 1 in physical
    time; hydro/__init__.py).  Per super-group (supers[si] holds the walk groups
    groups[group_lo[si]:group_hi[si]], tree.super_groups) the candidates of its active particles
    are collected once and their quantities copied once into a table; each group takes the
    candidate boxes in its reach, each particle scans those in its own, and the pairs in reach
    are copied into dense rows and summed in a branch-free loop (a pair at r = 0, i itself or a
    coincident particle, exerts no force and adds only its kernel's central value to R and S)."""
    counter = work_counter()
    for worker in prange(n_threads):    # each thread takes the next super-group (threads.py)
        while True:
            si = take(counter)
            if si >= supers.shape[0]:
                break
            sup = supers[si]
            radius = 0.0
            any_active = False
            for i in range(tstart[sup], tstart[sup] + tcount[sup]):
                if active[i]:
                    any_active = True
                    radius = max(radius, h[i])
            if not any_active:
                continue
            cj, cx, lr, lb, runs = candidate_buffers()
            cj, cx, nc, exact, lr, lb, runs, nb = collect_candidates(
                tstart, tcount, first, nchild, tlo, thi, thmax, sup, radius, SYMMETRIC, period,
                pos, h, cj, cx, gas, lr, lb, runs)
            cb = _candidate_table(cj, nc, cx[3], x, F, Q, c, alpha, rho, mass, vel, div_v, Z, P, u,
                                  dim, sigma)
            lk = np.empty(nc, np.int64)    # candidate slot of the pairs in reach
            r2b = np.empty(nc)
            # the pairs' rows, 16 k + 8 long: rows a multiple of 4 kB apart would share a cache set
            pr = np.empty((N_PAIR, 16 * (nc // 16) + 24))
            vs = np.empty(nc)
            dWbar = np.empty(nc)
            glr = np.empty((nb, 2), np.int64)
            glb = np.empty((nb, 7))
            for gi in range(group_lo[si], group_hi[si]):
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
                gnb = group_boxes(lr, lb, nb, tlo[group], thi[group], radius, exact, glr, glb)
                _group_pass(s, e, glr, glb, gnb, cj, cx, cb, exact, period, runs, lk, r2b, pr, vs,
                            dWbar, pos, vel, mass, h, x, Q, F, rho, c, alpha, time_bin, active,
                            dim, kernel, sigma, u, P, alpha_c, hubble_a2, fac_mu,
                            acc, du_visc, v_sig, R, max_ngb_bin, min_inactive_bin, S, track_bins)


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def _group_pass(s, e, lr, lb, nb, cj, cx, cb, exact, period, runs, lk, r2b, pr, vs, dWbar,
                pos, vel, mass, h, x, Q, F, rho, c, alpha, time_bin, active,
                dim, kernel, sigma, u, P, alpha_c, hubble_a2, fac_mu,
                acc, du_visc, v_sig, R, max_ngb_bin, min_inactive_bin, S, track_bins):
    """The sums of the active particles s <= i < e over the candidate boxes lr, lb."""
    for i in range(s, e):
        if not active[i]:
            continue
        Hi = h[i]
        xi = x[i]
        Qi = Q[i]
        Fi = F[i]
        ci = c[i]
        rhoi = rho[i]
        alphai = alpha[i]
        vxi = vel[i, 0]
        vyi = vel[i, 1]
        vzi = vel[i, 2]
        minv = 1.0 / mass[i]
        hinv_i = 1.0 / Hi
        norm_i = sigma * hinv_i ** dim
        dnorm_i = norm_i * hinv_i
        xi_ = pos[i, 0]
        yi_ = pos[i, 1]
        zi_ = pos[i, 2]
        Hi2 = Hi * Hi
        m = 0
        nrun = runs_in_reach(lr, lb, nb, xi_, yi_, zi_, Hi2, True, exact, runs)
        for q in range(nrun):               # the boxes in reach of i or of their own H
            for k in range(runs[q, 0], runs[q, 1]):  # distance scan, branch-free compaction
                dx, dy, dz = separation(cx, k, xi_, yi_, zi_, exact, period)
                r2 = dx * dx + dy * dy + dz * dz
                Hj = cx[3, k]
                lk[m] = k
                r2b[m] = r2
                m += (r2 < Hi2) | (r2 < Hj * Hj)
        for t in range(m):                  # the pairs' rows, r_ij = x_i - x_j
            k = lk[t]
            pr[_DX, t] = xi_ - cx[0, k]
            pr[_DY, t] = yi_ - cx[1, k]
            pr[_DZ, t] = zi_ - cx[2, k]
            pr[_R2, t] = r2b[t]
            for row in range(_P):
                pr[row, t] = cb[k, row]
            if alpha_c > 0.0:               # P and u only for the conduction
                pr[_P, t] = cb[k, _P]
                pr[_U, t] = cb[k, _U]
        if not exact:                       # minimum image per pair (tiny periodic boxes)
            for t in range(m):
                dx, dy, dz = separation(cx, lk[t], xi_, yi_, zi_, exact, period)
                pr[_DX, t] = -dx
                pr[_DY, t] = -dy
                pr[_DZ, t] = -dz
        ax = 0.0
        ay = 0.0
        az = 0.0
        du = 0.0
        rsum = 0.0
        ssum = 0.0
        for t in range(m):                  # branch-free: vectorises
            dx = pr[_DX, t]
            dy = pr[_DY, t]
            dz = pr[_DZ, t]
            r2 = pr[_R2, t]
            rr = math.sqrt(r2)
            rinv = (r2 > 0.0) / max(rr, 1e-300)    # coincident particles exert no force
            w, dw = w_and_dw(rr * hinv_i, kernel, dim)
            dWi = dnorm_i * dw
            rsum += pr[_MSIGN, t] * norm_i * w
            wj, dwj = w_and_dw(rr * pr[_HINV, t], kernel, dim)
            dWj = pr[_DNORM, t] * dwj
            ssum += pr[_ZNORM, t] * wj
            fpair = minv * ((pr[_X, t] - Fi) * Qi * dWi + (xi - pr[_F, t]) * pr[_Q, t] * dWj)
            # artificial viscosity, approaching pairs only (the physical approach speed
            # when comoving)
            dvx = vxi - pr[_VX, t]
            dvy = vyi - pr[_VY, t]
            dvz = vzi - pr[_VZ, t]
            w_ = fac_mu * min((dvx * dx + dvy * dy + dvz * dz + hubble_a2 * r2) * rinv, 0.0)
            v = ci + pr[_C, t] - 3.0 * w_
            Pi = -0.5 * (alphai + pr[_ALPHA, t]) * v * w_ / (rhoi + pr[_RHO, t])
            dWb = 0.5 * (dWi + dWj)
            vs[t] = v
            dWbar[t] = dWb
            fpair += pr[_M, t] * Pi * dWb
            du += 0.5 * pr[_M, t] * Pi * w_ * dWb
            f = fpair * rinv
            ax -= f * dx
            ay -= f * dy
            az -= f * dz
        if alpha_c > 0.0:                   # conduction, limited to pressure jumps
            Pi_ = P[i]
            ui = u[i]
            for t in range(m):
                vu = vs[t] * abs(Pi_ - pr[_P, t]) / (Pi_ + pr[_P, t])
                du += (2.0 * alpha_c * vu * pr[_M, t] * (ui - pr[_U, t]) * dWbar[t]
                       / (rhoi + pr[_RHO, t]))
        vs_max = 2.0 * ci
        for t in range(m):
            vs_max = max(vs_max, vs[t])
        bmax = -1
        bmin_inactive = 127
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
