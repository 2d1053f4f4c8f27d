"""The blob test (cloud in a wind; Agertz et al. 2007; psph.md §5.3, SWIFT BlobTest_3D): a
uniform cloud of density chi rho_a in pressure equilibrium with an ambient medium that streams
past it at Mach `mach`, equal-mass particles (the cloud lattice chi^(1/3) times finer).
"""
from __future__ import annotations

import numpy as np

from galsph.config import Key
from galsph.particles import Particles

from .lattice import LATTICES, block, support_radius

_POS = {"min": 0.0, "exclusive_min": True}

BLOB_SCHEMA = {
    "problem": Key("str", "blob"),
    "rho": Key("float", 1.0, **_POS, help="ambient density"),
    "chi": Key("float", 10.0, min=1.0, help="cloud / ambient density"),
    "mach": Key("float", 2.7, **_POS, help="wind speed / ambient sound speed"),
    "v_wind": Key("float", 1.0, **_POS, help="ambient velocity along +x (the cloud is at rest)"),
    "radius": Key("float", 0.1, **_POS),
    "centre": Key("floats", [0.5, 0.5, 0.5], length=(3,)),
    "resolution": Key("int", 32, min=4, max=100000, help="ambient lattice cells per unit length"),
    "lattice": Key("str", "bcc", choices=LATTICES,
                   help="glass: one particle per cell of the resolution (bcc: two)"),
}


def blob_state(params, gamma):
    """(P, u_ambient, u_cloud): c_a = v_wind / mach, P = rho c_a^2 / gamma, u = P/((gamma-1) rho)."""
    c = params["v_wind"] / params["mach"]
    P = params["rho"] * c ** 2 / gamma
    u_a = P / ((gamma - 1.0) * params["rho"])
    return P, u_a, u_a / params["chi"]


def make_blob(params, ctx) -> Particles:
    if ctx["dim"] != 3:
        raise ValueError('problem = "blob" is three-dimensional: set [simulation] dimensions = 3')
    box = np.asarray(ctx["box"], dtype=np.float64)
    kind = params["lattice"]
    a = 1.0 / params["resolution"]
    ambient, vol_a = block(np.zeros(3), box, a, 3, kind)
    c = np.asarray(params["centre"], dtype=np.float64)
    R = params["radius"]
    inside = np.sum((ambient - c) ** 2, axis=1) < R ** 2
    ambient = ambient[~inside]
    a_c = a / params["chi"] ** (1.0 / 3.0)
    n_side = max(2, int(np.ceil(2 * R / a_c)))
    cube, vol_c = block(c - 0.5 * n_side * a_c, c + 0.5 * n_side * a_c, a_c, 3, kind)
    cloud = cube[np.sum((cube - c) ** 2, axis=1) < R ** 2]
    if len(cloud) == 0:
        raise ValueError(f"radius = {R:g}: no cloud particle at resolution "
                         f"{params['resolution']}")
    pos = np.mod(np.concatenate([ambient, cloud]), box)
    rho_c = params["chi"] * params["rho"]
    mass = np.concatenate([np.full(len(ambient), params["rho"] * vol_a),
                           np.full(len(cloud), rho_c * vol_c)])
    vel = np.zeros_like(pos)
    vel[: len(ambient), 0] = params["v_wind"]
    rho = np.concatenate([np.full(len(ambient), params["rho"]), np.full(len(cloud), rho_c)])
    P, _, _ = blob_state(params, ctx["gamma"])
    parts = Particles.gas(pos, vel, mass, h=support_radius(rho / mass, ctx["n_ngb"], 3))
    parts.extra["A"] = P / rho ** ctx["gamma"]
    return parts
