"""galsph beside SWIFT on SWIFT's SodShock_BCC_3D (runs/sod_bcc), back to back on this machine.

    python bench/swift_sod.py --swift PATH/TO/swift [--threads 1 2] [--repeat 3]
                              [--resolution 64] [--t-end 0.2] [--workdir DIR]
                              [--set hydro.viscosity=monaghan-balsara ...]

PATH/TO/swift: a SWIFT binary configured `--with-hydro=pressure-entropy --with-kernel=cubic-spline`
and built in a folder of its own, outside this project (nothing of SWIFT is part of galsph).
Both codes start from galsph's runs/sod_bcc ICs (resolution 64: 147,456 particles, 128: 1,179,648),
written once to a SWIFT IC file: the same positions, velocities and masses, u = A rho^(gamma-1) /
(gamma-1) with rho the ICs' state on each side, SWIFT's h = H / 1.825742 (its cubic-spline
kernel_gamma) and resolution_eta 1.2348 for galsph's 48 neighbours, Courant factor 0.1 in both.
For each thread count the codes run alternately, --repeat times each (this machine's speed
drifts by +-25 %: compare the best of each).  Reported per run: particle updates per second over every
step but the first (SWIFT: the Updates and Wall-clock columns of its timesteps.txt; galsph:
the active and wall columns of timesteps.csv; the first step of each holds one-off work), the
whole process's wall time, its peak memory (the code's own ru_maxrss) and L1(rho) = mean |rho -
rho_exact| over 0.5 < x < 1.5 at --t-end.  galsph runs with a warm numba cache (one extra run
fills it first).  SWIFT's pressure-entropy scheme has a fixed alpha = 0.8 times the Balsara
switch; galsph's runs/sod_bcc the Cullen & Dehnen switch (its default, more work per pair: the
velocity-gradient matrices and their time derivative): `--set hydro.viscosity=monaghan-balsara`
runs galsph with SWIFT's viscosity (each --set is passed to `galsph run`).
"""
import argparse
import csv
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from types import SimpleNamespace

import h5py
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RUNDIR = ROOT / "runs" / "sod_bcc"
KERNEL_GAMMA = 1.825742      # SWIFT's H/h of the cubic spline in 3D
ETA_48 = 1.2348              # SWIFT's resolution_eta for 48 neighbours (cubic spline)
WINDOW = (0.5, 1.5)


def galsph_ics(resolution):
    """The set-up of galsph's runs/sod_bcc at this resolution (its particles and config)."""
    from galsph import run as R
    from galsph.cli import _overrides
    return R.prepare(RUNDIR, _overrides([f"ics.resolution={resolution}"]))


def work_folder(path, prefix):
    """(temporary folder or None, the folder the runs go to): `path`, or a temporary one."""
    if path is None:
        tmp = tempfile.TemporaryDirectory(prefix=prefix)
        return tmp, Path(tmp.name)
    path.resolve().mkdir(parents=True, exist_ok=True)
    return None, path.resolve()


def cpu_name():
    return next((line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo")
                 if line.startswith("model name")), "unknown CPU")


def swift_header(f, box, ptype, n):
    """Header and Units (cgs 1) of a SWIFT IC file with n particles of type ptype."""
    h = f.create_group("Header")
    counts = [0] * 6
    counts[ptype] = n
    h.attrs["BoxSize"] = box
    h.attrs["NumPart_Total"] = counts
    h.attrs["NumPart_Total_HighWord"] = [0] * 6
    h.attrs["NumPart_ThisFile"] = counts
    h.attrs["MassTable"] = [0.0] * 6
    h.attrs["Time"] = 0.0
    h.attrs["NumFilesPerSnapshot"] = 1
    h.attrs["Flag_Entropy_ICs"] = 0
    h.attrs["Dimension"] = 3
    un = f.create_group("Units")
    for name, k in (("length", "U_L"), ("mass", "U_M"), ("time", "U_t"),
                    ("current", "U_I"), ("temperature", "U_T")):
        un.attrs[f"Unit {name} in cgs ({k})"] = 1.0


