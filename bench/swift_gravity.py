"""SWIFT's self-gravity (open boundaries) on the particle sets of bench/gravity.py, on this machine.

    python bench/swift_gravity.py --swift PATH/TO/swift --swift-checks PATH/TO/swift_with_checks
                                  [--n 1e6] [--models uniform plummer] [--theta 0.5 0.6 0.7 0.8]
                                  [--epsilon-fmm ...] [--match P99 ...] [--threads 2] [--repeat 2]
                                  [--idle 0.1] [--max-wait 900] [--workdir DIR]

Two SWIFT binaries, configured and built in folders of their own, outside this project (nothing of
SWIFT enters galsph), e.g. `./configure --disable-mpi --disable-doxygen-doc` (the timed one) and the
same plus `--enable-gravity-force-checks=100` (the one that measures the error: it also sums the
forces on every particle with id % 100 == 0 directly, in double precision, and writes both sets of
forces; its steps are slower).  Both with configure's default flags (-O3 -march=native or the CPU's
own -march) and SWIFT's default multipole order (4: the field tensors to 4th order, i.e. multipoles
up to hexadecapole) and default softening kernel (Wendland C2), or all the same.

The particles are bench/gravity.py's `model(name, n)`: "uniform" (n random points in the unit cube,
masses 1/n) and "plummer" (galsph.ics.spheres.plummer(n, r_max=20)), with zero velocities, as
SWIFT dark-matter particles (PartType1, ids 1..n) centred in a cube --box-factor (1.001) times
their extent (the forces do not depend on the shift; SWIFT's top-level grid, 12^3 cells at most,
spans the cube), InitialConditions:periodic 0 (open boundaries,
no mesh), G = 1, `--self-gravity`.  Softening: galsph's spline support h (0.3 n^(-1/3) uniform,
0.01 plummer) is SWIFT's kernel support H; SWIFT takes the Plummer-equivalent eps = H / 3 for its
Wendland C2 kernel (kernel_gravity.h; H / 2.8 if built with -DGADGET2_SOFTENING_CORRECTION, the
GADGET-2 spline that galsph uses: the script reads which one the binary holds), so
max_physical_DM_softening = h / 3 (or h / 2.8): the same support, softened forces beyond it exact
in both.  The multipole acceptance criterion is the geometric one (Gravity:MAC geometric,
theta_cr = --theta: a pair of cells interacts through multipoles if r_max,A + r_max,B < theta * r,
r_max the largest distance of a cell's particles from its centre of mass, and r beyond the larger
softening); --epsilon-fmm adds runs with SWIFT's adaptive MAC (MAC adaptive, that tolerance; its
first force pass always uses theta_cr = 0.7 geometric for the a_old it needs).

Timing (the fast binary): time_end = 2e-5 and dt_max just above half of it (far below every
particle's sqrt(2 eta eps / |a|)), so every step is all-active: SWIFT's start-up (step 0: tree,
one approximate force pass, tree again and a full force pass, the t = 0 snapshot and statistics),
then steps 1 and 2, each a full step: drift, tree rebuild (forced after every all-active step by
rebuild_frequency 0.01; the script checks the rebuild flag), all the forces (multipole moments,
M2L, M2P, P2P, L2P), kick and time-step; no i/o inside them (no snapshot or statistics after
t = 0, `--steps` set so that no final snapshot is written, restarts off).  The time of one force
computation with its tree build is the best Wall-clock time (timesteps.txt) over steps 1 and 2 of
--repeat runs (the drift, kick and time-step are O(n) passes, small beside the forces).  The machine's speed varies (other
jobs): before each timed run the script waits until the CPU is idle (--idle, --max-wait) and
reports the best.  Also printed: the process's peak memory (SWIFT's own ru_maxrss, through a small
forking interpreter).

Error (the checks binary, one run per setting): SWIFT's forces of step 0's full pass (the same
tree and MAC as the timed steps) against its exact ones, |a - a_exact| / |a_exact| over the ~n/100
checked particles: median and 99th percentile, and SWIFT's own record of how each checked
particle received the mass of the others: the mean number of particles summed directly (p2p),
through a cell's multipole at the particle (m2p) and through field tensors (m2l); the three add
up to n - 1.  The exact forces of a model are computed once (SWIFT reuses the
gravity_checks_exact_step0000.dat in its folder for the later settings; ~3 minutes at n = 1e6).
Each code's error is against its own exact sum: inside the support, Wendland C2 and galsph's
spline differ (at 1e6, |a_Wendland - a_spline| / |a| has p99 1.6e-2 uniform, 1.2e-2 plummer),
so SWIFT's forces must not be compared with galsph's direct_sum unless SWIFT is built with the
GADGET-2 kernel.  The error and the time also depend on where SWIFT's top-level grid falls: the
uniform cube at theta = 0.7 gives p99 1.9e-3 in a cube 1.001 x its extent, 2.6e-3 in one 2 x.
--match P99 ...: SWIFT's step time at those p99 errors (e.g. galsph's, from bench/gravity.py),
interpolated in log(p99) between the two theta that bracket each: the comparison at equal accuracy.
"""
import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))
from swift_sod import PEAK_OF, cpu_name, swift_header, work_folder  # noqa: E402
T_END = 2e-5
KERNELS = {b"Wendland-C2": ("Wendland C2", 3.0), b"Gadget-2 (spline kernel)": ("GADGET-2 spline", 2.8)}

