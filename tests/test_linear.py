"""Linear theory (galsph/physics/linear.py): growth factors against the integral solution, the
reference values of galaxy_physics.md §C.2 and colossus; the Eisenstein & Hu transfer function
and the sigma_8 normalisation against colossus; CAMB tables."""
import numpy as np
import pytest
from astropy.cosmology import LambdaCDM
from colossus.cosmology import cosmology as cc
from scipy.integrate import quad

from galsph.physics import linear


def _model(Om=0.3, OL=0.7, Ob=0.048, h=0.68, radiation=False):
    return LambdaCDM(H0=100 * h, Om0=Om, Ode0=OL, Ob0=Ob, Tcmb0=linear.T_CMB if radiation else 0)


def _colossus(Om=0.3, Ob=0.048, h=0.68, s8=0.81, ns=0.965, rel=False):
    return cc.setCosmology("test", flat=True, H0=100 * h, Om0=Om, Ob0=Ob, sigma8=s8, ns=ns,
                           relspecies=rel, persistence="", interpolation=False)


def test_growth_reference_values():
    """Flat Omega0 = 0.3: D1(1) = 0.779 (D -> a early), f(1) = 0.5128, f(0.5) = 0.869,
    f(0.1) = 0.9987 (§C.2); Omega_m(a)^0.55 within 0.6 %."""
    g = linear.Growth(_model())
    assert g.D1(1.0) == pytest.approx(0.779, abs=5e-4)
    assert g.f1(1.0) == pytest.approx(0.5128, abs=1e-4)
    assert g.f1(0.5) == pytest.approx(0.869, abs=5e-4)
    assert g.f1(0.1) == pytest.approx(0.9987, abs=1e-4)
    a = np.geomspace(0.02, 1.0, 20)
    np.testing.assert_allclose(g.f1(a), g.Omega_m(a) ** 0.55, rtol=6e-3)


@pytest.mark.parametrize("Om,OL", [(0.3, 0.7), (0.3, 0.0), (0.25, 0.9), (1.0, 0.0)])
def test_first_order_growth_is_the_integral_solution(Om, OL):
    """Without radiation D1 = (5 Omega0 / 2) E(a) ∫_0^a da' / (a' E)^3 exactly (Heath 1977) for
    any curvature, and f1 its logarithmic derivative: to 1e-7 (the start D1 = a at a = 1e-8
    is off by Omega_k a / Omega0 in an open model)."""
    m = _model(Om, OL)
    g = linear.Growth(m)

    def E(a):
        return np.sqrt(Om / a ** 3 + (1 - Om - OL) / a ** 2 + OL)

    for a in (0.02, 0.2, 0.5, 1.0):
        I = quad(lambda x: 1.0 / (x * E(x)) ** 3, 0, a, epsabs=0, epsrel=1e-13)[0]
        assert g.D1(a) == pytest.approx(2.5 * Om * E(a) * I, rel=1e-7)
        dlnE = -(3 * Om / a ** 3 + 2 * (1 - Om - OL) / a ** 2) / (2 * E(a) ** 2)
        f = dlnE + 1.0 / (a ** 2 * E(a) ** 3 * I)
        assert g.f1(a) == pytest.approx(f, rel=1e-8)


def test_second_order_growth():
    """Einstein-de Sitter: D2 = -(3/7) a^2 and f2 = 2 exactly; flat LCDM: the fits
    D2 = -(3/7) D1^2 Omega_m^(-1/143) (to 0.1 %) and f2 = 2 Omega_m^(6/11) (to 1 %)."""
    eds = linear.Growth(_model(1.0, 0.0))
    for a in (0.01, 0.3, 1.0):
        assert eds.D2(a) == pytest.approx(-3.0 / 7.0 * a * a, rel=1e-8)
        assert eds.f2(a) == pytest.approx(2.0, rel=1e-8)
    g = linear.Growth(_model())
    a = np.geomspace(0.02, 1.0, 20)
    Om = g.Omega_m(a)
    np.testing.assert_allclose(g.D2(a), -3.0 / 7.0 * g.D1(a) ** 2 * Om ** (-1.0 / 143), rtol=1e-3)
    np.testing.assert_allclose(g.f2(a), 2.0 * Om ** (6.0 / 11.0), rtol=1e-2)
    assert g.D2(1.0) / (-3.0 / 7.0 * g.D1(1.0) ** 2) == pytest.approx(1.0087, abs=1e-3)


