"""The problems of `galsph validate`: each one a run directory `runs/<name>/` (pressure-entropy
config) and its variants (the density-entropy twin, a boosted copy, resolutions, kernels: that
config with `--set` overrides), the overrides of each level, and its `report`, which computes
the metrics of the finished variants against the analytic or reference result, writes
`<out>/<name>.png` and returns the table rows.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..analysis import snapshots
from ..io.snapshot import read_snapshot
from .measures import (blob_marks, blob_series, convergence_order, corner_fill, disk_series,
                       fit_amplitude_growth, galilean_difference, gresho_l1, kh_growth_series,
                       kh_theory, mode_series, orbits_survived, overturn, problem_config,
                       spectrum_slope, square_metrics, turbulence_series)
from .plots import (blob_plot, disk_plot, galilean_plot, gresho_plot, kh_growth_plot,
                    kh_rollup_plot, square_plot, turbulence_plot)

RUNS = Path(__file__).resolve().parents[2] / "runs"
DENSITY = {"hydro.scheme": "density-entropy"}
COND = {"hydro.conductivity": 0.25}                 # GIZMO's default alpha_C


@dataclass
class Problem:
    rundir: str                                  # runs/<rundir>/config.toml
    variants: dict                               # label -> {section.key: value}
    report: Callable                             # (problem, {label: run dir}, out) -> rows
    levels: dict = field(default_factory=dict)   # level -> overrides applied to every variant
    long: dict = field(default_factory=dict)     # label -> overrides of variants run at level full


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


# -- reports ---------------------------------------------------------------------------------------
def _last(rundir):
    return snapshots(Path(rundir) / "output")[-1][1]


def _used(rundir):
    """The resolved config a variant ran with (its output/used_parameters.toml)."""
    import tomllib
    with open(Path(rundir) / "output" / "used_parameters.toml", "rb") as f:
        return tomllib.load(f)


def _near(rundir, t):
    """The snapshot of a run whose time is nearest to t."""
    return min(snapshots(Path(rundir) / "output"), key=lambda x: abs(x[0] - t))[1]


def report_square(prob, dirs, out, level):
    P0 = 2.5
    t_end = read_snapshot(_last(dirs["P-SPH"]))[1]["Time"]
    times = sorted({min(1.0, t_end), t_end})            # the t = 1 and 10 (smoke: one)
    snaps = {(k, t): read_snapshot(_near(d, t)) for k, d in dirs.items() for t in times}
    m = {key: square_metrics(p, h, P0) for key, (p, h) in snaps.items()}
    p0, h0 = read_snapshot(snapshots(Path(dirs["P-SPH"]) / "output")[0][1])
    fill0 = corner_fill(p0, h0["BoxSizeXYZ"])          # the ICs' (lattice rows in a corner)
    square_plot({f"{k}, t = {t:g}": v for (k, t), v in snaps.items()
                 if t == times[-1] or "conductivity" not in k}, out / "square.png", P0)
    rows = []
    for t in times:
        a, b = m["P-SPH", t], m["density SPH", t]
        ratio = b["edge_dP"] / a["edge_dP"]
        rows.append(Row("square", f"mean edge abs(P-P0)/P0, t = {t:g}", f"{a['edge_dP']:.3g}",
                        f"{b['edge_dP']:.3g}", f"P-SPH >= 5x smaller (ratio {ratio:.1f})",
                        bool(ratio >= 5.0) if t == times[0] else None,
                        {"ratio": ratio, "P-SPH": a["edge_dP"], "density SPH": b["edge_dP"]}))
        rows.append(Row("square", f"max abs(P-P0)/P0; rms v, t = {t:g}",
                        f"{a['max_dP']:.3g}; {a['v_rms']:.3g}",
                        f"{b['max_dP']:.3g}; {b['v_rms']:.3g}", "0; 0 (hydrostatic)"))
        rows.append(Row("square", f"shape: the square's gas in its corners (corner fill), "
                        f"t = {t:g}", f"{a['corner_fill'] / fill0:.2f}",
                        f"{b['corner_fill'] / fill0:.2f}", "1 (a square); 0 (a disc)", None,
                        {"P-SPH": a["corner_fill"] / fill0,
                         "density SPH": b["corner_fill"] / fill0}))
        if ("P-SPH + conductivity", t) in m:
            a, b = m["P-SPH + conductivity", t], m["density SPH + conductivity", t]
            rows.append(Row("square", f"with conductivity alpha_C = {COND['hydro.conductivity']}"
                            f": mean edge; max abs(P-P0)/P0, t = {t:g}",
                            f"{a['edge_dP']:.3g}; {a['max_dP']:.3g}",
                            f"{b['edge_dP']:.3g}; {b['max_dP']:.3g}",
                            "smaller than without", None,
                            {"psph": a["edge_dP"], "density": b["edge_dP"]}))
    return rows


def report_galilean(prob, dirs, out, level):
    """The boosted square, shifted back, against the unboosted one, beside the unboosted one
    against a copy displaced by 1e-13 lattice spacings: the chaotic particle dynamics amplify
    any round-off-sized difference at the same rate, so the boost adds nothing if the two
    curves agree."""
    c = np.sqrt(5.0 / 3.0 * 2.5)                  # sound speed of the outer gas, the flow scale
    curves, rows = {}, []
    pairs = {"P-SPH boosted": ("P-SPH", "P-SPH boosted", BOOST),
             "density SPH boosted": ("density SPH", "density SPH boosted", BOOST),
             "P-SPH displaced 1e-13": ("P-SPH", "P-SPH displaced", [0.0, 0.0])}
    for name, (a, b, boost) in pairs.items():
        if b not in dirs:
            continue
        pts = []
        for (t, pa), (_, pb) in zip(snapshots(Path(dirs[a]) / "output"),
                                    snapshots(Path(dirs[b]) / "output")):
            A, hA = read_snapshot(pa)
            B, _ = read_snapshot(pb)
            if name.endswith("1e-13"):             # same frame: compare directly
                d = galilean_difference(A, B, hA, [0.0, 0.0], c)
            else:
                d = galilean_difference(A, B, hA, boost, c)
            pts.append((t, d["dv"], d["dx"]))
        curves[name] = np.array(pts)
    galilean_plot(curves, out / "galilean.png")
    t_end = curves["P-SPH boosted"][-1, 0]
    res = prob.levels.get(level, {}).get("ics.resolution", prob.variants["P-SPH"]["ics.resolution"])
    dp, dd = curves["P-SPH boosted"][-1], curves["density SPH boosted"][-1]
    ok = max(dp[1], dp[2], dd[1], dd[2]) < 1e-6
    rows.append(Row("galilean", f"square {res}^2 boosted by (142.3, -31.4), shifted back: max "
                    f"abs(dv)/c; max abs(dx)/L at t = {t_end:g}", f"{dp[1]:.2g}; {dp[2]:.2g}",
                    f"{dd[1]:.2g}; {dd[2]:.2g}", "< 1e-6", ok,
                    {"P-SPH": {"dv": dp[1], "dx": dp[2]}, "density SPH": {"dv": dd[1], "dx": dd[2]}}))
    if "P-SPH displaced 1e-13" in curves:
        ref = curves["P-SPH displaced 1e-13"]
        ratio = curves["P-SPH boosted"][1:, 1] / np.maximum(ref[1:, 1], 1e-300)
        rows.append(Row("galilean", "boosted vs unboosted over displaced (1e-13 spacings) vs "
                        "unboosted, max abs(dv) ratio over t", f"{ratio.min():.2g}-{ratio.max():.2g}",
                        "", "~1: the boost acts like round-off", bool(ratio.max() < 100),
                        {"ratio": ratio}))
    return rows


def report_kh_growth(prob, dirs, out, level):
    ics, U0, sigma_lin = kh_theory(RUNS / prob.rundir)
    series, rows = {}, []
    for label, d in dirs.items():
        series[label] = kh_growth_series(Path(d) / "output", ics["mode"], U0)
    kh_growth_plot(series, sigma_lin, out / "kh_growth.png")
    for label, (t, e, em, sigma, t0, t1) in series.items():
        if not label.startswith("P-SPH") or label.endswith("boosted"):
            continue
        other = series.get(label.replace("P-SPH", "density SPH"))
        err = sigma / sigma_lin - 1
        res = prob.levels.get(level, {}).get("ics.resolution", label[6:] or "128")
        rows.append(Row("kh_growth", f"growth rate sigma ({res}^2), fit "
                        f"t = {t0:.2f}-{t1:.2f}", f"{sigma:.3f} ({100 * err:+.1f} %)",
                        f"{other[3]:.3f}" if other else "", f"{sigma_lin:.3f} (linear theory)",
                        abs(err) < 0.10 if "256" in label else None,
                        {"sigma": sigma, "sigma_density": other[3] if other else None,
                         "sigma_theory": sigma_lin}))
    if "P-SPH boosted" in series:
        s0, s1 = series["P-SPH"][3], series["P-SPH boosted"][3]
        res = prob.levels.get(level, {}).get("ics.resolution", 128)
        rows.append(Row("kh_growth", f"growth rate with the boost (142.3, -31.4) ({res}^2)",
                        f"{s1:.4f} ({100 * (s1 / s0 - 1):+.2f} % from unboosted)", "",
                        "within 1 % of the unboosted rate", bool(abs(s1 / s0 - 1) < 0.01),
                        {"sigma": s0, "sigma_boosted": s1}))
    return rows


def report_gresho(prob, dirs, out, level):
    rows, profiles, l1 = [], {}, {}
    t = 0.0
    for label, d in dirs.items():
        p, h = read_snapshot(_last(d))
        t = h["Time"]
        val, r, vphi = gresho_l1(p, h)
        l1[label] = (int(prob.variants[label].get("ics.resolution", 64)), val)
        profiles[f"{label}: L1 = {val:.3g}"] = (r, vphi)
    gresho_plot(profiles, out / "gresho.png")
    for kernel in sorted({k.rsplit(" ", 1)[0] for k in l1}):
        pts = sorted(v for k, v in l1.items() if k.rsplit(" ", 1)[0] == kernel)
        n, e = zip(*pts)
        order = convergence_order(n, e) if len(n) > 1 else float("nan")
        rows.append(Row("gresho", f"L1(v_phi) at t = {t:g}, N = {'/'.join(map(str, n))}^2 ({kernel})",
                        " / ".join(f"{x:.3g}" for x in e), "", f"order {order:.2f} (SPH ~0.5-1)",
                        None, {"kernel": kernel, "n": n, "l1": e, "order": order}))
    return rows


def report_kh_rollup(prob, dirs, out, level):
    """McNally KH and the contrast-10 contact, per resolution (variants "P-SPH N", "density SPH
    N"; no N: the run directory's): the seeded mode's amplitude at the middle and the end, and
    the roll-up (overturn) at the end, P-SPH against density SPH; McNally: the growth rate
    against linear theory; contrast 10: P-SPH rolled up by 2 t_KH, density SPH not (its
    surface tension holds the interface single-valued)."""
    name = prob.rundir
    res = {label: (Path(d) / "output", *mode_series(Path(d) / "output", 2))
           for label, d in dirs.items()}
    t_end = min(r[1][-1] for r in res.values())
    kh_rollup_plot(res, [t_end / 3, 2 * t_end / 3, t_end], out / f"{name}.png")
    crit = name == "kh_contrast10"
    if name == "kh_mcnally":
        _, U0, sigma = kh_theory(RUNS / prob.rundir)
    rows = []
    for suffix in sorted({lb.removeprefix("P-SPH") for lb in res if lb.startswith("P-SPH")},
                         key=len):
        at = f" ({suffix.strip()}^2)" if suffix else ""
        (_, tp, ap), (_, td, ad) = res["P-SPH" + suffix], res["density SPH" + suffix]
        mid = len(tp) // 2
        ratio = ap[-1] / ad[-1]
        rows.append(Row(name, f"seeded-mode amplitude at t = {tp[mid]:g} and {tp[-1]:g}{at}",
                        f"{ap[mid]:.3g}, {ap[-1]:.3g}", f"{ad[mid]:.3g}, {ad[-1]:.3g}",
                        f"ratio at the end {ratio:.1f}" if crit else "", None,
                        {"psph": ap, "density": ad, "t": tp, "ratio": ratio}))
        over = {}
        cells = max(8, _used(dirs["P-SPH" + suffix])["ics"]["resolution"] // 4)
        for scheme in ("P-SPH", "density SPH"):
            p, h = read_snapshot(_last(dirs[scheme + suffix]))
            over[scheme] = overturn(p, h["BoxSizeXYZ"], cells=cells)
        rolled = over["P-SPH"] >= 0.25 and over["density SPH"] < 0.25
        rows.append(Row(name, f"roll-up: fraction of columns (4 spacings wide) with an "
                        f"overturned interface at t = {tp[-1]:g}{at}",
                        f"{over['P-SPH']:.2f}", f"{over['density SPH']:.2f}",
                        "P-SPH rolls up (>= 0.25), density SPH does not (< 0.25)" if crit
                        else "", bool(rolled) if crit and level != "smoke" else None, over))
        if name == "kh_mcnally":
            fits = [fit_amplitude_growth(t, a, U0) for t, a in ((tp, ap), (td, ad))]
            cell = [f"{f[0]:.3g} ({100 * (f[0] / sigma - 1):+.0f} %), t = {f[1]:.2f}-{f[2]:.2f}"
                    if f[0] > 0 else "no linear phase in the snapshots" for f in fits]
            rows.append(Row(name, f"growth rate of the amplitude while 2 A_min < A < U0/10{at}",
                            *cell, f"{sigma:.3f} (linear theory of the smooth profile)", None,
                            {"P-SPH": fits[0][0], "density SPH": fits[1][0], "sigma": sigma}))
    return rows


def report_blob(prob, dirs, out, level):
    ics, gamma = problem_config(RUNS / prob.rundir)
    res = {}
    for label, d in dirs.items():
        res[label] = (*blob_series(Path(d) / "output", ics, gamma), Path(d) / "output")
    marks = blob_marks(res["P-SPH"][0])
    blob_plot(res, out / "blob.png", marks)

    def at(t, f, x):
        return float(np.interp(x, t, f))
    rows = []
    for suffix in ("", " + conductivity"):
        if "P-SPH" + suffix not in res:
            continue
        (tp, fp, _), (td, fd, _) = res["P-SPH" + suffix], res["density SPH" + suffix]
        rows.append(Row("blob", "surviving cloud mass fraction" + (
                        f" (alpha_C = {COND['hydro.conductivity']})" if suffix else "") +
                        " at t/tau_KH = " + ", ".join(f"{x:.3g}" for x in marks),
                        ", ".join(f"{at(tp, fp, x):.2f}" for x in marks),
                        ", ".join(f"{at(td, fd, x):.2f}" for x in marks),
                        "grid codes and P-SPH disrupt the cloud, density SPH keeps it (Agertz+07)",
                        None, {"t": tp, "psph": fp, "density": fd}))
    return rows


def report_turbulence(prob, dirs, out, level):
    """Velocity power spectrum at steady state: slope over the fit range against -5/3, and the
    wavenumber where k^(5/3) E(k) has fallen to half its value at the start of the fit range
    (where dissipation sets in)."""
    k_fit = (2.0, 4.0) if level == "smoke" else (4.0, 8.0)
    t_steady = 0.5 if level == "smoke" else 6.0
    res, rows = {}, []
    for label, d in dirs.items():
        res[label] = turbulence_series(Path(d) / "output", t_steady)
    turbulence_plot(res, k_fit, out / "turbulence.png")
    vals = {}
    for label, (t, mach, k, E, _) in res.items():
        comp = E * k ** (5.0 / 3.0)
        ref = np.interp(k_fit[0], k, comp)
        below = np.flatnonzero((k > k_fit[0]) & (comp < 0.5 * ref))
        vals[label] = (spectrum_slope(k, E, *k_fit), float(np.mean(mach[t >= t_steady])),
                       float(k[below[0]]) if below.size else float("nan"),
                       float(k[np.argmax(E)]))
    a, b = vals["P-SPH"], vals["density SPH"]
    rows.append(Row("turbulence", f"E(k) slope over k = {k_fit[0]:g}-{k_fit[1]:g} (t >= "
                    f"{t_steady:g}); rms Mach", f"{a[0]:.2f}; {a[1]:.2f}", f"{b[0]:.2f}; {b[1]:.2f}",
                    "-5/3 (Kolmogorov); Mach ~0.3", None, {"psph": a, "density": b}))
    rows.append(Row("turbulence", "k where k^(5/3) E(k) falls to half (dissipation)",
                    f"{a[2]:g}", f"{b[2]:g}", "larger is less numerical dissipation"))
    return rows


BOOST = [142.3, -31.4]


def report_keplerian(prob, dirs, out, level):
    """Orbits the ring survives (>= 80 % of it on circular orbits) and the drift of j(r) at half
    the shortest run (the maps of the PNG: the constant-alpha ring is gone, the others not)."""
    t_map = min(snapshots(Path(d) / "output")[-1][0] for d in dirs.values()) / 2
    results = {label: disk_series(Path(d) / "output", t_map=t_map) for label, d in dirs.items()}
    disk_plot(results, out / "keplerian.png")
    summary = {}
    for label, (t, f, prof, _, _, tm) in results.items():
        orbits, intact = orbits_survived(t, f)
        inner = (prof["r"] > 0.75) & (prof["r"] < 1.75)
        summary[label] = (orbits, intact, float(f[-1]),
                          float(np.nanmax(np.abs(prof["j_rel"][inner]))), tm / (2 * np.pi))
    cd, const, dens = (summary[k] for k in ("P-SPH", "P-SPH constant alpha", "density SPH"))

    def fmt(s):
        return f"{s[0]:.1f}{'+' if s[1] else ''} orbits (circular fraction {s[2]:.2f} at the end)"
    return [Row("keplerian", "orbits with >= 80 % of the ring on circular orbits (+: to the end "
                "of the run)", f"{fmt(cd)}; constant alpha = 1: {fmt(const)}", fmt(dens),
                "CD10 survives longer than constant viscosity", cd[0] > const[0] or
                (cd[1] and cd[2] > const[2]), {"cd": cd, "constant": const, "density": dens}),
            Row("keplerian", f"max abs(j/j_K - 1), 0.75 < r < 1.75, at {cd[4]:.1f} orbits",
                f"{cd[3]:.3g}; constant alpha: {const[3]:.3g}", f"{dens[3]:.3g}", "0")]


# -- the suite -------------------------------------------------------------------------------------
GALILEAN = {"ics.resolution": 32, "simulation.t_end": 1.0, "output.interval": 0.1,
            "output.times": []}


PROBLEMS = {
    "square": Problem("square", {"P-SPH": {}, "density SPH": DENSITY,
                                 "P-SPH + conductivity": COND,
                                 "density SPH + conductivity": DENSITY | COND}, report_square,
                      {"smoke": {"ics.resolution": 24, "simulation.t_end": 0.25,
                                 "output.times": []}}),
    "galilean": Problem("square", {k: v | GALILEAN for k, v in
                                   {"P-SPH": {}, "density SPH": DENSITY,
                                    "P-SPH boosted": {"ics.velocity": BOOST},
                                    "density SPH boosted": DENSITY | {"ics.velocity": BOOST},
                                    "P-SPH displaced": {"ics.jitter": 1e-13}}.items()},
                        report_galilean,
                        {"smoke": {"ics.resolution": 16, "simulation.t_end": 0.1,
                                   "output.interval": 0.05}}),
    "kh_growth": Problem("kh_growth", {"P-SPH": {}, "density SPH": DENSITY,
                                       "P-SPH boosted": {"ics.velocity": [142.3, -31.4]},
                                       "P-SPH 256": {"ics.resolution": 256,
                                                     "output.interval": 0.1}},
                         report_kh_growth,
                         {"smoke": {"ics.resolution": 32, "simulation.t_end": 1.0,
                                    "output.interval": 0.1, "ics.amplitude": 0.01}}),
    "kh_mcnally": Problem("kh_mcnally", {"P-SPH": {}, "density SPH": DENSITY}, report_kh_rollup,
                          {"smoke": {"ics.resolution": 24, "simulation.t_end": 1.2,
                                     "output.interval": 0.1}}),
    "kh_contrast10": Problem("kh_contrast10", {"P-SPH": {}, "density SPH": DENSITY,
                                               "P-SPH 128": {"ics.resolution": 128},
                                               "density SPH 128": DENSITY |
                                               {"ics.resolution": 128}},
                             report_kh_rollup,
                             {"smoke": {"ics.resolution": 16, "simulation.t_end": 0.5,
                                        "output.interval": 0.25}},
                             # 360,008 particles, ~4.5 h per scheme on one core here
                             long={"P-SPH 256": {"ics.resolution": 256},
                                   "density SPH 256": DENSITY | {"ics.resolution": 256}}),
    "blob": Problem("blob", {"P-SPH": {}, "density SPH": DENSITY,
                             "P-SPH + conductivity": COND,
                             "density SPH + conductivity": DENSITY | COND}, report_blob,
                    {"smoke": {"ics.resolution": 12, "simulation.t_end": 0.5059644256269407,
                               "output.interval": 0.25298221281347033}}),
    "turbulence": Problem("turbulence", {"P-SPH": {}, "density SPH": DENSITY},
                          report_turbulence,
                          {"smoke": {"ics.resolution": 8, "simulation.t_end": 1.0,
                                     "output.interval": 0.25, "turbulence.acceleration": 0.6}}),
    "keplerian": Problem("keplerian", {"P-SPH": {}, "P-SPH constant alpha":
                                       {"hydro.viscosity": "constant", "hydro.alpha": 1.0,
                                        "simulation.t_end": 12 * np.pi},   # gone by 2 orbits
                                       "density SPH": DENSITY},
                         report_keplerian,
                         {"smoke": {"ics.resolution": 12, "simulation.t_end": 2 * np.pi,
                                    "output.interval": np.pi,
                                    "potential.timestep_fraction": 0.03}}),
    "gresho": Problem("gresho", {f"{k} {n}": kv | {"ics.resolution": n}
                                 for k, kv in (("cubic/20", {}),
                                               ("cubic/20 glass", {"ics.lattice": "glass"}),
                                               ("wendland_c4/50",
                                                {"hydro.kernel": "wendland_c4",
                                                 "hydro.n_ngb": 50}))
                                 for n in (32, 64, 128)},
                      report_gresho,
                      {"smoke": {"simulation.t_end": 0.1, "output.times": []}}),
}


def smoke_variants(name, prob):
    """At smoke level: the higher resolutions dropped (kh_growth 256; gresho 64 and 128), and
    conductivity only on the square."""
    return {k: v for k, v in prob.variants.items()
            if not any(n in k for n in ("64", "128", "256"))
            and (name == "square" or "conductivity" not in k)}
