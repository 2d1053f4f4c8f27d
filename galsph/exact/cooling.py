"""Independent reference implementation of primordial (H/He) radiative cooling.

Written for the test suite only, from the reference text
(/work/shared/reference/galaxy_physics.md section D.1) and the papers it cites, without
reading galsph's production module, so that the two can check each other.

Physics: the Katz, Weinberg & Hernquist (1996, ApJS 105, 19; "KWH") primordial network in
ionisation equilibrium, with the Cen (1992) rate coefficients (KWH Table 2) or, with
recomb="vf96", the Verner & Ferland (1996) radiative-recombination fits in the form GIZMO
uses; cooling processes of KWH Table 1; Compton cooling off the CMB; photo-ionisation and
photo-heating from a uniform UV background given as input.

Conventions
-----------
* cgs throughout.  nH is the hydrogen number density in cm^-3, T in K, u in erg/g.
* All abundances are per hydrogen nucleus (n_X / n_H); ne is n_e / n_H.
* Rates per volume are divided by nH^2, so the cooling functions are in erg cm^3 s^-1;
  positive lambda_net means net cooling.
* uvb is None or (G_HI, G_HeI, G_HeII, e_HI, e_HeI, e_HeII): photo-ionisation rates per
  atom (s^-1) and photo-heating rates per atom (erg s^-1).
* X is the hydrogen mass fraction, y = (1 - X) / (4 X) the He/H number ratio.
* mu = (1 + 4y) / (1 + y + ne) is the mean molecular weight in units of m_H
  (yt's ``mh`` = 1.6737352e-24 g, which its temperature field uses); rho = nH m_H / X.

Everything is written as plain scalar functions (math / scipy), clarity over speed.
"""
import math

import numpy as np
from scipy import constants as _sc
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

# ---------------------------------------------------------------------------------------
# constants (cgs)
# ---------------------------------------------------------------------------------------
K_B = 1.380649e-16            # erg / K (exact, SI 2019)
M_H = 1.6737352238051868e-24   # g, yt's mh (1.007947 u), which yt's temperature uses
T_CMB0 = 2.7255               # K, Fixsen 2009

_SIGMA_T = _sc.physical_constants["Thomson cross section"][0] * 1e4          # cm^2
_SIGMA_SB = _sc.Stefan_Boltzmann * 1e3                                        # erg cm^-2 s^-1 K^-4
_C = _sc.c * 1e2                                                              # cm / s
_A_RAD = 4.0 * _SIGMA_SB / _C                                                 # erg cm^-3 K^-4
_M_E = _sc.m_e * 1e3                                                          # g
#: 4 sigma_T a_rad k_B / (m_e c) in erg s^-1 K^-5 (per electron); = 1.0178e-37.
COMPTON_COEFF = 4.0 * _SIGMA_T * _A_RAD * K_B / (_M_E * _C)
#: the same times T_CMB0^4: 5.617e-36 with T_CMB0 = 2.7255 K (KWH/GADGET's 5.65e-36
#: corresponds to T_CMB0 = 2.73 K: COMPTON_COEFF * 2.73**4 = 5.653e-36).
COMPTON_COEFF_TCMB4 = COMPTON_COEFF * T_CMB0 ** 4

#: Free-free prefactor.  KWH Table 1 (and GADGET/GIZMO's code) use 1.42e-27; the reference
#: text D.1 prints 1.43e-27, which is taken to be a typo.  Change here to compare.
FF_COEFF = 1.42e-27

#: Energies removed per collisional ionisation (KWH Table 1): 13.6, 24.6, 54.4 eV in erg.
E_ION_H0, E_ION_HE0, E_ION_HEP = 2.18e-11, 3.94e-11, 8.72e-11
#: Recombination cooling: energy per recombination ~ 1.036e-16 T erg (= 0.75 k_B T);
#: dielectronic: 6.526e-11 erg (40.74 eV) per dielectronic recombination.
E_REC_PER_T, E_DIEL = 1.036e-16, 6.526e-11


