"""Power-of-two timestep bins on an integer timeline, the timestep limiter and its wake-ups.

A timeline spans one segment [t_a, t_a + T] between synchronisation points (the output times):
integer times ti in [0, 2^MAX_DEPTH] map to t(ti) = t_a + T ti / 2^MAX_DEPTH.  A particle in bin b
has the step dt_b = T / 2^b (dti_b = 2^(MAX_DEPTH - b) ticks); its steps begin at multiples of
dti_b, so all bins end together at the segment end and snapshots are synchronised states.

Rules (psph.md §4; GADGET-2 `timestep.c`, SWIFT `timeline.h`, Saitoh & Makino 2009, Durier &
Dalla Vecchia 2012):
  * b_i = smallest b with T / 2^b <= dt_i (the criteria), at least b_min (dt_max);
  * a step may shrink at any of the particle's step boundaries, but grow only by one bin, and only
    where the current integer time is a multiple of the larger step;
  * limiter: b_i >= max_j b_j - 2 over neighbours j (r_ij < max(H_i, H_j)), i.e. no particle steps
    more than 4x longer than a neighbour; inactive particles that violate this after their active
    neighbours took new bins are woken up (their step is cut at the current time, see
    integrator.Integrator._wake).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .threads import take, work_counter
from .tree import (SYMMETRIC, candidate_buffers, collect_candidates, group_boxes, nearest_image,
                   runs_in_reach, separation)

MAX_DEPTH = 56                      # ticks per segment 2^56; bins 0 .. MAX_BIN
MAX_BIN = MAX_DEPTH - 1
TICKS = np.int64(1) << np.int64(MAX_DEPTH)
LIMITER_DELTA = 2                   # largest allowed bin difference between neighbours
SUPER_SIZE = 384                    # particles of a super-group of neighbour_max_bin at most
BLOCK = 1 << 16                     # steps per block of Timeline.bins_for
_DTI = np.left_shift(np.int64(1), MAX_DEPTH - np.arange(MAX_DEPTH + 1, dtype=np.int64))


# Rows of a step-integral table (the `Comoving` service of physics/cosmology.py tabulates
# K(x) = ∫ dt / a^p over x = ln a for these exponents p; integrator.py derives them):
TIME, DRIFT, GRAVITY, HYDRO, ENTROPY, EXTERNAL = range(6)


def kick_powers(gamma: float) -> tuple:
    """The exponents p of ∫ dt / a^p for the rows TIME .. EXTERNAL (integrator.py docstring)."""
    return (0.0, 2.0, 1.0, 3.0 * (gamma - 1.0), 0.5 * (3.0 * gamma - 1.0), -1.0)


@njit(cache=True, inline="always")
def table_value(K, dK, x0, dx, row, x):
    """Cubic Hermite interpolation of K[row] (values K, derivatives dK on the grid x0 + k dx) at x:
    K(x) = h00 K_k + h10 dx K'_k + h01 K_k+1 + h11 dx K'_k+1, t = (x - x_k) / dx."""
    s = (x - x0) / dx
    k = min(max(int(math.floor(s)), 0), K.shape[1] - 2)
    t = s - k
    t1 = 1.0 - t
    return ((1.0 + 2.0 * t) * t1 * t1 * K[row, k] + t * t1 * t1 * dx * dK[row, k]
            + t * t * (3.0 - 2.0 * t) * K[row, k + 1] - t * t * t1 * dx * dK[row, k + 1])


class Timeline:
    """Integer timeline of one segment [t_begin, t_end] of the timeline variable (the time t, or
    x = ln a in comoving runs)."""

    def __init__(self, t_begin: float, t_end: float):
        self.t_begin = float(t_begin)
        self.t_end = float(t_end)
        self.T = self.t_end - self.t_begin
        self._dt = self.T * np.ldexp(1.0, -np.arange(MAX_DEPTH + 1))   # dt_b, b = 0 .. MAX_DEPTH

    def time(self, ti):
        """t(ti) = t_a + T ti / 2^MAX_DEPTH, for an integer or an array of them."""
        if np.ndim(ti) == 0:
            return self.t_end if int(ti) == TICKS else self.t_begin + self.T * (int(ti) / float(TICKS))
        return self.t_begin + self.T * (np.asarray(ti, dtype=np.float64) / float(TICKS))

    def dt(self, bins):
        """dt_b = T / 2^b (looked up: the same bits as T * 2^-b, a tenth of the time)."""
        return self._dt[np.asarray(bins)]

    def bins_for(self, dt, b_min=0):
        """Smallest bin b >= b_min with T / 2^b <= dt (MAX_BIN + 1 where even that is too long):
        b = ceil(log2 r), r = T / dt = f 2^e (1/2 <= f < 1), is e, or e - 1 where f = 1/2.
        Taken in blocks of BLOCK steps, so that its temporaries stay small."""
        dt = np.asarray(dt, dtype=np.float64)
        b = np.empty(dt.shape, np.int32)
        flat_dt, flat_b = dt.reshape(-1), b.reshape(-1)
        for s in range(0, flat_dt.size, BLOCK):
            self._bins_of(flat_dt[s:s + BLOCK], b_min, flat_b[s:s + BLOCK])
        return b

    def _bins_of(self, dt, b_min, b):
        r = np.empty(dt.shape)
        with np.errstate(divide="ignore", invalid="ignore"):
            np.divide(self.T, dt, out=r)
        np.frexp(r, out=(r, b))                         # r: the mantissa f now
        b -= r == 0.5
        b[~(r < 1.0) | (r < 0.0)] = MAX_BIN + 1         # dt = 0, NaN or negative (f: inf, NaN, < 0)
        np.clip(b, b_min, MAX_BIN + 1, out=b)
        np.take(self._dt, b, out=r)                     # dt_b
        b[(b <= MAX_BIN) & (r > dt)] += 1               # r rounded down

    def max_step_bin(self, dt_max: float) -> int:
        """b_min: the largest step T / 2^b not exceeding dt_max."""
        if dt_max <= 0 or dt_max >= self.T:
            return 0
        return int(self.bins_for(np.array([dt_max]))[0])


def dti(bins):
    """Step length in ticks, 2^(MAX_DEPTH - b) (looked up, b = 0 .. MAX_DEPTH)."""
    return _DTI[np.asarray(bins)]


def restrict_growth(b_new, b_old, ti_now):
    """Allow a longer step only one bin at a time and only where ti_now is on its grid."""
    b_up = np.maximum(b_old - 1, 0)
    allowed = np.where(b_up >= aligned_bin(ti_now), b_up, b_old)
    return np.maximum(b_new, allowed)


def aligned_bin(ti_now) -> int:
    """The smallest bin whose steps can begin at ti_now (ti_now a multiple of dti_b):
    MAX_DEPTH minus the trailing zero bits of ti_now, 0 at ti_now = 0."""
    ti_now = int(ti_now)
    return 0 if ti_now == 0 else max(MAX_DEPTH - ((ti_now & -ti_now).bit_length() - 1), 0)


def align_to(bins, ti_now):
    """Smallest b' >= b such that a step of bin b' can begin at ti_now."""
    bins = np.array(bins, dtype=np.int64)
    while True:
        bad = (ti_now % dti(bins)) != 0
        if not np.any(bad):
            return bins
        bins[bad] += 1


@njit(cache=True)
def _group_candidates(tstart, tcount, first, nchild, tlo, thi, thmax, g, pos, h, select, period,
                      gas):
    """Symmetric gas neighbour candidates of the selected particles of group g (nc = 0 if none)."""
    radius = 0.0
    for i in range(tstart[g], tstart[g] + tcount[g]):
        if select[i]:
            radius = max(radius, h[i])
    cj, cx, lr, lb, runs = candidate_buffers()
    if radius == 0.0:
        return cj, cx, 0, True, lr, lb, 0, runs
    cj, cx, nc, exact, lr, lb, runs, nb = collect_candidates(
        tstart, tcount, first, nchild, tlo, thi, thmax, g, radius, SYMMETRIC, period, pos, h, cj,
        cx, gas, lr, lb, runs)
    return cj, cx, nc, exact, lr, lb, nb, runs


@njit(cache=True, parallel=True)
def neighbour_max_bin(tstart, tcount, first, nchild, tlo, thi, thmax, groups, supers, group_lo,
                      group_hi, n_threads, pos, h, bins, select, period, gas, out):
    """out_i = max_j bins_j over neighbours r_ij < max(H_i, H_j), j != i, for selected i (-1 if
    none).  Per super-group (supers[si] holds groups[group_lo[si]:group_hi[si]],
    tree.super_groups) the candidates of its selected particles are collected once with their
    bins; each group takes the boxes in its reach and their largest bin, each particle scans
    the boxes in its own until a neighbour holds that bin (in a region of one bin, the first).
    """
    counter = work_counter()
    for worker in prange(n_threads):    # each thread takes the next super-group (threads.py)
        cj, cx, lr, lb, runs = candidate_buffers()
        cb = np.empty(cj.shape[0], np.int64)
        glr = np.empty((lr.shape[0], 2), np.int64)
        glb = np.empty((lr.shape[0], 7))
        while True:
            si = take(counter)
            if si >= supers.shape[0]:
                break
            sup = supers[si]
            radius = 0.0
            for i in range(tstart[sup], tstart[sup] + tcount[sup]):
                if select[i]:
                    radius = max(radius, h[i])
            if radius == 0.0:
                continue
            cj, cx, nc, exact, lr, lb, runs, nb = collect_candidates(
                tstart, tcount, first, nchild, tlo, thi, thmax, sup, radius, SYMMETRIC, period,
                pos, h, cj, cx, gas, lr, lb, runs)
            if cb.shape[0] < nc:
                cb = np.empty(cj.shape[0], np.int64)
            for k in range(nc):
                cb[k] = bins[cj[k]]
            if glr.shape[0] < nb:
                glr = np.empty((lr.shape[0], 2), np.int64)
                glb = np.empty((lr.shape[0], 7))
            for gi in range(group_lo[si], group_hi[si]):
                g = groups[gi]
                radius = 0.0
                for i in range(tstart[g], tstart[g] + tcount[g]):
                    if select[i]:
                        radius = max(radius, h[i])
                if radius == 0.0:
                    continue
                gnb = group_boxes(lr, lb, nb, tlo[g], thi[g], radius, exact, glr, glb)
                top = np.int64(-1)          # no neighbour of the group has a larger bin
                for b in range(gnb):
                    for k in range(glr[b, 0], glr[b, 1]):
                        top = max(top, cb[k])
                for i in range(tstart[g], tstart[g] + tcount[g]):
                    if not select[i]:
                        continue
                    xi = pos[i, 0]
                    yi = pos[i, 1]
                    zi = pos[i, 2]
                    Hi2 = h[i] * h[i]
                    bmax = np.int64(-1)
                    for j in range(tstart[g], tstart[g] + tcount[g]):   # its own group first
                        if j == i or not gas[j]:
                            continue
                        dx = nearest_image(pos[j, 0] - xi, period[0])
                        dy = nearest_image(pos[j, 1] - yi, period[1])
                        dz = nearest_image(pos[j, 2] - zi, period[2])
                        r2 = dx * dx + dy * dy + dz * dz
                        if r2 < Hi2 or r2 < h[j] * h[j]:
                            bmax = max(bmax, np.int64(bins[j]))
                            if bmax == top:
                                break
                    if bmax == top:                 # (in a region of one bin, the usual case)
                        out[i] = bmax
                        continue
                    nrun = runs_in_reach(glr, glb, gnb, xi, yi, zi, Hi2, True, exact, runs)
                    for q in range(nrun):
                        for k in range(runs[q, 0], runs[q, 1]):
                            dx, dy, dz = separation(cx, k, xi, yi, zi, exact, period)
                            r2 = dx * dx + dy * dy + dz * dz
                            Hj = cx[3, k]
                            if (r2 < Hi2 or r2 < Hj * Hj) and cj[k] != i:
                                bmax = max(bmax, cb[k])
                                if bmax == top:     # (uniform bins: the first neighbour)
                                    break
                        if bmax == top:
                            break
                    out[i] = bmax


@njit(cache=True, parallel=True)
def flag_wakeups(tstart, tcount, first, nchild, tlo, thi, thmax, groups, pos, h, bins, active,
                 period, gas, wake, sources):
    """wake_j = True for inactive j with bins_j < bins_i - LIMITER_DELTA next to a source i
    (sources: active particles, or the subset that can have such neighbours).

    Every writer stores True, so the result does not depend on thread order."""
    for gi in prange(groups.shape[0]):
        g = groups[gi]
        s = tstart[g]
        e = s + tcount[g]
        cj, cx, nc, exact, lr, lb, nb, runs = _group_candidates(tstart, tcount, first, nchild,
                                                                tlo, thi, thmax, g, pos, h,
                                                                sources, period, gas)
        for i in range(s, e):
            if not sources[i]:
                continue
            Hi2 = h[i] * h[i]
            limit = bins[i] - LIMITER_DELTA
            nrun = runs_in_reach(lr, lb, nb, pos[i, 0], pos[i, 1], pos[i, 2], Hi2, True, exact,
                                 runs)
            for q in range(nrun):
                for k in range(runs[q, 0], runs[q, 1]):
                    j = cj[k]
                    if active[j] or bins[j] >= limit:
                        continue
                    dx, dy, dz = separation(cx, k, pos[i, 0], pos[i, 1], pos[i, 2], exact,
                                            period)
                    r2 = dx * dx + dy * dy + dz * dz
                    if r2 < Hi2 or r2 < cx[3, k] * cx[3, k]:
                        wake[j] = True
