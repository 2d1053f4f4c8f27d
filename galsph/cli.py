"""`galsph` command line: run, ics, info, validate (DESIGN §4.2).

Exit codes: 0 finished; 2 bad input (one line naming file, key and what is allowed);
3 stopped cleanly before the end with a checkpoint (SIGTERM/SIGINT, a STOP file, --max-steps,
[restart] max_run_time); 1 anything else.
"""
from __future__ import annotations

import argparse
import sys
import tomllib
from pathlib import Path

import numpy as np


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        sys.stderr.write(f"galsph: {message}\n")
        raise SystemExit(2)


def _overrides(items):
    """--set section.key=VALUE (VALUE in TOML syntax; bare words are strings)."""
    out = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or "." not in key:
            raise ValueError(f"--set {item!r}: expected section.key=value")
        try:
            out[key] = tomllib.loads(f"v = {value}")["v"]
        except ValueError:              # not TOML (or an integer of over 4300 digits)
            out[key] = value
    return out


def main(argv=None) -> int:
    ap = _Parser(prog="galsph", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run a run directory (RUNDIR/config.toml)")
    r.add_argument("rundir", type=Path)
    r.add_argument("--overwrite", action="store_true", help="replace an existing output directory")
    r.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE",
                   help="override a config value, e.g. --set hydro.scheme='density-entropy'")
    r.add_argument("--quiet", action="store_true", help="no progress display")
    mode = r.add_mutually_exclusive_group()
    mode.add_argument("--restart", action="store_true",
                      help="continue bit-exactly from the newest valid checkpoint")
    mode.add_argument("--from-snapshot", type=Path, metavar="FILE",
                      help="start from a snapshot or GADGET/GIZMO HDF5 IC file, at its time")
    r.add_argument("--max-steps", type=int, default=0, metavar="N",
                   help="stop after N steps with a checkpoint (exit 3)")
    r.add_argument("--scheme", choices=("pressure-entropy", "density-entropy"),
                   help="shortcut for --set hydro.scheme=...; density-entropy also writes to "
                        "output_density/ (unless [output] directory is set with --set)")
    v = sub.add_parser("validate", help="run the validation problems, write PNGs, print the table")
    v.add_argument("names", nargs="*", help="problems (default: all)")
    v.add_argument("--level", choices=("smoke", "default", "full"), default="default",
                   help="smoke: tiny resolutions (seconds); default: the README table; full: "
                        "adds the variants longer than a 3-hour session on 2 cores (contrast 10 "
                        "at 256^2)")
    v.add_argument("--out", type=Path, default=Path("validation"), help="directory for the runs and PNGs")
    v.add_argument("--rerun", action="store_true", help="rerun variants that are already complete")
    v.add_argument("--variant", action="append", default=[], metavar="LABEL",
                   help="run only this variant (repeatable; labels as --status lists them); the "
                        "problem is reported once all its variants are complete")
    v.add_argument("--status", action="store_true",
                   help="list the variants: complete, the time of their newest checkpoint, or not "
                        "run (runs nothing)")
    i = sub.add_parser("ics", help="write the initial conditions of RUNDIR only")
    i.add_argument("rundir", type=Path)
    i.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE")
    f = sub.add_parser("info", help="summarise a snapshot or checkpoint file")
    f.add_argument("file", type=Path)
    c = sub.add_parser("cooling-curve", help="print (and plot) the net cooling rate "
                       "Lambda/n_H^2 against T of gas in ionisation equilibrium")
    c.add_argument("--nH", type=float, nargs="+", default=[1.0], metavar="N_H",
                   help="hydrogen densities in cm^-3 (default 1)")
    c.add_argument("--z", type=float, default=0.0, help="redshift of the UVB and the CMB")
    c.add_argument("--uvb", default="none",
                   help='"none" (default), "fg09", "hm12", "fg20" or a TREECOOL file')
    c.add_argument("--recombination", choices=("cen92", "vf96"), default="cen92")
    c.add_argument("--metallicity", type=float, default=0.0, help="in solar units")
    c.add_argument("--self-shielding", action="store_true")
    c.add_argument("--logT", type=float, nargs=3, default=[3.5, 8.5, 0.05],
                   metavar=("MIN", "MAX", "STEP"), help="log10 T grid (default 3.5 8.5 0.05)")
    c.add_argument("--plot", type=Path, metavar="FILE.png", help="also plot |Lambda|/n_H^2")
    args = ap.parse_args(argv)

    from .config import ConfigError
    try:
        if args.command == "run":
            return _run(args)
        if args.command == "ics":
            return _ics(args)
        if args.command == "validate":
            return _validate(args)
        if args.command == "cooling-curve":
            return _cooling_curve(args)
        return _info(args)
    except (ConfigError, ValueError) as exc:
        sys.stderr.write(f"galsph: {' '.join(str(exc).splitlines())}\n")     # one line
        return 2


