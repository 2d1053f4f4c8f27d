"""Rotating gas disks in the configured external potential ([potential]).

`keplerian`: the cold 2D Keplerian ring of Cullen & Dehnen 2010 §4.3 / Hopkins 2015 (psph.md
§5.5): uniform surface density between r_in and r_out on concentric rings of equal-mass
particles, a tiny uniform pressure, circular orbits v_phi = V_c(r) of the potential.
"""
from __future__ import annotations

import numpy as np

from galsph.config import INT64, Key
from galsph.particles import Particles

from .lattice import check_count, support_radius

KEPLERIAN_SCHEMA = {
    "problem": Key("str", "keplerian"),
    "r_in": Key("float", 0.5, min=0.0, exclusive_min=True),
    "r_out": Key("float", 2.0, min=0.0, exclusive_min=True),
    "sigma": Key("float", 1.0, min=0.0, exclusive_min=True, help="surface density"),
    "P": Key("float", 1e-6, min=0.0, exclusive_min=True, help="pressure (cold: c << v_phi)"),
    "resolution": Key("int", 32, min=4, max=100000, help="rings per unit radius"),
    "seed": Key("int", 0, min=0, max=INT64, help="ring phases are random with this seed "
                                                 "(0: golden-angle offsets)"),
}


def make_keplerian(params, ctx) -> Particles:
    """Rings r_j = r_in + (j + 1/2) a with round(2 pi r_j / a) particles each (a = 1/resolution),
    mass Sigma 2 pi r_j a / n_j, v = V_c(r) e_phi about the potential's centre."""
    if ctx["dim"] != 2:
        raise ValueError('problem = "keplerian" is two-dimensional: set [simulation] '
                         "dimensions = 2")
    pot = ctx.get("potential")
    if pot is None:
        raise ValueError('problem = "keplerian" needs a central potential: set [potential] '
                         'type = "point_mass" (or "hernquist")')
    r_in, r_out = params["r_in"], params["r_out"]
    if r_out <= r_in:
        raise ValueError(f"r_out = {r_out:g}: must be > r_in = {r_in:g}")
    a = 1.0 / params["resolution"]
    check_count(np.pi * (r_out ** 2 - r_in ** 2) / a ** 2)
    n_rings = max(1, int(round((r_out - r_in) / a)))
    a = (r_out - r_in) / n_rings
    rng = np.random.default_rng(params["seed"]) if params["seed"] else None
    pos, mass = [], []
    for j in range(n_rings):
        r = r_in + (j + 0.5) * a
        n = max(3, int(round(2 * np.pi * r / a)))
        off = rng.uniform(0, 2 * np.pi) if rng is not None else j * np.pi * (3 - np.sqrt(5))
        phi = off + 2 * np.pi * np.arange(n) / n
        p = np.zeros((n, 3))
        p[:, 0], p[:, 1] = r * np.cos(phi), r * np.sin(phi)
        pos.append(p)
        mass.append(np.full(n, params["sigma"] * 2 * np.pi * r * a / n))
    pos, mass = np.concatenate(pos), np.concatenate(mass)
    r = np.hypot(pos[:, 0], pos[:, 1])
    vc = pot.circular_velocity(r)
    vel = np.zeros_like(pos)
    vel[:, 0], vel[:, 1] = -vc * pos[:, 1] / r, vc * pos[:, 0] / r
    pos[:, :2] += pot.centre[:2]
    n = len(pos)
    parts = Particles.gas(pos, vel, mass, h=np.full(n, support_radius(1.0 / a ** 2,
                                                                      ctx["n_ngb"], 2)))
    parts.extra["A"] = np.full(n, params["P"] / params["sigma"] ** ctx["gamma"])
    return parts