SWIFT_YML = """InternalUnitSystem:
  UnitMass_in_cgs: 1
  UnitLength_in_cgs: 1
  UnitVelocity_in_cgs: 1
  UnitCurrent_in_cgs: 1
  UnitTemp_in_cgs: 1
PhysicalConstants:
  G: 1.0
TimeIntegration:
  time_begin: 0.
  time_end: {t_end}
  dt_min: 1e-12
  dt_max: {dt_max}
Gravity:
  eta: 0.025
  MAC: {mac}
  theta_cr: {theta}
  epsilon_fmm: {eps_fmm}
  max_physical_DM_softening: {soft}
Snapshots:
  basename: snap
  time_first: 1e10
  delta_time: 1e10
Statistics:
  time_first: 1e10
  delta_time: 1e10
Restarts:
  enable: 0
ForceChecks:
  only_when_all_active: 1
  only_at_snapshots: 1
InitialConditions:
  file_name: ./ics.hdf5
  periodic: 0
"""

def model(name, n):
    """bench/gravity.py's particle sets: (pos, mass, galsph's spline softening support)."""
    from gravity import model as bench_model
    return bench_model(name, n)


def kernel_of(binary):
    """(name, H / eps) of the softening kernel compiled into a SWIFT binary."""
    data = Path(binary).read_bytes()
    found = [v for k, v in KERNELS.items() if k in data]
    if len(found) != 1:
        sys.exit(f"bench/swift_gravity.py: cannot tell the softening kernel of {binary}")
    return found[0]


def write_ics(pos, mass, path, factor):
    """A SWIFT IC file of dark-matter particles at rest, centred in a cube `factor` x their extent."""
    lo, hi = pos.min(axis=0), pos.max(axis=0)
    box = factor * float((hi - lo).max())
    shifted = pos - 0.5 * (lo + hi) + 0.5 * box
    n = len(mass)
    with h5py.File(path, "w") as f:
        swift_header(f, np.full(3, box), 1, n)
        g = f.create_group("PartType1")
        g["Coordinates"] = shifted
        g["Velocities"] = np.zeros_like(pos)
        g["Masses"] = mass
        g["ParticleIDs"] = np.arange(1, n + 1, dtype=np.uint64)
    return box


def busy_seconds():
    """CPU seconds the whole machine has spent busy since boot (/proc/stat)."""
    v = [int(x) for x in open("/proc/stat").readline().split()[1:]]
    return (sum(v) - v[3] - v[4]) / os.sysconf("SC_CLK_TCK")


def run_child(cmd, cwd, log):
    """Run cmd in cwd; returns (wall seconds, its peak RSS in MB, CPU seconds that other
    processes used meanwhile)."""
    peak = Path(cwd) / "peak_rss_kib.txt"
    w, b = time.perf_counter(), busy_seconds()
    with open(Path(cwd) / log, "w") as out:
        code = subprocess.run([sys.executable, "-c", PEAK_OF, str(peak), *cmd], cwd=cwd,
                              stdout=out, stderr=subprocess.STDOUT).returncode
    wall, others = time.perf_counter() - w, busy_seconds() - b
    if code != 0:
        sys.exit(f"bench/swift_gravity.py: {' '.join(cmd)} failed (exit {code}); see {cwd}/{log}")
    kib, cpu = peak.read_text().split()
    return wall, int(kib) / 1024.0, max(others - float(cpu), 0.0)


def cpu_busy(seconds=2.0):
    """Fraction of the machine's CPU time spent busy over the next `seconds` (/proc/stat)."""
    def sample():
        v = [int(x) for x in open("/proc/stat").readline().split()[1:]]
        return sum(v), v[3] + v[4]                 # total, idle + iowait
    t0, i0 = sample()
    time.sleep(seconds)
    t1, i1 = sample()
    return 1.0 - (i1 - i0) / max(t1 - t0, 1)


