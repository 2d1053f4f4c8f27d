"""Star formation (`[star_formation]`, its keys in SCHEMA; galaxy_physics.md §E.1, §E.2).

`model = "sh03"`: the effective multiphase model of Springel & Hernquist (2003, SH03).  Gas of
physical density rho >= rho_th (and, comoving, rho_c >= crit_overdensity Omega_b rho_crit,0) is
a mix of cold clouds (T_c) and a hot phase heated by supernovae, in self-regulated equilibrium:

    t_* = t_0* (rho/rho_th)^(-1/2),   A_evp = A_0 (rho/rho_th)^(-4/5)
    u_h = u_SN/(1 + A_evp) + u_c,     y = t_*/t_cool(rho, u_h) * u_h/(beta u_SN - (1-beta) u_c)
    x = 1 + 1/(2y) - sqrt(1/y + 1/(4y^2))   (the cold fraction: x/(1-x)^2 = y)
    SFR = (1-beta) x m / t_*,         u_eff = (1-x) u_h + x u_c

with u_SN = k T_SN/((gamma-1) mu_ion m_H) and u_c = k T_c/((gamma-1) mu_neu m_H).  The gas
relaxes to the effective equation of state, u -> u_eff + (u_0 - u_eff) exp(-dt/t_relax),
t_relax = t_* (1-x)/(x beta (1 + A_evp)) (shortened to the cooling time of gas hotter than
u_eff), entering the scheme as a rate over the step; the cooling module leaves these rows to
it.  With density_threshold = 0, rho_th is SH03's self-consistent value (the effective EOS
starts at 10^4 K): x_th = (u_SN/A_0 - u_4)/(u_SN/A_0 - u_c) and
rho_th = x_th/(1-x_th)^2 (beta u_SN - (1-beta) u_c)/(t_0* Lambda/rho^2) (logged at start).

`model = "schmidt"`: SFR = eps_ff m/t_ff, t_ff = sqrt(3 pi/(32 G rho)), for rho >= rho_th and
T <= max_temperature (no effective EOS); a Jeans pressure floor
P >= (N_J/gamma) G H^2 rho^2 (H the kernel support) keeps dense gas from fragmenting below
the resolution.

Stars are stochastic (SH03 §5; Springel 2003): in a step dt a gas particle of mass m forms a
star with probability p = (m/m_*)(1 - exp(-SFR dt/m)), m_* = m_gas,0/generations (m_gas,0 the
mean gas mass at the start); a particle of m >= 1.1 m_* spawns a star of mass m_*, a lighter
one is converted whole.  The draws are keyed on (seed, step, particle id), so that results do
not depend on the thread count or a restart.  Metals by instantaneous recycling:
Z += yield (1 - exp(-SFR dt/m)); a star takes its parent's Z and the formation time (the scale
factor in comoving runs, the time otherwise).  Decoupled gas (winds) forms no stars.
A module of the galsph.coupling protocol.
"""
from __future__ import annotations

import numpy as np

from galsph import units
from galsph.config import Key
from galsph.coupling import Field, Module

from .cooling import M_H, X_H

