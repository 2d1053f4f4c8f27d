"""Tests for the exact reference solutions (galsph.exact)."""

import numpy as np
import pytest

from galsph.exact import kh_linear as kh
from galsph.exact import riemann_solution, sedov_profile, sedov_xi0, shock_radius, star_state

GAMMA = 1.4

# Toro (2009), Tables 4.1 and 4.3: left (rho, P, v), right (rho, P, v), p*, u*, output time
TORO_TESTS = [
    ((1.0, 1.0, 0.0), (0.125, 0.1, 0.0), 0.30313, 0.92745, 0.25),
    ((1.0, 0.4, -2.0), (1.0, 0.4, 2.0), 0.00189, 0.0, 0.15),
    ((1.0, 1000.0, 0.0), (1.0, 0.01, 0.0), 460.894, 19.5975, 0.012),
    ((1.0, 0.01, 0.0), (1.0, 100.0, 0.0), 46.0950, -6.19633, 0.035),
    ((5.99924, 460.894, 19.5975), (5.99242, 46.0950, -6.19633), 1691.64, 8.68975, 0.035),
]
# Toro Table 4.3: star-region densities left and right of the contact
TORO_STAR_RHO = [(0.42632, 0.26557), (0.02185, 0.02185), (0.57506, 5.99924), (5.99242, 0.57511),
                 (14.2823, 31.0426)]
TORO_IDS = ["sod", "123", "blast_left", "blast_right", "shock_collision"]


@pytest.mark.parametrize("left,right,p_ref,u_ref,t", TORO_TESTS, ids=TORO_IDS)
def test_toro_star_state(left, right, p_ref, u_ref, t):
    p_star, v_star = star_state(left, right, GAMMA)
    # Toro quotes 5-6 significant digits (and test 5 uses rounded input states)
    assert p_star == pytest.approx(p_ref, rel=1e-5, abs=5e-6)
    assert v_star == pytest.approx(u_ref, rel=1e-5, abs=1e-9)


