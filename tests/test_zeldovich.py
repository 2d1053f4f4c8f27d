"""The Zel'dovich pancake: the exact solution before the caustic (galsph/exact/zeldovich.py)
and the initial conditions made from it (galsph/ics/pancake.py; galaxy_physics.md §C.6)."""
import numpy as np
import pytest
from scipy import constants
from scipy.integrate import quad

from galsph.config import parse_section
from galsph.exact import zeldovich as zel
from galsph.ics import PROBLEMS
from galsph.ics import pancake as cosmo
from galsph.ics.lattice import support_radius
from galsph.units import G_CODE, u_from_temperature

L = 64000.0                 # kpc/h, one wavelength
K = 2 * np.pi / L
H0 = 0.1                    # (km/s)/(kpc/h)


# ----------------------------------------------------------------------------- exact solution

def test_closed_form_values_at_half_the_caustic_amplitude():
    """z_c = 1, z = 3: D = 1/2.  The numbers are the §C.6 formulas evaluated by hand."""
    z, zc = 3.0, 1.0
    q = np.array([0.0, L / 4, -L / 4, L / 2, L / 8])
    np.testing.assert_allclose(zel.comoving_position(q, z, zc, L),
                               [0.0, L / 4 - 0.5 / K, -L / 4 + 0.5 / K, L / 2,
                                L / 8 - 0.5 * np.sqrt(0.5) / K], rtol=1e-14, atol=1e-10)
    # peak at the plane (1/(1 - D)), trough half a wavelength away (1/(1 + D))
    np.testing.assert_allclose(zel.density(q, z, zc, L),
                               [2.0, 1.0, 1.0, 2.0 / 3.0, 1.0 / (1.0 - 0.5 * np.sqrt(0.5))],
                               rtol=1e-14)
    # infall towards the plane: v = -H0 (1 + z_c)/sqrt(1 + z) sin(kq)/k = -0.1 sin(kq)/k
    np.testing.assert_allclose(zel.peculiar_velocity(q, z, zc, L, H0),
                               [0.0, -0.1 / K, 0.1 / K, 0.0, -0.1 * np.sqrt(0.5) / K],
                               rtol=1e-14, atol=1e-10)
    assert zel.peculiar_velocity(L / 4, z, zc, L) == pytest.approx(-1018.5916357881301, rel=1e-12)
    # mean density (q = L/4) at z = 3 after z_i = 100: T_i (4/101)^2, and (2)^(2/3) at the plane
    T = zel.temperature(q[:2], z, zc, L, T_i=100.0, z_i=100.0)
    np.testing.assert_allclose(T, 100.0 * (4.0 / 101.0) ** 2 * np.array([2 ** (2 / 3), 1.0]),
                               rtol=1e-14)


@pytest.mark.parametrize("z", [100.0, 10.0, 2.0, 1.05, 1.0 + 1e-6])
def test_inversion_round_trip(z):
    """q(x(q)) = q to 1e-12 lambda over several wavelengths, up to just before the caustic;
    x(q(x)) = x for any x."""
    q = np.linspace(-2.5 * L, 2.5 * L, 20001)
    x = zel.comoving_position(q, z, 1.0, L)
    assert np.all(np.diff(x) > 0)                               # monotonic before z_c
    back = zel.lagrangian_coordinate(x, z, 1.0, L)
    tol = 1e-12 if z > 1.01 else 1e-9      # at D = 1 - 5e-7, q at the plane is ill-conditioned
    np.testing.assert_allclose(back, q, rtol=0, atol=tol * L)
    xs = np.random.default_rng(4).uniform(-3 * L, 3 * L, 5000)
    np.testing.assert_allclose(zel.comoving_position(zel.lagrangian_coordinate(xs, z, 1.0, L),
                                                     z, 1.0, L), xs, rtol=0, atol=1e-12 * L)


