"""Run-directory reports, called by `runs/<name>/analyse.py`: each reads every output*/ directory
of the run (one per scheme), prints its metrics and writes a PNG beside the config.
"""
from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np

from ..analysis import (LAGRANGE_FRACTIONS, lagrangian_radii, last_snapshots, radial_profile,
                        snapshots)
from ..exact import noh_density, sedov_profile, shock_radius
from ..io.snapshot import read_snapshot
from .measures import (blob_marks, blob_series, disk_series, fit_amplitude_growth, gresho_l1,
                       kh_growth_series, kh_theory, mode_series, noh_metrics, orbits_survived,
                       problem_config, riemann_l1, spectrum_slope, square_metrics,
                       turbulence_series)
from .plots import (COLOURS, blob_plot, disk_plot, gresho_plot, kh_growth_plot, kh_rollup_plot,
                    pyplot, riemann_plot, square_plot, turbulence_plot)

SCHEME_LABEL = {"pressure-entropy": "P-SPH", "density-entropy": "density SPH"}


def run_schemes(rundir, sets, schemes=("pressure", "density")):
    """`galsph run RUNDIR` once per hydro scheme, into output_<scheme>/, with the `--set`
    arguments `sets` passed on (the `--run` of the analyse.py scripts)."""
    import subprocess
    for s in schemes:
        subprocess.run(["galsph", "run", str(rundir), "--overwrite", "--quiet", "--set",
                        f"hydro.scheme={s}-entropy", "--set", f"output.directory=output_{s}",
                        *sets], check=True)


def run_if_asked(rundir, argv):
    """`run_schemes` with the other arguments passed on when argv holds `--run`."""
    if "--run" in argv:
        run_schemes(rundir, [a for a in argv if a != "--run"])


def _outputs(rundir):
    """{scheme label: output directory} of every output*/ directory with snapshots."""
    out = {}
    for d in sorted(Path(rundir).glob("output*")):
        snaps = snapshots(d)
        if snaps:
            _, hdr = read_snapshot(snaps[-1][1])
            out[f"{SCHEME_LABEL.get(hdr['SPHScheme'], hdr['SPHScheme'])} ({d.name})"] = d
    if not out:
        raise SystemExit(f"{rundir}: no snapshots found; run `galsph run {rundir}` first")
    return out


def _snapshots_or_exit(rundir):
    runs = last_snapshots(rundir)
    if not runs:
        raise SystemExit(f"{rundir}: no snapshots found; run `galsph run {rundir}` first")
    return runs


def _save(fig, path):
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    pyplot().close(fig)
    print(f"plot written to {path}")


def _radial_report(rundir):
    """(rundir, config, last snapshots, figure, axes) of a radial density report."""
    rundir = Path(rundir)
    runs = _snapshots_or_exit(rundir)
    fig, ax = pyplot().subplots(figsize=(7, 4.8))
    return rundir, _read_config(rundir), runs, fig, ax


def _radial_density_axes(ax, title):
    ax.set_xlabel("r")
    ax.set_ylabel(r"density $\rho$")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax.set_title(title)


def _read_config(rundir):
    with open(Path(rundir) / "config.toml", "rb") as f:
        return tomllib.load(f)


# -- Riemann problems, Sedov, Noh ------------------------------------------------------------------
def riemann_report(rundir, window=(0.6, 1.5), png="profile.png", reference_csv=None):
    """Print L1(rho) of each scheme's last snapshot and plot rho, v, P, A against the exact solution."""
    rundir = Path(rundir)
    cfg = _read_config(rundir)
    ics = cfg["ics"]
    gamma = cfg.get("hydro", {}).get("gamma", 5.0 / 3.0)
    left = (ics["left"]["rho"], ics["left"]["P"], ics["left"].get("v", 0.0))
    right = (ics["right"]["rho"], ics["right"]["P"], ics["right"].get("v", 0.0))
    x0 = 0.5 * cfg["simulation"]["box_size"][0]
    runs = _snapshots_or_exit(rundir)
    results = {}
    for name, snap in runs.items():
        parts, hdr = read_snapshot(snap)
        l1 = riemann_l1(parts, hdr, left, right, gamma, x0, window)
        results[name] = (hdr["SPHScheme"], hdr["Time"], parts, l1, snap)
        print(f"{snap}: {hdr['SPHScheme']}, t = {hdr['Time']:.4g}, N = {parts.n}: "
              f"mean |rho - rho_exact| over {window[0]:g} <= x <= {window[1]:g} = {l1:.5f}")
    riemann_plot(results, left, right, gamma, x0, window, rundir / png, reference_csv)
    print(f"plot written to {rundir / png}")
    return {k: v[3] for k, v in results.items()}


