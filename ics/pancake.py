"""Cosmological initial conditions: a box at the mean density (`cosmic_mean`, SWIFT's
ConstantCosmoVolume, galaxy_physics.md §A.8) and the 3D Zel'dovich pancake (§C.6).

One plane wave along x with wavelength = the (cubic, periodic) box side L, in an Einstein-de
Sitter universe, caustic at z_caustic; gas (and, by default, dark matter with the same
displacement).  Lagrangian coordinates q are a cubic lattice (SWIFT) or a glass (GIZMO) of
`resolution` particles per side; each particle is put at its Zel'dovich position at the
starting redshift z_i = 1/a_begin - 1 with the exact peculiar velocity (galsph/exact/
zeldovich.py), the pancake plane (q = 0) at the box centre x = L/2:

    x = L/2 + q - D sin(kq)/k,   v_x = v_pec = -H0 (1 + z_c) (1 + z_i)^(-1/2) sin(kq)/k,
    D = (1 + z_c)/(1 + z_i),  k = 2 pi / L,  q = q_box - L/2.

Gas sits at the lattice cell centres, dark matter (one particle per gas particle) half a cell
further along all three axes, at the cell corners: both sets are mirror-symmetric about the
pancake plane.  (MP-Gadget's mass-weighted shifts of §C.4 keep the two species' centre of mass
on the FFT grid of a displacement field; an analytic wave needs no grid.)  With a glass the gas
is the glass and the dark matter the corner lattice.

Masses (1e10 Msun/h): m_gas = Omega_b rho_crit L^3 / N_gas, m_DM = (Omega0 - Omega_b) rho_crit
L^3 / N_DM, rho_crit = 3 H0^2 / (8 pi G) (2.775e-8 in code units).  Without dark matter the gas
is all the matter (OmegaBaryon = Omega0 = 1).  Temperature: T = T_initial (rho/rho_bar)^(gamma-1)
at z_i (T_initial of the gas at the mean density; adiabatic, uniform entropy, as in SWIFT's IC),
u = k_B T / ((gamma - 1) mu m_H), physical (km/s)^2.

ctx keys read: box, dim, periodic, gamma, n_ngb, and the comoving ones a_begin, Omega0,
OmegaBaryon, H0 (code units, 0.1), G (code units; 0 = G_CODE), and OmegaLambda if present.
Velocities are peculiar velocities v_pec in km/s; the run converts them to its own velocity
variable.  HubbleParam is not read: in kpc/h, 1e10 Msun/h and km/s the adiabatic pancake does
not depend on h.
"""
from __future__ import annotations

import numpy as np

from galsph.config import Key
from galsph.exact import zeldovich
from galsph.particles import DM, Particles
from galsph.units import G_CODE, u_from_temperature

from .lattice import check_count, lattice, support_radius

SCHEMA = {
    "problem": Key("str", "zeldovich_pancake"),
    "z_caustic": Key("float", 1.0, min=-1.0, exclusive_min=True,
                     help="redshift of the caustic (shell crossing at the pancake plane)"),
    "T_initial": Key("float", 100.0, min=0.0, exclusive_min=True,
                     help="K: gas temperature at the starting redshift at the mean density "
                          "(adiabatic, T proportional to (rho/rho_bar)^(gamma-1) about it)"),
    "resolution": Key("int", 32, min=2, max=2048,
                      help="particles per box side of each species"),
    "lattice": Key("str", "cubic", choices=("cubic", "glass"),
                   help="Lagrangian coordinates of the gas: cubic lattice (SWIFT) or glass "
                        "(GIZMO; ics/glass.py); dark matter is always a cubic lattice"),
    "dark_matter": Key("bool", True,
                       help="one dark-matter particle per gas particle, half a cell away, "
                            "masses split Omega_b : Omega0 - Omega_b"),
    "mean_molecular_weight": Key("float", 1.22, min=0.0, exclusive_min=True, max=100.0,
                                 help="mu of u = k_B T/((gamma - 1) mu m_H): 1.22 neutral "
                                      "primordial (X = 0.76), below 1e4 K (SWIFT's pancake: 1)"),
}

MEAN_SCHEMA = {
    "problem": Key("str", "cosmic_mean"),
    "T_initial": Key("float", 100.0, min=0.0, exclusive_min=True, help="K, at a_begin"),
    "resolution": Key("int", 32, min=2, max=2048, help="particles per box side of each species"),
    "lattice": Key("str", "glass", choices=("cubic", "glass"),
                   help="gas positions: a glass (ics/glass.py) or a cubic lattice"),
    "dark_matter": Key("bool", False, help="dark matter (Omega0 - OmegaBaryon) on a cubic "
                                           "lattice offset by half a cell"),
    "mean_molecular_weight": SCHEMA["mean_molecular_weight"],
}

