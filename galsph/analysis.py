"""Analysis helpers for users, independent of any particular problem: yt loading with the file's
own units, the snapshots of a run's output directories, radial and Lagrangian-radius profiles,
the velocity power spectrum of a periodic cube, and for cosmological boxes the matter power
spectra, friends-of-friends halos (yt_astro_analysis) with their mass function, temperature-
density phase diagrams and projections (yt).

The problems' measurements, plots and run-directory reports (`runs/<name>/analyse.py`) are in
`galsph.validation`.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from numba import njit

from .kernels import KERNELS, w_and_dw
from .units import UNIT_MASS_CGS
from .kernels import sigma as kernel_sigma


def load(path, mean_molecular_weight=None):
    """yt.load with the unit base written in the snapshot header (identical for default units)
    and, for gas without `ElectronAbundance` (no cooling), a mean molecular weight for yt's
    ("gas", "temperature"): `mean_molecular_weight`, else the run's [hydro]
    mean_molecular_weight from the snapshot's parameters (yt's own default is fully ionised
    primordial gas, mu = 0.59)."""
    import h5py
    import yt
    with h5py.File(path, "r") as f:
        h = f["Header"].attrs
        base = {"UnitLength_in_cm": float(h["UnitLength_In_CGS"]),
                "UnitMass_in_g": float(h["UnitMass_In_CGS"]),
                "UnitVelocity_in_cm_per_s": float(h["UnitVelocity_In_CGS"])}
        mu = mean_molecular_weight
        if mu is None and "Parameters" in f:
            mu = f["Parameters"].attrs.get("hydro:mean_molecular_weight")
        if "PartType0/ElectronAbundance" in f:
            mu = None
    ds = yt.load(str(path), unit_base=base)
    if mu is not None:
        ds.mu = float(mu)   # read when the temperature is derived (yt's HDF5 Gadget/GIZMO
    return ds               # datasets take no mean_molecular_weight argument)


def snapshots(outdir):
    """[(time, path)] of the numbered snapshots of one output directory, in time order."""
    out = []
    for path in sorted(Path(outdir).glob("snapshot_[0-9][0-9][0-9].hdf5")):
        import h5py
        with h5py.File(path, "r") as f:
            out.append((float(f["Header"].attrs["Time"]), path))
    return out


def last_snapshots(rundir):
    """{output directory: path of its last snapshot} for every output*/ directory of a run."""
    out = {}
    for d in sorted(Path(rundir).glob("output*")):
        snaps = sorted(d.glob("snapshot_[0-9][0-9][0-9].hdf5"))
        if snaps:
            out[d.name] = snaps[-1]
    return out


# -- profiles --------------------------------------------------------------------------------------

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


LAGRANGE_FRACTIONS = (0.1, 0.25, 0.5, 0.75, 0.9)


def lagrangian_radii(parts, fractions=LAGRANGE_FRACTIONS):
    """Radii about the centre of mass enclosing the given mass fractions."""
    c = np.sum(parts.mass[:, None] * parts.pos, axis=0) / parts.mass.sum()
    r = np.sqrt(np.sum((parts.pos - c) ** 2, axis=1))
    order = np.argsort(r)
    cum = np.cumsum(parts.mass[order]) / parts.mass.sum()
    return np.array([r[order][np.searchsorted(cum, f)] for f in fractions])


# -- velocity power spectrum -----------------------------------------------------------------------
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


def _shells(n):
    """Integer |k| shell of each rfftn mode [n, n, n//2+1] and its weight (the k_z > 0 half
    stands for its conjugate too)."""
    k1 = np.fft.fftfreq(n, 1.0 / n)
    kz = np.fft.rfftfreq(n, 1.0 / n)
    kk = np.sqrt(k1[:, None, None] ** 2 + k1[None, :, None] ** 2 + kz[None, None, :] ** 2)
    weight = np.full(kk.shape, 2.0)
    weight[..., 0] = 1.0
    if n % 2 == 0:
        weight[..., -1] = 1.0
    return np.rint(kk).astype(np.int64), weight, kk


def density_modes(pos, mass, L, n_mesh):
    """δ_k of the CIC density contrast on the n_mesh^3 periodic mesh (δ(x) = Σ δ_k e^{ikx}),
    divided by the CIC window Π_d sinc^2(k_d Δ/2)."""
    from .pm import cic_deposit
    rho = cic_deposit(np.ascontiguousarray(np.mod(pos, L)), np.ascontiguousarray(mass),
                      n_mesh, L)
    delta_k = np.fft.rfftn(rho / rho.mean() - 1.0) / float(n_mesh) ** 3
    k1 = np.pi * np.fft.fftfreq(n_mesh)                  # k_d Δ / 2
    kz = np.pi * np.fft.rfftfreq(n_mesh)
    w = (np.sinc(k1 / np.pi)[:, None, None] * np.sinc(k1 / np.pi)[None, :, None]
         * np.sinc(kz / np.pi)[None, None, :]) ** 2
    return delta_k / w


def power_spectrum(pos, mass, L, n_mesh, shot_noise=True, pos2=None, mass2=None):
    """(k, P(k), modes) of a periodic box of side L in shells of width 2π/L up to the mesh's
    Nyquist k: P = V <|δ_k|^2> from CIC with the window divided out, less the shot noise
    V Σm^2/(Σm)^2 (a Poisson sample's; a lattice has none: shot_noise=False); with pos2, mass2
    the cross spectrum V <Re δ_k δ2_k*> (no shot noise).  k in 1/length, P in length^3."""
    d1 = density_modes(pos, mass, L, n_mesh)
    if pos2 is None:
        prod = np.abs(d1) ** 2
    else:
        prod = (d1 * np.conj(density_modes(pos2, mass2, L, n_mesh))).real
    shell, weight, kk = _shells(n_mesh)
    weight = weight.copy()
    weight[0, 0, 0] = 0.0
    nb = n_mesh // 2 + 1
    flat = shell.ravel()
    keep = flat < nb
    modes = np.bincount(flat[keep], weights=weight.ravel()[keep], minlength=nb)
    P = np.bincount(flat[keep], weights=(weight * prod).ravel()[keep], minlength=nb)
    kmean = np.bincount(flat[keep], weights=(weight * kk).ravel()[keep], minlength=nb)
    sel = modes > 0
    V = L ** 3
    P = V * P[sel] / modes[sel]
    if shot_noise and pos2 is None:
        m = np.asarray(mass, dtype=float)
        P = P - V * np.sum(m * m) / np.sum(m) ** 2
    return 2.0 * np.pi / L * kmean[sel] / modes[sel], P, modes[sel]


# -- halos -----------------------------------------------------------------------------------------

def halos(snapshot, catalogue=None, link=0.2, ptype="PartType1", min_particles=32):
    """Friends-of-friends groups of `ptype` with linking length `link` times the mean spacing
    (Davis et al. 1985), found by yt_astro_analysis's FoF (FOFHaloFinder, its C tree; its
    HaloCatalog path fails with unyt 3 in virial_mass, so the groups are read here).  Returns
    {"mass" (Msun/h), "n" (members), "position" (comoving kpc/h, centre of mass)} of the
    groups with >= min_particles members, most massive first, and writes them to `catalogue`
    (HDF5: datasets Mass, NumPart, Position; attributes Redshift, LinkingLength, BoxSize,
    MinParticles) if given."""
    import yt
    from yt.extensions.astro_analysis.halo_analysis.halo_finding.halo_objects import \
        FOFHaloFinder
    level = yt.funcs.mylog.level
    yt.set_log_level(40)
    try:
        ds = load(snapshot)
        found = FOFHaloFinder(ds, link=link, ptype=ptype, dm_only=False)
        n = np.array([g.get_size() for g in found], dtype=np.int64)
        mass = np.array([float(g.total_mass().to("Msun/h")) for g in found])
        pos = np.array([g.center_of_mass().to("kpccm/h").value for g in found]).reshape(-1, 3)
        z, box = float(ds.current_redshift), float(ds.domain_width[0].to("kpccm/h"))
    finally:
        yt.set_log_level(level)
    keep = np.flatnonzero(n >= min_particles)
    keep = keep[np.argsort(-mass[keep], kind="stable")]
    out = {"mass": mass[keep], "n": n[keep], "position": np.mod(pos[keep], box)}
    if catalogue is not None:
        import h5py
        from .io.atomic import atomic_h5
        with atomic_h5(catalogue) as f:
            f.attrs.update({"Redshift": z, "LinkingLength": link, "BoxSize": box,
                            "MinParticles": min_particles, "ParticleType": ptype})
            f["Mass"] = out["mass"]
            f["Mass"].attrs["units"] = "Msun/h"
            f["NumPart"] = out["n"]
            f["Position"] = out["position"]
            f["Position"].attrs["units"] = "comoving kpc/h"
    return out


def spherical_overdensity(snapshot, centres, masses, contrast=200.0):
    """R_Δ (comoving kpc/h), M_Δ and the gas mass inside it (Msun/h) about each halo of
    `centres` (comoving kpc/h) and `masses` (Msun/h, e.g. FoF), Δ = `contrast` times the
    critical density at the snapshot's z: the radius where the mean enclosed density of all
    particles falls to Δ ρ_crit(z).  Each centre is first moved to the densest dark matter by a
    shrinking sphere (Power et al. 2003: 0.85 of the radius per pass down to 20 particles) from
    R = (3 M / 4π Δ ρ_crit)^(1/3).  In comoving units ρ_crit(z) a^3 = ρ̄_m (Ω_m + Ω_k a +
    Ω_Λ a^3) / Ω_m, so only the box's mean density enters.  Returns a dict of arrays "centre",
    "R", "M", "M_gas" (NaN where no radius inside L/4 reaches Δ)."""
    from scipy.spatial import cKDTree
    from .ewald import minimum_image
    from .io.snapshot import read_snapshot
    parts, hd = read_snapshot(snapshot)
    a, L = float(hd["Time"]), float(hd["BoxSize"])
    om, ol = float(hd["Omega0"]), float(hd["OmegaLambda"])
    to_msun_h = float(hd["UnitMass_In_CGS"]) / (UNIT_MASS_CGS / 1e10)
    pos, mass, gas = np.mod(parts.pos, L), parts.mass, parts.ptype == 0
    rho_m = mass.sum() / L ** 3
    threshold = contrast * rho_m * (om + (1.0 - om - ol) * a + ol * a ** 3) / om
    tree = cKDTree(pos, boxsize=L)
    dm_tree = cKDTree(pos[~gas], boxsize=L)
    dm_pos, dm_mass = pos[~gas], mass[~gas]
    out = {k: np.full(len(centres), np.nan) for k in ("R", "M", "M_gas")}
    out["centre"] = np.array(centres, dtype=float).reshape(-1, 3).copy()
    r_start = np.cbrt(3.0 * np.asarray(masses, dtype=float) / to_msun_h
                      / (4.0 * np.pi * threshold)) * np.ones(len(out["centre"]))
    for i, c in enumerate(out["centre"]):
        r = r_start[i]
        while True:
            idx = dm_tree.query_ball_point(c, r)
            if len(idx) < 20:
                break
            d = minimum_image(dm_pos[idx] - c, L)
            c = np.mod(c + np.sum(dm_mass[idx, None] * d, axis=0) / dm_mass[idx].sum(), L)
            r *= 0.85
        out["centre"][i] = c
        r_max = L / 4
        idx = np.asarray(tree.query_ball_point(c, r_max))
        d = np.sqrt(np.sum(minimum_image(pos[idx] - c, L) ** 2, axis=1))
        order = np.argsort(d)
        d, m, g = d[order], mass[idx][order], gas[idx][order]
        inside = np.cumsum(m) / (4.0 / 3.0 * np.pi * np.maximum(d, 1e-30) ** 3)
        below = np.flatnonzero(inside[1:] < threshold) + 1
        if below.size == 0:
            continue
        k = below[0]                  # first particle whose sphere is below Δ: R between k-1, k
        out["R"][i] = d[k - 1]
        out["M"][i] = m[:k].sum() * to_msun_h
        out["M_gas"][i] = m[:k][g[:k]].sum() * to_msun_h
    return out


# -- yt plots --------------------------------------------------------------------------------------

def projection(snapshot, out=None, axis="z", width=None, fields=(("gas", "density"),
               ("gas", "temperature")), mean_molecular_weight=None):
    """yt ProjectionPlot of `fields` of a snapshot through the whole box along `axis` (width:
    a (value, unit) pair, default the box, e.g. (25, "Mpccm/h")): the column density, and the
    density-weighted mean of any other field.  Saved to `out` (a name prefix or directory) if
    given; returns {field: yt plot}."""
    import yt
    ds = load(snapshot, mean_molecular_weight)
    if width is None:
        width = (float(ds.domain_width[0].to("kpccm/h")), "kpccm/h")
    plots = {}
    for field in fields:
        weight = None if field[1] == "density" else ("gas", "density")
        p = yt.ProjectionPlot(ds, axis, field, weight_field=weight, width=width,
                              buff_size=(800, 800))
        if field[1] == "temperature":
            p.set_cmap(field, "hot")
        if out is not None:
            p.save(str(out))
        plots[field] = p
    return plots


def phase_diagram(snapshot, x_bins=np.linspace(-1.5, 3.5, 51), y_bins=None,
                  mean_molecular_weight=None):
    """The gas's mass in bins of log10(ρ/ρ̄_gas) and log10(T/K) from yt's fields (T as `load`
    gives it): (x edges, y edges, mass fraction per bin), and the per-particle
    (log ρ/ρ̄, log T, mass) it was binned from."""
    ad = load(snapshot, mean_molecular_weight).all_data()
    rho = ad["gas", "density"].to("g/cm**3").d
    m = ad["gas", "mass"].to("g").d
    T = ad["gas", "temperature"].to("K").d
    mean = m.sum() / float(ad.ds.domain_width.prod().to("cm**3"))
    x, y = np.log10(rho / mean), np.log10(T)
    if y_bins is None:
        y_bins = np.linspace(np.floor(y.min()), np.ceil(y.max()), 51)
    H, xe, ye = np.histogram2d(x, y, bins=(x_bins, y_bins), weights=m / m.sum())
    return xe, ye, H, (x, y, m)


def mass_function(masses, box, bins):
    """dn/dlog10 M (h^3 Mpc^-3) of halo masses (Msun/h) in a box of side `box` (kpc/h), with
    its Poisson error, in the log10 M bins `bins`: (centres, dn/dlog10M, error, counts)."""
    counts, edges = np.histogram(np.log10(masses), bins=bins)
    V = (box / 1e3) ** 3
    width = np.diff(edges)
    centres = 0.5 * (edges[1:] + edges[:-1])
    return centres, counts / V / width, np.sqrt(counts) / V / width, counts
