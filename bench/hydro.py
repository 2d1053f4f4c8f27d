"""Hydro benchmark: one full density + force evaluation on a 3D lattice (DESIGN.md §5).

    python bench/hydro.py [--n 1e5 1e6] [--ngb 32 48 64] [--repeat 3] [--cold] [--json FILE]

Data: round(N^(1/3))^3 particles on a cubic lattice in the periodic unit box, jittered by a
deterministic uniform random offset of 1e-3 lattice spacing; equal masses (rho = 1), A = 1,
gamma = 5/3, cubic kernel, pressure-entropy scheme with the Cullen-Dehnen switch; velocities
0.05 [sin(2 pi x_k) + sin(2 pi x_k+1)] + 0.01 N(0,1), so div v, curl v and the switch do work.

Every (N, N_ngb) runs in its own subprocess (hidden `--worker` flag, JSON on stdout) so that
peak memory is not polluted by other runs.  Each worker measures:
  compile   time of the very first tree build and density+force call of the process, done on a
            tiny 8^3 lattice (with a warm numba cache this is cache-load time; `--cold` adds one
            extra worker with a fresh GALSPH_CACHE_DIR to report a cold compile)
  tree      sort_order + reorder + build: first build from lattice order, then best of
            --repeat rebuilds of the already sorted data (the per-step case)
  density   hy.density is called once to converge h (reported as h_solve), then best of
            --repeat further calls (h converged: the realistic per-step cost); cpu/wall is
            process CPU time over wall time of that call (about 2 if both cores worked)
  force     best of --repeat hy.force calls
  combined  N / (t_density + t_force): the headline, vs. the 2.5e5/s target (SWIFT beside
            galsph on this machine: bench/swift_sod.py)
  B/part    peak RSS (ru_maxrss) after the hydro passes / N, and the same minus the peak after
            imports + warm-up (net); measured before the neighbour lists and the cKDTree baseline
  ngb       mean neighbours with r < H_i (self included) from tree.neighbour_lists (only for
            N <= --lists-max, it allocates N*ngb int64) and from the cKDTree counts
  kd        baseline: scipy cKDTree(pos, boxsize=1) build + query_ball_point(pos, r=h,
            workers=2, return_length=True) with the converged h; particles/s = N / total
"""
import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

TARGET = 2.5e5
L = 1.0


def lattice(n, seed=1):
    m = max(2, int(round(n ** (1.0 / 3.0))))
    a = L / m
    g = (np.arange(m) + 0.5) * a
    pos = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    rng = np.random.default_rng(seed)
    pos += rng.uniform(-0.5, 0.5, pos.shape) * 1e-3 * a
    pos %= L
    s = np.sin(2.0 * np.pi * pos / L)
    vel = 0.05 * (s + s[:, [1, 2, 0]]) + 0.01 * rng.standard_normal(pos.shape)
    return pos, vel


def setup(n, ngb):
    """Particles (lattice order), Hydro; h0 from the mean density."""
    from galsph.hydro import Hydro, HydroParams
    from galsph.particles import Particles
    pos, vel = lattice(n)
    n = pos.shape[0]
    h0 = (ngb / (4.0 / 3.0 * np.pi * n)) ** (1.0 / 3.0) * L
    p = Particles.gas(pos, vel, np.full(n, L ** 3 / n), h=np.full(n, h0))
    p.A[:] = 1.0
    period = np.array([L, L, L])
    hy = Hydro(HydroParams(dim=3, kernel="cubic", n_ngb=float(ngb), gamma=5.0 / 3.0), period)
    return p, hy, period


def build_tree(p, hy, period):
    from galsph import tree
    order = tree.sort_order(p.pos, period)
    p.reorder(order)
    return tree.build(p.pos, p.h, period)


def timed(f):
    w, c = time.perf_counter(), time.process_time()
    out = f()
    return time.perf_counter() - w, time.process_time() - c, out


