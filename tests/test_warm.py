"""The compile helper (galsph.warm): it compiles the kernels a run calls, with the run's types,
and `galsph run` starts it only on a cold cache."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from galsph import warm

ROOT = Path(__file__).resolve().parents[1]

# prime a set-up, then run it: a kernel whose signatures grow was compiled again by the run
SCRIPT = """
import json, sys
from pathlib import Path
from galsph import integrator, run, timestep, warm
from galsph.hydro import force
rundir, over = Path(sys.argv[1]), json.loads(sys.argv[2])
kernels = {"force_pass": force.force_pass, "kick": integrator.kick,
           "drift_predict": integrator.drift_predict, "state_ok": integrator.state_ok,
           "neighbour_max_bin": timestep.neighbour_max_bin,
           "kinetic_energy_momentum": integrator.kinetic_energy_momentum}
warm.prime(run.configure(rundir, over))
primed = {k: len(f.signatures) for k, f in kernels.items()}
run.Run(rundir, over, quiet=True).execute()
print(json.dumps({"primed": primed, "run": {k: len(f.signatures) for k, f in kernels.items()},
                  "cold": warm.cache_is_cold()}))
"""


@pytest.mark.parametrize("problem, over", [
    ("sod_bcc", {"ics.resolution": 16, "simulation.t_end": 0.002, "output.times": [0.001]}),
    ("kh_contrast10", {"simulation.t_end": 0.002, "output.times": [0.001]}),
])
def test_the_helper_compiles_what_the_run_calls(tmp_path, problem, over):
    import json
    rundir = tmp_path / problem
    rundir.mkdir()
    shutil.copy(ROOT / "runs" / problem / "config.toml", rundir)
    out = subprocess.run([sys.executable, "-c", SCRIPT, str(rundir), json.dumps(over)],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    res = json.loads(out.stdout.strip().splitlines()[-1])
    assert all(n == 1 for n in res["primed"].values()), res
    assert res["run"] == res["primed"], res          # the run found every one of them
    assert not res["cold"]


def test_the_cache_is_cold_until_it_holds_a_force_pass(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    assert warm.cache_is_cold()
    (tmp_path / "hydro_0123").mkdir()
    (tmp_path / "hydro_0123" / "density.solve_h_and_sums-229.py311.nbi").touch()
    assert warm.cache_is_cold()
    (tmp_path / "hydro_0123" / "force.force_pass-80.py311.nbi").touch()
    assert not warm.cache_is_cold()
    assert warm.start(tmp_path, {}) is None          # a warm cache: no helper


def test_a_run_on_a_cold_cache_starts_and_stops_the_helper(tmp_path, monkeypatch):
    """The helper runs beside a fresh run and is gone when the run returns."""
    from galsph import run
    rundir = tmp_path / "sod_bcc"
    rundir.mkdir()
    shutil.copy(ROOT / "runs" / "sod_bcc" / "config.toml", rundir)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "empty"))
    started = []
    real = warm.start

    def spy(*a):
        proc = real(*a)
        started.append(proc)
        return proc
    monkeypatch.setattr(warm, "start", spy)
    monkeypatch.setattr(subprocess, "Popen", lambda *a, **k: _Idle())
    r = run.Run(rundir, {"ics.resolution": 16, "simulation.t_end": 0.002,
                         "output.times": [0.001]}, quiet=True)
    assert isinstance(started[0], _Idle) and started[0].alive
    r.execute()
    assert not started[0].alive


class _Idle:
    """A stand-in for the helper process: alive until terminated."""

    def __init__(self):
        self.alive = True

    def poll(self):
        return None if self.alive else 0

    def terminate(self):
        self.alive = False

    def wait(self, timeout=None):
        return 0