def _run(args):
    from .run import Run, RunError
    if args.max_steps < 0:
        raise ValueError(f"--max-steps {args.max_steps}: must be >= 0")
    sets = _overrides(args.set)
    if args.scheme:
        sets["hydro.scheme"] = args.scheme
        if args.scheme == "density-entropy":
            sets.setdefault("output.directory", "output_density")
    run = Run(args.rundir, sets, overwrite=args.overwrite, quiet=args.quiet,
              restart=args.restart, from_snapshot=args.from_snapshot, max_steps=args.max_steps)
    try:
        out = run.execute()
    except RunError as exc:
        sys.stderr.write(f"galsph: run stopped: {exc}\n")
        return 1
    except KeyboardInterrupt:
        sys.stderr.write("galsph: interrupted (no checkpoint written)\n")
        return 1
    if out.stopped:
        sys.stderr.write(f"galsph: stopped ({out.stopped}) at t = {run.integ.t:.6g}, step "
                         f"{run.integ.step_count}; checkpoint {out.checkpoint}; continue with: "
                         f"galsph run {args.rundir} --restart\n")
        return 3
    last = f" (last: {out.written[-1].name})" if out.written else ""
    print(f"galsph: {len(out.written)} snapshots in {run.outdir}/{last}")
    return 0


def _cooling_curve(args):
    """Λ_net/n_H^2 (erg cm^3 s^-1, > 0 cools) and n_e/n_H on a log T grid, one column pair per
    density; optionally the plot of |Λ_net|/n_H^2 (solid: cooling, dashed: heating)."""
    from .physics.cooling import cooling_curve
    lo, hi, step = args.logT
    if not (hi > lo and step > 0 and (hi - lo) / step <= 1e5):
        raise ValueError(f"--logT {lo:g} {hi:g} {step:g}: must be MIN < MAX and 0 < STEP with "
                         "at most 1e5 points")
    if min(args.nH) <= 0 or args.z < 0 or args.metallicity < 0:
        raise ValueError("--nH, --z, --metallicity: densities must be > 0, z and Z >= 0")
    logT = np.arange(lo, hi + 0.5 * step, step)
    curves = [cooling_curve(logT, n, args.z, args.uvb, args.recombination, args.metallicity,
                            args.self_shielding) for n in args.nH]
    head = "".join(f"  {'Lambda/nH^2 (nH=' + format(n, 'g') + ')':>24s}  {'ne/nH':>10s}"
                   for n in args.nH)
    print(f"# z = {args.z:g}, uvb = {args.uvb}, recombination = {args.recombination}, "
          f"Z = {args.metallicity:g} Zsun{', self-shielding' if args.self_shielding else ''}")
    print(f"{'log10T':>7s}{head}")
    for k, x in enumerate(logT):
        print(f"{x:7.3f}" + "".join(f"  {lam[k]:24.5e}  {ne[k]:10.4e}" for lam, ne in curves))
    if args.plot:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(6.4, 4.4))
        for n, (lam, _) in zip(args.nH, curves):
            line, = ax.plot(logT, np.where(lam > 0, lam, np.nan), label=f"n_H = {n:g} cm$^{{-3}}$")
            ax.plot(logT, np.where(lam < 0, -lam, np.nan), "--", color=line.get_color())
        ax.set_yscale("log")
        top = max(float(np.nanmax(np.abs(lam))) for lam, _ in curves)
        ax.set_ylim(1e-4 * top, 2.0 * top)
        ax.set_xlabel("log$_{10}$ T [K]")
        ax.set_ylabel(r"$|\Lambda_{\rm net}|/n_{\rm H}^2$ [erg cm$^3$ s$^{-1}$]")
        ax.set_title(f"z = {args.z:g}, UVB {args.uvb} (dashed: net heating)", fontsize=10)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(args.plot, dpi=120)
        plt.close(fig)
    return 0


