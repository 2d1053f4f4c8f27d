"""Linear theory of a background cosmology: the growth factors of Lagrangian perturbation theory
and the linear matter power spectrum (galaxy_physics.md §C.1-C.2).

Growth.  In x = ln a, with E(a) = H/H0 and Omega_m(a) = Omega0 a^-3 / E^2, the first- and
second-order growing modes solve (Bouchet et al. 1995; Scoccimarro 1998)

    D1'' + (2 + dlnE/dx) D1' = (3/2) Omega_m(a) D1,
    D2'' + (2 + dlnE/dx) D2' - (3/2) Omega_m(a) D2 = -(3/2) Omega_m(a) D1^2,

integrated from a = 1e-8 (matter era: D1 = a, D2 = -(3/7) a^2, the Einstein-de Sitter modes;
with radiation, Meszaros's D1 = y + 2/3, y = a Omega0 / Omega_r), so the growth rates
f_n = dln D_n / dln a are exact for any E(a) (matter, curvature, Lambda, radiation) rather than
the fits f1 = Omega_m^(5/9), D2 = -(3/7) D1^2 Omega_m^(-1/143).  D1 is normalised to a in the
matter era (D1(1) = 0.779 for a flat Omega0 = 0.3).

Power.  P(k) = A k^n_s T(k)^2 with the Eisenstein & Hu (1998) "no-wiggle" transfer function
(their eqs 26-31; k in h/Mpc), a tabulated P(k) (CAMB's matterpower format: k [h/Mpc],
P [(Mpc/h)^3] at z = 0), or colossus's models; normalised to

    sigma^2(R) = ∫ dk k^2 P(k) W(kR)^2 / (2 pi^2),   W(y) = 3 (sin y - y cos y) / y^3

at R = 8 Mpc/h, and scaled to other times by (D1(a) / D1(1))^2.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

A_START = 1e-8
T_CMB = 2.7255                  # K


class Growth:
    """D1, f1, D2, f2 of an astropy FLRW model (Om0, Ok0, Ode0, and Ogamma0 + Onu0 with
    radiation) between A_START and a_max."""

    def __init__(self, model, a_max=1.0):
        Om, Ok, OL = float(model.Om0), float(model.Ok0), float(model.Ode0)
        Or = float(model.Ogamma0 + model.Onu0) if model.Tcmb0.value > 0 else 0.0

        def E2(a):
            return Or / a ** 4 + Om / a ** 3 + Ok / a ** 2 + OL

        def rhs(x, y):
            a = np.exp(x)
            e2 = E2(a)
            dlnE = -(4.0 * Or / a ** 4 + 3.0 * Om / a ** 3 + 2.0 * Ok / a ** 2) / (2.0 * e2)
            om = Om / a ** 3 / e2
            d1, d1p, d2, d2p = y
            return [d1p, -(2.0 + dlnE) * d1p + 1.5 * om * d1,
                    d2p, -(2.0 + dlnE) * d2p + 1.5 * om * (d2 - d1 * d1)]

        a0 = A_START
        if Or > 0:                      # Meszaros, normalised to a deep in the matter era
            a_eq = Or / Om
            d1, d1p = a0 + 2.0 * a_eq / 3.0, a0
        else:
            d1, d1p = a0, a0
        self.Omega0, self.E2 = Om, E2
        from scipy.integrate import solve_ivp    # (not imported by every run)
        sol = solve_ivp(rhs, (np.log(a0), np.log(a_max)),
                        [d1, d1p, -3.0 / 7.0 * d1 ** 2, -6.0 / 7.0 * d1 * d1p],
                        method="DOP853", dense_output=True, rtol=1e-11, atol=1e-30)
        if not sol.success:
            raise RuntimeError(f"growth equations: {sol.message}")
        self._sol, self.a_max = sol.sol, float(a_max)

    def _at(self, row, a):
        """(D_n, dD_n/dln a) at a, from the integrator's dense output (7th order)."""
        a = np.asarray(a, dtype=float)
        if np.any(a < A_START) or np.any(a > self.a_max * (1 + 1e-12)):
            raise ValueError(f"a = {a}: outside the growth solution [{A_START:g}, "
                             f"{self.a_max:g}]")
        y = self._sol(np.log(np.minimum(a, self.a_max)).ravel())
        return y[row].reshape(a.shape), y[row + 1].reshape(a.shape)

    def D1(self, a):
        """First-order growth factor, -> a in the matter era."""
        return self._at(0, a)[0]

    def f1(self, a):
        """dln D1 / dln a."""
        d, dd = self._at(0, a)
        return dd / d

    def D2(self, a):
        """Second-order growth factor (negative; -(3/7) D1^2 in Einstein-de Sitter)."""
        return self._at(2, a)[0]

    def f2(self, a):
        """dln D2 / dln a (2 in Einstein-de Sitter)."""
        d, dd = self._at(2, a)
        return dd / d

    def Omega_m(self, a):
        a = np.asarray(a, dtype=float)
        return self.Omega0 / a ** 3 / self.E2(a)


