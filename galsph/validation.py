"""Metrics and plots of the P-SPH validation problems (psph.md §5; issue 6): the square test,
Galilean invariance, the Kelvin-Helmholtz growth rate and the Gresho vortex.

Each `*_metrics` function is pure (particles or arrays in, numbers out); each `*_plot` writes one
PNG from already-computed data.  `galsph.validate` runs the problems and calls them; the
run-directory scripts (`runs/<name>/analyse.py`) call the `*_report` functions.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from numba import njit
from scipy.spatial import cKDTree

from .analysis import COLOURS, _pyplot
from .io.snapshot import read_snapshot
from .kernels import KERNELS, w_and_dw
from .kernels import sigma as kernel_sigma

SCHEME_LABEL = {"pressure-entropy": "P-SPH", "density-entropy": "density SPH"}


def _finish(plt, fig, path, dpi):
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


def snapshots(outdir):
    """[(time, path)] of the numbered snapshots of one output directory, in time order."""
    out = []
    for path in sorted(Path(outdir).glob("snapshot_[0-9][0-9][0-9].hdf5")):
        import h5py
        with h5py.File(path, "r") as f:
            out.append((float(f["Header"].attrs["Time"]), path))
    return out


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


def low_entropy_phase(parts):
    """The particles of the denser (lower-entropy) phase of a two-phase set-up in pressure
    equilibrium: entropy below the geometric mean of the extremes."""
    return parts.A < np.sqrt(parts.A.min() * parts.A.max())


def corner_fill(parts, box, half=0.25, corner=0.05):
    """The square's shape: the square's gas (entropy below the geometric mean of the two
    phases') in the four corner squares of side `corner` inside the initial square (centre of
    the box, half-side `half` box units) per unit area, over its mean over the square -- about
    1 for a square (exactly: the value of the ICs), 0 for the disc surface tension makes."""
    box = np.asarray(box, dtype=np.float64)
    d = np.abs(np.mod(parts.pos[:, :2], box[:2]) / box[:2] - 0.5)
    inner = low_entropy_phase(parts)
    in_corner = np.all((d > half - corner) & (d < half), axis=1)
    per_area = np.count_nonzero(inner) / (2 * half) ** 2
    return float(np.count_nonzero(inner & in_corner) / (per_area * 4 * corner ** 2))


def square_metrics(parts, header, P0):
    """Pressure deviation |P - P0|/P0: mean over the interface particles and max over all;
    rms velocity (P is P_bar for P-SPH, A rho^gamma for density SPH); corner_fill."""
    box = np.asarray(header["BoxSizeXYZ"])
    dP = np.abs(parts.P_bar / P0 - 1.0)
    edge = interface_particles(parts, box)
    return {"edge_dP": float(dP[edge].mean()), "max_dP": float(dP.max()),
            "v_rms": float(np.sqrt(np.mean(np.sum(parts.vel ** 2, axis=1)))),
            "corner_fill": corner_fill(parts, box)}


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
    _finish(plt, fig, path, 90)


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


def galilean_plot(curves, path):
    """curves: {label: [[t, dv, dx], ...]} -> semilog difference against time."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for i, (label, pts) in enumerate(curves.items()):
        ok = pts[:, 1] > 0
        ax.semilogy(pts[ok, 0], pts[ok, 1], "o-", ms=3, color=COLOURS[i % len(COLOURS)],
                    label=label)
    ax.axhline(1e-6, color="k", ls=":", lw=0.8)
    ax.set_xlabel("t")
    ax.set_ylabel("max |dv| / c against the unboosted run")
    ax.legend(fontsize=8)
    _finish(plt, fig, path, 100)


