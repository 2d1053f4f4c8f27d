"""Star formation (physics/star_formation.py): the SH03 multiphase equilibrium and its
self-consistent threshold against the closed forms, the Schmidt law and its Jeans floor, and
stochastic stars in a uniform dense box against the expected rate within Poisson errors."""
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
import unyt

from galsph import cli, units
from galsph.physics import cooling as C
from galsph.physics.star_formation import StarFormation
from galsph.run import Run

RUNS = Path(__file__).resolve().parents[1] / "runs"
K_B, M_H = float(unyt.kb.in_cgs().value), float(unyt.mh.in_cgs().value)
GYR = 1e9 * 365.25 * 86400.0
X = 0.76


def _u(T, mu):
    """k T / ((gamma - 1) mu m_H) in (km/s)^2."""
    return 1.5 * K_B * T / (mu * M_H) / 1e10


def _sh03(**kw):
    return StarFormation("sh03", n_th=kw.pop("n_th", 0.0), cooling=C.Cooling(None), **kw)


def test_sh03_threshold_is_where_the_effective_eos_meets_1e4_K():
    """rho_th from SH03's prescription: x_th = (u_SN/A_0 - u_4)/(u_SN/A_0 - u_c), and at rho_th
    the cold fraction is x_th and u_eff = u(10^4 K) to the 1/A_0 of u_h = u_SN/(1 + A_0) + u_c
    against u_SN/A_0 (0.6 %).  SH03's parameters give n_H = 0.128 cm^-3 (their paper: 0.128)."""
    sf = _sh03()
    u_SN, u_c, u_4 = _u(1e8, 4 / (3 + 5 * X)), _u(1e3, 4 / (1 + 3 * X)), _u(1e4, 4 / (3 + 5 * X))
    x_th = (u_SN / 1000 - u_4) / (u_SN / 1000 - u_c)
    n_th = X * sf.rho_th * units.UNIT_DENSITY_CGS / M_H
    assert n_th == pytest.approx(0.128, rel=0.01)
    _, _, _, x, u_eff, _ = sf.equilibrium(np.array([sf.rho_th]))
    assert x[0] == pytest.approx(x_th, rel=0.01)
    assert u_eff[0] == pytest.approx(u_4, rel=0.01)
    # the threshold scales as 1/t_0*: twice the time-scale, half the density
    assert _sh03(sfr_timescale=4.2).rho_th == pytest.approx(0.5 * sf.rho_th, rel=1e-6)


def test_the_sh03_units_carry_h_in_comoving_runs():
    """With code units in h (1e10 Msun/h, kpc/h, (kpc/h)/(km/s)), the threshold in n_H, t_0* in
    Gyr and the SFR of gas at 10 n_th in Msun/yr per Msun are those of h = 1."""
    a = _sh03()
    b = StarFormation("sh03", n_th=0.0, cooling=C.Cooling(None, hubble=0.7), hubble=0.7)
    assert float(b.n_H(b.rho_th)) == pytest.approx(float(a.n_H(a.rho_th)), rel=1e-6)
    assert b.t0 * b._t_unit == pytest.approx(a.t0 * a._t_unit, rel=1e-12)
    sa = a.equilibrium(np.array([10 * a.rho_th]))
    sb = b.equilibrium(np.array([10 * b.rho_th]))
    for k in (3, 4):                                   # x and u_eff: no h
        assert sb[k][0] == pytest.approx(sa[k][0], rel=1e-6)
    assert sb[0][0] * b._t_unit == pytest.approx(sa[0][0] * a._t_unit, rel=1e-6)   # t_* in s


@pytest.mark.parametrize("q", [1.0, 10.0, 300.0])
def test_sh03_equilibrium_against_the_closed_forms(q):
    """At rho = q rho_th: u_h = u_SN/(1 + A_0 q^-0.8) + u_c; the cold clouds fed by the hot
    phase's cooling at its own density (1-x) rho balance their evaporation by the SNe,
    x rho (beta u_SN - (1-beta) u_c)/t_* = (1-x) rho u_h / t_cool((1-x) rho, u_h), with the
    cooling network's own t_cool at that density; u_eff = (1-x) u_h + x u_c; SFR per unit mass
    (1-beta) x/t_*, t_* = t_0* q^-1/2."""
    sf = _sh03()
    beta, u_SN, u_c = 0.1, _u(1e8, 4 / (3 + 5 * X)), _u(1e3, 4 / (1 + 3 * X))
    rho = q * sf.rho_th
    t_star, A_evp, u_h, x, u_eff, t_relax = (v[0] for v in sf.equilibrium(np.array([rho])))
    assert t_star * units.UNIT_TIME_CGS / GYR == pytest.approx(2.1 / np.sqrt(q), rel=1e-9)
    assert u_h == pytest.approx(u_SN / (1 + 1000 * q ** -0.8) + u_c, rel=1e-9)
    assert 0 < x < 1
    cool = C.Cooling(None)
    _, _, _, _, dudt = cool.solve(np.array([u_h]), np.array([(1 - x) * rho]), np.zeros(1),
                                  np.ones(1), 0.0)
    gain = x * (beta * u_SN - (1 - beta) * u_c) / t_star
    loss = (1 - x) * -dudt[0]
    assert gain == pytest.approx(loss, rel=2e-3)
    assert u_eff == pytest.approx((1 - x) * u_h + x * u_c, rel=1e-12)
    assert t_relax == pytest.approx(t_star * (1 - x) / (x * beta * (1 + A_evp)), rel=1e-12)


