"""The background cosmology of comoving runs: a(t), H(a) and the step integrals (galaxy_physics.md
§A.2), from an astropy.cosmology model; runs in physical time
have no service (the integrator's step factors are then the plain Δt).

With x = ln a the timeline variable of a comoving run, a step from x0 to x1 needs

    K_p(x0, x1) = ∫ dt / a^p = ∫_{x0}^{x1} dx / (a^p H(a)),     H(a) = H0 E(a),

for the exponents p of `galsph.timestep.kick_powers` (time, drift, gravity kick, hydro kick,
entropy kick, external kick; integrator.py derives them).  Each K_p is integrated once on a
uniform grid in x (8-point Gauss-Legendre per interval, exact to round-off for this smooth
integrand) and interpolated by cubic Hermite polynomials with the exact integrand as the
derivative (`galsph.timestep.table_value`, the same code the step's kernels run; relative error
~ (Δx)^4 / 384, below 1e-12 with the default 4096 points).

H0 is in code units: 0.1 (km/s)/(kpc/h) in the GADGET unit system with lengths in kpc/h.
The `[cosmology]` section (SCHEMA) is GADGET's: Omega0, OmegaLambda, OmegaBaryon, HubbleParam,
the span as a_begin/a_end or z_begin/z_end.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from galsph.config import Key
from galsph.timestep import kick_powers, table_value

T_CMB = 2.7255          # K (Fixsen 2009), for the radiation density when radiation is on
H0_CODE = 0.1           # 100 h km/s/Mpc in (km/s)/(kpc/h)

NAME = "cosmology"
SCHEMA = {
    "on": Key("bool", False, help="comoving integration (the timeline runs in ln a)"),
    "Omega0": Key("float", 0.3111, min=0.0, max=10.0, help="matter density parameter"),
    "OmegaLambda": Key("float", 0.6889, min=-10.0, max=10.0,
                       help="cosmological constant (Omega_k = 1 - Omega0 - OmegaLambda"
                            " - Omega_r)"),
    "OmegaBaryon": Key("float", 0.0490, min=0.0, max=10.0, help="baryon density parameter"),
    "HubbleParam": Key("float", 0.6766, min=0.0, max=10.0, exclusive_min=True,
                       help="h = H0 / (100 km/s/Mpc); lengths are in kpc/h"),
    "radiation": Key("bool", False, help="photons and massless neutrinos of T_CMB = 2.7255 K"),
    "a_begin": Key("float", 0.0, min=0.0, max=1e3, help="start scale factor (or z_begin)"),
    "z_begin": Key("float", 0.0, min=0.0, max=1e9, help="start redshift (or a_begin)"),
    "a_end": Key("float", 0.0, min=0.0, max=1e3, help="end scale factor (0: from z_end)"),
    "z_end": Key("float", 0.0, min=-0.999999, max=1e9, help="end redshift (if a_end = 0)"),
}


def span(section) -> tuple[float, float]:
    """(a_begin, a_end) of an on [cosmology] section; ValueError "key = value: must be ..."."""
    a0, z0, a1, z1 = (section[k] for k in ("a_begin", "z_begin", "a_end", "z_end"))
    if (a0 > 0) == (z0 > 0):
        raise ValueError(f"a_begin = {a0:g}, z_begin = {z0:g}: give exactly one of them (> 0)")
    if a1 > 0 and z1 != 0:
        raise ValueError(f"a_end = {a1:g}, z_end = {z1:g}: give at most one of them")
    a_begin = a0 if a0 > 0 else 1.0 / (1.0 + z0)
    a_end = a1 if a1 > 0 else 1.0 / (1.0 + z1)
    if not a_end > a_begin:
        raise ValueError(f"a_end = {a_end:.6g} (z_end = {1 / a_end - 1:.6g}): must be later than "
                         f"the start a = {a_begin:.6g} (z = {1 / a_begin - 1:.6g})")
    return a_begin, a_end


def lambda_cdm(Omega0, OmegaLambda, OmegaBaryon, HubbleParam, radiation):
    """astropy's LambdaCDM for GADGET's parameters (imported here: astropy takes 2 s and
    100 MB, which a run in physical time need not pay)."""
    from astropy.cosmology import LambdaCDM
    return LambdaCDM(H0=100.0 * HubbleParam, Om0=Omega0, Ode0=OmegaLambda, Ob0=OmegaBaryon,
                     Tcmb0=T_CMB if radiation else 0.0)


def from_config(section, ctx):
    """The Comoving service of an on section (ctx: "gamma", "dim"), else None."""
    if not section["on"]:
        return None
    if ctx["dim"] != 3:
        raise ValueError(f"on = true: comoving integration needs [simulation] dimensions = 3 "
                         f"(not {ctx['dim']})")
    if section["OmegaBaryon"] > section["Omega0"]:
        raise ValueError(f"OmegaBaryon = {section['OmegaBaryon']:g}: must be <= Omega0 = "
                         f"{section['Omega0']:g}")
    a_begin, a_end = span(section)
    model = lambda_cdm(section["Omega0"], section["OmegaLambda"], section["OmegaBaryon"],
                       section["HubbleParam"], section["radiation"])
    with np.errstate(invalid="ignore"):
        E = model.efunc(1.0 / np.geomspace(a_begin, a_end, 64) - 1.0)
    if not np.all(np.isfinite(E) & (E > 0)):
        raise ValueError(f"Omega0 = {section['Omega0']:g}, OmegaLambda = "
                         f"{section['OmegaLambda']:g}: H(a) is not real between a_begin and "
                         "a_end (a bouncing universe)")
    return Comoving(model, H0_CODE, a_begin, a_end, kick_powers(ctx["gamma"]))


@njit(cache=True)
def _values(K, dK, x0, dx, row, x):
    out = np.empty(x.shape[0])
    for n in range(x.shape[0]):
        out[n] = table_value(K, dK, x0, dx, row, x[n])
    return out


class Comoving:
    """FLRW background with the step integrals K_p tabulated in x = ln a over [a_begin, a_end]."""

    comoving = True

    def __init__(self, model, H0, a_begin, a_end, powers=(0.0, 1.0, 2.0), n=4096):
        """model: an astropy LambdaCDM cosmology (its E(z) and density parameters); H0 in code
        units; powers: the exponents p of the table rows (`galsph.timestep.kick_powers`)."""
        if not 0.0 < a_begin < a_end:
            raise ValueError(f"a_begin = {a_begin:g}, a_end = {a_end:g}: need 0 < a_begin < a_end")
        self.model, self.H0 = model, float(H0)
        self.a_begin, self.a_end = float(a_begin), float(a_end)
        self.powers = tuple(float(p) for p in powers)
        grid = np.linspace(np.log(a_begin), np.log(a_end), n)
        self.x0, self.dx = float(grid[0]), float(grid[1] - grid[0])
        self.x_end = float(grid[-1])
        nodes, weights = np.polynomial.legendre.leggauss(8)
        half = 0.5 * self.dx
        xq = (0.5 * (grid[1:] + grid[:-1]))[:, None] + half * nodes
        Hq = self._H_of_x(xq)
        Hx = self._H_of_x(grid)
        self.K = np.empty((len(powers), n))
        self.dK = np.empty((len(powers), n))
        for r, p in enumerate(self.powers):
            steps = half * np.sum(weights / (np.exp(p * xq) * Hq), axis=1)
            self.K[r] = np.concatenate([[0.0], np.cumsum(steps)])
            self.dK[r] = 1.0 / (np.exp(p * grid) * Hx)
        self._time_row = self.powers.index(0.0) if 0.0 in self.powers else None

    @classmethod
    def from_parameters(cls, Omega0, OmegaLambda, OmegaBaryon, HubbleParam, H0, a_begin, a_end,
                        radiation=False, powers=(0.0, 1.0, 2.0), n=4096):
        """GADGET's parameters; radiation adds photons and massless neutrinos for T_CMB (and
        then Omega_k = 1 - Omega0 - OmegaLambda - Omega_r)."""
        model = lambda_cdm(Omega0, OmegaLambda, OmegaBaryon, HubbleParam, radiation)
        return cls(model, H0, a_begin, a_end, powers, n)

    @property
    def Omega_radiation(self) -> float:
        return float(self.model.Ogamma0 + self.model.Onu0)

    def _H_of_x(self, x):
        return self.H0 * self.model.efunc(np.exp(-np.asarray(x, dtype=float)) - 1.0)

    def _check(self, x):
        x = np.asarray(x, dtype=float)
        if np.any(x < self.x0 - 1e-12) or np.any(x > self.x_end + 1e-12):
            raise ValueError(f"ln a = {x} outside the table [{self.x0:.6g}, {self.x_end:.6g}]")
        return x

    def _table(self, row, x):
        x = self._check(x)
        flat = np.ascontiguousarray(np.atleast_1d(x).ravel(), dtype=np.float64)
        return _values(self.K, self.dK, self.x0, self.dx, row, flat).reshape(np.shape(x))

    def integral(self, p, x0, x1):
        """K_p(x0, x1) = ∫ dt / a^p between ln a = x0 and x1."""
        row = self.powers.index(float(p))
        return self._table(row, x1) - self._table(row, x0)

    def dx_of_dt(self, dt, x):
        """Timeline interval of a short physical time step dt at x: Δ ln a = H(a) dt."""
        return self.H(x) * dt

    def a(self, x):
        return np.exp(x)

    def H(self, x):
        """H(a) = H0 E(a) at ln a = x."""
        return self._H_of_x(self._check(x))

    def H_dot(self, x):
        """dH/dt = H dH/d ln a = H0^2 (dE^2/dx) / 2 with
        E^2 = Omega_r a^-4 + Omega_m a^-3 + Omega_k a^-2 + Omega_Lambda."""
        a = np.exp(self._check(x))
        m = self.model
        dE2 = -4.0 * self.Omega_radiation / a ** 4 - 3.0 * m.Om0 / a ** 3 - 2.0 * m.Ok0 / a ** 2
        return 0.5 * self.H0 ** 2 * dE2

    def time(self, x):
        """Physical time since a_begin at ln a = x."""
        return self._table(self._time_row, x)
