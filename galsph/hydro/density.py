"""Smoothing-length solve and density-type sums (shared by both schemes).

For each active gas particle i the support radius H_i is iterated to the number-density
constraint (Hopkins 2013, x~ = 1):

    N_i = kappa_d H_i^d n_i = N_ngb,     n_i = sum_j W_ij(H_i)   (self term included)

by Newton steps in ln H (d ln N / d ln H = d + H n'/n) with bisection brackets (psph.md §2.1).
At the converged H_i one more sweep accumulates

    n, dn/dH, rho = sum m_j W, y = sum x_j W, dy/dH = sum x_j dW/dH,
    E = sum W r_ji (x) r_ji,  Bv = sum W v_ji (x) r_ji,  Ba = sum W a_ji (x) r_ji

(x_j the scheme's weight: m_j A_j^(1/gamma) for pressure-entropy, m_j for density-entropy;
E, Bv, Ba give the least-squares velocity and acceleration gradients V = Bv E^-1, G = Ba E^-1,
reduced at once to div v, |curl v|, S:S and d(div v)/dt for the viscosity switches) and keeps
rho, y, the grad-h factor F_i(n, dn/dH, dy/dH) and the four gradient estimates: the other sums
live only in registers.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..kernels import FASTMATH, w_and_dw
from ..threads import take, work_counter
from ..tree import (NOT_SYMMETRIC, candidate_buffers, collect_candidates, copy_candidates,
                    gather_ranges, ranges_within, separation)
from .viscosity import gradient_estimates

NOT_CONVERGED = 1
HIT_H_MAX = 2


# rows of a particle's local list: r_ji = x_j - x_i, r^2, the neighbour's m, x, v, a and W_ij
_DX, _DY, _DZ, _R2, _M, _XW, _VX, _VY, _VZ, _AX, _AY, _AZ, _W = range(13)
N_ROWS = 13


@njit(cache=True, inline="always")
def _local_list(i, R, cj, cx, nc, exact, period, pos, mass, x, vel, acc, with_acc, self_term,
                lj, lx, lk):
    """The candidates within R of particle i (and i itself if self_term): lj (index) and the
    rows of lx (r_ji, r^2, m_j, x_j, v_j, a_j if with_acc), dense so that the sums over them
    vectorise; grows the buffers."""
    if lj.shape[0] < nc + 1:                    # + 1: room for a self term
        lj = np.empty(nc + 1, np.int64)
        lx = np.empty((N_ROWS, nc + 1))
    xi = pos[i, 0]
    yi = pos[i, 1]
    zi = pos[i, 2]
    R2 = R * R
    m = 0
    for k in range(nc):                         # distance scan, branch-free compaction
        dx, dy, dz = separation(cx, k, xi, yi, zi, exact, period)
        d2 = dx * dx + dy * dy + dz * dz
        lk[m] = k
        m += d2 < R2
    for t in range(m):
        k = lk[t]
        dx, dy, dz = separation(cx, k, xi, yi, zi, exact, period)
        lj[t] = cj[k]
        lx[_DX, t] = dx
        lx[_DY, t] = dy
        lx[_DZ, t] = dz
        lx[_R2, t] = dx * dx + dy * dy + dz * dz
    if self_term:               # no one's neighbour (decoupled): its sums keep the self term
        lj[m] = i
        for row in range(_M):
            lx[row, m] = 0.0
        m += 1
    for t in range(m):
        j = lj[t]
        lx[_M, t] = mass[j]
        lx[_XW, t] = x[j]
        lx[_VX, t] = vel[j, 0]
        lx[_VY, t] = vel[j, 1]
        lx[_VZ, t] = vel[j, 2]
        if with_acc:
            lx[_AX, t] = acc[j, 0]
            lx[_AY, t] = acc[j, 1]
            lx[_AZ, t] = acc[j, 2]
    return lj, lx, m


@njit(cache=True, inline="always")
def _number_sums(H, lx, m, kernel, dim, sigma):
    """(n_i, dn_i/dH) at trial support radius H over the local list."""
    n = 0.0
    dn = 0.0
    hinv = 1.0 / H
    for k in range(m):                          # branch-free (W = 0 beyond H): vectorises
        q = math.sqrt(lx[_R2, k]) * hinv
        w, dw = w_and_dw(q, kernel, dim)
        n += w
        dn -= dim * w + q * dw
    hd = sigma * hinv ** dim
    return n * hd, dn * hd * hinv


@njit(cache=True)
def _final_sums(i, lx, m, h, vel, acc, kernel, dim, sigma, with_acc, out, with_grad, M):
    """All density-pass sums of particle i at H = h[i] over the local list into out = (rho, y,
    F, and if with_grad div v, |curl v|, S:S, d(div v)/dt); returns (n, dn/dH).  The gradient
    matrices are summed in loops of their own over the W_ij of the first: the 30 sums of one
    loop outgrew the 16 vector registers (one core, SodShock_BCC_3D: 284 -> 269 ms, the sums
    bit for bit the same)."""
    H = h[i]
    hinv = 1.0 / H
    norm = sigma * hinv ** dim
    dnorm = norm * hinv
    vix = vel[i, 0]
    viy = vel[i, 1]
    viz = vel[i, 2]
    n = 0.0
    dn = 0.0
    rho = 0.0
    y = 0.0
    dy = 0.0
    exx = eyy = ezz = exy = exz = eyz = 0.0
    vxx = vxy = vxz = vyx = vyy = vyz = vzx = vzy = vzz = 0.0
    axx = axy = axz = ayx = ayy = ayz = azx = azy = azz = 0.0
    aix = acc[i, 0]
    aiy = acc[i, 1]
    aiz = acc[i, 2]
    for k in range(m):                          # branch-free (W = 0 beyond H): vectorises
        q = math.sqrt(lx[_R2, k]) * hinv
        w, dw = w_and_dw(q, kernel, dim)
        W = norm * w
        dWdH = -dnorm * (dim * w + q * dw)
        n += W
        dn += dWdH
        rho += lx[_M, k] * W
        y += lx[_XW, k] * W
        dy += lx[_XW, k] * dWdH
        lx[_W, k] = W
    if with_grad:
        for k in range(m):                      # the gradient matrices: a loop of their own
            W = lx[_W, k]
            dx = lx[_DX, k]
            dyy = lx[_DY, k]
            dz = lx[_DZ, k]
            wx = W * dx
            wy = W * dyy
            wz = W * dz
            exx += wx * dx
            eyy += wy * dyy
            ezz += wz * dz
            exy += wx * dyy
            exz += wx * dz
            eyz += wy * dz
            du = lx[_VX, k] - vix
            dv = lx[_VY, k] - viy
            dw_ = lx[_VZ, k] - viz
            vxx += du * wx
            vxy += du * wy
            vxz += du * wz
            vyx += dv * wx
            vyy += dv * wy
            vyz += dv * wz
            vzx += dw_ * wx
            vzy += dw_ * wy
            vzz += dw_ * wz
    if with_grad and with_acc:
        for k in range(m):
            W = lx[_W, k]
            wx = W * lx[_DX, k]
            wy = W * lx[_DY, k]
            wz = W * lx[_DZ, k]
            du = lx[_AX, k] - aix
            dv = lx[_AY, k] - aiy
            dw_ = lx[_AZ, k] - aiz
            axx += du * wx
            axy += du * wy
            axz += du * wz
            ayx += dv * wx
            ayy += dv * wy
            ayz += dv * wz
            azx += dw_ * wx
            azy += dw_ * wy
            azz += dw_ * wz
    out[0][i] = rho
    out[1][i] = y
    out[2][i] = grad_h_factor(H, n, dn, dy, dim)
    if not with_grad:
        return n, dn
    E = M[0]
    E[0, 0] = exx
    E[1, 1] = eyy
    E[2, 2] = ezz
    E[0, 1] = E[1, 0] = exy
    E[0, 2] = E[2, 0] = exz
    E[1, 2] = E[2, 1] = eyz
    B = M[1]
    B[0, 0] = vxx
    B[0, 1] = vxy
    B[0, 2] = vxz
    B[1, 0] = vyx
    B[1, 1] = vyy
    B[1, 2] = vyz
    B[2, 0] = vzx
    B[2, 1] = vzy
    B[2, 2] = vzz
    B = M[2]
    B[0, 0] = axx
    B[0, 1] = axy
    B[0, 2] = axz
    B[1, 0] = ayx
    B[1, 1] = ayy
    B[1, 2] = ayz
    B[2, 0] = azx
    B[2, 1] = azy
    B[2, 2] = azz
    div, curl, s2, ddiv = gradient_estimates(M[0], M[1], M[2], dim, M[3], M[4], M[5])
    out[3][i] = div
    if out[4].shape[0]:           # the switches' inputs where their arrays are given
        out[4][i] = curl
    if out[5].shape[0]:
        out[5][i] = s2
    if out[6].shape[0]:
        out[6][i] = ddiv
    return n, dn


@njit(cache=True, parallel=True, error_model="numpy", fastmath=FASTMATH)
def solve_h_and_sums(tstart, tcount, first, nchild, tlo, thi, thmax, groups, supers, group_lo,
                     group_hi, n_threads, pos, vel, acc, mass, x, h, active, period,
                     dim, kernel, sigma, kappa, n_ngb, tol, h_min, h_max, max_iter,
                     out, with_grad, status, with_acc, gas):
    """Iterate H_i to kappa_d H^d n_i = N_ngb for active particles, then accumulate the sums
    over the neighbours j with gas[j] (and i itself) into out = (rho, y, F, div v, |curl v|,
    S:S, d(div v)/dt), the last four only if with_grad (and each of the last three only into
    an array of length > 0).  The groups of a super-group (supers[si]
    holds groups[group_lo[si]:group_hi[si]], tree.super_groups) take their leaves from one walk
    of the tree for all of them (ranges_within); a group whose H outgrow it walks on its own."""
    counter = work_counter()
    for worker in prange(n_threads):    # each thread takes the next super-group (threads.py)
        cj, cx, lr, lb, runs = candidate_buffers()
        sranges = np.empty((64, 3), np.int64)
        sshifts = np.empty((64, 4))
        ranges = np.empty((64, 3), np.int64)
        shifts = np.empty((64, 4))
        lk = np.empty(512, np.int64)
        lj = np.empty(256, np.int64)
        lx = np.empty((N_ROWS, 256))
        M = np.zeros((6, 3, 3))        # E, Bv, Ba and scratch for the gradient solve
        todo = np.empty(64, np.bool_)
        lo_b = np.empty(64)
        hi_b = np.empty(64)
        iters = np.empty(64, np.int64)
        while True:
            si = take(counter)
            if si >= supers.shape[0]:
                break
            sup = supers[si]
            sradius = 0.0
            any_active = False
            for i in range(tstart[sup], tstart[sup] + tcount[sup]):
                if active[i]:
                    any_active = True
                    sradius = max(sradius, h[i])
            if not any_active:
                continue
            # one walk for the groups inside (their radius is 1.05 times their largest H)
            sranges, sshifts, nsr = gather_ranges(tstart, tcount, first, nchild, tlo, thi, thmax,
                                                  sup, 1.05 * sradius, NOT_SYMMETRIC, period,
                                                  sranges, sshifts)
            for gi in range(group_lo[si], group_hi[si]):
                group = groups[gi]
                s = tstart[group]
                e = s + tcount[group]
                m = e - s
                if m > todo.shape[0]:
                    todo = np.empty(m, np.bool_)
                    lo_b = np.empty(m)
                    hi_b = np.empty(m)
                    iters = np.empty(m, np.int64)
                radius = 0.0
                n_todo = 0
                for i in range(s, e):
                    todo[i - s] = False
                    lo_b[i - s] = 0.0
                    hi_b[i - s] = np.inf
                    iters[i - s] = 0
                    if active[i]:
                        todo[i - s] = True
                        n_todo += 1
                        status[i] = 0
                        radius = max(radius, h[i])
                if n_todo == 0:
                    continue
                radius *= 1.05
                own_walk = False
                while True:
                    # (its reach, ~1.05 H, is too short for skipping boxes to pay)
                    if own_walk:            # beyond the super-group's walk: the group's own
                        cj, cx, nc, exact, lr, lb, runs, _ = collect_candidates(
                            tstart, tcount, first, nchild, tlo, thi, thmax, group, radius,
                            NOT_SYMMETRIC, period, pos, h, cj, cx, gas, lr, lb, runs)
                    else:
                        ranges, shifts, nr = ranges_within(sranges, nsr, tstart, tcount, tlo,
                                                           thi, group, radius, period, ranges,
                                                           shifts)
                        cj, cx, nc, exact, lr, lb, runs, _ = copy_candidates(
                            ranges, shifts, nr, pos, h, cj, cx, gas, lr, lb, runs)
                    need = 0.0
                    for i in range(s, e):
                        k = i - s
                        if not todo[k]:
                            continue
                        H = min(max(h[i], h_min), h_max)
                        R = 0.0
                        nl = 0
                        done = False
                        fresh = False
                        while True:
                            if H > radius:
                                need = max(need, H)
                                break
                            if H > R:
                                R = min(radius, 1.05 * H)
                                if lk.shape[0] < nc:
                                    lk = np.empty(cj.shape[0], np.int64)
                                lj, lx, nl = _local_list(i, R, cj, cx, nc, exact, period, pos,
                                                         mass, x, vel, acc, with_acc, not gas[i],
                                                         lj, lx, lk)
                            if iters[k] == 0:
                                # first try: all sums at once, kept if H is already converged
                                h[i] = H
                                n, dn = _final_sums(i, lx, nl, h, vel, acc, kernel, dim, sigma,
                                                    with_acc, out, with_grad, M)
                            else:
                                n, dn = _number_sums(H, lx, nl, kernel, dim, sigma)
                            N = kappa * H ** dim * n
                            if abs(N - n_ngb) <= tol * n_ngb:
                                done = True
                                fresh = iters[k] == 0
                                break
                            if N < n_ngb:
                                lo_b[k] = max(lo_b[k], H)
                                if H >= h_max:
                                    status[i] = HIT_H_MAX
                                    done = True
                                    break
                            else:
                                hi_b[k] = min(hi_b[k], H)
                                if H <= h_min:
                                    done = True
                                    break
                            iters[k] += 1
                            if iters[k] > max_iter or hi_b[k] - lo_b[k] < 1e-12 * H:
                                status[i] = NOT_CONVERGED
                                done = True
                                break
                            slope = dim + H * dn / n
                            if slope > 0.1 * dim:
                                dln = (math.log(n_ngb) - math.log(N)) / slope
                                dln = min(max(dln, -0.5), 0.5)
                            else:
                                dln = 0.25 if N < n_ngb else -0.25
                            Hn = H * math.exp(dln)
                            if Hn <= lo_b[k] or Hn >= hi_b[k]:
                                if hi_b[k] < np.inf and lo_b[k] > 0.0:
                                    Hn = math.sqrt(lo_b[k] * hi_b[k])
                                elif hi_b[k] < np.inf:
                                    Hn = 0.5 * (lo_b[k] + hi_b[k])
                            H = min(max(Hn, h_min), h_max)
                        h[i] = H
                        if done:
                            todo[k] = False
                            if not fresh:
                                _final_sums(i, lx, nl, h, vel, acc, kernel, dim, sigma, with_acc,
                                            out, with_grad, M)
                    if need == 0.0:
                        break
                    radius = 1.1 * need
                    own_walk = True


@njit(cache=True, inline="always")
def grad_h_factor(H, n, dn_dH, dy_dH, dim):
    """F_i = (H/(d n)) dy/dH / (1 + (H/(d n)) dn/dH); 0 (no correction) if the denominator < 0.1."""
    z = 1.0 + H * dn_dH / (dim * n)
    if z < 0.1:
        return 0.0
    return H * dy_dH / (dim * n) / z