def sedov_report(rundir, png="profile.png"):
    """Shock radius (peak of the binned density) of each scheme vs xi0 (E t^2/rho)^(1/5)."""
    rundir, cfg, runs, fig, ax = _radial_report(rundir)
    ics, gamma = cfg["ics"], cfg.get("hydro", {}).get("gamma", 5.0 / 3.0)
    dim = cfg["simulation"].get("dimensions", 3)
    E, rho0 = ics["energy"], ics.get("rho", 1.0)
    out = {}
    for c, (name, snap) in zip(COLOURS, runs.items()):
        parts, hdr = read_snapshot(snap)
        box = np.asarray(hdr["BoxSizeXYZ"], float)
        rb, rho_b, r = radial_profile(parts, 0.5 * box, box)
        R_sim = float(rb[np.argmax(rho_b)])
        R_exact = shock_radius(E, rho0, hdr["Time"], gamma, dim)
        err = R_sim / R_exact - 1.0
        out[name] = (R_sim, R_exact, err)
        print(f"{snap}: {hdr['SPHScheme']}, t = {hdr['Time']:.4g}, N = {parts.n}: shock radius "
              f"{R_sim:.4f} vs Sedov-Taylor {R_exact:.4f} ({100 * err:+.2f} %), peak density "
              f"{rho_b.max():.3f} (exact {rho0 * (gamma + 1) / (gamma - 1):.3f})")
        ax.plot(r, parts.rho, ".", ms=0.6, alpha=0.15, color=c)
        ax.plot(rb, rho_b, "-", color=c, lw=1.5,
                label=f"{name}/ ({hdr['SPHScheme']}): R_s {R_sim:.3f} ({100 * err:+.1f} %)")
        t = hdr["Time"]
    rr = np.linspace(1e-4, 0.5, 1000)
    prof = sedov_profile(rr, t, E, rho0, gamma, dim)
    ax.plot(rr, prof["rho"], "k-", lw=1.2, label="Sedov-Taylor")
    ax.set_xlim(0, 0.5)
    _radial_density_axes(ax, f"Sedov blast, t = {t:.3g}, E = {E:g}, gamma = {gamma:.4g}")
    _save(fig, rundir / png)
    return out


def noh_report(rundir, png="profile.png"):
    """Print the Noh metrics of each output directory's last snapshot and plot rho(r)."""
    rundir, cfg, runs, fig, ax = _radial_report(rundir)
    ics, gamma = cfg["ics"], cfg.get("hydro", {}).get("gamma", 5.0 / 3.0)
    rho0, v0 = ics.get("rho", 1.0), ics.get("v", 1.0)
    out = {}
    for c, (name, snap) in zip(COLOURS, runs.items()):
        parts, hdr = read_snapshot(snap)
        m = noh_metrics(parts, hdr, rho0, v0, gamma)
        out[name] = m
        print(f"{snap}: {hdr['SPHScheme']}, t = {m['t']:.4g}, N = {parts.n}: post-shock density "
              f"{m['rho_post']:.2f} (exact {m['rho_post_exact']:g}), centre {m['rho_centre']:.2f}, "
              f"shock at r = {m['r_shock']:.4f} (exact t/3 = {m['r_s']:.4f}, "
              f"{100 * (m['r_shock'] / m['r_s'] - 1):+.1f} %), L1(rho)/rho over r < 0.3 = "
              f"{m['l1']:.3f}")
        ax.plot(m["r"], parts.rho, ".", ms=0.6, alpha=0.15, color=c)
        ax.plot(*m["bins"], "-", color=c, lw=1.5,
                label=f"{name}/ ({hdr['SPHScheme']}, N = {parts.n}): post-shock "
                      f"{m['rho_post']:.1f}, shock {m['r_shock']:.3f}")
        t, dim = m["t"], m["dim"]
    rr = np.linspace(1e-3, 0.5, 2000)
    ax.plot(rr, noh_density(rr, t, dim, rho0, v0, gamma), "k-", lw=1.2, label="exact")
    ax.set_xlim(0, 0.5)
    ax.set_ylim(0, 1.3 * rho0 * ((gamma + 1) / (gamma - 1)) ** dim)
    _radial_density_axes(ax, f"Noh implosion, {dim}D, t = {t:.3g}, gamma = {gamma:.4g}")
    _save(fig, rundir / png)
    return out