@pytest.mark.parametrize("z", [50.0, 3.0, 1.2])
def test_mass_conservation(z):
    """The integral of rho(x) over one wavelength is rho_bar lambda, and the mass between two
    Lagrangian points is rho_bar (q2 - q1) (rho at x from the inversion)."""
    rho = lambda x: zel.density(zel.lagrangian_coordinate(np.atleast_1d(x), z, 1.0, L),
                                z, 1.0, L)[0]
    total = quad(rho, -L / 2, L / 2, points=[0.0], epsabs=0, epsrel=1e-12, limit=200)[0]
    assert total == pytest.approx(L, rel=1e-10)
    for q1, q2 in [(-0.3 * L, 0.05 * L), (0.1 * L, 0.45 * L), (-0.02 * L, 0.01 * L)]:
        x1, x2 = zel.comoving_position(np.array([q1, q2]), z, 1.0, L)
        m = quad(rho, x1, x2, epsabs=0, epsrel=1e-12, limit=200)[0]
        assert m == pytest.approx(q2 - q1, rel=1e-10)


def test_velocity_is_a_times_the_time_derivative_of_x():
    """EdS: a = (t/t0)^(2/3), t0 = 2/(3 H0); v_pec = a dx/dt at fixed q (central differences)."""
    t0 = 2.0 / (3.0 * H0)
    q = np.linspace(-L / 2, L / 2, 65)
    for z in (100.0, 20.0, 4.0, 1.3):
        a = 1.0 / (1.0 + z)
        t = t0 * a ** 1.5
        dt = 1e-5 * t
        z_of = lambda tt: (tt / t0) ** (-2.0 / 3.0) - 1.0
        dxdt = (zel.comoving_position(q, z_of(t + dt), 1.0, L)
                - zel.comoving_position(q, z_of(t - dt), 1.0, L)) / (2 * dt)
        v = zel.peculiar_velocity(q, z, 1.0, L, H0)
        np.testing.assert_allclose(a * dxdt, v, rtol=1e-7, atol=1e-7 * np.abs(v).max())
        assert np.abs(v).max() > 0


def test_temperature_is_adiabatic():
    """T / rho_phys^(gamma-1) is one constant for all q and z (rho_phys = rho (1+z)^3, uniform
    entropy), T = T_i (rho/rho_bar)^(2/3) at z_i, and T_i at z_i at the mean density."""
    q = np.linspace(-L / 2, L / 2, 101)
    zi = 100.0
    for gamma in (5.0 / 3.0, 1.4):
        g1 = gamma - 1.0
        ratios = []
        for z in (zi, 30.0, 5.0, 1.1):
            T = zel.temperature(q, z, 1.0, L, T_i=100.0, z_i=zi, gamma=gamma)
            rho_phys = zel.density(q, z, 1.0, L) * (1.0 + z) ** 3
            ratios.append(T / rho_phys ** g1)
        ratios = np.concatenate(ratios)
        np.testing.assert_allclose(ratios, 100.0 / (1.0 + zi) ** (3 * g1), rtol=1e-13)
    np.testing.assert_allclose(zel.temperature(q, zi, 1.0, L, 100.0, zi),
                               100.0 * zel.density(q, zi, 1.0, L) ** (2 / 3), rtol=1e-14)
    assert zel.temperature(L / 4, zi, 1.0, L, 100.0, zi) == pytest.approx(100.0, rel=1e-14)
    # gas at the mean density cools as (1+z)^2: 100 K at z = 100 -> 100 (5/101)^2 at z = 4
    assert zel.temperature(L / 4, 4.0, 1.0, L, 100.0, zi) == pytest.approx(
        100.0 * (5.0 / 101.0) ** 2, rel=1e-14)