NAME = "star_formation"
SCHEMA = {
    "model": Key("str", "none", choices=("none", "sh03", "schmidt"),
                 help='"sh03": Springel & Hernquist 2003 multiphase; "schmidt": eps_ff per '
                      "free-fall time above a threshold"),
    "density_threshold": Key("float", 0.0, min=0.0,
                             help="n_H threshold (cm^-3); sh03: 0 = the self-consistent value"),
    "crit_overdensity": Key("float", 57.7, min=0.0,
                            help="comoving runs: also rho_c >= this Omega_b rho_crit,0"),
    "sfr_timescale": Key("float", 2.1, min=0.0, exclusive_min=True,
                         help="sh03: t_0* at the threshold (Gyr)"),
    "factor_sn": Key("float", 0.1, min=0.0, max=1.0, exclusive_min=True,
                     help="sh03: beta, the mass fraction of massive stars (instant SNe)"),
    "factor_evp": Key("float", 1000.0, min=0.0, exclusive_min=True,
                      help="sh03: A_0, the cloud evaporation efficiency"),
    "temp_sn": Key("float", 1e8, min=0.0, exclusive_min=True, help="sh03: T_SN (K)"),
    "temp_clouds": Key("float", 1000.0, min=0.0, exclusive_min=True, help="sh03: T_c (K)"),
    "efficiency": Key("float", 0.01, min=0.0, max=1.0, exclusive_min=True,
                      help="schmidt: eps_ff, stars formed per free-fall time"),
    "max_temperature": Key("float", 3e4, min=0.0, exclusive_min=True,
                           help="schmidt: only gas colder than this (K)"),
    "jeans_floor": Key("float", 4.0, min=0.0,
                       help="schmidt: N_J of the pressure floor (N_J/gamma) G H^2 rho^2 (0: off)"),
    "generations": Key("int", 2, min=1, max=64,
                       help="stars per gas particle: m_* = m_gas,0 / generations"),
    "metal_yield": Key("float", 0.02, min=0.0, max=1.0,
                       help="metal mass returned per unit mass turned into stars"),
    "initial_metallicity": Key("float", 0.0, min=0.0, max=1.0,
                               help="Z (mass fraction) of the gas at the start"),
}

SH03, SCHMIDT = "sh03", "schmidt"
STREAM = 1                          # keyed random stream of the star-formation draws
MU_ION = 4.0 / (3.0 + 5.0 * X_H)    # fully ionised H + He
MU_NEUTRAL = 4.0 / (1.0 + 3.0 * X_H)
YEAR_CGS = 365.25 * 86400.0
GYR_CGS = 1e9 * YEAR_CGS


def multiphase(rho, rho_th, t0, A0, beta, u_SN, u_c, t_cool_of):
    """SH03 equilibrium at physical densities rho >= rho_th (arrays):
    (t_*, A_evp, u_h, x, u_eff, t_relax); t_cool_of(rho, u_h) is the hot phase's cooling time
    (inf where it heats: then x = 0)."""
    q = rho / rho_th
    t_star = t0 / np.sqrt(q)
    A_evp = A0 * q ** -0.8
    u_h = u_SN / (1.0 + A_evp) + u_c
    t_cool = t_cool_of(rho, u_h)
    with np.errstate(divide="ignore", invalid="ignore"):
        y = t_star / t_cool * u_h / (beta * u_SN - (1.0 - beta) * u_c)
        x = np.where(y > 0, 1.0 + 1.0 / (2.0 * y) - np.sqrt(1.0 / y + 1.0 / (4.0 * y * y)), 0.0)
        t_relax = np.where(x > 0, t_star * (1.0 - x) / (x * beta * (1.0 + A_evp)), np.inf)
    u_eff = (1.0 - x) * u_h + x * u_c
    return t_star, A_evp, u_h, x, u_eff, t_relax