def eisenstein_hu(k, Omega0, OmegaBaryon, h, T_cmb=T_CMB):
    """Eisenstein & Hu (1998) no-wiggle transfer function at k (h/Mpc), eqs 26-31:
    T = L0 / (L0 + C0 q^2), q = k Theta^2 / Gamma_eff, Gamma_eff = Omega0 h (alpha +
    (1 - alpha) / (1 + (0.43 k s)^4))."""
    k = np.asarray(k, dtype=float) * h                   # 1/Mpc
    om, fb = Omega0 * h * h, OmegaBaryon / Omega0
    ob = OmegaBaryon * h * h
    theta = T_cmb / 2.7
    s = 44.5 * np.log(9.83 / om) / np.sqrt(1.0 + 10.0 * ob ** 0.75)          # Mpc
    alpha = 1.0 - 0.328 * np.log(431.0 * om) * fb + 0.38 * np.log(22.3 * om) * fb * fb
    gamma_eff = om * (alpha + (1.0 - alpha) / (1.0 + (0.43 * k * s) ** 4))   # Omega0 h^2
    q = k * theta ** 2 / gamma_eff                       # k in 1/Mpc over Omega h^2
    L0 = np.log(2.0 * np.e + 1.8 * q)
    C0 = 14.2 + 731.0 / (1.0 + 62.5 * q)
    return L0 / (L0 + C0 * q * q)


def tophat_sigma(k, P, R):
    """sigma(R) of a tabulated P(k) (k log-spaced, trapezoid in ln k), R in the units of 1/k."""
    y = np.outer(np.atleast_1d(R), k)
    with np.errstate(invalid="ignore", divide="ignore"):
        W = np.where(y > 1e-3, 3.0 * (np.sin(y) - y * np.cos(y)) / y ** 3, 1.0 - y * y / 10.0)
    integrand = k ** 3 * P * W ** 2 / (2.0 * np.pi ** 2)
    return np.sqrt(np.trapezoid(integrand, np.log(k), axis=-1)).reshape(np.shape(R))


def read_camb(path):
    """(k [h/Mpc], P [(Mpc/h)^3]) of a CAMB matterpower file: two columns, '#' comments;
    ValueError naming the fault."""
    path = Path(path)
    try:
        data = np.loadtxt(path, comments="#", ndmin=2)
    except ValueError as e:
        raise ValueError(f"{path}: not a two-column table of numbers ({e})") from None
    if data.shape[1] < 2 or len(data) < 4:
        raise ValueError(f"{path}: needs >= 4 rows of k [h/Mpc] and P(k) [(Mpc/h)^3]")
    k, P = data[:, 0], data[:, 1]
    if not (np.all(np.isfinite(data[:, :2])) and np.all(k > 0) and np.all(P > 0)):
        raise ValueError(f"{path}: k and P must be positive finite numbers")
    if not np.all(np.diff(k) > 0):
        raise ValueError(f"{path}: k must increase from row to row")
    return k, P


class LinearPower:
    """P(k, a = 1) in (Mpc/h)^3 at k in h/Mpc, normalised to sigma_8 (or as tabulated when
    sigma_8 = 0), with kind "eisenstein_hu", "camb" (a table) or "colossus:<model>"."""

    K_MIN, K_MAX = 1e-5, 1e3

    def __init__(self, kind, Omega0, OmegaBaryon, h, n_s=0.965, sigma_8=0.81, table=None,
                 colossus_params=None):
        self.kind, self.n_s = kind, float(n_s)
        if kind == "eisenstein_hu":
            self._shape = lambda k: k ** self.n_s * eisenstein_hu(k, Omega0, OmegaBaryon, h) ** 2
        elif kind == "camb":
            kt, Pt = table
            self.k_range = (float(kt[0]), float(kt[-1]))
            lk, lP = np.log(kt), np.log(Pt)
            self._shape = lambda k: np.exp(np.interp(np.log(k), lk, lP, left=-np.inf,
                                                     right=-np.inf))
        elif kind.startswith("colossus:"):
            from colossus.cosmology import cosmology as cc
            cosmo = cc.setCosmology("galsph", **(colossus_params or {}), persistence="")
            model = kind.split(":", 1)[1]
            self._shape = lambda k: cosmo.matterPowerSpectrum(k, 0.0, model=model)
        else:
            raise ValueError(f"power spectrum {kind!r}: must be eisenstein_hu, camb or "
                             "colossus:<model>")
        self.A = 1.0
        if sigma_8 > 0:
            self.A = (sigma_8 / self.sigma(8.0)) ** 2

    def __call__(self, k):
        """P(k) at a = 1, (Mpc/h)^3, k in h/Mpc (0 at k = 0)."""
        k = np.asarray(k, dtype=float)
        out = np.zeros(k.shape)
        pos = k > 0
        out[pos] = self.A * self._shape(k[pos])
        return out

    def sigma(self, R):
        """sigma(R) at a = 1, R in Mpc/h."""
        lo, hi = getattr(self, "k_range", (self.K_MIN, self.K_MAX))
        k = np.geomspace(max(lo, self.K_MIN), min(hi, self.K_MAX), 16384)
        return tophat_sigma(k, self(k), R)