def test_profile_on_eulerian_positions():
    x = np.linspace(-L / 2, L / 2, 257)
    prof = zel.pancake_profile(x, 2.0, 1.0, L, T_i=100.0, z_i=100.0)
    np.testing.assert_allclose(zel.comoving_position(prof["q"], 2.0, 1.0, L), x, atol=1e-12 * L)
    np.testing.assert_allclose(prof["rho"], zel.density(prof["q"], 2.0, 1.0, L), rtol=1e-15)
    assert prof["rho"][128] == pytest.approx(3.0, rel=1e-12)           # 1/(1 - 2/3) at x = 0
    assert np.all(prof["v"][x > 0] < 0) and np.all(prof["v"][x < 0] > 0)
    assert np.argmax(prof["T"]) == 128


@pytest.mark.parametrize("fn", [zel.comoving_position, zel.density, zel.peculiar_velocity,
                                zel.temperature, zel.lagrangian_coordinate, zel.pancake_profile])
@pytest.mark.parametrize("z", [1.0, 0.5, 0.0])
def test_no_solution_after_the_caustic(fn, z):
    with pytest.raises(ValueError, match="caustic"):
        fn(np.array([0.1 * L]), z, 1.0, L)


# ----------------------------------------------------------------------------- initial conditions

A_BEGIN = 1.0 / 101.0       # z_i = 100


def _ctx(**kw):
    ctx = dict(dim=3, box=np.full(3, L), periodic=True, gamma=5.0 / 3.0, n_ngb=48.0, seed=1,
               a_begin=A_BEGIN, Omega0=1.0, OmegaLambda=0.0, OmegaBaryon=0.1, HubbleParam=1.0,
               H0=H0, G=G_CODE)
    return ctx | kw


def _params(**kw):
    return parse_section(kw, cosmo.SCHEMA, "config.toml", "ics")


def _make(params=None, **ctx):
    return cosmo.make_zeldovich_pancake(params or _params(resolution=16), _ctx(**ctx))


def test_registered_with_the_documented_defaults():
    schema, make = PROBLEMS["zeldovich_pancake"]
    assert make is cosmo.make_zeldovich_pancake
    p = parse_section({"problem": "zeldovich_pancake"}, schema, "config.toml", "ics")
    assert p == {"problem": "zeldovich_pancake", "z_caustic": 1.0, "T_initial": 100.0,
                 "resolution": 32, "lattice": "cubic", "dark_matter": True,
                 "mean_molecular_weight": 1.22}


def test_critical_density_is_the_references():
    """rho_crit = 3 H0^2/(8 pi G) = 277.5 h^2 Msun/kpc^3 = 2.775e-8 code units (§C.4)."""
    assert cosmo.critical_density(H0, G_CODE) == pytest.approx(2.775e-8, rel=5e-4)
    assert cosmo.critical_density(H0, G_CODE) == pytest.approx(3 * 0.01 / (8 * np.pi * 43007.1),
                                                               rel=1e-4)


def _lagrangian(p, species, z_i=100.0, z_c=1.0):
    """Lagrangian box coordinates of the particles, from inverting their x."""
    sel = p.ptype == species
    q = p.pos[sel].copy()
    q[:, 0] = zel.lagrangian_coordinate(p.pos[sel, 0] - L / 2, z_i, z_c, L) + L / 2
    return sel, q


def _on_lattice(q, n, offset):
    """Cell indices of q on the lattice (i + offset) L/n, asserting it is one (mod L)."""
    cell = q / (L / n) - offset
    idx = np.rint(cell)
    np.testing.assert_allclose(cell, idx, rtol=0, atol=1e-9)
    return np.mod(idx.astype(np.int64), n)


