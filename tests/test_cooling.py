"""Radiative cooling with a UV background (physics/cooling.py): the rates against an independent
implementation (galsph/exact/cooling.py) and grackle, the UV tables, photo-ionisation
equilibrium, isochoric cooling of a box against solve_ivp for both schemes and several steps,
steps much longer than the cooling time, energy accounting, yt's temperature, bad input."""
import contextlib
import io
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from galsph import cli, units
from galsph.exact import cooling as ref
from galsph.physics import cooling as C
from galsph.run import Run

RUNS = Path(__file__).resolve().parents[1] / "runs"
FG09 = C.read_treecool(C.DATA / "TREECOOL_fg09")


def _parts(nH, T, z, uvb, recomb):
    return sum(abs(v) for v in ref.lambda_parts(nH, T, z, uvb, recomb=recomb).values())


# -- the rates ----------------------------------------------------------------------------------
def test_collisional_cooling_curve_has_the_kwh_peaks():
    """No UVB: the H peak (collisional excitation of H0) at 1.5-2e4 K and the He+ peak near 1e5 K
    with KWH96 Fig. 1's heights, free-free above 1e7 K (Λ/n_H^2 = 1.42e-27 sqrt(T) g_ff n_e
    (n_H+ + n_He+ + 4 n_He++) when fully ionised)."""
    lt = np.arange(3.9, 8.5, 0.005)
    lam, ne = C.cooling_curve(lt, 1.0)
    low = lt < 4.6
    i = np.argmax(lam[low])
    assert 1.5e4 < 10 ** lt[low][i] < 2.0e4 and 1.4e-22 < lam[low][i] < 1.8e-22
    mid = (lt > 4.7) & (lt < 5.3)
    j = np.argmax(lam[mid])
    assert 7e4 < 10 ** lt[mid][j] < 1.2e5 and 5e-23 < lam[mid][j] < 7.5e-23
    assert np.all(lam[mid][j] > lam[(lt > 5.5) & (lt < 6.5)])          # a peak, then a trough
    hot = lt > 7.5
    T = 10 ** lt[hot]
    ff = 1.42e-27 * np.sqrt(T) * (1.1 + 0.34 * np.exp(-(5.5 - lt[hot]) ** 2 / 3)) \
        * ne[hot] * (1.0 + 4.0 * C.Y_HE)
    assert np.allclose(lam[hot] / ff, 1.0, atol=0.12) and np.all(lam[hot] >= ff)
    assert np.allclose(ne[lt > 6.5], 1.0 + 2.0 * C.Y_HE, rtol=1e-3)    # fully ionised
    assert np.all(ne[lt < 3.95] < 1e-3)                                # neutral


@pytest.mark.parametrize("recomb", ["cen92", "vf96"])
@pytest.mark.parametrize("uvb_z", [None, 3.0, 0.5])
def test_the_network_matches_the_independent_implementation(recomb, uvb_z):
    """Λ_net/n_H^2 and n_e of the tabulated numba network against galsph/exact/cooling.py (exact
    rates, brentq on n_e): to 1e-5 of the sum of the magnitudes of the processes at the rate
    table's nodes, to 3e-4 between them (linear interpolation of e^(-118348/T) on the 0.001 dex
    grid: <= 1e-4 at 1e4 K)."""
    lt = np.concatenate([np.linspace(3.6, 8.4, 25), np.linspace(3.6, 8.4, 25) + 0.0005])
    uvb = None if uvb_z is None else tuple(C.uvb_at(FG09, uvb_z))
    z = 0.0 if uvb_z is None else uvb_z
    for nH in (1e-6, 1e-3, 0.1, 30.0):
        c = C.Cooling(None if uvb is None else FG09, recomb)
        lam, ne = c.lambda_net(10 ** lt, nH, z)
        for k, x in enumerate(lt):
            T = 10 ** x
            scale = _parts(nH, T, z, uvb, recomb)
            tol = 1e-5 if k < 25 else 3e-4
            scale += 1e-30                      # the reference's n_e is absolute to 2e-12
            assert abs(lam[k] - ref.lambda_net(nH, T, z, uvb, recomb=recomb)) < tol * scale, \
                (nH, x)
            assert ne[k] == pytest.approx(ref.abundances(nH, T, uvb, recomb=recomb)["ne"],
                                          rel=tol, abs=1e-9)


