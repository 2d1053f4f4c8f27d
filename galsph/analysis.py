"""Analysis helpers for users, independent of any particular problem: yt loading with the file's
own units, the snapshots of a run's output directories, radial and Lagrangian-radius profiles,
the velocity power spectrum of a periodic cube, and for cosmological boxes the matter power
spectra, friends-of-friends halos (yt_astro_analysis) with their mass function, temperature-
density phase diagrams and projections (yt), and for disk galaxies face-on and edge-on maps,
cylindrical profiles, the star-formation history and the gas's mass fluxes through planes.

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

X_HYDROGEN, M_P_CGS = 0.76, 1.67262192e-24      # hydrogen mass fraction, proton mass (g)


STAR_TYPES = ("PartType2", "PartType3", "PartType4")   # a disk's stars, its bulge, stars formed


def load(path, mean_molecular_weight=None):
    """yt.load with the unit base written in the snapshot header (identical for default units),
    the particle union "stars" of the types in STAR_TYPES that the file holds, and, for gas
    without `ElectronAbundance` (no cooling), a mean molecular weight for yt's
    ("gas", "temperature"): `mean_molecular_weight`, else the run's [hydro]
    mean_molecular_weight from the snapshot's parameters (yt's own default is fully ionised
    primordial gas, mu = 0.59)."""
    import h5py
    import yt
    from yt.data_objects.unions import ParticleUnion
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
    ds.index                                            # (the particle types are known after it)
    stars = [p for p in STAR_TYPES if p in ds.particle_types_raw]
    if stars and "stars" not in ds.particle_types:
        ds.add_particle_union(ParticleUnion("stars", stars))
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


def phase_diagram(snapshot, x_bins=None, y_bins=None, mean_molecular_weight=None,
                  density="overdensity"):
    """The gas's mass in bins of log10(ρ/ρ̄_gas) (density = "overdensity", ρ̄ over the box) or
    log10(n_H/cm⁻³) (density = "n_H", X = 0.76) and log10(T/K) from yt's fields (T as `load`
    gives it): (x edges, y edges, fraction of all the gas's mass per bin), and the per-particle
    (x, log T, mass) it was binned from.  Default edges: 50 bins from -1.5 to 3.5 in log
    overdensity; in n_H and in T, 50 bins over whole decades spanning the gas."""
    ad = load(snapshot, mean_molecular_weight).all_data()
    rho = ad["gas", "density"].to("g/cm**3").d
    m = ad["gas", "mass"].to("g").d
    T = ad["gas", "temperature"].to("K").d
    if density == "n_H":
        x = np.log10(X_HYDROGEN * rho / M_P_CGS)
    elif density == "overdensity":
        x = np.log10(rho / (m.sum() / float(ad.ds.domain_width.prod().to("cm**3"))))
    else:
        raise ValueError(f'density = {density!r}: "overdensity" or "n_H"')
    y = np.log10(T)
    span = lambda v: np.linspace(np.floor(v.min()), max(np.ceil(v.max()), np.floor(v.min()) + 1), 51)
    if x_bins is None:
        x_bins = np.linspace(-1.5, 3.5, 51) if density == "overdensity" else span(x)
    if y_bins is None:
        y_bins = span(y)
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


# -- disk galaxies ---------------------------------------------------------------------------------

def _about(ds, centre):
    """The centre (kpc, a numpy triple): `centre` if given, else the middle of the domain."""
    if centre is None:
        return ds.domain_center.to("kpc").d
    return np.asarray(centre, dtype=np.float64)


def disk_maps(snapshot, width=100.0, resolution=400, fields=("density", "temperature",
              "metallicity"), centre=None, mean_molecular_weight=None):
    """Face-on (along z) and edge-on (along y) yt projections of gas fields through a cube of
    side `width` (kpc) about `centre` (default the middle of the box): the column density
    (g cm⁻²) and the density-weighted mean of the others (K; the metal mass fraction):
    {(view, field): 2D array [resolution, resolution]} with view "face" ([y, x]) or "edge"
    ([z, x]): rows run along the map's vertical axis, as imshow(origin="lower") draws it."""
    ds = load(snapshot, mean_molecular_weight)
    c = ds.arr(_about(ds, centre), "kpc")
    half = ds.quan(0.5 * width, "kpc")
    region = ds.box(c - half, c + half)
    out = {}
    for view, axis in (("face", "z"), ("edge", "y")):
        for f in fields:
            field = ("gas", f)
            weight = None if f == "density" else ("gas", "density")
            prj = ds.proj(field, axis, weight_field=weight, center=c, data_source=region)
            frb = prj.to_frb((width, "kpc"), resolution, center=c)
            img = frb[field]
            img = img.to({"density": "g/cm**2", "temperature": "K"}[f]).d if f in (
                "density", "temperature") else img.d
            out[view, f] = np.asarray(img).T if view == "edge" else np.asarray(img)
    return out


def disk_profiles(snapshot, edges, z_max=2.0, centre=None):
    """Cylindrical profiles in annuli of R (kpc, `edges`) within |z| < z_max (kpc) of `centre`:
    {"R": mid-radii, "Sigma_gas", "Sigma_stars" (Msun pc⁻², all STAR_TYPES), "Sigma_sfr"
    (Msun yr⁻¹ kpc⁻², the gas's StarFormationRate when written), "v_phi" (the gas's mass-weighted
    mean, km/s), "n_gas" (particles per annulus)}."""
    ds = load(snapshot)
    ad = ds.all_data()
    c = _about(ds, centre)
    area = np.pi * np.diff(np.asarray(edges, dtype=np.float64) ** 2)       # kpc²

    def binned(ptype, weights):
        x = ad[ptype, "particle_position"].to("kpc").d - c
        sel = np.abs(x[:, 2]) < z_max
        R = np.hypot(x[sel, 0], x[sel, 1])
        return [np.histogram(R, edges, weights=None if w is None else w[sel])[0] for w in weights]

    m_gas = ad["PartType0", "particle_mass"].to("Msun").d
    x = ad["PartType0", "particle_position"].to("kpc").d - c
    v = ad["PartType0", "particle_velocity"].to("km/s").d
    R = np.maximum(np.hypot(x[:, 0], x[:, 1]), 1e-12)
    vphi = (x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0]) / R
    sfr = ad["PartType0", "StarFormationRate"].d if ("PartType0", "StarFormationRate") in \
        ds.field_list else np.zeros_like(m_gas)
    n, mg, mv, s = binned("PartType0", (None, m_gas, m_gas * vphi, sfr))
    ms = np.zeros_like(mg)
    for p in STAR_TYPES:
        if p in ds.particle_types_raw:
            ms = ms + binned(p, (ad[p, "particle_mass"].to("Msun").d,))[0]
    edges = np.asarray(edges, dtype=np.float64)
    return {"R": 0.5 * (edges[1:] + edges[:-1]), "Sigma_gas": mg / area / 1e6,
            "Sigma_stars": ms / area / 1e6, "Sigma_sfr": s / area,
            "v_phi": np.where(mg > 0, mv / np.maximum(mg, 1e-300), np.nan), "n_gas": n}