@pytest.mark.parametrize("z_c", [1.0, 9.0])
def test_particles_sit_at_their_zeldovich_positions_with_the_exact_velocities(z_c):
    n = 16
    p = _make(_params(resolution=n, z_caustic=z_c))
    assert p.n == 2 * n ** 3
    assert np.all(p.ptype[:n ** 3] == 0) and np.all(p.ptype[n ** 3:] == 1)    # gas first
    assert np.array_equal(np.sort(p.ids), np.arange(1, 2 * n ** 3 + 1))
    assert np.all((p.pos >= 0) & (p.pos < L))
    for species, offset in ((0, 0.5), (1, 0.0)):       # gas: cell centres, DM: corners
        sel, q = _lagrangian(p, species, z_c=z_c)
        idx = _on_lattice(q, n, offset)
        flat = (idx[:, 0] * n + idx[:, 1]) * n + idx[:, 2]
        assert np.array_equal(np.sort(flat), np.arange(n ** 3))          # every cell once
        qx = q[:, 0] - L / 2
        x = np.mod(L / 2 + zel.comoving_position(qx, 100.0, z_c, L), L)
        np.testing.assert_allclose(p.pos[sel, 0], x, rtol=0, atol=1e-9 * L)
        np.testing.assert_allclose(p.vel[sel, 0], zel.peculiar_velocity(qx, 100.0, z_c, L, H0),
                                   rtol=1e-12, atol=1e-12)
        assert np.all(p.vel[sel, 1:] == 0)
    # the velocities at their largest: H0 (1 + z_c)/sqrt(101) L/(2 pi) times sin of the
    # lattice point nearest to a quarter wavelength
    vmax = H0 * (1 + z_c) / np.sqrt(101.0) / K
    assert np.abs(p.vel[:, 0]).max() == pytest.approx(vmax, rel=2e-2)
    # closed form at the pancake plane, the box centre: the two gas planes at q = +-dx/2 are
    # 2 (dx/2 - D sin(k dx/2)/k) apart, D = (1 + z_c)/101, and fall in at H0 (1 + z_c)/sqrt(101)
    # sin(k dx/2)/k
    dx, D = L / n, (1 + z_c) / 101.0
    planes = np.unique(np.round(p.pos[p.ptype == 0, 0], 6))
    inner = planes[np.argsort(np.abs(planes - L / 2))[:2]]
    np.testing.assert_allclose(np.sort(inner - L / 2),
                               [-dx / 2 + D * np.sin(K * dx / 2) / K,
                                dx / 2 - D * np.sin(K * dx / 2) / K], rtol=1e-9)
    near = np.abs(p.pos[:, 0] - inner[1]) < 1e-6
    np.testing.assert_allclose(p.vel[near & (p.ptype == 0), 0],
                               -H0 * (1 + z_c) / np.sqrt(101.0) * np.sin(K * dx / 2) / K,
                               rtol=1e-9)


def test_masses_from_the_critical_density():
    rho_crit = 3 * H0 ** 2 / (8 * np.pi * G_CODE)
    for ob in (0.1, 0.17):
        p = _make(OmegaBaryon=ob)
        gas = p.ptype == 0
        assert p.mass[gas].sum() == pytest.approx(ob * rho_crit * L ** 3, rel=1e-12)
        assert p.mass[~gas].sum() == pytest.approx((1 - ob) * rho_crit * L ** 3, rel=1e-12)
        assert np.ptp(p.mass[gas]) == 0 and np.ptp(p.mass[~gas]) == 0
    only_gas = _make(_params(resolution=16, dark_matter=False), OmegaBaryon=1.0)
    assert np.all(only_gas.ptype == 0) and only_gas.n == 16 ** 3
    assert only_gas.mass.sum() == pytest.approx(rho_crit * L ** 3, rel=1e-12)