def _y_of_X(X):
    return (1.0 - X) / (4.0 * X)


# ---------------------------------------------------------------------------------------
# rate coefficients
# ---------------------------------------------------------------------------------------
def _vf96(T, a, b, T0, T1):
    """Verner & Ferland (1996) eq. 4: a / [sqrt(T/T0) (1+sqrt(T/T0))^(1-b) (1+sqrt(T/T1))^(1+b)]."""
    s0 = math.sqrt(T / T0)
    return a / (s0 * (1.0 + s0) ** (1.0 - b) * (1.0 + math.sqrt(T / T1)) ** (1.0 + b))


def alpha_Hp(T, recomb="cen92"):
    """H+ + e -> H0 radiative recombination.  Cen92/KWH Table 2:
    8.4e-11 T^-1/2 (T/1e3)^-0.2 / (1 + (T/1e6)^0.7);  VF96: 7.982e-11 fit (T0=3.148, T1=7.036e5)."""
    if recomb == "vf96":
        return _vf96(T, 7.982e-11, 0.748, 3.148, 7.036e5)
    return 8.4e-11 / math.sqrt(T) * (T / 1e3) ** -0.2 / (1.0 + (T / 1e6) ** 0.7)


def alpha_Hep(T, recomb="cen92"):
    """He+ + e -> He0 radiative recombination.  Cen92/KWH: 1.5e-10 T^-0.6353;
    VF96 Table 1 (He I): 9.356e-10 fit, b=0.7892, T0=4.266e-2, T1=4.677e6 (galaxy_physics.md D.1
    and GIZMO print T1 = 3.676e7, which belongs to VF96's other He I fit)."""
    if recomb == "vf96":
        return _vf96(T, 9.356e-10, 0.7892, 4.266e-2, 4.677e6)
    return 1.5e-10 * T ** -0.6353


def alpha_d(T):
    """He+ dielectronic recombination (Aldrovandi & Pequignot 1973, KWH Table 2):
    1.9e-3 T^-1.5 exp(-470000/T) (1 + 0.3 exp(-94000/T))."""
    return 1.9e-3 * T ** -1.5 * math.exp(-470000.0 / T) * (1.0 + 0.3 * math.exp(-94000.0 / T))


def alpha_Hepp(T, recomb="cen92"):
    """He++ + e -> He+ radiative recombination.  Cen92/GADGET: 4 alpha_H+(T)
    (= KWH's 3.36e-10 T^-1/2 (T/1e3)^-0.2/(1+(T/1e6)^0.7));  VF96: 2 alpha_H+^VF96(T/4)."""
    if recomb == "vf96":
        return 2.0 * alpha_Hp(T / 4.0, "vf96")
    return 4.0 * alpha_Hp(T, "cen92")


def _T5(T):
    """KWH's 1 + (T/1e5)^1/2 factor."""
    return 1.0 + math.sqrt(T / 1e5)


def gamma_eH0(T):
    """e + H0 collisional ionisation (Cen92/KWH Table 2): 5.85e-11 T^1/2 exp(-157809.1/T)/(1+(T/1e5)^1/2)."""
    return 5.85e-11 * math.sqrt(T) * math.exp(-157809.1 / T) / _T5(T)


def gamma_eHe0(T):
    """e + He0 collisional ionisation (Cen92/KWH): 2.38e-11 T^1/2 exp(-285335.4/T)/(1+(T/1e5)^1/2)."""
    return 2.38e-11 * math.sqrt(T) * math.exp(-285335.4 / T) / _T5(T)


def gamma_eHep(T):
    """e + He+ collisional ionisation (Cen92/KWH): 5.68e-12 T^1/2 exp(-631515/T)/(1+(T/1e5)^1/2)."""
    return 5.68e-12 * math.sqrt(T) * math.exp(-631515.0 / T) / _T5(T)


