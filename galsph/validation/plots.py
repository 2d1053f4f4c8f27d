"""The validation problems' figures: each function writes one PNG from already-computed data
(measures) or from the snapshots of the runs.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..analysis import snapshots
from ..exact import riemann_solution
from ..io.snapshot import read_snapshot
from .measures import spectrum_slope

COLOURS = ("tab:blue", "tab:red", "tab:green", "tab:purple")


def pyplot():
    """matplotlib.pyplot on the file-only Agg backend."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def finish(plt, fig, path, dpi):
    """Lay out, write and close a figure."""
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


# -- Riemann problems ------------------------------------------------------------------------------
def riemann_plot(results, left, right, gamma, x0, window, path, reference_csv):
    """results: {name: (scheme, t, parts, L1, snapshot)} -> rho, v, P, A against x beside the
    exact solution (and a reference csv x, rho, vx, P where given)."""
    plt = pyplot()
    t = next(iter(results.values()))[1]
    xs = np.linspace(window[0] - 0.1, window[1] + 0.1, 2000)
    ex = riemann_solution(xs, t, left, right, gamma, x0=x0)
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5), sharex=True)
    panels = [("rho", r"density $\rho$"), ("v", r"velocity $v_x$"),
              ("P", r"pressure $P$"), ("A", r"entropy $A = P/\rho^\gamma$")]
    ex["A"] = ex["P"] / ex["rho"] ** gamma
    ref = None
    if reference_csv is not None and Path(reference_csv).exists():
        rows = [ln for ln in Path(reference_csv).read_text().splitlines()
                if ln.strip() and not ln.startswith("#")]
        cols = rows[0].split(",")
        data = np.array([[float(v) for v in ln.split(",")] for ln in rows[1:]])
        ref = {c: data[:, k] for k, c in enumerate(cols)}
    for ax, (key, label) in zip(axes.flat, panels):
        ax.plot(xs, ex[key], "k-", lw=1.2, label="exact", zorder=5)
        for k, (c, (name, (scheme, _, parts, l1, _))) in enumerate(zip(COLOURS, results.items())):
            x = parts.pos[:, 0]
            sel = (x >= xs[0]) & (x <= xs[-1])
            vals = {"rho": parts.rho, "v": parts.vel[:, 0], "P": parts.P_bar,
                    "A": parts.A}[key]
            ax.plot(x[sel], vals[sel], ".", ms=1.0, alpha=0.25, color=c)
            # binned means make the profile readable under the particle scatter
            edges = np.linspace(xs[0], xs[-1], 121)
            idx = np.digitize(x[sel], edges)
            mids, means = [], []
            for b in range(1, len(edges)):
                m = idx == b
                if m.any():
                    mids.append(0.5 * (edges[b - 1] + edges[b]))
                    means.append(vals[sel][m].mean())
            ax.plot(mids, means, "-" if k == 0 else "--", color=c, lw=1.4, zorder=6 - k,
                    label=f"{scheme} (L1 = {l1:.4f})" if key == "rho" else scheme)
        if ref is not None and key in ("rho", "v", "P"):
            rk = {"rho": "rho", "v": "vx", "P": "P"}[key]
            sel = (ref["x"] >= xs[0]) & (ref["x"] <= xs[-1])
            ax.plot(ref["x"][sel], ref[rk][sel], "s", ms=3, mfc="none", color="tab:orange",
                    label="SWIFT pressure-entropy" if key == "rho" else None)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("x")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(f"Riemann problem at t = {t:.3g}, gamma = {gamma:g}")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