def first_call(ngb=48.0):
    """Tree build and density+force on a tiny lattice: compile / cache-load time."""
    from galsph import tree
    p, hy, period = setup(512, ngb)
    t_tree, _, t = timed(lambda: build_tree(p, hy, period))
    active = np.ones(p.n, dtype=bool)

    def hydro():
        hy.density(p, t, active)
        tree.refit_hmax(t, p.h)
        p.v_sig[:] = 2.0 * p.c
        hy.force(p, t, active)
    t_hydro = timed(hydro)[0]
    return {"compile_tree_s": t_tree, "compile_hydro_s": t_hydro}


def maxrss_bytes():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # KiB on Linux


def worker(n, ngb, repeat, compile_only, lists_max):
    import numba
    import galsph
    from galsph import tree
    r = first_call(ngb)
    r.update(threading_layer=numba.threading_layer(), threads=numba.get_num_threads(),
             numba=numba.__version__, cache_dir=galsph.NUMBA_CACHE_DIR)
    if compile_only:
        return r
    rss0 = maxrss_bytes()
    p, hy, period = setup(n, ngb)
    N = p.n
    active = np.ones(N, dtype=bool)
    r.update(N=N, ngb=ngb)
    r["tree_first_s"], _, t = timed(lambda: build_tree(p, hy, period))
    r["tree_s"] = min(timed(lambda: build_tree(p, hy, period))[0] for _ in range(repeat))
    t = build_tree(p, hy, period)
    r["h_solve_s"] = timed(lambda: hy.density(p, t, active))[0]
    tree.refit_hmax(t, p.h)
    dens, force = [], []
    for _ in range(repeat):
        dens.append(timed(lambda: hy.density(p, t, active))[:2])
        tree.refit_hmax(t, p.h)
    p.v_sig[:] = 2.0 * p.c
    for _ in range(repeat):
        force.append(timed(lambda: hy.force(p, t, active))[:2])
    (td, cd), (tf, cf) = min(dens), min(force)
    r.update(density_s=td, density_cpu_wall=cd / td, force_s=tf, force_cpu_wall=cf / tf,
             density_rate=N / td, force_rate=N / tf, combined_rate=N / (td + tf))
    peak = maxrss_bytes()
    r.update(peak_rss_bytes=peak, bytes_per_particle=peak / N,
             net_bytes_per_particle=max(peak - rss0, 0) / N,
             h_over_spacing=float(np.mean(p.h)) * round(N ** (1 / 3)) / L,
             mean_alpha=float(np.mean(p.alpha)), rms_div_v=float(np.sqrt(np.mean(p.div_v ** 2))))
    if N <= lists_max:
        off, _ = tree.neighbour_lists(t, p.pos, p.h, period)
        cnt = np.diff(off)
        r.update(ngb_mean=float(cnt.mean()), ngb_min=int(cnt.min()), ngb_max=int(cnt.max()))
        del off, _
    else:
        r["ngb_mean"] = None
    from scipy.spatial import cKDTree
    pos = np.ascontiguousarray(p.pos)
    pos[pos >= L] -= L
    tb, _, kd = timed(lambda: cKDTree(pos, boxsize=L))
    tq, _, cnt = timed(lambda: kd.query_ball_point(pos, r=p.h, workers=2, return_length=True))
    r.update(kd_build_s=tb, kd_query_s=tq, kd_rate=N / (tb + tq), kd_ngb_mean=float(np.mean(cnt)))
    return r


def run_worker(args, env=None):
    cmd = [sys.executable, os.path.abspath(__file__), "--worker", "--repeat", str(args[0])]
    cmd += args[1:]
    out = subprocess.run(cmd, stdout=subprocess.PIPE, text=True, env=env)
    if out.returncode != 0:
        raise SystemExit(f"worker failed ({out.returncode}): {' '.join(cmd)}")
    return json.loads([ln for ln in out.stdout.splitlines() if ln.startswith("{")][-1])


def fmt_rate(x):
    return f"{x:.3g}" if x is not None else "-"