# -- self-gravity and collisionless equilibrium ----------------------------------------------------
def evrard_report(rundir, png="profile.png"):
    """Energy conservation and radial rho, A, v_r profiles of each output directory's last
    snapshot (binned in log r), with E(t)/E(0) from energy.csv."""
    rundir = Path(rundir)
    runs = _snapshots_or_exit(rundir)
    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5))
    out = {}
    for c, (name, snap) in zip(COLOURS, runs.items()):
        parts, hdr = read_snapshot(snap)
        centre = np.sum(parts.mass[:, None] * parts.pos, axis=0) / parts.mass.sum()
        d = parts.pos - centre
        r = np.sqrt(np.sum(d ** 2, axis=1))
        vr = np.sum(parts.vel * d, axis=1) / np.maximum(r, 1e-12)
        e = np.genfromtxt(snap.parent / "energy.csv", delimiter=",", names=True)
        drift = float(np.max(np.abs(e["total"] / e["total"][0] - 1.0)))
        out[name] = {"t": hdr["Time"], "max_dE": drift}
        print(f"{snap}: {hdr['SPHScheme']}, t = {hdr['Time']:.3g}, N = {parts.n}: max |E/E0 - 1| "
              f"= {drift:.2e} over {len(e)} rows; W = {e['potential'][-1]:.4f}, "
              f"K = {e['kinetic'][-1]:.4f}, U = {e['thermal'][-1]:.4f}")
        edges = np.logspace(-2.5, 0.3, 36)
        idx = np.digitize(r, edges) - 1
        ok = (idx >= 0) & (idx < len(edges) - 1)
        mids = np.sqrt(edges[1:] * edges[:-1])
        label = f"{name}/ ({hdr['SPHScheme']}, N = {parts.n})"
        for ax, vals, ylab in ((axes[0, 0], parts.rho, r"density $\rho$"),
                               (axes[0, 1], parts.A, r"entropy $A = P/\rho^\gamma$"),
                               (axes[1, 0], vr, r"radial velocity $v_r$")):
            cnt = np.bincount(idx[ok], minlength=len(mids))
            mean = np.bincount(idx[ok], weights=vals[ok], minlength=len(mids)) / np.maximum(cnt, 1)
            sel = cnt > 0
            ax.plot(r, vals, ".", ms=0.5, alpha=0.1, color=c)
            ax.plot(mids[sel], mean[sel], "-", color=c, lw=1.4, label=label)
            ax.set_xscale("log")
            ax.set_xlabel("r")
            ax.set_ylabel(ylab)
            ax.grid(alpha=0.3)
        axes[1, 1].plot(e["time"], e["total"] / e["total"][0], "-", color=c, label=label)
    axes[0, 0].set_yscale("log")
    axes[0, 1].set_yscale("log")
    axes[1, 1].set_ylim(0.98, 1.02)
    axes[1, 1].set_xlabel("t")
    axes[1, 1].set_ylabel(r"$E_{tot}/E_{tot}(0)$")
    axes[1, 1].grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(f"Evrard collapse at t = {hdr['Time']:.3g}")
    _save(fig, rundir / png)
    return out


def equilibrium_report(rundir, png="profile.png"):
    """Lagrangian radii of every snapshot relative to the first, and E(t)/E(0); writes a PNG."""
    rundir = Path(rundir)
    out_dir = rundir / "output"
    snaps = sorted(out_dir.glob("snapshot_[0-9][0-9][0-9].hdf5"))
    if not snaps:
        raise SystemExit(f"{rundir}: no snapshots found; run `galsph run {rundir}` first")
    times, radii = [], []
    for snap in snaps:
        parts, hdr = read_snapshot(snap)
        times.append(hdr["Time"])
        radii.append(lagrangian_radii(parts))
    radii = np.array(radii)
    rel = radii / radii[0] - 1.0
    e = np.genfromtxt(out_dir / "energy.csv", delimiter=",", names=True)
    dE = float(np.max(np.abs(e["total"] / e["total"][0] - 1.0)))
    print(f"{out_dir}: N = {parts.n}, t = 0 .. {times[-1]:g}: largest Lagrangian-radius change "
          f"{100 * np.max(np.abs(rel)):.2f} % (mass fractions {LAGRANGE_FRACTIONS}), "
          f"max |E/E0 - 1| = {dE:.2e}, virial ratio 2K/|W| at the end "
          f"{2 * e['kinetic'][-1] / abs(e['potential'][-1]):.3f}")
    plt = pyplot()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.2))
    for k, f in enumerate(LAGRANGE_FRACTIONS):
        ax1.plot(times, radii[:, k], "o-", label=f"{int(100 * f)} % of the mass")
    ax1.set_yscale("log")
    ax1.set_xlabel("t")
    ax1.set_ylabel("Lagrangian radius")
    ax1.legend(fontsize=8)
    ax1.grid(alpha=0.3)
    ax2.plot(e["time"], e["total"] / e["total"][0], "k-")
    ax2.set_ylim(0.995, 1.005)
    ax2.set_xlabel("t")
    ax2.set_ylabel(r"$E/E_0$")
    ax2.grid(alpha=0.3)
    fig.suptitle(f"Collisionless equilibrium, N = {parts.n}")
    _save(fig, rundir / png)
    return {"max_radius_change": float(np.max(np.abs(rel))), "max_dE": dE}