def test_self_shielding_attenuates_the_background_as_rahmati():
    """With self_shielding the photo-rates are multiplied by Rahmati et al. (2013) eq. 14,
    f = 0.98 [1 + (n_H/n_SS)^1.64]^-2.28 + 0.02 [1 + n_H/n_SS]^-0.84, n_SS = 6.73e-3
    (Γ_HI/1e-12)^(2/3) (T/1e4)^0.17 (f_bar = 0.17): the net rate equals the independent one with
    the scaled background; the dense gas is then nearly neutral."""
    z = 3.0
    uvb = C.uvb_at(FG09, z)
    c = C.Cooling(FG09, self_shielding=True)
    for nH in (1e-4, 3e-3, 1e-2, 0.1, 10.0):
        for T in (8e3, 1.5e4, 3e4):
            n_ss = 6.73e-3 * (uvb[0] / 1e-12) ** (2 / 3) * (T / 1e4) ** 0.17
            x = nH / n_ss
            f = 0.98 * (1 + x ** 1.64) ** -2.28 + 0.02 * (1 + x) ** -0.84 if x > 0.01 else 1.0
            want = ref.lambda_net(nH, T, z, tuple(uvb * f))
            lam, _ = c.lambda_net(T, nH, z)
            assert abs(lam[0] - want) < 3e-4 * _parts(nH, T, z, tuple(uvb * f), "cen92")
    _, ne_thin = C.Cooling(FG09).lambda_net(1e4, 10.0, z)
    _, ne_ss = c.lambda_net(1e4, 10.0, z)
    assert ne_ss[0] < 0.1 * ne_thin[0]


def test_metal_lines_add_the_solar_scaled_table_above_1e4_K():
    """metallicity Z adds Z Λ_Z,sun(T) n_e/n_H (Sutherland & Dopita 1993, per n_e n_H) above
    1e4 K, nothing below; linear in Z; peaks near 10^5.35 K at ~100 times the primordial rate."""
    lt_tab, ll_tab = C.read_metals()
    lt = np.array([3.8, 3.95, 4.5, 5.0, 5.35, 6.0, 7.0, 8.0])
    base, ne = C.cooling_curve(lt, 1.0)
    for Z in (0.1, 1.0):
        lam, ne_z = C.cooling_curve(lt, 1.0, metallicity=Z)
        assert np.array_equal(ne, ne_z)
        want = Z * 10 ** np.interp(lt, lt_tab, ll_tab) * ne * (lt > 4.0)
        assert np.allclose(lam - base, want, rtol=2e-3, atol=1e-40)
    peak = C.cooling_curve([5.35], 1.0, metallicity=1.0)[0][0] / C.cooling_curve([5.35], 1.0)[0][0]
    assert 50 < peak < 200


def test_compton_cooling_off_the_cmb():
    """Λ_C/n_H^2 = 4 σ_T a k_B T_CMB^4 (T - T_CMB)/(m_e c) n_e/n_H (T_CMB = 2.7255 (1+z)),
    coefficient 5.62e-36 (KWH: 5.65e-36 with 2.73 K): the difference of the curves at two
    redshifts for fully ionised gas at 1e8 K and low density."""
    assert C.COMPTON == pytest.approx(5.617e-36, rel=1e-3)
    nH, T = 1e-6, 1e8
    l0, ne = C.cooling_curve([8.0], nH, z=0.0)
    l6, _ = C.cooling_curve([8.0], nH, z=6.0)
    want = C.COMPTON * ((7.0 ** 4) * (T - 7 * 2.7255) - (T - 2.7255)) * ne[0] / nH
    assert l6[0] - l0[0] == pytest.approx(want, rel=1e-6)


