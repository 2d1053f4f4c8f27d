"""Comoving integration (galaxy_physics.md §A): the a-factors of both schemes against flat
space, the constant comoving volume, comoving snapshots read by yt and by galsph."""
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from galsph import cli
from galsph.io.snapshot import read_snapshot
from galsph.run import Run
from galsph.units import UNIT_LENGTH_CGS, UNIT_MASS_CGS, u_from_temperature

RUNS = Path(__file__).resolve().parents[1] / "runs"
SCHEMES = ("pressure-entropy", "density-entropy")


def _run(name, dest, sets):
    dest.mkdir(parents=True)
    shutil.copy(RUNS / name / "config.toml", dest / "config.toml")
    Run(dest, cli._overrides(sets + ["output.progress=false"]), quiet=True).execute()
    return sorted((dest / "output").glob("snapshot_*.hdf5"))


SOD = ["ics.resolution=32", "simulation.box_size=[2.0, 0.25, 0.25]"]


@pytest.mark.parametrize("scheme", SCHEMES)
def test_comoving_sod_is_flat_sod_in_t_prime(tmp_path, scheme):
    """gamma = 5/3: x, p, rho_c, P_c evolve in t' = ∫dt/a^2 as flat space does in t, up to the
    Hubble term in the viscosity.  From z = 999 to 961.41 (t' = 12 with pressures 1e-4): the
    density and entropy of each particle agree with the flat run to 2 % (a wrong exponent of the
    hydro kick, the drift or the entropy kick is off by factors of a^(-1) = 1000)."""
    sets = SOD + [f"hydro.scheme={scheme}"]
    c = _run("comoving_sod", tmp_path / "c", sets)
    f = _run("comoving_sod", tmp_path / "f", sets + ["cosmology.on=false",
                                                      "simulation.t_end=12.0"])
    pc, hc = read_snapshot(c[-1])
    pf, hf = read_snapshot(f[-1])
    p0, _ = read_snapshot(f[0])
    assert hc["ComovingIntegrationOn"] == 1 and hf["ComovingIntegrationOn"] == 0
    assert hc["Redshift"] == pytest.approx(961.4126680779793, rel=1e-12)
    ic, jf, j0 = np.argsort(pc.ids), np.argsort(pf.ids), np.argsort(p0.ids)
    assert np.sum(pf.A[jf] > 1.1 * p0.A[j0]) > 20         # the shock heated the gas
    rel = lambda x, y: np.abs(x / y - 1)
    assert np.mean(rel(pc.rho[ic], pf.rho[jf])) < 2e-3
    assert np.max(rel(pc.rho[ic], pf.rho[jf])) < 0.05
    assert np.mean(rel(pc.A[ic], pf.A[jf])) < 2e-3
    # positions within 2 % of how far the shock moved (0.26; the Hubble term in the viscosity
    # shifts it by ~1 %); velocities: p = a^(3/2) * stored
    assert np.max(np.abs(pc.pos[ic, 0] - pf.pos[jf, 0])) < 5e-3
    p = pc.vel[ic, 0] * hc["Time"] ** 1.5
    assert np.mean(np.abs(p - pf.vel[jf, 0])) < 0.01 * np.max(np.abs(pf.vel[:, 0]))