# -- an isolated disk galaxy (galaxy_physics.md §F.1; the AGORA isolated disk by default) -------
DISK_SCHEMA = {
    "problem": Key("str", "disk"),
    "M200": Key("float", 107.4, min=0.0, exclusive_min=True,
                help="halo mass M_200 (1e10 Msun; AGORA: 1.074e12 Msun)"),
    "V200": Key("float", 150.0, min=0.0, exclusive_min=True, help="V_200 (km/s): R_200 = G M_200/V_200^2"),
    "concentration": Key("float", 10.0, min=1.0, help="NFW c the Hernquist halo is matched to"),
    "halo": Key("str", "live", choices=("live", "static"),
                help='"static": the halo is the [potential] (type = "hernquist", its M and a)'),
    "disk_mass": Key("float", 3.438, min=0.0, help="stellar disk (1e10 Msun)"),
    "disk_scale_length": Key("float", 3.432, min=0.0, exclusive_min=True, help="R_d (kpc)"),
    "disk_scale_height": Key("float", 0.3432, min=0.0, exclusive_min=True,
                             help="z_0 of sech^2(z/z_0) (kpc)"),
    "gas_mass": Key("float", 0.8593, min=0.0, exclusive_min=True, help="gas disk (1e10 Msun)"),
    "gas_scale_length": Key("float", 3.432, min=0.0, exclusive_min=True, help="kpc"),
    "gas_temperature": Key("float", 1e4, min=0.0, exclusive_min=True, help="K (isothermal)"),
    "mean_molecular_weight": Key("float", 1.22, min=0.0, exclusive_min=True),
    "bulge_mass": Key("float", 0.4297, min=0.0, help="Hernquist bulge (1e10 Msun)"),
    "bulge_scale": Key("float", 0.3432, min=0.0, exclusive_min=True, help="kpc"),
    "toomre_q": Key("float", 1.0, min=0.0, help="stellar Q floor: sigma_R >= Q 3.36 G Sigma/kappa"),
    "radial_dispersion_ratio": Key("float", 1.0, min=0.0, exclusive_min=True,
                                   help="f_R of sigma_R^2 = f_R sigma_z^2 (MakeDisk's)"),
    "truncation": Key("float", 6.0, min=1.0, help="disks cut at this many scale lengths"),
    "corona_mass": Key("float", 0.0, min=0.0,
                       help="hot gaseous halo inside corona_radius (1e10 Msun; 0: none)"),
    "corona_core_radius": Key("float", 5.0, min=0.0, exclusive_min=True,
                              help="r_c of rho ∝ (1 + r^2/r_c^2)^(-3 beta/2) (kpc)"),
    "corona_beta": Key("float", 2.0 / 3.0, min=0.0, exclusive_min=True),
    "corona_radius": Key("float", 100.0, min=0.0, exclusive_min=True, help="kpc"),
    "n_gas": Key("int", 20000, min=100, max=100_000_000, help="gas disk particles"),
    "n_disk": Key("int", 20000, min=0, max=100_000_000),
    "n_bulge": Key("int", 2500, min=0, max=100_000_000),
    "n_halo": Key("int", 100000, min=0, max=100_000_000, help="live halo particles"),
    "hse_iterations": Key("int", 3, min=1, max=20,
                          help="gas vertical equilibrium: potential <-> profile iterations"),
}
DISK_TYPES = {"gas": 0, "halo": 1, "disk": 2, "bulge": 3}


def hernquist_from_nfw(M200, R200, c):
    """(M_H, a) of the Hernquist halo with the NFW's M_200 inside R_200 and its inner density
    (SWIFT's matching, galaxy_physics.md §F.1): b = 2 A(c)/c^2, A(c) = ln(1+c) - c/(1+c),
    a = R_200 (sqrt(b) + b)/(1 - b), M_H = M_200 (1 + a/R_200)^2."""
    A = np.log1p(c) - c / (1.0 + c)
    b = 2.0 * A / c ** 2
    a = R200 * (np.sqrt(b) + b) / (1.0 - b)
    return M200 * (1.0 + a / R200) ** 2, a


def _exponential_radii(u, Rd, R_cut):
    """R of an exponential disk, Sigma ∝ e^(-R/R_d), cut at R_cut: the inverse of
    F(R) = 1 - (1 + R/R_d) e^(-R/R_d) (tabulated) at u F(R_cut)."""
    x = np.linspace(0.0, R_cut / Rd, 4001)
    F = 1.0 - (1.0 + x) * np.exp(-x)
    return Rd * np.interp(u * F[-1], F, x)


def _hernquist_radii(u, a, f_max=0.99):
    """r of a Hernquist sphere, M(<r)/M = r^2/(r + a)^2, below the mass fraction f_max."""
    s = np.sqrt(u * f_max)
    return a * s / (1.0 - s)