def test_against_grackle_within_the_rate_set_differences():
    """gracklepy (primordial_chemistry = 1, no UVB, no metals, no data file) in collisional
    equilibrium: the same two peaks, and the curves agree where the rates agree.  Grackle takes
    collisional ionisation and H recombination from Abel et al. 1997 and Hui & Gnedin 1997 (case
    A) where KWH take Cen 1992: its H ionisation is ~2x faster at 1e5 K and He+ ionisation ~2.8x,
    so less H0 and He+ is left to excite; its H peak is 0.86 and its He+ peak 0.58 of KWH's.
    Above 1e6 K both are free-free with the same Gaunt factor (1.42e-27 vs 1.43e-27) and the
    same He+ dielectronic term: within 6 %."""
    pytest.importorskip("gracklepy")
    from grackle_cie import grackle_cie_curve
    lt = np.arange(4.0, 8.0001, 0.025)
    g = grackle_cie_curve(lt, 1.0)
    mine, _ = C.cooling_curve(lt, 1.0)
    for lo, hi in ((4.0, 4.6), (4.7, 5.3)):
        w = (lt >= lo) & (lt <= hi)
        assert abs(lt[w][np.argmax(g[w])] - lt[w][np.argmax(mine[w])]) <= 0.06
    h = (lt >= 4.0) & (lt <= 4.6)
    assert 0.80 < g[h].max() / mine[h].max() < 0.92
    he = (lt >= 4.7) & (lt <= 5.3)
    assert 0.50 < g[he].max() / mine[he].max() < 0.66
    hot = lt >= 6.0
    assert np.all(np.abs(g[hot] / mine[hot] - 1.0) < 0.06)


# -- the UV background --------------------------------------------------------------------------
@pytest.mark.parametrize("name, z, row", [
    ("fg09", 3.0, (5.513e-13, 4.943e-13, 2.280e-15, 4.241e-24, 6.644e-24, 7.940e-26)),
    ("hm12", 3.02, (8.220e-13, 4.760e-13, 3.510e-15, 5.207e-24, 5.383e-24, 1.242e-25)),
    ("fg20", 2.98, (9.203e-13, 5.394e-13, 2.511e-15, 6.061e-24, 6.150e-24, 5.513e-26)),
])
def test_bundled_tables_interpolate_to_their_rows(name, z, row):
    """Γ and ε at z within 5 % of the tables' published rows (galaxy_physics.md §D.3); zero
    above the last row and where a table holds placeholders below 1e-30."""
    t = C.read_treecool(C.DATA / C.UVB_TABLES[name])
    assert np.allclose(C.uvb_at(t, z), row, rtol=0.05, atol=0.0)
    assert np.all(C.uvb_at(t, 10 ** t[0][-1] - 1 + 0.5) == 0)
    assert np.allclose(C.uvb_at(t, 0.0), t[1][0], rtol=1e-12, atol=0.0)
    if name == "fg20":
        assert C.uvb_at(t, 8.5)[2] == 0.0 and C.uvb_at(t, 9.1)[0] == 0.0


def test_photoionisation_equilibrium_at_z3():
    """FG09 at z = 3: optically thin gas at 1e4 K is ionised to the analytic x_HI = α_H+ n_e
    n_H / Γ_HI (1 %), and gas at 1e-2 ... 1e-1 cm^-3 has Λ_net = 0 at 1-2e4 K, where the
    independent solution puts it."""
    z = 3.0
    uvb = C.uvb_at(FG09, z)
    c = C.Cooling(FG09)
    for nH in (1e-6, 1e-4, 1e-2):
        T = 1e4
        lam, ne = c.lambda_net(T, nH, z)
        x = ref.alpha_Hp(T) * ne[0] * nH / uvb[0]
        got = ref.abundances(nH, T, tuple(uvb))["nH0"]
        mine_u = ref.u_of_T(nH, T, z, tuple(uvb)) / units.UNIT_VELOCITY_CGS ** 2
        rho = nH * C.M_H / C.X_H / units.UNIT_DENSITY_CGS
        u, T_m, ne_m, nH0_m, _ = c.solve([mine_u], [rho], [0.0], [1.0], z)
        assert T_m[0] == pytest.approx(T, rel=1e-4)
        assert nH0_m[0] == pytest.approx(x, rel=0.01) and nH0_m[0] == pytest.approx(got, rel=1e-4)
    for nH in (1e-2, 3e-2, 0.1):
        T_eq = ref.equilibrium_temperature(nH, z, tuple(uvb))
        assert 1e4 < T_eq < 2e4
        lam, _ = c.lambda_net([0.98 * T_eq, 1.02 * T_eq], nH, z)
        assert lam[0] < 0 < lam[1]                                     # heats below, cools above