# -- square test -----------------------------------------------------------------------------------
def square_plot(results, path, P0):
    """results: {label: (parts, header)} -> density maps and P/P0 - 1 against the distance to
    the initial edge (Chebyshev distance from the centre minus 1/4)."""
    plt = pyplot()
    n = len(results)
    fig, ax = plt.subplots(n, 3, figsize=(13, 4.2 * n), squeeze=False)
    for row, (label, (p, hdr)) in enumerate(results.items()):
        box = np.asarray(hdr["BoxSizeXYZ"])
        x, y = np.mod(p.pos[:, 0], box[0]), np.mod(p.pos[:, 1], box[1])
        s = 40000.0 / p.n
        im = ax[row, 0].scatter(x, y, c=p.rho, s=s, cmap="viridis", vmin=1, vmax=4, lw=0)
        ax[row, 0].set_title(f"{label}\ndensity" if "t =" in label
                            else f"{label}\ndensity, t = {hdr['Time']:g}", fontsize=9)
        fig.colorbar(im, ax=ax[row, 0])
        im = ax[row, 1].scatter(x, y, c=p.P_bar / P0 - 1, s=s, cmap="RdBu_r", vmin=-0.3,
                                vmax=0.3, lw=0)
        ax[row, 1].set_title("P / P0 - 1")
        fig.colorbar(im, ax=ax[row, 1])
        for a in ax[row, :2]:
            a.set_aspect("equal")
            a.set_xlim(0, box[0])
            a.set_ylim(0, box[1])
        d = np.maximum(np.abs(x / box[0] - 0.5), np.abs(y / box[1] - 0.5)) - 0.25
        ax[row, 2].plot(d, p.P_bar / P0 - 1, ".", ms=1.5, color=COLOURS[row % len(COLOURS)])
        ax[row, 2].axhline(0.0, color="k", lw=0.8)
        ax[row, 2].set_xlim(-0.15, 0.15)
        ax[row, 2].set_ylim(-0.6, 0.6)
        ax[row, 2].set_xlabel("distance to the initial edge (box units)")
        ax[row, 2].set_ylabel("P / P0 - 1")
    finish(plt, fig, path, 90)


# -- Galilean invariance ---------------------------------------------------------------------------
def galilean_plot(curves, path):
    """curves: {label: [[t, dv, dx], ...]} -> semilog difference against time."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for i, (label, pts) in enumerate(curves.items()):
        ok = pts[:, 1] > 0
        ax.semilogy(pts[ok, 0], pts[ok, 1], "o-", ms=3, color=COLOURS[i % len(COLOURS)],
                    label=label)
    ax.axhline(1e-6, color="k", ls=":", lw=0.8)
    ax.set_xlabel("t")
    ax.set_ylabel("max |dv| / c against the unboosted run")
    ax.legend(fontsize=8)
    finish(plt, fig, path, 100)


# -- Kelvin-Helmholtz growth -----------------------------------------------------------------------
def kh_growth_plot(series, sigma_theory, path):
    """series: {label: (t, E_y, E_mode, sigma, t0, t1)} -> semilog E_y(t) (thin) and the seeded
    mode's vertical kinetic energy (thick) with its fit, beside linear theory."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 5))
    for i, (label, (t, e, em, sigma, t0, t1)) in enumerate(series.items()):
        c = COLOURS[i % len(COLOURS)]
        ax.semilogy(t, e, "-", lw=0.8, color=c, alpha=0.6, label=f"{label}: all of E_y")
        ax.semilogy(t, em, "o-", ms=3, color=c, label=f"{label}: seeded mode, sigma = {sigma:.3f}")
        if np.isfinite(t0):
            tt = np.linspace(t0, t1, 10)
            e0 = np.exp(np.interp(t0, t, np.log(em)))
            ax.semilogy(tt, e0 * np.exp(2 * sigma * (tt - t0)), "--", color=c, lw=1)
            ax.axvspan(t0, t1, color=c, alpha=0.05)
    if sigma_theory and series:
        t, _, em, _, t0, _ = next(iter(series.values()))
        t0 = t0 if np.isfinite(t0) else t[1]
        tt = np.linspace(t0, t[-1], 10)
        e0 = np.exp(np.interp(t0, t, np.log(em)))
        ax.semilogy(tt, e0 * np.exp(2 * sigma_theory * (tt - t0)), "k:",
                    label=f"linear theory: sigma = {sigma_theory:.3f}")
    ax.set_xlabel("t")
    ax.set_ylabel("vertical kinetic energy")
    ax.legend(fontsize=7)
    finish(plt, fig, path, 100)


