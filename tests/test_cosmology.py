"""The background cosmology: step integrals against closed forms and astropy (physics/cosmology.py)."""
import numpy as np
import pytest
from scipy.integrate import quad

from galsph.physics.cosmology import Comoving
from galsph.timestep import kick_powers

H0 = 0.1            # (km/s)/(kpc/h)
GAMMA = 1.4         # hydro-kick power 3 (gamma - 1) = 1.2, distinct from the drift's 2


def _intervals(a_begin, a_end, n=50, seed=3):
    x = np.sort(np.random.default_rng(seed).uniform(np.log(a_begin), np.log(a_end), (n, 2)),
                axis=1)
    return x[:, 0], x[:, 1]


@pytest.mark.parametrize("p", [0.0, 1.0, 2.0, 3 * (GAMMA - 1)])
def test_einstein_de_sitter_integrals_are_exact(p):
    """Omega_m = 1: H = H0 a^-3/2, so ∫dt/a^p = [a^(3/2 - p) / (3/2 - p)] / H0."""
    c = Comoving.from_parameters(1.0, 0.0, 0.0, 1.0, H0, 1 / 1000, 1.0,
                                 powers=(0.0, 1.0, 2.0, 3 * (GAMMA - 1)))
    x0, x1 = _intervals(1 / 1000, 1.0)
    F = lambda x: np.exp((1.5 - p) * x) / (1.5 - p) / H0
    np.testing.assert_allclose(c.integral(p, x0, x1), F(x1) - F(x0), rtol=1e-10)
    # also single short steps (1e-6 in ln a) at high redshift
    x = np.log(0.002)
    assert c.integral(p, x, x + 1e-6) == pytest.approx(F(x + 1e-6) - F(x), rel=1e-8)


@pytest.mark.parametrize("radiation", [False, True])
def test_lcdm_time_and_kicks_against_astropy_and_quad(radiation):
    c = Comoving.from_parameters(0.3, 0.7, 0.048, 0.7, H0, 1 / 128, 1.0, radiation=radiation)
    model = c.model
    assert model.Ok0 == (0.0 if not radiation else pytest.approx(-model.Ogamma0 - model.Onu0))
    x0, x1 = _intervals(1 / 128, 1.0, n=12)
    z = lambda x: np.exp(-x) - 1
    # physical time: astropy's age in Gyr, 1 (kpc/h)/(km/s) = 0.977792 / h Gyr
    gyr = 0.9777922216807892 / 0.7
    np.testing.assert_allclose(c.integral(0.0, x0, x1) * gyr,
                               (model.age(z(x1)) - model.age(z(x0))).value, rtol=1e-7)
    for p in (1.0, 2.0):
        ref = [quad(lambda x: 1 / (np.exp(p * x) * H0 * model.efunc(z(x))), a, b,
                    epsabs=0, epsrel=1e-12)[0] for a, b in zip(x0, x1)]
        np.testing.assert_allclose(c.integral(p, x0, x1), ref, rtol=1e-11)


def test_open_universe_and_h_of_a():
    """Omega_m = 0.3, no Lambda (Omega_k = 0.7): E^2 = 0.3 a^-3 + 0.7 a^-2."""
    c = Comoving.from_parameters(0.3, 0.0, 0.0, 1.0, H0, 0.01, 2.0)
    x = np.linspace(np.log(0.01), np.log(2.0), 7)
    a = np.exp(x)
    np.testing.assert_allclose(c.H(x), H0 * np.sqrt(0.3 / a ** 3 + 0.7 / a ** 2), rtol=1e-14)
    # t(a) in closed form for an open matter universe (eta = arccosh(1 + 2 Omega_k a / Omega_m))
    Om, Ok = 0.3, 0.7
    eta = np.arccosh(1 + 2 * Ok * a / Om)
    t = Om / (2 * H0 * Ok ** 1.5) * (np.sinh(eta) - eta)
    np.testing.assert_allclose(c.integral(0.0, x[0], x), t - t[0], rtol=1e-10, atol=1e-12 * t[-1])


def test_time_inverts_and_steps_add_up():
    c = Comoving.from_parameters(0.3, 0.7, 0.048, 0.7, H0, 1 / 50, 1.0)
    x = np.linspace(np.log(1 / 50), 0.0, 333)
    np.testing.assert_allclose(c.time(x), c.integral(0.0, x[0], x), rtol=1e-15)
    # K over [x0, x2] is K over [x0, x1] plus K over [x1, x2] (the KDK halves of a step)
    for p in (0.0, 1.0, 2.0):
        whole = c.integral(p, x[0], x[-1])
        assert c.integral(p, x[0], x[100]) + c.integral(p, x[100], x[-1]) == \
            pytest.approx(whole, rel=1e-14)
    # a physical step dt becomes d ln a = H dt
    assert c.dx_of_dt(1e-3, x[5]) == pytest.approx(c.H(x[5]) * 1e-3, rel=1e-15)
    with pytest.raises(ValueError, match="outside the table"):
        c.integral(2.0, x[0], 0.1)


def test_h_dot_and_the_kick_rows():
    """dH/dt against a finite difference of H(t); the integrator's rows are the exponents of
    galaxy_physics.md §A.2 (hydro 3(gamma-1), entropy (3 gamma - 1)/2: 2 and 2 for 5/3)."""
    c = Comoving.from_parameters(0.3, 0.7, 0.048, 0.7, H0, 1 / 50, 1.0, radiation=True,
                                 powers=kick_powers(GAMMA))
    x = np.log(np.array([0.03, 0.2, 0.9]))
    dx = 1e-5
    fd = (c.H(x + dx) - c.H(x - dx)) / (2 * dx) * c.H(x)     # dH/dt = H dH/d ln a
    np.testing.assert_allclose(c.H_dot(x), fd, rtol=1e-8)
    assert kick_powers(5 / 3) == pytest.approx((0.0, 2.0, 1.0, 2.0, 2.0, -1.0))
    # every row integrates its own power (the rows are not mixed up)
    for r, p in enumerate(kick_powers(GAMMA)):
        ref = quad(lambda y: 1 / (np.exp(p * y) * c.H(y)), x[0], x[1], epsrel=1e-12)[0]
        assert c.integral(p, x[0], x[1]) == pytest.approx(ref, rel=1e-10)