# -- the box: isochoric cooling ----------------------------------------------------------------
def _box(dest, sets):
    dest.mkdir(parents=True)
    shutil.copy(RUNS / "cooling_box" / "config.toml", dest / "config.toml")
    Run(dest, cli._overrides(sets + ["output.progress=false", "output.energy_every=1"])).execute()
    return dest / "output"


def _history(out, cooling, z=0.0):
    """(t, T, ElectronAbundance) of the box's particles at each snapshot (T of each particle
    from the module's joint solve at the run's redshift; the box must stay uniform)."""
    ts, Ts, nes = [], [], []
    for f in sorted(out.glob("snapshot_*.hdf5")):
        with h5py.File(f) as h:
            g = h["PartType0"]
            T, _ = cooling.temperature(g["InternalEnergy"][:], g["Density"][:], z)
            assert np.ptp(T) <= 1e-3 * T.mean()
            ts.append(h["Header"].attrs["Time"])
            Ts.append(T.mean())
            nes.append(g["ElectronAbundance"][:].mean())
    return np.array(ts), np.array(Ts), np.array(nes)


def _every_step(out, cooling, rho, z=0.0):
    """(t, T, total - sources) at every step, from energy.csv (u = E_th / M in a uniform box)."""
    e = np.genfromtxt(out / "energy.csv", delimiter=",", names=True)
    with h5py.File(out / "snapshot_000.hdf5") as h:
        M = h["PartType0/Masses"][:].sum()
    T, _ = cooling.temperature(e["thermal"] / M, rho, z)
    return e["time"], T, (e["total"] - e["sources"]) / e["total"][0] - 1.0


def _crossing(t, T, level):
    """The first time T falls through level (linear in ln T between rows)."""
    k = int(np.flatnonzero(T < level)[0])
    w = np.log(T[k - 1] / level) / np.log(T[k - 1] / T[k])
    return t[k - 1] + w * (t[k] - t[k - 1])


def _nH(out):
    with h5py.File(out / "snapshot_000.hdf5") as h:
        rho = h["PartType0/Density"][:].mean()
    return C.X_H * rho * units.UNIT_DENSITY_CGS / C.M_H


CASES = {   # n_H, UVB (z = 0 row of FG09), t_end (code), timestep factors, more settings
    "nH=0.1": (0.1, "none", 0.03, (0.1, 0.01), []),
    # (128 particles in a 2 kpc box: the courant limit sets the steps but in the runaway)
    "nH=1e-3,fg09": (1e-3, "fg09", 2.5, (0.1,), ["time.courant=0.3"]),
}