# -- Kelvin-Helmholtz roll-up and blob: density maps -----------------------------------------------
def _map(ax, p, sel, header, title, **scatter):
    """log10 rho of the `sel` particles in the x-y plane of the periodic box, without ticks."""
    box = np.asarray(header["BoxSizeXYZ"])
    ax.scatter(np.mod(p.pos[sel, 0], box[0]), np.mod(p.pos[sel, 1], box[1]),
               c=np.log10(p.rho[sel]), cmap="magma", lw=0, **scatter)
    ax.set_aspect("equal")
    ax.set_xlim(0, box[0])
    ax.set_ylim(0, box[1])
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(title, fontsize=8)


def kh_rollup_plot(results, times, path):
    """results: {label: (outdir, t, amplitude)} -> density maps at `times` (rows: schemes) and
    the amplitudes against time."""
    plt = pyplot()
    n = len(results)
    fig = plt.figure(figsize=(3.6 * (len(times) + 1.3), 3.4 * n))
    gs = fig.add_gridspec(n, len(times) + 1, width_ratios=[1] * len(times) + [1.3])
    ax_amp = fig.add_subplot(gs[:, -1])
    for row, (label, (outdir, t, amp)) in enumerate(results.items()):
        snaps = snapshots(outdir)
        for col, tt in enumerate(times):
            time, snap = min(snaps, key=lambda s: abs(s[0] - tt))
            p, h = read_snapshot(snap)
            _map(fig.add_subplot(gs[row, col]), p, np.ones(p.n, bool), h,
                 f"{label}, t = {time:g}", s=20000.0 / p.n)
        ax_amp.semilogy(t, amp, "o-", ms=3, color=COLOURS[row % len(COLOURS)], label=label)
    ax_amp.set_xlabel("t")
    ax_amp.set_ylabel("seeded-mode amplitude of v_y")
    ax_amp.legend(fontsize=8)
    finish(plt, fig, path, 90)


def blob_plot(results, path, marks):
    """results: {label: (t/tau_KH, fraction, outdir)} -> density slices at the snapshots nearest
    t/tau_KH = marks (rows: variants) and the surviving fraction against t/tau_KH."""
    plt = pyplot()
    n = len(results)
    fig = plt.figure(figsize=(4.4 * len(marks) + 4.4, 1.45 * n + 0.9))
    gs = fig.add_gridspec(n, len(marks) + 1, width_ratios=[1] * len(marks) + [0.9])
    ax_f = fig.add_subplot(gs[:, -1])
    for row, (label, (t, f, outdir)) in enumerate(results.items()):
        ax_f.plot(t, f, "o-", ms=3, color=COLOURS[row % len(COLOURS)], label=label)
        snaps = snapshots(outdir)
        for col, mark in enumerate(marks):
            k = int(np.argmin(np.abs(t - mark)))
            p, h = read_snapshot(snaps[k][1])
            box = np.asarray(h["BoxSizeXYZ"])
            sl = np.abs(np.mod(p.pos[:, 2], box[2]) - 0.5 * box[2]) < 0.03 * box[2]
            _map(fig.add_subplot(gs[row, col]), p, sl, h, f"{label}, t = {t[k]:.2f} tau_KH",
                 s=1.5, vmin=-0.3, vmax=1.2)
    ax_f.set_xlabel("t / tau_KH")
    ax_f.set_ylabel("surviving cloud mass fraction")
    ax_f.set_ylim(0, 1.1)
    ax_f.legend(fontsize=8)
    fig.suptitle("log rho in the slice |z - L/2| < 0.03 L (-0.3 to 1.2)", fontsize=9)
    finish(plt, fig, path, 90)


