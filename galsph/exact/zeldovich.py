"""The Zel'dovich (1970) pancake before shell crossing: one plane wave in an Einstein-de Sitter
universe (galaxy_physics.md §C.6; Springel 2010, eqs. 127-130).

Units: comoving lengths in kpc/h, velocities in km/s, H0 = 0.1 (km/s)/(kpc/h) (§A.1).  Both
the Lagrangian coordinate q and the comoving position x are measured from the pancake plane
(q = x = 0, where the caustic forms) along the wave, one wavelength lambda = 2 pi / k per
period; the pancake generator (galsph/ics/pancake.py) puts that plane at the box centre,
so x here is x_box - L/2.  With the growth factor D(z) = (1 + z_c)/(1 + z) (proportional to a
in EdS; D = 1 at the caustic redshift z_c):

    x(q, z)       = q - D sin(kq) / k
    rho/rho_bar   = (dx/dq)^-1 = 1 / (1 - D cos(kq))       (comoving density over its mean)
    v_pec(q, z)   = a dx/dt = -H0 (1 + z_c) (1 + z)^(-1/2) sin(kq) / k   (H = H0 a^-3/2)
    T(q, z)       = T_i [(1 + z)/(1 + z_i)]^(3(gamma-1)) (rho/rho_bar)^(gamma-1)

T is the adiabatic temperature (A = P_phys / rho_phys^gamma the same for all gas, as in
SWIFT's IC and analytic curve): T_i is the temperature at z_i of gas at the mean density, so
T(z_i) = T_i (rho/rho_bar)^(2/3) for gamma = 5/3, and T falls as (1 + z)^2 at fixed comoving
density.  All of it holds for z > z_c only (x(q) is monotonic there); at z <= z_c the caustic
has formed and the functions raise ValueError.
"""
from __future__ import annotations

import numpy as np

H0_CODE = 0.1               # (km/s)/(kpc/h): 100 h km/s/Mpc with h absorbed in the length unit
WAVELENGTH = 64000.0        # kpc/h (64 Mpc/h, §C.6)


def growth(z, z_c=1.0):
    """D(z) = (1 + z_c)/(1 + z), the amplitude of the displacement in units of 1/k; raises
    ValueError unless z > z_c (after the caustic the single-stream solution does not hold)."""
    z = np.asarray(z, dtype=np.float64)
    if not np.all(z > z_c):
        raise ValueError(f"z = {np.min(z):g}: the Zel'dovich solution holds before the caustic "
                         f"only, need z > z_c = {z_c:g}")
    return (1.0 + z_c) / (1.0 + z)


def comoving_position(q, z, z_c=1.0, wavelength=WAVELENGTH):
    """x(q, z) = q - D sin(kq)/k (comoving kpc/h, from the pancake plane)."""
    q = np.asarray(q, dtype=np.float64)
    k = 2.0 * np.pi / wavelength
    return q - growth(z, z_c) * np.sin(k * q) / k


def density(q, z, z_c=1.0, wavelength=WAVELENGTH):
    """rho/rho_bar = 1 / (1 - D cos(kq)) (comoving density over its mean; mass conservation
    rho dx = rho_bar dq)."""
    q = np.asarray(q, dtype=np.float64)
    k = 2.0 * np.pi / wavelength
    return 1.0 / (1.0 - growth(z, z_c) * np.cos(k * q))


def peculiar_velocity(q, z, z_c=1.0, wavelength=WAVELENGTH, H0=H0_CODE):
    """v_pec = a dx/dt = -H0 (1 + z_c) (1 + z)^(-1/2) sin(kq)/k (physical km/s for H0 in
    (km/s)/(kpc/h) and lengths in kpc/h).  GADGET's IC velocity is v_pec / sqrt(a) =
    -H0 (1 + z_c) sin(kq)/k."""
    q = np.asarray(q, dtype=np.float64)
    z = np.asarray(z, dtype=np.float64)
    k = 2.0 * np.pi / wavelength
    growth(z, z_c)                                              # the z > z_c check
    return -H0 * (1.0 + z_c) / np.sqrt(1.0 + z) * np.sin(k * q) / k


def temperature(q, z, z_c=1.0, wavelength=WAVELENGTH, T_i=100.0, z_i=100.0, gamma=5.0 / 3.0):
    """T = T_i [(1 + z)/(1 + z_i)]^(3(gamma-1)) (rho/rho_bar)^(gamma-1) (K; adiabatic,
    T proportional to rho_phys^(gamma-1) with rho_phys = rho (1 + z)^3; T_i at z_i and the mean
    density)."""
    g1 = gamma - 1.0
    z = np.asarray(z, dtype=np.float64)
    return T_i * ((1.0 + z) / (1.0 + z_i)) ** (3.0 * g1) * density(q, z, z_c, wavelength) ** g1


def lagrangian_coordinate(x, z, z_c=1.0, wavelength=WAVELENGTH, max_iter=200):
    """q(x, z), the inverse of x(q, z) (any real x: q(x + n lambda) = q(x) + n lambda).

    Vectorised Newton iteration on f(q) = q - D sin(kq)/k - x, f' = 1 - D cos(kq) > 0, kept
    inside a bisection bracket that starts at [-lambda/2, lambda/2] (f is monotonic and
    x(+-lambda/2) = +-lambda/2); a Newton step that leaves the bracket is replaced by its
    midpoint.  Converged when the step or the bracket is below 1e-15 lambda (near the caustic
    f' -> 0 at the root and Newton is only linear there; the bracket guarantees progress)."""
    x = np.asarray(x, dtype=np.float64)
    D = growth(z, z_c) * np.ones_like(x)
    k = 2.0 * np.pi / wavelength
    half = 0.5 * wavelength
    shift = np.floor((x + half) / wavelength) * wavelength
    x0 = x - shift                                              # in [-lambda/2, lambda/2)
    lo = np.full_like(x0, -half)
    hi = np.full_like(x0, half)
    tol = 1e-15 * wavelength
    q = x0.copy()
    for _ in range(max_iter):
        f = q - D * np.sin(k * q) / k - x0
        lo = np.where(f < 0.0, q, lo)
        hi = np.where(f > 0.0, q, hi)
        with np.errstate(divide="ignore", invalid="ignore"):
            new = q - f / (1.0 - D * np.cos(k * q))
        outside = ~((new > lo) & (new < hi))
        new = np.where(outside & (f != 0.0), 0.5 * (lo + hi), np.where(f == 0.0, q, new))
        done = (np.abs(new - q) <= tol) | (hi - lo <= tol)
        q = new
        if np.all(done):
            break
    else:
        raise RuntimeError("Zel'dovich inversion x -> q did not converge")
    return q + shift


def pancake_profile(x, z, z_c=1.0, wavelength=WAVELENGTH, T_i=100.0, z_i=100.0,
                    gamma=5.0 / 3.0, H0=H0_CODE):
    """The solution at comoving positions x (from the pancake plane; x_box - L/2 for the
    generated ICs): a dict of q, rho (rho/rho_bar), v (v_pec, km/s) and T (K)."""
    q = lagrangian_coordinate(x, z, z_c, wavelength)
    return {"q": q, "rho": density(q, z, z_c, wavelength),
            "v": peculiar_velocity(q, z, z_c, wavelength, H0),
            "T": temperature(q, z, z_c, wavelength, T_i, z_i, gamma)}
