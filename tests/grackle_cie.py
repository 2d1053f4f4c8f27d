"""Independent CIE primordial cooling curve from grackle (gracklepy 1.2 / libgrackle 3.4.1).

grackle_cie_curve(logT, nH=1.0) -> (Lambda/nH^2 [erg cm^3 s^-1], positive = net cooling)
grackle_cie_state(logT, nH=1.0) -> dict with Lambda/nH^2 and n_e/n_H, n_HI/n_H, n_HII/n_H,
                                   n_HeI/n_H, n_HeII/n_H, n_HeIII/n_H, T (grackle), mu

Settings (no data file needed): primordial_chemistry=1 (HI,HII,HeI,HeII,HeIII,e),
metal_cooling=0, UVbackground=0, with_radiative_cooling=1 (cooling off only while
iterating the chemistry to equilibrium), use_radiative_transfer=0,
self_shielding_method=0, H2 off (primordial_chemistry=1), dust off,
cmb_temperature_floor=0, CaseBRecombination=0 (grackle default, i.e. case A),
HydrogenFractionByMass=0.76, Gamma=5/3, proper (non-comoving) units, z=0
(a_value=1).  CMB Compton cooling cannot be switched off in grackle's
primordial network; it is included at z=0: 5.65e-36 (T-2.73) n_e erg/cm^3/s,
i.e. <~1e-35 T n_e, negligible vs. bremsstrahlung at nH=1 (0.003% at 1e8 K; it scales
as 1/nH, 2.6% at nH=1e-3).  The CIE abundances are exactly nH-independent (k57/k58
H-H, H-He collisional ionisation scale like n^2 too); Lambda/nH^2 depends on nH only via
Compton and the n_e^2 n_HeII terms ceHeI/ciHeIS (4e-4 at nH=100).

Pitfall: grackle's C library uses mh = 1.67262171e-24 (phys_constants.h), gracklepy's
python constant mass_hydrogen_cgs is 1.6737e-24; we use grackle's value for n_H.

Units: density_units = grackle's mh, so code density 1 = 1 mh cm^-3,
length_units = 1 kpc, time_units = 1 Myr; all outputs are converted to cgs.
grackle's cooling_time is negative for net cooling; we return
Lambda/nH^2 = -e_cgs * rho_cgs / t_cool_cgs / nH^2 (positive = cooling).
"""
import numpy as np

import gracklepy
from gracklepy import chemistry_data, FluidContainer
from gracklepy.utilities.physical_constants import (
    mass_hydrogen_cgs, sec_per_Myr, cm_per_kpc, boltzmann_constant_cgs)

X_H = 0.76
MH_GRACKLE = 1.67262171e-24  # grackle's internal mh (phys_constants.h); gracklepy's python mass_hydrogen_cgs is 1.6737e-24
GAMMA = 5.0 / 3.0
_TINY = 1e-20  # relative floor for species (in units of the total density)


def _make_chemistry():
    c = chemistry_data()
    c.use_grackle = 1
    c.with_radiative_cooling = 1
    c.primordial_chemistry = 1
    c.metal_cooling = 0
    c.dust_chemistry = 0
    c.UVbackground = 0
    c.use_radiative_transfer = 0
    c.self_shielding_method = 0
    c.H2_self_shielding = 0
    c.cmb_temperature_floor = 0
    c.CaseBRecombination = 0          # grackle default (case A)
    c.HydrogenFractionByMass = X_H
    c.Gamma = GAMMA
    c.three_body_rate = 0
    c.cie_cooling = 0
    c.Compton_xray_heating = 0
    c.use_volumetric_heating_rate = 0
    c.use_specific_heating_rate = 0
    c.comoving_coordinates = 0
    c.a_units = 1.0
    c.a_value = 1.0                   # z = 0 (CMB Compton at T_CMB = 2.73 K)
    c.density_units = MH_GRACKLE        # code density 1 = 1 grackle-mh per cm^3
    c.length_units = cm_per_kpc
    c.time_units = sec_per_Myr
    c.set_velocity_units()
    if c.initialize() == 0:
        raise RuntimeError("grackle initialisation failed")
    return c


def _set_energy(fc, T):
    """Set internal energy so that grackle's temperature equals T (for current species)."""
    c = fc.chemistry_data
    # mean molecular weight from species (grackle convention: e_density = n_e m_H)
    n = (fc["HI_density"] + fc["HII_density"] + fc["e_density"]
         + (fc["HeI_density"] + fc["HeII_density"] + fc["HeIII_density"]) / 4.0)
    mu = fc["density"] / n
    fc["internal_energy"][:] = T / (c.temperature_units * mu * (c.Gamma - 1.0))
    return mu