def wait_idle(limit, max_wait):
    """Wait (up to max_wait s) until other processes use less than `limit` of the CPU."""
    w = time.perf_counter()
    busy = cpu_busy()
    while busy > limit and time.perf_counter() - w < max_wait:
        busy = cpu_busy(5.0)
    return busy


def run_swift(binary, d, threads, mac, value, soft, log):
    (d / "params.yml").write_text(SWIFT_YML.format(
        t_end=T_END, dt_max=0.5001 * T_END, mac=mac, soft=repr(soft),
        theta=value if mac == "geometric" else 0.7, eps_fmm=value if mac == "adaptive" else 1e-3))
    for f in d.glob("gravity_checks_swift_*.dat"):
        f.unlink()
    wall, mb, others = run_child([str(binary), "--self-gravity", f"--threads={threads}",
                                  "--steps=1000", "params.yml"], d, log)
    return wall, mb, others, (d / log).read_text()


def step_times(d, n):
    """Wall-clock seconds of the all-active steps >= 1 of the last run in d (timesteps.txt)."""
    rows = np.loadtxt(d / "timesteps.txt", comments="#", ndmin=2)
    # columns: step, time, a, z, dt, min bin, max bin, updates, g-, s-, sink-, b-updates,
    # wall-clock [ms], properties, dead time [ms]
    steps = rows[rows[:, 0] > 0]
    if not np.all(steps[:, 8] == n) or not np.all(steps[:, 13].astype(int) & 1):
        sys.exit(f"bench/swift_gravity.py: not every step in {d}/timesteps.txt is an all-active "
                 "step with a tree rebuild")
    return 1e-3 * steps[:, 12]


def force_errors(d):
    """Median and p99 of |a - a_exact| / |a_exact|, mean interaction counts, number checked."""
    sw = np.loadtxt(next(d.glob("gravity_checks_swift_step0000_order*.dat")), ndmin=2)
    ex = np.loadtxt(d / "gravity_checks_exact_step0000.dat", ndmin=2)
    sw, ex = sw[np.argsort(sw[:, 0])], ex[np.argsort(ex[:, 0])]
    if not np.array_equal(sw[:, 0], ex[:, 0]):
        sys.exit(f"bench/swift_gravity.py: the checked ids of {d} differ between the files")
    a, ref = sw[:, 4:7], ex[:, 4:7]
    e = np.linalg.norm(a - ref, axis=1) / np.linalg.norm(ref, axis=1)
    counts = sw[:, 21:24].mean(axis=0)            # n_p2p, n_m2p, n_m2l
    return float(np.median(e)), float(np.percentile(e, 99)), counts, len(e)