# -- Kelvin-Helmholtz growth ---------------------------------------------------------------------
def mode_amplitude(parts, header, mode):
    """Amplitude of the seeded mode of v_y at the layers (McNally et al. 2012, eq. 7-10 with
    mass weights): A = 2 |sum m w v_y exp(-i k x)| / sum m w, w = exp(-k |y - y_layer|) (the
    decay of the linear eigenfunction away from the nearest layer), k = 2 pi mode / L_x; in the
    frame of the centre of mass (the layers of a boosted run are followed back)."""
    box = np.asarray(header["BoxSizeXYZ"], dtype=np.float64)
    v_cm = np.sum(parts.mass[:, None] * parts.vel, axis=0) / np.sum(parts.mass)
    t = float(header["Time"])
    x = np.mod(parts.pos[:, 0] - v_cm[0] * t, box[0])
    y = np.mod(parts.pos[:, 1] - v_cm[1] * t, box[1]) / box[1]
    k = 2 * np.pi * mode / box[0]
    w = parts.mass * np.exp(-k * box[1] * np.minimum(np.abs(y - 0.25), np.abs(y - 0.75)))
    z = np.sum(w * (parts.vel[:, 1] - v_cm[1]) * np.exp(-1j * k * x))
    return 2.0 * abs(z) / np.sum(w)


def vertical_energies(outdir, mode):
    """t, E_y = sum 1/2 m (v_y - v_cm,y)^2 and the seeded mode's share 1/2 M A^2 of every
    snapshot."""
    t, e, e_mode = [], [], []
    for time, path in snapshots(outdir):
        p, h = read_snapshot(path)
        vy = p.vel[:, 1] - np.sum(p.mass * p.vel[:, 1]) / np.sum(p.mass)
        t.append(time)
        e.append(0.5 * float(np.sum(p.mass * vy ** 2)))
        e_mode.append(0.5 * float(np.sum(p.mass)) * mode_amplitude(p, h, mode) ** 2)
    return np.array(t), np.array(e), np.array(e_mode)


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


def fit_amplitude_growth(t, amp, U0):
    """(sigma, t0, t1): fit_growth on A^2 from when the seeded-mode amplitude A first exceeds
    twice its minimum (McNally's seed is not the eigenmode: the first phase is its
    rearrangement) until it reaches U0 / 10 (beyond, the growth slows: non-linear)."""
    return fit_growth(np.asarray(t), np.asarray(amp) ** 2, lo=4.0, hi=0.01, e_ref=U0 ** 2)


def kh_growth_series(outdir, mode, U0):
    """(t, E_y, E_mode, sigma, t0, t1): the seeded mode's growth rate fitted while its
    amplitude is below U0/10 (E_mode < 1e-2 of 1/2 M U0^2 with unit total mass)."""
    t, e, em = vertical_energies(outdir, mode)
    return (t, e, em, *fit_growth(t, em, e_ref=0.5 * U0 ** 2))


def kh_growth_plot(series, sigma_theory, path):
    """series: {label: (t, E_y, E_mode, sigma, t0, t1)} -> semilog E_y(t) (thin) and the seeded
    mode's vertical kinetic energy (thick) with its fit, beside linear theory."""
    plt = _pyplot()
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
    _finish(plt, fig, path, 100)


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


def gresho_plot(profiles, path, ncols=3):
    """profiles: {label: (r, v_phi)} -> v_phi(r) beside the exact profile, `ncols` per row
    (the validation set: one row per kernel, one column per resolution)."""
    from galsph.ics.flows import gresho_solution
    plt = _pyplot()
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
    _finish(plt, fig, path, 90)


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


def problem_config(rundir):
    """The [ics] of a run directory's config.toml, validated with its problem's schema (defaults
    filled in), and its gamma."""
    import tomllib
    from galsph.config import parse_section
    from galsph.ics import PROBLEMS
    with open(Path(rundir) / "config.toml", "rb") as f:
        cfg = tomllib.load(f)
    ics = parse_section(cfg["ics"], PROBLEMS[cfg["ics"]["problem"]][0], "config.toml", "ics")
    return ics, cfg.get("hydro", {}).get("gamma", 5.0 / 3.0)