@pytest.mark.parametrize("scheme", ["pressure-entropy", "density-entropy"])
@pytest.mark.parametrize("case", list(CASES))
def test_isochoric_cooling_follows_solve_ivp(tmp_path, scheme, case):
    """T(t) of a uniform box at rest from 1e6 K at every step against solve_ivp of the same
    rates at the box's SPH density, for timestep_factor 0.1 (and 0.01 where the cooling
    time sets the steps): within 1 % while the exact |d ln T / d ln t| <= 5; through the thermal
    runaway, where T(t) is too steep for that, the times T passes 1e5 and 2e4 K within 0.3 %;
    the final T within 0.1 %.  The solve is second order: 1 % holds at 0.1 (backward Euler
    alone: 3.9 %); from 0.1 to 0.01 the error falls by more than 3.  The radiated energy is what the thermal energy lost (total - sources in
    energy.csv constant to 1e-5)."""
    nH0, uvb, t_end, factors, more = CASES[case]
    rho = nH0 * C.M_H / C.X_H / units.UNIT_DENSITY_CGS
    background = None if uvb == "none" else tuple(C.uvb_at(FG09, 0.0))
    cooling = C.Cooling(None if uvb == "none" else FG09)
    slow = {}
    for f in factors:
        out = _box(tmp_path / f"f{f}", [f"hydro.scheme={scheme}", f"ics.rho={rho}",
                                       f'cooling.uvb="{uvb}"', f"cooling.timestep_factor={f}",
                                       f"simulation.t_end={t_end}", f"output.interval={t_end}",
                                       f"time.dt_max={t_end / 50}"] + more)
        nH = _nH(out)
        t, T, drift = _every_step(out, cooling, nH * C.M_H / C.X_H / units.UNIT_DENSITY_CGS)
        assert T[0] == pytest.approx(1.0e6, rel=0.03)
        assert np.max(np.abs(drift)) < 1e-5
        want = ref.isochoric(nH, T[0], t[1:] * units.UNIT_TIME_CGS, uvb=background)
        t, T = t[1:], T[1:]
        calm = np.abs(np.gradient(np.log(want), np.log(t))) <= 5.0
        slow[f] = float(np.max(np.abs(T[calm] / want[calm] - 1.0)))
        assert slow[f] < 0.01, (f, slow[f])
        for level in (1e5, 2e4):
            assert _crossing(t, T, level) == pytest.approx(_crossing(t, want, level), rel=3e-3)
        assert T[-1] == pytest.approx(want[-1], rel=1e-3) and T[-1] < 2e4
        _, _, ne = _history(out, cooling)
        assert ne[-1] == pytest.approx(ref.abundances(nH, T[-1], background)["ne"], rel=1e-3)
    if len(factors) > 1:
        assert slow[0.01] < 0.3 * slow[0.1], slow


def test_instant_coupling_with_a_cooling_timestep(tmp_path):
    """coupling = "instant" (a jump of A at the end of each step, over that step): the cooling
    timestep holds from the first step on, T falls monotonically, every step cools (the first
    and last of the run too: the jump is over the step just completed) and T ends on the exact
    final T; the jumps are counted in the sources (density SPH: in P-SPH a jump of A_i moves
    its neighbours' P̄ too, so m Δu is not the energy it adds — psph.md §6.2)."""
    rho = 0.1 * C.M_H / C.X_H / units.UNIT_DENSITY_CGS
    out = _box(tmp_path / "box", [f"ics.rho={rho}", 'cooling.uvb="none"',
                                  "hydro.scheme=density-entropy",
                                  'cooling.coupling="instant"', "cooling.timestep_factor=0.1",
                                  "simulation.t_end=0.03", "output.interval=0.03",
                                  "time.dt_max=0.0006"])
    nH = _nH(out)
    t, T, drift = _every_step(out, C.Cooling(None), nH * C.M_H / C.X_H / units.UNIT_DENSITY_CGS)
    want = ref.isochoric(nH, T[0], t[1:] * units.UNIT_TIME_CGS)
    steps = np.genfromtxt(out / "timesteps.csv", delimiter=",", names=True)
    assert steps["dt"][0] * units.UNIT_TIME_CGS < 0.11 * ref.cooling_time(nH, T[0])
    t, T = t[1:], T[1:]
    assert np.all(np.diff(T) < 0)
    calm = np.abs(np.gradient(np.log(want), np.log(t))) <= 5.0
    assert np.max(np.abs(T[calm] / want[calm] - 1.0)) < 2e-3
    assert T[-1] == pytest.approx(want[-1], rel=3e-4)
    assert np.max(np.abs(drift)) < 1e-5