def star_formation_history(snapshot, bins):
    """SFR(t) in Msun yr⁻¹ of the stars formed in the run (PartType4: StellarFormationTime and
    Masses) in time bins `bins` (Myr; the age of the universe in comoving runs, whose
    StellarFormationTime is the scale factor): (bin centres, SFR); zero where none formed."""
    ds = load(snapshot)
    bins = np.asarray(bins, dtype=np.float64)
    if "PartType4" not in ds.particle_types_raw:
        return 0.5 * (bins[1:] + bins[:-1]), np.zeros(len(bins) - 1)
    ad = ds.all_data()
    t = ad["PartType4", "StellarFormationTime"].d
    t = ds.cosmology.t_from_a(t).to("Myr").d if ds.cosmological_simulation else \
        t * ds.time_unit.to("Myr").d
    m = ad["PartType4", "particle_mass"].to("Msun").d
    formed = np.histogram(t, bins, weights=m)[0]
    return 0.5 * (bins[1:] + bins[:-1]), formed / (np.diff(bins) * 1e6)


def plane_fluxes(snapshot, heights=(10.0, 20.0), thickness=2.0, centre=None, radius=None):
    """The gas's mass fluxes through the planes |z| = z_k (kpc, both sides summed), from the
    slabs |z| in z_k ± thickness/2: out = Σ m |v_z| / thickness over v_z z > 0, in = the same
    over v_z z < 0, within a cylinder of `radius` (kpc; default all): {z_k: (out, in)} in
    Msun yr⁻¹ (a mass crossing at v_z spends thickness/|v_z| in the slab)."""
    ds = load(snapshot)
    ad = ds.all_data()
    x = ad["PartType0", "particle_position"].to("kpc").d - _about(ds, centre)
    vz = ad["PartType0", "particle_velocity"][:, 2].to("kpc/yr").d
    m = ad["PartType0", "particle_mass"].to("Msun").d
    inside = np.ones(len(m), bool) if radius is None else np.hypot(x[:, 0], x[:, 1]) < radius
    out = {}
    for zk in heights:
        slab = inside & (np.abs(np.abs(x[:, 2]) - zk) < 0.5 * thickness)
        up = vz * np.sign(x[:, 2]) > 0
        out[zk] = (float(np.sum(m[slab & up] * np.abs(vz[slab & up]))) / thickness,
                   float(np.sum(m[slab & ~up] * np.abs(vz[slab & ~up]))) / thickness)
    return out