def kh_theory(rundir):
    """(ics, U0, sigma): a Kelvin-Helmholtz run directory's set-up and the linear growth rate of
    its seeded mode -- ramp: the two-layer shooting solver; mcnally: the grid eigen-solver on
    the smooth rho(y), v_x(y) of the ICs; sharp: the compressible vortex sheet (Miles 1958)."""
    from galsph.ics.flows import kh_profiles
    from .exact import kh_linear
    ics, gamma = problem_config(rundir)
    U0 = 0.5 * abs(ics["v_in"] - ics["v_out"])
    k = 2 * np.pi * ics["mode"]
    if ics["profile"] == "ramp":
        sigma = kh_linear.shear_layer_growth_rate(k, ics["width"], U0, ics["rho_in"], ics["P"],
                                                  gamma)
    elif ics["profile"] == "mcnally":
        sigma = kh_linear.profile_growth_rate(k, lambda y: kh_profiles(y, ics)[0],
                                              lambda y: kh_profiles(y, ics)[1], ics["P"],
                                              gamma)[0]
    else:
        c_in, c_out = (np.sqrt(gamma * ics["P"] / ics[r]) for r in ("rho_in", "rho_out"))
        sigma = kh_linear.vortex_sheet_omega(k, ics["rho_in"], ics["v_in"], c_in,
                                             ics["rho_out"], ics["v_out"], c_out).imag
    return ics, U0, sigma


def kh_growth_report(rundir, png="kh_growth.png"):
    ics, U0, sigma_lin = kh_theory(rundir)
    series = {}
    for label, d in _outputs(rundir).items():
        series[label] = kh_growth_series(d, ics["mode"], U0)
        s = series[label]
        print(f"{label}: sigma = {s[3]:.3f} (fit t = {s[4]:.2f}-{s[5]:.2f}), linear theory "
              f"{sigma_lin:.3f}: {100 * (s[3] / sigma_lin - 1):+.1f} %")
    kh_growth_plot(series, sigma_lin, Path(rundir) / png)


def gresho_report(rundir, png="gresho.png"):
    profiles = {}
    for label, d in _outputs(rundir).items():
        p, h = read_snapshot(snapshots(d)[-1][1])
        val, r, vphi = gresho_l1(p, h)
        print(f"{label}: t = {h['Time']:g}: L1(v_phi) = {val:.4g}")
        profiles[f"{label}: L1 = {val:.3g}"] = (r, vphi)
    gresho_plot(profiles, Path(rundir) / png)


# -- Keplerian disk -------------------------------------------------------------------------------
def _potential_of(outdir):
    """The external potential of a run, rebuilt from its used_parameters.toml."""
    import tomllib
    from galsph.physics.potentials import from_config
    from . import units
    with open(Path(outdir) / "used_parameters.toml", "rb") as f:
        cfg = tomllib.load(f)
    box = np.zeros(3)
    box[:cfg["simulation"]["dimensions"]] = cfg["simulation"]["box_size"]
    return from_config(cfg["potential"], {"dim": cfg["simulation"]["dimensions"], "box": box,
                                          "G_physical": units.G_CODE})


def disk_metrics(parts, pot, r_ring=(0.6, 1.9)):
    """Fraction of the mass in r_ring on near-circular orbits (|v_r| < 0.1 V_c and
    |v_phi/V_c - 1| < 0.1) and j(r)/j_K(r) - 1 in radial bins (j = x v_y - y v_x)."""
    d = parts.pos[:, :2] - pot.centre[:2]
    r = np.hypot(d[:, 0], d[:, 1])
    vr = (d[:, 0] * parts.vel[:, 0] + d[:, 1] * parts.vel[:, 1]) / r
    j = d[:, 0] * parts.vel[:, 1] - d[:, 1] * parts.vel[:, 0]
    vc = pot.circular_velocity(r)
    ring = (r > r_ring[0]) & (r < r_ring[1])
    circ = ring & (np.abs(vr) < 0.1 * vc) & (np.abs(j / (r * vc) - 1) < 0.1)
    bins = np.linspace(0.3, 2.5, 23)                     # width 0.1
    k = np.digitize(r, bins) - 1
    ok = (k >= 0) & (k < len(bins) - 1)
    m_b = np.bincount(k[ok], weights=parts.mass[ok], minlength=len(bins) - 1)
    j_b = np.bincount(k[ok], weights=(parts.mass * j)[ok], minlength=len(bins) - 1)
    rc = 0.5 * (bins[1:] + bins[:-1])
    area = np.pi * (bins[1:] ** 2 - bins[:-1] ** 2)
    with np.errstate(invalid="ignore", divide="ignore"):
        j_rel = j_b / m_b / (rc * pot.circular_velocity(rc)) - 1
    return {"circular_fraction": float(parts.mass[circ].sum() / parts.mass[ring].sum()),
            "r": rc, "sigma": m_b / area, "j_rel": j_rel}


