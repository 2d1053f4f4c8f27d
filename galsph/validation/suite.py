"""`galsph validate [NAMES]`: run the validation problems (`problems.PROBLEMS`), write their PNGs
and print the table.

Each variant runs in `<out>/<name>/<variant>/` (created; a variant whose output is complete is
not run again unless --rerun), then the problem's `report` writes `<out>/<name>.png` and returns
its table rows.  `--level smoke` shrinks every problem to seconds (the CI smoke test); `default`
is the resolution of the table in README; `full` adds the variants that take longer than one
3-hour session of the 2-core development machine (a problem's `long` variants).
"""
from __future__ import annotations

import json
import shutil
from pathlib import Path

from ..io.atomic import atomic_text
from .problems import PROBLEMS, RUNS, Row, smoke_variants


class Interrupted(RuntimeError):
    """A variant stopped cleanly before its end (STOP file, signal); `galsph validate` again
    continues it from its checkpoint."""


def _newest_meta(dest: Path):
    """The metadata of a variant's newest checkpoint, None if it has none."""
    from ..io import checkpoint as ckpt
    found = ckpt.checkpoints(dest / "output" / "restart")
    return ckpt.read_meta(found[0]) if found else None


def _reached(src: Path, dest: Path, sets: dict):
    """None if dest has no checkpoint that runs/<src> with `sets` may continue (none, or the ICs
    or physics differ); else whether its newest checkpoint has reached that config's t_end."""
    from ..config import ICS_SECTION, physics_changes, plain
    from ..run import configure
    meta = _newest_meta(dest)
    if meta is None:
        return None
    old, new = meta["config"], plain(configure(src, sets).config.as_dict())
    if old.get(ICS_SECTION) != new.get(ICS_SECTION) or physics_changes(old, new):
        return None
    return meta["integrator"]["t"] >= new["simulation"]["t_end"]


def run_variant(src: Path, dest: Path, overrides: dict, rerun=False) -> Path:
    """Run runs/<src>/config.toml with overrides in `dest`: skipped when already complete,
    continued from its checkpoint when it was stopped or when the resolved config (runs/<src>
    with the overrides) changed only where a restart may change it (a later t_end, other output
    times), else started afresh.  dest/overrides.txt records the overrides."""
    from ..run import Run
    sets = dict(overrides) | {"output.progress": False}
    done = None if rerun else _reached(src, dest, sets)
    if done is not None:
        shutil.copy(src / "config.toml", dest / "config.toml")
        (dest / "overrides.txt").write_text(repr(sorted(overrides.items())) + "\n")
        if done:
            return dest
        out = Run(dest, sets, restart=True).execute()
    else:
        if dest.exists():
            shutil.rmtree(dest)
        dest.mkdir(parents=True)
        shutil.copy(src / "config.toml", dest / "config.toml")
        (dest / "overrides.txt").write_text(repr(sorted(overrides.items())) + "\n")
        out = Run(dest, sets).execute()
    if out.stopped:
        raise Interrupted(f"{dest}: stopped ({out.stopped}); run galsph validate again to "
                          "continue it")
    return dest


def _variants(names, level, out):
    """(name, problem, {label: (run directory, overrides)}) of the named problems."""
    names = list(names or PROBLEMS)
    unknown = [n for n in names if n not in PROBLEMS]
    if unknown:
        raise ValueError(f"unknown validation problem {unknown[0]!r}: must be one of "
                         + ", ".join(PROBLEMS))
    for name in names:
        prob = PROBLEMS[name]
        variants = (smoke_variants(name, prob) if level == "smoke" else
                    prob.variants | prob.long if level == "full" else prob.variants)
        yield name, prob, {label: (Path(out) / name / label.replace(" ", "_").replace("/", "-"),
                                   dict(sets) | prob.levels.get(level, {}))
                           for label, sets in variants.items()}


def status(names=None, level="default", out="validation") -> list[str]:
    """One line per variant: complete, its newest checkpoint (where the next `galsph validate`
    continues it; a variant running now shows its last one), or not run."""
    lines = []
    for name, _, variants in _variants(names, level, out):
        for label, (dest, _) in variants.items():
            meta = _newest_meta(dest)
            if meta is None:
                state = "not run"
            else:
                t, t_end = meta["integrator"]["t"], meta["config"]["simulation"]["t_end"]
                state = (f"complete (t = {t:g})" if t >= t_end else
                         f"checkpoint at t = {t:g} of {t_end:g} (step "
                         f"{meta['integrator']['step_count']})")
            lines.append(f"{name:14s} {label:26s} {state:44s} {dest}")
    return lines


def validate(names=None, level="default", out="validation", rerun=False, echo=print,
             only=()):
    """Run the named problems (all by default); returns the table rows.  `only`: run just these
    variants (e.g. two long ones side by side, one per process); a problem is reported once
    every variant of it is complete."""
    out = Path(out)
    rows = []
    chosen = list(_variants(names, level, out))
    labels = {lb for _, _, variants in chosen for lb in variants}
    unknown = [lb for lb in only if lb not in labels]
    if unknown:
        raise ValueError(f"--variant {unknown[0]!r}: not a variant of " + ", ".join(
            n for n, _, _ in chosen) + f" at level {level}; its variants: "
            + ", ".join(sorted(labels)))
    for name, prob, variants in chosen:
        dirs = {}
        for label, (dest, sets) in variants.items():
            if only and label not in only:
                continue
            echo(f"galsph validate: {name}: {label}")
            dirs[label] = run_variant(RUNS / prob.rundir, dest, sets, rerun)
        waiting = [lb for lb, (dest, sets) in variants.items() if lb not in dirs and not
                   _reached(RUNS / prob.rundir, dest, sets)]
        if waiting:
            echo(f"galsph validate: {name}: reported once these are complete: "
                 + ", ".join(waiting))
            continue
        dirs = {lb: dest for lb, (dest, _) in variants.items()}
        got = prob.report(prob, dirs, out, level)
        atomic_text(out / name / f"rows_{level}.json",
                    json.dumps([[r.cells(), None if r.ok is None else bool(r.ok)]
                                for r in got], indent=1))
        rows += got
    return rows


def collected_table(out, level) -> str:
    """The table of every problem validated so far at `level` under `out` (each `galsph
    validate NAME` leaves its rows in out/NAME/rows_LEVEL.json), in the registry's order."""
    lines = []
    for name in PROBLEMS:
        f = Path(out) / name / f"rows_{level}.json"
        if f.exists():
            lines += [Row(*cells[:5], ok) for cells, ok in json.loads(f.read_text())]
    return table(lines)


def table(rows) -> str:
    """A markdown table of the rows."""
    head = ["problem", "metric", "P-SPH", "density SPH", "reference / criterion", "pass"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r.cells()) + " |" for r in rows]
    return "\n".join(lines)
