"""Compile a run's force pass and step kernels into numba's cache from a second process.

On a cold cache (a first run, or the first after galsph's sources changed), `galsph run` starts
`python -m galsph.warm RUNDIR OVERRIDES` beside itself (`start`).  While the run builds its ICs
and compiles its tree and density pass, this process compiles on the other core what the run
needs next — the force pass, the timestep bins and the limiter, the drift, the kicks, the state
check and the energies — on a small lattice of the run's kind, so that the run loads them from
the cache.  It changes no result: the run compiles whatever it does not find there.
"""
from __future__ import annotations

import atexit
import json
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

SPACING = 8           # lattice cells along the shortest side of the box
MIN_CORES = 2


def cache_is_cold() -> bool:
    """True when numba's cache of these sources holds no force pass yet."""
    cache = os.environ.get("NUMBA_CACHE_DIR")
    return bool(cache) and not any(Path(cache).glob("*/force.force_pass-*.nbi"))


def start(rundir, overrides) -> subprocess.Popen | None:
    """The helper process for a run (None on a warm cache or a single core); it is stopped when
    this process exits, if it has not finished by then."""
    if (os.cpu_count() or 1) < MIN_CORES or not cache_is_cold():
        return None
    proc = subprocess.Popen([sys.executable, "-m", "galsph.warm", os.fspath(rundir),
                             json.dumps(overrides or {})], stdin=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    atexit.register(stop, proc)
    return proc


def stop(proc) -> None:
    if proc is not None and proc.poll() is None:
        proc.terminate()
        proc.wait()


def lattice(setup):
    """Gas on a cubic lattice filling the run's box (unit box sides where a side is 0), at
    unit density, entropy, pressure and signal speed, support radius 1.9 spacings."""
    from .particles import Particles
    dim = setup.hydro_params.dim
    side = np.where(setup.box[:dim] > 0, setup.box[:dim], 1.0)
    d = float(side.min()) / SPACING
    axes = [(np.arange(max(int(round(L / d)), 1)) + 0.5) * d for L in side]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, dim)
    n = grid.shape[0]
    pos = np.zeros((n, 3))
    pos[:, :dim] = grid
    p = Particles.gas(pos, np.zeros((n, 3)), np.full(n, float(np.prod(side)) / n),
                      h=np.full(n, 1.9 * d))
    p.A[:] = 1.0
    return p


def prime(setup) -> None:
    """Run the force pass and one step's kernels of the set-up's integrator on a lattice."""
    from .run import make_integrator
    p = lattice(setup)
    integ = make_integrator(replace(setup, parts=p))
    integ._sort_and_build()
    hy = integ.hydro
    s = hy.state(p)
    for a in (p.rho, p.rho_bar, p.P_bar, p.c, p.v_sig, s.y, s.x_density):
        a[:] = 1.0
    gas = integ.gas
    everyone = np.arange(p.n)
    stages = (lambda: hy.force(p, integ.tree, gas, frame=integ.frame()),
              lambda: integ._begin_segment(integ.t + 1.0),
              lambda: integ._drift(integ.t + 1e-3, ~gas),
              lambda: integ._close_kick(everyone),
              lambda: integ.check_state(),
              lambda: integ.energies())
    with np.errstate(all="ignore"):
        for stage in stages:
            try:
                stage()
            except Exception:           # a kernel not compiled here is compiled by the run
                pass


def main(argv) -> int:
    from .run import configure
    rundir, overrides = Path(argv[0]), json.loads(argv[1])
    prime(configure(rundir, overrides))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