def disk_series(outdir, r_ring=(0.6, 1.9), t_map=None):
    """t, the circular fraction of every snapshot, and the profiles (disk_metrics) and particles
    of the snapshot nearest t_map (default: the last)."""
    pot = _potential_of(outdir)
    t, f, at = [], [], None
    for time, path in snapshots(outdir):
        p, _ = read_snapshot(path)
        m = disk_metrics(p, pot, r_ring)
        t.append(time)
        f.append(m["circular_fraction"])
        if t_map is None or at is None or abs(time - t_map) < abs(at[0] - t_map):
            at = (time, m, p)
    return np.array(t), np.array(f), at[1], at[2], pot, at[0]


def orbits_survived(t, frac, period=2 * np.pi, threshold=0.8):
    """Orbits (of period `period`) to the last snapshot before the circular fraction first drops
    below threshold, and whether it never does."""
    bad = np.flatnonzero(frac < threshold)
    if bad.size == 0:
        return float(t[-1] / period), True
    return float(t[max(bad[0] - 1, 0)] / period), False


def disk_plot(results, path):
    """results: {label: disk_series(...)} -> particle maps and j(r)/j_K - 1 at the map time,
    and the circular fraction against orbits."""
    plt = _pyplot()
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
    _finish(plt, fig, path, 90)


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


# -- Kelvin-Helmholtz roll-up (McNally et al. 2012; sharp contacts) ---------------------------------
def mode_series(outdir, mode):
    """t and the seeded mode's amplitude A(t) (mode_amplitude) of every snapshot."""
    t, amp = [], []
    for time, path in snapshots(outdir):
        p, h = read_snapshot(path)
        t.append(time)
        amp.append(mode_amplitude(p, h, mode))
    return np.array(t), np.array(amp)


def overturn(parts, box, cells=16):
    """Roll-up of the two shear layers: the band's gas (entropy below the geometric mean of the
    two phases') as a fraction f on a cells x cells grid; along each column, upwards from its
    lowest f, the phase changes with hysteresis (into the band at f > 0.7, out of it at f < 0.3,
    so an interface inside one cell does not flicker), minus the 2 of two single-valued
    interfaces, halved and averaged over the columns -- the fraction of columns where an
    interface is overturned (0 for flat or wavy interfaces; cells of several particle spacings
    ignore particle-scale mixing)."""
    box = np.asarray(box, dtype=np.float64)
    band = low_entropy_phase(parts)
    ij = [np.minimum((np.mod(parts.pos[:, d], box[d]) / box[d] * cells).astype(np.int64),
                     cells - 1) for d in range(2)]
    k = ij[0] * cells + ij[1]
    n = np.bincount(k, minlength=cells * cells)
    nb = np.bincount(k, weights=band, minlength=cells * cells)
    f = (nb / np.maximum(n, 1)).reshape(cells, cells)
    changes = 0
    for col in f:
        inside = False
        for v in np.roll(col, -int(np.argmin(col))):
            if inside != (v > 0.7 if not inside else v >= 0.3):
                inside = not inside
                changes += 1
    return float(changes / cells / 2 - 1)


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
    plt = _pyplot()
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
    _finish(plt, fig, path, 90)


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


# -- blob -------------------------------------------------------------------------------------------
def cloud_mass(parts, gamma, rho_cloud, u_ambient):
    """Mass with rho > 0.64 rho_cloud and u < 0.9 u_ambient (Agertz et al. 2007), with
    u = A rho_bar^(gamma-1)/(gamma-1)."""
    u = parts.A * parts.rho_bar ** (gamma - 1.0) / (gamma - 1.0)
    sel = (parts.ptype == 0) & (parts.rho > 0.64 * rho_cloud) & (u < 0.9 * u_ambient)
    return float(parts.mass[sel].sum())


def blob_tau_kh(ics):
    """Agertz et al. 2007's Kelvin-Helmholtz time of the cloud, tau_KH = 1.6 tau_cr with the
    crushing time tau_cr = 2 R sqrt(chi) / v_wind."""
    return 1.6 * 2.0 * ics["radius"] * np.sqrt(ics["chi"]) / ics["v_wind"]