def banner(text, key):
    return next((l.split(key, 1)[1].strip() for l in text.splitlines() if key in l), "?")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--swift", required=True, type=Path, help="SWIFT binary for the timings")
    ap.add_argument("--swift-checks", required=True, type=Path,
                    help="SWIFT binary built with --enable-gravity-force-checks=N")
    ap.add_argument("--n", type=float, default=1e6)
    ap.add_argument("--models", nargs="+", default=["uniform", "plummer"])
    ap.add_argument("--theta", type=float, nargs="*", default=[0.5, 0.6, 0.7, 0.8],
                    help="theta_cr of the geometric MAC")
    ap.add_argument("--epsilon-fmm", type=float, nargs="*", default=[],
                    help="also runs with SWIFT's adaptive MAC at these tolerances")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--match", type=float, nargs="*", default=[],
                    help="p99 errors (e.g. galsph's) at which to interpolate SWIFT's step time")
    ap.add_argument("--box-factor", type=float, default=1.001,
                    help="SWIFT's cube side over the particles' extent (its 12^3 top-level cells "
                         "span the cube)")
    ap.add_argument("--idle", type=float, default=0.1,
                    help="before each timed run wait until the machine's CPU use is below this "
                         "fraction (1: do not wait)")
    ap.add_argument("--max-wait", type=float, default=900.0,
                    help="longest wait for an idle machine before a timed run (s)")
    ap.add_argument("--workdir", type=Path, default=None,
                    help="where the runs go (default: a temporary folder, removed)")
    a = ap.parse_args()
    for b in (a.swift, a.swift_checks):
        if not os.access(b, os.X_OK):
            sys.exit(f"bench/swift_gravity.py: {b}: not an executable file")
    kern = kernel_of(a.swift)
    if kernel_of(a.swift_checks) != kern:
        sys.exit("bench/swift_gravity.py: the two binaries have different softening kernels")
    tmp, work = work_folder(a.workdir, "swift_gravity_")
    n = int(a.n)
    cpu = cpu_name()
    print(f"SWIFT self-gravity, open boundaries, N = {n}, {a.threads} thread(s), on {cpu} "
          f"({os.cpu_count()} cores); softening kernel {kern[0]}: eps = h / {kern[1]:g}",
          flush=True)
    settings = [("geometric", t) for t in a.theta] + [("adaptive", e) for e in a.epsilon_fmm]
    rows = []
    for name in a.models:
        pos, mass, h = model(name, n)
        soft = h / kern[1]
        mdir = work / name
        checks, fast = mdir / "checks", mdir / "fast"
        for d in (checks, fast):
            d.mkdir(parents=True, exist_ok=True)
        box = write_ics(pos, mass, mdir / "ics.hdf5", a.box_factor)
        stamp = f"{name} {n} {soft!r}\n"        # SWIFT reuses any exact forces in its folder
        if not (checks / "stamp.txt").exists() or (checks / "stamp.txt").read_text() != stamp:
            for f in checks.glob("gravity_checks_exact_*.dat"):
                f.unlink()
            (checks / "stamp.txt").write_text(stamp)
        for d in (checks, fast):
            if not (d / "ics.hdf5").exists():
                (d / "ics.hdf5").symlink_to(mdir / "ics.hdf5")
        del pos, mass
        print(f"{name}: box {box:.4g}, galsph support h = {h:.4g}, SWIFT "
              f"max_physical_DM_softening = {soft:.4g}", flush=True)
        for mac, value in settings:
            _, mb_c, _, text = run_swift(a.swift_checks, checks, a.threads, mac, value, soft,
                                      f"stdout_{mac}_{value}.txt")
            if len(rows) == 0:
                print(f"  checks binary: {banner(text, 'Config. options:')}")
            med, p99, counts, m = force_errors(checks)
            times, walls, mbs = [], [], []
            for r in range(a.repeat):
                busy = wait_idle(a.idle, a.max_wait) if a.idle < 1 else 0.0
                if busy > a.idle:
                    print(f"    (timed run {r} starts on a busy machine: {100 * busy:.0f} % CPU)")
                wall, mb, others, text = run_swift(a.swift, fast, a.threads, mac, value, soft,
                                                   f"stdout_{mac}_{value}_{r}.txt")
                if len(rows) == 0 and r == 0:
                    print(f"  timed binary:  {banner(text, 'Config. options:')}")
                    print(f"  {banner(text, 'Self-gravity softening functional form:')}; "
                          f"{banner(text, 'Self-gravity DM maximal physical softening:')}")
                st = step_times(fast, n)
                times.extend(st)
                walls.append(wall)
                print(f"    run {r}: steps {' '.join(f'{x:.3f}' for x in st)} s; other processes "
                      f"used {others:.1f} CPU s over its {wall:.1f} s", flush=True)
                mbs.append(mb)
            t = min(times)
            label = f"theta={value:g}" if mac == "geometric" else f"eps_fmm={value:g}"
            row = dict(model=name, mac=label, t=t, med=med, p99=p99, mb=max(mbs), mb_c=mb_c,
                       counts=counts)
            rows.append(row)
            print(f"  {name:8s} {label:14s}: step {t:.3f} s ({t / n * 1e6:.2f} us/particle; "
                  f"process {min(walls):.1f} s), "
                  f"error median {med:.2e} p99 {p99:.2e} ({m} particles; per particle "
                  f"{counts[0]:.0f} summed p2p, {counts[1]:.0f} m2p, the rest m2l), peak "
                  f"{max(mbs):.0f} MB ({max(mbs) * 1.048576e6 / n:.0f} B/particle; checks binary "
                  f"{mb_c:.0f} MB)", flush=True)
    print(f"\n{'model':8s} {'MAC':14s} {'step [s]':>9s} {'median':>9s} {'p99':>9s} "
          f"{'peak [MB]':>9s}")
    for r in rows:
        print(f"{r['model']:8s} {r['mac']:14s} {r['t']:9.3f} {r['med']:9.2e} {r['p99']:9.2e} "
              f"{r['mb']:9.0f}")
    for target in a.match:
        for name in a.models:
            curve = sorted((r["p99"], r["t"], r["mac"]) for r in rows
                           if r["model"] == name and r["mac"].startswith("theta"))
            match = None
            for (e1, t1, m1), (e2, t2, m2) in zip(curve, curve[1:]):
                if e1 <= target <= e2:          # interpolate the time in log(p99)
                    f = np.log(target / e1) / np.log(e2 / e1)
                    match = (t1 + f * (t2 - t1), m1, m2)
            if match:
                print(f"{name}: at p99 = {target:.2e} SWIFT takes {match[0]:.3f} s per step "
                      f"(interpolated in log error between {match[1]} and {match[2]})")
            else:
                print(f"{name}: no two theta bracket p99 = {target:.2e}")
    if tmp is not None:
        tmp.cleanup()


if __name__ == "__main__":
    main()
