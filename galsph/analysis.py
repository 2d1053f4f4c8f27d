"""Analysis helpers: yt loading with the file's own units, and comparisons with exact solutions.

The run-directory scripts (`runs/<problem>/analyse.py`) call `riemann_report`, `sedov_report` or
`noh_report`, `evrard_report` or `equilibrium_report`,
which read the last snapshot of every output directory of the run (one per scheme), print the
metric and write a PNG profile plot beside the config.
"""
from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np

from .exact import noh_density, noh_shock_radius, riemann_solution, sedov_profile, shock_radius
from .io.snapshot import read_snapshot


def load(path):
    """yt.load with the unit base written in the snapshot header (identical for default units)."""
    import h5py
    import yt
    with h5py.File(path, "r") as f:
        h = f["Header"].attrs
        base = {"UnitLength_in_cm": float(h["UnitLength_In_CGS"]),
                "UnitMass_in_g": float(h["UnitMass_In_CGS"]),
                "UnitVelocity_in_cm_per_s": float(h["UnitVelocity_In_CGS"])}
    return yt.load(str(path), unit_base=base)


def last_snapshots(rundir):
    """{output directory: path of its last snapshot} for every output*/ directory of a run."""
    out = {}
    for d in sorted(Path(rundir).glob("output*")):
        snaps = sorted(d.glob("snapshot_[0-9][0-9][0-9].hdf5"))
        if snaps:
            out[d.name] = snaps[-1]
    return out


COLOURS = ("tab:blue", "tab:red", "tab:green", "tab:purple")


