"""Checkpoints and restarts (issue 5): bit-exact continuation, clean stops, kills, corrupt files."""
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numba
import numpy as np
import pytest

from galsph import cli
from galsph.io import checkpoint as ckpt
from galsph.io.snapshot import read_snapshot
from galsph.run import Run

RUNS = Path(__file__).resolve().parents[1] / "runs"

PROBLEMS = {   # small versions of the run directories, individual timesteps (the default)
    "sod": ("sod", ["ics.resolution=32", "simulation.box_size=[2.0, 0.25, 0.25]",
                    "simulation.t_end=0.1", "output.times=[0.05]"]),
    "sedov": ("sedov", ["ics.resolution=14", "simulation.t_end=0.01", "output.times=[0.004]"]),
    "evrard": ("evrard", ["ics.n=1500", "simulation.t_end=0.3", "output.times=[0.1]"]),
    # a source term with state of its own (the OU amplitudes), updated every 0.01
    "turbulence": ("turbulence", ["ics.resolution=6", "simulation.t_end=0.3",
                                  "output.interval=0.1", "turbulence.acceleration=1.0"]),
    # periodic TreePM: the mesh size is fixed at the start and kept in the checkpoints
    "turbulence_gravity": ("turbulence", ["ics.resolution=6", "simulation.t_end=0.3",
                                          "output.interval=0.1", "turbulence.acceleration=1.0",
                                          "gravity.on=true", "gravity.G=1",
                                          "gravity.softening={ gas = 0.1 }"]),
    # cooling with a UV background (the electron abundances are solve guesses: checkpointed)
    "sedov_cooling": ("sedov", ["ics.resolution=14", "simulation.t_end=0.01",
                                "output.times=[0.004]", "cooling.on=true", 'cooling.uvb="fg09"',
                                "cooling.redshift=2.0", "cooling.timestep_factor=0.1"]),
    # SH03 star formation and winds in a uniform box at 10 n_th: stars spawned and winds
    # launched and recoupled before and after the restart (keyed random numbers, module state)
    "sf_winds": ("cooling_box", ["ics.rho=0.0041787", "ics.c=15.288", "ics.resolution=6",
                                 'cooling.uvb="none"', 'star_formation.model="sh03"',
                                 'winds.model="sh03"', "winds.free_travel_length=0.5",
                                 "simulation.t_end=0.004", "output.interval=0.002",
                                 "time.dt_max=0.001"]),
    # comoving: gas and dark matter, TreePM, the timeline in ln a
    # (dt_max large: the gravity criterion spreads the bins)
    "zeldovich": ("zeldovich_pancake", ["ics.resolution=8", "cosmology.z_end=30.0",
                                        "time.dt_max=1.0", "output.redshifts=[60.0]"]),
    # a cosmological box from its own 2LPT ICs: the PM step (its own timeline, here cut by
    # the displacement limit) under way
    "cosmo_gas": ("cosmo_gas", ["ics.resolution=8", "cosmology.z_end=15.0", "time.dt_max=1.0",
                                "output.redshifts=[33.0]"]),
}


def _copy(name, dest):
    dest.mkdir(parents=True)
    shutil.copy(RUNS / name / "config.toml", dest / "config.toml")
    return dest


def _overrides(sets):
    return cli._overrides(sets + ["output.progress=false"])


def _final_state(rundir):
    arrays, meta = ckpt.read_checkpoint(ckpt.checkpoints(rundir / "output" / "restart")[0])
    return arrays, meta


