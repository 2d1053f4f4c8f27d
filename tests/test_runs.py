"""Run directories end to end through the CLI: Sod (1D, 3D, unequal masses) and Sedov."""
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from galsph.analysis import radial_profile
from galsph.exact import shock_radius
from galsph.io.snapshot import read_snapshot
from galsph.validation.measures import noh_metrics, riemann_l1

RUNS = Path(__file__).resolve().parents[1] / "runs"


def _run(rundir, *sets):
    args = [sys.executable, "-m", "galsph", "run", str(rundir), "--quiet", "--overwrite"]
    for s in sets:
        args += ["--set", s]
    res = subprocess.run(args, capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stderr
    return res


def _copy(name, tmp_path):
    dst = tmp_path / name
    shutil.copytree(RUNS / name, dst, ignore=shutil.ignore_patterns("output*", "*.png"))
    return dst


def _energy(outdir):
    e = np.genfromtxt(outdir / "energy.csv", delimiter=",", names=True)
    return e


SOD = ((1.0, 1.0, 0.0), (0.125, 0.1, 0.0))


@pytest.mark.parametrize("individual", [True, False])
@pytest.mark.parametrize("scheme", ["pressure-entropy", "density-entropy"])
def test_sod_1d(tmp_path, scheme, individual):
    run = _copy("sod_1d", tmp_path)
    res = _run(run, f"hydro.scheme={scheme}", f"time.individual={str(individual).lower()}")
    assert "snapshots in" in res.stdout
    parts, hdr = read_snapshot(run / "output" / "snapshot_001.hdf5")
    assert hdr["Time"] == pytest.approx(0.2) and hdr["SPHScheme"] == scheme
    l1 = riemann_l1(parts, hdr, *SOD, 1.4, 1.0, (0.6, 1.5))
    assert l1 < 0.010, l1
    e = _energy(run / "output")
    # a few times what the scheme achieves (max |dE/E| 7e-5 with individual steps, 3e-6 with
    # one global step); without the grad-h terms it is 5.6e-4
    dE = np.max(np.abs(e["total"] / e["total"][0] - 1))
    assert dE < (2e-4 if individual else 1e-5), dE
    steps = np.genfromtxt(run / "output" / "timesteps.csv", delimiter=",", names=True,
                          dtype=None, encoding="utf-8")
    pscale = np.sum(parts.mass) * np.max(np.abs(parts.vel))
    if individual:
        assert np.mean(steps["active"]) < 0.9 * parts.n      # the bins really differ
        # pair forces are evaluated at different times: O(dt^2) momentum error, not round-off
        assert np.max(np.abs(e["px"])) < 1e-6 * pscale
    else:
        assert np.all(steps["active"] == parts.n)
        assert np.max(np.abs(e["px"])) < 1e-13 * pscale


@pytest.mark.parametrize("scheme", ["pressure-entropy", "density-entropy"])
def test_sod_1d_with_conductivity_conserves_energy(tmp_path, scheme):
    run = _copy("sod_1d", tmp_path)
    _run(run, f"hydro.scheme={scheme}", "hydro.conductivity=0.25")
    parts, hdr = read_snapshot(run / "output" / "snapshot_001.hdf5")
    assert riemann_l1(parts, hdr, *SOD, 1.4, 1.0, (0.6, 1.5)) < 0.010
    e = _energy(run / "output")
    assert np.max(np.abs(e["total"] / e["total"][0] - 1)) < 2e-4      # achieved: 7e-5


def _sod3d(tmp_path, *extra):
    run = _copy("sod", tmp_path)
    _run(run, "ics.resolution=32", "simulation.box_size=[2.0, 0.25, 0.25]", *extra)
    parts, hdr = read_snapshot(sorted((run / "output").glob("snapshot_*.hdf5"))[-1])
    return run, parts, hdr


def test_sod_3d_conserves_and_converges(tmp_path):
    run, parts, hdr = _sod3d(tmp_path)
    l1 = riemann_l1(parts, hdr, *SOD, 1.4, 1.0, (0.6, 1.5))
    assert l1 < 0.025, l1                                   # achieved 0.015
    e = _energy(run / "output")
    assert np.max(np.abs(e["total"] / e["total"][0] - 1)) < 1.5e-4     # achieved 4e-5
    # momentum scale: total mass times the largest velocity
    pscale = np.sum(parts.mass) * np.max(np.abs(parts.vel))
    assert np.max(np.abs(np.column_stack([e["px"], e["py"], e["pz"]]))) < 1e-6 * pscale


def test_sod_3d_unequal_masses_against_the_exact_solution(tmp_path):
    """Equal spacing on both sides: masses differ by the density ratio 8 across the contact."""
    _, p_eq, h_eq = _sod3d(tmp_path / "eq")
    run, p_un, h_un = _sod3d(tmp_path / "un", "ics.spacing=equal")
    assert np.max(p_un.mass) / np.min(p_un.mass) == pytest.approx(8.0)
    l1_eq = riemann_l1(p_eq, h_eq, *SOD, 1.4, 1.0, (0.6, 1.5))
    l1_un = riemann_l1(p_un, h_un, *SOD, 1.4, 1.0, (0.6, 1.5))
    assert l1_un < 0.02, l1_un                              # achieved 0.0115
    assert l1_un < 1.5 * l1_eq, (l1_un, l1_eq)
    e = _energy(run / "output")
    assert np.max(np.abs(e["total"] / e["total"][0] - 1)) < 2.5e-4     # achieved 8.9e-5


def test_sedov_3d_small(tmp_path):
    run = _copy("sedov", tmp_path)
    _run(run, "ics.resolution=24", "output.times=[]")
    parts, hdr = read_snapshot(run / "output" / "snapshot_001.hdf5")
    box = np.asarray(hdr["BoxSizeXYZ"])
    rb, rho_b, _ = radial_profile(parts, 0.5 * box, box)
    R = rb[np.argmax(rho_b)]
    R_exact = shock_radius(1.0, 1.0, hdr["Time"], 5 / 3, 3)
    assert abs(R / R_exact - 1) < 0.08, (R, R_exact)
    e = _energy(run / "output")
    assert abs(e["total"][-1] / e["total"][0] - 1) < 0.01


def test_yt_reads_a_run_snapshot(tmp_path):
    yt = pytest.importorskip("yt")
    from galsph import units
    run = _copy("sod_1d", tmp_path)
    _run(run, "simulation.t_end=0.01")
    snap = run / "output" / "snapshot_001.hdf5"
    parts, _ = read_snapshot(snap)
    ds = yt.load(str(snap))
    rho = ds.all_data()[("gas", "density")].to("g/cm**3").value
    np.testing.assert_allclose(np.sort(rho), np.sort(parts.rho) * units.UNIT_DENSITY_CGS,
                               rtol=1e-10)


def test_ics_and_info_commands(tmp_path):
    run = _copy("sod_1d", tmp_path)
    res = subprocess.run([sys.executable, "-m", "galsph", "ics", str(run)],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    parts, hdr = read_snapshot(run / "output" / "ics.hdf5")
    assert hdr["Time"] == 0.0
    left = parts.pos[:, 0] < 0.8
    np.testing.assert_allclose(parts.rho[left & (parts.pos[:, 0] > 0.2)], 1.0, rtol=0.01)
    np.testing.assert_allclose(parts.P_bar[left & (parts.pos[:, 0] > 0.2)], 1.0, rtol=0.01)
    res = subprocess.run([sys.executable, "-m", "galsph", "info", str(run / "output" / "ics.hdf5")],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0 and "PartType0: 450 particles" in res.stdout
    res = subprocess.run([sys.executable, "-m", "galsph", "info", str(run / "nope.hdf5")],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 2 and "no such file" in res.stderr


def test_noh_2d_post_shock_density_and_shock_position(tmp_path):
    run = tmp_path / "noh2d"
    run.mkdir()
    (run / "config.toml").write_text(
        "[simulation]\ndimensions = 2\nbox_size = [2.0, 2.0]\nperiodic = false\nt_end = 0.6\n"
        '[ics]\nproblem = "noh"\nresolution = 40\nradius = 1.0\nlattice = "cubic"\n'
        "[hydro]\nn_ngb = 20\n[output]\ntimes = []\n")
    _run(run)
    parts, hdr = read_snapshot(run / "output" / "snapshot_001.hdf5")
    m = noh_metrics(parts, hdr)
    # achieved at 40^2: rho_post 14.27 (wall heating lowers it at this resolution), r_shock
    # 0.2145, |dE/E| 1.8e-4
    assert 13.6 < m["rho_post"] < 16.0, m["rho_post"]
    assert abs(m["r_shock"] / 0.2 - 1) < 0.1, m["r_shock"]
    e = _energy(run / "output")
    assert np.max(np.abs(e["total"] / e["total"][0] - 1)) < 5e-4


def test_dt_min_stops_the_run_with_a_crash_snapshot(tmp_path):
    run = _copy("sod_1d", tmp_path)
    args = [sys.executable, "-m", "galsph", "run", str(run), "--quiet", "--set", "time.dt_min=0.01"]
    res = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert res.returncode == 1
    assert "below [time] dt_min = 0.01" in res.stderr and "ids [" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    crash, = (run / "output").glob("crash_*.hdf5")
    parts, hdr = read_snapshot(crash)
    assert parts.n == 450


@pytest.mark.parametrize("scheme", ["pressure-entropy", "density-entropy"])
def test_evrard_collapse_conserves_energy(tmp_path, scheme):
    run = _copy("evrard", tmp_path)
    _run(run, "ics.n=3000", f"hydro.scheme={scheme}", "output.times=[]", "simulation.t_end=0.8")
    e = _energy(run / "output")
    # the sphere collapses (W deepens by half) and bounces; E = K + U + W is conserved
    assert e["potential"][-1] < 1.5 * e["potential"][0]
    assert np.max(np.abs(e["total"] / e["total"][0] - 1)) < 0.01
    parts, hdr = read_snapshot(run / "output" / "snapshot_001.hdf5")
    assert hdr["GravConst"] == 1.0
    w0 = -2.0 / 3.0                                    # -2/3 G M^2 / R for rho ~ 1/r
    assert e["potential"][0] == pytest.approx(w0, rel=0.03)


def test_periodic_gravity_needs_a_cube(tmp_path):
    run = _copy("sod_1d", tmp_path)
    args = [sys.executable, "-m", "galsph", "run", str(run), "--quiet", "--set", "gravity.on=true",
            "--set", "gravity.softening={ gas = 0.01 }"]
    res = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert res.returncode == 2, res.stderr
    assert "periodic gravity needs a cube in 3D" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    assert not (run / "output").exists()


def test_plummer_sphere_of_collisionless_particles_stays_in_equilibrium(tmp_path):
    from galsph.analysis import lagrangian_radii
    run = _copy("plummer", tmp_path)
    _run(run, "ics.n=3000", "simulation.t_end=5.0", "output.times=[]")
    p0, _ = read_snapshot(run / "output" / "snapshot_000.hdf5")
    p1, hdr = read_snapshot(run / "output" / "snapshot_001.hdf5")
    assert np.all(p1.ptype == 1) and hdr["NumPart_ThisFile"][1] == 3000
    r0, r1 = lagrangian_radii(p0), lagrangian_radii(p1)
    assert np.max(np.abs(r1 / r0 - 1)) < 0.08, r1 / r0
    e = _energy(run / "output")
    assert np.max(np.abs(e["total"] / e["total"][0] - 1)) < 5e-3
    assert e["total"][0] == pytest.approx(-3 * np.pi / 64, rel=0.03)   # Plummer: -3 pi G M^2/(64 a)


def test_disk_wind_end_to_end(tmp_path):
    """runs/disk_wind at 2,000 + 2,000 + 200 particles and a 2e8 Msun corona, P-SPH, for 29 Myr:
    it forms stars and launches winds, cooling takes energy out, mass is conserved, total
    energy - sources stays within 2e-3 of the initial kinetic energy (measured 4e-4), and
    analyse.py writes its table (an SFR above 0.5 Msun/yr) and figures."""
    import h5py
    run = _copy("disk_wind", tmp_path)
    _run(run, "ics.n_gas=2000", "ics.n_disk=2000", "ics.n_bulge=200", "ics.corona_mass=0.02",
         "simulation.t_end=0.03", "output.interval=0.005", "output.directory=output_pressure")
    out = run / "output_pressure"
    snaps = sorted(out.glob("snapshot_*.hdf5"))
    mass = []
    for p in (snaps[0], snaps[-1]):
        with h5py.File(p) as f:
            mass.append(sum(float(np.sum(f[k]["Masses"][...])) for k in f if k.startswith("PartType")))
            n_stars = f["Header"].attrs["NumPart_ThisFile"][4]
    assert mass[1] == pytest.approx(mass[0], rel=1e-12) and n_stars > 20
    e = _energy(out)
    drift = e["total"] - e["sources"]
    assert np.max(np.abs(drift - drift[0])) < 2e-3 * e["kinetic"][0]
    assert e["sources_winds"][-1] > 0 and e["sources_cooling"][-1] < 0
    res = subprocess.run([sys.executable, str(run / "analyse.py")], capture_output=True,
                         text=True, timeout=900)
    assert res.returncode == 0, res.stderr
    row = [r for r in (run / "disk_wind.md").read_text().splitlines() if "pressure-entropy" in r]
    assert len(row) == 1 and float(row[0].split("|")[3]) > 0.5, row      # SFR, Msun/yr
    assert (run / "disk_wind.png").exists() and (run / "disk_wind_maps.png").exists()