def blob_series(outdir, ics, gamma):
    """t / tau_KH (blob_tau_kh) and the cloud mass (cloud_mass) of every snapshot over that of
    the first one."""
    from galsph.ics.clouds import blob_state
    _, u_a, _ = blob_state(ics, gamma)
    tau = blob_tau_kh(ics)
    t, m = [], []
    for time, path in snapshots(outdir):
        p, _ = read_snapshot(path)
        t.append(time / tau)
        m.append(cloud_mass(p, gamma, ics["chi"] * ics["rho"], u_a))
    return np.array(t), np.array(m) / m[0]


def blob_marks(t):
    """The times t/tau_KH = 1, 2, 4 that a run reaching t[-1] has (else its end)."""
    return [x for x in (1.0, 2.0, 4.0) if x <= t[-1] + 1e-9] or [float(t[-1])]


def blob_plot(results, path, marks):
    """results: {label: (t/tau_KH, fraction, outdir)} -> density slices at the snapshots nearest
    t/tau_KH = marks (rows: variants) and the surviving fraction against t/tau_KH."""
    plt = _pyplot()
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
    _finish(plt, fig, path, 90)


def blob_report(rundir, png="blob.png"):
    ics, gamma = problem_config(rundir)
    results = {}
    for label, d in _outputs(rundir).items():
        t, f = blob_series(d, ics, gamma)
        results[label] = (t, f, d)
        print(f"{label}: surviving cloud fraction " + ", ".join(f"{x:.2f} (t = {y:.2f} tau_KH)"
                                                               for y, x in zip(t, f)))
    blob_plot(results, Path(rundir) / png, blob_marks(next(iter(results.values()))[0]))


# -- driven turbulence ------------------------------------------------------------------------------
@njit(cache=True)
def sph_grid(pos, vol, val, h, L, n, kernel, sigma):
    """f(x_g) = sum_j V_j f_j W(x_g - x_j, H_j) / sum_j V_j W(x_g - x_j, H_j) (Shepard-normalised
    SPH interpolation) at the points (g + 1/2) L/n of the periodic n^3 mesh; V_j = m_j/rho_j.
    Serial: no write races, a fixed summation order."""
    num = np.zeros((n, n, n, val.shape[1]))
    den = np.zeros((n, n, n))
    dx = L / n
    for j in range(pos.shape[0]):
        H = h[j]
        norm = vol[j] * sigma / H ** 3
        lx = int(math.floor((pos[j, 0] - H) / dx - 0.5))
        ly = int(math.floor((pos[j, 1] - H) / dx - 0.5))
        lz = int(math.floor((pos[j, 2] - H) / dx - 0.5))
        m = int(math.ceil(2.0 * H / dx)) + 2
        for a in range(m):
            ddx = (lx + a + 0.5) * dx - pos[j, 0]
            for b in range(m):
                ddy = (ly + b + 0.5) * dx - pos[j, 1]
                for c in range(m):
                    ddz = (lz + c + 0.5) * dx - pos[j, 2]
                    q = math.sqrt(ddx * ddx + ddy * ddy + ddz * ddz) / H
                    if q >= 1.0:
                        continue
                    w = norm * w_and_dw(q, kernel, 3)[0]
                    ia, ib, ic = (lx + a) % n, (ly + b) % n, (lz + c) % n
                    den[ia, ib, ic] += w
                    for k in range(val.shape[1]):
                        num[ia, ib, ic, k] += w * val[j, k]
    for ia in range(n):
        for ib in range(n):
            for ic in range(n):
                d = den[ia, ib, ic]
                for k in range(val.shape[1]):
                    num[ia, ib, ic, k] = num[ia, ib, ic, k] / d if d > 0.0 else 0.0
    return num


