"""Smoke test of the validation suite (`galsph validate --level smoke`): every problem at a tiny
resolution, with loose tolerances that a wrong scheme still fails."""
import re

import numpy as np
import pytest

from galsph import cli
from galsph.validation.problems import PROBLEMS, smoke_variants
from galsph.validation.suite import validate


@pytest.fixture(scope="module")
def rows(tmp_path_factory):
    out = tmp_path_factory.mktemp("validation")
    rows = validate(level="smoke", out=out, echo=lambda m: None)
    rows.append(out)
    return rows


def _rows(rows, problem):
    return [r for r in rows[:-1] if r.problem == problem]


def test_every_problem_reports_and_plots(rows):
    out = rows[-1]
    assert {r.problem for r in rows[:-1]} == set(PROBLEMS)
    for png in ("square.png", "galilean.png", "kh_growth.png", "gresho.png", "keplerian.png",
                "kh_mcnally.png", "kh_contrast10.png", "blob.png", "turbulence.png"):
        assert (out / png).stat().st_size > 10000, png


def test_square_psph_pressure_blip_much_smaller_than_density_sph(rows):
    r = _rows(rows, "square")[0]
    assert r.ok, r.data                      # >= 5x smaller mean |P - P0|/P0 at the edge
    assert r.data["density SPH"] > 0.2       # the density-SPH blip is really there


def test_square_keeps_its_corners_with_psph_only(rows):
    shape = [r for r in _rows(rows, "square") if "corner fill" in r.metric][0].data
    assert shape["P-SPH"] > 0.9 and shape["density SPH"] < 0.5, shape


def test_conductivity_reduces_the_density_sph_blip(rows):
    without = _rows(rows, "square")[0].data
    with_c = [r for r in _rows(rows, "square") if "conductivity" in r.metric][0].data
    assert with_c["density"] < 0.5 * without["density SPH"], (with_c, without)
    assert with_c["psph"] < without["P-SPH"] * 1.2


def test_galilean_invariance_to_round_off(rows):
    r, ref = _rows(rows, "galilean")
    for scheme in ("P-SPH", "density SPH"):
        assert r.data[scheme]["dv"] < 1e-9 and r.data[scheme]["dx"] < 1e-9, r.data
    # the boost changes the run no more than a displacement of 1e-13 lattice spacings does
    assert np.all(ref.data["ratio"] < 10), ref.data


def test_kh_growth_rate_near_linear_theory(rows):
    r = _rows(rows, "kh_growth")[0]
    d = r.data
    # 32^2 barely resolves the layer (d = 1 spacing): loose, but no growth or a wrong sign fails
    assert 0.6 < d["sigma"] / d["sigma_theory"] < 1.5, d
    # uniform density and entropy: the two schemes are the same scheme
    assert d["sigma_density"] == pytest.approx(d["sigma"], rel=0.02)
    boosted = [r for r in _rows(rows, "kh_growth") if "boost" in r.metric][0]
    assert boosted.ok, boosted.data              # Galilean invariance: within 1 %


def test_gresho_errors_small_and_smaller_with_the_wendland_kernel(rows):
    by_kernel = {r.data["kernel"]: r.data for r in _rows(rows, "gresho")}
    cubic, wc4 = by_kernel["cubic/20"], by_kernel["wendland_c4/50"]
    assert np.all(np.array(wc4["l1"]) < np.array(cubic["l1"]))
    assert max(cubic["l1"]) < 0.05 and max(wc4["l1"]) < 0.01


def test_kh_contact_psph_grows_density_sph_suppressed(rows):
    mc = _rows(rows, "kh_mcnally")[0].data
    assert mc["psph"][-1] > 2 * mc["psph"][0]             # the seeded mode grows
    c10 = _rows(rows, "kh_contrast10")[0].data
    # contrast 10: density SPH's surface tension holds the mode back
    assert c10["ratio"] > 2.0, c10
    assert c10["psph"][-1] > c10["psph"][0]


def test_blob_density_sph_holds_the_cloud_together_longer(rows):
    d = _rows(rows, "blob")[0].data
    assert d["psph"][-1] < d["density"][-1], d
    assert d["psph"][0] == d["density"][0] == 1.0


def test_driven_turbulence_reaches_a_subsonic_cascade(rows):
    slope, mach, _, k_peak = _rows(rows, "turbulence")[0].data["psph"]
    assert 0.15 < mach < 1.0, mach
    assert 1 <= k_peak <= 3, k_peak             # the energy sits at the driven wavenumbers
    assert slope < -1.5, slope                  # and falls off above them (8^3: H ~ L/5)


