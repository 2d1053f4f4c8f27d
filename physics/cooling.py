"""Radiative cooling and photo-heating of primordial gas by a UV background (`[cooling]`, its
keys in SCHEMA; galaxy_physics.md §D).

The H/He network in ionisation equilibrium of Katz, Weinberg & Hernquist (1996, KWH): the Cen
(1992) rate coefficients of KWH Table 2 (or Verner & Ferland 1996 radiative recombination,
`recombination = "vf96"`), photo-ionisation and photo-heating from a TREECOOL table of
Γ_HI, Γ_HeI, Γ_HeII, ε_HI, ε_HeI, ε_HeII against log10(1+z) (data/SOURCE.md), optional
self-shielding (Rahmati et al. 2013, eqs 13-14) and optional solar-scaled metal-line cooling
above 10^4 K (Sutherland & Dopita 1993).  With n_e the electrons per H nucleus, y = (1-X)/(4X):

    n_H0 q_H = n_H+ n_e n_H α_H+,     q_H = Γ_eH0 n_e n_H + Γ_HI           (KWH eqs 33-38)
    n_He0 : n_He+ : n_He++ = R1 R2 : q0 R2 : q0 q1,   R1 = (α_He+ + α_d) n_e n_H,
        R2 = α_He++ n_e n_H,  q0 = Γ_eHe0 n_e n_H + Γ_HeI,  q1 = Γ_eHe+ n_e n_H + Γ_HeII
    n_e = n_H+ + n_He+ + 2 n_He++          (solved at fixed T: ln n_e - ln g(n_e) is monotone)
    Λ/n_H^2 = n_e Σ_s L_s(T) n_s + C (1+z)^4 (T - T_CMB) n_e / n_H - Σ_s ε_s n_s / n_H
    u = k_B T (1 + y + n_e) / ((γ - 1)(1 + 4y) m_H),     du/dt = -(X n_H / m_H) Λ/n_H^2

The rate coefficients are tabulated once on a log T grid and interpolated linearly; the UV
rates are interpolated in log10 rate against log10(1+z) at each step's redshift.  Each active
gas particle integrates du/dt = -(X n_H/m_H) Λ_net at fixed density over the step with the
L-stable two-stage SDIRK of Alexander (1977), each stage a backward-Euler equation bracketed in
ln T (at fixed ρ u(T) is monotone) and closed by Illinois regula falsi to |F| <= 1e-7 u, from u_0
at the start of the rate's span (the middle of the step just ended) over the step; the result
enters the scheme as the rate (u_new - u_0)/Δt (galsph.coupling; psph.md §6.2), or, with
`coupling = "instant"`, as a jump of A at the end of each step over the step just completed
(operator splitting, hydro then cooling, as SWIFT's and GADGET-2's explicit cooling jumps).  The energy floor is the run's one floor ([hydro] min_u /
min_temperature).  A module of the galsph.coupling protocol.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from numba import njit, prange

from galsph import units
from galsph.config import Key
from galsph.coupling import Field, Module

NAME = "cooling"
UVB_TABLES = {"fg09": "TREECOOL_fg09", "hm12": "TREECOOL_hm12", "fg20": "TREECOOL_fg20"}
SCHEMA = {
    "on": Key("bool", False, help="radiative cooling and photo-heating of the gas"),
    "uvb": Key("str", "fg09", help='UV background: "fg09" (Faucher-Giguere et al. 2009), '
               '"hm12" (Haardt & Madau 2012), "fg20" (Faucher-Giguere 2020), "none", or the '
               'path of a TREECOOL-format file (relative to the run directory)'),
    "recombination": Key("str", "cen92", choices=("cen92", "vf96"),
                         help="radiative recombination rates: Cen 1992 or Verner & Ferland 1996"),
    "self_shielding": Key("bool", False, help="Rahmati et al. 2013 attenuation of the UVB"),
    "metallicity": Key("float", 0.0, min=0.0, max=10.0,
                       help="metal-line cooling of gas at this metallicity (solar units) above "
                            "1e4 K, solar-scaled CIE (Sutherland & Dopita 1993)"),
    "redshift": Key("float", 0.0, min=0.0, max=20.0,
                    help="redshift of the UVB and the CMB in a run in physical time (comoving "
                         "runs use their own)"),
    "timestep_factor": Key("float", 0.1, min=0.0,
                           help="dt <= this times the cooling time u / |du/dt| (0: no limit)"),
    "coupling": Key("str", "rate", choices=("rate", "instant"),
                    help='"rate": the solve enters as dA/dt over the step; "instant": a jump '
                         'in A at the end of each step over that step (operator splitting)'),
}

X_H = 0.76                            # hydrogen mass fraction (yt's GADGET frontend assumes it)
Y_HE = (1.0 - X_H) / (4.0 * X_H)      # He nuclei per H nucleus
M_H = units.M_H_CGS                   # hydrogen atom mass (yt's mp), g
K_B = units.K_B_CGS
T_CMB0 = 2.7255                       # K (Fixsen 2009)
# Compton cooling off the CMB, 4 sigma_T a_rad k_B T_CMB0^4 / (m_e c) (KWH: 5.65e-36)
COMPTON = (4.0 * units.SIGMA_T_CGS * (4.0 * units.SIGMA_SB_CGS / units.C_CGS) * K_B
           * T_CMB0 ** 4 / (units.M_E_CGS * units.C_CGS))
LOG_T_MIN, LOG_T_MAX, N_T = 1.0, 9.0, 8001   # 0.001 dex
RATE_FLOOR = 1e-30                    # UV rates below this are zero (placeholders in tables)
DATA = Path(__file__).parent / "data"
# columns of the rate table
A_HP, A_HEP, A_D, A_HEPP, G_H0, G_HE0, G_HEP, L_H0, L_HE0, L_HEP, L_HP, L_HEPP, L_FF, L_Z = \
    range(14)


class CoolingError(ValueError):
    """A malformed or unreadable UV table."""


# -- the rate coefficients (cm^3 s^-1 and erg cm^3 s^-1) ---------------------------------------
def rate_table(recombination="cen92", metals=None):
    """The coefficients on the log T grid (LOG_T_MIN..LOG_T_MAX, N_T points), columns as above:
    recombination α (radiative H+, He+; dielectronic He+; He++), collisional ionisation Γ_e
    (H0, He0, He+), and the cooling coefficients per n_e n_s (KWH Table 1, Cen 1992):
      L_H0  = 7.5e-19 e^(-118348/T)/T5 + 2.18e-11 Γ_eH0        (excitation + ionisation)
      L_He0 = 3.94e-11 Γ_eHe0
      L_He+ = 5.54e-17 T^-0.397 e^(-473638/T)/T5 + 8.72e-11 Γ_eHe+ + 1.036e-16 T α_He+
              + 6.526e-11 α_d
      L_H+  = 1.036e-16 T α_H+,   L_He++ = 1.036e-16 T α_He++
      L_ff  = 1.42e-27 sqrt(T) [1.1 + 0.34 e^(-(5.5 - log T)^2 / 3)]   (x (n_H+ + n_He+ + 4 n_He++))
      L_Z   = Λ_Z,sun / (n_e n_H) for T > 1e4 K (metals: (log T, log Λ) table, or None)."""
    logT = np.linspace(LOG_T_MIN, LOG_T_MAX, N_T)
    T = 10.0 ** logT
    T5 = 1.0 + np.sqrt(T / 1e5)
    tab = np.zeros((N_T, 14))
    if recombination == "vf96":     # Verner & Ferland 1996; hydrogenic He++: 2 α_H(T/4)
        def vf(T, a, b, T0, T1):
            return a / (np.sqrt(T / T0) * (1 + np.sqrt(T / T0)) ** (1 - b)
                        * (1 + np.sqrt(T / T1)) ** (1 + b))
        tab[:, A_HP] = vf(T, 7.982e-11, 0.7480, 3.148, 7.036e5)
        tab[:, A_HEP] = vf(T, 9.356e-10, 0.7892, 4.266e-2, 4.677e6)
        tab[:, A_HEPP] = 2.0 * vf(T / 4.0, 7.982e-11, 0.7480, 3.148, 7.036e5)
    else:                           # Cen 1992 (KWH Table 2: α_He++ = 4 α_H+)
        tab[:, A_HP] = 8.4e-11 / np.sqrt(T) * (T / 1e3) ** -0.2 / (1.0 + (T / 1e6) ** 0.7)
        tab[:, A_HEP] = 1.5e-10 * T ** -0.6353
        tab[:, A_HEPP] = 4.0 * tab[:, A_HP]
    tab[:, A_D] = 1.9e-3 * T ** -1.5 * np.exp(-470000.0 / T) * (1.0 + 0.3 * np.exp(-94000.0 / T))
    tab[:, G_H0] = 5.85e-11 * np.sqrt(T) * np.exp(-157809.1 / T) / T5
    tab[:, G_HE0] = 2.38e-11 * np.sqrt(T) * np.exp(-285335.4 / T) / T5
    tab[:, G_HEP] = 5.68e-12 * np.sqrt(T) * np.exp(-631515.0 / T) / T5
    tab[:, L_H0] = 7.5e-19 * np.exp(-118348.0 / T) / T5 + 2.18e-11 * tab[:, G_H0]
    tab[:, L_HE0] = 3.94e-11 * tab[:, G_HE0]
    tab[:, L_HEP] = (5.54e-17 * T ** -0.397 * np.exp(-473638.0 / T) / T5
                     + 8.72e-11 * tab[:, G_HEP] + 1.036e-16 * T * tab[:, A_HEP]
                     + 6.526e-11 * tab[:, A_D])
    tab[:, L_HP] = 1.036e-16 * T * tab[:, A_HP]
    tab[:, L_HEPP] = 1.036e-16 * T * tab[:, A_HEPP]
    tab[:, L_FF] = 1.42e-27 * np.sqrt(T) * (1.1 + 0.34 * np.exp(-(5.5 - logT) ** 2 / 3.0))
    if metals is not None:
        lt, ll = metals
        hot = logT > 4.0
        tab[hot, L_Z] = 10.0 ** np.interp(logT[hot], lt, ll)
    return tab


def read_metals(path=DATA / "metals_sd93_solar.txt"):
    """(log T, log Λ_Z,sun/(n_e n_H)) of the solar metal-line table."""
    d = np.loadtxt(path, comments="#")
    return d[:, 0], d[:, 1]


# -- the UV background ---------------------------------------------------------------------------
def read_treecool(path):
    """The TREECOOL table at path: (log10(1+z)[n], rates[n, 6]); rows in increasing z, seven
    numbers each, no rate below zero ('#' lines skipped).  CoolingError names what is wrong."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise CoolingError(f"cannot read {path}: {exc.strerror or exc}") from None
    rows = []
    for n, line in enumerate(text.splitlines(), 1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        try:
            vals = [float(v) for v in s.split()]
        except ValueError:
            raise CoolingError(f"{path} line {n}: not numbers") from None
        if len(vals) != 7:
            raise CoolingError(f"{path} line {n}: {len(vals)} columns; a TREECOOL row has 7 "
                               "(log10(1+z), G_HI, G_HeI, G_HeII, e_HI, e_HeI, e_HeII)")
        if not all(math.isfinite(v) for v in vals):
            raise CoolingError(f"{path} line {n}: a value is not finite")
        if min(vals[1:]) < 0.0:
            raise CoolingError(f"{path} line {n}: a rate below zero")
        rows.append(vals)
    if len(rows) < 2:
        raise CoolingError(f"{path}: {len(rows)} rows; a TREECOOL table needs at least 2")
    d = np.array(rows)
    if not np.all(np.diff(d[:, 0]) > 0):
        raise CoolingError(f"{path}: log10(1+z) (column 1) must increase from row to row")
    return d[:, 0], d[:, 1:]


def uvb_at(table, z):
    """(G_HI, G_HeI, G_HeII, e_HI, e_HeI, e_HeII) at redshift z: linear in log10 rate against
    log10(1+z) (GIZMO's IonizeParamsTable); zero above the table's last row, the first row
    below it; rates below RATE_FLOOR are zero."""
    if table is None:
        return np.zeros(6)
    x, r = table
    lz = math.log10(1.0 + z)
    if lz > x[-1]:
        return np.zeros(6)
    lr = np.log10(np.maximum(r, 1e-300))
    out = np.array([10.0 ** np.interp(lz, x, lr[:, k]) for k in range(6)])
    out[out < RATE_FLOOR] = 0.0
    return out


def self_shielding_density(G_HI, f_bar):
    """n_SS/(T/1e4)^0.17 (cm^-3) of Rahmati et al. 2013 eq 13 for σ_HI = 2.49e-18 cm^2:
    6.73e-3 (Γ_HI/1e-12)^(2/3) (f_bar/0.17)^(-1/3)."""
    return 6.73e-3 * (G_HI / 1e-12) ** (2.0 / 3.0) * (f_bar / 0.17) ** (-1.0 / 3.0)


# -- the per-particle kernels (cgs) ---------------------------------------------------------------
@njit(cache=True, inline="always")
def _species(f, aH, a1, a2, bH, b0, b1, G0, G1, G2):
    """(n_H0, n_H+, n_He0, n_He+, n_He++) per n_H at f = n_e n_H (KWH eqs 33-38 in rate form:
    aH = α_H+, a1 = α_He+ + α_d, a2 = α_He++, b = the collisional ionisation rates, G = the
    attenuated photo-ionisation rates); all neutral when no process acts."""
    rH = aH * f
    sH = rH + bH * f + G0
    nH0 = rH / sH if sH > 0.0 else 1.0
    R2 = a2 * f
    q0 = b0 * f + G1
    w0 = a1 * f * R2
    w1 = q0 * R2
    w2 = q0 * (b1 * f + G2)
    s = w0 + w1 + w2
    if not s > 0.0:
        return nH0, 1.0 - nH0, Y_HE, 0.0, 0.0
    return nH0, 1.0 - nH0, Y_HE * w0 / s, Y_HE * w1 / s, Y_HE * w2 / s


@njit(cache=True)
def _electrons(nH, aH, a1, a2, bH, b0, b1, G0, G1, G2, ne0):
    """n_e per n_H of ionisation equilibrium: the root of φ(x) = x - ln g(e^x), x = ln n_e,
    g = n_H+ + n_He+ + 2 n_He++ (φ increases: g falls with n_e), by Newton with the analytic
    φ' from ne0, safeguarded by bisection, to 1e-9."""
    if G0 == 0.0 and G1 == 0.0 and G2 == 0.0:          # collisional: independent of n_e
        s = _species(nH, aH, a1, a2, bH, b0, b1, 0.0, 0.0, 0.0)
        return s[1] + s[3] + 2.0 * s[4]
    lo = math.log(1e-30)
    hi = math.log(1.0 + 2.0 * Y_HE)
    x = math.log(min(max(ne0, 1e-20), 1.0 + 2.0 * Y_HE))
    for _ in range(100):
        ne = math.exp(x)
        f = ne * nH
        # g and dg/df: H+ = 1 - rH/sH, d/df = -aH G0 / sH^2; He charge (w1 + 2 w2)/s
        rH = aH * f
        sH = rH + bH * f + G0
        gH = 1.0 - rH / sH
        dgH = -aH * G0 / (sH * sH)
        R2 = a2 * f
        q0 = b0 * f + G1
        q1 = b1 * f + G2
        w0 = a1 * f * R2
        w1 = q0 * R2
        w2 = q0 * q1
        sw = w0 + w1 + w2
        d0 = 2.0 * a1 * a2 * f
        d1 = a2 * (2.0 * b0 * f + G1)
        d2 = b0 * q1 + q0 * b1
        qw = w1 + 2.0 * w2
        g = gH + Y_HE * qw / sw
        dg = dgH + Y_HE * ((d1 + 2.0 * d2) * sw - qw * (d0 + d1 + d2)) / (sw * sw)
        phi = x - math.log(g)
        if phi > 0.0:
            hi = x
        else:
            lo = x
        if abs(phi) < 1e-9 or hi - lo < 1e-12:
            break
        dphi = 1.0 - f * dg / g                        # d ln g / d ln n_e = f g'(f) / g
        xn = x - phi / dphi if dphi > 0.0 else 0.5 * (lo + hi)
        if not lo < xn < hi:
            xn = 0.5 * (lo + hi)
        x = xn
    return math.exp(x)


@njit(cache=True)
def _state(T, nH, ne0, tab, uvb, z, n_ss0, metallicity):
    """(Λ_net/n_H^2 (erg cm^3 s^-1, > 0 cools), n_e, n_H0) of gas at T and n_H (cm^-3) in
    ionisation equilibrium (module docstring)."""
    lT = min(max(math.log10(T), LOG_T_MIN), LOG_T_MAX)
    t = (lT - LOG_T_MIN) / (LOG_T_MAX - LOG_T_MIN) * (N_T - 1)
    i = min(int(t), N_T - 2)
    w = t - i
    r0 = tab[i]
    r1 = tab[i + 1]
    aH = r0[A_HP] + w * (r1[A_HP] - r0[A_HP])
    a1 = r0[A_HEP] + r0[A_D] + w * (r1[A_HEP] + r1[A_D] - r0[A_HEP] - r0[A_D])
    a2 = r0[A_HEPP] + w * (r1[A_HEPP] - r0[A_HEPP])
    bH = r0[G_H0] + w * (r1[G_H0] - r0[G_H0])
    b0 = r0[G_HE0] + w * (r1[G_HE0] - r0[G_HE0])
    b1 = r0[G_HEP] + w * (r1[G_HEP] - r0[G_HEP])
    f_ss = 1.0
    if n_ss0 > 0.0:                       # Rahmati et al. 2013 eq 14
        n_ss = n_ss0 * (T / 1e4) ** 0.17
        if nH > 0.01 * n_ss:
            x = nH / n_ss
            f_ss = 0.98 * (1.0 + x ** 1.64) ** -2.28 + 0.02 * (1.0 + x) ** -0.84
    G0 = uvb[0] * f_ss
    G1 = uvb[1] * f_ss
    G2 = uvb[2] * f_ss
    ne = _electrons(nH, aH, a1, a2, bH, b0, b1, G0, G1, G2, ne0)
    nH0, nHp, nHe0, nHep, nHepp = _species(ne * nH, aH, a1, a2, bH, b0, b1, G0, G1, G2)
    lam = 0.0
    for k, n_s in ((L_H0, nH0), (L_HE0, nHe0), (L_HEP, nHep), (L_HP, nHp), (L_HEPP, nHepp)):
        lam += (r0[k] + w * (r1[k] - r0[k])) * n_s
    lam += (r0[L_FF] + w * (r1[L_FF] - r0[L_FF])) * (nHp + nHep + 4.0 * nHepp)
    lam += metallicity * (r0[L_Z] + w * (r1[L_Z] - r0[L_Z]))
    lam *= ne
    lam += COMPTON * (1.0 + z) ** 4 * (T - T_CMB0 * (1.0 + z)) * ne / nH
    heat = f_ss * (nH0 * uvb[3] + nHe0 * uvb[4] + nHep * uvb[5]) / nH
    return lam - heat, ne, nH0


@njit(cache=True, inline="always")
def _u_of(T, ne, gamma):
    """u = k_B T (1 + y + n_e) / ((γ - 1)(1 + 4y) m_H), erg/g."""
    return K_B * T * (1.0 + Y_HE + ne) / ((gamma - 1.0) * (1.0 + 4.0 * Y_HE) * M_H)


SDIRK = 1.0 - 1.0 / math.sqrt(2.0)     # γ of the L-stable two-stage SDIRK (Alexander 1977)


@njit(cache=True)
def _solve(u0, nH, dt, ne0, tab, uvb, z, n_ss0, metallicity, gamma, u_min):
    """u(dt) of du/dt = -(X n_H/m_H) Λ_net(u) at fixed n_H by the L-stable second-order SDIRK
    of Alexander (1977), two backward-Euler stages of g dt (g = 1 - 1/sqrt 2):
        v1 = u0 + g dt f(v1),   u* = u0 + (1 - g)/g (v1 - u0),   u(dt) = u* + g dt f(u(dt));
    where the extrapolation u* falls below v1/2 or the result has passed an equilibrium (du/dt
    changed sign: the exact solution of an autonomous equation never does; dt well beyond the
    cooling time, where the second order has nothing to give) one backward-Euler step of dt.
    Returns (u, T, n_e, n_H0, du/dt at u); dt = 0 gives the state of u0."""
    if dt <= 0.0:
        return _backward_euler(u0, nH, 0.0, ne0, tab, uvb, z, n_ss0, metallicity, gamma, u_min)
    v1, T, ne, nH0, f1 = _backward_euler(u0, nH, SDIRK * dt, ne0, tab, uvb, z, n_ss0,
                                         metallicity, gamma, u_min)
    us = u0 + (1.0 - SDIRK) / SDIRK * (v1 - u0)
    if us >= 0.5 * v1:
        r = _backward_euler(us, nH, SDIRK * dt, ne, tab, uvb, z, n_ss0, metallicity, gamma,
                            u_min)
        if r[4] == 0.0 or (r[4] > 0.0) == (f1 > 0.0):
            return r
    return _backward_euler(u0, nH, dt, ne, tab, uvb, z, n_ss0, metallicity, gamma, u_min)


@njit(cache=True)
def _backward_euler(u0, nH, dt, ne0, tab, uvb, z, n_ss0, metallicity, gamma, u_min):
    """Backward Euler u = u0 - (X n_H/m_H) Λ_net(u) dt at fixed n_H: the root of
    F(T) = u(T) - u0 + (X n_H/m_H) Λ_net(T) dt nearest the present T (bracketed from a first
    step of the size the change would have at fixed Λ, then by factors 1.1; Illinois regula
    falsi in ln T to |F| <= 1e-7 u: over a thousand steps the stopping errors add up); dt = 0
    gives the T of u0.  Returns (u, T, n_e, n_H0, du/dt at the solution); u >= u_min
    (below it: u_min exactly, du/dt = 0)."""
    cf = X_H * nH / M_H * dt
    s_min = math.log(10.0 ** LOG_T_MIN)
    s_max = math.log(10.0 ** LOG_T_MAX)
    T = u0 * (gamma - 1.0) * (1.0 + 4.0 * Y_HE) * M_H / (K_B * (1.0 + Y_HE + ne0))
    sb = min(max(math.log(T), s_min), s_max)
    lam, ne, nH0 = _state(math.exp(sb), nH, ne0, tab, uvb, z, n_ss0, metallicity)
    Fb = _u_of(math.exp(sb), ne, gamma) - u0 + cf * lam
    step = math.log(1.1)
    # the first step: 1.5 times the change u = u0 - cf Λ would make with Λ held (at most 1.1)
    first = min(1.5 * abs(Fb) / _u_of(math.exp(sb), ne, gamma), step)
    sa, Fa = sb, Fb
    for _ in range(1000):                 # bracket: walk away from the present T
        if Fb == 0.0:
            break
        sa, Fa = sb, Fb
        d = first if first > 1e-9 else step
        first = 0.0
        sb = sb - d if Fa > 0.0 else sb + d
        if sb <= s_min or sb >= s_max:
            sb = min(max(sb, s_min), s_max)
            lam, ne, nH0 = _state(math.exp(sb), nH, ne, tab, uvb, z, n_ss0, metallicity)
            Fb = _u_of(math.exp(sb), ne, gamma) - u0 + cf * lam
            break
        lam, ne, nH0 = _state(math.exp(sb), nH, ne, tab, uvb, z, n_ss0, metallicity)
        Fb = _u_of(math.exp(sb), ne, gamma) - u0 + cf * lam
        if (Fa > 0.0) != (Fb > 0.0):
            break
    s = sb
    if Fb != 0.0 and (Fa > 0.0) != (Fb > 0.0):
        side = 0
        for _ in range(200):              # Illinois regula falsi on [sa, sb]
            s = (sa * Fb - sb * Fa) / (Fb - Fa)
            lam, ne, nH0 = _state(math.exp(s), nH, ne, tab, uvb, z, n_ss0, metallicity)
            u = _u_of(math.exp(s), ne, gamma)
            Fs = u - u0 + cf * lam
            if abs(Fs) <= 1e-7 * u or abs(sb - sa) < 1e-7:
                break
            if (Fs > 0.0) == (Fb > 0.0):
                sb, Fb = s, Fs
                if side == -1:
                    Fa *= 0.5
                side = -1
            else:
                sa, Fa = s, Fs
                if side == 1:
                    Fb *= 0.5
                side = 1
    T = math.exp(s)
    u = _u_of(T, ne, gamma)
    if u < u_min:                         # held at the floor: u_min exactly, in its state, at rest
        r = _backward_euler(u_min, nH, 0.0, ne, tab, uvb, z, n_ss0, metallicity, gamma, 0.0)
        return u_min, r[1], r[2], r[3], 0.0
    return u, T, ne, nH0, -X_H * nH / M_H * lam


@njit(cache=True, parallel=True)
def cool(u0, nH, dt, ne, tab, uvb, z, n_ss0, metallicity, gamma, u_min, u_out, T_out, nH0_out,
         dudt_out):
    """_solve for each particle (cgs): u0, nH, dt, the floor u_min in; ne in/out (guess, then
    the solution's); u, T, n_H0 and du/dt at the solution out."""
    for i in prange(u0.shape[0]):
        r = _solve(u0[i], nH[i], dt[i], ne[i], tab, uvb, z, n_ss0, metallicity, gamma, u_min[i])
        u_out[i], T_out[i], ne[i], nH0_out[i], dudt_out[i] = r


@njit(cache=True, parallel=True)
def net_rate(T, nH, ne, tab, uvb, z, n_ss0, metallicity, out):
    """Λ_net/n_H^2 at (T, n_H) in equilibrium (ne: guess in, solution out)."""
    for i in prange(T.shape[0]):
        out[i], ne[i], _ = _state(T[i], nH[i], ne[i], tab, uvb, z, n_ss0, metallicity)


# -- the module ---------------------------------------------------------------------------------
class Cooling(Module):
    """Primordial cooling with a UV background (module docstring)."""
    NAME, SCHEMA = NAME, SCHEMA
    FIELDS = {
        "ElectronAbundance": Field(np.float64, (), "ElectronAbundance"),
        "NeutralHydrogenAbundance": Field(np.float64, (), "NeutralHydrogenAbundance"),
        "t_cool": Field(np.float64, ()),             # u / |du/dt| (physical code time)
    }

    def __init__(self, uvb=None, recombination="cen92", self_shielding=False, metallicity=0.0,
                 redshift=0.0, timestep_factor=0.1, coupling="rate", gamma=5.0 / 3.0, u_min=0.0,
                 comoving=False, hubble=1.0, f_bar=0.17):
        self.uvb = uvb                               # (log10(1+z), rates) or None
        self.tab = rate_table(recombination, read_metals() if metallicity > 0 else None)
        self.self_shielding = bool(self_shielding)
        self.metallicity = float(metallicity)
        self.redshift = float(redshift)
        self.timestep_factor = float(timestep_factor)
        self.instant = coupling == "instant"
        self.gamma = float(gamma)
        self.u_min = float(u_min)                    # physical, code units
        self.comoving = bool(comoving)
        self.h = float(hubble)                       # code units carry h in comoving runs
        self.f_bar = float(f_bar)

    @classmethod
    def from_config(cls, section, setup):
        if not section["on"]:
            return None
        if abs(setup["gamma"] - 5.0 / 3.0) > 1e-12:
            raise ValueError("on = true: needs [hydro] gamma = 5/3 (monatomic primordial gas; "
                             "yt's temperature assumes it)")
        name = section["uvb"]
        table = None
        if name != "none":
            path = DATA / UVB_TABLES[name] if name in UVB_TABLES else \
                Path(setup.get("rundir", ".")) / name
            if name not in UVB_TABLES and not path.is_file():
                raise ValueError(f"uvb = {name!r}: must be one of " + ", ".join(
                    f'"{k}"' for k in (*UVB_TABLES, "none")) + f" or a TREECOOL file ({path} "
                    "does not exist)")
            try:
                table = read_treecool(path)
            except CoolingError as exc:
                raise ValueError(f"uvb = {name!r}: {exc}") from None
        if section["self_shielding"] and table is None:
            raise ValueError('self_shielding = true: needs a UV background (uvb is "none")')
        cos = setup.get("cosmology") or {}
        f_bar = (cos["OmegaBaryon"] / cos["Omega0"] if cos.get("OmegaBaryon", 0) > 0
                 else 0.17)
        return cls(table, section["recombination"], section["self_shielding"],
                   section["metallicity"], section["redshift"], section["timestep_factor"],
                   section["coupling"], setup["gamma"], setup.get("u_min", 0.0),
                   setup.get("comoving", False), cos.get("HubbleParam", 1.0), f_bar)

    # -- units and the background of the step -----------------------------------------------
    def _z(self, ctx):
        return ctx.z if self.comoving else self.redshift

    def _background(self, z):
        uvb = uvb_at(self.uvb, z)
        n_ss0 = self_shielding_density(uvb[0], self.f_bar) if (self.self_shielding
                                                               and uvb[0] > 0) else 0.0
        return uvb, n_ss0

    def _n_H(self, rho):
        """n_H in cm^-3 of the physical code density (h^2 in comoving runs)."""
        return X_H * np.asarray(rho, dtype=np.float64) * units.UNIT_DENSITY_CGS * self.h ** 2 / M_H

    @property
    def _t_unit(self):
        return units.UNIT_TIME_CGS / self.h          # s per code time unit

    def solve(self, u, rho, dt, ne, z, u_floor=None):
        """The implicit solve for arrays of physical code u, rho, dt (dt = 0: the state of u):
        (u_new, T, n_e, n_H0, du/dt at u_new) in code units; ne is the guess; u_floor: a floor
        per particle on top of the run's."""
        uvb, n_ss0 = self._background(z)
        n = len(u)
        u_new, T, nH0, dudt = (np.empty(n) for _ in range(4))
        ne = np.array(ne, dtype=np.float64)
        v2 = units.UNIT_VELOCITY_CGS ** 2
        u_min = np.full(n, self.u_min)
        if u_floor is not None:
            u_min = np.maximum(u_min, u_floor)
        cool(np.asarray(u, dtype=np.float64) * v2, self._n_H(rho),
             np.asarray(dt, dtype=np.float64) * self._t_unit, ne, self.tab, uvb, z, n_ss0,
             self.metallicity, self.gamma, u_min * v2, u_new, T, nH0, dudt)
        return u_new / v2, T, ne, nH0, dudt * self._t_unit / v2

    def temperature(self, u, rho, z=0.0, ne=None):
        """T (K) and n_e of gas at physical code u and rho in ionisation equilibrium."""
        u = np.atleast_1d(np.asarray(u, dtype=np.float64))
        _, T, ne, _, _ = self.solve(u, np.broadcast_to(rho, u.shape), np.zeros(len(u)),
                                    np.ones(len(u)) if ne is None else ne, z)
        return T, ne

    def lambda_net(self, T, n_H, z=0.0):
        """Λ_net/n_H^2 (erg cm^3 s^-1; > 0 cools) and n_e at T (K) and n_H (cm^-3)."""
        T = np.atleast_1d(np.asarray(T, dtype=np.float64))
        n_H = np.ascontiguousarray(np.broadcast_to(np.asarray(n_H, dtype=np.float64), T.shape))
        uvb, n_ss0 = self._background(z)
        out = np.empty(len(T))
        ne = np.ones(len(T))
        net_rate(T, n_H, ne, self.tab, uvb, z, n_ss0, self.metallicity, out)
        return out, ne

    # -- galsph.coupling protocol --------------------------------------------------------------
    # set by the star-formation module: (ctx, rows) -> True where its rates replace the cooling
    # (SH03's effective EOS), and -> u per row below which the gas does not cool (Jeans floor)
    handover = None
    floor = None

    def _gas(self, ctx, rows):
        g = rows[ctx.ptype(rows) == 0]
        if self.handover is not None and len(g):
            g = g[~self.handover(ctx, g)]
        return g

    def rates(self, ctx, rows):
        """du/dt = (u_new - u_0)/Δt of the implicit solve over ctx.dt from u_0 = ctx.u_begin (the
        instantaneous rate when Δt = 0); with coupling = "instant" only the cooling time."""
        ctx.own("t_cool")[rows[ctx.ptype(rows) == 0]] = np.inf    # handed over: no limit here
        g = self._gas(ctx, rows)
        if not len(g):
            return
        ne = ctx.own("ElectronAbundance")
        if self.instant:                    # the jumps are events: here only the cooling time
            u, _, _, _, dudt = self.solve(ctx.u(g), ctx.rho(g), np.zeros(len(g)), ne[g],
                                          self._z(ctx))
            ctx.own("t_cool")[g] = _cooling_time(u, dudt)
            return
        u0 = ctx.u_begin(g)
        dt = ctx.dt[g]
        u_floor = None if self.floor is None else self.floor(ctx, g)
        u, T, ne_new, nH0, dudt = self.solve(u0, ctx.rho(g), dt, ne[g], self._z(ctx), u_floor)
        ne[g] = ne_new
        ctx.own("NeutralHydrogenAbundance")[g] = nH0
        ctx.own("t_cool")[g] = _cooling_time(u, dudt)     # inf where held at a floor
        pos = dt > 0
        ctx.du_dt[g] += np.where(pos, (u - u0) / np.where(pos, dt, 1.0), dudt)

    def events(self, ctx, rows):
        """The abundances of the energy the rows hold now (what snapshots show); with
        coupling = "instant", first the jump of u over the step the rows just completed."""
        g = self._gas(ctx, rows)
        if not len(g):
            return
        ne = ctx.own("ElectronAbundance")
        rho, z = ctx.rho(g), self._z(ctx)
        if self.instant:
            u, _, _, _, dudt = self.solve(ctx.u(g), rho, ctx.dt[g], ne[g], z)
            ctx.set_u(g, u)
        else:
            u = ctx.u(g)
        u, _, ne_new, nH0, dudt = self.solve(u, rho, np.zeros(len(g)), ne[g], z)
        ne[g] = ne_new
        ctx.own("NeutralHydrogenAbundance")[g] = nH0

    def timestep(self, ctx, rows):
        """dt <= timestep_factor u / |du/dt| for the gas rows, but for decoupled ones (winds):
        no hydro work enters their energy, so cooling is alone in it and the L-stable solve
        takes it over any step without overshoot; the limit only keeps cooling in step with
        the hydro rates (a wind launched from the dense ISM has t_cool ~ 100 yr)."""
        if self.timestep_factor <= 0:
            return None
        dt = np.full(len(rows), np.inf)
        g = np.isin(rows, self._gas(ctx, rows)) & ~ctx.decoupled(rows)
        dt[g] = self.timestep_factor * ctx.field("t_cool", rows[g])
        return dt


def _cooling_time(u, dudt):
    with np.errstate(divide="ignore"):
        return np.where(dudt != 0.0, u / np.abs(dudt), np.inf)


def cooling_curve(logT, n_H=1.0, z=0.0, uvb="none", recombination="cen92", metallicity=0.0,
                  self_shielding=False):
    """Λ_net/n_H^2 (erg cm^3 s^-1) and n_e/n_H at log10 T for gas of n_H (cm^-3) at redshift z
    in ionisation equilibrium; uvb: a table name, "none" or a TREECOOL path."""
    table = None
    if uvb != "none":
        table = read_treecool(DATA / UVB_TABLES[uvb] if uvb in UVB_TABLES else uvb)
    c = Cooling(table, recombination, self_shielding, metallicity, redshift=z)
    return c.lambda_net(10.0 ** np.asarray(logT, dtype=np.float64), n_H, z)
