"""Metrics and plots of the P-SPH validation problems (psph.md §5; issue 6): the square test,
Galilean invariance, the Kelvin-Helmholtz growth rate and the Gresho vortex.

Each `*_metrics` function is pure (particles or arrays in, numbers out); each `*_plot` writes one
PNG from already-computed data.  `galsph.validate` runs the problems and calls them; the
run-directory scripts (`runs/<name>/analyse.py`) call the `*_report` functions.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from .analysis import COLOURS, _pyplot
from .io.snapshot import read_snapshot

SCHEME_LABEL = {"pressure-entropy": "P-SPH", "density-entropy": "density SPH"}


def snapshots(outdir):
    """[(time, path)] of the numbered snapshots of one output directory, in time order."""
    out = []
    for path in sorted(Path(outdir).glob("snapshot_[0-9][0-9][0-9].hdf5")):
        import h5py
        with h5py.File(path, "r") as f:
            out.append((float(f["Header"].attrs["Time"]), path))
    return out


def snapshot_at(outdir, t, tol=1e-9):
    for time, path in snapshots(outdir):
        if abs(time - t) <= tol * max(1.0, abs(t)):
            return path
    raise FileNotFoundError(f"{outdir}: no snapshot at t = {t:g}")


# -- square test ------------------------------------------------------------------------------
def interface_particles(parts, box):
    """Particles within their support radius of a particle of the other phase (the phase is
    the entropy, which SPH advects exactly: A below or above the geometric mean of its range)."""
    dim = int(np.count_nonzero(np.asarray(box) > 0))
    x = np.mod(parts.pos[:, :dim], box[:dim])
    lo, hi = parts.A.min(), parts.A.max()
    inner = parts.A < np.sqrt(lo * hi)
    tree = cKDTree(x, boxsize=np.asarray(box[:dim]))
    pairs = tree.query_pairs(r=float(np.median(parts.h)), output_type="ndarray")
    cross = pairs[inner[pairs[:, 0]] != inner[pairs[:, 1]]]
    edge = np.zeros(parts.n, np.bool_)
    edge[cross.ravel()] = True
    return edge


def square_metrics(parts, header, P0):
    """Pressure deviation |P - P0|/P0: mean over the interface particles and max over all;
    rms velocity (P is P_bar for P-SPH, A rho^gamma for density SPH)."""
    box = np.asarray(header["BoxSizeXYZ"])
    dP = np.abs(parts.P_bar / P0 - 1.0)
    edge = interface_particles(parts, box)
    return {"edge_dP": float(dP[edge].mean()), "max_dP": float(dP.max()),
            "v_rms": float(np.sqrt(np.mean(np.sum(parts.vel ** 2, axis=1))))}


def square_plot(results, path, P0):
    """results: {label: (parts, header)} -> density maps and P/P0 - 1 against the distance to
    the initial edge (Chebyshev distance from the centre minus 1/4)."""
    plt = _pyplot()
    n = len(results)
    fig, ax = plt.subplots(n, 3, figsize=(13, 4.2 * n), squeeze=False)
    for row, (label, (p, hdr)) in enumerate(results.items()):
        box = np.asarray(hdr["BoxSizeXYZ"])
        x, y = np.mod(p.pos[:, 0], box[0]), np.mod(p.pos[:, 1], box[1])
        s = 40000.0 / p.n
        im = ax[row, 0].scatter(x, y, c=p.rho, s=s, cmap="viridis", vmin=1, vmax=4, lw=0)
        ax[row, 0].set_title(f"{label}\ndensity, t = {hdr['Time']:g}", fontsize=9)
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
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


# -- Galilean invariance ------------------------------------------------------------------------
def galilean_difference(a, b, header, boost, scale):
    """Max |x_b - boost t - x_a| (minimum image) / L and max |v_b - boost - v_a| / scale over the
    particles of two runs, matched by id."""
    box = np.asarray(header["BoxSizeXYZ"], dtype=np.float64)
    dim = int(np.count_nonzero(box > 0))
    t = float(header["Time"])
    ia, ib = np.argsort(a.ids), np.argsort(b.ids)
    if not np.array_equal(a.ids[ia], b.ids[ib]):
        raise ValueError("the two runs have different particles")
    boost = np.zeros(3) + np.pad(np.asarray(boost, float), (0, 3 - len(boost)))
    dx = (b.pos[ib] - boost * t) - a.pos[ia]
    for k in range(dim):
        dx[:, k] -= box[k] * np.round(dx[:, k] / box[k])
    dv = (b.vel[ib] - boost) - a.vel[ia]
    return {"dx": float(np.abs(dx[:, :dim]).max() / box[:dim].max()),
            "dv": float(np.abs(dv[:, :dim]).max() / scale)}


# -- Kelvin-Helmholtz growth ---------------------------------------------------------------------
def vertical_kinetic_energy(outdir):
    """t and E_y = sum 1/2 m v_y^2 of every snapshot of an output directory."""
    t, e = [], []
    for time, path in snapshots(outdir):
        p, _ = read_snapshot(path)
        t.append(time)
        e.append(0.5 * float(np.sum(p.mass * p.vel[:, 1] ** 2)))
    return np.array(t), np.array(e)


def fit_growth(t, e, lo=3.0, hi=1e-2, e_ref=None):
    """Growth rate sigma of the mode amplitude from E_y ~ exp(2 sigma t): least-squares slope
    of ln E_y / 2 over the linear phase, i.e. from when E_y first exceeds `lo` times its
    minimum (the seed has turned into the eigenmode) until it reaches `hi` e_ref (non-linear;
    e_ref = the kinetic energy of the shear flow).  Returns (sigma, t_start, t_end); sigma = 0
    when fewer than 3 snapshots lie in that phase."""
    i0 = int(np.argmin(e[: max(2, len(e) // 2)]))
    start = np.flatnonzero((np.arange(len(e)) > i0) & (e > lo * e[i0]))
    stop = len(e)
    if e_ref is not None:
        over = np.flatnonzero(e > hi * e_ref)
        stop = over[0] + 1 if over.size else len(e)
    if start.size == 0 or stop - start[0] < 3:
        return 0.0, np.nan, np.nan
    sel = np.arange(start[0], stop)
    slope = np.polyfit(t[sel], np.log(e[sel]), 1)[0]
    return 0.5 * slope, float(t[sel[0]]), float(t[sel[-1]])


def kh_growth_plot(series, sigma_theory, path):
    """series: {label: (t, E_y, sigma, t0, t1)} -> semilog E_y(t) with the fits and the theory."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 5))
    for i, (label, (t, e, sigma, t0, t1)) in enumerate(series.items()):
        c = COLOURS[i % len(COLOURS)]
        ax.semilogy(t, e, "o-", ms=3, color=c, label=f"{label}: sigma = {sigma:.3f}")
        if np.isfinite(t0):
            tt = np.linspace(t0, t1, 10)
            e0 = np.exp(np.interp(t0, t, np.log(e)))
            ax.semilogy(tt, e0 * np.exp(2 * sigma * (tt - t0)), "--", color=c, lw=1)
    if sigma_theory and series:
        t, e, _, t0, _ = next(iter(series.values()))
        t0 = t0 if np.isfinite(t0) else t[1]
        tt = np.linspace(t0, t[-1], 10)
        e0 = np.exp(np.interp(t0, t, np.log(e)))
        ax.semilogy(tt, e0 * np.exp(2 * sigma_theory * (tt - t0)), "k:",
                    label=f"linear theory: sigma = {sigma_theory:.3f}")
    ax.set_xlabel("t")
    ax.set_ylabel("E_y = sum m v_y^2 / 2")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