class StarFormation(Module):
    """SH03 or a Schmidt law with stochastic star particles (module docstring)."""
    NAME, SCHEMA = NAME, SCHEMA
    FIELDS = {
        "StarFormationRate": Field(np.float64, (), "StarFormationRate"),      # Msun/yr
        "Metallicity": Field(np.float64, (), "Metallicity", ptypes=(0, 4)),
        "StellarFormationTime": Field(np.float64, (), "StellarFormationTime", ptypes=(4,)),
        "sfr": Field(np.float64, ()),         # code units, of the last rate
        "on_eos": Field(np.bool_, ()),        # sh03: on the effective EOS at the last rate
    }

    def __init__(self, model, *, n_th, crit_overdensity=57.7, sfr_timescale=2.1,
                 factor_sn=0.1, factor_evp=1000.0, temp_sn=1e8, temp_clouds=1000.0,
                 efficiency=0.01, max_temperature=3e4, jeans_floor=4.0, generations=2,
                 metal_yield=0.02, initial_metallicity=0.0, gamma=5.0 / 3.0, G=units.G_CODE,
                 comoving=False, hubble=1.0, omega_b=0.0, cooling=None):
        self.model = model
        self.h = float(hubble)                  # code units carry h in comoving runs
        self.gamma = float(gamma)
        self.G = float(G)
        self.comoving = bool(comoving)
        self.beta, self.A0 = float(factor_sn), float(factor_evp)
        self.t0 = sfr_timescale * GYR_CGS / self._t_unit
        self.u_SN = units.u_from_temperature(temp_sn, MU_ION, gamma)
        self.u_c = units.u_from_temperature(temp_clouds, MU_NEUTRAL, gamma)
        self.eps_ff, self.T_max = float(efficiency), float(max_temperature)
        self.N_J = float(jeans_floor)
        self.generations = int(generations)
        self.metal_yield, self.Z0 = float(metal_yield), float(initial_metallicity)
        self.cooling = cooling
        self.m_star = 0.0                       # set from the gas at the first call (state)
        rho_crit0 = 3.0 * 0.1 ** 2 / (8.0 * np.pi * self.G)   # H_0 = 100 h km/s/Mpc
        self.rho_c_min = crit_overdensity * omega_b * rho_crit0 if comoving else 0.0
        if model == SH03:
            if cooling is None:
                raise ValueError('model = "sh03": needs [cooling] on = true (the hot phase '
                                 "cools with the cooling module's rates)")
            self.rho_th = self.rho_from_n_H(n_th) if n_th > 0 else self.threshold()
        else:
            if n_th <= 0:
                raise ValueError('density_threshold = 0: model = "schmidt" needs a threshold '
                                 "n_H > 0 (cm^-3)")
            self.rho_th = self.rho_from_n_H(n_th)
        if model == SH03:
            cooling.handover = self.on_effective_eos
        elif cooling is not None and self.N_J > 0:
            cooling.floor = self.jeans_u

    @classmethod
    def from_config(cls, section, setup):
        if section["model"] == "none":
            return None
        if setup["dim"] != 3:
            raise ValueError(f"model = \"{section['model']}\": needs [simulation] dimensions = 3")
        cos = setup.get("cosmology") or {}
        kw = {k: section[k] for k in SCHEMA if k not in ("model", "density_threshold")}
        return cls(section["model"], n_th=section["density_threshold"], gamma=setup["gamma"],
                   G=setup["G_physical"], comoving=setup.get("comoving", False),
                   hubble=cos.get("HubbleParam", 1.0), omega_b=cos.get("OmegaBaryon", 0.0),
                   cooling=(setup.get("modules") or {}).get("cooling"), **kw)

    # -- units and the model ------------------------------------------------------------------
    @property
    def _t_unit(self):
        return units.UNIT_TIME_CGS / self.h     # s per code time unit

    def rho_from_n_H(self, n_H):
        """Physical code density of gas with n_H (cm^-3)."""
        return n_H * M_H / X_H / (units.UNIT_DENSITY_CGS * self.h ** 2)

    def n_H(self, rho):
        return X_H * np.asarray(rho) * units.UNIT_DENSITY_CGS * self.h ** 2 / M_H

    def t_cool(self, rho, u):
        """Cooling time u/|du/dt| of gas at (rho, u) by the cooling module's network at the
        module's redshift (inf where it heats)."""
        rho, u = np.broadcast_arrays(np.asarray(rho, float), np.asarray(u, float))
        rho, u = np.ascontiguousarray(rho).ravel(), np.ascontiguousarray(u).ravel()
        _, _, _, _, dudt = self.cooling.solve(u, rho, np.zeros(len(u)), np.ones(len(u)),
                                              self._z)
        with np.errstate(divide="ignore"):
            return np.where(dudt < 0, u / np.abs(dudt), np.inf)

    _z = 0.0

    def threshold(self):
        """SH03's self-consistent rho_th (physical code units): at z = 0 without a UV
        background, where x(rho_th) makes u_eff = u(10^4 K, ionised)."""
        from .cooling import Cooling
        c = Cooling(None, gamma=self.gamma, hubble=self.h)
        u_h = self.u_SN / self.A0
        u_4 = units.u_from_temperature(1e4, MU_ION, self.gamma)
        x_th = (u_h - u_4) / (u_h - self.u_c)
        rho = 1e6 * 3.0 * 0.1 ** 2 / (8.0 * np.pi * self.G)     # t_cool ∝ 1/rho here
        _, _, _, _, dudt = c.solve(np.array([u_h]), np.array([rho]), np.zeros(1), np.ones(1), 0.0)
        lam = -float(dudt[0]) / rho                              # Lambda/rho^2 = u_h/(t_cool rho)
        return x_th / (1.0 - x_th) ** 2 * (self.beta * self.u_SN - (1.0 - self.beta) * self.u_c) \
            / (self.t0 * lam)

    def equilibrium(self, rho):
        """(t_*, A_evp, u_h, x, u_eff, t_relax) of SH03 at physical densities rho >= rho_th."""
        return multiphase(np.asarray(rho, float), self.rho_th, self.t0, self.A0, self.beta,
                          self.u_SN, self.u_c, self.t_cool)

    def log_lines(self):
        if self.model == SH03:
            rho = self.rho_th * np.logspace(0, 4, 81)
            P = rho * self.equilibrium(rho)[4]
            n_eff = np.diff(np.log(P)) / np.diff(np.log(rho))
            soft = rho[1:][n_eff < 4.0 / 3.0]
            runaway = f"{float(self.n_H(soft[0])):.3g}" if len(soft) else "none below 1e4 n_th"
            return [f"SH03: threshold n_H = {float(self.n_H(self.rho_th)):.4g} cm^-3, "
                    f"t_0* = {self.t0 * self._t_unit / GYR_CGS:g} Gyr; effective EOS softer "
                    f"than 4/3 from n_H = {runaway} cm^-3"]
        return [f"Schmidt law: n_H >= {float(self.n_H(self.rho_th)):.4g} cm^-3, "
                f"T <= {self.T_max:g} K, eps_ff = {self.eps_ff:g}"]

    # -- the rows ------------------------------------------------------------------------------
    def _eligible(self, ctx, rows):
        """The gas rows above the thresholds that are not decoupled, and their physical rho."""
        g = rows[(ctx.ptype(rows) == 0) & ~ctx.decoupled(rows)]
        rho = ctx.rho(g)
        ok = rho >= self.rho_th
        if self.comoving:
            ok &= rho * ctx.a ** 3 >= self.rho_c_min
        return g, rho, ok

    def on_effective_eos(self, ctx, rows):
        """True where the row's thermal energy follows SH03's effective EOS, not the cooling
        (the cooling module asks)."""
        g, _, ok = self._eligible(ctx, rows)
        return np.isin(rows, g[ok])

    def _start(self, ctx):
        if self.m_star <= 0:
            rows = np.arange(ctx.n)
            gas = rows[ctx.ptype(rows) == 0]
            self.m_star = float(np.mean(ctx.mass(gas))) / self.generations if len(gas) else 0.0
            ctx.own("Metallicity")[gas] = self.Z0

    def rates(self, ctx, rows):
        """SFR of the eligible gas; sh03: du/dt relaxing u to u_eff over ctx.dt; schmidt: the
        Jeans floor on top of the other modules' rates."""
        self._start(ctx)
        sfr = ctx.own("sfr")
        sfr[rows] = 0.0
        g, rho, ok = self._eligible(ctx, rows)
        if self.model == SH03:
            self._z = ctx.z if self.comoving else self.cooling.redshift
            ctx.own("on_eos")[rows] = False
            sf, rho = g[ok], rho[ok]
            if len(sf):
                t_star, A_evp, u_h, x, u_eff, t_relax = self.equilibrium(rho)
                u0 = ctx.u_begin(sf)
                hot = u0 > u_eff
                if np.any(hot):
                    t_relax[hot] = np.minimum(t_relax[hot], self.t_cool(rho[hot], u0[hot]))
                dt = ctx.dt[sf]
                with np.errstate(divide="ignore", invalid="ignore"):
                    u1 = u_eff + (u0 - u_eff) * np.exp(-dt / t_relax)
                    ctx.du_dt[sf] += np.where(dt > 0, (u1 - u0) / np.where(dt > 0, dt, 1.0),
                                              (u_eff - u0) / t_relax)
                sfr[sf] = (1.0 - self.beta) * x * ctx.mass(sf) / t_star
                ctx.own("on_eos")[sf] = True
        else:
            if len(g):
                T = ctx.temperature(g, MU_NEUTRAL)
                sf = ok & (T <= self.T_max)
                t_ff = np.sqrt(3.0 * np.pi / (32.0 * self.G * rho[sf]))
                sfr[g[sf]] = self.eps_ff * ctx.mass(g[sf]) / t_ff
                if self.N_J > 0 and self.cooling is None:
                    self._jeans_floor(ctx, g)
        ctx.own("StarFormationRate")[rows] = sfr[rows] * self._msun_per_year

    def jeans_u(self, ctx, rows):
        """u_J = P_J/((gamma-1) rho), P_J = (N_J/gamma) G H^2 rho^2 (H, rho physical) of the gas
        rows: the floor of their thermal energy (the cooling module's, when it is on)."""
        return self.N_J / self.gamma * self.G * ctx.support(rows) ** 2 * ctx.rho(rows) / (
            self.gamma - 1.0)

    def _jeans_floor(self, ctx, g):
        """Without cooling: du/dt so that u at the end of the step is >= u_J."""
        u_J = self.jeans_u(ctx, g)
        dt = ctx.dt[g]
        u_end = ctx.u_begin(g) + ctx.du_dt[g] * dt
        low = (u_end < u_J) & (dt > 0)
        ctx.du_dt[g[low]] += (u_J[low] - u_end[low]) / dt[low]

    @property
    def _msun_per_year(self):
        """Code SFR (1e10 Msun/h per code time) to Msun/yr (h cancels)."""
        return 1e10 * YEAR_CGS / units.UNIT_TIME_CGS

    def events(self, ctx, rows):
        """Stars from the gas rows that just completed a step of length ctx.dt, at the SFR of
        the step's rates; the metals of the stars formed go back into the gas."""
        g = rows[(ctx.ptype(rows) == 0) & ~ctx.decoupled(rows)]
        sfr = ctx.field("sfr", g)
        g, sfr = g[sfr > 0], sfr[sfr > 0]
        self.drawn = (g[:0], np.zeros(0))
        self.converted_mask = np.zeros(0, np.bool_)
        if not len(g) or self.m_star <= 0:
            return
        m = ctx.mass(g)
        f = -np.expm1(-sfr * ctx.dt[g] / m)              # the mass fraction turned into stars
        Z = ctx.own("Metallicity")
        Z[g] += self.metal_yield * f
        p = m / self.m_star * f
        hit = ctx.random(g, STREAM) < p
        born = ctx.a if self.comoving else ctx.time
        whole = hit & (m < 1.1 * self.m_star)
        part = hit & ~whole
        self.drawn, self.converted_mask = (g, f), whole     # for the winds: who may launch
        conv = g[whole]
        ctx.own("StellarFormationTime")[conv] = born
        ctx.own("sfr")[conv] = 0.0
        ctx.own("StarFormationRate")[conv] = 0.0
        ctx.convert(conv, 4)
        parents = g[part]
        left = 1.0 - self.m_star / m[part]           # the rate is per unit mass: the parent keeps
        for name in ("sfr", "StarFormationRate"):    # the share of its remaining mass
            ctx.own(name)[parents] *= left
        ctx.spawn(parents, np.full(len(parents), self.m_star), 4,
                  {"StellarFormationTime": np.full(len(parents), born),
                   "Metallicity": Z[parents].copy(), "sfr": np.zeros(len(parents)),
                   "StarFormationRate": np.zeros(len(parents))})
        self.formed += float(np.sum(m[whole])) + self.m_star * len(parents)

    formed = 0.0
    drawn = (np.zeros(0, np.int64), np.zeros(0))    # the last events' star-forming rows and f
    converted_mask = np.zeros(0, np.bool_)          # ... and which of them became stars

    def state(self):
        return {"m_star": np.array([self.m_star]), "formed": np.array([self.formed])}

    def restore(self, d):
        if "m_star" in d:
            self.m_star = float(d["m_star"][0])
            self.formed = float(d["formed"][0])
