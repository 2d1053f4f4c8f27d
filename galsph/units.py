"""Code units: GADGET defaults (kpc, 1e10 Msun, km/s), so `yt.load` needs no unit_base.

The physical constants are unyt's (yt's unit library: its CODATA and IAU values), written out
here so that a run does not import unyt and sympy (~60 MB and 1 s at start-up);
tests/test_units.py checks each against unyt.  Hydro test problems are dimensionless and
simply read as numbers in these units.
"""
from __future__ import annotations

import numpy as np

# cgs values of unyt 3: kpc, Msun, G, k_B, m_H (yt's mp), m_e, c, sigma_T, sigma_SB
KPC_CGS = 3.085677580962325e+21
MSUN_CGS = 1.9884158600000002e+33
G_CGS = 6.674079999999999e-08
K_B_CGS = 1.3806488e-16
M_H_CGS = 1.6737352238051868e-24
M_E_CGS = 9.10938291e-28
C_CGS = 29979245800.0
SIGMA_T_CGS = 6.652458545329999e-25
SIGMA_SB_CGS = 5.6703726225913325e-05

UNIT_LENGTH_CGS = KPC_CGS                                    # 3.085678e21 cm
UNIT_MASS_CGS = 1e10 * MSUN_CGS                              # 1.98841e43 g
UNIT_VELOCITY_CGS = 1.0e5                                    # km/s in cm/s
UNIT_TIME_CGS = UNIT_LENGTH_CGS / UNIT_VELOCITY_CGS          # 0.9778 Gyr
UNIT_DENSITY_CGS = UNIT_MASS_CGS / UNIT_LENGTH_CGS**3
UNIT_ENERGY_CGS = UNIT_MASS_CGS * UNIT_VELOCITY_CGS**2

# G in kpc (km/s)^2 / (1e10 Msun) (GADGET's hard-wired value is 43007.1)
G_CODE = G_CGS * UNIT_MASS_CGS / UNIT_LENGTH_CGS / UNIT_VELOCITY_CGS ** 2


def u_from_temperature(T: float, mu: float, gamma: float) -> float:
    """Specific internal energy u = k_B T / ((gamma - 1) mu m_H) in code units (km/s)^2."""
    # numpy arithmetic: inf, not an exception, for an extreme T / mu (the config check)
    return np.float64(K_B_CGS) * T / ((gamma - 1.0) * mu * M_H_CGS) / UNIT_VELOCITY_CGS ** 2
