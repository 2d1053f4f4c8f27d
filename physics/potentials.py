"""Static external potentials (`[potential]`, its keys in SCHEMA): a softened point mass, a
Hernquist or an NFW halo and a Miyamoto-Nagai disk (galaxy_physics.md §F.2).

A module of the galsph.coupling protocol: `rates` adds g(x) = -grad Phi to the external
accelerations of the rows (every type), `timestep` limits dt to `timestep_fraction` of the local
orbital time 2 pi sqrt(r/|g|) (SWIFT's `timestep_mult`), `potential_energy` is sum m Phi for
energy.csv, and `circular_velocity` serves disk initial conditions.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from galsph.config import Key
from galsph.coupling import Module

NAME = "potential"
SCHEMA = {
    "type": Key("str", "none", choices=("none", "point_mass", "hernquist", "nfw",
                                        "miyamoto_nagai")),
    "M": Key("float", 1.0, min=0.0, exclusive_min=True,
             help="mass (code units); nfw: 4 pi rho_0 a^3"),
    "G": Key("float", 0.0, min=0.0, help="gravitational constant; 0 = the physical value"),
    "softening": Key("float", 0.0, min=0.0, help="point_mass: Plummer softening length"),
    "a": Key("float", 1.0, min=0.0, exclusive_min=True,
             help="hernquist, nfw: scale radius; miyamoto_nagai: radial scale"),
    "b": Key("float", 0.1, min=0.0, exclusive_min=True, help="miyamoto_nagai: vertical scale"),
    "centre": Key("floats", [], help="position of the centre (default: the box centre)"),
    "timestep_fraction": Key("float", 0.01, min=0.0, max=1.0, exclusive_min=True,
                             help="dt <= this fraction of the local orbital period"),
}

POINT_MASS, HERNQUIST, NFW, MIYAMOTO_NAGAI = 0, 1, 2, 3
KINDS = {"point_mass": POINT_MASS, "hernquist": HERNQUIST, "nfw": NFW,
         "miyamoto_nagai": MIYAMOTO_NAGAI}


@njit(cache=True, parallel=True)
def _field(pos, idx, centre, kind, GM, eps, a, b, acc, phi):
    """Point mass: Phi = -GM / sqrt(r^2 + eps^2); Hernquist: Phi = -GM / (r + a);
    NFW: Phi = -GM ln(1 + r/a) / r; Miyamoto-Nagai: Phi = -GM / sqrt(R^2 + (a + sqrt(z^2 +
    b^2))^2); g = -grad Phi, written at rows idx of acc (added) and phi (set)."""
    for n in prange(idx.shape[0]):
        i = idx[n]
        dx = pos[i, 0] - centre[0]
        dy = pos[i, 1] - centre[1]
        dz = pos[i, 2] - centre[2]
        r2 = dx * dx + dy * dy + dz * dz
        fz = 1.0
        if kind == POINT_MASS:
            s2 = r2 + eps * eps
            inv = 1.0 / np.sqrt(s2)
            f = -GM * inv * inv * inv
            phi[i] = -GM * inv
        elif kind == HERNQUIST:
            r = np.sqrt(r2)
            f = -GM / (r * (r + a) ** 2) if r > 0.0 else 0.0
            phi[i] = -GM / (r + a)
        elif kind == NFW:
            r = np.sqrt(r2)
            if r > 1e-6 * a:
                f = -GM * (np.log1p(r / a) - r / (r + a)) / (r * r2)
                phi[i] = -GM * np.log1p(r / a) / r
            else:                       # the centre: g -> 0 as r, Phi -> -GM/a
                f = -0.5 * GM / a ** 3
                phi[i] = -GM / a
        else:
            zb = np.sqrt(dz * dz + b * b)
            D2 = dx * dx + dy * dy + (a + zb) ** 2
            inv3 = 1.0 / (D2 * np.sqrt(D2))
            f = -GM * inv3
            fz = (a + zb) / zb
            phi[i] = -GM / np.sqrt(D2)
        acc[i, 0] += f * dx
        acc[i, 1] += f * dy
        acc[i, 2] += f * fz * dz


class ExternalPotential(Module):
    def __init__(self, kind, GM, centre, softening=0.0, a=1.0, timestep_fraction=0.01, b=0.1):
        self.kind = KINDS[kind]
        self.GM = float(GM)
        self.centre = np.asarray(centre, dtype=np.float64)
        self.eps = float(softening)
        self.a, self.b = float(a), float(b)
        self.fraction = float(timestep_fraction)

    def field(self, pos, idx=None):
        """(g[N, 3], Phi[N]) at the rows idx of pos (all rows by default; others zero)."""
        idx = np.arange(len(pos)) if idx is None else np.asarray(idx, dtype=np.int64)
        g = np.zeros((len(pos), 3))
        phi = np.zeros(len(pos))
        _field(pos, idx, self.centre, self.kind, self.GM, self.eps, self.a, self.b, g, phi)
        return g, phi

    def circular_velocity(self, r):
        """V_c(r) = sqrt(r |g(r)|) in the plane."""
        r = np.asarray(r, dtype=np.float64)
        if self.kind == POINT_MASS:
            return np.sqrt(self.GM * r ** 2 / (r ** 2 + self.eps ** 2) ** 1.5)
        if self.kind == NFW:
            x = r / self.a
            return np.sqrt(self.GM * (np.log1p(x) - x / (1.0 + x)) / r)
        if self.kind == MIYAMOTO_NAGAI:
            return np.sqrt(self.GM * r ** 2 / (r ** 2 + (self.a + self.b) ** 2) ** 1.5)
        return np.sqrt(self.GM * r) / (r + self.a)

    # -- galsph.coupling protocol ----------------------------------------------------------------
    NAME, SCHEMA, FIELDS = NAME, SCHEMA, {}

    @classmethod
    def from_config(cls, section, setup):
        """The configured potential, or None for type = "none"."""
        if section["type"] == "none":
            return None
        if setup.get("comoving"):
            raise ValueError(f"type = \"{section['type']}\": a static potential needs a run in "
                             "physical time ([cosmology] on = false)")
        if section["centre"] and len(section["centre"]) != setup["dim"]:
            raise ValueError(f"centre = {section['centre']}: must have one entry per dimension "
                             f"(dimensions = {setup['dim']})")
        centre = np.zeros(3)
        if section["centre"]:
            centre[:len(section["centre"])] = section["centre"]
        else:
            centre[:] = 0.5 * np.asarray(setup["box"])
        G = section["G"] or setup["G_physical"]
        return cls(section["type"], G * section["M"], centre, section["softening"], section["a"],
                   section["timestep_fraction"], section["b"])

    def timestep(self, ctx, rows):
        """dt = fraction * 2 pi sqrt(r_s / |g|), r_s = sqrt(r^2 + eps^2) (orbital period)."""
        pos = ctx.positions(rows)
        g, _ = self.field(pos)
        r = np.sqrt(np.sum((pos - self.centre) ** 2, axis=1) + self.eps ** 2)
        with np.errstate(divide="ignore"):
            return self.fraction * 2.0 * np.pi * np.sqrt(r / np.linalg.norm(g, axis=1))

    def rates(self, ctx, rows):
        """acc_ext += g(x) of the rows."""
        g, _ = self.field(ctx.positions(rows))
        ctx.acc_ext[rows] += g

    def potential_energy(self, ctx):
        """sum_i m_i Phi(x_i) over every particle."""
        rows = np.arange(ctx.n)
        return float(np.sum(ctx.mass(rows) * self.field(ctx.positions(rows))[1]))