def _assert_same_run(a, b):
    """Byte-identical particle arrays (every field of the store, the scheme state and the tree),
    the same snapshots, the same energy.csv and timestep rows (but the wall-clock column)."""
    sa, ma = _final_state(a)
    sb, mb = _final_state(b)
    assert sorted(sa) == sorted(sb)
    differ = [k for k in sa if not np.array_equal(sa[k], sb[k])]
    assert not differ, differ
    assert ma["integrator"] == mb["integrator"]
    snaps = sorted(p.name for p in (a / "output").glob("snapshot_*.hdf5"))
    assert snaps == sorted(p.name for p in (b / "output").glob("snapshot_*.hdf5"))
    for name in snaps:
        pa, _ = read_snapshot(a / "output" / name)
        pb, _ = read_snapshot(b / "output" / name)
        for field, arr in pa.arrays().items():
            assert np.array_equal(arr, getattr(pb, field)), (name, field)
    assert (a / "output/energy.csv").read_text() == (b / "output/energy.csv").read_text()

    def rows(d):
        lines = (d / "output/timesteps.csv").read_text().splitlines()
        return [ln.split(",")[:5] + ln.split(",")[6:] for ln in lines]
    assert rows(a) == rows(b)


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("problem", list(PROBLEMS))
def test_restart_is_bit_exact(tmp_path, problem, threads):
    if threads > numba.config.NUMBA_NUM_THREADS:
        pytest.skip("needs 2 numba threads")
    name, sets = PROBLEMS[problem]
    before = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        full = _copy(name, tmp_path / "full")
        out = Run(full, _overrides(sets)).execute()
        assert out.stopped is None
        n_steps = _final_state(full)[1]["integrator"]["step_count"]
        assert n_steps >= 20
        split = _copy(name, tmp_path / "split")
        out = Run(split, _overrides(sets), max_steps=n_steps // 2).execute()
        assert out.stopped == f"--max-steps {n_steps // 2}"
        mid, meta = _final_state(split)      # stopped inside a segment, with bins that differ
        if "cooling" in problem:
            assert np.all(mid["extra/ElectronAbundance"][mid["particles/ptype"] == 0] > 0)
        assert meta["integrator"]["ti"] < 2 ** 56
        if not problem.startswith("turbulence"):     # (uniform gas: one bin for all)
            assert len(np.unique(mid["particles/time_bin"])) > 1
        if problem == "cosmo_gas":                      # stopped inside a PM step
            is_open, _, ti_pm = meta["integrator"]["pm"]
            assert is_open and ti_pm < meta["integrator"]["ti"]
        if problem == "sf_winds":                       # stars and winds on both sides
            n_mid = int(np.sum(mid["particles/ptype"] == 4))
            assert n_mid > 0 and mid["module/winds/launched"][0] > 0
        if problem == "turbulence_gravity":             # 432 particles: at least 16 cells
            assert meta["pm_mesh"] == 16
        out = Run(split, _overrides(sets), restart=True).execute()
        assert out.stopped is None
    finally:
        numba.set_num_threads(before)
    _assert_same_run(full, split)
    if problem == "sf_winds":
        end, _ = _final_state(split)
        assert np.sum(end["particles/ptype"] == 4) > n_mid


def test_checkpoints_do_not_change_the_run_and_keep_the_newest(tmp_path):
    sets = ["simulation.t_end=0.05"]
    plain = _copy("sod_1d", tmp_path / "plain")
    Run(plain, _overrides(sets)).execute()
    often = _copy("sod_1d", tmp_path / "often")
    Run(often, _overrides(sets + ["restart.every_steps=3", "restart.keep=3"])).execute()
    _assert_same_run(plain, often)
    kept = ckpt.checkpoints(often / "output" / "restart")
    assert len(kept) == 3
    assert (often / "output/restart/latest").read_text().strip() == kept[0].name


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "galsph", *map(str, args)],
                          capture_output=True, text=True, timeout=600)


KILL_SETS = ["--set", "restart.every_steps=1", "--set", "output.interval=0.01", "--quiet"]


