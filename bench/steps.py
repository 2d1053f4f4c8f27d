"""Where a run's steps go: the hydro passes, gravity, the physics modules and everything
around them, on a real run directory.

    python bench/steps.py [RUNDIR] [--set section.key=VALUE ...] [--t-end 0.1] [--energy-every 1]

Default: runs/kh_contrast10 at --set ics.resolution=128 (90,002 particles, 2D, P-SPH, quintic),
which has most gas in one bin and its contact layer two bins below: a mix of all-active and
~5 %-active steps.  `python bench/steps.py runs/disk_wind --t-end 0.01 --energy-every 10`
times the disk with cooling, star formation and winds.  The ICs and the integrator are built
as `galsph run` builds them (config, [time] settings, entropy floor, gravity, physics modules);
the first forces and one step (compiling or loading the kernels) are excluded, then the run
advances to --t-end with an energy row every --energy-every steps as `galsph run` writes them.  Reported: steps, wall time
per step, the exclusive time (a part called inside another counts only in itself) of the
density and force passes, gravity, each module's timestep, rates and events hooks, the
application of the events (spawns, re-sorting, the neighbours' refresh), the energies and the
rest (drift and prediction, tree, kicks, timestep bins, checks), particle updates per second and
peak memory.  Run it with NUMBA_NUM_THREADS=1 to compare single-core costs.
"""
import argparse
import resource
import sys
import time
from pathlib import Path


ROOT = Path(__file__).resolve().parents[1]


class Timers:
    """Exclusive wall time per label of wrapped callables: time spent in a wrapped callable
    called from another is taken off the caller's."""

    def __init__(self):
        self.spent, self.stack = {}, []

    def wrap(self, obj, attr, label):
        f = getattr(obj, attr)
        self.spent.setdefault(label, 0.0)

        def timed(*args, **kw):
            w = time.perf_counter()
            self.stack.append(0.0)
            try:
                return f(*args, **kw)
            finally:
                inner = self.stack.pop()
                total = time.perf_counter() - w
                self.spent[label] += total - inner
                if self.stack:
                    self.stack[-1] += total
        setattr(obj, attr, timed)

    def reset(self):
        for k in self.spent:
            self.spent[k] = 0.0


def main():
    from galsph import run as R
    from galsph.cli import _overrides
    ap = argparse.ArgumentParser()
    ap.add_argument("rundir", nargs="?", default=str(ROOT / "runs" / "kh_contrast10"))
    ap.add_argument("--set", action="append", default=None)
    ap.add_argument("--t-end", type=float, default=0.1)
    ap.add_argument("--energy-every", type=int, default=1)
    a = ap.parse_args()
    sets = a.set if a.set is not None else (["ics.resolution=128"]
                                            if a.rundir.endswith("kh_contrast10") else [])
    s = R.prepare(Path(a.rundir), _overrides(sets))
    t0, n_start = s.config.simulation["t_begin"], s.parts.n
    it = R.make_integrator(s, R.make_gravity(s, R.pm_mesh(s)))
    clock = Timers()
    clock.wrap(it.hydro, "density", "density pass")
    clock.wrap(it.hydro, "force", "force pass")
    clock.wrap(it, "_gravity", "gravity")
    for m in it.modules:
        for hook in ("timestep", "rates", "events"):
            clock.wrap(m, hook, f"{m.NAME}: {hook}")
    clock.wrap(it, "_apply_events", "events applied")
    clock.wrap(it, "energies", "energies")
    it.start(**s.thermal)
    it.step(t0 + a.t_end)                  # compiles or loads every kernel once
    it.energies()
    if it.t >= t0 + a.t_end:
        sys.exit(f"bench/steps.py: --t-end {a.t_end:g} is reached in one step; give a longer one")
    clock.reset()
    n0, u0, w0 = it.step_count, it.updates, time.perf_counter()
    while it.t < t0 + a.t_end:
        it.step(t0 + a.t_end)
        if it.step_count % a.energy_every == 0:
            it.energies()
    wall = time.perf_counter() - w0
    steps, updates = it.step_count - n0, it.updates - u0
    hyd = clock.spent["density pass"] + clock.spent["force pass"]
    import numba
    print(f"{a.rundir} {' '.join(sets)}: N = {n_start} at the start, {s.parts.n} at the end, "
          f"numba {numba.__version__} with {numba.get_num_threads()} threads")
    print(f"{steps} steps to t = {it.t:g}: {1e3 * wall / steps:.1f} ms per step, "
          f"{updates / steps / s.parts.n:.1%} of the end's particles active per step on average")
    for label, t in clock.spent.items():
        print(f"  {label:28s} {t:8.2f} s  {t / wall:6.1%}")
    rest = wall - sum(clock.spent.values())
    print(f"  {'the rest':28s} {rest:8.2f} s  {rest / wall:6.1%}")
    print(f"{updates / wall:.3g} particle updates/s ({updates / hyd:.3g} in the hydro passes "
          f"alone); peak memory {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")


if __name__ == "__main__":
    main()
