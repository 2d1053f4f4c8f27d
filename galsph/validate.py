"""`galsph validate [NAMES]`: run the validation problems, write their PNGs and print the table.

Every problem is a run directory `runs/<name>/` (pressure-entropy config); its variants (the
density-entropy twin, a boosted copy, resolutions, kernels) are that config with `--set`
overrides.  Each variant runs in `validation/<name>/<variant>/` (created; a variant whose
output is complete is not run again unless --rerun), then the problem's `report` computes its
metrics against the analytic or reference result, writes `validation/<name>.png` and returns
table rows.  `--level smoke` shrinks every problem to seconds (the CI smoke test); `default` is
the resolution of the table in README.
"""
from __future__ import annotations

import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from . import validation as V
from .io.snapshot import read_snapshot

RUNS = Path(__file__).resolve().parents[1] / "runs"
DENSITY = {"hydro.scheme": "density-entropy"}


@dataclass
class Problem:
    rundir: str                                  # runs/<rundir>/config.toml
    variants: dict                               # label -> {section.key: value}
    report: Callable                             # (problem, {label: run dir}, out) -> rows
    levels: dict = field(default_factory=dict)   # level -> overrides applied to every variant


@dataclass
class Row:
    problem: str
    metric: str
    psph: str
    density: str
    reference: str
    ok: bool | None = None                       # None: no pass/fail criterion
    data: dict = field(default_factory=dict)     # the numbers behind the cells

    def cells(self):
        verdict = {True: "yes", False: "NO", None: ""}[self.ok]
        return [self.problem, self.metric, self.psph, self.density, self.reference, verdict]


def _last(rundir):
    return V.snapshots(Path(rundir) / "output")[-1][1]


# -- reports ------------------------------------------------------------------------------------
def report_square(prob, dirs, out, level):
    P0 = 2.5
    res, rows = {}, []
    for label in ("P-SPH", "density SPH"):
        res[label] = read_snapshot(_last(dirs[label]))
    m = {k: V.square_metrics(p, h, P0) for k, (p, h) in res.items()}
    t = res["P-SPH"][1]["Time"]
    V.square_plot(res, out / "square.png", P0)
    ratio = m["density SPH"]["edge_dP"] / m["P-SPH"]["edge_dP"]
    rows.append(Row("square", f"mean edge abs(P-P0)/P0, t = {t:g}", f"{m['P-SPH']['edge_dP']:.3g}",
                    f"{m['density SPH']['edge_dP']:.3g}",
                    f"P-SPH >= 5x smaller (ratio {ratio:.1f})", ratio >= 5.0,
                    {"ratio": ratio, **{k: v["edge_dP"] for k, v in m.items()}}))
    rows.append(Row("square", f"max abs(P-P0)/P0, t = {t:g}", f"{m['P-SPH']['max_dP']:.3g}",
                    f"{m['density SPH']['max_dP']:.3g}", "0 (hydrostatic)"))
    rows.append(Row("square", f"rms velocity, t = {t:g}", f"{m['P-SPH']['v_rms']:.3g}",
                    f"{m['density SPH']['v_rms']:.3g}", "0"))
    return rows


def report_galilean(prob, dirs, out, level):
    rows = []
    for scheme, (a, b) in {"P-SPH": ("P-SPH", "P-SPH boosted"),
                           "density SPH": ("density SPH", "density SPH boosted")}.items():
        pa, ha = read_snapshot(_last(dirs[a]))
        pb, hb = read_snapshot(_last(dirs[b]))
        boost = prob.variants[b]["ics.velocity"]
        c = np.sqrt(5.0 / 3.0 * 2.5)              # sound speed of the outer gas, the flow scale
        d = V.galilean_difference(pa, pb, ha, boost, c)
        rows.append((scheme, d, ha["Time"]))
    (_, dp, t), (_, dd, _) = rows
    ok = max(dp["dv"], dp["dx"]) < 1e-6
    return [Row("galilean", f"square boosted by (142.3, -31.4): max abs(dv)/c, t = {t:g}",
                f"{dp['dv']:.2g}", f"{dd['dv']:.2g}", "< 1e-6 (round-off)", ok,
                {"P-SPH": dp, "density SPH": dd}),
            Row("galilean", f"same, max abs(dx)/L, t = {t:g}", f"{dp['dx']:.2g}",
                f"{dd['dx']:.2g}", "< 1e-6", ok)]


def report_kh_growth(prob, dirs, out, level):
    from .exact import kh_linear
    import tomllib
    with open(RUNS / prob.rundir / "config.toml", "rb") as f:
        ics = tomllib.load(f)["ics"]
    U0 = 0.5 * abs(ics["v_in"] - ics["v_out"])
    sigma_lin = kh_linear.shear_layer_growth_rate(2 * np.pi * ics["mode"], ics["width"], U0,
                                                  ics["rho_in"], ics["P"], 5.0 / 3.0)
    series, rows = {}, []
    for label, d in dirs.items():
        t, e = V.vertical_kinetic_energy(Path(d) / "output")
        e_ref = 0.5 * U0 ** 2                   # kinetic energy of the shear flow (unit mass)
        sigma, t0, t1 = V.fit_growth(t, e, e_ref=e_ref)
        series[label] = (t, e, sigma, t0, t1)
    V.kh_growth_plot(series, sigma_lin, out / "kh_growth.png")
    for label, (t, e, sigma, t0, t1) in series.items():
        if not label.startswith("P-SPH"):
            continue
        other = series.get(label.replace("P-SPH", "density SPH"))
        err = sigma / sigma_lin - 1
        rows.append(Row("kh_growth", f"growth rate sigma ({label[6:] or '128'}^2), fit "
                        f"t = {t0:.2f}-{t1:.2f}", f"{sigma:.3f} ({100 * err:+.1f} %)",
                        f"{other[2]:.3f}" if other else "", f"{sigma_lin:.3f} (linear theory)",
                        abs(err) < 0.10 if "256" in label else None,
                        {"sigma": sigma, "sigma_density": other[2] if other else None,
                         "sigma_theory": sigma_lin}))
    return rows