def _validate(args):
    from .io.atomic import atomic_text
    from .validation.suite import Interrupted, collected_table, status, table, validate
    if args.status:
        print("\n".join(status(args.names, args.level, args.out)))
        return 0
    try:
        rows = validate(args.names, level=args.level, out=args.out, rerun=args.rerun,
                        echo=lambda m: sys.stderr.write(m + "\n"), only=args.variant)
    except Interrupted as exc:
        sys.stderr.write(f"galsph: {exc}\n")
        return 3
    if rows:
        print(table(rows))
    atomic_text(args.out / f"table_{args.level}.md", collected_table(args.out, args.level) + "\n")
    sys.stderr.write(f"galsph: every problem validated so far: {args.out}/table_{args.level}.md\n")
    return 0 if all(r.ok is not False for r in rows) else 1


def _ics(args):
    """Initial conditions with converged smoothing lengths, densities and entropies."""
    from .run import make_integrator, prepare, write_run_snapshot
    s = prepare(args.rundir, _overrides(args.set))
    out = args.rundir / s.config.output["directory"]
    integ = make_integrator(s)
    try:
        integ.start(**s.thermal)
    except RuntimeError as exc:              # HydroError, StateError: numerical failure
        sys.stderr.write(f"galsph: initial conditions failed: {exc}\n")
        return 1
    out.mkdir(parents=True, exist_ok=True)
    path = out / "ics.hdf5"
    write_run_snapshot(path, s, integ)
    print(f"galsph: {integ.parts.n} particles written to {path}")
    return 0


def _stats(name, a):
    """One line: name, min / median / max (per component for vectors)."""
    a = np.asarray(a)
    if a.ndim == 2:
        return "\n".join(_stats(f"{name}[{k}]", a[:, k]) for k in range(a.shape[1]))
    if a.size == 0:
        return f"    {name:24s} (empty)"
    if a.dtype.kind not in "iufb":
        return f"    {name:24s} ({a.dtype})"
    a = a.astype(np.float64)
    return (f"    {name:24s} min {np.min(a):12.5g}  median {np.median(a):12.5g}  "
            f"max {np.max(a):12.5g}")


def _info(args):
    """Header, particle counts, time and min/median/max of each field of a snapshot or checkpoint."""
    import h5py
    from .io import checkpoint as ckpt
    path = args.file
    if not path.is_file():
        raise ValueError(f"{path}: no such file")
    try:
        h5py.File(path, "r").close()
    except OSError as exc:
        raise ValueError(f"{path}: not a readable HDF5 file ({exc.__class__.__name__})") from None
    if ckpt.is_checkpoint(path):
        return _info_checkpoint(path)
    with h5py.File(path, "r") as f:
        if "Header" not in f:
            raise ValueError(f"{path}: no /Header group (not a snapshot or checkpoint)")
        hdr = dict(f["Header"].attrs)
        time = float(np.asarray(hdr.get("Time", np.nan)))
        z = float(np.asarray(hdr.get("Redshift", 0.0)))
        code = hdr.get("Code", b"?")
        code = code.decode() if isinstance(code, bytes) else str(code)
        print(f"{path}: snapshot ({code}), time {time:.6g}, redshift {z:.6g}")
        print("  Header:")
        for key in sorted(hdr):
            value = hdr[key]
            value = value.decode() if isinstance(value, bytes) else np.asarray(value).tolist()
            print(f"    {key} = {value}")
        for t in range(6):
            g = f"PartType{t}"
            if g not in f:
                continue
            grp = f[g]
            n = grp["ParticleIDs"].shape[0] if "ParticleIDs" in grp else 0
            print(f"  {g}: {n} particles")
            for name in sorted(grp):
                print(_stats(name, grp[name][...]))
    return 0


def _info_checkpoint(path):
    from .io import checkpoint as ckpt
    try:
        arrays, meta = ckpt.read_checkpoint(path)
        status = "checksum OK"
    except ckpt.CheckpointError as exc:
        raise ValueError(str(exc)) from None
    integ = meta["integrator"]
    print(f"{path}: galsph checkpoint ({status}), written by galsph {meta['code_version']} at "
          f"{meta['written']}")
    print(f"  time {integ['t']:.12g}, step {integ['step_count']}, segment {integ['segment']}, "
          f"next snapshot {meta['snap_index']:03d}, checkpoint number {meta['checkpoint_index']}")
    ptype = arrays["particles/ptype"]
    for t in range(6):
        n = int(np.count_nonzero(ptype == t))
        if n:
            print(f"  PartType{t}: {n} particles")
    for name in sorted(arrays):
        print(_stats(name, arrays[name]))
    return 0
