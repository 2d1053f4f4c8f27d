"""Cooling benchmark: the implicit cooling solve per particle update, beside the hydro passes.

    python bench/cooling.py [--n 1e5] [--ngb 48] [--z 3] [--repeat 3] [--count 256] [--json FILE]

Data: the particles of bench/hydro.py's lattice (round(N^(1/3))^3 of them, in lattice order),
each given an independent random state: n_H log-uniform over 1e-5 .. 10 cm^-3 (rho = n_H m_H /
X / UNIT_DENSITY_CGS) and T log-uniform over 1e2 .. 1e8 K, u = k_B T (1 + y + n_e) / ((gamma-1)
(1 + 4y) m_H) with n_e of ionisation equilibrium at that T (so the particle is at T).  For each
UV background (FG09 TREECOOL at redshift --z, and "none") a first Cooling.solve at dt = 0 gives
the state each particle stores in a run (n_e, du/dt); its n_e is the guess of every later call,
and t_cool = u / |du/dt|, at most 1e3 code times (~1e12 yr; also for du/dt = 0).  Timed,
best of --repeat whole Cooling.solve calls (unit conversions included):
  dt = 0          the state of u (what `events` solves for every active particle each step)
  0.1 t_cool      the cooling-limited step (timestep_factor = 0.1)
  10 t_cool       the stiff step
The very first solve of the process (8 particles) is reported apart: compile or cache load.
A step of an active particle costs one solve over dt (`rates`) plus one at dt = 0 (`events`).

evals: on --count particles (a subsample) the solve is run again with numba's pure-Python
functions (`py_func`) patched into physics/cooling.py's namespace, counting the calls of
_state (one equilibrium rate evaluation), _species (its Newton iterations for n_e) and
_backward_euler per update.  t_state: the compiled `net_rate` kernel (one _state per particle)
on the same (T, n_H, n_e guess = the solution): the cost of one evaluation.

Hydro: bench/hydro.py's set-up (its `setup`: lattice, P-SPH, cubic kernel, Cullen-Dehnen) on
the same N and --ngb, timed as its worker does, in a subprocess of its own (hidden --worker
flag, JSON on stdout): a warm-up on 8^3 particles, one density call to converge h, then best of
--repeat density and force passes, D+F = N / (t_density + t_force).  The ratio column is the
cooling solve's time per update over the hydro's (the project's target: < 20 %).  Memory: peak
RSS of this process (cooling only; the hydro's is its worker's) over N, as bench/hydro.py.
"""
import argparse
import importlib.util
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TARGET = 0.20                       # cooling / hydro update cost
T_COOL_MAX = 1e3                    # code time (~1e12 yr): t_cool of particles with longer ones