def test_kill_at_random_moments_always_restarts_to_the_same_end(tmp_path):
    """SIGKILL ten times at random moments (most of the wall time is spent writing a checkpoint
    every step and a snapshot every 0.01): every file left under its final name is intact, and
    the restarted run ends in the same state as an uninterrupted one."""
    ref = _copy("sod_1d", tmp_path / "ref")
    assert _cli("run", ref, *KILL_SETS).returncode == 0
    run = _copy("sod_1d", tmp_path / "killed")
    rng = random.Random(5)
    kills = 0
    started = False
    while kills < 10:
        args = ["run", run, *KILL_SETS] + (["--restart"] if started else ["--overwrite"])
        proc = subprocess.Popen([sys.executable, "-m", "galsph", *map(str, args)],
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        deadline = time.time() + 60
        while not (run / "output" / "timesteps.csv").exists() and time.time() < deadline:
            time.sleep(0.02)             # running (past the imports), then at a random moment
        time.sleep(rng.uniform(0.0, 1.5))
        if proc.poll() is not None:
            break                        # finished before the kill
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        kills += 1
        found = ckpt.checkpoints(run / "output" / "restart")
        for path in found:
            ckpt.read_checkpoint(path)     # raises on a truncated or corrupt file
        for snap in (run / "output").glob("snapshot_*.hdf5"):
            read_snapshot(snap)
        started = bool(found)
    assert kills >= 5, kills
    res = _cli("run", run, *KILL_SETS, "--restart")
    assert res.returncode == 0, res.stderr
    _assert_same_run(ref, run)


def test_sigterm_exits_3_with_a_checkpoint_and_restart_finishes(tmp_path):
    sets = ["--set", "simulation.t_end=0.1", "--quiet"]
    ref = _copy("sod_1d", tmp_path / "ref")
    assert _cli("run", ref, *sets).returncode == 0
    run = _copy("sod_1d", tmp_path / "run")
    proc = subprocess.Popen([sys.executable, "-m", "galsph", "run", str(run), *sets,
                             "--set", "restart.every_steps=1"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    while not ckpt.checkpoints(run / "output" / "restart") and proc.poll() is None:
        time.sleep(0.01)                 # stepping
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 3, err
    assert "stopped (SIGTERM)" in err and "--restart" in err
    res = _cli("run", run, *sets, "--restart")
    assert res.returncode == 0, res.stderr
    _assert_same_run(ref, run)


def test_stop_file_and_max_run_time_stop_cleanly(tmp_path):
    sets = ["simulation.t_end=0.05"]
    ref = _copy("sod_1d", tmp_path / "ref")
    Run(ref, _overrides(sets)).execute()
    run = _copy("sod_1d", tmp_path / "run")
    (run / "STOP").touch()
    out = Run(run, _overrides(sets)).execute()
    assert out.stopped == "STOP file" and not (run / "STOP").exists()
    assert out.checkpoint is not None and out.checkpoint.exists()
    out = Run(run, _overrides(sets + ["restart.max_run_time=1e-9"]), restart=True).execute()
    assert out.stopped.startswith("[restart] max_run_time")
    assert len(ckpt.checkpoints(run / "output" / "restart")) == 2
    Run(run, _overrides(sets), restart=True).execute()
    _assert_same_run(ref, run)
    rc = cli.main(["run", str(run), "--restart", "--quiet"])     # finished: nothing to redo
    assert rc == 0


def _tree_bytes(d):
    return {p: p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


def test_restart_refuses_a_physics_change_and_allows_output_changes(tmp_path, capsys):
    run = _copy("sod_1d", tmp_path / "run")
    Run(run, _overrides(["simulation.t_end=0.05"]), max_steps=20).execute()
    before = _tree_bytes(run)
    rc = cli.main(["run", str(run), "--restart", "--set", "hydro.gamma=1.5"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1, err
    assert "[hydro] gamma = 1.5: a restart cannot change it" in err[0] and "1.4" in err[0]
    assert _tree_bytes(run) == before
    rc = cli.main(["run", str(run), "--restart", "--quiet", "--set", "simulation.t_end=0.06",
                   "--set", "output.interval=0.02"])
    err = capsys.readouterr().err
    assert rc == 0, err
    # 0.02 and 0.04 lie inside the step segment [0, 0.05] in progress: no synchronised state
    assert "output times 0.02, 0.04 fall inside the step segment in progress" in err
    snaps = sorted((run / "output").glob("snapshot_*.hdf5"))
    assert [read_snapshot(p)[1]["Time"] for p in snaps] == [0.0, pytest.approx(0.06)]


def test_corrupt_newest_checkpoint_is_reported_and_the_previous_used(tmp_path, capsys):
    sets = ["simulation.t_end=0.05"]
    ref = _copy("sod_1d", tmp_path / "ref")
    Run(ref, _overrides(sets)).execute()
    run = _copy("sod_1d", tmp_path / "run")
    Run(run, _overrides(sets + ["restart.every_steps=10", "restart.keep=5"]),
        max_steps=45).execute()
    found = ckpt.checkpoints(run / "output" / "restart")
    newest = found[0]
    import h5py
    with h5py.File(newest, "r") as f:
        offset = f["particles/pos"].id.get_offset()
    data = bytearray(newest.read_bytes())
    data[offset + 1000] ^= 0x01                        # one flipped bit in the positions
    newest.write_bytes(bytes(data))
    with pytest.raises(ckpt.CheckpointError, match="checksum mismatch|unreadable"):
        ckpt.read_checkpoint(newest)
    second = found[1]
    second.write_bytes(second.read_bytes()[:4096])     # and a truncated one below it
    rc = cli.main(["run", str(run), "--restart", "--quiet", "--set", "simulation.t_end=0.05"])
    err = capsys.readouterr().err
    assert rc == 0, err
    assert newest.name in err and second.name in err
    assert (newest.parent / (newest.name + ".corrupt")).exists()
    _assert_same_run(ref, run)


def test_restart_without_checkpoint_and_info_of_a_checkpoint(tmp_path, capsys):
    run = _copy("sod_1d", tmp_path / "run")
    rc = cli.main(["run", str(run), "--restart"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "no valid checkpoint" in err[0]
    Run(run, _overrides(["simulation.t_end=0.01"])).execute()
    path = ckpt.checkpoints(run / "output" / "restart")[0]
    assert cli.main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "checksum OK" in out and "PartType0: 450 particles" in out
    assert "particles/A" in out and "median" in out and "time 0.01" in out
    assert cli.main(["info", str(run / "output" / "snapshot_001.hdf5")]) == 0
    out = capsys.readouterr().out
    assert "redshift 0" in out and "InternalEnergy" in out and "NumPart_Total" in out


def test_from_snapshot_continues_a_run(tmp_path):
    sets = ["simulation.t_end=0.1", "output.times=[0.05]"]
    ref = _copy("sod_1d", tmp_path / "ref")
    Run(ref, _overrides(sets)).execute()
    run = _copy("sod_1d", tmp_path / "run")
    snap = ref / "output" / "snapshot_001.hdf5"
    out = Run(run, _overrides(sets), from_snapshot=snap).execute()
    assert out.stopped is None
    a, ha = read_snapshot(ref / "output" / "snapshot_002.hdf5")
    b, hb = read_snapshot(run / "output" / "snapshot_001.hdf5")
    assert ha["Time"] == hb["Time"] == pytest.approx(0.1)
    ia, ib = np.argsort(a.ids), np.argsort(b.ids)
    # not bit-exact (a snapshot has no mid-step state), but the same solution to ~1e-3
    assert np.max(np.abs(a.rho[ia] - b.rho[ib])) < 0.02
    assert np.mean(np.abs(a.rho[ia] - b.rho[ib])) < 2e-3


def _gadget_ics(path, n=400, u=1.5, **changes):
    """A GADGET-style IC file as other tools write it: MassTable mass, uint32 ids, InternalEnergy,
    no smoothing lengths; `changes` break it for the bad-input tests."""
    import h5py
    rng = np.random.default_rng(1)
    pos = rng.random((n, 3)) * np.array([1.0, 1.0, 1.0])
    vel = np.zeros((n, 3))
    ids = np.arange(1, n + 1, dtype=np.uint32)
    uu = np.full(n, u)
    fields = {"Coordinates": pos, "Velocities": vel, "ParticleIDs": ids, "InternalEnergy": uu}
    for k, v in changes.items():
        if callable(v):
            fields[k] = v(fields.get(k))
        elif v is None:
            fields.pop(k, None)
        else:
            fields[k] = v
    with h5py.File(path, "w") as f:
        h = f.create_group("Header")
        h.attrs["NumPart_ThisFile"] = np.array([n, 0, 0, 0, 0, 0], np.uint32)
        h.attrs["NumPart_Total"] = np.array([n, 0, 0, 0, 0, 0], np.uint32)
        h.attrs["MassTable"] = np.array([fields.pop("mass", 1.0 / n), 0, 0, 0, 0, 0])
        h.attrs["Time"] = 0.0
        h.attrs["BoxSize"] = 1.0
        h.attrs["NumFilesPerSnapshot"] = fields.pop("files", 1)
        h.attrs["Flag_Entropy_ICs"] = fields.pop("entropy_ics", 0)
        g = f.create_group("PartType0")
        for k, v in fields.items():
            if k.startswith("PartType"):
                f.create_group(k).create_dataset("Coordinates", data=v)
            else:
                g.create_dataset(k, data=v)


GADGET_RUN = """[simulation]
dimensions = 3
box_size = [1.0, 1.0, 1.0]
t_end = 0.01
[ics]
problem = "file"
path = "ics.hdf5"
[hydro]
gamma = 1.6666666666666667
[output]
progress = false
"""


def test_gadget_ic_file_with_masstable_and_internal_energy(tmp_path):
    run = tmp_path / "g"
    run.mkdir()
    (run / "config.toml").write_text(GADGET_RUN)
    _gadget_ics(run / "ics.hdf5")
    assert cli.main(["run", str(run)]) == 0
    p, hdr = read_snapshot(run / "output" / "snapshot_000.hdf5")
    assert p.n == 400 and np.all(p.mass == 1.0 / 400)
    g = 5.0 / 3.0
    u = p.A * p.rho_bar ** (g - 1) / (g - 1)
    np.testing.assert_allclose(u, 1.5, rtol=1e-5)          # u -> A iterated for P-SPH
    assert np.all(p.h > 0)
    # GADGET's Flag_Entropy_ICs = 1: the InternalEnergy block holds the entropy A
    run2 = tmp_path / "g2"
    run2.mkdir()
    (run2 / "config.toml").write_text(GADGET_RUN)
    _gadget_ics(run2 / "ics.hdf5", u=0.7, entropy_ics=1)
    assert cli.main(["run", str(run2)]) == 0
    p2, _ = read_snapshot(run2 / "output" / "snapshot_000.hdf5")
    np.testing.assert_array_equal(p2.A, 0.7)


BAD_ICS = {   # name: (changes to the GADGET file, expected message fragment)
    "nan position": ({"Coordinates": lambda a: np.where(np.arange(len(a))[:, None] == 7, np.nan, a)},
                     "non-finite Coordinates for 1 particle(s) (ids [8])"),
    "inf velocity": ({"Velocities": lambda a: np.where(np.arange(len(a))[:, None] == 3, np.inf, a)},
                     "non-finite Velocities"),
    "zero mass": ({"mass": 0.0}, "PartType0/Masses"),
    "negative mass": ({"Masses": lambda a: -np.ones(400)}, "non-positive mass"),
    "negative energy": ({"InternalEnergy": lambda a: a - 3.0}, "non-positive internal energy"),
    "nan energy": ({"InternalEnergy": lambda a: np.where(np.arange(400) == 0, np.nan, a)},
                   "non-finite internal energy"),
    "zero density": ({"Density": lambda a: np.zeros(400)}, "non-positive Density"),
    "duplicate ids": ({"ParticleIDs": lambda a: np.where(a == 5, 6, a).astype(np.uint32)},
                      "duplicate particle ids: 1 id(s) used more than once (e.g. [6])"),
    "outside box": ({"Coordinates": lambda a: a + np.array([0.0, 1.5, 0.0])},
                    "y outside the periodic box [0, 1]"),
    "missing coordinates": ({"Coordinates": None}, "missing dataset PartType0/Coordinates"),
    "no thermal": ({"InternalEnergy": None}, "missing dataset PartType0/InternalEnergy"),
    "unknown type": ({"PartType7": np.zeros((2, 3))}, "unknown particle type PartType7"),
    "multi-file": ({"files": 4}, "NumFilesPerSnapshot = 4"),
    "wrong shape": ({"Velocities": lambda a: a[:, :2]}, "has shape (400, 2)"),
}


@pytest.mark.parametrize("name", list(BAD_ICS))
def test_bad_ic_file_exit_2_one_line_nothing_written(tmp_path, capsys, name):
    changes, expect = BAD_ICS[name]
    run = tmp_path / "g"
    run.mkdir()
    (run / "config.toml").write_text(GADGET_RUN)
    _gadget_ics(run / "ics.hdf5", **changes)
    rc = cli.main(["run", str(run)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1, err
    assert expect in err[0] and "ics.hdf5" in err[0], err[0]
    assert not (run / "output").exists()


def test_nan_during_the_run_stops_it_with_a_crash_snapshot(tmp_path, capsys, monkeypatch):
    from galsph.hydro import Hydro
    run = _copy("sod_1d", tmp_path / "run")
    force = Hydro.force
    calls = []

    def poisoned(self, parts, tree, active, **kw):
        force(self, parts, tree, active, **kw)
        calls.append(1)
        if len(calls) == 30:
            parts.acc[np.flatnonzero(active)[0]] = np.nan
    monkeypatch.setattr(Hydro, "force", poisoned)
    rc = cli.main(["run", str(run), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and len(err) == 1, err
    assert "non-finite acc for 1 particle(s) (ids [" in err[0] and "crash_029.hdf5" in err[0]
    parts, hdr = read_snapshot(run / "output" / "crash_029.hdf5")
    bad = np.asarray(hdr["CrashParticleIDs"]).reshape(-1)
    assert bad.size == 1 and f"ids [{bad[0]}]" in err[0]


def test_gadget_ic_file_with_dark_matter_from_the_masstable(tmp_path):
    """Gas plus PartType1 whose masses are only in the header MassTable (no Masses dataset)."""
    import h5py
    run = tmp_path / "g"
    run.mkdir()
    (run / "config.toml").write_text(GADGET_RUN)
    _gadget_ics(run / "ics.hdf5")
    rng = np.random.default_rng(4)
    with h5py.File(run / "ics.hdf5", "a") as f:
        h = f["Header"].attrs
        h["NumPart_ThisFile"] = np.array([400, 50, 0, 0, 0, 0], np.uint32)
        h["NumPart_Total"] = np.array([400, 50, 0, 0, 0, 0], np.uint32)
        mt = h["MassTable"]
        mt[1] = 0.02
        h["MassTable"] = mt
        g = f.create_group("PartType1")
        g.create_dataset("Coordinates", data=rng.random((50, 3)))
        g.create_dataset("Velocities", data=np.zeros((50, 3)))
        g.create_dataset("ParticleIDs", data=np.arange(1001, 1051, dtype=np.uint32))
    assert cli.main(["run", str(run)]) == 0
    p, hdr = read_snapshot(run / "output" / "snapshot_000.hdf5")
    assert list(hdr["NumPart_ThisFile"][:2]) == [400, 50]
    np.testing.assert_array_equal(p.mass[p.ptype == 1], 0.02)
    assert np.all(p.h[p.ptype == 1] == 0) and np.all(p.h[p.ptype == 0] > 0)


def test_a_checkpoint_without_the_decoupled_flag_restarts_the_same(tmp_path):
    """A checkpoint written before the store had `decoupled` restarts with every particle
    coupled and ends where the uninterrupted run does."""
    sets = ["simulation.t_end=0.05"]
    full = _copy("sod_1d", tmp_path / "full")
    Run(full, _overrides(sets)).execute()
    split = _copy("sod_1d", tmp_path / "split")
    Run(split, _overrides(sets), max_steps=10).execute()
    path = ckpt.checkpoints(split / "output" / "restart")[0]
    arrays, meta = ckpt.read_checkpoint(path)
    del arrays["particles/decoupled"]
    ckpt.write_checkpoint(path, arrays, meta)
    Run(split, _overrides(sets), restart=True).execute()
    _assert_same_run(full, split)


def test_a_run_does_not_depend_on_the_thread_count(tmp_path):
    """The same run with 1 and 2 numba threads ends in byte-identical state (gather-form sums,
    no reductions whose order depends on the threads): the comoving pancake, gas and dark
    matter with tree and PM gravity."""
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs 2 numba threads")
    name, sets = PROBLEMS["zeldovich"]
    before = numba.get_num_threads()
    try:
        for threads in (1, 2):
            numba.set_num_threads(threads)
            Run(_copy(name, tmp_path / str(threads)), _overrides(sets)).execute()
    finally:
        numba.set_num_threads(before)
    _assert_same_run(tmp_path / "1", tmp_path / "2")
