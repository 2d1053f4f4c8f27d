"""Initial-condition generators of the validation problems against the set-ups they claim."""
import numpy as np
import pytest

from galsph.ics.flows import kh_profiles, make_kelvin_helmholtz

MCNALLY = dict(rho_in=2.0, rho_out=1.0, v_in=0.5, v_out=-0.5, width=0.025, profile="mcnally",
               P=2.5, amplitude=0.01, mode=2, seed_width=0.0, velocity=[0.0, 0.0], resolution=64)


def _mcnally_paper(y, f1, f2, L=0.025):
    """McNally, Lyra & Passy 2012, eq. 1-4, for rho (f1 = rho_1 = 1, f2 = rho_2 = 2) or v_x."""
    fm = 0.5 * (f1 - f2)
    return np.select([y < 0.25, y < 0.5, y < 0.75],
                     [f1 - fm * np.exp((y - 0.25) / L), f2 + fm * np.exp((0.25 - y) / L),
                      f2 + fm * np.exp((y - 0.75) / L)],
                     f1 - fm * np.exp((0.75 - y) / L))


def test_mcnally_profile_is_the_papers():
    y = np.linspace(0.0, 1.0, 2001, endpoint=False)
    rho, vx = kh_profiles(y, MCNALLY)
    np.testing.assert_allclose(rho, _mcnally_paper(y, 1.0, 2.0), rtol=0, atol=1e-12)
    np.testing.assert_allclose(vx, _mcnally_paper(y, -0.5, 0.5), rtol=0, atol=1e-12)
    # the interfaces carry the mean values, the band centre and the box edge the pure ones
    r, v = kh_profiles(np.array([0.25, 0.5, 0.75, 0.0]), MCNALLY)
    np.testing.assert_allclose(r, [1.5, 2.0, 1.5, 1.0], atol=1e-4)
    np.testing.assert_allclose(v, [0.0, 0.5, 0.0, -0.5], atol=1e-4)


@pytest.mark.parametrize("profile", ["mcnally", "sharp"])
def test_kh_equal_mass_rows_carry_the_density_profile(profile):
    """The mass below y follows the integral of rho(y) to within a fraction of a row (equal
    masses, rows spaced as rho^-1/2); McNally's seed is v_y = amplitude sin(2 pi mode x)."""
    params = MCNALLY | {"profile": profile}
    ctx = {"dim": 2, "box": np.array([1.0, 1.0, 0.0]), "gamma": 5.0 / 3.0, "n_ngb": 20, "seed": 1}
    p = make_kelvin_helmholtz(params, ctx)
    assert np.ptp(p.mass) < 0.05 * p.mass.mean()     # rows of whole particles: a few %
    rows, first = np.unique(p.pos[:, 1], return_inverse=True)
    m_rows = np.bincount(first, weights=p.mass)                  # mass of every row
    mids = 0.5 * (rows[1:] + rows[:-1])                          # between rows: unambiguous
    fine = np.linspace(0.0, 1.0, 200001)
    cum = np.concatenate([[0.0], np.cumsum(kh_profiles(0.5 * (fine[1:] + fine[:-1]),
                                                       params)[0] * np.diff(fine))])
    got = np.cumsum(m_rows)[:-1]                                 # mass below each midpoint
    want = np.interp(mids, fine, cum)
    want += got[0] - want[0]               # the first row may sit anywhere below the first mid
    np.testing.assert_allclose(got, want, rtol=0, atol=0.3 * m_rows.max())
    if profile == "mcnally":                                     # seed over the whole box
        np.testing.assert_allclose(p.vel[:, 1], 0.01 * np.sin(4 * np.pi * p.pos[:, 0]),
                                   atol=1e-12)


def _sph_density_scatter(pos, dim, kernel="cubic", n_ngb=20.0):
    """rms of rho/<rho> - 1 of equal masses at `pos` in the periodic unit box."""
    from galsph import tree as treemod
    from galsph.hydro import Hydro, HydroParams
    from galsph.particles import Particles
    period = np.where(np.arange(3) < dim, 1.0, 0.0)
    n = len(pos)
    p = Particles.gas(pos, np.zeros((n, 3)), np.full(n, 1.0 / n), h=np.full(n, 3.0 / n ** 0.5))
    p.A[:] = 1.0
    p.reorder(treemod.sort_order(p.pos, period))
    hydro = Hydro(HydroParams(scheme="density-entropy", kernel=kernel, dim=dim, n_ngb=n_ngb),
                  period)
    hydro.density(p, treemod.build(p.pos, p.h, period), np.ones(n, np.bool_))
    return float(np.std(p.rho) / np.mean(p.rho))


def test_glass_tile_is_uniform_without_pairs_or_lattice_order():
    from scipy.spatial import cKDTree
    from galsph.ics.glass import tile
    g = tile(2)
    side = 32
    assert g.shape == (side * side, 3) and np.all((g[:, :2] >= 0) & (g[:, :2] < 1))
    rng = np.random.default_rng(5)
    random = np.zeros_like(g)
    random[:, :2] = rng.random((len(g), 2))
    assert _sph_density_scatter(g, 2) < 0.01 < 0.2 < _sph_density_scatter(random, 2)
    d = cKDTree(g[:, :2], boxsize=1.0).query(g[:, :2], 2)[0][:, 1] * side
    assert d.min() > 0.7              # no close pairs (the cubic spline's pairing)
    assert d.std() > 0.015            # not a lattice: nearest-neighbour distances vary


def test_tiled_glass_fills_a_region_at_the_mean_spacing():
    from galsph.ics.glass import tiled
    lo, hi = np.array([0.1, 0.2, 0.0]), np.array([0.9, 0.7, 0.0])
    pts, vol = tiled(lo, hi, 1 / 50, 2)
    assert np.all((pts[:, :2] >= lo[:2]) & (pts[:, :2] < hi[:2])) and np.all(pts[:, 2] == 0)
    assert len(pts) == pytest.approx(0.8 * 0.5 * 50 ** 2, rel=0.02)
    assert vol * len(pts) == pytest.approx(0.4)


def test_glass_relaxation_in_3d():
    from scipy.spatial import cKDTree
    from galsph.ics.glass import relax
    side = 8
    pos = np.zeros((side ** 3, 3))
    pos[:] = np.random.default_rng(2).random((side ** 3, 3))
    out, history = relax(pos, np.ones(3), 3)
    assert history[-1] < 0.01 < 0.2 < history[0]
    d = cKDTree(out, boxsize=1.0).query(out, 2)[0][:, 1] * side
    assert d.min() > 0.6 and np.all((out >= 0) & (out < 1))
