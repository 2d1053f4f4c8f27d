"""The background cosmology of comoving runs: a(t), H(a) and the step integrals (galaxy_physics.md
§A.2), from an astropy.cosmology model.

With x = ln a the timeline variable of a comoving run, a step from x0 to x1 needs

    K_p(x0, x1) = ∫ dt / a^p = ∫_{x0}^{x1} dx / (a^p H(a)),     H(a) = H0 E(a),

for p = 0 (the physical time), p = 1 (the gravity kick ∫dt/a), p = 2 (the drift ∫dt/a²) and
p = 3(γ − 1) (the hydro kick ∫dt/a^(3(γ−1)), equal to the drift for γ = 5/3).  Each K_p is
integrated once on a uniform grid in x (8-point Gauss-Legendre per interval, exact to round-off
for this smooth integrand) and interpolated by cubic Hermite splines with the exact integrand as
the derivative (relative error ~ (Δx)^4 / 384, below 1e-12 with the default 4096 points).
`Static` is the same service for runs in physical time: x = t and every integral is Δt.

H0 is in code units: 0.1 (km/s)/(kpc/h) in the GADGET unit system with lengths in kpc/h.
"""
from __future__ import annotations

import numpy as np
from astropy.cosmology import LambdaCDM
from scipy.interpolate import CubicHermiteSpline

T_CMB = 2.7255          # K (Fixsen 2009), for the radiation density when radiation is on


class Static:
    """Physical time: the timeline variable is t, every step integral is t1 - t0, a = 1."""

    comoving = False

    def integral(self, p, x0, x1):
        return np.asarray(x1, dtype=float) - x0

    def dx(self, dt, x):
        """Timeline interval of a physical time step dt at x."""
        return np.asarray(dt, dtype=float)

    def a(self, x):
        return np.ones_like(np.asarray(x, dtype=float))

    def H(self, x):
        return np.zeros_like(np.asarray(x, dtype=float))


class Comoving:
    """FLRW background with the step integrals K_p tabulated in x = ln a over [a_begin, a_end]."""

    comoving = True

    def __init__(self, model, H0, a_begin, a_end, powers=(0.0, 1.0, 2.0), n=4096):
        """model: an astropy FLRW cosmology (only E(z) is used); H0 in code units; powers: the
        exponents p of the tables (add 3 (gamma - 1) for the hydro kick)."""
        if not 0.0 < a_begin < a_end:
            raise ValueError(f"a_begin = {a_begin:g}, a_end = {a_end:g}: need 0 < a_begin < a_end")
        self.model, self.H0 = model, float(H0)
        self.x = np.linspace(np.log(a_begin), np.log(a_end), n)
        nodes, weights = np.polynomial.legendre.leggauss(8)
        half = 0.5 * np.diff(self.x)
        xq = (0.5 * (self.x[1:] + self.x[:-1]))[:, None] + half[:, None] * nodes
        Hq = self._H_of_x(xq)
        Hx = self._H_of_x(self.x)
        self._tables = {}
        for p in powers:
            steps = half * np.sum(weights / (np.exp(p * xq) * Hq), axis=1)
            K = np.concatenate([[0.0], np.cumsum(steps)])
            self._tables[float(p)] = CubicHermiteSpline(self.x, K, 1.0 / (np.exp(p * self.x) * Hx))
        self._x_of_t = CubicHermiteSpline(self._tables[0.0](self.x), self.x, Hx)

    @classmethod
    def from_parameters(cls, Omega0, OmegaLambda, OmegaBaryon, HubbleParam, H0, a_begin, a_end,
                        radiation=False, powers=(0.0, 1.0, 2.0), n=4096):
        """GADGET's parameters; radiation adds photons and massless neutrinos for T_CMB (and
        then Omega_k = 1 - Omega0 - OmegaLambda - Omega_r)."""
        model = LambdaCDM(H0=100.0 * HubbleParam, Om0=Omega0, Ode0=OmegaLambda,
                          Ob0=OmegaBaryon, Tcmb0=T_CMB if radiation else 0.0)
        return cls(model, H0, a_begin, a_end, powers, n)

    def _H_of_x(self, x):
        return self.H0 * self.model.efunc(np.exp(-np.asarray(x, dtype=float)) - 1.0)

    def _check(self, x):
        x = np.asarray(x, dtype=float)
        if np.any(x < self.x[0] - 1e-12) or np.any(x > self.x[-1] + 1e-12):
            raise ValueError(f"ln a = {x} outside the table [{self.x[0]:.6g}, {self.x[-1]:.6g}]")
        return x

    def integral(self, p, x0, x1):
        """K_p(x0, x1) = ∫ dt / a^p between ln a = x0 and x1."""
        table = self._tables[float(p)]
        return table(self._check(x1)) - table(self._check(x0))

    def dx(self, dt, x):
        """Timeline interval of a short physical time step dt at x: Δ ln a = H(a) dt."""
        return self.H(x) * dt

    def a(self, x):
        return np.exp(x)

    def H(self, x):
        """H(a) = H0 E(a) at ln a = x."""
        return self._H_of_x(self._check(x))

    def time(self, x):
        """Physical time since a_begin at ln a = x."""
        return self._tables[0.0](self._check(x))

    def x_at_time(self, t):
        """ln a at physical time t since a_begin (the inverse of `time`)."""
        return self._x_of_t(t)
