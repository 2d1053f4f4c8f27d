"""Measurements of the validation problems against their analytic or reference results (psph.md
§5): functions of particles or arrays, of the snapshots of one output directory, or of a run
directory's config (its set-up and linear theory), that return numbers.  The figures are in
`plots`; `problems` (the suite's table) and `reports` (runs/<name>/analyse.py) use both.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from ..analysis import snapshots, velocity_power_spectrum
from ..exact import noh_density, noh_shock_radius, riemann_solution
from ..io.snapshot import read_snapshot


# -- set-ups and linear theory ---------------------------------------------------------------------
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
    from ..exact import kh_linear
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


# -- Riemann problems and Noh ----------------------------------------------------------------------
def riemann_l1(parts, header, left, right, gamma, x0, window):
    """mean_i |rho_i - rho_exact(x_i)| over gas particles with window[0] <= x <= window[1]."""
    x = parts.pos[:, 0]
    sel = (parts.ptype == 0) & (x >= window[0]) & (x <= window[1])
    ex = riemann_solution(x[sel], header["Time"], left, right, gamma, x0=x0)
    return float(np.mean(np.abs(parts.rho[sel] - ex["rho"])))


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


# -- square test -----------------------------------------------------------------------------------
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


# -- Galilean invariance ---------------------------------------------------------------------------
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


# -- Kelvin-Helmholtz growth -----------------------------------------------------------------------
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


# -- Kelvin-Helmholtz roll-up (McNally et al. 2012; sharp contacts) --------------------------------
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


# -- Gresho vortex ---------------------------------------------------------------------------------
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


# -- Keplerian disk --------------------------------------------------------------------------------
def _potential_of(outdir):
    """The external potential of a run, rebuilt from its used_parameters.toml."""
    import tomllib
    from galsph.physics.potentials import ExternalPotential
    from .. import units
    with open(Path(outdir) / "used_parameters.toml", "rb") as f:
        cfg = tomllib.load(f)
    box = np.zeros(3)
    box[:cfg["simulation"]["dimensions"]] = cfg["simulation"]["box_size"]
    return ExternalPotential.from_config(cfg["potential"], {
        "dim": cfg["simulation"]["dimensions"], "box": box, "G_physical": units.G_CODE})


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


# -- blob ------------------------------------------------------------------------------------------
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


# -- driven turbulence -----------------------------------------------------------------------------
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