_COMOVING = ("a_begin", "Omega0", "OmegaBaryon", "H0", "G")


def critical_density(H0, G):
    """rho_crit = 3 H0^2 / (8 pi G) (1e10 Msun/h per (kpc/h)^3 for H0 = 0.1, G = G_CODE)."""
    return 3.0 * H0 ** 2 / (8.0 * np.pi * G)


def _check(params, ctx):
    """z_i, Omega0, Omega_b after the checks that the set-up is an EdS pancake."""
    if ctx["dim"] != 3:
        raise ValueError('problem = "zeldovich_pancake" is three-dimensional: set [simulation] '
                         "dimensions = 3")
    missing = [k for k in _COMOVING if ctx.get(k) is None]
    if missing:
        raise ValueError('problem = "zeldovich_pancake" needs comoving integration: set '
                         "[cosmology] on = true (missing " + ", ".join(missing) + ")")
    box = np.asarray(ctx["box"], dtype=np.float64)
    if not (ctx.get("periodic", True) and np.all(box == box[0]) and box[0] > 0):
        raise ValueError(f"problem = \"zeldovich_pancake\" needs a periodic cubic box (the "
                         f"wavelength is its side), not [simulation] box_size = {box.tolist()} "
                         f"with periodic = {str(bool(ctx.get('periodic', True))).lower()}")
    om, ob = float(ctx["Omega0"]), float(ctx["OmegaBaryon"])
    if om != 1.0:
        raise ValueError(f"Omega0 = {om:g}: must be 1 for a Zel'dovich pancake (Einstein-de "
                         "Sitter; set [cosmology] Omega0 = 1)")
    ol = float(ctx.get("OmegaLambda", 0.0) or 0.0)
    if ol != 0.0:
        raise ValueError(f"OmegaLambda = {ol:g}: must be 0 for a Zel'dovich pancake "
                         "(Einstein-de Sitter; set [cosmology] OmegaLambda = 0)")
    if params["dark_matter"]:
        if not 0.0 < ob < om:
            raise ValueError(f"OmegaBaryon = {ob:g}: must be in (0, Omega0 = {om:g}) with "
                             "[ics] dark_matter = true (both species need mass)")
    elif ob != om:
        raise ValueError(f"OmegaBaryon = {ob:g}: must equal Omega0 = {om:g} with [ics] "
                         "dark_matter = false (the gas is all the matter)")
    a_begin = float(ctx["a_begin"])
    if not (a_begin > 0.0 and np.isfinite(a_begin)):
        raise ValueError(f"a_begin = {a_begin:g}: must be a positive scale factor")
    z_i = 1.0 / a_begin - 1.0
    if not params["z_caustic"] < z_i:
        raise ValueError(f"z_caustic = {params['z_caustic']:g}: must be below the starting "
                         f"redshift z_begin = {z_i:g} ([cosmology] a_begin = {a_begin:g}); the "
                         "pancake must start before its caustic")
    return z_i, om, ob


def _displaced(q_box, z_i, z_c, L, H0):
    """Eulerian positions (wrapped into [0, L)) and velocities of Lagrangian points q_box."""
    q = q_box[:, 0] - 0.5 * L
    pos = q_box.copy()
    pos[:, 0] = 0.5 * L + zeldovich.comoving_position(q, z_i, z_c, L)
    pos = np.mod(pos, L)
    pos[pos >= L] = 0.0                         # mod of a tiny negative number rounds to L
    vel = np.zeros_like(pos)
    vel[:, 0] = zeldovich.peculiar_velocity(q, z_i, z_c, L, H0)
    return pos, vel, zeldovich.density(q, z_i, z_c, L)


def _lagrangian(kind, n_side, L):
    """The gas's Lagrangian points: a cubic lattice of n_side^3 or a glass at that spacing."""
    if kind == "glass":
        from .glass import tiled
        return tiled(np.zeros(3), np.full(3, L), L / n_side, 3)[0]
    return lattice(np.zeros(3), np.full(3, L), [n_side] * 3, "cubic")