# -- Gresho vortex ----------------------------------------------------------------------------
def gresho_l1(parts, header, r_max=0.5):
    """L1(v_phi) = mean |v_phi - v_phi,exact(r)| over particles with r < r_max of the centre."""
    from galsph.ics.flows import gresho_solution
    box = np.asarray(header["BoxSizeXYZ"])
    d = np.mod(parts.pos[:, :2], box[:2]) - 0.5 * box[:2]
    r = np.hypot(d[:, 0], d[:, 1])
    with np.errstate(invalid="ignore", divide="ignore"):
        vphi = (d[:, 0] * parts.vel[:, 1] - d[:, 1] * parts.vel[:, 0]) / r
    sel = (r < r_max) & (r > 0)
    return float(np.mean(np.abs(vphi[sel] - gresho_solution(r[sel])[0]))), r, vphi


def convergence_order(n1d, l1):
    """p of L1 ~ N_1D^-p, least squares in log-log."""
    return float(-np.polyfit(np.log(n1d), np.log(l1), 1)[0])


def gresho_plot(profiles, path):
    """profiles: {label: (r, v_phi)} -> v_phi(r) beside the exact profile."""
    from galsph.ics.flows import gresho_solution
    plt = _pyplot()
    fig, ax = plt.subplots(1, len(profiles), figsize=(4.2 * len(profiles), 4), squeeze=False)
    rr = np.linspace(0, 0.5, 400)
    for a, (label, (r, v)) in zip(ax[0], profiles.items()):
        a.plot(r, v, ".", ms=1, alpha=0.4, color="tab:blue")
        a.plot(rr, gresho_solution(rr)[0], "k-", lw=1)
        a.set_xlim(0, 0.5)
        a.set_ylim(-0.1, 1.1)
        a.set_title(label, fontsize=9)
        a.set_xlabel("r")
    ax[0, 0].set_ylabel("v_phi")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


