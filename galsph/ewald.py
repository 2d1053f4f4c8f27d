"""Ewald summation: periodic gravity of a point mass in a cubic box of side L (a reference).

A unit mass at the origin, all its images at n L (n an integer vector) and the uniform
neutralising background of density -1/L^3 (the mean density removed, as periodic cosmological
codes assume) have the potential (Ewald 1921; Hernquist, Bouchet & Suto 1991, ApJS 75, 231)

    phi(x) = -G [ sum_n erfc(alpha r_n) / r_n
                  + (4 pi / L^3) sum_{k != 0} exp(-k^2 / (4 alpha^2)) / k^2 cos(k.x)
                  - pi / (alpha^2 L^3) ],          r_n = |x + n L|,  k = 2 pi m / L,

and the acceleration a = -grad phi

    a(x) = -G [ sum_n (x + n L) / r_n^3 (erfc(alpha r_n) + 2 alpha r_n/sqrt(pi) e^{-alpha^2 r_n^2})
                + (4 pi / L^3) sum_{k != 0} k exp(-k^2 / (4 alpha^2)) / k^2 sin(k.x) ].

The constant pi / (alpha^2 L^3) is the box mean of the real-space sum (the Fourier sum has zero
mean), so phi is the periodic Green's function of  lap phi = 4 pi G (delta_periodic - 1/L^3)
with zero mean over the box; then phi = -G/r + G PSI0/L - (2 pi G / (3 L^3)) r^2 + O(r^4/L^5)
near the origin, PSI0 = 2.8372974794806 (minus the Madelung constant of the simple cubic lattice).
The result does not depend on the splitting parameter alpha (default 2/L): with the default terms
(real-space images |n| <= 4 about the minimum image, Fourier modes |m| <= 4) the neglected terms
are below erfc(6.2) ~ 1e-18 and exp(-pi^2 16/4) ~ 1e-17 of the leading one.

Plain vectorised numpy: a reference for tests, not a solver.  phi and a are singular at the
lattice points x = n L.
"""
from __future__ import annotations

import numpy as np
from scipy.special import erfc

PSI0 = 2.8372974794806      # lim_{x->0} (phi + G/|x|) L / G for the zero-mean convention

_CHUNK = 2048               # points per block of the Fourier sum (bounds [points, modes] arrays)


def minimum_image(dx, L):
    """dx - L rint(dx / L): the periodic copy of dx in [-L/2, L/2]^3 (odd in dx)."""
    dx = np.asarray(dx, dtype=np.float64)
    return dx - L * np.rint(dx / L)


def _lattice(n_max):
    """Integer vectors m with |m| <= n_max, shape [K, 3]."""
    r = np.arange(-n_max, n_max + 1)
    m = np.stack(np.meshgrid(r, r, r, indexing="ij"), axis=-1).reshape(-1, 3)
    return m[np.sum(m * m, axis=1) <= n_max * n_max]


def _half_lattice(n_max):
    """One of each pair (m, -m) of the nonzero vectors with |m| <= n_max (first nonzero
    component positive)."""
    m = _lattice(n_max)
    first = np.where(m[:, 0] != 0, m[:, 0], np.where(m[:, 1] != 0, m[:, 1], m[:, 2]))
    return m[first > 0]


def _real_space(d, L, alpha, n_real):
    """(sum_n erfc(alpha r_n)/r_n,  sum_n (x + nL)/r_n^3 [erfc(alpha r_n) + 2 alpha r_n/sqrt(pi)
    exp(-alpha^2 r_n^2)]) over the images n with |n| <= n_real."""
    pot = np.zeros(d.shape[0])
    acc = np.zeros_like(d)
    for n in _lattice(n_real):
        y = d + L * n
        r = np.sqrt(np.sum(y * y, axis=1))
        e = erfc(alpha * r)
        pot += e / r
        g = (e + 2.0 * alpha / np.sqrt(np.pi) * r * np.exp(-(alpha * r) ** 2)) / r ** 3
        acc += g[:, None] * y
    return pot, acc


def _fourier_space(d, L, alpha, n_fourier):
    """((4 pi/L^3) sum_{k != 0} c_k cos(k.x),  (4 pi/L^3) sum_{k != 0} c_k k sin(k.x)) with
    c_k = exp(-k^2/(4 alpha^2))/k^2, summed as twice the half-space of k (both terms are even
    in k)."""
    k = 2.0 * np.pi / L * _half_lattice(n_fourier)
    k2 = np.sum(k * k, axis=1)
    c = 2.0 * 4.0 * np.pi / L ** 3 * np.exp(-k2 / (4.0 * alpha * alpha)) / k2
    pot = np.empty(d.shape[0])
    acc = np.empty_like(d)
    for s in range(0, d.shape[0], _CHUNK):
        phase = d[s:s + _CHUNK] @ k.T
        pot[s:s + _CHUNK] = np.cos(phase) @ c
        acc[s:s + _CHUNK] = (np.sin(phase) * c) @ k
    return pot, acc


def _ewald(dx, L, alpha, n_real, n_fourier):
    dx = np.asarray(dx, dtype=np.float64)
    d = minimum_image(dx, L).reshape(-1, 3)
    alpha = 2.0 / L if alpha is None else alpha
    p_r, a_r = _real_space(d, L, alpha, n_real)
    p_k, a_k = _fourier_space(d, L, alpha, n_fourier)
    pot = p_r + p_k - np.pi / (alpha * alpha * L ** 3)
    acc = a_r + a_k
    return pot.reshape(dx.shape[:-1]), acc.reshape(dx.shape)


def ewald_acc(dx, L, G=1.0, *, alpha=None, n_real=4, n_fourier=4):
    """Acceleration at the displacements dx [..., 3] from a unit mass at the origin, all its
    periodic images and the neutralising background (module docstring):

        a(x) = -G [ sum_n (x + nL)/r_n^3 (erfc(alpha r_n) + 2 alpha r_n/sqrt(pi) e^{-alpha^2 r_n^2})
                    + (4 pi/L^3) sum_{k != 0} k e^{-k^2/(4 alpha^2)}/k^2 sin(k.x) ].

    `alpha` (default 2/L), `n_real` and `n_fourier` (the largest |n| and |m| = |k| L/(2 pi)
    summed) only set the split and the truncation."""
    return -G * _ewald(dx, L, alpha, n_real, n_fourier)[1]


def ewald_pot(dx, L, G=1.0, *, alpha=None, n_real=4, n_fourier=4):
    """Potential at dx [..., 3] of a unit mass, its periodic images and the neutralising
    background, with the zero-mean convention (its average over the box vanishes):

        phi(x) = -G [ sum_n erfc(alpha r_n)/r_n + (4 pi/L^3) sum_{k != 0} e^{-k^2/(4 alpha^2)}/k^2
                      cos(k.x) - pi/(alpha^2 L^3) ]

    so phi -> -G/|x| + G PSI0/L as x -> 0 (PSI0 = 2.8372974794806); -grad phi = `ewald_acc`."""
    return -G * _ewald(dx, L, alpha, n_real, n_fourier)[0]