@pytest.mark.parametrize("case", range(5), ids=TORO_IDS)
def test_toro_star_densities(case):
    left, right, _, _, t = TORO_TESTS[case]
    p_star, v_star = star_state(left, right, GAMMA)
    x = np.array([v_star * t - 1e-9, v_star * t + 1e-9])  # either side of the contact
    sol = riemann_solution(x, t, left, right, GAMMA)
    rho_l, rho_r = TORO_STAR_RHO[case]
    assert sol["rho"][0] == pytest.approx(rho_l, rel=5e-5, abs=5e-6)
    assert sol["rho"][1] == pytest.approx(rho_r, rel=5e-5, abs=5e-6)
    np.testing.assert_allclose(sol["P"], p_star, rtol=1e-12)
    np.testing.assert_allclose(sol["v"], v_star, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("left,right,p_ref,u_ref,t", TORO_TESTS, ids=TORO_IDS)
def test_far_field_is_initial_state(left, right, p_ref, u_ref, t):
    x = np.array([-1e3, -50.0, 50.0, 1e3])
    sol = riemann_solution(x, t, left, right, GAMMA)
    for i, state in ((0, left), (1, left), (2, right), (3, right)):
        rho, p, v = state
        assert sol["rho"][i] == pytest.approx(rho, rel=1e-14)
        assert sol["P"][i] == pytest.approx(p, rel=1e-14)
        assert sol["v"][i] == pytest.approx(v, rel=1e-14, abs=1e-14)
        assert sol["u"][i] == pytest.approx(p / ((GAMMA - 1.0) * rho), rel=1e-14)


@pytest.mark.parametrize("left,right,p_ref,u_ref,t", TORO_TESTS, ids=TORO_IDS)
def test_conservation(left, right, p_ref, u_ref, t):
    """Mass, momentum and energy in [-L, L] change only by the boundary fluxes."""
    L = 1.0
    x = np.linspace(-L, L, 400001)
    sol = riemann_solution(x, t, left, right, GAMMA, x0=0.0)
    assert sol["rho"][0] == left[0] and sol["rho"][-1] == right[0]  # waves stay inside

    def densities(rho, p, v):  # mass, momentum, energy per unit length
        return np.array([rho, rho * v, 0.5 * rho * v * v + p / (GAMMA - 1.0)])

    def fluxes(rho, p, v):
        e = 0.5 * rho * v * v + p / (GAMMA - 1.0)
        return np.array([rho * v, rho * v * v + p, (e + p) * v])

    totals = np.trapezoid(densities(sol["rho"], sol["P"], sol["v"]), x, axis=1)
    expected = L * (densities(*left) + densities(*right)) + t * (fluxes(*left) - fluxes(*right))
    scale = L * np.abs(densities(*left) + densities(*right)) + t * np.abs(fluxes(*left) + fluxes(*right))
    assert totals[0] == pytest.approx(expected[0], rel=1e-4)  # mass
    assert abs(totals[1] - expected[1]) < 1e-4 * scale[1]  # momentum (may be ~0)
    assert totals[2] == pytest.approx(expected[2], rel=1e-4)  # energy


@pytest.mark.parametrize("left,right,p_ref,u_ref,t", TORO_TESTS, ids=TORO_IDS)
def test_mirror_symmetry(left, right, p_ref, u_ref, t):
    x = np.linspace(-0.6, 0.6, 1201)
    sol = riemann_solution(x, t, left, right, GAMMA, x0=0.1)
    mirror = lambda s: (s[0], s[1], -s[2])  # noqa: E731
    # mirrored problem: x -> 0.2 - x maps x0 = 0.1 to itself
    msol = riemann_solution(0.2 - x, t, mirror(right), mirror(left), GAMMA, x0=0.1)
    # compare away from the discontinuities, where a round-off shift could flip a point
    p_star, v_star = star_state(left, right, GAMMA)
    m_star, mv_star = star_state(mirror(right), mirror(left), GAMMA)
    assert m_star == pytest.approx(p_star, rel=1e-12)
    assert mv_star == pytest.approx(-v_star, rel=1e-12, abs=1e-12)
    np.testing.assert_allclose(msol["rho"], sol["rho"], rtol=1e-9)
    np.testing.assert_allclose(msol["P"], sol["P"], rtol=1e-9)
    np.testing.assert_allclose(msol["v"], -sol["v"], rtol=1e-9, atol=1e-9)


def test_symmetric_collision_contact_at_rest():
    # symmetric inflow: the contact stays at x0 and the solution is mirror symmetric
    sol = riemann_solution(np.array([-0.3, 0.3]), 0.1, (1.0, 1.0, 1.0), (1.0, 1.0, -1.0), GAMMA)
    assert star_state((1.0, 1.0, 1.0), (1.0, 1.0, -1.0), GAMMA)[1] == pytest.approx(0.0, abs=1e-12)
    assert sol["rho"][0] == pytest.approx(sol["rho"][1], rel=1e-12)
    assert sol["v"][0] == pytest.approx(-sol["v"][1], rel=1e-12)


def test_vacuum_generation_raises():
    with pytest.raises(ValueError, match="vacuum"):
        star_state((1.0, 0.1, -5.0), (1.0, 0.1, 5.0), GAMMA)
    with pytest.raises(ValueError, match="vacuum"):
        riemann_solution(np.zeros(3), 0.1, (1.0, 0.1, -5.0), (1.0, 0.1, 5.0), GAMMA)


# ----------------------------------------------------------------------------- Sedov


def test_sedov_xi0_reference_values():
    assert sedov_xi0(5.0 / 3.0, 3) == pytest.approx(1.1517, abs=5e-4)
    assert sedov_xi0(1.4, 3) == pytest.approx(1.033, abs=2e-3)
    # Kamm & Timmes (2007) spherical gamma = 1.4 test: E = 0.851072 puts the shock at r = 1 at t = 1
    assert sedov_xi0(1.4, 3) ** -5 == pytest.approx(0.851072, rel=1e-5)
    # ... and cylindrical E = 0.311357 puts it at r = 0.75
    assert shock_radius(0.311357, 1.0, 1.0, 1.4, 2) == pytest.approx(0.75, rel=1e-4)


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("gamma", [1.1, 1.4, 5.0 / 3.0, 2.0, 3.0])
def test_sedov_post_shock_jump(gamma, dim):
    E, rho0, t = 2.5, 0.7, 0.3
    R = shock_radius(E, rho0, t, gamma, dim)
    D = 2.0 * R / ((dim + 2.0) * t)
    sol = sedov_profile(np.array([R * (1.0 - 1e-12), R * (1.0 + 1e-12)]), t, E, rho0, gamma, dim)
    assert sol["rho"][0] == pytest.approx(rho0 * (gamma + 1.0) / (gamma - 1.0), rel=1e-8)
    assert sol["v"][0] == pytest.approx(2.0 / (gamma + 1.0) * D, rel=1e-8)
    assert sol["P"][0] == pytest.approx(2.0 / (gamma + 1.0) * rho0 * D * D, rel=1e-8)
    assert (sol["rho"][1], sol["P"][1], sol["v"][1]) == (rho0, 0.0, 0.0)


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("gamma", [1.1, 1.4, 5.0 / 3.0, 3.0])
def test_sedov_energy_and_mass(gamma, dim):
    E, rho0, t = 1.7, 2.0, 0.05
    R = shock_radius(E, rho0, t, gamma, dim)
    r = np.linspace(0.0, R, 200001)
    sol = sedov_profile(r, t, E, rho0, gamma, dim)
    surface = {1: 2.0, 2: 2.0 * np.pi, 3: 4.0 * np.pi}[dim] * r ** (dim - 1)
    energy = np.trapezoid((0.5 * sol["rho"] * sol["v"] ** 2 + sol["P"] / (gamma - 1.0)) * surface, r)
    mass = np.trapezoid(sol["rho"] * surface, r)
    assert energy == pytest.approx(E, rel=1e-3)
    # swept-up mass equals the mass of the ambient medium inside the shock
    assert mass == pytest.approx(rho0 * {1: 2.0 * R, 2: np.pi * R ** 2, 3: 4.0 / 3.0 * np.pi * R ** 3}[dim],
                                 rel=1e-4)


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("gamma", [1.2, 5.0 / 3.0, 3.0])
def test_sedov_energy_flux_first_integral(gamma, dim):
    """Energy inside any similarity radius is constant: (e + P) v = e * dr/dt at r = lam R(t)."""
    E, rho0, t = 1.0, 1.0, 1.0
    R = shock_radius(E, rho0, t, gamma, dim)
    D = 2.0 * R / ((dim + 2.0) * t)
    r = np.linspace(1e-3, 1.0, 2000) * R
    sol = sedov_profile(r, t, E, rho0, gamma, dim)
    e = 0.5 * sol["rho"] * sol["v"] ** 2 + sol["P"] / (gamma - 1.0)
    residual = (e + sol["P"]) * sol["v"] - e * D * r / R
    np.testing.assert_allclose(residual / (sol["P"] * sol["v"]), 0.0, atol=1e-6)


def test_sedov_profile_shape_gamma53_3d():
    E, rho0, t = 1.0, 1.0, 1.0
    R = shock_radius(E, rho0, t, 5.0 / 3.0, 3)
    assert R == pytest.approx(1.1517, abs=5e-4)
    r = np.linspace(0.0, R, 5001)
    sol = sedov_profile(r, t, E, rho0, 5.0 / 3.0, 3)
    assert np.all(np.diff(sol["rho"]) >= 0.0)
    assert np.all(np.diff(sol["rho"][2000:]) > 0.0)  # strictly, where rho is not underflowing
    assert np.all(np.diff(sol["v"]) > 0.0)
    assert sol["rho"][0] == 0.0 and sol["v"][0] == 0.0
    assert np.all(sol["P"] > 0.0)
    outside = sedov_profile(np.array([1.5 * R, -1.5 * R]), t, E, rho0, 5.0 / 3.0, 3)
    np.testing.assert_array_equal(outside["rho"], rho0)
    np.testing.assert_array_equal(outside["P"], 0.0)
    np.testing.assert_array_equal(outside["u"], 0.0)


# ----------------------------------------------------------------------------- Kelvin-Helmholtz

# SWIFT KelvinHelmholtzGrowthRate_2D: rho0 = 1, P0 = 2.5, gamma = 5/3, U = +-0.5, ramp half-width d
KH_K, KH_D, KH_U0 = 4.0 * np.pi, 0.0317, 0.5
KH_C = np.sqrt(5.0 / 3.0 * 2.5)


def _p0(c):  # pressure giving sound speed c at rho0 = 1, gamma = 5/3
    return 0.6 * c * c


def _vortex_sheet_dispersion(omega, k, U0, c):
    """(omega - k U0)^2 / kappa_+ + (omega + k U0)^2 / kappa_-, principal sqrt (decaying modes)."""
    a, b = (omega - k * U0) ** 2, (omega + k * U0) ** 2
    return a / np.sqrt(k * k - a / c ** 2 + 0j) + b / np.sqrt(k * k - b / c ** 2 + 0j)


@pytest.mark.parametrize("kd", [0.05, 0.2, 0.4, 0.6])
def test_broken_line_formula_solves_matching_conditions(kd):
    """Exact ramp solutions p = (aW -+ 1) exp(+-aW), a = kd/U0, matched to exp(-+k y) outside."""
    k, U0 = kd / KH_D, KH_U0
    a = kd / U0

    def det(cph):
        rows = []
        for W, kap in ((U0 - cph, -k), (-U0 - cph, k)):  # p' = kap p at the top / bottom kink
            p = np.array([(a * W - 1.0) * np.exp(a * W), (a * W + 1.0) * np.exp(-a * W)])
            dp = np.array([a * a * W * np.exp(a * W), -a * a * W * np.exp(-a * W)]) * U0 / KH_D
            rows.append(dp - kap * p)
        return np.linalg.det(np.array(rows))

    cph = 1j * kh.rayleigh_broken_line(k, KH_D, U0) / k
    assert abs(det(cph)) < 1e-9 * abs(det(0.9 * cph))
    assert abs(det(cph)) < 1e-9 * abs(det(1.1 * cph))


@pytest.mark.parametrize("kd", [0.05, 0.2, 0.4, 0.6])
def test_kh_incompressible_limit_is_broken_line(kd):
    k = kd / KH_D
    exact = kh.rayleigh_broken_line(k, KH_D, KH_U0)
    incompressible = kh.shear_layer_growth_rate(k, KH_D, KH_U0, P0=np.inf, two_layers=False)
    assert incompressible == pytest.approx(exact, rel=1e-8)
    # finite, large sound speed (M = 4e-4): compressibility corrections are O(M^2)
    mach_4e4 = kh.shear_layer_growth_rate(k, KH_D, KH_U0, P0=_p0(1.25e3), two_layers=False)
    assert mach_4e4 == pytest.approx(exact, rel=1e-5)


def test_kh_matrix_solver_incompressible_limit():
    """Independent grid eigen-solver, Mach 0.01, box 2 (layers 1 apart, coupling ~1e-5) vs formula."""
    box, c = 2.0, 100.0 * KH_U0
    y = kh.shear_layer_grid(KH_D, 16, 96, box)
    sigma = kh.growth_rate(KH_K, y, kh.shear_layer_profile(y, KH_D, KH_U0, box), c, period=box,
                           guess=1j * kh.rayleigh_broken_line(KH_K, KH_D, KH_U0))
    assert sigma == pytest.approx(kh.rayleigh_broken_line(KH_K, KH_D, KH_U0), rel=2e-3)


@pytest.mark.parametrize("mach", [0.1, 0.245, 0.5, 1.0, 1.3])
def test_vortex_sheet_growth_rate_solves_dispersion_relation(mach):
    k, U0 = KH_K, KH_U0
    c = U0 / mach
    sigma = kh.vortex_sheet_growth_rate(k, U0, c)
    assert 0.0 < sigma < k * U0
    scale = k * U0 ** 2
    assert abs(_vortex_sheet_dispersion(1j * sigma, k, U0, c)) < 1e-12 * scale
    # D is real on the imaginary omega axis and changes sign at the root
    lo, hi = (_vortex_sheet_dispersion(f * 1j * sigma, k, U0, c) for f in (0.95, 1.05))
    assert abs(lo.imag) < 1e-12 * scale and lo.real * hi.real < 0.0


def test_vortex_sheet_limits():
    assert kh.vortex_sheet_growth_rate(KH_K, KH_U0, np.inf) == KH_K * KH_U0
    assert kh.vortex_sheet_growth_rate(KH_K, KH_U0, 1e4) == pytest.approx(KH_K * KH_U0, rel=1e-8)
    # stabilised for Delta U = 2 U0 > 2 sqrt(2) c: no root on the imaginary axis
    c = KH_U0 / 1.5
    assert kh.vortex_sheet_growth_rate(KH_K, KH_U0, c) == 0.0
    D = _vortex_sheet_dispersion(1j * KH_K * KH_U0 * np.linspace(1e-3, 1.0, 200), KH_K, KH_U0, c)
    assert np.all(D.real < 0.0) and np.all(np.abs(D.imag) < 1e-12 * np.abs(D))


@pytest.mark.parametrize("mach", [0.1, 0.245, 0.5, 0.8])
def test_kh_thin_layer_tends_to_vortex_sheet(mach):
    c = KH_U0 / mach
    sheet = kh.vortex_sheet_growth_rate(KH_K, KH_U0, c)
    s1, s2 = (kh.shear_layer_growth_rate(KH_K, d, KH_U0, P0=_p0(c), two_layers=False) for d in (1e-4, 2e-4))
    assert s1 == pytest.approx(sheet, rel=5e-3)  # sigma = sheet (1 - O(k d))
    assert s1 < sheet
    assert 2.0 * s1 - s2 == pytest.approx(sheet, rel=2e-5)  # linear extrapolation to d = 0


def test_kh_matrix_solver_converges_to_shooting():
    sigma = kh.shear_layer_growth_rate(KH_K, KH_D, KH_U0)  # both layers, most unstable mode
    # dense solve: every mode of the coarse grid; the fastest is stationary and near the shooting root
    y = kh.shear_layer_grid(KH_D, 4, 12)
    omega = kh.growth_rate(KH_K, y, kh.shear_layer_profile(y, KH_D, KH_U0), KH_C, return_omega=True)
    assert omega.imag == pytest.approx(sigma, rel=1e-2)
    assert abs(omega.real) < 1e-9 * sigma
    errors = []
    for n_layer in (16, 32, 64):
        y = kh.shear_layer_grid(KH_D, n_layer, 3 * n_layer)
        U = kh.shear_layer_profile(y, KH_D, KH_U0)
        errors.append(kh.growth_rate(KH_K, y, U, KH_C, guess=1j * sigma) - sigma)
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 3.6) & (ratios < 4.4))  # second order
    assert abs(errors[-1]) < 5e-5 * sigma


