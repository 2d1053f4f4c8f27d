"""Code units: GADGET defaults (kpc, 1e10 Msun, km/s), so `yt.load` needs no unit_base.

Constants come from unyt (yt's unit library).  Hydro test problems are dimensionless and
simply read as numbers in these units.
"""
from __future__ import annotations

import unyt

UNIT_LENGTH_CGS = float((1.0 * unyt.kpc).in_cgs().value)            # 3.085678e21 cm
UNIT_MASS_CGS = float((1e10 * unyt.Msun).in_cgs().value)     # 1.98841e43 g
UNIT_VELOCITY_CGS = 1.0e5                                    # km/s in cm/s
UNIT_TIME_CGS = UNIT_LENGTH_CGS / UNIT_VELOCITY_CGS          # 0.9778 Gyr
UNIT_DENSITY_CGS = UNIT_MASS_CGS / UNIT_LENGTH_CGS**3
UNIT_ENERGY_CGS = UNIT_MASS_CGS * UNIT_VELOCITY_CGS**2

# G in kpc (km/s)^2 / (1e10 Msun), from CODATA via unyt (GADGET's hard-wired value is 43007.1).
G_CODE = float((unyt.G * UNIT_MASS_CGS * unyt.g
                / (UNIT_LENGTH_CGS * unyt.cm) / (UNIT_VELOCITY_CGS * unyt.cm / unyt.s) ** 2)
               .to("dimensionless").value)


def u_from_temperature(T: float, mu: float, gamma: float) -> float:
    """Specific internal energy u = k_B T / ((gamma - 1) mu m_H) in code units (km/s)^2."""
    u_cgs = (unyt.kb * T * unyt.K / ((gamma - 1.0) * mu * unyt.mh)).in_cgs().value
    return float(u_cgs) / UNIT_VELOCITY_CGS ** 2
