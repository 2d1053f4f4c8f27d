"""Kinetic winds (physics/winds.py): the SH03 wind speed from the energy budget, the launch
probability and directions, and in a uniform star-forming box the decoupling rules (no hydro
force while decoupled, recoupling by time and by density) and the mass loading."""
import numpy as np
import pytest
import unyt

from galsph.io import checkpoint as ckpt
from galsph.physics.winds import directions, launch_probability, sh03_wind_speed
from galsph.timestep import Timeline
from test_star_formation import X, _box, _sh03, _u

K_B, M_P = float(unyt.kb.in_cgs().value), float(unyt.mp.in_cgs().value)


def test_sh03_wind_speed_is_the_energy_budget():
    """1/2 eta v_w^2 = chi beta u_SN/(1 - beta): 484 km/s for T_SN = 1e8 K, beta = 0.1, eta = 2,
    chi = 1 (SH03's ~480), 242 km/s for chi = 1/4 (u_SN from k T_SN/((gamma-1) mu_ion m_p)
    written out here)."""
    mu = 4.0 / (8.0 - 5.0 * (1.0 - X))
    u_SN = K_B * 1e8 / (2.0 / 3.0 * mu * M_P) / 1e10           # (km/s)^2
    assert sh03_wind_speed(1.0, 0.1, u_SN, 2.0) == pytest.approx(484.0, abs=1.5)
    assert sh03_wind_speed(0.25, 0.1, u_SN, 2.0) == pytest.approx(242.0, abs=1.0)
    sf = _sh03()
    v = sh03_wind_speed(0.7, sf.beta, sf.u_SN, 3.0)
    assert 0.5 * 3.0 * v ** 2 == pytest.approx(0.7 * sf.beta * sf.u_SN / (1 - sf.beta), rel=1e-12)


def test_launch_probability_loads_eta_times_the_stars():
    """p_w = 1 - (1 - f)^eta = 1 - exp(-eta SFR dt/m) for f = 1 - exp(-SFR dt/m); ~ eta f for
    small f; f itself for eta = 1."""
    x = np.array([1e-6, 1e-3, 0.1, 1.0, 5.0])                 # SFR dt / m
    f = -np.expm1(-x)
    for eta in (0.5, 1.0, 2.0, 7.0):
        np.testing.assert_allclose(launch_probability(f, eta), -np.expm1(-eta * x), rtol=1e-12)
    assert launch_probability(1e-6, 2.0) == pytest.approx(2e-6, rel=1e-5)
    np.testing.assert_allclose(launch_probability(f, 1.0), f, rtol=1e-14)


def test_polar_winds_leave_a_disk_along_its_axis_and_isotropic_ones_fill_the_sphere():
    """Polar: gas on circular orbits in the x-y plane (g towards the centre, v azimuthal) goes
    along +-z, half each way; isotropic: unit vectors with mean 0 and <n_k^2> = 1/3 (5 sigma)."""
    rng = np.random.default_rng(1)
    N = 20000
    phi = rng.uniform(0, 2 * np.pi, N)
    R = np.stack([np.cos(phi), np.sin(phi), np.zeros(N)], axis=1)
    g = -R * rng.uniform(0.5, 2.0, (N, 1))
    v = np.stack([-np.sin(phi), np.cos(phi), np.zeros(N)], axis=1) * 200.0
    u1, u2 = rng.uniform(size=N), rng.uniform(size=N)
    n = directions(g, v, u1, u2, polar=True)
    np.testing.assert_allclose(np.abs(n[:, 2]), 1.0, rtol=0, atol=1e-12)
    assert abs(np.mean(n[:, 2] > 0) - 0.5) < 5 * 0.5 / np.sqrt(N)
    n = directions(g, v, u1, u2, polar=False)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, rtol=1e-12)
    assert np.all(np.abs(n.mean(axis=0)) < 5 / np.sqrt(3 * N))
    assert np.all(np.abs(np.mean(n * n, axis=0) - 1 / 3) < 5 * np.sqrt(4 / 45 / N))
    still = directions(np.zeros((N, 3)), v, u1, u2, polar=True)     # no g x v: isotropic
    np.testing.assert_allclose(still, n, rtol=0, atol=0)


def _wind_box(tmp_path, sets):
    sf = _sh03()
    rho = 10.0 * sf.rho_th
    c4 = np.sqrt(10.0 / 9.0 * _u(1e4, 4 / (3 + 5 * X)))
    out = _box(tmp_path / "box", [f"ics.rho={rho}", f"ics.c={c4}", "ics.resolution=5",
                                  'cooling.uvb="none"', 'star_formation.model="sh03"',
                                  "simulation.t_end=0.015", "output.interval=0.015",
                                  "time.dt_max=0.001", 'winds.model="sh03"'] + sets)
    arrays, meta = ckpt.read_checkpoint(ckpt.checkpoints(out / "restart")[0])
    return out, arrays, meta, sf