def velocity_power_spectrum(parts, L, n_grid):
    """E(k) of the SPH-interpolated velocity field (sph_grid, cubic spline with each particle's
    H) on the n_grid^3 periodic mesh of the cube of side L: E(k) dk = 1/2 sum over the shell of
    |v_k|^2, k in units of 2 pi / L (integers), normalised so that sum_k E(k) = 1/2 <v^2>.  (A
    CIC mesh finer than the particles samples noise: its E(k) rises as k^2 at high k.)"""
    pos = np.ascontiguousarray(np.mod(parts.pos, L))
    v = sph_grid(pos, parts.mass / parts.rho, np.ascontiguousarray(parts.vel), parts.h, L,
                 n_grid, KERNELS["cubic"], kernel_sigma(KERNELS["cubic"], 3))
    v_hat = [np.fft.rfftn(v[..., d]) / v[..., d].size for d in range(3)]
    k1 = np.fft.fftfreq(n_grid, 1.0 / n_grid)
    kz = np.fft.rfftfreq(n_grid, 1.0 / n_grid)
    kk = np.sqrt(k1[:, None, None] ** 2 + k1[None, :, None] ** 2 + kz[None, None, :] ** 2)
    weight = np.full(kk.shape, 2.0)              # rfft: the k_z > 0 half counts twice
    weight[..., 0] = 1.0
    if n_grid % 2 == 0:
        weight[..., -1] = 1.0
    power = 0.5 * sum(np.abs(vh) ** 2 for vh in v_hat) * weight
    shell = np.rint(kk).astype(np.int64)
    E = np.bincount(shell.ravel(), weights=power.ravel())
    k = np.arange(len(E))
    keep = (k >= 1) & (k <= n_grid // 2)
    return k[keep].astype(float), E[keep]


def spectrum_slope(k, E, k_lo, k_hi):
    sel = (k >= k_lo) & (k <= k_hi) & (E > 0)
    return float(np.polyfit(np.log(k[sel]), np.log(E[sel]), 1)[0])


def turbulence_series(outdir, t_steady):
    """(t, rms Mach of each snapshot, k, mean E(k) over the snapshots with t >= t_steady, their
    median H).  c is the sound speed of the run, from P_bar and rho_bar; E(k) from the
    cubic-spline interpolation of v (velocity_power_spectrum) on a mesh of about 1.6 points per
    mean particle spacing (H ~ 3.5 mesh cells at N_ngb = 48), sized at the first steady one."""
    spectra, mach, times, hs = [], [], [], []
    n_grid = None
    for t, path in snapshots(outdir):
        p, h = read_snapshot(path)
        L = float(np.asarray(h["BoxSizeXYZ"]).max())
        gamma = float(h.get("Gamma", 5.0 / 3.0))
        c = np.sqrt(gamma * np.median(p.P_bar / p.rho_bar))
        times.append(t)
        mach.append(float(np.sqrt(np.mean(np.sum(p.vel ** 2, axis=1))) / c))
        if t >= t_steady:
            n_grid = n_grid or 2 * int(math.ceil(0.8 * p.n ** (1.0 / 3.0)))
            k, E = velocity_power_spectrum(p, L, n_grid)
            spectra.append(E)
            hs.append(float(np.median(p.h)) / L)
    if not spectra:
        raise ValueError(f"{outdir}: no snapshot at t >= {t_steady:g}")
    return np.array(times), np.array(mach), k, np.mean(spectra, axis=0), float(np.median(hs))


def turbulence_plot(results, k_fit, path):
    """results: {label: (t, mach, k, E, H/L)} -> compensated spectra k^(5/3) E(k) (Kolmogorov:
    flat), the fit range and the kernel scale k = L/(2H), and Mach(t)."""
    plt = _pyplot()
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
    _finish(plt, fig, path, 90)


def turbulence_report(rundir, png="turbulence.png", t_steady=6.0, k_fit=(4.0, 8.0)):
    results = {}
    for label, d in _outputs(rundir).items():
        t_s = min(t_steady, snapshots(d)[-1][0])
        results[label] = turbulence_series(d, t_s)
        t, mach, k, E, _ = results[label]
        print(f"{label}: rms Mach {np.mean(mach[t >= t_s]):.3f} (t >= {t_s:g}), slope "
              f"{spectrum_slope(k, E, *k_fit):.2f} over k = {k_fit[0]:g}-{k_fit[1]:g}")
    turbulence_plot(results, k_fit, Path(rundir) / png)