def write_swift_ics(s, path):
    """The ICs of setup s as a SWIFT/GADGET HDF5 IC file (InternalEnergy, Flag_Entropy_ICs 0)."""
    p, ics, sim = s.parts, s.config.ics, s.config.simulation
    gamma = s.config.hydro["gamma"]
    x0 = 0.5 * sim["box_size"][0]
    rho = np.where(p.pos[:, 0] < x0, ics["left"]["rho"], ics["right"]["rho"])
    u = s.thermal["A"] * rho ** (gamma - 1.0) / (gamma - 1.0)
    with h5py.File(path, "w") as f:
        n = p.n
        swift_header(f, np.asarray(sim["box_size"], float), 0, n)
        g = f.create_group("PartType0")
        g["Coordinates"] = p.pos
        g["Velocities"] = p.vel
        g["Masses"] = p.mass
        g["SmoothingLength"] = p.h / KERNEL_GAMMA
        g["InternalEnergy"] = u
        g["ParticleIDs"] = p.ids.astype(np.uint64)


SWIFT_YML = """InternalUnitSystem:
  UnitMass_in_cgs: 1
  UnitLength_in_cgs: 1
  UnitVelocity_in_cgs: 1
  UnitCurrent_in_cgs: 1
  UnitTemp_in_cgs: 1
TimeIntegration:
  time_begin: 0.
  time_end: {t_end}
  dt_min: 1e-9
  dt_max: 1e-2
Snapshots:
  basename: sod
  time_first: {t_end}
  delta_time: 1.0
Statistics:
  delta_time: 1.0
SPH:
  resolution_eta: {eta}
  CFL_condition: 0.1
InitialConditions:
  file_name: ./ics.hdf5
  periodic: 1
"""


# Linux carries a process's peak RSS across fork and exec: a child of this (large) process
# would report at least this process's size.  So a fresh small interpreter forks the code and
# writes the code's own ru_maxrss (KiB) and CPU seconds to the file argv[1], then exits with its
# status.
PEAK_OF = """import os, sys
pid = os.fork()
if pid == 0:
    os.execvp(sys.argv[2], sys.argv[2:])
_, status, usage = os.wait4(pid, 0)
open(sys.argv[1], "w").write(f"{usage.ru_maxrss} {usage.ru_utime + usage.ru_stime}")
sys.exit(os.waitstatus_to_exitcode(status))
"""


def run_child(cmd, cwd, env):
    """Run cmd; returns (wall seconds, its peak RSS in MB)."""
    peak = Path(cwd) / "peak_rss_kib.txt"
    w = time.perf_counter()
    with open(Path(cwd) / "stdout.txt", "w") as out:
        code = subprocess.run([sys.executable, "-c", PEAK_OF, str(peak), *cmd], cwd=cwd,
                              env=env, stdout=out, stderr=subprocess.STDOUT).returncode
    wall = time.perf_counter() - w
    if code != 0:
        sys.exit(f"bench/swift_sod.py: {' '.join(cmd)} failed (exit {code}); see "
                 f"{cwd}/stdout.txt")
    return wall, int(peak.read_text().split()[0]) / 1024.0


def l1_rho(pos, rho, t, s):
    """Mean |rho - rho_exact| over WINDOW (galsph.validation.measures.riemann_l1)."""
    from galsph.validation.measures import riemann_l1
    ics = s.config.ics
    side = lambda d: (d["rho"], d["P"], d.get("v", 0.0))
    parts = SimpleNamespace(pos=pos, rho=rho, ptype=np.zeros(len(rho), np.int8))
    return riemann_l1(parts, {"Time": t}, side(ics["left"]), side(ics["right"]),
                      s.config.hydro["gamma"], 0.5 * s.config.simulation["box_size"][0], WINDOW)


def run_swift(binary, work, threads, t_end, s):
    d = Path(tempfile.mkdtemp(prefix=f"swift{threads}_", dir=work))
    (d / "ics.hdf5").symlink_to(Path(work) / "ics.hdf5")
    (d / "sod.yml").write_text(SWIFT_YML.format(t_end=t_end, eta=ETA_48))
    wall, mb = run_child([str(binary), "--hydro", f"--threads={threads}", "sod.yml"], d,
                         dict(os.environ))
    rows = np.loadtxt(d / "timesteps.txt", comments="#", ndmin=2)
    # columns: step, time, a, z, dt, min bin, max bin, updates, g-, s-, sink-, b-updates,
    # wall-clock [ms], properties, dead time [ms]
    steps = rows[rows[:, 0] > 0]
    updates, step_wall = steps[:, 7].sum(), 1e-3 * steps[:, 12].sum()
    snap = max(d.glob("sod_*.hdf5"))
    with h5py.File(snap, "r") as f:
        l1 = l1_rho(f["PartType0/Coordinates"][...], f["PartType0/Densities"][...],
                    float(np.ravel(f["Header"].attrs["Time"])[0]), s)
    return dict(code="SWIFT", threads=threads, steps=len(steps) + 1, rate=updates / step_wall,
                wall=wall, mb=mb, l1=l1)