def test_decoupled_winds_keep_their_speed_and_recouple_after_their_free_travel(tmp_path):
    """A uniform SH03 box (n_H = 10 n_th) launching winds (eta = 2, v_w = 483 km/s, free travel
    1 kpc = 2.0 Myr): at the end every decoupled particle still moves at v_w to within the
    speeds of the gas it left (no hydro force while decoupled; the gas brakes a coupled one at
    once; median 2 %) and is within its
    free-travel time; every particle launched longer ago is coupled again and slower; the
    launched mass is eta times the stars' mass (3 Poisson sigma), and energy.csv's winds column
    is the kinetic energy of the launches (+- the gas's own motions).  The decoupled cool fast
    (launched from the effective EOS) but feel no hydro work: their steps are not held to 0.1
    t_cool."""
    out, arrays, meta, sf = _wind_box(tmp_path, ["winds.free_travel_length=1.0"])
    t = meta["integrator"]["t"]
    until = arrays["extra/wind_until"]
    off = arrays["particles/decoupled"]
    v = np.linalg.norm(arrays["particles/vel"], axis=1)
    launched = until > 0
    v_w = 483.4
    delay = 1.0 / v_w
    assert np.sum(off) > 5 and np.sum(launched & ~off) > 20
    stir = np.max(v[(arrays["particles/ptype"] == 0) & ~launched])   # the gas's own motions
    assert stir < 0.2 * v_w
    assert np.all(np.abs(v[off] - v_w) <= stir) and abs(np.median(v[off]) / v_w - 1) < 0.02
    assert np.all(until[off] > t) and np.all(until[off] <= t + delay * (1 + 1e-12))
    assert np.all(until[launched & ~off] <= t)
    assert np.median(v[launched & ~off]) < 0.8 * v_w
    w = arrays["module/winds/launched_mass"][0]
    stars = arrays["particles/ptype"] == 4
    m_stars = float(np.sum(arrays["particles/mass"][stars]))
    m0 = float(np.max(arrays["particles/mass"]))
    n_w, n_s = w / (0.75 * m0), m_stars / (0.5 * m0)          # launches (m0 or m0/2), stars
    assert abs(w / (2.0 * m_stars) - 1) < 3 * np.sqrt(1 / n_w + 1 / n_s), (w, 2 * m_stars)
    e = np.genfromtxt(out / "energy.csv", delimiter=",", names=True)
    n_launch = int(arrays["module/winds/launched"][0])
    assert e["sources_winds"][-1] == pytest.approx(0.5 * v_w ** 2 * w, rel=0.05)
    assert n_launch >= np.sum(launched)                        # (some were launched again)
    dt = Timeline(*meta["integrator"]["segment"]).dt(arrays["particles/time_bin"][off])
    assert np.any(dt > 0.5 * arrays["extra/t_cool"][off])      # the cooling time: no limit


def test_winds_recouple_below_the_density_limit(tmp_path):
    """With recouple_density above the box's density, a wind recouples at the end of its first
    step: at the end only the particles launched in the last events are decoupled (their
    recoupling time is t_end + the free travel exactly)."""
    out, arrays, meta, sf = _wind_box(tmp_path, ["winds.free_travel_length=1.0",
                                                  "winds.recouple_density=100.0"])
    t = meta["integrator"]["t"]
    off = arrays["particles/decoupled"]
    until = arrays["extra/wind_until"]
    assert np.sum(until > 0) > 20
    np.testing.assert_allclose(until[off], t + 1.0 / 483.4, rtol=2e-4)


def test_the_winds_units_carry_h_in_comoving_runs():
    """Code lengths are kpc/h and times (kpc/h)/(km/s) when comoving: the free-travel length
    and time in physical kpc and Myr are the same for h = 1 and h = 0.7."""
    from galsph import units
    from galsph.physics.winds import Winds
    sf = _sh03()
    for h in (1.0, 0.7):
        w = Winds("sh03", sf, free_travel_length=20.0, max_free_travel_time=60.0, hubble=h)
        assert w.length / h == pytest.approx(20.0, rel=1e-12)
        myr = w.t_max * units.UNIT_TIME_CGS / h / (1e6 * 365.25 * 86400.0)
        assert myr == pytest.approx(60.0, rel=1e-12)


def test_momentum_driven_winds_scale_with_the_local_sigma():
    """model = "momentum": sigma = sqrt(-Phi/2) of the self-gravity plus the external potential,
    v_w = 3 sigma sqrt(f_L - 1), eta = sigma_0/sigma (Oppenheimer & Davé 2006)."""
    from galsph.physics.potentials import ExternalPotential
    from galsph.physics.winds import Winds

    class Ctx:
        def potential(self, rows):
            return np.array([-2.0e4, -8.0e4, 0.0])[rows]

        def positions(self, rows):
            return np.array([[3.0, 0, 0], [0, 4.0, 0], [0, 0, 5.0]])[rows]

    halo = ExternalPotential("hernquist", 1.0e6, np.zeros(3), a=2.0)
    w = Winds("momentum", _sh03(), sigma0=150.0, luminosity_factor=2.0, potential=halo)
    rows = np.arange(3)
    phi = Ctx().potential(rows) + halo.field(Ctx().positions(rows))[1]
    sig = np.sqrt(-phi / 2)
    v, eta = w.speed_and_loading(Ctx(), rows)
    np.testing.assert_allclose(v, 3 * sig, rtol=1e-12)
    np.testing.assert_allclose(eta, 150.0 / sig, rtol=1e-12)
    w = Winds("momentum", _sh03(), luminosity_factor=1.25, potential=None)
    v, _ = w.speed_and_loading(Ctx(), rows[:2])
    np.testing.assert_allclose(v, 3 * np.sqrt([1e4, 4e4]) * 0.5, rtol=1e-12)