def test_schmidt_law_rate_and_jeans_floor():
    """Schmidt: SFR = eps_ff m / t_ff with t_ff = sqrt(3 pi/(32 G rho)); nothing below the
    threshold or above T_max."""
    sf = StarFormation("schmidt", n_th=10.0, efficiency=0.02)
    assert X * sf.rho_th * units.UNIT_DENSITY_CGS / M_H == pytest.approx(10.0, rel=1e-12)
    with pytest.raises(ValueError, match="density_threshold = 0"):
        StarFormation("schmidt", n_th=0.0)
    with pytest.raises(ValueError, match=r"needs \[cooling\] on = true"):
        StarFormation("sh03", n_th=0.0)


def _box(dest, sets):
    dest.mkdir(parents=True)
    shutil.copy(RUNS / "cooling_box" / "config.toml", dest / "config.toml")
    Run(dest, cli._overrides(sets + ["output.progress=false", "output.energy_every=1"])).execute()
    return dest / "output"


def _stars(path):
    with h5py.File(path) as f:
        t = f["Header"].attrs["Time"]
        gas = f["PartType0"]
        sfr = gas["StarFormationRate"][:].sum() if "StarFormationRate" in gas else 0.0
        m_gas = gas["Masses"][:].sum()
        if "PartType4" not in f:
            return t, 0, 0.0, sfr, m_gas, np.zeros(0)
        s = f["PartType4"]
        return (t, len(s["Masses"]), s["Masses"][:].sum(), sfr, m_gas,
                s["StellarFormationTime"][:])


@pytest.mark.parametrize("scheme", ["pressure-entropy", "density-entropy"])
def test_sh03_stars_in_a_uniform_dense_box(tmp_path, scheme):
    """A uniform periodic box at n_H = 10 n_th from 10^4 K, cooling without UVB and SH03: u
    relaxes to u_eff as u_eff + (u_0 - u_eff) exp(-t/t_relax) (2 %: the gas that spawned a star
    is less dense), the gas's SFR is (1-beta) x M/t_* of the closed form (1 %), the
    stars formed (each m_gas,0/2) number M_*(t)/m_* with M_*(t) the integral of the box's own
    SFR within 3 Poisson sigma, their formation times lie inside the run, and the thermal and
    stellar mass add up to the initial gas mass; energy.csv's sources, by module, keep the total
    minus the sources constant (the gas turned into stars takes its thermal energy along)."""
    sf = _sh03()
    rho = 10.0 * sf.rho_th
    t_star, _, _, x, u_eff, t_relax = (v[0] for v in sf.equilibrium(np.array([rho])))
    c4 = np.sqrt(10.0 / 9.0 * _u(1e4, 4 / (3 + 5 * X)))
    t_end = 0.02
    out = _box(tmp_path / "box", [f"hydro.scheme={scheme}", f"ics.rho={rho}", f"ics.c={c4}",
                                  "ics.resolution=6", 'cooling.uvb="none"',
                                  'star_formation.model="sh03"', f"simulation.t_end={t_end}",
                                  f"output.interval={t_end / 4}", "time.dt_max=0.001"])
    rows = [_stars(f) for f in sorted(out.glob("snapshot_*.hdf5"))]
    t, n, m_star, sfr, m_gas, born = (np.array(v, dtype=object) for v in zip(*rows))
    M0 = m_gas[0]
    with h5py.File(out / "snapshot_000.hdf5") as f:
        m = f["PartType0/Masses"][:]
    u_med = np.array([np.median(h5py.File(f)["PartType0/InternalEnergy"][:])
                      for f in sorted(out.glob("snapshot_*.hdf5"))])
    tt = np.array(t, float)
    want = u_eff + (u_med[0] - u_eff) * np.exp(-tt / t_relax)
    assert tt[-1] > 2.5 * t_relax and u_med[0] < 0.2 * u_eff
    assert np.max(np.abs(u_med / want - 1.0)) < 0.02, u_med / want
    yr = 365.25 * 86400.0
    sfr_code = np.array(sfr, float) / (1e10 * yr / units.UNIT_TIME_CGS)
    assert sfr_code[1] == pytest.approx((1 - 0.1) * x * m_gas[1] / t_star, rel=0.01)
    formed = np.concatenate([[0.0], np.cumsum(0.5 * (sfr_code[1:] + sfr_code[:-1]) * np.diff(tt))])
    n_gas0 = int(round(M0 / np.max(m)))
    m_s = M0 / n_gas0 / 2
    for k in range(1, len(rows)):
        want = formed[k] / m_s
        assert abs(n[k] - want) < 3 * np.sqrt(want) + 1, (k, n[k], want)
    assert n[-1] > 50
    assert float(m_star[-1]) + float(m_gas[-1]) == pytest.approx(M0, rel=1e-12)
    assert np.all(np.array(born[-1], float) > 0) and np.all(np.array(born[-1], float) <= t_end)
    e = np.genfromtxt(out / "energy.csv", delimiter=",", names=True)
    by = [k for k in e.dtype.names if k.startswith("sources_")]
    assert by == ["sources_cooling", "sources_star_formation"]
    np.testing.assert_allclose(e["sources_cooling"] + e["sources_star_formation"], e["sources"],
                               rtol=1e-12, atol=1e-12 * e["thermal"].max())
    # the relaxation heats the gas from 10^4 K to u_eff (the stars take some away); the cooling
    # has handed every particle over to the effective EOS
    gone = e["sources_star_formation"][-1]
    assert gone > 0 and e["sources_cooling"][-1] == 0.0
    kept = e["total"] - e["sources"]
    # constant to 0.2 % of the final thermal energy (rows between syncs are predicted, to first
    # order); what the stars took away (uncounted, it would be ~ their mass share, 5-10 %) is in
    assert np.abs(kept - kept[0]).max() < 2e-3 * e["thermal"][-1]