def rates_cgs(T, recomb="cen92"):
    """Rate coefficients (cm^3 s^-1) at temperature T (K).

    Keys: alpha_Hp, alpha_Hep, alpha_d, alpha_Hepp (recombination), gamma_eH0, gamma_eHe0,
    gamma_eHep (collisional ionisation).  recomb: "cen92" (default) or "vf96" (radiative
    recombination only; dielectronic and collisional rates are always Cen92/KWH).
    """
    if recomb not in ("cen92", "vf96"):
        raise ValueError(f"unknown recomb {recomb!r}")
    T = float(T)
    if not T > 0:
        raise ValueError("T must be positive")
    return dict(alpha_Hp=alpha_Hp(T, recomb), alpha_Hep=alpha_Hep(T, recomb),
                alpha_d=alpha_d(T), alpha_Hepp=alpha_Hepp(T, recomb),
                gamma_eH0=gamma_eH0(T), gamma_eHe0=gamma_eHe0(T), gamma_eHep=gamma_eHep(T))


# ---------------------------------------------------------------------------------------
# ionisation equilibrium
# ---------------------------------------------------------------------------------------
def _uvb_tuple(uvb):
    if uvb is None:
        return (0.0,) * 6
    uvb = tuple(float(v) for v in uvb)
    if len(uvb) != 6:
        raise ValueError("uvb must be (G_HI, G_HeI, G_HeII, e_HI, e_HeI, e_HeII)")
    return uvb


def _species_given_ne(ne, nH, r, uvb, y):
    """Abundances (per n_H) for a given ne (per n_H): KWH eqs 33-37, multiplied through by
    n_e,cgs = ne nH so that ne = 0 is regular.

    Balance per species, with n_e,cgs = ne nH:
      H0 :  n_H0 (G_eH0 n_e + G_gH0) = n_H+ alpha_H+ n_e
      He0:  n_He0 (G_eHe0 n_e + G_gHe0) = n_He+ (alpha_He+ + alpha_d) n_e
      He+:  n_He+ (G_eHe+ n_e + G_gHe+) = n_He++ alpha_He++ n_e
    Each (ionisation, recombination) pair is homogeneous in n_e when its photo-rate is
    zero; the ratio is then n_e-independent and the pair is evaluated at n_e,cgs = 1, which
    gives the correct ne -> 0 limit (purely collisional equilibrium, KWH eqs with G_g = 0).
    """
    G_H, G_He0, G_Hep = uvb[0], uvb[1], uvb[2]
    ne_cgs = ne * nH
    # hydrogen
    nH_ = ne_cgs if G_H > 0 else 1.0
    ion_H = r["gamma_eH0"] * nH_ + G_H
    rec_H = r["alpha_Hp"] * nH_
    nH0 = rec_H / (rec_H + ion_H)          # rec_H + ion_H > 0 always (alpha > 0 or G > 0)
    nHp = ion_H / (rec_H + ion_H)
    # helium:  n_He0 : n_He+ : n_He++ = B E : A E : A C
    n1 = ne_cgs if G_He0 > 0 else 1.0
    A = r["gamma_eHe0"] * n1 + G_He0                 # He0 -> He+
    B = (r["alpha_Hep"] + r["alpha_d"]) * n1         # He+ -> He0
    n2 = ne_cgs if G_Hep > 0 else 1.0
    C = r["gamma_eHep"] * n2 + G_Hep                 # He+ -> He++
    E = r["alpha_Hepp"] * n2                         # He++ -> He+
    if A == 0.0:                                     # He0 can not be ionised at all
        nHe0, nHep, nHepp = y, 0.0, 0.0
    else:                                            # then D > 0 (see docstring cases)
        D = B * E + A * E + A * C
        nHe0, nHep, nHepp = y * B * E / D, y * A * E / D, y * A * C / D
    return dict(nH0=nH0, nHp=nHp, nHe0=nHe0, nHep=nHep, nHepp=nHepp)


def _ne_supplied(sp):
    """KWH eq. 38: n_e = n_H+ + n_He+ + 2 n_He++."""
    return sp["nHp"] + sp["nHep"] + 2.0 * sp["nHepp"]