def _isotropic(r, rng):
    mu = rng.uniform(-1.0, 1.0, len(r))
    phi = rng.uniform(0.0, 2.0 * np.pi, len(r))
    s = np.sqrt(1.0 - mu * mu)
    return r[:, None] * np.stack([s * np.cos(phi), s * np.sin(phi), mu], axis=1)


def _beta_density(r, params):
    """The corona's rho(r)/rho_0 = (1 + r^2/r_c^2)^(-3 beta/2)."""
    return (1.0 + (r / params["corona_core_radius"]) ** 2) ** (-1.5 * params["corona_beta"])


def _corona(params, m, M_in, r_grid, G, gamma, rng, rho_disk):
    """A hot gaseous halo at rest, rho = rho_0 (1 + r^2/r_c^2)^(-3 beta/2) out to corona_radius
    with corona_mass inside it, in hydrostatic equilibrium in the spherical mass M(<r) (its own
    included): P(r) = ∫_r^inf rho G M(<r')/r'^2 dr' (the profile continued past its edge, which
    then expands into vacuum), u = P/((gamma - 1) rho).  Particles of the gas disk's mass m, drawn
    only where the corona is denser than the gas disk's rho_disk(R, z): (positions about the
    centre, their densities rho, u, M_corona(<r) on r_grid)."""
    r_max, M_c = params["corona_radius"], params["corona_mass"]
    shape = _beta_density(r_grid, params)
    dM = 4 * np.pi * r_grid ** 2 * shape
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (dM[1:] + dM[:-1]) * np.diff(r_grid))])
    rho0 = M_c / np.interp(r_max, r_grid, cum)
    M_corona = rho0 * np.minimum(cum, np.interp(r_max, r_grid, cum))
    n = int(round(M_c / m))
    r = np.interp(rng.uniform(size=n) * M_c / rho0, cum, r_grid)
    x = _isotropic(r, rng)
    keep = rho0 * _beta_density(r, params) > rho_disk(np.hypot(x[:, 0], x[:, 1]), x[:, 2])
    y = rho0 * shape * G * (M_in(r_grid) + M_corona) / r_grid ** 2    # M_in without the corona yet
    P = np.concatenate([np.cumsum((0.5 * (y[1:] + y[:-1]) * np.diff(r_grid))[::-1])[::-1], [0.0]])
    u = np.interp(r[keep], r_grid, P / (rho0 * shape)) / (gamma - 1.0)
    return x[keep], rho0 * _beta_density(r[keep], params), u, M_corona


class _Field:
    """g_R(R, z) and g_z(R, z) on a grid, azimuthally averaged, from the particles' tree forces at
    massless probes (plus a static halo's analytic field)."""

    def __init__(self, pos, mass, R, z, G, halo=None, n_phi=8, softening=0.3):
        from galsph.gravity import accelerations
        RR, ZZ = np.meshgrid(R, z, indexing="ij")
        phi = (np.arange(n_phi) + 0.5) * 2.0 * np.pi / n_phi
        P = np.stack([np.repeat(RR[..., None], n_phi, -1) * np.cos(phi),
                      np.repeat(RR[..., None], n_phi, -1) * np.sin(phi),
                      np.repeat(ZZ[..., None], n_phi, -1)], axis=-1).reshape(-1, 3)
        acc, _ = accelerations(np.concatenate([pos, P]), np.concatenate([mass, np.zeros(len(P))]),
                               softening, theta=0.5, G=G)
        g = acc[len(pos):]
        if halo is not None:
            g = g + halo.field(P + halo.centre)[0]
        cphi, sphi = np.cos(phi), np.sin(phi)
        g = g.reshape(len(R), len(z), n_phi, 3)
        self.gR = np.mean(g[..., 0] * cphi + g[..., 1] * sphi, axis=-1)    # < 0: inwards
        self.gz = np.mean(g[..., 2], axis=-1)                               # < 0 above the plane
        self.R, self.z = R, z

    def at(self, table, R, z):
        from scipy.interpolate import RegularGridInterpolator
        f = RegularGridInterpolator((self.R, self.z), table, bounds_error=False, fill_value=None)
        return f(np.stack([np.clip(R, self.R[0], self.R[-1]), np.clip(np.abs(z), 0, self.z[-1])],
                          axis=1))


