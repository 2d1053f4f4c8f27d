"""SPH kernels in the support-radius convention: W(r, H) = sigma_d w(q) / H^d, q = r/H, W = 0 for q >= 1.

Kernels are selected by an integer id (numba-friendly); `KERNELS` maps config names to ids.
Derivatives: dW/dr = sigma_d w'(q) / H^(d+1);  dW/dH = -sigma_d [d w(q) + q w'(q)] / H^(d+1).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

CUBIC, QUINTIC, WENDLAND_C2, WENDLAND_C4 = 0, 1, 2, 3
KERNELS = {"cubic": CUBIC, "quintic": QUINTIC, "wendland_c2": WENDLAND_C2, "wendland_c4": WENDLAND_C4}

# SIGMA[kernel, d-1]: normalisation so that the integral of sigma w(|u|) d^d u over the unit ball is 1.
SIGMA = np.array([
    [4.0 / 3.0, 40.0 / (7.0 * math.pi), 8.0 / math.pi],                     # cubic M4
    [243.0 / 40.0, 15309.0 / (478.0 * math.pi), 2187.0 / (40.0 * math.pi)],  # quintic M6
    [5.0 / 4.0, 7.0 / math.pi, 21.0 / (2.0 * math.pi)],                      # Wendland C2
    [3.0 / 2.0, 9.0 / math.pi, 495.0 / (32.0 * math.pi)],                    # Wendland C4
])

# Floating-point contract for the hot loops: reassociation and fused multiply-add (so sums
# vectorise), but no assumptions about inf/NaN (the h-solve uses inf brackets; NaN checks stay valid).
FASTMATH = {"reassoc", "contract", "nsz", "arcp"}

# volume of the unit ball kappa_d, d = 1, 2, 3
KAPPA = np.array([2.0, math.pi, 4.0 * math.pi / 3.0])


@njit(cache=True, inline="always")
def w_and_dw(q, kernel, dim):
    """Dimensionless kernel shape w(q) and dw/dq (unnormalised; both 0 for q >= 1).

    Branch-free for a given kernel (q is clamped to 1, where every shape and its slope
    vanish), so that the pair loops calling it vectorise."""
    q = min(q, 1.0)
    if kernel == CUBIC:
        # 2 (1-q)^3 - 8 (1/2-q)_+^3 equals 1 - 6q^2 + 6q^3 for q < 1/2
        t1 = 1.0 - q
        t2 = max(0.5 - q, 0.0)
        return 2.0 * t1 * t1 * t1 - 8.0 * t2 * t2 * t2, -6.0 * t1 * t1 + 24.0 * t2 * t2
    if kernel == QUINTIC:
        t1 = 1.0 - q
        t2 = max(2.0 / 3.0 - q, 0.0)
        t3 = max(1.0 / 3.0 - q, 0.0)
        t1s = t1 * t1
        t2s = t2 * t2
        t3s = t3 * t3
        w = t1s * t1s * t1 - 6.0 * t2s * t2s * t2 + 15.0 * t3s * t3s * t3
        dw = -5.0 * t1s * t1s + 30.0 * t2s * t2s - 75.0 * t3s * t3s
        return w, dw
    t = 1.0 - q
    if kernel == WENDLAND_C2:
        if dim == 1:
            return t * t * t * (1.0 + 3.0 * q), -12.0 * q * t * t
        t3 = t * t * t
        return t3 * t * (1.0 + 4.0 * q), -20.0 * q * t3
    # Wendland C4
    if dim == 1:
        t4 = t * t * t * t
        return t4 * t * (1.0 + 5.0 * q + 8.0 * q * q), -14.0 * q * t4 * (1.0 + 4.0 * q)
    t5 = t * t * t * t * t
    return t5 * t * (1.0 + 6.0 * q + 35.0 / 3.0 * q * q), -56.0 / 3.0 * q * t5 * (1.0 + 5.0 * q)


@njit(cache=True, inline="always")
def kernel_all(r, H, kernel, dim, sigma):
    """(W, dW/dr, dW/dH) at distance r for support radius H."""
    hinv = 1.0 / H
    q = r * hinv
    w, dw = w_and_dw(q, kernel, dim)
    hd = sigma * hinv ** dim
    return hd * w, hd * hinv * dw, -hd * hinv * (dim * w + q * dw)


def sigma(kernel: int, dim: int) -> float:
    return float(SIGMA[kernel, dim - 1])


def kappa(dim: int) -> float:
    return float(KAPPA[dim - 1])


@njit(cache=True)
def kernel_values(r, H, kernel, dim, sigma):
    """Vectorised (W, dW/dr, dW/dH) for arrays r (for tests and analysis)."""
    n = r.shape[0]
    W = np.empty(n)
    dWdr = np.empty(n)
    dWdH = np.empty(n)
    for i in range(n):
        W[i], dWdr[i], dWdH[i] = kernel_all(r[i], H, kernel, dim, sigma)
    return W, dWdr, dWdH