def _solve_ne(nH, r, uvb, y):
    """Root of f(ne) = ne - (n_H+ + n_He+ + 2 n_He++)(ne) on [0, 1 + 2y + small] (brentq).

    f is strictly increasing (more electrons -> more recombination -> fewer electrons), so
    the root is unique; f(0) <= 0 and f(ne_max) > 0 always.
    """
    ne_max = 1.0 + 2.0 * y + 1e-6

    def f(ne):
        return ne - _ne_supplied(_species_given_ne(ne, nH, r, uvb, y))

    f0 = f(0.0)
    if f0 == 0.0:                                    # fully neutral (nothing ionises)
        return 0.0
    return brentq(f, 0.0, ne_max, xtol=1e-300, rtol=4 * np.finfo(float).eps, maxiter=1000)


def abundances(nH, T, uvb=None, X=0.76, recomb="cen92"):
    """Equilibrium abundances per n_H (KWH eqs 33-38): dict nH0, nHp, nHe0, nHep, nHepp, ne.

    n_e is found with brentq (not the doc's damped fixed point), see _solve_ne.  With no
    UVB and T so low that no collisional ionisation happens, the gas is neutral, ne = 0.
    """
    y = _y_of_X(X)
    r = rates_cgs(T, recomb)
    u = _uvb_tuple(uvb)
    ne = _solve_ne(float(nH), r, u, y)
    sp = _species_given_ne(ne, float(nH), r, u, y)
    sp["ne"] = ne
    return sp


# ---------------------------------------------------------------------------------------
# cooling and heating
# ---------------------------------------------------------------------------------------
def _parts_given(nH, T, sp, r, z, uvb):
    """All contributions in erg cm^3 s^-1 (per nH^2) for given abundances sp."""
    ne, nH0, nHp, nHe0, nHep, nHepp = (sp["ne"], sp["nH0"], sp["nHp"], sp["nHe0"],
                                       sp["nHep"], sp["nHepp"])
    T5 = _T5(T)
    logT = math.log10(T)
    T_cmb = T_CMB0 * (1.0 + z)
    p = {}
    # collisional excitation (Black 1981 / Cen92; KWH Table 1)
    p["exc_H0"] = 7.5e-19 * math.exp(-118348.0 / T) / T5 * ne * nH0
    p["exc_Hep"] = 5.54e-17 * T ** -0.397 * math.exp(-473638.0 / T) / T5 * ne * nHep
    # collisional ionisation: ionisation energy x collisional rate (KWH Table 1)
    p["ion_H0"] = E_ION_H0 * r["gamma_eH0"] * ne * nH0
    p["ion_He0"] = E_ION_HE0 * r["gamma_eHe0"] * ne * nHe0
    p["ion_Hep"] = E_ION_HEP * r["gamma_eHep"] * ne * nHep
    # recombination: 1.036e-16 T alpha (KWH Table 1, e.g. 8.70e-27 T^1/2 ... for H+)
    p["rec_Hp"] = E_REC_PER_T * T * r["alpha_Hp"] * ne * nHp
    p["rec_Hep"] = E_REC_PER_T * T * r["alpha_Hep"] * ne * nHep
    p["rec_Hepp"] = E_REC_PER_T * T * r["alpha_Hepp"] * ne * nHepp
    # dielectronic recombination: 6.526e-11 alpha_d (KWH: 1.24e-13 T^-1.5 exp(-4.7e5/T)...)
    p["diel"] = E_DIEL * r["alpha_d"] * ne * nHep
    # free-free, Gaunt factor 1.1 + 0.34 exp(-(5.5 - log T)^2/3) (Spitzer 1978; KWH Table 1)
    p["ff"] = (FF_COEFF * math.sqrt(T) * (1.1 + 0.34 * math.exp(-(5.5 - logT) ** 2 / 3.0))
               * ne * (nHp + nHep + 4.0 * nHepp))
    # inverse Compton off the CMB (Ikeuchi & Ostriker 1986; KWH eq. 15 form):
    # 4 sigma_T a k_B/(m_e c) T_cmb^4 (T - T_cmb) n_e,cgs per volume -> / nH^2
    p["compton"] = COMPTON_COEFF * T_cmb ** 4 * (T - T_cmb) * ne / nH
    # photo-heating (KWH eq. 24): (n_H0 e_HI + n_He0 e_HeI + n_He+ e_HeII) n_H / n_H^2
    p["heat"] = (nH0 * uvb[3] + nHe0 * uvb[4] + nHep * uvb[5]) / nH
    return p