def make_disk(params, ctx) -> Particles:
    """A disk galaxy after MakeDisk (Springel, Di Matteo & Hernquist 2005; galaxy_physics.md
    §F.1): a Hernquist halo matched to the NFW of (M_200, c), live or the static [potential]; a
    Hernquist bulge; an exponential stellar disk Sigma ∝ e^(-R/R_d) with sech^2(z/z_0); an
    isothermal gas disk in vertical hydrostatic equilibrium, rho_g(R, z) ∝
    exp(-(Phi(R, z) - Phi(R, 0))/c_s^2) at each R with the disk's Sigma_g(R), iterated with the
    potential it makes; velocities from the Jeans equations: the stars sigma_z^2 = (1/rho) ∫_z rho
    dPhi/dz', sigma_R^2 = max(f_R sigma_z^2, (Q 3.36 G Sigma/kappa)^2), sigma_phi^2 = sigma_R^2
    kappa^2/(4 Omega^2), vbar_phi^2 = V_c^2 + sigma_R^2 (1 - kappa^2/(4 Omega^2) - 2R/R_d); the
    gas v_phi^2 = V_c^2 + (R/rho) dP/dR; bulge and halo isotropic, sigma_r^2 = (1/rho) ∫_r rho
    G M(<r')/r'^2 dr' (the disks' mass taken as spherical).  Centred in the box; types 0 gas,
    1 halo, 2 disk, 3 bulge."""
    from galsph import units
    if ctx["dim"] != 3:
        raise ValueError('problem = "disk": needs [simulation] dimensions = 3')
    G = units.G_CODE
    rng = np.random.default_rng(ctx["seed"])
    R200 = G * params["M200"] / params["V200"] ** 2
    M_H, a_H = hernquist_from_nfw(params["M200"], R200, params["concentration"])
    Md, Mg, Mb = params["disk_mass"], params["gas_mass"], params["bulge_mass"]
    Rd, Rg, z0 = params["disk_scale_length"], params["gas_scale_length"], params["disk_scale_height"]
    M_halo = M_H - Md - Mg - Mb
    if M_halo <= 0:
        raise ValueError(f"disk_mass + gas_mass + bulge_mass = {Md + Mg + Mb:g}: must be below "
                         f"the halo's Hernquist mass {M_H:g}")
    halo = None
    if params["halo"] == "static":
        halo = ctx.get("potential")
        if halo is None or halo.kind != 1 or abs(halo.GM / (G * M_H) - 1) > 1e-3 or abs(
                halo.a / a_H - 1) > 1e-3:
            raise ValueError(f'halo = "static": set [potential] type = "hernquist", M = '
                             f"{M_H:.6g}, a = {a_H:.6g} (the halo of M200 and concentration)")
    cut = params["truncation"]
    n = {"gas": params["n_gas"], "disk": params["n_disk"] if Md > 0 else 0,
         "bulge": params["n_bulge"] if Mb > 0 else 0,
         "halo": params["n_halo"] if params["halo"] == "live" else 0}
    check_count(sum(n.values()))
    # positions
    Rs = _exponential_radii(rng.uniform(size=n["disk"]), Rd, cut * Rd)
    ph = rng.uniform(0, 2 * np.pi, n["disk"])
    zs = z0 * np.arctanh(rng.uniform(-1, 1, n["disk"]) * (1 - 1e-12))
    disk = np.stack([Rs * np.cos(ph), Rs * np.sin(ph), zs], axis=1)
    R_gas = _exponential_radii(rng.uniform(size=n["gas"]), Rg, cut * Rg)
    ph_g = rng.uniform(0, 2 * np.pi, n["gas"])
    u_z = rng.uniform(-1, 1, n["gas"])                  # kept: the gas's z is its profile's quantile
    gas = np.stack([R_gas * np.cos(ph_g), R_gas * np.sin(ph_g), z0 * np.arctanh(u_z * (1 - 1e-12))],
                   axis=1)
    bulge = _isotropic(_hernquist_radii(rng.uniform(size=n["bulge"]), params["bulge_scale"]), rng)
    f_halo = 0.99
    dm = _isotropic(_hernquist_radii(rng.uniform(size=n["halo"]), a_H, f_halo), rng)
    m = {"gas": Mg / max(n["gas"], 1), "disk": Md / max(n["disk"], 1),
         "bulge": Mb / max(n["bulge"], 1), "halo": M_halo * f_halo / max(n["halo"], 1)}
    # the gas in vertical equilibrium: iterate profile <-> potential
    T, mu, gam = params["gas_temperature"], params["mean_molecular_weight"], ctx["gamma"]
    c2 = (gam - 1.0) * units.u_from_temperature(T, mu, gam)        # isothermal c_s^2 = P/rho
    R_grid = np.concatenate([[0.02 * Rd], np.geomspace(0.05 * Rd, 1.05 * cut * max(Rd, Rg), 63)])
    z_grid = np.concatenate([[0.0], np.geomspace(0.01 * z0, 40 * z0, 95)])
    for _ in range(params["hse_iterations"]):
        pos = np.concatenate([gas, disk, bulge, dm])
        mass = np.concatenate([np.full(len(gas), m["gas"]), np.full(len(disk), m["disk"]),
                               np.full(len(bulge), m["bulge"]), np.full(len(dm), m["halo"])])
        fld = _Field(pos, mass, R_grid, z_grid, G, halo)
        dphi = -np.concatenate([np.zeros((len(R_grid), 1)), np.cumsum(
            0.5 * (fld.gz[:, 1:] + fld.gz[:, :-1]) * np.diff(z_grid), axis=1)], axis=1)
        shape = np.exp(-dphi / c2)                               # rho_g(R, z)/rho_g(R, 0)
        cdf = np.concatenate([np.zeros((len(R_grid), 1)), np.cumsum(
            0.5 * (shape[:, 1:] + shape[:, :-1]) * np.diff(z_grid), axis=1)], axis=1)
        cdf /= cdf[:, -1:]
        k = np.clip(np.searchsorted(R_grid, R_gas) - 1, 0, len(R_grid) - 2)
        w = np.clip((R_gas - R_grid[k]) / (R_grid[k + 1] - R_grid[k]), 0.0, 1.0)
        zk = np.array([np.interp(np.abs(u_z), cdf[j], z_grid) for j in range(len(R_grid))])
        gas[:, 2] = np.sign(u_z) * ((1 - w) * zk[k, np.arange(len(k))] + w * zk[k + 1, np.arange(len(k))])
    # the spherical mass (the disks' taken as spherical) for the Jeans and corona equilibria
    r_grid = np.geomspace(1e-3 * Rd, 1e3 * a_H, 2000)

    M_dm = M_H if halo is not None else M_halo
    M_corona = np.zeros_like(r_grid)

    def M_in(r):
        disks = Md * (1 - (1 + r / Rd) * np.exp(-r / Rd)) + Mg * (1 - (1 + r / Rg) * np.exp(-r / Rg))
        return (M_dm * r ** 2 / (r + a_H) ** 2 + Mb * r ** 2 / (r + params["bulge_scale"]) ** 2
                + disks + np.interp(r, r_grid, M_corona))

    n_disk_gas = len(gas)
    corona, rho_corona, u_corona = np.zeros((0, 3)), np.zeros(0), np.zeros(0)
    if params["corona_mass"] > 0:
        rho_g0 = (Mg / (2 * np.pi * Rg ** 2) * np.exp(-R_grid / Rg))[:, None] * shape / (
            2.0 * np.trapezoid(shape, z_grid, axis=1))[:, None]
        corona, rho_corona, u_corona, M_corona[:] = _corona(
            params, m["gas"], M_in, r_grid, G, gam, rng,
            lambda R, z: np.where(R < cut * Rg, fld.at(rho_g0, R, z), 0.0))
        gas = np.concatenate([gas, corona])
        n["gas"] += len(corona)
        check_count(sum(n.values()))
    pos = np.concatenate([gas, disk, bulge, dm])
    mass = np.concatenate([np.full(len(gas), m["gas"]), np.full(len(disk), m["disk"]),
                           np.full(len(bulge), m["bulge"]), np.full(len(dm), m["halo"])])
    fld = _Field(pos, mass, R_grid, z_grid, G, halo)
    vel = np.zeros_like(pos)
    vc2 = np.maximum(-R_grid[:, None] * fld.gR, 0.0)             # R |g_R| at (R, z)
    # gas: v_phi^2 = V_c^2 + c_s^2 R dln rho/dR at its height (Sigma_g ∝ e^(-R/R_g))
    Sigma_g = np.exp(-R_grid / Rg)
    rho0 = Sigma_g / np.trapezoid(shape, z_grid, axis=1)
    lnrho = np.log(np.maximum(rho0[:, None] * shape, 1e-300))
    dlnrho = np.gradient(lnrho, R_grid, axis=0)
    vphi2 = fld.at(vc2 + c2 * R_grid[:, None] * dlnrho, R_gas, gas[:n_disk_gas, 2])
    vphi = np.sqrt(np.maximum(vphi2, 0.0))
    vel[:n_disk_gas, 0], vel[:n_disk_gas, 1] = -vphi * np.sin(ph_g), vphi * np.cos(ph_g)
    # stellar disk: the Jeans equations at (R, z)
    if len(disk):
        sech2 = 1.0 / np.cosh(z_grid / z0) ** 2
        integrand = sech2[None, :] * (-fld.gz)
        tail = np.concatenate([np.cumsum((0.5 * (integrand[:, 1:] + integrand[:, :-1])
                                          * np.diff(z_grid))[:, ::-1], axis=1)[:, ::-1],
                               np.zeros((len(R_grid), 1))], axis=1)
        sz2 = tail / sech2[None, :]
        vc2_mid = vc2[:, 0]
        Omega2 = vc2_mid / R_grid ** 2
        kappa2 = np.maximum(R_grid * np.gradient(Omega2, R_grid) + 4.0 * Omega2, 1e-30)
        Sigma = Md / (2 * np.pi * Rd ** 2) * np.exp(-R_grid / Rd)
        sR2_Q = (params["toomre_q"] * 3.36 * G * Sigma) ** 2 / kappa2
        sR2 = np.maximum(params["radial_dispersion_ratio"] * sz2, sR2_Q[:, None])
        ratio = (kappa2 / (4.0 * Omega2))[:, None] * np.ones_like(sR2)
        vbar2 = vc2 + sR2 * (1.0 - ratio - 2.0 * R_grid[:, None] / Rd)
        Rz = (Rs, disk[:, 2])
        sR = np.sqrt(np.maximum(fld.at(sR2, *Rz), 0.0))
        sz = np.sqrt(np.maximum(fld.at(sz2, *Rz), 0.0))
        sphi = sR * np.sqrt(np.clip(fld.at(ratio, *Rz), 0.0, 1.0))
        vbar = np.sqrt(np.maximum(fld.at(vbar2, *Rz), 0.0))
        vR = rng.normal(0, 1, len(disk)) * sR
        vp = vbar + rng.normal(0, 1, len(disk)) * sphi
        s = slice(len(gas), len(gas) + len(disk))
        vel[s, 0] = vR * np.cos(ph) - vp * np.sin(ph)
        vel[s, 1] = vR * np.sin(ph) + vp * np.cos(ph)
        vel[s, 2] = rng.normal(0, 1, len(disk)) * sz
    # bulge and halo: isotropic Jeans in the spherical mass
    dPhi = G * M_in(r_grid) / r_grid ** 2
    start = len(gas) + len(disk)
    for comp, M_c, a_c in (("bulge", Mb, params["bulge_scale"]), ("halo", M_halo, a_H)):
        if not n[comp]:
            continue
        rho = M_c * a_c / (2 * np.pi * r_grid * (r_grid + a_c) ** 3)
        y = rho * dPhi
        tail = np.concatenate([np.cumsum((0.5 * (y[1:] + y[:-1]) * np.diff(r_grid))[::-1])[::-1],
                               [0.0]])
        pts = pos[start:start + n[comp]]
        sig = np.sqrt(np.interp(np.linalg.norm(pts, axis=1), r_grid, tail / rho))
        vel[start:start + n[comp]] = rng.normal(0, 1, (n[comp], 3)) * sig[:, None]
        start += n[comp]
    ptype = np.concatenate([np.full(n[c], DISK_TYPES[c], np.int8) for c in ("gas", "disk",
                                                                            "bulge", "halo")])
    pos = pos + 0.5 * np.asarray(ctx["box"], dtype=np.float64)
    H = np.full(len(pos), 0.0)
    H[:len(gas)] = 2.0 * z0
    if len(corona):
        H[n_disk_gas:len(gas)] = support_radius(rho_corona / m["gas"], ctx["n_ngb"], 3)
    parts = Particles.gas(pos, vel, mass, h=H)
    parts.ptype[:] = ptype
    u = np.where(ptype == 0, c2 / (gam - 1.0), 0.0)
    u[n_disk_gas:len(gas)] = u_corona
    parts.extra["u"] = u
    return parts