def test_growth_against_colossus():
    """colossus's growth factor (its integral, without its interpolation tables): the ratio
    D1(a)/D1(1) to 2e-7 without radiation; with photons and neutrinos colossus keeps the
    integral, exact only without radiation, and differs by < 1e-3."""
    c = _colossus()
    g = linear.Growth(_model())
    z = np.array([49.0, 9.0, 2.0, 0.5])
    np.testing.assert_allclose(g.D1(1 / (1 + z)) / g.D1(1.0), c.growthFactor(z), rtol=2e-7)
    c = _colossus(rel=True)
    g = linear.Growth(_model(OL=0.7 - float(c.Or0), radiation=True))
    np.testing.assert_allclose(g.D1(1 / (1 + z)) / g.D1(1.0), c.growthFactor(z), rtol=1e-3)


def test_growth_outside_its_range_is_an_error():
    g = linear.Growth(_model(), a_max=1.0)
    with pytest.raises(ValueError, match="outside"):
        g.D1(1.5)


def test_eisenstein_hu_no_wiggle_against_colossus():
    """The transfer function of EH98 eqs 26-31 and P = A k^n_s T^2 normalised to sigma_8:
    colossus's "eisenstein98_zb" to 1e-4 from k = 1e-3 to 30 h/Mpc; sigma(R) to 1e-4."""
    k = np.geomspace(1e-3, 30.0, 60)
    c = _colossus()
    P = linear.LinearPower("eisenstein_hu", 0.3, 0.048, 0.68, 0.965, 0.81)
    np.testing.assert_allclose(P(k), c.matterPowerSpectrum(k, 0.0, model="eisenstein98_zb"),
                               rtol=1e-4)
    assert P.sigma(8.0) == pytest.approx(0.81, rel=1e-10)
    R = np.array([1.0, 4.0, 16.0])
    np.testing.assert_allclose(P.sigma(R), c.sigma(R, 0.0, ps_args={"model": "eisenstein98_zb"}),
                               rtol=1e-4)
    T = linear.eisenstein_hu(k, 0.3, 0.048, 0.68)
    assert linear.eisenstein_hu(1e-6, 0.3, 0.048, 0.68) == pytest.approx(1.0, abs=1e-5)
    assert np.all(np.diff(T) < 0)


def test_colossus_power_and_camb_tables(tmp_path):
    """A CAMB table is interpolated in log-log (exact at its rows), keeps its amplitude with
    sigma_8 = 0 and is renormalised otherwise; colossus's wiggly EH98 has sigma_8 as asked."""
    c = _colossus()
    k = np.geomspace(1e-4, 1e2, 400)
    Pt = c.matterPowerSpectrum(k, 0.0, model="eisenstein98")
    path = tmp_path / "matterpower.dat"
    np.savetxt(path, np.column_stack([k, Pt]), header="k/h P")
    table = linear.LinearPower("camb", 0.3, 0.048, 0.68, table=linear.read_camb(path), sigma_8=0)
    np.testing.assert_allclose(table(k[5:-5]), Pt[5:-5], rtol=1e-12)
    assert table.sigma(8.0) == pytest.approx(0.81, rel=2e-3)
    assert table(np.array([1e3]))[0] == 0.0                 # outside the table: no power
    renorm = linear.LinearPower("camb", 0.3, 0.048, 0.68, table=linear.read_camb(path),
                                sigma_8=0.9)
    assert renorm.sigma(8.0) == pytest.approx(0.9, rel=1e-10)
    wig = linear.LinearPower("colossus:eisenstein98", 0.3, 0.048, 0.68, 0.965, 0.81,
                             colossus_params={"flat": True, "H0": 68.0, "Om0": 0.3,
                                              "Ob0": 0.048, "sigma8": 0.81, "ns": 0.965,
                                              "relspecies": False})
    assert wig.sigma(8.0) == pytest.approx(0.81, rel=1e-10)


@pytest.mark.parametrize("text,match", [("1 2 3\n4 5\n", "numbers"), ("1 2\n2 3\n", ">= 4 rows"),
                                        ("1 2\n2 -3\n3 4\n4 5\n", "positive"),
                                        ("1 2\n3 3\n2 4\n4 5\n", "increase")])
def test_bad_camb_tables(tmp_path, text, match):
    path = tmp_path / "p.dat"
    path.write_text(text)
    with pytest.raises(ValueError, match=match):
        linear.read_camb(path)
