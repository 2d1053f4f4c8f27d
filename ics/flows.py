"""2D contact, shear and vortex problems of the P-SPH validation suite (psph.md §5.1, §5.2, §5.5):
the square (pressure blip), Kelvin-Helmholtz layers (SWIFT's growth-rate ramp, McNally et al.
2012, a sharp contact) and the Gresho-Chan vortex.  Every problem takes a bulk `velocity` for
the Galilean-invariance test.  Density contrasts are made with equal-mass particles: the dense
region is a finer lattice (rows whose spacing follows rho^(-1/2) for smooth profiles).  Also
`uniform` gas at rest in any dimension (the start of driven turbulence).
"""
from __future__ import annotations

import numpy as np

from galsph.config import Key
from galsph.particles import Particles

from .lattice import LATTICES, block, check_count, support_radius

_POS = {"min": 0.0, "exclusive_min": True}


def _boost(key_help="bulk velocity added to every particle (Galilean-invariance test)"):
    return Key("floats", [0.0, 0.0], length=(2,), help=key_help)


SQUARE_SCHEMA = {
    "problem": Key("str", "square"),
    "rho_in": Key("float", 4.0, **_POS, help="density of the square [0.25, 0.75]^2 (box units)"),
    "rho_out": Key("float", 1.0, **_POS),
    "P": Key("float", 2.5, **_POS),
    "resolution": Key("int", 64, min=4, max=100000, help="lattice cells per unit length outside"),
    "velocity": _boost(),
    "jitter": Key("float", 0.0, min=0.0, help="random displacements of this many lattice spacings "
                                              "(a round-off-sized perturbation for the "
                                              "Galilean-invariance reference)"),
}

KH_SCHEMA = {
    "problem": Key("str", "kelvin_helmholtz"),
    "profile": Key("str", "ramp", choices=("ramp", "mcnally", "sharp"),
                   help="ramp: SWIFT growth-rate set-up (v_x linear across 2 width); mcnally: "
                        "McNally et al. 2012 smoothed rho and v_x; sharp: step in rho and v_x"),
    "rho_in": Key("float", 1.0, **_POS, help="density of the band |y - 0.5| < 0.25"),
    "rho_out": Key("float", 1.0, **_POS),
    "v_in": Key("float", 0.5, help="v_x of the band"),
    "v_out": Key("float", -0.5),
    "P": Key("float", 2.5, **_POS),
    "width": Key("float", 0.0317, min=0.0, help="ramp: half-width d; mcnally: smoothing L"),
    "amplitude": Key("float", 5e-4, min=0.0, help="seed v_y amplitude"),
    "seed_width": Key("float", 0.0, min=0.0,
                      help="Gaussian width of the seed about each interface (0: ramp 4 d, sharp "
                           "0.05/sqrt(2), mcnally none)"),
    "mode": Key("int", 2, min=1, max=1000, help="seed wavelengths per box length"),
    "resolution": Key("int", 128, min=8, max=100000,
                      help="particles per unit length in the lower-density gas"),
    "velocity": _boost(),
}

GRESHO_SCHEMA = {
    "problem": Key("str", "gresho"),
    "rho": Key("float", 1.0, **_POS),
    "P0": Key("float", 0.0, min=0.0, help="background pressure (SWIFT: 0)"),
    "lattice": Key("str", "cubic", choices=("cubic", "glass"),
                   help="square lattice, or a glass (ics/glass.py) of that mean spacing"),
    "resolution": Key("int", 64, min=8, max=100000, help="lattice cells per unit length"),
    "velocity": _boost(),
}


def _need_2d(ctx, name):
    if ctx["dim"] != 2:
        raise ValueError(f"problem = \"{name}\" is two-dimensional: set [simulation] "
                         "dimensions = 2")


def _gas(pos, mass, rho, P, vel, boost, ctx):
    """Particles with entropy A = P/rho^gamma, support-radius guess from the local density."""
    n = len(pos)
    v = np.zeros((n, 3))
    v[:, :2] = vel[:, :2] + np.asarray(boost)[None, :]
    h = support_radius(rho / mass, ctx["n_ngb"], 2)
    parts = Particles.gas(pos, v, mass, h=h)
    parts.extra["A"] = np.broadcast_to(P, (n,)) / rho ** ctx["gamma"]
    return parts