def _with_dark_matter(gas, u, pos, vel, mass):
    """gas + collisionless particles at pos with vel and mass (ids after the gas's);
    extra["u"] is the gas's u, 0 for the dark matter."""
    n = len(pos)
    dm = Particles.gas(pos, vel, np.full(n, mass), ids=np.arange(gas.n + 1, gas.n + n + 1))
    dm.ptype[:] = DM
    parts = Particles.concatenate([gas, dm])
    parts.extra["u"] = np.concatenate([u, np.zeros(n)])
    return parts


def make_zeldovich_pancake(params, ctx) -> Particles:
    """Gas (ptype 0, ids 1..N) and dark matter (ptype 1, ids N+1..2N) of the pancake at
    z_i = 1/a_begin - 1: comoving positions, peculiar velocities (km/s), masses from
    rho_crit, the gas's support-radius guess from its local density and extra["u"]."""
    z_i, om, ob = _check(params, ctx)
    L = float(np.asarray(ctx["box"], dtype=np.float64)[0])
    z_c, n_side = params["z_caustic"], params["resolution"]
    H0 = float(ctx["H0"])
    G = float(ctx["G"]) or G_CODE              # [gravity] G = 0: the physical value
    check_count(float(n_side) ** 3 * (2 if params["dark_matter"] else 1))
    spacing = L / n_side
    q_gas = _lagrangian(params["lattice"], n_side, L)
    n_gas = len(q_gas)
    rho_crit = critical_density(H0, G)
    volume = L ** 3
    pos, vel, rho = _displaced(q_gas, z_i, z_c, L, H0)
    h = support_radius(n_gas / volume * rho, ctx["n_ngb"], 3)
    gas = Particles.gas(pos, vel, np.full(n_gas, ob * rho_crit * volume / n_gas), h=h)
    g1 = ctx["gamma"] - 1.0
    u = u_from_temperature(1.0, params["mean_molecular_weight"], ctx["gamma"]) \
        * params["T_initial"] * rho ** g1
    if not params["dark_matter"]:
        gas.extra["u"] = u
        return gas
    q_dm = np.mod(lattice(np.zeros(3), np.full(3, L), [n_side] * 3, "cubic") + 0.5 * spacing, L)
    pos, vel, _ = _displaced(q_dm, z_i, z_c, L, H0)
    return _with_dark_matter(gas, u, pos, vel, (om - ob) * rho_crit * volume / len(q_dm))


def make_cosmic_mean(params, ctx) -> Particles:
    """Gas at rest (no peculiar velocity) at the mean baryon density Omega_b rho_crit, uniform
    temperature T_initial at a_begin, and optionally dark matter at (Omega0 - Omega_b) rho_crit:
    the comoving density must stay constant and T fall as a^-2 (3(gamma-1) in general)."""
    missing = [k for k in _COMOVING if ctx.get(k) is None]
    if missing:
        raise ValueError('problem = "cosmic_mean" needs comoving integration: set [cosmology] '
                         "on = true")
    box = np.asarray(ctx["box"], dtype=np.float64)
    if not (ctx.get("periodic", True) and np.all(box == box[0])):
        raise ValueError('problem = "cosmic_mean" needs a periodic cubic box')
    om, ob = float(ctx["Omega0"]), float(ctx["OmegaBaryon"])
    if not ob > 0.0:
        raise ValueError(f"OmegaBaryon = {ob:g}: must be > 0 for a gas box ([cosmology])")
    if params["dark_matter"] and not om > ob:
        raise ValueError(f"OmegaBaryon = {ob:g}: must be < Omega0 = {om:g} with [ics] "
                         "dark_matter = true")
    L, n_side = float(box[0]), params["resolution"]
    check_count(float(n_side) ** 3 * (2 if params["dark_matter"] else 1))
    rho_crit = critical_density(float(ctx["H0"]), float(ctx["G"]) or G_CODE)
    spacing = L / n_side
    pos = _lagrangian(params["lattice"], n_side, L)
    n = len(pos)
    h = np.full(n, support_radius(n / L ** 3, ctx["n_ngb"], 3))
    gas = Particles.gas(pos, np.zeros((n, 3)), np.full(n, ob * rho_crit * L ** 3 / n), h=h)
    u = np.full(n, u_from_temperature(params["T_initial"], params["mean_molecular_weight"],
                                      ctx["gamma"]))
    if not params["dark_matter"]:
        gas.extra["u"] = u
        return gas
    q = np.mod(lattice(np.zeros(3), np.full(3, L), [n_side] * 3, "cubic") + 0.5 * spacing, L)
    return _with_dark_matter(gas, u, q, np.zeros_like(q), (om - ob) * rho_crit * L ** 3 / len(q))