def test_keplerian_ring_keeps_circular_orbits_with_the_switch(rows):
    d = _rows(rows, "keplerian")[0].data
    orbits, intact, frac, j_drift, _ = d["cd"]
    assert intact and frac > 0.97, d
    assert j_drift < 0.05, d
    # constant alpha = 1 transports angular momentum: the profile drifts more (2.2x at 0.5 orbits)
    assert d["constant"][3] > 1.5 * j_drift, d


def test_validate_cli_rejects_unknown_problem(capsys):
    assert cli.main(["validate", "nonsense", "--level", "smoke"]) == 2
    assert "unknown validation problem 'nonsense'" in capsys.readouterr().err


def test_validate_cli_reuses_complete_runs_and_collects_every_problem(rows, capsys):
    """A second `galsph validate NAME` reuses the finished variants (no rerun) and the table file
    keeps the rows of every problem validated before, in the registry's order."""
    out = rows[-1]
    before = (out / "square" / "P-SPH" / "output" / "snapshot_000.hdf5").stat().st_mtime_ns
    assert cli.main(["validate", "square", "--level", "smoke", "--out", str(out)]) == 0
    assert (out / "square" / "P-SPH" / "output" / "snapshot_000.hdf5").stat().st_mtime_ns == before
    printed = capsys.readouterr().out
    assert "| square |" in printed and "| gresho |" not in printed
    lines = (out / "table_smoke.md").read_text().splitlines()
    problems = [ln.split("|")[1].strip() for ln in lines[2:]]
    assert list(dict.fromkeys(problems)) == list(PROBLEMS)


def test_validate_one_variant_reports_only_when_the_problem_is_complete(rows, tmp_path, capsys):
    """--variant runs just that variant; the problem's rows wait for the others; an unknown
    label is a one-line error listing the variants."""
    out = tmp_path / "v"
    assert cli.main(["validate", "galilean", "--level", "smoke", "--out", str(out),
                     "--variant", "P-SPH"]) == 0
    err = capsys.readouterr().err
    assert "reported once these are complete: density SPH, P-SPH boosted" in err
    assert not (out / "galilean" / "rows_smoke.json").exists()
    assert (out / "galilean" / "P-SPH" / "output" / "snapshot_000.hdf5").exists()
    assert not (out / "galilean" / "density_SPH").exists()
    assert cli.main(["validate", "square", "--level", "smoke", "--out", str(rows[-1]),
                     "--variant", "density SPH"]) == 0       # the others are complete: reported
    assert "| square |" in capsys.readouterr().out
    assert cli.main(["validate", "square", "--level", "smoke", "--variant", "P-SPH 512"]) == 2
    err = capsys.readouterr().err
    assert "--variant 'P-SPH 512'" in err and "density SPH + conductivity" in err


def test_run_variant_extends_a_finished_run_and_restarts_on_a_physics_change(tmp_path):
    """A later t_end continues the finished variant from its end checkpoint (its first snapshot
    untouched, the result equal to a run made in one go); a changed physics setting or IC starts
    it afresh."""
    from galsph.io.snapshot import read_snapshot
    from galsph.validation.problems import RUNS
    from galsph.validation.suite import _reached, run_variant
    src = tmp_path / "src"
    src.mkdir()
    text = (RUNS / "square" / "config.toml").read_text()
    sets = {"ics.resolution": 12, "output.times": [], "output.interval": 0.02}
    (src / "config.toml").write_text(re.sub(r"t_end = \S+", "t_end = 0.04", text))
    dest = run_variant(src, tmp_path / "v", sets)
    first = dest / "output" / "snapshot_000.hdf5"
    stamp = first.stat().st_mtime_ns
    assert _reached(src, dest, sets) is True
    assert _reached(src, dest, sets | {"hydro.n_ngb": 24}) is None      # would start afresh
    (src / "config.toml").write_text(re.sub(r"t_end = \S+", "t_end = 0.08", text))
    assert _reached(src, dest, sets) is False                          # would be continued
    run_variant(src, dest, sets)
    assert first.stat().st_mtime_ns == stamp
    snaps = sorted((dest / "output").glob("snapshot_*.hdf5"))
    p, h = read_snapshot(snaps[-1])
    assert h["Time"] == pytest.approx(0.08) and len(snaps) == 5
    whole = run_variant(src, tmp_path / "whole", sets)
    q, _ = read_snapshot(sorted((whole / "output").glob("snapshot_*.hdf5"))[-1])
    np.testing.assert_array_equal(p.pos, q.pos)
    run_variant(src, dest, sets | {"hydro.n_ngb": 24})
    assert first.stat().st_mtime_ns != stamp
    stamp = first.stat().st_mtime_ns
    run_variant(src, dest, sets | {"hydro.n_ngb": 24, "ics.rho_in": 2.0})
    assert first.stat().st_mtime_ns != stamp