_COOL_KEYS = ("exc_H0", "exc_Hep", "ion_H0", "ion_He0", "ion_Hep", "rec_Hp", "rec_Hep",
              "rec_Hepp", "diel", "ff", "compton")


def lambda_parts(nH, T, z=0.0, uvb=None, X=0.76, recomb="cen92"):
    """Each process's contribution at equilibrium abundances, erg cm^3 s^-1 (per nH^2).

    Keys exc_H0, exc_Hep, ion_H0, ion_He0, ion_Hep, rec_Hp, rec_Hep, rec_Hepp, diel, ff,
    compton (cooling terms; compton < 0 if T < T_CMB) and heat (photo-heating, >= 0).
    """
    nH, T = float(nH), float(T)
    u = _uvb_tuple(uvb)
    r = rates_cgs(T, recomb)
    sp = abundances(nH, T, uvb, X, recomb)
    return _parts_given(nH, T, sp, r, float(z), u)


def _net(p):
    return sum(p[k] for k in _COOL_KEYS) - p["heat"]


def lambda_net(nH, T, z=0.0, uvb=None, X=0.76, recomb="cen92"):
    """(Lambda - H)/nH^2 in erg cm^3 s^-1 at equilibrium abundances (positive = cooling)."""
    return _net(lambda_parts(nH, T, z, uvb, X, recomb))


# ---------------------------------------------------------------------------------------
# u <-> T
# ---------------------------------------------------------------------------------------
def mu_of_ne(ne, X=0.76):
    """Mean molecular weight in m_H: mu = (1 + 4y)/(1 + y + ne)."""
    y = _y_of_X(X)
    return (1.0 + 4.0 * y) / (1.0 + y + ne)


def u_of_T(nH, T, z=0.0, uvb=None, X=0.76, gamma=5.0 / 3.0, recomb="cen92"):
    """Specific internal energy (erg/g) at T with the equilibrium ne:
    u = k_B T / ((gamma - 1) mu(ne) m_H)  (z accepted for symmetry with temperature())."""
    ne = abundances(nH, T, uvb, X, recomb)["ne"]
    return K_B * float(T) / ((gamma - 1.0) * mu_of_ne(ne, X) * M_H)


def _T_bracket(u, X, gamma):
    y = _y_of_X(X)
    c = (gamma - 1.0) * M_H * float(u) / K_B
    mu_min = (1.0 + 4.0 * y) / (1.0 + y + 1.0 + 2.0 * y)     # fully ionised
    mu_max = (1.0 + 4.0 * y) / (1.0 + y)                      # neutral
    return c, c * mu_min, c * mu_max


def temperature(nH, u, z=0.0, uvb=None, X=0.76, gamma=5.0 / 3.0, recomb="cen92"):
    """(T, ne) at fixed specific internal energy u (erg/g): root of
    g(T) = T - (gamma-1) mu(ne_eq(T)) m_H u / k_B with brentq on T between the fully
    ionised and neutral values of mu (z is accepted for symmetry; it does not enter)."""
    c, T_lo, T_hi = _T_bracket(u, X, gamma)

    def g(T):
        return T - c * mu_of_ne(abundances(nH, T, uvb, X, recomb)["ne"], X)

    if g(T_lo) >= 0.0:
        T = T_lo
    elif g(T_hi) <= 0.0:
        T = T_hi
    else:
        T = brentq(g, T_lo, T_hi, xtol=1e-300, rtol=4 * np.finfo(float).eps, maxiter=1000)
    return T, abundances(nH, T, uvb, X, recomb)["ne"]