def _rate_cgs(c, name, T, three_body=False):
    """Interpolate grackle's own rate table (linear in ln T, as lookup_cool_rates1d_g does)
    and convert from code units to cgs (cm^3 s^-1)."""
    tab = np.asarray(getattr(c, name))
    lnTb = np.linspace(np.log(c.TemperatureStart), np.log(c.TemperatureEnd), tab.size)
    kunit = (c.a_units ** 3 * MH_GRACKLE) / (c.density_units * c.time_units)
    return np.interp(np.log(T), lnTb, tab) * kunit


def _table_equilibrium(c, T, nH):
    """CIE abundances (per n_H) from grackle's tabulated k1..k6, k57, k58."""
    k1, k2, k3, k4, k5, k6, k57, k58 = (_rate_cgs(c, k, T) for k in
                                        ("k1", "k2", "k3", "k4", "k5", "k6", "k57", "k58"))
    y = (1.0 - X_H) / (4.0 * X_H)          # n_He/n_H
    r1 = k3 / k4                           # HeII/HeI
    r2 = k5 / k6                           # HeIII/HeII
    fHeI = 1.0 / (1.0 + r1 + r1 * r2)
    fHeII, fHeIII = r1 * fHeI, r1 * r2 * fHeI
    xHI = np.full_like(T, 0.5)
    for _ in range(200):
        ne = (1.0 - xHI) + y * (fHeII + 2.0 * fHeIII)
        # per-n_H form: xHI (k1 ne + k57 xHI + k58 y fHeI) = k2 ne (1 - xHI)  (nH cancels)
        ion = k1 * ne + k57 * xHI + k58 * y * fHeI
        new = k2 * ne / (k2 * ne + ion)
        if np.max(np.abs(new - xHI) / np.maximum(new, 1e-30)) < 1e-13:
            xHI = new
            break
        xHI = 0.5 * (xHI + new)
    return xHI, fHeI, fHeII, fHeIII, y


def _initial_guess(fc, T, rho, nH):
    xHI, fHeI, fHeII, fHeIII, y = _table_equilibrium(fc.chemistry_data, T, nH)
    H = X_H * rho
    He = (1.0 - X_H) * rho
    fc["HI_density"][:] = xHI * H
    fc["HII_density"][:] = (1.0 - xHI) * H
    fc["HeI_density"][:] = fHeI * He
    fc["HeII_density"][:] = fHeII * He
    fc["HeIII_density"][:] = fHeIII * He
    fc["e_density"][:] = (fc["HII_density"] + fc["HeII_density"] / 4.0
                          + fc["HeIII_density"] / 2.0)


_FIELDS = ["HI_density", "HII_density", "HeI_density", "HeII_density",
           "HeIII_density", "e_density"]


def _max_change(fc, old, floor):
    change = 0.0
    for f in _FIELDS:
        # relative change, ignoring species below `floor` (1e-12 of total density)
        scale = np.maximum(np.abs(old[f]), floor)
        change = max(change, np.max(np.abs(fc[f] - old[f]) / scale))
    return change


