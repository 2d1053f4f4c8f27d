"""Shock problems: a general Riemann problem (Sod and any left/right state), the Sedov blast and the
Noh implosion."""
from __future__ import annotations

import numpy as np

from galsph import kernels
from galsph.config import Key, REQUIRED
from galsph.particles import Particles

from .lattice import LATTICES, block, support_radius

_STATE = {
    "rho": Key("float", REQUIRED, min=0.0, exclusive_min=True),
    "P": Key("float", REQUIRED, min=0.0, exclusive_min=True),
    "v": Key("float", 0.0),
}

RIEMANN_SCHEMA = {
    "problem": Key("str", "riemann"),
    "left": Key("table", REQUIRED, table=_STATE),
    "right": Key("table", REQUIRED, table=_STATE),
    "resolution": Key("int", REQUIRED, min=2, max=100000,
                      help="lattice cells per unit length in the denser state (cubic: particles "
                           "per unit length; bcc: two particles per cell)"),
    "lattice": Key("str", "auto", choices=("auto",) + LATTICES,
                   help="auto: bcc in 3D, cubic in 1D/2D"),
    "spacing": Key("str", "density", choices=("density", "equal"),
                   help="density: equal masses, spacing set by the density; "
                        "equal: one lattice spacing on both sides, masses set by the density"),
}

SEDOV_SCHEMA = {
    "problem": Key("str", "sedov"),
    "energy": Key("float", REQUIRED, min=0.0, exclusive_min=True),
    "rho": Key("float", 1.0, min=0.0, exclusive_min=True),
    "P": Key("float", 1e-6, min=0.0, exclusive_min=True, help="background pressure"),
    "resolution": Key("int", REQUIRED, min=2, max=100000),
    "lattice": Key("str", "auto", choices=("auto",) + LATTICES),
    "inject_ngb": Key("float", 0.0, min=0.0,
                      help="kernel neighbour number of the energy deposit (0 = [hydro] n_ngb)"),
}

NOH_SCHEMA = {
    "problem": Key("str", "noh"),
    "rho": Key("float", 1.0, min=0.0, exclusive_min=True),
    "P": Key("float", 1e-6, min=0.0, exclusive_min=True, help="pressure of the cold inflow"),
    "v": Key("float", 1.0, min=0.0, exclusive_min=True, help="inflow speed towards the centre"),
    "radius": Key("float", 0.0, min=0.0,
                  help="keep the particles within this distance of the centre (0 = whole box)"),
    "resolution": Key("int", REQUIRED, min=2, max=100000, help="lattice cells per unit length"),
    "lattice": Key("str", "auto", choices=("auto",) + LATTICES),
}


def lattice_kind(params, dim):
    """The lattice to use: 'auto' is bcc in 3D (a simple cubic lattice in a quasi-1D expansion
    keeps its transverse sheets, whose spacing grows as 1/rho while H grows only as rho^(-1/3),
    so the kernel ends up sampling too few sheets), cubic in 1D/2D."""
    kind = params["lattice"]
    if kind == "auto":
        kind = "bcc" if dim == 3 else "cubic"
    return kind


def make_riemann(params, ctx) -> Particles:
    """Left state in 0 <= x < Lx/2, right state in Lx/2 <= x < Lx (periodic: mirror at x = 0).

    The entropy is set from each state, A = P/rho^gamma, so that P-SPH's P_bar is smooth
    across the contact from the start."""
    dim, box = ctx["dim"], ctx["box"]
    gamma = ctx["gamma"]
    L, R = params["left"], params["right"]
    a_dense = 1.0 / params["resolution"]
    rho_max = max(L["rho"], R["rho"])
    half = 0.5 * box[0]
    pos, mass, vel, A, h = [], [], [], [], []
    for state, x0 in ((L, 0.0), (R, half)):
        if params["spacing"] == "density":
            a = a_dense * (rho_max / state["rho"]) ** (1.0 / dim)
        else:
            a = a_dense
        lo = np.zeros(3)
        hi = np.zeros(3)
        lo[0], hi[0] = x0, x0 + half
        for k in range(1, dim):
            hi[k] = box[k]
        pts, vol = block(lo, hi, a, dim, lattice_kind(params, dim))
        n = len(pts)
        pos.append(pts)
        mass.append(np.full(n, state["rho"] * vol))
        v = np.zeros((n, 3))
        v[:, 0] = state["v"]
        vel.append(v)
        A.append(np.full(n, state["P"] / state["rho"] ** gamma))
        h.append(np.full(n, support_radius(1.0 / vol, ctx["n_ngb"], dim)))
    parts = Particles.gas(np.concatenate(pos), np.concatenate(vel), np.concatenate(mass),
                          h=np.concatenate(h))
    parts.extra["A"] = np.concatenate(A)
    return parts


def make_sedov(params, ctx) -> Particles:
    """Uniform lattice; energy E deposited as u, kernel-weighted about the box centre."""
    dim, box = ctx["dim"], ctx["box"]
    gamma = ctx["gamma"]
    lo = np.zeros(3)
    hi = np.zeros(3)
    hi[:dim] = box[:dim]
    pts, vol = block(lo, hi, 1.0 / params["resolution"], dim, lattice_kind(params, dim))
    n = len(pts)
    m = params["rho"] * vol
    parts = Particles.gas(pts, np.zeros((n, 3)), np.full(n, m),
                          h=np.full(n, support_radius(1.0 / vol, ctx["n_ngb"], dim)))
    u = np.full(n, params["P"] / ((gamma - 1.0) * params["rho"]))
    n_inj = params["inject_ngb"] or ctx["n_ngb"]
    H = support_radius(1.0 / vol, n_inj, dim)
    centre = 0.5 * hi
    r = np.sqrt(np.sum((pts - centre) ** 2, axis=1))
    kid = kernels.KERNELS["cubic"]
    w = kernels.kernel_values(r, H, kid, dim, kernels.sigma(kid, dim))[0]
    if w.sum() <= 0.0:
        raise ValueError(f"inject_ngb = {n_inj:g}: too small, no particle within the deposit "
                         f"radius {H:.3g}")
    u += params["energy"] * w / (m * w.sum())
    parts.extra["u"] = u
    return parts


def make_noh(params, ctx) -> Particles:
    """Uniform lattice streaming at speed v towards the box centre (v = -v r_hat), optionally cut
    to a sphere of `radius`; entropy A = P / rho^gamma."""
    dim, box = ctx["dim"], ctx["box"]
    lo = np.zeros(3)
    hi = np.zeros(3)
    hi[:dim] = box[:dim]
    pts, vol = block(lo, hi, 1.0 / params["resolution"], dim, lattice_kind(params, dim))
    d = pts - 0.5 * hi
    r = np.sqrt(np.sum(d ** 2, axis=1))
    if params["radius"] > 0:
        keep = r < params["radius"]
        if not np.any(keep):
            raise ValueError(f"radius = {params['radius']:g}: no particle inside")
        pts, d, r = pts[keep], d[keep], r[keep]
    n = len(pts)
    vel = -params["v"] * d / np.where(r > 0, r, 1.0)[:, None]
    parts = Particles.gas(pts, vel, np.full(n, params["rho"] * vol),
                          h=np.full(n, support_radius(1.0 / vol, ctx["n_ngb"], dim)))
    parts.extra["A"] = np.full(n, params["P"] / params["rho"] ** ctx["gamma"])
    return parts