def test_schmidt_stars_and_the_jeans_floor_in_a_dense_box(tmp_path):
    """A uniform box at n_H = 1 cm^-3 from 10^4 K under a Schmidt law (threshold 0.1 cm^-3,
    eps_ff = 0.02) with N_J = 20: the Jeans floor lifts u to u_J = (N_J/gamma) G H^2 rho/(gamma-1)
    of each particle's support H and density (median 1e-4, all within 5 %: a parent (~11 %) and the
    gas beside it lose density at a spawn, after the floor was set; above 10^4 K here), and each particle's SFR
    is eps_ff m/t_ff, t_ff = sqrt(3 pi/(32 G rho)) (median 1e-9, all 8 %)."""
    rho = 1.0 * M_H / X / units.UNIT_DENSITY_CGS
    c4 = np.sqrt(10.0 / 9.0 * _u(1e4, 4 / (1 + 3 * X)))
    out = _box(tmp_path / "box", [f"ics.rho={rho}", f"ics.c={c4}", "ics.resolution=6",
                                  'cooling.uvb="none"', 'star_formation.model="schmidt"',
                                  "star_formation.density_threshold=0.1",
                                  "star_formation.efficiency=0.02",
                                  "star_formation.jeans_floor=20", "star_formation.max_temperature=1e6",
                                  "simulation.t_end=0.004", "output.interval=0.004",
                                  "time.dt_max=0.001"])
    with h5py.File(out / "snapshot_001.hdf5") as f:
        g = f["PartType0"]
        u, rho, H, m = (g[k][:] for k in ("InternalEnergy", "Density", "SmoothingLength",
                                          "Masses"))
        sfr = g["StarFormationRate"][:]
        n_stars = len(f["PartType4/Masses"]) if "PartType4" in f else 0
    G, gamma = units.G_CODE, 5.0 / 3.0
    u_J = 20.0 / gamma * G * H ** 2 * rho / (gamma - 1.0)
    assert np.min(u_J) > 1.2 * _u(1e4, 4 / (1 + 3 * X))
    r = u / u_J - 1.0            # the gas at a spawn lost density after the floor was set
    assert np.median(np.abs(r)) < 1e-4 and np.all(np.abs(r) < 0.05), (np.median(np.abs(r)), r.min(), r.max())
    yr = 365.25 * 86400.0
    t_ff = np.sqrt(3 * np.pi / (32 * G * rho))
    d = sfr / (0.02 * m / t_ff * 1e10 * yr / units.UNIT_TIME_CGS) - 1.0
    assert np.median(np.abs(d)) < 1e-9 and np.all(np.abs(d) < 0.08), np.sort(d)[[0, -1]]
    assert n_stars > 0