# -- contacts, shear, vorticity --------------------------------------------------------------------
def square_report(rundir, png="square.png", P0=2.5):
    res = {k: read_snapshot(snapshots(d)[-1][1]) for k, d in _outputs(rundir).items()}
    for label, (p, h) in res.items():
        m = square_metrics(p, h, P0)
        print(f"{label}: t = {h['Time']:g}: mean edge |P-P0|/P0 = {m['edge_dP']:.3g}, max "
              f"{m['max_dP']:.3g}, v_rms = {m['v_rms']:.3g}")
    square_plot(res, Path(rundir) / png, P0)


def kh_growth_report(rundir, png="kh_growth.png"):
    ics, U0, sigma_lin = kh_theory(rundir)
    series = {}
    for label, d in _outputs(rundir).items():
        series[label] = kh_growth_series(d, ics["mode"], U0)
        s = series[label]
        print(f"{label}: sigma = {s[3]:.3f} (fit t = {s[4]:.2f}-{s[5]:.2f}), linear theory "
              f"{sigma_lin:.3f}: {100 * (s[3] / sigma_lin - 1):+.1f} %")
    kh_growth_plot(series, sigma_lin, Path(rundir) / png)


def kh_rollup_report(rundir, png="kh_rollup.png", mode=2):
    results = {}
    ics, U0, sigma = kh_theory(rundir)
    for label, d in _outputs(rundir).items():
        t, amp = mode_series(d, mode)
        results[label] = (d, t, amp)
        print(f"{label}: mode amplitude " + ", ".join(f"{a:.3g} (t = {x:g})" for x, a in
                                                      zip(t[::4], amp[::4])))
        if ics["profile"] == "mcnally":
            fit, t0, t1 = fit_amplitude_growth(t, amp, U0)
            print(f"{label}: growth rate {fit:.3f} (fit t = {t0:.2f}-{t1:.2f}), linear theory "
                  f"{sigma:.3f}")
    t_end = min(r[1][-1] for r in results.values())
    kh_rollup_plot(results, [t_end / 3, 2 * t_end / 3, t_end], Path(rundir) / png)


def gresho_report(rundir, png="gresho.png"):
    profiles = {}
    for label, d in _outputs(rundir).items():
        p, h = read_snapshot(snapshots(d)[-1][1])
        val, r, vphi = gresho_l1(p, h)
        print(f"{label}: t = {h['Time']:g}: L1(v_phi) = {val:.4g}")
        profiles[f"{label}: L1 = {val:.3g}"] = (r, vphi)
    gresho_plot(profiles, Path(rundir) / png)


def keplerian_report(rundir, png="keplerian.png"):
    results = {}
    for d in sorted(Path(rundir).glob("output*")):
        if snapshots(d):
            results[d.name] = disk_series(d)
            t, f, last, _, _, _ = results[d.name]
            orbits, intact = orbits_survived(t, f)
            inner = (last["r"] > 0.75) & (last["r"] < 1.75)
            print(f"{d.name}: circular fraction {f[-1]:.3f} at {t[-1] / (2 * np.pi):.1f} orbits; "
                  f"{'intact to the end' if intact else f'>= 0.8 to {orbits:.1f} orbits'}; "
                  f"max |j/j_K - 1| (0.75 < r < 1.75) = {np.nanmax(np.abs(last['j_rel'][inner])):.3g}")
    disk_plot(results, Path(rundir) / png)


def blob_report(rundir, png="blob.png"):
    ics, gamma = problem_config(rundir)
    results = {}
    for label, d in _outputs(rundir).items():
        t, f = blob_series(d, ics, gamma)
        results[label] = (t, f, d)
        print(f"{label}: surviving cloud fraction " + ", ".join(f"{x:.2f} (t = {y:.2f} tau_KH)"
                                                               for y, x in zip(t, f)))
    blob_plot(results, Path(rundir) / png, blob_marks(next(iter(results.values()))[0]))


def turbulence_report(rundir, png="turbulence.png", t_steady=6.0, k_fit=(4.0, 8.0)):
    results = {}
    for label, d in _outputs(rundir).items():
        t_s = min(t_steady, snapshots(d)[-1][0])
        results[label] = turbulence_series(d, t_s)
        t, mach, k, E, _ = results[label]
        print(f"{label}: rms Mach {np.mean(mach[t >= t_s]):.3f} (t >= {t_s:g}), slope "
              f"{spectrum_slope(k, E, *k_fit):.2f} over k = {k_fit[0]:g}-{k_fit[1]:g}")
    turbulence_plot(results, k_fit, Path(rundir) / png)