@pytest.mark.parametrize("coupling", ["rate", "instant"])
@pytest.mark.parametrize("scheme", ["pressure-entropy", "density-entropy"])
def test_steps_much_longer_than_the_cooling_time_are_stable(tmp_path, scheme, coupling):
    """n_H = 10 cm^-3 from 1e6 K with no cooling timestep: the courant steps (0.3 Myr) are 1.2
    times the initial cooling time and ~1e4 times the cooling time at the H peak.  T falls
    monotonically (at most a factor 2 in A per kick), never below the equilibrium of FG09 at
    z = 3, and settles on it to 5e-4."""
    z, nH0 = 3.0, 10.0
    rho = nH0 * C.M_H / C.X_H / units.UNIT_DENSITY_CGS
    out = _box(tmp_path / "box", [f"hydro.scheme={scheme}", f"ics.rho={rho}",
                                  'cooling.uvb="fg09"', f"cooling.redshift={z}",
                                  "cooling.timestep_factor=0",
                                  f'cooling.coupling="{coupling}"', "time.dt_max=0.05",
                                  "simulation.t_end=0.1", "output.interval=0.005"])
    t, T, ne = _history(out, C.Cooling(FG09), z)
    nH = _nH(out)
    uvb = tuple(C.uvb_at(FG09, z))
    T_eq = ref.equilibrium_temperature(nH, z, uvb)
    assert np.all(np.diff(T) <= 1e-6 * T[1:])
    assert np.all(T >= 0.9995 * T_eq)
    assert T[-1] == pytest.approx(T_eq, rel=5e-4) and T[-4] == pytest.approx(T_eq, rel=5e-4)
    steps = np.genfromtxt(out / "timesteps.csv", delimiter=",", names=True)
    dt_s = steps["dt"].min() * units.UNIT_TIME_CGS
    assert dt_s > 1.1 * ref.cooling_time(nH, T[0], z, uvb)
    assert dt_s > 1e3 * ref.cooling_time(nH, 1.8e4, z, uvb)


def test_yt_reads_the_temperature_galsph_has(tmp_path):
    """yt.load(snapshot) with no arguments: ("gas", "temperature") from InternalEnergy and
    ElectronAbundance equals the network's T of each particle to 1e-3 (hot, cooling and
    recombined gas), and the header flags cooling."""
    yt = pytest.importorskip("yt")
    out = _box(tmp_path / "box", ['cooling.uvb="fg09"', "cooling.redshift=3.0",
                                  "simulation.t_end=0.03", "output.interval=0.01"])
    cooling = C.Cooling(FG09)
    for f in sorted(out.glob("snapshot_*.hdf5")):
        with h5py.File(f) as h:
            assert h["Header"].attrs["Flag_Cooling"] == 1
            g = h["PartType0"]
            T, _ = cooling.temperature(g["InternalEnergy"][:], g["Density"][:], 3.0)
            nH0 = g["NeutralHydrogenAbundance"][:]
            order = np.argsort(g["ParticleIDs"][:])
        ad = yt.load(str(f)).all_data()
        got = ad["gas", "temperature"].to("K").d[np.argsort(ad["PartType0", "ParticleIDs"].d)]
        assert np.allclose(got, T[order], rtol=1e-3), f.name
        assert np.all((nH0 >= 0) & (nH0 <= 1))


# -- bad input ----------------------------------------------------------------------------------
def _fails(tmp_path, sets, files=None):
    run = tmp_path / "run"
    run.mkdir(parents=True)
    shutil.copy(RUNS / "cooling_box" / "config.toml", run / "config.toml")
    for name, text in (files or {}).items():
        (run / name).write_text(text)
    err = io.StringIO()
    args = ["run", str(run), "--quiet"]
    for s in sets:
        args += ["--set", s]
    with contextlib.redirect_stderr(err):
        rc = cli.main(args)
    lines = err.getvalue().strip().splitlines()
    assert rc == 2, err.getvalue()
    assert len(lines) == 1 and "config.toml: [cooling]" in lines[0], lines
    assert not (run / "output").exists()
    return lines[0]