# -- run-directory reports (runs/<name>/analyse.py) ----------------------------------------------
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


def square_report(rundir, png="square.png", P0=2.5):
    res = {k: read_snapshot(snapshots(d)[-1][1]) for k, d in _outputs(rundir).items()}
    for label, (p, h) in res.items():
        m = square_metrics(p, h, P0)
        print(f"{label}: t = {h['Time']:g}: mean edge |P-P0|/P0 = {m['edge_dP']:.3g}, max "
              f"{m['max_dP']:.3g}, v_rms = {m['v_rms']:.3g}")
    square_plot(res, Path(rundir) / png, P0)


def kh_growth_report(rundir, png="kh_growth.png"):
    import tomllib
    from .exact import kh_linear
    with open(Path(rundir) / "config.toml", "rb") as f:
        ics = tomllib.load(f)["ics"]
    U0 = 0.5 * abs(ics["v_in"] - ics["v_out"])
    sigma_lin = kh_linear.shear_layer_growth_rate(2 * np.pi * ics["mode"], ics["width"], U0,
                                                  ics["rho_in"], ics["P"], 5.0 / 3.0)
    series = {}
    for label, d in _outputs(rundir).items():
        t, e = vertical_kinetic_energy(d)
        series[label] = (t, e, *fit_growth(t, e, e_ref=0.5 * U0 ** 2))
        s = series[label]
        print(f"{label}: sigma = {s[2]:.3f} (fit t = {s[3]:.2f}-{s[4]:.2f}), linear theory "
              f"{sigma_lin:.3f}: {100 * (s[2] / sigma_lin - 1):+.1f} %")
    kh_growth_plot(series, sigma_lin, Path(rundir) / png)


def gresho_report(rundir, png="gresho.png"):
    profiles = {}
    for label, d in _outputs(rundir).items():
        p, h = read_snapshot(snapshots(d)[-1][1])
        val, r, vphi = gresho_l1(p, h)
        print(f"{label}: t = {h['Time']:g}: L1(v_phi) = {val:.4g}")
        profiles[f"{label}: L1 = {val:.3g}"] = (r, vphi)
    gresho_plot(profiles, Path(rundir) / png)
