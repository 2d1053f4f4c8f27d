"""Kinetic galactic winds (`[winds]`, its keys in SCHEMA; galaxy_physics.md §E.3, §E.4).

Star-forming gas is launched as a wind with the mass loading eta: in a step in which the star
formation module turned the fraction f = 1 - exp(-SFR dt/m) of a particle into stars, a gas
particle that did not become a star is launched with probability p_w = 1 - (1 - f)^eta
(= 1 - exp(-eta SFR dt/m): M_dot_w = eta M_dot_*), keyed on (seed, step, id).

`model = "sh03"` (Springel & Hernquist 2003): the wind carries the fraction chi of the
supernova energy, 1/2 eta v_w^2 = chi beta u_SN/(1 - beta) per unit mass of stars formed, so

    v_w = sqrt(2 chi beta u_SN / ((1 - beta) eta))     (484 km/s for T_SN = 1e8 K, eta = 2, chi = 1)

`model = "momentum"` (Oppenheimer & Davé 2006): v_w = 3 sigma sqrt(f_L - 1) and
eta = sigma_0/sigma, with sigma = sqrt(-Phi/2) from the particle's gravitational potential
(self-gravity and the external potential; in a periodic box Phi is measured from the mean).

The kick is dv = v_w n (physical peculiar velocity), n along +-(g x v) (`direction = "polar"`:
the rotation axis of a disk, a random sign) or isotropic.  A launched particle is decoupled
from the hydro (no hydro force or heating, no one's neighbour, no star formation; gravity and
its own density pass go on) until it has travelled free_travel_length at v_w (at most
max_free_travel_time) or its density falls below recouple_density rho_th, as in MP-Gadget and
GIZMO.  While decoupled its step moves it at most 1/20 of its kernel support, so that the
density criterion is checked as it leaves the disk; recoupled, the core recomputes its
neighbours' sums and the timestep limiter wakes them.  A module of the galsph.coupling protocol.
"""
from __future__ import annotations

import numpy as np

from galsph import units
from galsph.config import Key
from galsph.coupling import Field, Module

NAME = "winds"
SCHEMA = {
    "model": Key("str", "none", choices=("none", "sh03", "momentum"),
                 help='"sh03": v_w from the energy budget; "momentum": v_w = 3 sigma '
                      "sqrt(f_L - 1), eta = sigma_0/sigma"),
    "mass_loading": Key("float", 2.0, min=0.0, exclusive_min=True,
                        help="sh03: eta = M_dot_wind / M_dot_*"),
    "energy_fraction": Key("float", 1.0, min=0.0, exclusive_min=True,
                           help="sh03: chi, the fraction of the SN energy the wind carries"),
    "direction": Key("str", "polar", choices=("polar", "isotropic"),
                     help='"polar": along +-(g x v), the rotation axis of a disk'),
    "free_travel_length": Key("float", 20.0, min=0.0, exclusive_min=True,
                              help="decoupled until it has travelled this far (kpc, physical)"),
    "max_free_travel_time": Key("float", 60.0, min=0.0, exclusive_min=True,
                                help="... or for at most this long (Myr)"),
    "recouple_density": Key("float", 0.1, min=0.0,
                            help="... or until rho < this x the star-formation threshold"),
    "sigma0": Key("float", 150.0, min=0.0, exclusive_min=True,
                  help="momentum: sigma_0 (km/s) of eta = sigma_0/sigma"),
    "luminosity_factor": Key("float", 2.0, min=1.0, exclusive_min=True,
                             help="momentum: f_L of v_w = 3 sigma sqrt(f_L - 1)"),
}

SH03, MOMENTUM = "sh03", "momentum"
STREAM_LAUNCH, STREAM_DIR1, STREAM_DIR2 = 2, 3, 4     # keyed random streams (1: star formation)
MYR_CGS = 1e6 * 365.25 * 86400.0
STEP_FRACTION = 0.05            # decoupled: |v| dt <= this of the kernel support a H


def sh03_wind_speed(chi, beta, u_SN, eta):
    """v_w = sqrt(2 chi beta u_SN / ((1 - beta) eta)) (SH03 eq. 28 with 1/2 eta v_w^2 the
    wind's share chi of the SN energy beta u_SN/(1 - beta) per unit mass of stars)."""
    return np.sqrt(2.0 * chi * beta * u_SN / ((1.0 - beta) * eta))


def launch_probability(f, eta):
    """p_w = 1 - (1 - f)^eta of a particle that turned the fraction f into stars in the step
    (= 1 - exp(-eta SFR dt/m))."""
    return -np.expm1(eta * np.log1p(-np.asarray(f, dtype=np.float64)))


def directions(g, v, u1, u2, polar):
    """Unit vectors: +-(g x v)/|g x v| with the sign from u1 < 1/2 (polar; isotropic where
    g x v = 0), or isotropic from (u1, u2): cos(theta) = 2 u1 - 1, phi = 2 pi u2."""
    mu = 2.0 * u1 - 1.0
    s = np.sqrt(np.maximum(1.0 - mu * mu, 0.0))
    phi = 2.0 * np.pi * u2
    n = np.stack([s * np.cos(phi), s * np.sin(phi), mu], axis=1)
    if polar:
        c = np.cross(g, v)
        norm = np.linalg.norm(c, axis=1)
        ok = norm > 0
        sign = np.where(u1 < 0.5, -1.0, 1.0)
        n[ok] = sign[ok, None] * c[ok] / norm[ok, None]
    return n