def make_square(params, ctx) -> Particles:
    """A square of density rho_in in pressure equilibrium with rho_out around it (Saitoh &
    Makino 2013; Hopkins 2013 §4.1)."""
    _need_2d(ctx, "square")
    box = np.asarray(ctx["box"], dtype=np.float64)
    lo, hi = np.zeros(3), box.copy()
    a_out = 1.0 / params["resolution"]
    outer, vol_out = block(lo, hi, a_out, 2, "cubic")
    s_lo, s_hi = 0.25 * box, 0.75 * box
    inside = np.all((outer[:, :2] >= s_lo[:2]) & (outer[:, :2] < s_hi[:2]), axis=1)
    outer = outer[~inside]
    a_in = a_out * (params["rho_out"] / params["rho_in"]) ** 0.5
    inner, vol_in = block(s_lo, s_hi, a_in, 2, "cubic")
    pos = np.concatenate([outer, inner])
    if params["jitter"] > 0:
        rng = np.random.default_rng(ctx["seed"])
        pos[:, :2] += params["jitter"] * a_in * rng.standard_normal((len(pos), 2))
        pos[:, :2] = np.mod(pos[:, :2], box[:2])
    rho = np.concatenate([np.full(len(outer), params["rho_out"]),
                          np.full(len(inner), params["rho_in"])])
    mass = np.concatenate([np.full(len(outer), params["rho_out"] * vol_out),
                           np.full(len(inner), params["rho_in"] * vol_in)])
    return _gas(pos, mass, rho, params["P"], np.zeros((len(pos), 3)), params["velocity"], ctx)


def kh_profiles(y, params):
    """rho(y) and v_x(y) of the Kelvin-Helmholtz set-ups (band |y - Ly/2| < Ly/4; y in [0, 1)
    in units of the box height)."""
    r_in, r_out = params["rho_in"], params["rho_out"]
    v_in, v_out = params["v_in"], params["v_out"]
    w = params["width"]
    band = np.abs(y - 0.5) < 0.25
    if params["profile"] == "mcnally":
        # McNally et al. 2012 eq. 1-4: exponential approach to the interfaces at 1/4 and 3/4
        dist = np.abs(np.abs(y - 0.5) - 0.25)              # distance to the nearest interface
        e = 0.5 * np.exp(-dist / w)
        rho = np.where(band, r_in - (r_in - r_out) * e, r_out + (r_in - r_out) * e)
        vx = np.where(band, v_in - (v_in - v_out) * e, v_out + (v_in - v_out) * e)
        return rho, vx
    rho = np.where(band, r_in, r_out)
    if params["profile"] == "ramp" and w > 0:
        # signed distance into the band from the nearest interface, ramp over [-w, w]
        s = 0.25 - np.abs(y - 0.5)
        vx = 0.5 * (v_in + v_out) + 0.5 * (v_in - v_out) * np.clip(s / w, -1.0, 1.0)
    else:
        vx = np.where(band, v_in, v_out)
    return rho, vx


def _rows(params, box, res):
    """Equal-mass rows: per quarter of the box height, rows spaced a sqrt(rho_ref/rho(y)) with
    round(Lx sqrt(rho/rho_ref)/a) particles each (a = 1/res in the lower-density gas)."""
    Lx, Ly = box[0], box[1]
    rho_ref = min(params["rho_in"], params["rho_out"])
    a = 1.0 / res
    check_count(Lx * Ly / a ** 2 * max(params["rho_in"], params["rho_out"]) / rho_ref)
    pos, mass = [], []
    fine = np.linspace(0.0, 1.0, 4001)
    for q in range(4):                      # quarters: interfaces at 1/4 and 3/4 are row gaps
        yq = (q + fine) / 4.0
        lin = np.sqrt(kh_profiles(yq, params)[0] / rho_ref)
        cum = np.concatenate([[0.0], np.cumsum(0.5 * (lin[1:] + lin[:-1]) * np.diff(yq))]) * Ly
        n_rows = max(1, int(round(cum[-1] / a)))
        targets = (np.arange(n_rows) + 0.5) * cum[-1] / n_rows
        y_rows = np.interp(targets, cum, yq)
        dy = cum[-1] / n_rows                # in "linear-density" units
        for yr in y_rows:
            r = kh_profiles(np.array([yr]), params)[0][0]
            nx = max(1, int(round(Lx * np.sqrt(r / rho_ref) / a)))
            x = (np.arange(nx) + 0.5) * Lx / nx
            p = np.zeros((nx, 3))
            p[:, 0], p[:, 1] = x, yr * Ly
            pos.append(p)
            # area per particle (Lx/nx) * (local row spacing dy sqrt(rho_ref/rho))
            mass.append(np.full(nx, r * (Lx / nx) * dy * np.sqrt(rho_ref / r)))
    return np.concatenate(pos), np.concatenate(mass)