def test_kh_stable_beyond_cutoff():
    k = 0.8 / KH_D  # k d = 0.8 > 0.6392
    assert kh.rayleigh_broken_line(k, KH_D, KH_U0) == 0.0
    assert kh.shear_layer_growth_rate(k, KH_D, KH_U0, P0=np.inf, two_layers=False) == 0.0
    assert kh.shear_layer_growth_rate(k, KH_D, KH_U0) == 0.0
    y = kh.shear_layer_grid(KH_D, 4, 12)
    U = kh.shear_layer_profile(y, KH_D, KH_U0)
    for kd in (0.8, 0.62):  # every mode of the (coarse) grid problem
        assert kh.growth_rate(kd / KH_D, y, U, KH_C) < 1e-8 * KH_K * KH_U0
    # compressibility (M = 0.245) moves the cut-off from k d = 0.639 to 0.612
    assert kh.shear_layer_growth_rate(0.62 / KH_D, KH_D, KH_U0) == 0.0
    assert kh.shear_layer_growth_rate(0.61 / KH_D, KH_D, KH_U0) > 0.0
    assert kh.shear_layer_growth_rate(0.62 / KH_D, KH_D, KH_U0, P0=np.inf, two_layers=False) == pytest.approx(
        kh.rayleigh_broken_line(0.62 / KH_D, KH_D, KH_U0), rel=1e-8)