# -- Gresho vortex ---------------------------------------------------------------------------------
def gresho_plot(profiles, path, ncols=3):
    """profiles: {label: (r, v_phi)} -> v_phi(r) beside the exact profile, `ncols` per row
    (the validation set: one row per kernel, one column per resolution)."""
    from galsph.ics.flows import gresho_solution
    plt = pyplot()
    ncols = min(ncols, len(profiles))
    nrows = -(-len(profiles) // ncols)
    fig, ax = plt.subplots(nrows, ncols, figsize=(4.2 * ncols, 3.6 * nrows), squeeze=False)
    rr = np.linspace(0, 0.5, 400)
    for a in ax.flat[len(profiles):]:
        a.set_visible(False)
    for a, (label, (r, v)) in zip(ax.flat, profiles.items()):
        a.plot(r, v, ".", ms=1, alpha=0.4, color="tab:blue")
        a.plot(rr, gresho_solution(rr)[0], "k-", lw=1)
        a.set_xlim(0, 0.5)
        a.set_ylim(-0.1, 1.1)
        a.set_title(label, fontsize=9)
        a.set_xlabel("r")
        a.set_ylabel("v_phi")
    finish(plt, fig, path, 90)


# -- Keplerian disk --------------------------------------------------------------------------------
def disk_plot(results, path):
    """results: {label: disk_series(...)} -> particle maps and j(r)/j_K - 1 at the map time,
    and the circular fraction against orbits."""
    plt = pyplot()
    n = len(results)
    fig, ax = plt.subplots(1, n + 2, figsize=(4.3 * (n + 2), 4.2))
    j_max = 0.2
    for i, (label, (t, f, prof, p, pot, t_map)) in enumerate(results.items()):
        c = COLOURS[i % len(COLOURS)]
        d = p.pos[:, :2] - pot.centre[:2]
        ax[i].scatter(d[:, 0], d[:, 1], s=0.3, color=c, lw=0)
        ax[i].set_aspect("equal")
        ax[i].set_xlim(-2.3, 2.3)
        ax[i].set_ylim(-2.3, 2.3)
        ax[i].set_title(f"{label}\nt = {t_map / (2 * np.pi):.1f} orbits at r = 1", fontsize=9)
        ax[n].plot(prof["r"], prof["j_rel"], "-", color=c, label=label)
        inner = (prof["r"] > 0.75) & (prof["r"] < 1.75)
        j_max = max(j_max, 1.1 * float(np.nanmax(np.abs(prof["j_rel"][inner]))))
        ax[n + 1].plot(t / (2 * np.pi), f, "o-", ms=3, color=c, label=label)
    ax[n].axhline(0, color="k", lw=0.8)
    ax[n].set_ylim(-j_max, j_max)
    ax[n].set_xlabel("r")
    ax[n].set_ylabel(f"j / j_Kepler - 1 (t = {t_map / (2 * np.pi):.1f} orbits)")
    ax[n + 1].set_ylim(0, 1.05)
    ax[n + 1].axhline(0.8, color="k", ls=":", lw=0.8)
    ax[n + 1].set_xlabel("orbits at r = 1")
    ax[n + 1].set_ylabel("mass fraction on circular orbits")
    ax[n + 1].legend(fontsize=7)
    finish(plt, fig, path, 90)


# -- driven turbulence -----------------------------------------------------------------------------
def turbulence_plot(results, k_fit, path):
    """results: {label: (t, mach, k, E, H/L)} -> compensated spectra k^(5/3) E(k) (Kolmogorov:
    flat), the fit range and the kernel scale k = L/(2H), and Mach(t)."""
    plt = pyplot()
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.3))
    for i, (label, (t, mach, k, E, H)) in enumerate(results.items()):
        c = COLOURS[i % len(COLOURS)]
        s = spectrum_slope(k, E, *k_fit)
        ax[0].loglog(k, E * k ** (5.0 / 3.0), "o-", ms=3, color=c,
                     label=f"{label}: slope {s:.2f} (k = {k_fit[0]:g}-{k_fit[1]:g})")
        ax[1].plot(t, mach, "o-", ms=3, color=c, label=label)
    ax[0].axvspan(*k_fit, color="0.9")
    ax[0].axvline(0.5 / H, color="0.4", ls="--", lw=1, label="kernel diameter 2H")
    ax[0].set_xlabel("k / (2 pi / L)")
    ax[0].set_ylabel("k^(5/3) E(k)")
    ax[0].legend(fontsize=8)
    ax[1].set_xlabel("t")
    ax[1].set_ylabel("rms Mach number")
    ax[1].legend(fontsize=8)
    finish(plt, fig, path, 90)