def bench_hydro():
    """bench/hydro.py as a module (its lattice, timed and worker)."""
    spec = importlib.util.spec_from_file_location("bench_hydro", Path(__file__).with_name("hydro.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def hydro_worker(n, ngb, repeat):
    """bench/hydro.py's worker, reduced to the density and force passes."""
    import numba
    from galsph import tree
    hb = bench_hydro()
    r = {}
    for N, key in ((512, None), (n, "run")):     # 8^3 first: compile or cache load
        if key:
            rss0 = hb.maxrss_bytes()
        p, hy, period = hb.setup(N, ngb)
        active = np.ones(p.n, dtype=bool)
        w = time.perf_counter()
        t = hb.build_tree(p, hy, period)
        hy.density(p, t, active)                  # converges h
        tree.refit_hmax(t, p.h)
        if key is None:
            p.v_sig[:] = 2.0 * p.c
            hy.force(p, t, active)
            r["compile_s"] = time.perf_counter() - w
    dens, force = [], []
    for _ in range(repeat):
        dens.append(hb.timed(lambda: hy.density(p, t, active))[:2])
        tree.refit_hmax(t, p.h)
    p.v_sig[:] = 2.0 * p.c
    for _ in range(repeat):
        force.append(hb.timed(lambda: hy.force(p, t, active))[:2])
    (td, cd), (tf, cf) = min(dens), min(force)
    peak = hb.maxrss_bytes()
    r.update(N=p.n, ngb=ngb, threads=numba.get_num_threads(), density_s=td,
             density_cpu_wall=cd / td, force_s=tf, force_cpu_wall=cf / tf, density_rate=p.n / td,
             force_rate=p.n / tf, combined_rate=p.n / (td + tf), peak_rss_bytes=peak,
             bytes_per_particle=peak / p.n, net_bytes_per_particle=max(peak - rss0, 0) / p.n)
    return r


def run_hydro_worker(n, ngb, repeat):
    cmd = [sys.executable, os.path.abspath(__file__), "--worker", "--n", str(n), "--ngb",
           str(ngb), "--repeat", str(repeat)]
    out = subprocess.run(cmd, stdout=subprocess.PIPE, text=True)
    if out.returncode != 0:
        raise SystemExit(f"worker failed ({out.returncode}): {' '.join(cmd)}")
    return json.loads([ln for ln in out.stdout.splitlines() if ln.startswith("{")][-1])


def maxrss_bytes():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # KiB on Linux


def gas_states(n, seed=2):
    """(n_H cm^-3, T K) of n particles, log-uniform."""
    rng = np.random.default_rng(seed)
    return 10.0 ** rng.uniform(-5.0, 1.0, n), 10.0 ** rng.uniform(2.0, 8.0, n)


def u_code(C, T, ne):
    from galsph import units
    u = C.K_B * T * (1.0 + C.Y_HE + ne) / ((5.0 / 3.0 - 1.0) * (1.0 + 4.0 * C.Y_HE) * C.M_H)
    return u / units.UNIT_VELOCITY_CGS ** 2


def count_calls(C, cool, u, rho, dt, ne, z):
    """Calls per update of _state, _species and _backward_euler in a pure-Python solve."""
    from galsph import units
    names = ("_state", "_species", "_electrons", "_backward_euler", "_solve", "_u_of")
    saved = {k: getattr(C, k) for k in names}
    calls = dict.fromkeys(names, 0)

    def counting(name, f):
        def g(*a):
            calls[name] += 1
            return f(*a)
        return g
    uvb, n_ss0 = cool._background(z)
    v2 = units.UNIT_VELOCITY_CGS ** 2
    u_min = cool.u_min * v2       # one particle at a time: the scalar floor of _solve
    nH = cool._n_H(rho)
    try:
        for k in names:
            setattr(C, k, counting(k, saved[k].py_func))
        for i in range(len(u)):
            C._solve(u[i] * v2, nH[i], dt[i] * cool._t_unit, ne[i], cool.tab, uvb, z, n_ss0,
                     cool.metallicity, cool.gamma, u_min)
    finally:
        for k, f in saved.items():
            setattr(C, k, f)
    n = len(u)
    return {"evals": calls["_state"] / n, "species_per_eval": calls["_species"] / calls["_state"],
            "be_solves": calls["_backward_euler"] / n}


def time_state(C, cool, T, nH, ne, z, repeat):
    """Best time of the compiled net_rate kernel (one _state per particle) over len(T)."""
    uvb, n_ss0 = cool._background(z)
    out = np.empty(len(T))
    best = np.inf
    for _ in range(repeat):
        g = ne.copy()
        w = time.perf_counter()
        C.net_rate(T, nH, g, cool.tab, uvb, z, n_ss0, cool.metallicity, out)
        best = min(best, time.perf_counter() - w)
    return best


def cooling_runs(N, z, repeat, count):
    import numba
    import galsph.physics.cooling as C
    from galsph import units
    hb = bench_hydro()
    r = {}
    nH, T = gas_states(N)
    rho = nH * C.M_H / C.X_H / units.UNIT_DENSITY_CGS
    table = C.read_treecool(C.DATA / C.UVB_TABLES["fg09"])
    # first call of the process: compile (or load the cache) on 8 particles
    c = C.Cooling(table, redshift=z)
    w = time.perf_counter()
    c.solve(np.full(8, 100.0), rho[:8], np.full(8, 1e-3), np.ones(8), z)
    c.lambda_net(T[:8], nH[:8], z)
    time_state(C, c, T[:8].copy(), nH[:8].copy(), np.ones(8), z, 1)   # writable n_H: its own
    r["compile_s"] = time.perf_counter() - w
    r.update(threads=numba.get_num_threads(), threading_layer=numba.threading_layer(),
             numba=numba.__version__)
    rss0 = maxrss_bytes()
    sub = np.random.default_rng(3).choice(N, size=min(count, N), replace=False) if count else None
    cases = []
    for uvb in ("fg09", "none"):
        cool = C.Cooling(table if uvb == "fg09" else None, redshift=z)
        _, ne_T = cool.lambda_net(T, nH, z)               # equilibrium at T
        u = u_code(C, T, ne_T)
        w0 = time.perf_counter()
        u_s, T_s, ne, _, dudt = cool.solve(u, rho, np.zeros(N), ne_T, z)   # the stored state
        first = time.perf_counter() - w0
        with np.errstate(divide="ignore"):
            t_cool = np.where(dudt != 0.0, u_s / np.abs(dudt), np.inf)
        still = ~(t_cool < T_COOL_MAX)                    # du/dt = 0 or slower than 1e12 yr
        t_cool[still] = T_COOL_MAX
        t_state = time_state(C, cool, T_s, cool._n_H(rho), ne, z, repeat)
        for label, f in (("dt = 0", 0.0), ("0.1 t_cool", 0.1), ("10 t_cool", 10.0)):
            dt = f * t_cool
            best, cpu = np.inf, 0.0
            for _ in range(repeat):
                tw, tc, _ = hb.timed(lambda: cool.solve(u_s, rho, dt, ne, z))
                if tw < best:
                    best, cpu = tw, tc / tw
            row = {"uvb": uvb, "case": label, "dt_over_tcool": f, "solve_s": best,
                   "cpu_wall": cpu, "rate": N / best, "ns_per_update": 1e9 * best / N,
                   "state_ns": 1e9 * t_state / N, "no_tcool": int(still.sum())}
            if label == "dt = 0":
                row["first_solve_s"] = first
            if sub is not None:
                row.update(count_calls(C, cool, u_s[sub], rho[sub], dt[sub], ne[sub], z))
            cases.append(row)
            print(f"cooling uvb={uvb} {label}: {N / best:.3g} updates/s", flush=True)
    peak = maxrss_bytes()
    r.update(N=N, z=z, cases=cases, peak_rss_bytes=peak, bytes_per_particle=peak / N,
             net_bytes_per_particle=max(peak - rss0, 0) / N)
    return r


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=float, default=1e5)
    ap.add_argument("--ngb", type=float, default=48.0)
    ap.add_argument("--z", type=float, default=3.0, help="redshift of the UVB (and the CMB)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--count", type=int, default=256,
                    help="particles of the pure-Python call count (0: skip)")
    ap.add_argument("--json", metavar="FILE", help="save all results as JSON")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker:
        print(json.dumps(hydro_worker(int(a.n), a.ngb, a.repeat)), flush=True)
        return
    hb = bench_hydro()
    N = hb.lattice(int(a.n))[0].shape[0]
    print(f"hydro worker (bench/hydro.py's set-up, N = {N}, ngb = {a.ngb:g}) ...", flush=True)
    hyd = run_hydro_worker(N, a.ngb, a.repeat)
    print(f"hydro D+F {hyd['combined_rate']:.3g}/s (first call {hyd['compile_s']:.1f} s; "
          f"density {hyd['density_s']:.3f} s, "
          f"force {hyd['force_s']:.3f} s)", flush=True)
    r = cooling_runs(N, a.z, a.repeat, a.count)
    t_hyd = 1.0 / hyd["combined_rate"]                       # s per hydro update
    print(f"\nnumba {r['numba']}, threading layer {r['threading_layer']}, {r['threads']} "
          f"threads, {os.cpu_count()} CPUs; N = {N}, z = {a.z:g}; first solve of the process "
          f"(compile / cache load) {r['compile_s']:.2f} s\n")
    counted = a.count > 0
    heads = ["uvb", "dt", "updates/s", "ns/upd", "cpu/w", "evals", "species/ev", "BE/upd",
             "t_state ns", "/hydro"]
    rows = []
    for c in r["cases"]:
        c["ratio"] = c["ns_per_update"] * 1e-9 / t_hyd
        rows.append([c["uvb"], c["case"], f"{c['rate']:.3g}", f"{c['ns_per_update']:.0f}",
                     f"{c['cpu_wall']:.2f}",
                     f"{c['evals']:.1f}" if counted else "-",
                     f"{c['species_per_eval']:.2f}" if counted else "-",
                     f"{c['be_solves']:.2f}" if counted else "-",
                     f"{c['state_ns']:.0f}", f"{100 * c['ratio']:.1f} %"])
    widths = [max(len(h), max(len(row[i]) for row in rows)) for i, h in enumerate(heads)]
    print("  ".join(h.rjust(w) for h, w in zip(heads, widths)))
    for row in rows:
        print("  ".join(x.rjust(w) for x, w in zip(row, widths)))
    print(f"\nhydro (density + force, ngb {a.ngb:g}): density {hyd['density_rate']:.3g}/s, "
          f"force {hyd['force_rate']:.3g}/s (cpu/w {hyd['density_cpu_wall']:.2f}, "
          f"{hyd['force_cpu_wall']:.2f}), D+F {hyd['combined_rate']:.3g}/s "
          f"({1e9 * t_hyd:.0f} ns/update); peak RSS {hyd['peak_rss_bytes'] / 2**20:.0f} MB "
          f"({hyd['bytes_per_particle']:.0f} B/part)")
    for uvb in ("fg09", "none"):
        by = {c["case"]: c for c in r["cases"] if c["uvb"] == uvb}
        step = [100 * (by[k]["ratio"] + by["dt = 0"]["ratio"]) for k in ("0.1 t_cool", "10 t_cool")]
        print(f"a step with uvb={uvb} (solve over dt + state at dt = 0): {step[0]:.1f} % "
              f"(0.1 t_cool) / {step[1]:.1f} % (10 t_cool) of a hydro update")
    print(f"cooling peak RSS {r['peak_rss_bytes'] / 2**20:.0f} MB ({r['bytes_per_particle']:.0f} "
          f"B/part, net {r['net_bytes_per_particle']:.0f} over imports + compile)")
    print(f"\nrates: particle updates/s of one Cooling.solve call on all N, best of {a.repeat}; "
          f"/hydro = its time per update over a hydro density+force update (target "
          f"< {100 * TARGET:.0f} %).  evals = _state calls per update, species/ev = _species "
          f"calls per _state (Newton for n_e), BE/upd = backward-Euler solves per update "
          f"(pure-Python count on {a.count} particles); t_state = one compiled _state "
          f"(net_rate) per particle.  t_cool = 1e3 code times for "
          f"{r['cases'][0]['no_tcool']} (fg09) / {r['cases'][3]['no_tcool']} (none) particles "
          f"with longer ones or du/dt = 0.")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"hydro": hyd, "cooling": r}, f, indent=1)
        print(f"saved {a.json}")


if __name__ == "__main__":
    main()