def test_kh_two_layer_coupling():
    single = kh.shear_layer_growth_rate(KH_K, KH_D, KH_U0, two_layers=False)
    even, odd = (kh.shear_layer_growth_rate(KH_K, KH_D, KH_U0, parity=p) for p in ("even", "odd"))
    assert even < single < odd and odd - even < 0.02 * single
    # splitting ~ exp(-kappa (box/2 - 2d)): the layers decouple in a tall box
    far = [kh.shear_layer_growth_rate(KH_K, KH_D, KH_U0, box=3.0, parity=p) for p in ("even", "odd")]
    np.testing.assert_allclose(far, single, rtol=1e-6)


def test_kh_swift_setup_numbers():
    assert KH_K * KH_D == pytest.approx(0.39835, rel=1e-5)
    assert kh.rayleigh_broken_line(KH_K, KH_D, KH_U0) == pytest.approx(3.17327, rel=1e-5)
    assert kh.shear_layer_growth_rate(KH_K, KH_D, KH_U0, two_layers=False) == pytest.approx(2.91307, rel=1e-5)
    assert kh.shear_layer_growth_rate(KH_K, KH_D, KH_U0) == pytest.approx(2.93335, rel=1e-5)  # odd mode
    assert kh.shear_layer_growth_rate(KH_K, KH_D, KH_U0, parity="even") == pytest.approx(2.89260, rel=1e-5)
    assert kh.vortex_sheet_growth_rate(KH_K, KH_U0, KH_C) == pytest.approx(5.93602, rel=1e-5)