class Winds(Module):
    """Decoupled kinetic winds from the star-forming gas (module docstring)."""
    NAME, SCHEMA = NAME, SCHEMA
    FIELDS = {"wind_until": Field(np.float64, ())}   # physical time of recoupling (decoupled)

    def __init__(self, model, star_formation, *, mass_loading=2.0, energy_fraction=1.0,
                 direction="polar", free_travel_length=20.0, max_free_travel_time=60.0,
                 recouple_density=0.1, sigma0=150.0, luminosity_factor=2.0, hubble=1.0,
                 potential=None):
        self.model = model
        self.sf = star_formation
        self.h = float(hubble)
        self.eta = float(mass_loading)
        self.polar = direction == "polar"
        self.length = free_travel_length * self.h        # code lengths are kpc/h comoving
        self.t_max = max_free_travel_time * MYR_CGS / (units.UNIT_TIME_CGS / self.h)
        self.rho_back = recouple_density * star_formation.rho_th
        self.sigma0, self.f_L = float(sigma0), float(luminosity_factor)
        self.potential = potential
        self.v_w = 0.0
        if model == SH03:
            self.v_w = float(sh03_wind_speed(energy_fraction, star_formation.beta,
                                             star_formation.u_SN, self.eta))
        self.launched, self.launched_mass = 0, 0.0

    @classmethod
    def from_config(cls, section, setup):
        if section["model"] == "none":
            return None
        modules = setup.get("modules") or {}
        sf = modules.get("star_formation")
        if sf is None:
            raise ValueError(f"model = \"{section['model']}\": winds are launched from star-"
                             'forming gas: set [star_formation] model = "sh03" or "schmidt"')
        if section["model"] == SH03 and sf.model != "sh03":
            raise ValueError('model = "sh03": its energy budget is that of [star_formation] '
                             'model = "sh03" (beta, u_SN); use model = "momentum" with a '
                             "Schmidt law")
        cos = setup.get("cosmology") or {}
        kw = {k: section[k] for k in SCHEMA if k != "model"}
        return cls(section["model"], sf, hubble=cos.get("HubbleParam", 1.0),
                   potential=modules.get("potential"), **kw)

    def log_lines(self):
        where = "polar" if self.polar else "isotropic"
        if self.model == SH03:
            return [f"SH03 winds: eta = {self.eta:g}, v_w = {self.v_w:.4g} km/s, {where}"]
        return [f"momentum-driven winds: v_w = 3 sigma sqrt({self.f_L:g} - 1), eta = "
                f"{self.sigma0:g} km/s / sigma, {where}"]

    # -- the model ---------------------------------------------------------------------------
    def sigma(self, ctx, rows):
        """sqrt(-Phi/2) of the rows, Phi the physical potential (self-gravity + external)."""
        phi = ctx.potential(rows)
        if self.potential is not None:
            phi = phi + self.potential.field(ctx.positions(rows))[1]
        return np.sqrt(np.maximum(-0.5 * phi, 0.0))

    def speed_and_loading(self, ctx, rows):
        """(v_w, eta) of the rows (arrays)."""
        if self.model == SH03:
            return np.full(len(rows), self.v_w), np.full(len(rows), self.eta)
        sig = self.sigma(ctx, rows)
        with np.errstate(divide="ignore"):
            return 3.0 * sig * np.sqrt(self.f_L - 1.0), self.sigma0 / sig

    def delay(self, v_w):
        """The longest decoupled time: free_travel_length / v_w, at most max_free_travel_time."""
        with np.errstate(divide="ignore"):
            return np.minimum(self.length / v_w, self.t_max)

    # -- galsph.coupling protocol -------------------------------------------------------------
    def timestep(self, ctx, rows):
        """Decoupled rows: |v| dt <= STEP_FRACTION a H."""
        off = ctx.decoupled(rows)
        if not np.any(off):
            return None
        dt = np.full(len(rows), np.inf)
        w = rows[off]
        v = np.linalg.norm(ctx.velocities(w), axis=1)
        with np.errstate(divide="ignore"):
            dt[off] = STEP_FRACTION * ctx.support(w) / v
        return dt

    def events(self, ctx, rows):
        """Recouple the decoupled rows whose time is up or whose density fell below the limit;
        launch from the star-forming rows the star-formation module did not convert."""
        off = rows[(ctx.ptype(rows) == 0) & ctx.decoupled(rows)]
        if len(off):
            back = (ctx.time >= ctx.field("wind_until", off)) | (ctx.rho(off) < self.rho_back)
            ctx.decouple(off[back], on=False)
        g, f = self.sf.drawn
        g, f = g[~self.sf.converted_mask], f[~self.sf.converted_mask]
        if not len(g):
            return
        v_w, eta = self.speed_and_loading(ctx, g)
        go = (ctx.random(g, STREAM_LAUNCH) < launch_probability(f, eta)) & (v_w > 0)
        g, v_w = g[go], v_w[go]
        if not len(g):
            return
        n = directions(ctx.gravity(g), ctx.velocities(g), ctx.random(g, STREAM_DIR1),
                       ctx.random(g, STREAM_DIR2), self.polar)
        ctx.kick(g, v_w[:, None] * n)
        ctx.decouple(g)
        ctx.own("wind_until")[g] = ctx.time + self.delay(v_w)
        self.launched += len(g)
        self.launched_mass += float(np.sum(ctx.mass(g)))

    def state(self):
        return {"launched": np.array([self.launched]),
                "launched_mass": np.array([self.launched_mass])}

    def restore(self, d):
        if "launched" in d:
            self.launched = int(d["launched"][0])
            self.launched_mass = float(d["launched_mass"][0])