def _temperature_fast(nH, u, uvb_t, X, gamma, recomb):
    """Same solution as temperature(), as a single brentq on ne: at fixed u, T is a
    function of ne, T(ne) = c (1+4y)/(1+y+ne), so solve ne = n_e,supplied(ne, T(ne)).
    F(ne) is strictly increasing (larger ne -> lower T and more recombination)."""
    y = _y_of_X(X)
    c, _, _ = _T_bracket(u, X, gamma)
    ne_max = 1.0 + 2.0 * y + 1e-6

    def T_of(ne):
        return c * (1.0 + 4.0 * y) / (1.0 + y + ne)

    def F(ne):
        T = T_of(ne)
        return ne - _ne_supplied(_species_given_ne(ne, nH, rates_cgs(T, recomb), uvb_t, y))

    if F(0.0) >= 0.0:
        ne = 0.0
    else:
        ne = brentq(F, 0.0, ne_max, xtol=1e-300, rtol=4 * np.finfo(float).eps, maxiter=1000)
    return T_of(ne), ne


# ---------------------------------------------------------------------------------------
# time evolution and equilibrium
# ---------------------------------------------------------------------------------------
def isochoric(nH, T0, t_eval, z=0.0, uvb=None, X=0.76, gamma=5.0 / 3.0, recomb="cen92",
              rtol=1e-8):
    """T at times t_eval (s) for gas cooling at fixed density rho = nH m_H / X:
    du/dt = -(nH^2/rho) Lambda_net(T(u)), u(0) = u_of_T(T0), integrated with
    scipy's Radau (implicit) at the given rtol (atol = rtol * 1e-6 * u0).

    The inner (T, ne) solve at each right-hand-side evaluation is the single brentq of
    _temperature_fast (identical solution to temperature()).
    """
    nH, z = float(nH), float(z)
    uvb_t = _uvb_tuple(uvb)
    rho = nH * M_H / X
    u0 = u_of_T(nH, T0, z, uvb, X, gamma, recomb)
    t_eval = np.asarray(t_eval, dtype=float)

    def rhs(t, s):
        u = s[0] * u0
        T, ne = _temperature_fast(nH, u, uvb_t, X, gamma, recomb)
        r = rates_cgs(T, recomb)
        sp = _species_given_ne(ne, nH, r, uvb_t, _y_of_X(X))
        sp["ne"] = ne
        lam = _net(_parts_given(nH, T, sp, r, z, uvb_t))
        return [-(nH * nH / rho) * lam / u0]

    sol = solve_ivp(rhs, (0.0, float(t_eval.max())), [1.0], method="Radau", t_eval=t_eval,
                    rtol=rtol, atol=rtol * 1e-6)
    if not sol.success:
        raise RuntimeError(sol.message)
    return np.array([_temperature_fast(nH, s * u0, uvb_t, X, gamma, recomb)[0]
                     for s in sol.y[0]])


def equilibrium_temperature(nH, z, uvb, X=0.76, recomb="cen92", T_lo=1e3, T_hi=1e6):
    """T where lambda_net = 0 (heating = cooling), brentq between 1e3 and 1e6 K."""
    def f(logT):
        return lambda_net(nH, 10.0 ** logT, z, uvb, X, recomb)

    return 10.0 ** brentq(f, math.log10(T_lo), math.log10(T_hi), xtol=1e-13, rtol=1e-14)


def cooling_time(nH, T, z=0.0, uvb=None, X=0.76, gamma=5.0 / 3.0, recomb="cen92"):
    """u / |du/dt| in s at (nH, T): t_cool = u rho / (nH^2 |Lambda_net|)."""
    rho = float(nH) * M_H / X
    u = u_of_T(nH, T, z, uvb, X, gamma, recomb)
    return u * rho / (float(nH) ** 2 * abs(lambda_net(nH, T, z, uvb, X, recomb)))