def test_overturn_counts_columns_with_an_overturned_interface():
    from galsph.particles import Particles
    from galsph.validation.measures import overturn
    g = (np.arange(64) + 0.5) / 64
    x, y = (a.ravel() for a in np.meshgrid(g, g, indexing="ij"))
    pos = np.column_stack([x, y, np.zeros_like(x)])
    p = Particles.gas(pos, np.zeros_like(pos), np.ones(len(x)))
    band = np.abs(y - 0.5) < 0.25
    wavy = np.abs(y - 0.5 - 0.05 * np.sin(4 * np.pi * x)) < 0.25
    blob = band | ((x < 0.5) & (y >= 0.8125) & (y < 0.9375))    # a lobe above a gap: S-shape
    for phase, expect in ((band, 0.0), (wavy, 0.0), (blob, 0.5)):
        p.A[:] = np.where(phase, 1.0, 10.0)
        assert overturn(p, [1.0, 1.0, 0.0]) == pytest.approx(expect), expect


def test_validate_status_lists_every_variant(rows, capsys):
    out = rows[-1]
    assert cli.main(["validate", "--status", "--level", "smoke", "--out", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == sum(len(smoke_variants(n, p)) for n, p in PROBLEMS.items())
    assert all("complete" in ln for ln in lines), lines
    assert cli.main(["validate", "square", "--status", "--out", str(out / "none")]) == 0
    assert all("not run" in ln for ln in capsys.readouterr().out.splitlines())
    # level full adds the long variants (contrast 10 at 256^2) to the default ones, same dirs
    for level, n in (("default", 4), ("full", 6)):
        assert cli.main(["validate", "kh_contrast10", "--status", "--level", level,
                         "--out", str(out / "none")]) == 0
        lines = capsys.readouterr().out.splitlines()
        assert len(lines) == n and (level == "full") == any("P-SPH 256" in ln for ln in lines)


def test_kh_rollup_report_gives_rows_per_resolution(rows, tmp_path):
    """Variants "P-SPH N" / "density SPH N" beside the default pair: one set of rows each."""
    from galsph.validation.problems import report_kh_rollup
    out = rows[-1]
    d = {"P-SPH": out / "kh_contrast10" / "P-SPH",
         "density SPH": out / "kh_contrast10" / "density_SPH"}
    dirs = d | {k + " 16": v for k, v in d.items()}
    got = report_kh_rollup(PROBLEMS["kh_contrast10"], dirs, tmp_path, "smoke")
    assert len(got) == 4 and sum("(16^2)" in r.metric for r in got) == 2
    assert got[0].data["ratio"] == got[2].data["ratio"]


def test_velocity_power_spectrum_of_one_mode():
    """A shear wave v_y = 0.3 sin(2 pi n x) on a lattice: all power in shell n, and its total
    1/2 <v^2> less the kernel-interpolation window (a few % at n = 1 for H = 2.2 spacings);
    the Shepard-normalised interpolation returns a constant field exactly."""
    from galsph.kernels import KERNELS
    from galsph.kernels import sigma as kernel_sigma
    from galsph.particles import Particles
    from galsph.analysis import sph_grid, velocity_power_spectrum
    m = 16
    g = (np.arange(m) + 0.5) / m
    pos = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    n = len(pos)
    h = np.full(n, 2.2 / m)
    ones = sph_grid(pos, np.full(n, 1.0 / n), np.full((n, 1), 0.7), h, 1.0, 24,
                    KERNELS["cubic"], kernel_sigma(KERNELS["cubic"], 3))
    np.testing.assert_allclose(ones, 0.7, rtol=1e-12)
    for mode, window in ((1, (0.9, 0.99)), (2, (0.7, 0.9))):
        vel = np.zeros_like(pos)
        vel[:, 1] = 0.3 * np.sin(2 * np.pi * mode * pos[:, 0])
        p = Particles.gas(pos, vel, np.full(n, 1.0 / n), h=h)
        p.rho[:] = 1.0
        k, E = velocity_power_spectrum(p, 1.0, 32)
        assert E[mode - 1] / E.sum() > 0.9999 and k[mode - 1] == mode
        assert window[0] < E.sum() / (0.5 * 0.3 ** 2 / 2) < window[1], E.sum()