def run_galsph(work, threads, t_end, resolution, s, sets=()):
    from galsph.io.snapshot import read_snapshot
    rundir = Path(tempfile.mkdtemp(prefix=f"galsph{threads}_", dir=work))
    shutil.copy(RUNDIR / "config.toml", rundir / "config.toml")
    out = rundir / "output"
    env = dict(os.environ, NUMBA_NUM_THREADS=str(threads))
    cmd = [sys.executable, "-m", "galsph", "run", str(rundir), "--quiet",
           "--set", f"ics.resolution={resolution}", "--set", f"simulation.t_end={t_end}",
           "--set", "restart.every_minutes=0"]
    for kv in sets:
        cmd += ["--set", kv]
    wall, mb = run_child(cmd, rundir, env)
    with open(out / "timesteps.csv") as f:
        rows = list(csv.DictReader(f))[1:]
    updates = sum(int(r["active"]) for r in rows)
    step_wall = sum(float(r["wall"]) for r in rows)
    snaps = sorted(out.glob("snapshot_*.hdf5"))
    parts, hdr = read_snapshot(snaps[-1])
    l1 = l1_rho(parts.pos, parts.rho, hdr["Time"], s)
    rate = updates / step_wall if step_wall > 0 else float("nan")     # (the warm-up run)
    return dict(code="galsph", threads=threads, steps=len(rows) + 1, rate=rate,
                wall=wall, mb=mb, l1=l1)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--swift", required=True, type=Path, help="the SWIFT binary")
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--resolution", type=int, default=64)
    ap.add_argument("--t-end", type=float, default=0.2)
    ap.add_argument("--workdir", type=Path, default=None,
                    help="where the runs go (default: a temporary folder, removed)")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="passed to galsph run, e.g. hydro.viscosity=monaghan-balsara")
    a = ap.parse_args()
    if not os.access(a.swift, os.X_OK):
        sys.exit(f"bench/swift_sod.py: --swift {a.swift}: not an executable file")
    tmp, work = work_folder(a.workdir, "swift_sod_")
    s = galsph_ics(a.resolution)
    write_swift_ics(s, work / "ics.hdf5")
    cpu = cpu_name()
    print(f"SodShock_BCC_3D, N = {s.parts.n}, t = 0 -> {a.t_end:g}, on {cpu} "
          f"({os.cpu_count()} cores)", flush=True)
    if a.set:
        print(f"galsph with --set {' --set '.join(a.set)}", flush=True)
    run_galsph(work, max(a.threads), 0.1 * a.t_end, a.resolution, s, a.set)  # fills the cache
    results = []
    for threads in a.threads:
        for r in range(a.repeat):
            for f in (lambda: run_swift(a.swift, work, threads, a.t_end, s),
                      lambda: run_galsph(work, threads, a.t_end, a.resolution, s, a.set)):
                res = f()
                results.append(res)
                print(f"  {res['code']:6s} {threads} thread(s): {res['rate']:.3g} updates/s "
                      f"({res['steps']} steps, process {res['wall']:.1f} s), peak "
                      f"{res['mb']:.0f} MB ({1e6 * res['mb'] / s.parts.n * 1.048576:.0f} B per "
                      f"particle), L1(rho) {res['l1']:.5f}", flush=True)
    print("best and worst over the repeats (updates/s):")
    for threads in a.threads:
        rate = {c: [r["rate"] for r in results if r["code"] == c and r["threads"] == threads]
                for c in ("SWIFT", "galsph")}
        print(f"  {threads} thread(s): SWIFT {max(rate['SWIFT']):.3g} / {min(rate['SWIFT']):.3g}, "
              f"galsph {max(rate['galsph']):.3g} / {min(rate['galsph']):.3g}: galsph/SWIFT "
              f"{max(rate['galsph']) / max(rate['SWIFT']):.2f} (best against best)")
    if tmp is not None:
        tmp.cleanup()


if __name__ == "__main__":
    main()
