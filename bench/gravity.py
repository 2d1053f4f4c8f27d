"""Tree gravity benchmark: galsph vs pytreegrav at matched accuracy (issue 4).

    python bench/gravity.py [--n 1e5 1e6] [--models uniform plummer] [--sample 2000]

For each N and model: galsph's tree build (Morton sort + octree) and walk (node moments +
accelerations) at theta = 0.7, interactions per particle, and the relative force error against
a direct sum over `--sample` random particles (median, 99th percentile); then pytreegrav
(`pip install pytreegrav`; Accel with quadrupole moments, parallel) at decreasing theta until
its 99th-percentile error is below galsph's; its time at galsph's error is interpolated (in
log error) between the two bracketing theta: the matched comparison.  Softening: spline support 0.01 (Plummer, a = 1) or 0.3 spacing (uniform unit cube).
Numba runs on both cores in both codes (warm caches; first calls excluded).
"""
import argparse
import time

import numpy as np


def model(name, n):
    from galsph.ics.spheres import plummer
    if name == "uniform":
        rng = np.random.default_rng(2)
        return rng.random((n, 3)), np.full(n, 1.0 / n), 0.3 * n ** (-1 / 3)
    pos, _, mass = plummer(n, r_max=20.0)
    return pos, mass, 0.01


def errors(acc, ref):
    e = np.linalg.norm(acc - ref, axis=1) / np.linalg.norm(ref, axis=1)
    return float(np.median(e)), float(np.percentile(e, 99))


def best_of(f, repeat=2):
    t = np.inf
    out = None
    for _ in range(repeat):
        w = time.perf_counter()
        out = f()
        t = min(t, time.perf_counter() - w)
    return t, out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=float, nargs="+", default=[1e5, 1e6])
    ap.add_argument("--models", nargs="+", default=["uniform", "plummer"])
    ap.add_argument("--sample", type=int, default=2000)
    ap.add_argument("--theta", type=float, default=0.7)
    a = ap.parse_args()
    from galsph import gravity, tree
    try:
        import pytreegrav
    except ImportError:
        pytreegrav = None
        print("pytreegrav not installed (pip install pytreegrav): galsph only")
    warm = model("plummer", 20000)              # compile both codes outside the timings
    gravity.accelerations(*warm, theta=a.theta)
    if pytreegrav is not None:
        for name in a.models:
            w = model(name, 20000)
            pytreegrav.Accel(w[0], w[1], np.full(20000, w[2]), theta=0.7, parallel=True,
                             quadrupole=True)
    rows = []
    for n in [int(x) for x in a.n]:
        for name in a.models:
            pos, mass, eps = model(name, n)
            soft = np.full(n, eps)
            rng = np.random.default_rng(5)
            sample = rng.choice(n, size=min(a.sample, n), replace=False)
            ref, _ = gravity.direct_sum(pos, mass, soft, targets=sample)
            period = np.zeros(3)

            def build():
                order = tree.sort_order(pos, period)
                p, m, h = pos[order], mass[order], soft[order]
                return order, p, m, h, tree.build(p, h, period)
            t_build, (order, p, m, h, tr) = best_of(build)
            t_walk, (acc_s, _, ni) = best_of(lambda: gravity.tree_accelerations(
                tr, p, m, h, theta=a.theta))
            acc = np.empty_like(acc_s)
            acc[order] = acc_s
            med, p99 = errors(acc[sample], ref)
            t_g = t_build + t_walk
            line = (f"N={n:.0e} {name:8s} galsph theta={a.theta}: build {t_build:.3f} s, walk "
                    f"{t_walk:.3f} s, {t_g / n * 1e6:.2f} us/particle, {ni.mean():.0f} "
                    f"interactions/particle, error median {med:.2e} p99 {p99:.2e}")
            print(line, flush=True)
            if pytreegrav is None:
                continue
            curve = []                     # (p99, time) of pytreegrav over theta
            for th in (0.85, 0.7, 0.6, 0.5):
                t_p, acc_p = best_of(lambda: pytreegrav.Accel(pos, mass, soft, theta=th,
                                                              parallel=True, quadrupole=True), 1)
                pm, pp = errors(acc_p[sample], ref)
                curve.append((pp, t_p))
                print(f"    pytreegrav theta={th}: {t_p:.3f} s ({t_p / n * 1e6:.2f} us/particle), "
                      f"error median {pm:.2e} p99 {pp:.2e}", flush=True)
                if pp < p99:
                    break
            match = None
            for (e1, t1), (e2, t2) in zip(curve, curve[1:]):
                if e2 <= p99 <= e1:        # interpolate pytreegrav's time in log(p99)
                    f = np.log(e1 / p99) / np.log(e1 / e2)
                    match = t1 + f * (t2 - t1)
            if match:
                print(f"    matched at p99 = {p99:.2e}: pytreegrav {match:.3f} s (interpolated), "
                      f"galsph {t_g:.3f} s: galsph is {match / t_g:.2f}x pytreegrav's speed",
                      flush=True)
            else:
                print("    no pytreegrav theta bracketed galsph's error", flush=True)
            rows.append((n, name, t_g, p99, match))


if __name__ == "__main__":
    main()