def test_constant_comoving_volume_and_yt(tmp_path):
    """A uniform box at rest (SWIFT's ConstantCosmoVolume, small): rho_c and A constant, u a^2
    constant (T proportional to (1+z)^2), no peculiar velocity; the snapshot read by yt with no
    arguments is cosmological, lengths in comoving kpc/h, physical density rho_c h^2 a^-3."""
    snaps = _run("constant_cosmo_volume", tmp_path / "v",
                 ["ics.resolution=8", "ics.lattice=cubic", "cosmology.HubbleParam=0.7",
                  "cosmology.z_end=9.0", "output.redshifts=[50.0, 20.0]", "time.dt_max=0.05"])
    assert len(snaps) == 4
    base, h0 = read_snapshot(snaps[0])
    with h5py.File(snaps[0]) as f0:
        u0 = f0["PartType0/InternalEnergy"][...]
    np.testing.assert_allclose(u0, u_from_temperature(100.0, 1.22, 5 / 3), rtol=1e-10)
    for s in snaps[1:]:
        p, h = read_snapshot(s)
        a = h["Time"]
        np.testing.assert_allclose(p.rho, base.rho, rtol=1e-10)
        np.testing.assert_allclose(p.A, base.A, rtol=1e-12)
        with h5py.File(s) as f:
            u = f["PartType0/InternalEnergy"][...]
            assert f["PartType0/Velocities"].attrs["convention"] == b"sqrt(a) dx/dt"
            assert f["PartType0/Density"].attrs["a_scaling"] == -3.0
            assert f["PartType0/Density"].attrs["h_scaling"] == 2.0
            assert f["PartType0/Pressure"].attrs["a_scaling"] == pytest.approx(-5.0)
        np.testing.assert_allclose(u * a ** 2, u0 * h0["Time"] ** 2, rtol=1e-10)
        assert np.max(np.abs(p.vel)) < 1e-12
    yt = pytest.importorskip("yt")
    yt.set_log_level(40)
    ds = yt.load(str(snaps[-1]))
    p, h = read_snapshot(snaps[-1])
    assert ds.cosmological_simulation == 1
    assert ds.current_redshift == pytest.approx(9.0, rel=1e-10)
    assert ds.hubble_constant == pytest.approx(0.7)
    assert float(ds.length_unit.to("kpccm/h").v) == pytest.approx(1.0, rel=1e-12)
    assert float(ds.domain_width.to("kpccm/h").v[0]) == pytest.approx(64000.0)
    rho = ds.all_data()["gas", "density"].to("g/cm**3").v
    expect = p.rho[0] * 0.7 ** 2 / h["Time"] ** 3 * UNIT_MASS_CGS / UNIT_LENGTH_CGS ** 3
    assert rho.mean() == pytest.approx(expect, rel=1e-6)


def test_comoving_run_continues_from_its_snapshot(tmp_path):
    """--from-snapshot of a comoving snapshot: the start at its a, velocities back to p; the
    pancake's velocities then match the continued run's reference to its first step."""
    sets = ["ics.resolution=8", "cosmology.z_end=40.0", "output.redshifts=[60.0]",
            "time.dt_max=0.05"]
    snaps = _run("zeldovich_pancake", tmp_path / "a", sets)
    mid, hm = read_snapshot(snaps[1])
    assert hm["Redshift"] == pytest.approx(60.0)
    b = tmp_path / "b"
    b.mkdir()
    shutil.copy(RUNS / "zeldovich_pancake" / "config.toml", b / "config.toml")
    run = Run(b, cli._overrides(sets[1:] + ["output.progress=false"]), quiet=True,
              from_snapshot=snaps[1])
    assert run.setup.cosmology.a_begin == pytest.approx(1 / 61)
    i = np.argsort(run.setup.parts.ids)
    j = np.argsort(mid.ids)
    # the run's velocity variable p = a^2 dx/dt = a^(3/2) * the stored sqrt(a) dx/dt
    np.testing.assert_allclose(run.setup.parts.vel[i], mid.vel[j] * (1 / 61) ** 1.5, rtol=1e-12)
    run.execute()
    end_a, _ = read_snapshot(snaps[-1])
    end_b, hb = read_snapshot(sorted((b / "output").glob("snapshot_*.hdf5"))[-1])
    assert hb["Redshift"] == pytest.approx(40.0)
    ia, ib = np.argsort(end_a.ids), np.argsort(end_b.ids)
    v = np.abs(end_a.vel[ia, 0]).max()
    assert np.max(np.abs(end_a.vel[ia, 0] - end_b.vel[ib, 0])) < 1e-3 * v


