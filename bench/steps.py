"""Where a run's steps go: the hydro passes vs everything around them, on a real run directory.

    python bench/steps.py [RUNDIR] [--set section.key=VALUE ...] [--t-end 0.1] [--energy-every 1]

Default: runs/kh_contrast10 at --set ics.resolution=128 (90,002 particles, 2D, P-SPH, quintic),
which has most gas in one bin and its contact layer two bins below: a mix of all-active and
~5 %-active steps.  The ICs and the integrator are built as `galsph run` builds them
(config, [time] settings, entropy floor, physics sources; self-gravity is not supported
here); the first forces and one step (compiling or loading the kernels) are excluded, then
the run advances to --t-end with an energy row every --energy-every steps as `galsph run`
writes them.  Reported: steps, wall time per step, the share of the density and force passes,
the rest (drift and prediction, tree, kicks, timestep bins, checks, energies), particle
updates per second and peak memory.  Run it with NUMBA_NUM_THREADS=1 to compare
single-core costs.
"""
import argparse
import resource
import sys
import time
from pathlib import Path


ROOT = Path(__file__).resolve().parents[1]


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
    if s.config.gravity["on"]:
        sys.exit("bench/steps.py: self-gravity runs are not supported (hydro only)")
    t0 = s.config.simulation["t_begin"]
    it = R.make_integrator(s)
    hydro = it.hydro
    spent = {"density": 0.0, "force": 0.0}
    for name in spent:
        f = getattr(hydro, name)

        def timed(*args, _f=f, _name=name, **kw):
            w = time.perf_counter()
            out = _f(*args, **kw)
            spent[_name] += time.perf_counter() - w
            return out
        setattr(hydro, name, timed)
    it.start(**s.thermal)
    it.step(t0 + a.t_end)                  # compiles or loads every kernel once
    it.energies()
    if it.t >= t0 + a.t_end:
        sys.exit(f"bench/steps.py: --t-end {a.t_end:g} is reached in one step; give a longer one")
    spent["density"] = spent["force"] = 0.0
    n0, u0, w0 = it.step_count, it.updates, time.perf_counter()
    while it.t < t0 + a.t_end:
        it.step(t0 + a.t_end)
        if it.step_count % a.energy_every == 0:
            it.energies()
    wall = time.perf_counter() - w0
    steps, updates = it.step_count - n0, it.updates - u0
    hyd = spent["density"] + spent["force"]
    import numba
    print(f"{a.rundir} {' '.join(sets)}: N = {s.parts.n}, numba {numba.__version__} with "
          f"{numba.get_num_threads()} threads")
    print(f"{steps} steps to t = {it.t:g}: {1e3 * wall / steps:.1f} ms per step, "
          f"{updates / steps / s.parts.n:.1%} of the particles active per step on average")
    print(f"density {spent['density']:.2f} s, force {spent['force']:.2f} s "
          f"({hyd / wall:.0%}), the rest {wall - hyd:.2f} s ({1 - hyd / wall:.0%})")
    print(f"{updates / wall:.3g} particle updates/s ({updates / hyd:.3g} in the hydro passes "
          f"alone); peak memory {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")


if __name__ == "__main__":
    main()
