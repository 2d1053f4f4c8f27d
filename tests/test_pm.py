"""Periodic gravity: the Ewald reference and the long-range (PM) part of TreePM against it."""
import numpy as np
import pytest
from numba import njit
from scipy.integrate import quad
from scipy.special import erf, erfc

from galsph import pm
from galsph.ewald import PSI0, ewald_acc, ewald_pot, minimum_image

L = 1.0


# ----------------------------------------------------------------------------- Ewald reference

def _points(n, seed=1):
    rng = np.random.default_rng(seed)
    return np.vstack([rng.uniform(-0.5, 0.5, (n, 3)), 0.01 * rng.standard_normal((n // 10, 3))])


def test_ewald_independent_of_split_and_truncation():
    """Different alpha (a different real/Fourier split) and more terms give the same sums."""
    x = _points(1000)
    a0, p0 = ewald_acc(x, L), ewald_pot(x, L)
    for kw in [dict(n_real=6, n_fourier=6), dict(alpha=1.5, n_real=5, n_fourier=3),
               dict(alpha=3.0, n_real=3, n_fourier=6)]:
        a, p = ewald_acc(x, L, **kw), ewald_pot(x, L, **kw)
        assert np.max(np.linalg.norm(a - a0, axis=1) / np.linalg.norm(a0, axis=1)) < 1e-10, kw
        assert np.max(np.abs(p - p0) / np.abs(p0)) < 1e-10, kw
    # the comparison can see an under-converged sum
    a = ewald_acc(x, L, n_real=1, n_fourier=1)
    assert np.max(np.linalg.norm(a - a0, axis=1) / np.linalg.norm(a0, axis=1)) > 1e-6


def test_ewald_symmetries():
    x = _points(500)
    a, p = ewald_acc(x, L), ewald_pot(x, L)
    scale = np.linalg.norm(a, axis=1)
    assert np.max(np.linalg.norm(ewald_acc(-x, L) + a, axis=1) / scale) < 1e-12
    assert np.allclose(ewald_pot(-x, L), p, rtol=1e-12, atol=0)
    # periodic in every direction
    shift = np.array([1.0, -2.0, 3.0]) * L
    assert np.max(np.linalg.norm(ewald_acc(x + shift, L) - a, axis=1) / scale) < 1e-10
    # faces, edges and the corner of the cell around the mass: zero force by symmetry
    half = 0.5 * L
    sym = np.array([[half, 0, 0], [0, half, 0], [0, 0, -half], [half, half, 0], [half, 0, half],
                    [half, half, half], [-half, half, -half]])
    assert np.max(np.abs(ewald_acc(sym, L))) < 1e-12
    # units: a(x L) = G a(x) / L^2, phi(x L) = G phi(x) / L
    assert np.allclose(ewald_acc(3.0 * x[:50], 3.0, G=2.0), 2.0 / 9.0 * a[:50], rtol=1e-10)
    assert np.allclose(ewald_pot(3.0 * x[:50], 3.0, G=2.0), 2.0 / 3.0 * p[:50], rtol=1e-10)


def test_ewald_tends_to_newton_plus_background_at_small_separation():
    """Near the mass a = -G x/r^3 + (4 pi G / 3 L^3) x + O(r^3): the cubic images add no tidal
    field and the background pulls outwards; |a - a_Newton| / |a_Newton| = (4 pi / 3) (r/L)^3."""
    rng = np.random.default_rng(3)
    u = rng.standard_normal((200, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    for r in [1e-3, 1e-2, 0.05]:
        x = r * u
        a = ewald_acc(x, L)
        newton = -x / r ** 3
        rel = np.linalg.norm(a - newton, axis=1) / np.linalg.norm(newton, axis=1)
        assert np.allclose(rel, 4 * np.pi / 3 * r ** 3, rtol=4 * r * r + 1e-6), r
        # the correction is +(4 pi/3) x (outwards); the next order is (r/L)^2 smaller
        bg = 4 * np.pi / 3 * x
        dev = np.linalg.norm(a - newton - bg, axis=1) / np.linalg.norm(bg, axis=1)
        assert np.max(dev) < 4 * r * r + 1e-6, r


def test_ewald_potential_constant_and_zero_mean():
    """phi -> -G/r + G PSI0/L - (2 pi G / 3 L^3) r^2 (PSI0 = 2.8372975, the simple cubic lattice
    constant of the zero-mean convention) and the box mean of phi vanishes."""
    rng = np.random.default_rng(4)
    u = rng.standard_normal((50, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    for r in [1e-3, 1e-2]:
        p = ewald_pot(r * u, L)
        assert np.allclose(p + 1.0 / r, PSI0 - 2 * np.pi / 3 * r * r, rtol=0,
                           atol=1e-10 + 5 * r ** 4)
    assert PSI0 == pytest.approx(2.8372975, abs=1e-7)
    # mean: phi + erfc(b r)/r is smooth, and erfc(b r)/r integrates to pi / b^2 (b L = 10, so the
    # box faces see erfc(5) ~ 1e-12); the trapezoid rule on a periodic grid converges fast
    n = 32
    g = (np.arange(n) + 0.5) / n - 0.5
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3) * L
    b = 10.0 / L
    r = np.linalg.norm(x, axis=1)
    mean = np.mean(ewald_pot(x, L) + erfc(b * r) / r) - np.pi / (b * b * L ** 3)
    assert abs(mean) < 1e-8


def test_ewald_potential_gradient_is_minus_acceleration():
    x = _points(300, seed=5)
    x = x[np.linalg.norm(x, axis=1) > 0.05]
    eps = 1e-5
    grad = np.empty_like(x)
    for d in range(3):
        e = np.zeros(3)
        e[d] = eps
        grad[:, d] = (ewald_pot(x + e, L) - ewald_pot(x - e, L)) / (2 * eps)
    a = ewald_acc(x, L)
    assert np.max(np.linalg.norm(grad + a, axis=1) / np.linalg.norm(a, axis=1)) < 1e-7


# ----------------------------------------------------------------------------- TreePM split

def test_split_constants():
    assert (pm.ASMTH, pm.RCUT) == (1.25, 4.5)
    r_s, r_cut = pm.default_split(2.0, 64)
    assert r_s == pytest.approx(1.25 * 2.0 / 64) and r_cut == pytest.approx(4.5 * r_s)


def test_short_range_factors():
    r_s = 0.3
    assert pm.short_range_factors(1e-12, r_s) == pytest.approx((1.0, 1.0), abs=1e-11)
    for r in [0.05, 0.3, 0.6, 1.0, 4.5 * r_s, 3.0]:
        ff, fp = pm.short_range_factors(r, r_s)
        assert fp == pytest.approx(erfc(r / (2 * r_s)), rel=1e-14)
        # force factor from the potential factor: f_force = -r^2 d/dr (f_pot / r)
        h = 1e-6 * r
        dp = (pm.short_range_factors(r + h, r_s)[1] / (r + h)
              - pm.short_range_factors(r - h, r_s)[1] / (r - h)) / (2 * h)
        assert ff == pytest.approx(-r * r * dp, rel=1e-7, abs=1e-12)
        # the complement is the transform of the mesh's Green's function
        # 4 pi exp(-k^2 r_s^2) / k^2:  (2/pi) int exp(-k^2 r_s^2) sin(k r) / (k r) dk
        lr = 2 / np.pi * quad(lambda k: np.exp(-(k * r_s) ** 2) * np.sinc(k * r / np.pi), 0,
                              12 / r_s, limit=400)[0]
        assert (1 - fp) / r == pytest.approx(lr, rel=1e-8)
        assert 1 - fp == pytest.approx(erf(r / (2 * r_s)), rel=1e-13)
    ff, fp = pm.short_range_factors(pm.RCUT * r_s, r_s)
    assert 0.017 < ff < 0.018 and 0.0014 < fp < 0.0015     # what a cut-off at r_cut drops


@njit
def _short_range(d, r_s):
    """Short-range acceleration and potential at the displacements d from a unit mass."""
    n = d.shape[0]
    acc = np.empty((n, 3))
    pot = np.empty(n)
    for i in range(n):
        r = np.sqrt(d[i, 0] ** 2 + d[i, 1] ** 2 + d[i, 2] ** 2)
        ff, fp = pm.short_range_factors(r, r_s)
        for a in range(3):
            acc[i, a] = -ff * d[i, a] / r ** 3
        pot[i] = -fp / r
    return acc, pot


BANDS = [(0.02, 0.05), (0.05, 0.1), (0.1, 0.2), (0.2, 0.3), (0.3, 0.4), (0.4, 0.5)]


def _pair_errors(interlace, n_mesh=64, n_src=4, n_test=3000, seed=7):
    """PM + short-range (minimum image, r_cut < L/2 so the other images add < erfc(25)) against
    Ewald for a unit mass at random positions and massless test particles at separations
    uniform in [0.02, 0.5] L along random directions.  Returns (r, force error, potential error
    in units of G/r)."""
    rng = np.random.default_rng(seed)
    r_s = pm.ASMTH * L / n_mesh
    out = []
    for _ in range(n_src):
        src = rng.random(3) * L
        r = rng.uniform(0.02, 0.5, n_test) * L
        u = rng.standard_normal((n_test, 3))
        u /= np.linalg.norm(u, axis=1)[:, None]
        pos = np.vstack([src, src + r[:, None] * u]) % L
        mass = np.zeros(n_test + 1)
        mass[0] = 1.0
        acc, pot = pm.pm_accelerations(pos, mass, L, n_mesh, r_s, interlace=interlace)
        d = minimum_image(pos[1:] - pos[0], L)
        a_s, p_s = _short_range(d, r_s)
        a = acc[1:] + a_s
        # mesh + short range = zero-mean Ewald - the box mean of the short-range part
        p = pot[1:] + p_s + 4 * np.pi * r_s ** 2 / L ** 3
        a_e, p_e = ewald_acc(d, L), ewald_pot(d, L)
        rd = np.linalg.norm(d, axis=1)
        out.append((rd, np.linalg.norm(a - a_e, axis=1) / np.linalg.norm(a_e, axis=1),
                    np.abs(p - p_e) * rd))
    return [np.concatenate(c) for c in zip(*out)]


def test_pm_plus_short_range_matches_ewald():
    r, err, perr = _pair_errors(interlace=True)
    assert np.percentile(err, 99) < 0.01
    assert np.median(err) < 1e-3
    for lo, hi in BANDS:
        s = (r >= lo) & (r < hi)
        assert np.percentile(err[s], 99) < 0.01, (lo, hi)
    assert np.percentile(perr, 99) < 5e-3
    far = r > 0.3      # absolute error in G/L below the constant 4 pi r_s^2 / L^3 = 4.8e-3
    assert np.max(perr[far] / r[far]) < 2e-3


def test_single_cic_mesh_is_coarser_than_interlaced():
    """One CIC mesh (GADGET-2's scheme, here with the spectral gradient) has ~4 times the
    interlaced error: 99th percentile ~2 % with ASMTH = 1.25."""
    r, err, _ = _pair_errors(interlace=False, n_src=2)
    assert np.percentile(err, 99) < 0.025
    assert np.median(err) < 2e-3


@pytest.mark.parametrize("interlace", [True, False])
def test_single_particle_feels_nothing_from_itself(interlace):
    pos = np.array([[0.123, 0.877, 0.5004]]) * L
    acc, pot = pm.pm_accelerations(pos, [2.0], L, 32, interlace=interlace)
    scale = 2.0 / (L / 32)
    assert np.max(np.abs(acc)) < 1e-12 * scale / (L / 32)
    assert abs(pot[0]) < 1e-12 * scale


@pytest.mark.parametrize("offset", [0.0, 0.37])
def test_uniform_lattice_feels_no_force(offset):
    n_side, n_mesh = 16, 32
    g = (np.arange(n_side) + offset) * L / n_side
    pos = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    pos = (pos + np.array([0.0, 0.11, 0.23]) * L / n_side) % L
    m = 1.0 / len(pos)
    h = L / n_mesh
    for interlace in (True, False):
        acc, _ = pm.pm_accelerations(pos, m, L, n_mesh, interlace=interlace)
        assert np.max(np.linalg.norm(acc, axis=1)) < 1e-6 * m / h ** 2


@pytest.mark.parametrize("interlace", [True, False])
def test_momentum_is_conserved(interlace):
    rng = np.random.default_rng(11)
    n = 4000
    pos = np.vstack([rng.random((n // 2, 3)), 0.5 + 0.05 * rng.standard_normal((n // 2, 3))]) * L
    mass = rng.uniform(0.5, 2.0, n) / n
    acc, pot = pm.pm_accelerations(pos, mass, L, 32, G=3.0, interlace=interlace)
    f = mass[:, None] * acc
    assert np.linalg.norm(f.sum(axis=0)) < 1e-10 * np.sum(np.linalg.norm(f, axis=1))
    # the pair force and pair potential are symmetric: two particles, any positions
    pos2 = np.array([[0.1, 0.2, 0.3], [0.71, 0.45, 0.93]]) * L
    m2 = np.array([1.0, 0.25])
    a2, p2 = pm.pm_accelerations(pos2, m2, L, 32, interlace=interlace)
    assert np.allclose(m2[0] * a2[0], -m2[1] * a2[1], rtol=1e-10, atol=0)
    assert p2[0] / m2[1] == pytest.approx(p2[1] / m2[0], rel=1e-10)


def test_pm_units_and_wrapping():
    rng = np.random.default_rng(12)
    pos = rng.random((200, 3))
    mass = rng.random(200)
    a1, p1 = pm.pm_accelerations(pos, mass, 1.0, 16)
    a2, p2 = pm.pm_accelerations(3.0 * pos + np.array([3.0, -6.0, 0.0]), 2.0 * mass, 3.0, 16,
                                 G=0.5)
    # a ~ G M / L^2, phi ~ G M / L with r_s = ASMTH L / n_mesh scaling with L
    assert np.allclose(a2, a1 / 9.0, rtol=1e-9, atol=1e-12 * np.abs(a1).max())
    assert np.allclose(p2, p1 / 3.0, rtol=1e-9, atol=1e-12 * np.abs(p1).max())