@pytest.mark.parametrize("scheme", SCHEMES)
def test_pair_speed_is_physical_with_the_hubble_flow(scheme):
    """Force pass with a frame (a, H): w_ij = a^((3 gamma - 5)/2) min(Δp.Δx + a^2 H r^2, 0)/r.
    A peculiar contraction p = -eps x slower than the Hubble flow (eps = a^2 H / 2) is a
    physical expansion: no viscosity, v_sig = 2 c; a faster one (eps = 3 a^2 H) gives
    v_sig = 2 c + 3 fac_mu (eps - a^2 H) r_max exactly (gamma = 1.4, so fac_mu = a^-0.4)."""
    from galsph import tree
    from galsph.hydro import Frame, Hydro, HydroParams
    from galsph.ics.lattice import lattice
    from galsph.particles import Particles
    m, gamma, a, H = 16, 1.4, 0.25, 3.0
    pos = lattice([0, 0, 0], [1, 1, 1], [m, m, m], "cubic")
    n = len(pos)
    period = np.zeros(3)
    frame = Frame(a, H, 0.0)
    fac_mu = a ** (0.5 * (3 * gamma - 5))
    centre = pos.mean(axis=0)
    for eps in (0.5 * a * a * H, 3.0 * a * a * H):
        p = Particles.gas(pos, -eps * (pos - centre), np.full(n, 1.0 / n), h=np.full(n, 0.15))
        p.reorder(tree.sort_order(p.pos, period))
        t = tree.build(p.pos, p.h, period)
        hy = Hydro(HydroParams(scheme=scheme, dim=3, n_ngb=48.0, gamma=gamma,
                               viscosity="constant", alpha=1.0), period)
        hy.init_entropy(p, t, u=np.ones(n))
        tree.refit_hmax(t, p.h)
        hy.force(p, t, np.ones(n, bool), frame=frame, heating=p.add_field("du_visc"))
        ins = np.all(np.abs(p.pos - centre) < 0.1, axis=1)     # full neighbourhoods
        c = p.c[ins]
        if eps < a * a * H:
            np.testing.assert_allclose(p.v_sig[ins], 2 * c, rtol=1e-10)
            assert np.all(p.extra["du_visc"] == 0.0)          # no pair approaches anywhere
            continue
        d = np.linalg.norm(p.pos[ins][:, None, :] - p.pos[None, :, :], axis=-1)
        reach = (d < np.maximum(p.h[ins][:, None], p.h[None, :])) & (d > 0)
        r_max = np.where(reach, d, 0.0).max(axis=1)
        expect = 2 * c + 3 * fac_mu * (eps - a * a * H) * r_max
        np.testing.assert_allclose(p.v_sig[ins], expect, rtol=1e-6)
        assert np.all(p.extra["du_visc"][ins] > 0)


def test_pancake_grows_as_linear_theory():
    """Gravity in comoving coordinates: the pancake's dark matter and gas, 16^3 each from z = 100
    to 10 (the displacement grows tenfold), keep the Zel'dovich velocities v_pec = -H0 (1+z_c)
    (1+z)^(-1/2) sin(kq)/k: the dark matter's projection on the exact wave within 1 % of 1, the
    profiles to 3 % of the amplitude (16 sheets per wavelength on a 32^3 mesh distort the wave
    by ~2 %; a gravity kick with the wrong power of a misses by factors of 10)."""
    from galsph.exact import zeldovich
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        snaps = _run("zeldovich_pancake", Path(d) / "p",
                     ["ics.resolution=16", "cosmology.z_end=10.0", "output.redshifts=[]"])
        p0, h0 = read_snapshot(snaps[0])
        p, h = read_snapshot(snaps[-1])
    assert h["Redshift"] == pytest.approx(10.0)
    L = h["BoxSize"]
    x = p.pos[:, 0] - 0.5 * L
    ex = zeldovich.pancake_profile(x, 10.0, 1.0, L)
    v = p.vel[:, 0] * np.sqrt(h["Time"])                   # peculiar, km/s
    amp = np.max(np.abs(ex["v"]))
    for kind in (0, 1):
        sel = p.ptype == kind
        assert np.mean(np.abs(v[sel] - ex["v"][sel])) < 0.03 * amp, kind
    dm = p.ptype == 1
    assert np.mean(v[dm] * ex["v"][dm]) / np.mean(ex["v"][dm] ** 2) == pytest.approx(1, abs=0.01)
    # each particle where its Lagrangian coordinate (from the ICs) puts it now
    q = zeldovich.lagrangian_coordinate(p0.pos[:, 0] - 0.5 * L, h0["Redshift"], 1.0, L)
    q = q[np.argsort(p0.ids)][np.argsort(np.argsort(p.ids))]
    x_exact = zeldovich.comoving_position(q, 10.0, 1.0, L)
    D = zeldovich.growth(10.0, 1.0)
    err = np.abs((x - x_exact + 0.5 * L) % L - 0.5 * L)
    assert np.mean(err) < 0.03 * D * L / (2 * np.pi)
