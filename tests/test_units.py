"""The physical constants galsph writes out are unyt's (yt reads the snapshots with unyt)."""
import pytest
import unyt

from galsph import units
from physics import cooling


@pytest.mark.parametrize("name, quantity", [
    ("KPC_CGS", unyt.kpc), ("MSUN_CGS", unyt.Msun), ("G_CGS", unyt.G), ("K_B_CGS", unyt.kb),
    ("M_H_CGS", unyt.mh), ("M_E_CGS", unyt.me), ("C_CGS", unyt.c),
    ("SIGMA_T_CGS", unyt.physical_constants.sigma_thompson),
    ("SIGMA_SB_CGS", unyt.physical_constants.stefan_boltzmann_constant)])
def test_constants_are_unyts(name, quantity):
    assert getattr(units, name) == pytest.approx(float((1.0 * quantity).in_cgs().value), rel=1e-15)


def test_derived_units_and_energies():
    G = (unyt.G * units.UNIT_MASS_CGS * unyt.g / (units.UNIT_LENGTH_CGS * unyt.cm)
         / (units.UNIT_VELOCITY_CGS * unyt.cm / unyt.s) ** 2).to("dimensionless").value
    assert units.G_CODE == pytest.approx(float(G), rel=1e-14)
    assert units.UNIT_TIME_CGS / float((1.0 * unyt.Gyr).in_cgs().value) == pytest.approx(0.977792, rel=1e-6)
    u = (unyt.kb * 1e4 * unyt.K / (2 / 3 * 0.6 * unyt.mh)).in_cgs().value / 1e10
    assert units.u_from_temperature(1e4, 0.6, 5 / 3) == pytest.approx(float(u), rel=1e-14)
    compton = (4.0 * unyt.physical_constants.sigma_thompson
               * (4.0 * unyt.physical_constants.stefan_boltzmann_constant / unyt.c)
               * unyt.kb * (cooling.T_CMB0 * unyt.K) ** 4 / (unyt.me * unyt.c)).in_cgs().value
    assert cooling.COMPTON == pytest.approx(float(compton), rel=1e-14)