def make_kelvin_helmholtz(params, ctx) -> Particles:
    """Two shear layers at y = Ly/4 and 3Ly/4 in a periodic box, seeded with
    v_y = amplitude sin(2 pi mode x/Lx) times a Gaussian of seed_width about each interface."""
    _need_2d(ctx, "kelvin_helmholtz")
    box = np.asarray(ctx["box"], dtype=np.float64)
    pos, mass = _rows(params, box, params["resolution"])
    y = pos[:, 1] / box[1]
    rho, vx = kh_profiles(y, params)
    sw = params["seed_width"] or {"ramp": 4.0 * params["width"], "sharp": 0.05 / np.sqrt(2.0),
                                  "mcnally": np.inf}[params["profile"]]
    env = np.exp(-(y - 0.25) ** 2 / (2 * sw ** 2)) + np.exp(-(y - 0.75) ** 2 / (2 * sw ** 2)) \
        if np.isfinite(sw) else np.ones_like(y)
    vel = np.zeros((len(pos), 3))
    vel[:, 0] = vx
    vel[:, 1] = params["amplitude"] * np.sin(2 * np.pi * params["mode"] * pos[:, 0] / box[0]) * env
    return _gas(pos, mass, rho, params["P"], vel, params["velocity"], ctx)


def gresho_solution(r, P0=0.0):
    """Gresho-Chan vortex: v_phi(r) and P(r) (rho = 1; psph.md §5.5)."""
    r = np.asarray(r, dtype=np.float64)
    vphi = np.where(r < 0.2, 5.0 * r, np.where(r < 0.4, 2.0 - 5.0 * r, 0.0))
    with np.errstate(divide="ignore"):
        P = np.where(r < 0.2, 5.0 + 12.5 * r ** 2,
                     np.where(r < 0.4, 9.0 + 12.5 * r ** 2 - 20.0 * r + 4.0 * np.log(r / 0.2),
                              3.0 + 4.0 * np.log(2.0)))
    return vphi, P + P0


def make_gresho(params, ctx) -> Particles:
    """Gresho-Chan vortex at the centre of the (unit) box on a square lattice or a glass."""
    _need_2d(ctx, "gresho")
    box = np.asarray(ctx["box"], dtype=np.float64)
    pts, vol = block(np.zeros(3), box, 1.0 / params["resolution"], 2, params["lattice"])
    d = pts[:, :2] - 0.5 * box[:2]
    r = np.hypot(d[:, 0], d[:, 1])
    vphi, P = gresho_solution(r, params["P0"])
    with np.errstate(invalid="ignore", divide="ignore"):
        ex, ey = np.where(r > 0, -d[:, 1] / r, 0.0), np.where(r > 0, d[:, 0] / r, 0.0)
    vel = np.column_stack([vphi * ex, vphi * ey, np.zeros(len(r))])
    n = len(pts)
    rho = np.full(n, params["rho"])
    return _gas(pts, rho * vol, rho, P, vel, params["velocity"], ctx)


UNIFORM_SCHEMA = {
    "problem": Key("str", "uniform"),
    "rho": Key("float", 1.0, **_POS),
    "c": Key("float", 1.0, **_POS, help="sound speed: P = rho c^2 / gamma"),
    "resolution": Key("int", 32, min=2, max=100000, help="lattice cells per unit length"),
    "lattice": Key("str", "auto", choices=("auto",) + LATTICES, help="auto: bcc in 3D"),
}


def make_uniform(params, ctx) -> Particles:
    """Gas at rest at uniform density and pressure (any dimension; the start of driven
    turbulence)."""
    dim, box = ctx["dim"], np.asarray(ctx["box"], dtype=np.float64)
    kind = params["lattice"] if params["lattice"] != "auto" else ("bcc" if dim == 3 else "cubic")
    pts, vol = block(np.zeros(3), box, 1.0 / params["resolution"], dim, kind)
    n = len(pts)
    rho = np.full(n, params["rho"])
    P = params["rho"] * params["c"] ** 2 / ctx["gamma"]
    parts = Particles.gas(pts, np.zeros((n, 3)), rho * vol,
                          h=np.full(n, support_radius(1.0 / vol, ctx["n_ngb"], dim)))
    parts.extra["A"] = np.full(n, P / params["rho"] ** ctx["gamma"])
    return parts