GOOD_ROW = "0.0 3.8e-14 2.1e-14 1.1e-16 2.5e-25 2.2e-25 5.0e-27\n"
BAD_TABLES = {
    "six columns": (GOOD_ROW + "0.1 3.8e-14 2.1e-14 1.1e-16 2.5e-25 2.2e-25\n", "6 columns"),
    "not numbers": (GOOD_ROW + "0.1 3.8e-14 x 1.1e-16 2.5e-25 2.2e-25 5e-27\n", "not numbers"),
    "a negative rate": (GOOD_ROW + "0.1 3.8e-14 2.1e-14 -1.1e-16 2.5e-25 2.2e-25 5e-27\n",
                        "below zero"),
    "not finite": (GOOD_ROW + "0.1 nan 2.1e-14 1.1e-16 2.5e-25 2.2e-25 5e-27\n", "not finite"),
    "z decreasing": (GOOD_ROW + GOOD_ROW, "must increase"),
    "one row": (GOOD_ROW, "at least 2"),
    "empty": ("", "at least 2"),
}


@pytest.mark.parametrize("what", list(BAD_TABLES))
def test_a_malformed_uv_table_is_one_line_and_exit_2(tmp_path, what):
    text, says = BAD_TABLES[what]
    line = _fails(tmp_path, ['cooling.uvb="TREECOOL"'], {"TREECOOL": text})
    assert "uvb" in line and "TREECOOL" in line and says in line, line


def test_other_bad_cooling_settings_are_one_line_and_exit_2(tmp_path):
    line = _fails(tmp_path / "a", ['cooling.uvb="no_such_table"'])
    assert '"fg09"' in line and '"none"' in line and "does not exist" in line
    line = _fails(tmp_path / "b", ["hydro.gamma=1.4"])
    assert "gamma = 5/3" in line
    line = _fails(tmp_path / "c", ['cooling.uvb="none"', "cooling.self_shielding=true"])
    assert "self_shielding" in line


def test_comoving_units_carry_h_squared(tmp_path):
    """A comoving run with cooling (h = 0.7): the module's n_H of the snapshot's gas is X rho/m_H
    of yt's physical density (rho_c h^2 a^-3 in g/cm^3), and its time unit carries 1/h."""
    yt = pytest.importorskip("yt")
    run = tmp_path / "v"
    run.mkdir()
    shutil.copy(RUNS / "constant_cosmo_volume" / "config.toml", run / "config.toml")
    Run(run, cli._overrides(["ics.resolution=8", "ics.lattice=cubic", "cosmology.HubbleParam=0.7",
                             "cosmology.z_end=50.0", "time.dt_max=0.05", "cooling.on=true",
                             'cooling.uvb="fg09"', "output.redshifts=[60.0]",
                             "output.progress=false"])).execute()
    snap = sorted((run / "output").glob("snapshot_*.hdf5"))[-1]
    section = {k: key.default for k, key in C.SCHEMA.items()} | {"on": True, "uvb": "none"}
    cos = {"HubbleParam": 0.7, "Omega0": 1.0, "OmegaBaryon": 1.0}
    cooling = C.Cooling.from_config(section, {"gamma": 5 / 3, "comoving": True,
                                              "cosmology": cos})
    with h5py.File(snap) as f:
        a = f["Header"].attrs["Time"]
        rho_c = f["PartType0/Density"][:]
        assert f["Header"].attrs["Flag_Cooling"] == 1
    rho_yt = yt.load(str(snap)).all_data()["gas", "density"].to("g/cm**3").v
    assert np.allclose(np.sort(cooling._n_H(rho_c / a ** 3)), np.sort(C.X_H * rho_yt / C.M_H),
                       rtol=1e-6)
    assert cooling._t_unit == pytest.approx(units.UNIT_TIME_CGS / 0.7)