def table(results):
    cols = [("N", "{:>8d}", "N"), ("ngb", "{:>4g}", "ngb"), ("found", "{:>6}", None),
            ("tree s", "{:>7.3f}", "tree_s"), ("h-solve", "{:>7.3f}", "h_solve_s"),
            ("dens/s", "{:>8.3g}", "density_rate"), ("cpu/w", "{:>5.2f}", "density_cpu_wall"),
            ("force/s", "{:>8.3g}", "force_rate"), ("cpu/w", "{:>5.2f}", "force_cpu_wall"),
            ("D+F /s", "{:>8.3g}", "combined_rate"), ("/target", "{:>7.2f}", None),
            ("1st s", "{:>6.2f}", None),
            ("B/part", "{:>7.0f}", "bytes_per_particle"), ("net", "{:>5.0f}", "net_bytes_per_particle"),
            ("kd /s", "{:>8.3g}", "kd_rate")]
    heads = [c[0] for c in cols]
    rows = []
    for r in results:
        found = f"{r['ngb_mean']:.1f}" if r["ngb_mean"] is not None else f"~{r['kd_ngb_mean']:.1f}"
        extra = {"found": found, "/target": r["combined_rate"] / TARGET,
                 "1st s": r["compile_tree_s"] + r["compile_hydro_s"]}
        rows.append([f.format(r[k] if k else extra[h]) for h, f, k in cols])
    widths = [max(len(h), max(len(row[i]) for row in rows)) for i, h in enumerate(heads)]
    lines = ["  ".join(h.rjust(w) for h, w in zip(heads, widths))]
    lines += ["  ".join(c.rjust(w) for c, w in zip(row, widths)) for row in rows]
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=float, nargs="+", default=[1e5, 1e6])
    ap.add_argument("--ngb", type=float, nargs="+", default=[32, 48, 64])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--cold", action="store_true", help="also time a cold numba compile")
    ap.add_argument("--lists-max", type=float, default=2e5,
                    help="largest N for which tree.neighbour_lists counts neighbours")
    ap.add_argument("--json", metavar="FILE", help="save all results as JSON")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--compile-only", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker:
        r = worker(int(a.n[0]), a.ngb[0], a.repeat, a.compile_only, a.lists_max)
        print(json.dumps(r), flush=True)
        return
    base = [a.repeat, "--lists-max", str(a.lists_max)]
    print("priming the numba cache ...", flush=True)
    prime = run_worker(base + ["--compile-only"])
    print(f"numba {prime['numba']}, threading layer {prime['threading_layer']}, "
          f"{prime['threads']} threads, {os.cpu_count()} CPUs, cache {prime['cache_dir']}")
    cold = None
    if a.cold:
        tmp = tempfile.mkdtemp(prefix="galsph-numba-cold-")
        try:
            cold = run_worker(base + ["--compile-only"], env=dict(os.environ, GALSPH_CACHE_DIR=tmp))
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        print(f"cold compile (fresh GALSPH_CACHE_DIR): tree {cold['compile_tree_s']:.1f} s, "
              f"density+force {cold['compile_hydro_s']:.1f} s", flush=True)
    results = []
    for n in a.n:
        for ngb in a.ngb:
            r = run_worker(base + ["--n", str(int(n)), "--ngb", str(ngb)])
            results.append(r)
            print(f"N={r['N']} ngb={ngb:g}: D+F {r['combined_rate']:.3g}/s "
                  f"(density {r['density_s']:.3f} s, force {r['force_s']:.3f} s)", flush=True)
    print()
    print(table(results))
    print(f"\nrates in particle updates/s (all active); best of {a.repeat}.  D+F = N/(t_dens+t_force),"
          f" target {TARGET:.1e}/s.  1st s = first tree build"
          f" + density+force call in a process (cache load: {prime['compile_tree_s']:.2f} +"
          f" {prime['compile_hydro_s']:.2f} s in the priming worker).  found: mean neighbours"
          f" r < H (~ = cKDTree count).  B/part = peak RSS / N, net = minus imports + warm-up.")
    if cold:
        print(f"cold compile: tree {cold['compile_tree_s']:.1f} s + density+force"
              f" {cold['compile_hydro_s']:.1f} s")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"prime": prime, "cold": cold, "results": results}, f, indent=1)
        print(f"saved {a.json}")


if __name__ == "__main__":
    main()
