"""Cost follows work: wall time of a step with 1 % of the particles active vs all active.

    python bench/timesteps.py [--n 1e5] [--fraction 0.01] [--steps 64] [--profile]

Data: round(N^(1/3))^3 particles on a jittered cubic lattice in the periodic unit box (gas at
rest, P = 0.6, small velocity noise), pressure-entropy, cubic kernel, N_ngb = 48, Courant 0.1.
A source term holds the particles inside a central sphere holding `fraction` of them at a step
2^6 times shorter than everybody else's; the limiter then puts their neighbours in bins
between.  Reported: mean wall time of the steps where only the smallest bin is active, of the
steps where every particle is active, their ratio, particle updates per second of each, and
peak memory.  `--profile` prints cProfile's top entries of the small steps.
"""
import argparse
import resource
import time

import numpy as np


def setup(n, fraction, depth):
    from galsph.hydro import Hydro, HydroParams
    from galsph.coupling import Module
    from galsph.integrator import Integrator
    from galsph.particles import Particles
    m = max(2, int(round(n ** (1.0 / 3.0))))
    g = (np.arange(m) + 0.5) / m
    pos = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    rng = np.random.default_rng(1)
    pos = (pos + rng.uniform(-0.5, 0.5, pos.shape) * 1e-3 / m) % 1.0
    n = len(pos)
    vel = 1e-3 * rng.standard_normal(pos.shape)
    p = Particles.gas(pos, vel, np.full(n, 1.0 / n), h=np.full(n, 2.25 / m))
    radius = (3.0 * fraction / (4.0 * np.pi)) ** (1.0 / 3.0)
    period = np.ones(3)
    hydro = Hydro(HydroParams(dim=3, n_ngb=48.0), period)
    c = np.sqrt(5.0 / 3.0 * 0.6)
    dt_big = 0.1 * 2 * 2.25 / m / (2 * c)          # about the Courant step
    dt_small = dt_big / 2 ** depth

    class Blob(Module):
        """dt_small inside the central sphere (a module of the galsph.coupling protocol)."""
        NAME = "blob"

        def timestep(self, ctx, rows):
            r = np.linalg.norm(ctx.positions(rows) - 0.5, axis=1)
            return np.where(r < radius, dt_small, np.inf)

    it = Integrator(p, hydro, period, courant=0.1, dt_max=dt_big, dt_min=0.0, t_begin=0.0,
                    modules=[Blob()])
    it.start(A=np.full(n, 0.6))
    return it, n, dt_big


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=float, default=1e5)
    ap.add_argument("--fraction", type=float, default=0.01)
    ap.add_argument("--depth", type=int, default=6, help="smallest bin = largest bin + depth")
    ap.add_argument("--segments", type=int, default=2, help="segments of one largest step each")
    ap.add_argument("--profile", action="store_true")
    a = ap.parse_args()
    import numba
    t0 = time.perf_counter()
    it, n, dt_big = setup(int(a.n), a.fraction, a.depth)
    print(f"N = {n}, numba {numba.__version__} with {numba.get_num_threads()} threads; set-up "
          f"(incl. compile/cache load) {time.perf_counter() - t0:.1f} s")
    prof = None
    if a.profile:
        import cProfile
        prof = cProfile.Profile()
    small, full, rows = [], [], []
    t_end = 0.0
    for seg in range(a.segments + 1):          # the first segment warms up (compiles, bins)
        t_end += dt_big
        while it.t < t_end:
            few = seg > 0 and prof is not None
            if few:
                prof.enable()
            w = time.perf_counter()
            it.step(t_end)
            w = time.perf_counter() - w
            if few:
                prof.disable()
            if seg == 0:
                continue
            na = it.last["n_active"]
            rows.append((na, w))
            if na == n:
                full.append(w)
            elif na <= 1.5 * a.fraction * n:
                small.append(w)
    bins = np.bincount(it.parts.time_bin)
    print("particles per bin at the end:", {b: int(c) for b, c in enumerate(bins) if c})
    print(f"steps measured: {len(rows)}; all-active steps {len(full)}, smallest-bin-only steps "
          f"{len(small)} (mean active {np.mean([r[0] for r in rows if r[0] <= 1.5 * a.fraction * n]):.0f})")
    tf, tsm = np.mean(full), np.mean(small)
    na_small = np.mean([r[0] for r in rows if r[0] <= 1.5 * a.fraction * n])
    print(f"mean step wall time: all active {tf * 1e3:.1f} ms ({n / tf:.3g} updates/s), "
          f"{100 * na_small / n:.2f} % active {tsm * 1e3:.2f} ms ({na_small / tsm:.3g} updates/s)")
    print(f"ratio (1 % active / all active): {tsm / tf:.3f}")
    print(f"peak memory {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")
    if prof is not None:
        import pstats
        pstats.Stats(prof).sort_stats("tottime").print_stats(18)


if __name__ == "__main__":
    main()