def test_internal_energy_and_support_radius_follow_the_local_density():
    p = _make(_params(resolution=16, T_initial=250.0, mean_molecular_weight=1.0))
    gas = p.ptype == 0
    _, q = _lagrangian(p, 0)
    rho = zel.density(q[:, 0] - L / 2, 100.0, 1.0, L)
    assert rho.min() < 0.985 and rho.max() > 1.015          # the wave is resolved
    u = u_from_temperature(250.0 * 1.0, 1.0, 5.0 / 3.0) * rho ** (2.0 / 3.0)
    np.testing.assert_allclose(p.extra["u"][gas], u, rtol=1e-12)
    assert np.all(p.extra["u"][~gas] == 0)
    # u = k_B T / ((gamma - 1) mu m_H), physical (km/s)^2, independently of unyt
    # (m_H: 1.00794 u, the standard atomic weight of hydrogen, which unyt's mh is)
    m_h = 1.00794 * constants.atomic_mass
    u250 = constants.k * 250.0 / (2.0 / 3.0 * 1.22 * m_h) / 1e6
    assert u_from_temperature(250.0, 1.22, 5.0 / 3.0) == pytest.approx(u250, rel=1e-5)
    n_mean = 16 ** 3 / L ** 3
    np.testing.assert_allclose(p.h[gas], support_radius(n_mean * rho, 48.0, 3), rtol=1e-12)
    assert np.all(p.h[~gas] == 0)


def test_glass_gas_on_a_lattice_of_dark_matter(monkeypatch):
    """lattice = "glass": the gas's Lagrangian points are the tiled glass (a stand-in tile
    here: relaxing a real one takes minutes), the dark matter stays on the corner lattice."""
    from galsph.ics import glass
    side = 16
    fake = np.mod(lattice_tile(side) + np.random.default_rng(3).uniform(
        -0.2, 0.2, (side ** 3, 3)) / side, 1.0)
    monkeypatch.setattr(glass, "tile", lambda dim, seed=0: fake)
    n = 32
    p = _make(_params(resolution=n, lattice="glass"))
    gas = p.ptype == 0
    assert gas.sum() == n ** 3 and (~gas).sum() == n ** 3
    _, q = _lagrangian(p, 0)
    tiled, _ = glass.tiled(np.zeros(3), np.full(3, L), L / n, 3)
    order = np.lexsort(q.T), np.lexsort(tiled.T)
    np.testing.assert_allclose(q[order[0]], tiled[order[1]], rtol=0, atol=1e-9 * L)
    _on_lattice(_lagrangian(p, 1)[1], n, 0.0)
    assert p.mass[gas].sum() == pytest.approx(0.1 * cosmo.critical_density(H0, G_CODE) * L ** 3)


def lattice_tile(side):
    g = (np.arange(side) + 0.5) / side
    return np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)


@pytest.mark.parametrize("ctx, params, match", [
    ({"Omega0": 0.3}, {}, "Omega0 = 0.3: must be 1"),
    ({"Omega0": 0.3, "OmegaLambda": 0.7}, {}, "Omega0"),
    ({"OmegaLambda": 0.7}, {}, "OmegaLambda = 0.7: must be 0"),
    ({}, {"z_caustic": 100.0}, "z_caustic = 100: must be below .* z_begin = 100"),
    ({}, {"z_caustic": 150.0}, "z_caustic = 150"),
    ({"a_begin": 0.5}, {}, "z_caustic = 1: must be below .* z_begin = 1 "),
    ({"OmegaBaryon": 1.0}, {}, "OmegaBaryon = 1: must be in"),
    ({"OmegaBaryon": 0.0}, {}, "OmegaBaryon = 0: must be in"),
    ({"OmegaBaryon": 0.1}, {"dark_matter": False}, "OmegaBaryon = 0.1: must equal Omega0"),
    ({"a_begin": None}, {}, r"needs comoving integration: set \[cosmology\] on = true"),
    ({"dim": 2}, {}, "three-dimensional"),
    ({"box": np.array([L, L, L / 2])}, {}, "cubic box"),
    ({"periodic": False}, {}, "periodic"),
])
def test_inconsistent_input_is_a_value_error_naming_the_key(ctx, params, match):
    with pytest.raises(ValueError, match=match):
        _make(_params(resolution=4, **params), **ctx)