def _pyplot():
    """matplotlib.pyplot on the file-only Agg backend."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _snapshots_or_exit(rundir):
    runs = last_snapshots(rundir)
    if not runs:
        raise SystemExit(f"{rundir}: no snapshots found; run `galsph run {rundir}` first")
    return runs


def _read_config(rundir):
    with open(Path(rundir) / "config.toml", "rb") as f:
        return tomllib.load(f)


# -- Riemann problems -------------------------------------------------------------------------

def riemann_l1(parts, header, left, right, gamma, x0, window):
    """mean_i |rho_i - rho_exact(x_i)| over gas particles with window[0] <= x <= window[1]."""
    x = parts.pos[:, 0]
    sel = (parts.ptype == 0) & (x >= window[0]) & (x <= window[1])
    ex = riemann_solution(x[sel], header["Time"], left, right, gamma, x0=x0)
    return float(np.mean(np.abs(parts.rho[sel] - ex["rho"])))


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
    _plot_riemann(results, left, right, gamma, x0, window, rundir / png, reference_csv)
    print(f"plot written to {rundir / png}")
    return {k: v[3] for k, v in results.items()}


def _plot_riemann(results, left, right, gamma, x0, window, path, reference_csv):
    plt = _pyplot()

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


# -- Sedov blast -------------------------------------------------------------------------------

def radial_profile(parts, centre, box, nbins=40):
    """Mean density in `nbins` radial bins over half the box (minimum image about `centre`)."""
    d = parts.pos - centre
    for k in range(3):
        if box[k] > 0:
            d[:, k] -= box[k] * np.round(d[:, k] / box[k])
    r = np.sqrt(np.sum(d ** 2, axis=1))
    rmax = 0.5 * min(b for b in box if b > 0)
    edges = np.linspace(0.0, rmax, nbins + 1)
    idx = np.digitize(r, edges) - 1
    ok = (idx >= 0) & (idx < nbins)
    counts = np.bincount(idx[ok], minlength=nbins)
    rho = np.bincount(idx[ok], weights=parts.rho[ok], minlength=nbins) / np.maximum(counts, 1)
    return 0.5 * (edges[1:] + edges[:-1]), rho, r


def sedov_report(rundir, png="profile.png"):
    """Shock radius (peak of the binned density) of each scheme vs xi0 (E t^2/rho)^(1/5)."""
    rundir = Path(rundir)
    cfg = _read_config(rundir)
    ics = cfg["ics"]
    gamma = cfg.get("hydro", {}).get("gamma", 5.0 / 3.0)
    dim = cfg["simulation"].get("dimensions", 3)
    E, rho0 = ics["energy"], ics.get("rho", 1.0)
    runs = _snapshots_or_exit(rundir)
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.8))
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
    ax.set_xlabel("r")
    ax.set_ylabel(r"density $\rho$")
    ax.set_xlim(0, 0.5)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax.set_title(f"Sedov blast, t = {t:.3g}, E = {E:g}, gamma = {gamma:.4g}")
    fig.tight_layout()
    fig.savefig(rundir / png, dpi=120)
    plt.close(fig)
    print(f"plot written to {rundir / png}")
    return out


# -- Noh implosion -----------------------------------------------------------------------------

def noh_metrics(parts, header, rho0=1.0, v0=1.0, gamma=5.0 / 3.0, r_max=0.3):
    """Post-shock density, central density, shock radius and L1 against the Noh solution.

    post: mean rho over r_s/4 < r < 3 r_s/4 (exact rho0 ((gamma+1)/(gamma-1))^d); centre: mean
    rho within r_s/4 (the wall-heating dip); shock: the outermost of 100 radial bins whose mean
    density exceeds the mean of the measured post-shock and the exact pre-shock density; l1: mean |rho - rho_exact| / rho_exact over r < r_max (inside the undisturbed inflow).
    """
    dim = int(header.get("Dimensions", 3))
    t = header["Time"]
    box = np.asarray(header["BoxSizeXYZ"], float)
    d = parts.pos - 0.5 * box
    r = np.sqrt(np.sum(d[:, :dim] ** 2, axis=1))
    rs = noh_shock_radius(t, v0, gamma)
    rho_post = rho0 * ((gamma + 1.0) / (gamma - 1.0)) ** dim
    rho_pre = rho0 * (1.0 + v0 * t / rs) ** (dim - 1)         # just ahead of the shock
    post = (r > 0.25 * rs) & (r < 0.75 * rs)
    centre = r < 0.25 * rs
    edges = np.linspace(0.0, r_max, 101)
    idx = np.digitize(r, edges) - 1
    ok = (idx >= 0) & (idx < 100)
    cnt = np.bincount(idx[ok], minlength=100)
    rho_b = np.bincount(idx[ok], weights=parts.rho[ok], minlength=100) / np.maximum(cnt, 1)
    mids = 0.5 * (edges[1:] + edges[:-1])
    rho_post_sim = float(np.mean(parts.rho[post])) if post.any() else np.nan
    level = 0.5 * (rho_post_sim + rho_pre)
    above = np.nonzero((cnt > 0) & (rho_b > level))[0]
    r_shock = float(mids[above[-1]]) if above.size else np.nan
    inner = r < r_max
    ex = noh_density(r[inner], t, dim, rho0, v0, gamma)
    return {"t": t, "dim": dim, "r_s": rs, "rho_post_exact": rho_post,
            "rho_post": rho_post_sim,
            "rho_centre": float(np.mean(parts.rho[centre])) if centre.any() else np.nan,
            "r_shock": r_shock,
            "l1": float(np.mean(np.abs(parts.rho[inner] - ex) / ex)),
            "r": r, "bins": (mids, rho_b)}


def noh_report(rundir, png="profile.png"):
    """Print the Noh metrics of each output directory's last snapshot and plot rho(r)."""
    rundir = Path(rundir)
    cfg = _read_config(rundir)
    ics = cfg["ics"]
    gamma = cfg.get("hydro", {}).get("gamma", 5.0 / 3.0)
    rho0, v0 = ics.get("rho", 1.0), ics.get("v", 1.0)
    runs = _snapshots_or_exit(rundir)
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.8))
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
    ax.set_xlabel("r")
    ax.set_ylabel(r"density $\rho$")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax.set_title(f"Noh implosion, {dim}D, t = {t:.3g}, gamma = {gamma:.4g}")
    fig.tight_layout()
    fig.savefig(rundir / png, dpi=120)
    plt.close(fig)
    print(f"plot written to {rundir / png}")
    return out


# -- Evrard collapse ---------------------------------------------------------------------------

def evrard_report(rundir, png="profile.png"):
    """Energy conservation and radial rho, A, v_r profiles of each output directory's last
    snapshot (binned in log r), with E(t)/E(0) from energy.csv."""
    rundir = Path(rundir)
    runs = _snapshots_or_exit(rundir)
    plt = _pyplot()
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
    fig.tight_layout()
    fig.savefig(rundir / png, dpi=120)
    plt.close(fig)
    print(f"plot written to {rundir / png}")
    return out


# -- collisionless equilibrium -----------------------------------------------------------------

LAGRANGE_FRACTIONS = (0.1, 0.25, 0.5, 0.75, 0.9)


def lagrangian_radii(parts, fractions=LAGRANGE_FRACTIONS):
    """Radii about the centre of mass enclosing the given mass fractions."""
    c = np.sum(parts.mass[:, None] * parts.pos, axis=0) / parts.mass.sum()
    r = np.sqrt(np.sum((parts.pos - c) ** 2, axis=1))
    order = np.argsort(r)
    cum = np.cumsum(parts.mass[order]) / parts.mass.sum()
    return np.array([r[order][np.searchsorted(cum, f)] for f in fractions])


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
    plt = _pyplot()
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
    fig.tight_layout()
    fig.savefig(rundir / png, dpi=120)
    plt.close(fig)
    print(f"plot written to {rundir / png}")
    return {"max_radius_change": float(np.max(np.abs(rel))), "max_dE": dE}