def report_gresho(prob, dirs, out, level):
    rows, profiles, l1 = [], {}, {}
    t = 0.0
    for label, d in dirs.items():
        p, h = read_snapshot(_last(d))
        t = h["Time"]
        val, r, vphi = V.gresho_l1(p, h)
        l1[label] = (int(prob.variants[label].get("ics.resolution", 64)), val)
        profiles[f"{label}: L1 = {val:.3g}"] = (r, vphi)
    V.gresho_plot(profiles, out / "gresho.png")
    for kernel in sorted({k.rsplit(" ", 1)[0] for k in l1}):
        pts = sorted(v for k, v in l1.items() if k.rsplit(" ", 1)[0] == kernel)
        n, e = zip(*pts)
        order = V.convergence_order(n, e) if len(n) > 1 else float("nan")
        rows.append(Row("gresho", f"L1(v_phi) at t = {t:g}, N = {'/'.join(map(str, n))}^2 ({kernel})",
                        " / ".join(f"{x:.3g}" for x in e), "", f"order {order:.2f} (SPH ~0.5-1)",
                        None, {"kernel": kernel, "n": n, "l1": e, "order": order}))
    return rows


BOOST = [142.3, -31.4]
PROBLEMS = {
    "square": Problem("square", {"P-SPH": {}, "density SPH": DENSITY}, report_square,
                      {"smoke": {"ics.resolution": 24, "simulation.t_end": 0.25,
                                 "output.times": []}}),
    "galilean": Problem("square", {"P-SPH": {}, "density SPH": DENSITY,
                                   "P-SPH boosted": {"ics.velocity": BOOST},
                                   "density SPH boosted": DENSITY | {"ics.velocity": BOOST}},
                        report_galilean,
                        {"smoke": {"ics.resolution": 16, "simulation.t_end": 0.1,
                                   "output.times": []}}),
    "kh_growth": Problem("kh_growth", {"P-SPH": {}, "density SPH": DENSITY,
                                       "P-SPH 256": {"ics.resolution": 256,
                                                     "output.interval": 0.1}},
                         report_kh_growth,
                         {"smoke": {"ics.resolution": 32, "simulation.t_end": 1.0,
                                    "output.interval": 0.1, "ics.amplitude": 0.01}}),
    "gresho": Problem("gresho", {f"{k} {n}": kv | {"ics.resolution": n}
                                 for k, kv in (("cubic/20", {}),
                                               ("wendland_c4/50",
                                                {"hydro.kernel": "wendland_c4",
                                                 "hydro.n_ngb": 50}))
                                 for n in (32, 64, 128)},
                      report_gresho,
                      {"smoke": {"simulation.t_end": 0.1, "output.times": []}}),
}


def _smoke_variants(name, prob):
    """At smoke level: the largest resolutions dropped (kh_growth: 256; gresho: 128)."""
    return {k: v for k, v in prob.variants.items() if "256" not in k and "128" not in k}


# -- running -----------------------------------------------------------------------------------
def run_variant(src: Path, dest: Path, overrides: dict, rerun=False) -> Path:
    """Run runs/<src>/config.toml with overrides in `dest` (skipped when already complete)."""
    from .run import Run
    done = dest / "output" / "restart" / "latest"
    if done.exists() and not rerun and (dest / "overrides.txt").exists() and \
            (dest / "overrides.txt").read_text() == repr(sorted(overrides.items())):
        from .io import checkpoint as ckpt
        meta = ckpt.read_meta(ckpt.checkpoints(dest / "output" / "restart")[0])
        if meta["integrator"]["t"] >= meta["config"]["simulation"]["t_end"]:
            return dest
    if dest.exists():
        shutil.rmtree(dest)
    dest.mkdir(parents=True)
    shutil.copy(src / "config.toml", dest / "config.toml")
    (dest / "overrides.txt").write_text(repr(sorted(overrides.items())))
    Run(dest, dict(overrides) | {"output.progress": False}).execute()
    return dest


def validate(names=None, level="default", out="validation", rerun=False, echo=print):
    """Run the named problems (all by default); returns the table rows."""
    out = Path(out)
    names = list(names or PROBLEMS)
    unknown = [n for n in names if n not in PROBLEMS]
    if unknown:
        raise ValueError(f"unknown validation problem {unknown[0]!r}: must be one of "
                         + ", ".join(PROBLEMS))
    rows = []
    for name in names:
        prob = PROBLEMS[name]
        variants = _smoke_variants(name, prob) if level == "smoke" else prob.variants
        dirs = {}
        for label, sets in variants.items():
            dest = out / name / label.replace(" ", "_").replace("/", "-")
            echo(f"galsph validate: {name}: {label}")
            dirs[label] = run_variant(RUNS / prob.rundir, dest,
                                      dict(sets) | prob.levels.get(level, {}), rerun)
        rows += prob.report(prob, dirs, out, level)
    return rows


def table(rows) -> str:
    """A markdown table of the rows."""
    head = ["problem", "metric", "P-SPH", "density SPH", "reference / criterion", "pass"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r.cells()) + " |" for r in rows]
    return "\n".join(lines)
