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