def grackle_cie_state(logT_array, nH=1.0, start="table", tol=1e-6, max_iter=2000):
    """CIE state from grackle.

    start="table"  : seed the species with the algebraic equilibrium of grackle's own
                     tabulated k1..k6, k57, k58 (interpolated like grackle does), then
                     run grackle's solve_chemistry at fixed T for 4 x 0.5 Myr/nH and require
                     the species to stay put (rel. change < tol).  Fast (~0.1 s).
    start="ionized": brute force, independent of the algebra: start fully ionised and
                     let solve_chemistry relax at fixed T (dt grows 1.5x per call up to
                     10 Myr/nH, resetting e to the target T after every call) until a 10 Myr
                     call changes no species by more than tol.  Slow (tens of s).
    """
    logT = np.atleast_1d(np.asarray(logT_array, dtype=float))
    T = 10.0 ** logT
    c = _make_chemistry()
    npts = T.size
    fc = FluidContainer(c, npts)

    rho_cgs = nH * MH_GRACKLE / X_H
    rho = rho_cgs / c.density_units
    fc["density"][:] = rho
    for v in ("x_velocity", "y_velocity", "z_velocity"):
        fc[v][:] = 0.0
    floor = 1e-12 * rho
    myr = sec_per_Myr / c.time_units

    # chemistry at fixed T: cooling switched off during solve_chemistry, and the
    # internal energy reset to the target T (mu changes with ionisation) after each call
    c.with_radiative_cooling = 0
    if start == "table":
        _initial_guess(fc, T, rho, nH)
        _set_energy(fc, T)
        # grackle's substep in these CIE states is ~1.6e-4 Myr/nH, so keep dt <= 0.5 Myr/nH
        # (default max_iterations=10000 subcycles; it prints a warning above 5000)
        schedule = [0.5 / nH] * 4
        for it, dt in enumerate(schedule):
            old = {f: fc[f].copy() for f in _FIELDS}
            fc.solve_chemistry(dt * myr)
            _set_energy(fc, T)
            change = _max_change(fc, old, floor)
        converged = change < tol
    elif start == "ionized":
        tiny = 1e-20 * rho
        fc["HI_density"][:] = tiny
        fc["HII_density"][:] = X_H * rho
        fc["HeI_density"][:] = tiny
        fc["HeII_density"][:] = tiny
        fc["HeIII_density"][:] = (1.0 - X_H) * rho
        fc["e_density"][:] = fc["HII_density"] + fc["HeIII_density"] / 2.0
        _set_energy(fc, T)
        c.max_iterations = 1000000
        dt, dtmax, converged = 1e-3, 10.0 / nH, False
        for it in range(max_iter):
            old = {f: fc[f].copy() for f in _FIELDS}
            fc.solve_chemistry(dt * myr)
            _set_energy(fc, T)
            change = _max_change(fc, old, floor)
            if dt >= dtmax and change < tol:
                converged = True
                break
            dt = min(1.5 * dt, dtmax)
    else:
        raise ValueError(start)
    c.with_radiative_cooling = 1
    if not converged:
        raise RuntimeError(f"CIE iteration not converged (max rel change {change:.2e})")

    mu = _set_energy(fc, T)
    fc.calculate_temperature()
    fc.calculate_cooling_time()

    e_cgs = fc["internal_energy"] * c.energy_units          # erg/g
    tcool_cgs = fc["cooling_time"] * c.time_units            # s (negative = cooling)
    rho_proper = fc["density"] * c.density_units             # g/cm^3
    nH_g = X_H * rho_proper / MH_GRACKLE
    # net cooling rate per unit volume, positive = cooling
    Lam = -e_cgs * rho_proper / tcool_cgs / nH_g ** 2

    # number densities relative to n_H (grackle mass-density convention:
    # H species in m_H units, He species in 4 m_H units, e_density = n_e m_H)
    nHc = fc["HI_density"] + fc["HII_density"]
    out = dict(
        logT=logT, T=np.array(fc["temperature"]), mu=mu, Lambda=Lam,
        ne=fc["e_density"] / nHc,
        nHI=fc["HI_density"] / nHc, nHII=fc["HII_density"] / nHc,
        nHeI=fc["HeI_density"] / 4 / nHc, nHeII=fc["HeII_density"] / 4 / nHc,
        nHeIII=fc["HeIII_density"] / 4 / nHc, iterations=it + 1,
    )
    return out


def grackle_cie_curve(logT_array, nH=1.0):
    """Lambda/nH^2 [erg cm^3 s^-1] (net, positive = cooling) at CIE from grackle."""
    return grackle_cie_state(logT_array, nH=nH)["Lambda"]


if __name__ == "__main__":
    import time
    logT = np.round(np.arange(4.0, 8.0 + 1e-9, 0.05), 2)
    t0 = time.perf_counter()
    s = grackle_cie_state(logT)
    dt = time.perf_counter() - t0
    print(f"gracklepy {gracklepy.__version__}: {logT.size} points in {dt:.3f} s, "
          f"{s['iterations']} solve_chemistry calls (start=table)")
    import sys
    if "--check" in sys.argv:   # brute-force relaxation from the fully ionised state (~30 s)
      t0 = time.perf_counter()
      s2 = grackle_cie_state(logT, start="ionized")
      dt2 = time.perf_counter() - t0
      print(f"brute-force check (start=ionized): {dt2:.2f} s, {s2['iterations']} calls, "
            f"max |Lambda ratio - 1| = {np.abs(s2['Lambda'] / s['Lambda'] - 1).max():.2e}, "
            f"max |ne ratio - 1| = {np.abs(s2['ne'] / s['ne'] - 1).max():.2e}")
    i1 = np.argmax(np.where(logT < 4.6, s["Lambda"], 0))
    i2 = np.argmax(np.where((logT > 4.6) & (logT < 5.5), s["Lambda"], 0))
    print(f"H peak  : logT={logT[i1]:.2f}  Lambda/nH^2={s['Lambda'][i1]:.4e}")
    print(f"He+ peak: logT={logT[i2]:.2f}  Lambda/nH^2={s['Lambda'][i2]:.4e}")
    np.savetxt("/tmp/grackle/grackle_cie.txt",
               np.column_stack([logT, s["Lambda"], s["ne"], s["nHI"], s["nHeII"]]),
               fmt=["%.2f", "%.6e", "%.6e", "%.6e", "%.6e"],
               header=("grackle (gracklepy %s, libgrackle 3.4.1) CIE primordial cooling, "
                       "primordial_chemistry=1, X=0.76, case A, z=0 Compton, nH=1 cm^-3\n"
                       "log10T  Lambda/nH^2[erg cm^3 s^-1]  n_e/n_H  n_HI/n_H  n_HeII/n_H")
               % gracklepy.__version__)
    Tmax = np.abs(s["T"] / 10 ** logT - 1).max()
    print("max |T_grackle/T - 1| =", Tmax)