def test_general_vortex_sheet_reduces_to_the_equal_density_closed_form():
    c = 2.0 * KH_U0
    om = kh.vortex_sheet_omega(KH_K, 1.0, KH_U0, c, 1.0, -KH_U0, c)
    assert om.imag == pytest.approx(kh.vortex_sheet_growth_rate(KH_K, KH_U0, c), rel=1e-10)
    assert abs(om.real) < 1e-10 * om.imag            # equal densities: the mode does not move
    # incompressible limit with a density contrast: k dU sqrt(rho1 rho2) / (rho1 + rho2),
    # travelling at the density-weighted mean velocity
    om = kh.vortex_sheet_omega(KH_K, 2.0, KH_U0, 1e5, 1.0, -KH_U0, 1e5)
    assert om.imag == pytest.approx(KH_K * 2 * KH_U0 * np.sqrt(2.0) / 3.0, rel=1e-6)
    assert om.real == pytest.approx(KH_K * KH_U0 / 3.0, rel=1e-6)


def test_density_stratified_layer_tends_to_the_compressible_vortex_sheet():
    """The grid solver with rho(y) (McNally's profile, density 2 in the band, P = 2.5) for a
    thinning layer L against Miles' sheet with the same densities and sound speeds: the rate
    rises towards it linearly in k L; extrapolated to L = 0 it is the sheet's (the 1/rho(y) of
    both momentum equations matter: without them the rate would tend to the equal-density 6.0)."""
    from galsph.ics.flows import kh_profiles
    k, P, gamma = 4 * np.pi, 2.5, 5.0 / 3.0
    sheet = kh.vortex_sheet_omega(k, 2.0, 0.5, np.sqrt(gamma * P / 2), 1.0, -0.5,
                                  np.sqrt(gamma * P))
    rates = []
    for L in (0.025, 0.0025, 0.00125):
        params = dict(rho_in=2.0, rho_out=1.0, v_in=0.5, v_out=-0.5, width=L, profile="mcnally")
        rates.append(kh.profile_growth_rate(k, lambda y: kh_profiles(y, params)[0],
                                            lambda y: kh_profiles(y, params)[1], P, gamma)[0])
    assert rates[0] < rates[1] < rates[2] < sheet.imag        # smoothing slows the growth
    assert rates[0] == pytest.approx(2.807, abs=0.01)          # McNally's L = 0.025 (README)
    assert 2 * rates[2] - rates[1] == pytest.approx(sheet.imag, rel=5e-3)


def test_tanh_shear_layer_growth_rate_is_michalkes():
    """Incompressible tanh layer U = U0 tanh(y / L): fastest growth 0.1897 U0 / L at k L = 0.4446
    (Michalke 1964), from the grid solver on a periodic pair of layers 1/2 apart (coupling
    exp(-k/2) ~ 1e-4)."""
    L, U0 = 0.025, 0.5

    def U(y):
        return U0 * (np.tanh((y - 0.25) / L) - np.tanh((y - 0.75) / L) - 1.0)

    sigma, err = kh.profile_growth_rate(0.4446 / L, lambda y: np.ones_like(y), U, 1e8, 5.0 / 3.0,
                                        n=1600)
    assert sigma == pytest.approx(0.1897 * U0 / L, rel=1e-3)
