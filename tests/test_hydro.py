"""Smoothing-length solve, grad-h terms and the force pass of both schemes."""
import numpy as np
import pytest

from galsph import kernels, tree
from galsph.hydro import SCHEME_API, SCHEMES, Hydro, HydroError, HydroParams
from galsph.hydro.viscosity import balsara, cullen_dehnen_update
from galsph.selection import DENSE
from galsph.ics.lattice import lattice
from galsph.particles import Particles


def _state(pos, mass, u, period, scheme="pressure-entropy", dim=3, n_ngb=48.0, vel=None,
           kernel="cubic", thermal="u", **kw):
    n = len(pos)
    h0 = (n_ngb / (kernels.kappa(dim) * n)) ** (1.0 / dim) * np.ones(n)
    p = Particles.gas(pos, np.zeros((n, 3)) if vel is None else vel, mass, h=h0)
    p.extra["th"] = np.asarray(u, float) * np.ones(n)
    order = tree.sort_order(p.pos, period)
    p.reorder(order)
    u = p.extra.pop("th")
    t = tree.build(p.pos, p.h, period)
    hy = Hydro(HydroParams(scheme=scheme, dim=dim, n_ngb=n_ngb, gamma=5 / 3, kernel=kernel, **kw),
               period)
    hy.init_entropy(p, t, **{thermal: u})
    tree.refit_hmax(t, p.h)
    p.v_sig[:] = 2 * p.c
    hy.force(p, t, np.ones(n, bool), heating=p.add_field("du_visc"))
    return p, t, hy


def _brute_number(p, period, dim, kernel="cubic"):
    kid = kernels.KERNELS[kernel]
    s = kernels.sigma(kid, dim)
    d = p.pos[:, None, :] - p.pos[None, :, :]
    for k in range(3):
        if period[k] > 0:
            d[:, :, k] -= period[k] * np.round(d[:, :, k] / period[k])
    r = np.sqrt((d ** 2).sum(-1))
    W = np.array([kernels.kernel_values(r[i], p.h[i], kid, dim, s)[0] for i in range(p.n)])
    return kernels.kappa(dim) * p.h ** dim * W.sum(1), W


def test_every_scheme_exports_the_interface():
    for name, mod in SCHEMES.items():
        for attr in SCHEME_API:
            assert hasattr(mod, attr), (name, attr)
        assert mod.NAME == name


@pytest.mark.parametrize("dim,n_ngb", [(1, 5.0), (2, 20.0), (3, 48.0)])
def test_h_iteration_converges_on_clustered_particles(dim, n_ngb):
    rng = np.random.default_rng(11)
    n = {1: 400, 2: 900, 3: 1500}[dim]
    pos = np.zeros((n, 3))
    pos[:, :dim] = rng.random((n, dim))
    pos[: n // 3, :dim] = 0.5 + 0.05 * rng.random((n // 3, dim))   # 30x denser clump
    period = np.zeros(3)
    period[:dim] = 1.0
    p, t, hy = _state(pos, np.full(n, 1.0 / n), 1.0, period, dim=dim, n_ngb=n_ngb)
    N, W = _brute_number(p, period, dim)
    assert np.max(np.abs(N - n_ngb)) <= 1e-3 * n_ngb
    # the stored density is the brute-force sum at the converged H
    np.testing.assert_allclose(p.rho, W @ p.mass, rtol=1e-12)


def test_h_grown_within_the_search_margin_gives_the_brute_force_sums():
    """H started 3 % short of its converged value, inside the 5 % margin of the walks of the
    groups and super-groups: the solve converges to the brute-force sums, no neighbour it grew
    into missed (the clump makes H differ within a super-group)."""
    rng = np.random.default_rng(12)
    n = 1500
    pos = rng.random((n, 3))
    pos[: n // 3] = 0.5 + 0.05 * rng.random((n // 3, 3))
    period = np.ones(3)
    p, t, hy = _state(pos, np.full(n, 1.0 / n), 1.0, period)
    p.h *= 0.97
    hy.density(p, t, np.ones(n, bool))
    N, W = _brute_number(p, period, 3)
    assert np.max(np.abs(N - 48.0)) <= 1e-3 * 48.0
    np.testing.assert_allclose(p.rho, W @ p.mass, rtol=1e-12)


def test_h_failure_is_reported_not_accepted():
    rng = np.random.default_rng(2)
    pos = rng.random((500, 3))
    with pytest.raises(HydroError, match="no convergence in 1 iterations"):
        _state(pos, np.full(500, 1e-3), 1.0, np.zeros(3), h_max_iterations=1)
    # 30 particles in a periodic box: 48 neighbours need H > L/2 (missing periodic images)
    with pytest.raises(HydroError, match="maximum support radius 0.5"):
        _state(rng.random((30, 3)), np.full(30, 1e-3), 1.0, np.ones(3))


def test_user_h_max_is_a_cap():
    rng = np.random.default_rng(3)
    pos = rng.random((500, 3))
    p, t, hy = _state(pos, np.full(500, 1e-3), 1.0, np.zeros(3), h_max=0.2)
    capped = p.h >= 0.2 * (1 - 1e-12)
    assert capped.any() and np.all(p.h <= 0.2)
    assert np.all(p.extra["F"][capped] == 0.0)


@pytest.mark.parametrize("scheme", list(SCHEMES))
def test_grad_h_factor_is_the_derivative_of_y_along_the_h_constraint(scheme):
    """Moving a neighbour changes y_i directly and through H_i (re-solved to keep N_i = N_ngb):
    dy_i = dy_i|_H - F_i dn_i|_H.  Central differences of the pass's own sums, with and without
    the H solve, give F_i for every particle the move reaches."""
    rng = np.random.default_rng(4)
    n = 800
    period = np.ones(3)
    p, t, hy = _state(rng.random((n, 3)), rng.uniform(0.5, 5.0, n) / n,
                      10 ** rng.uniform(0, 2, n), period, scheme=scheme, thermal="A",
                      h_tolerance=1e-12)
    h0, pos0, F = p.h.copy(), p.pos.copy(), p.extra["F"].copy()
    k, eps = 17, 1e-5 * p.h[17]
    everyone = np.ones(n, bool)
    fixed, solved = [], []
    for s in (1.0, -1.0):
        p.pos[:] = pos0
        p.pos[k] += s * eps * np.array([0.6, -0.48, 0.64])
        p.h[:] = h0
        tree.refit(t, p.pos, p.h)
        hy.density(p, t, everyone, iterate_h=False)
        fixed.append((p.extra["y"].copy(), _brute_number(p, period, 3)[1].sum(1)))
        hy.density(p, t, everyone)
        solved.append(p.extra["y"].copy())
    dy_H = fixed[0][0] - fixed[1][0]
    dn_H = fixed[0][1] - fixed[1][1]
    reached = np.abs(dn_H) > 0.05 * np.max(np.abs(dn_H))
    reached[k] = False                       # its own sums move with all its neighbours
    assert reached.sum() > 10
    F_fd = (dy_H - (solved[0] - solved[1]))[reached] / dn_H[reached]
    np.testing.assert_allclose(F[reached], F_fd, rtol=1e-5)
    assert np.max(np.abs(F[reached])) > 0.05 * np.mean(p.extra["x_density"])   # F is not negligible


@pytest.mark.parametrize("scheme", list(SCHEMES))
def test_uniform_lattice_feels_no_force(scheme):
    pos = lattice(np.zeros(3), np.ones(3), [12, 12, 12])
    p, _, _ = _state(pos, np.full(len(pos), 1 / len(pos)), 1.5, np.ones(3), scheme=scheme)
    assert np.max(np.abs(p.acc)) < 1e-10 * np.max(p.P_bar / p.rho)


@pytest.mark.parametrize("scheme", list(SCHEMES))
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_pressure_gradient_force(scheme, dim):
    """a = -grad P / rho for P = 1 + 0.1 sin(2 pi x) on a uniform lattice (kernel-accurate).

    At these neighbour numbers (5, 10, 24) the grad-h terms are 2-5 % of the lattice force:
    the errors are 0.3/0.2, 0.05/0.3, 0.2/1.0 % (pressure-/density-entropy) with them, and
    at least 2.3, 2.6, 4.9 % with F = 0 or with F's sign flipped."""
    n = {1: 128, 2: 48, 3: 24}[dim]
    counts = [n if k < dim else 0 for k in range(3)]
    period = np.array([1.0 if k < dim else 0.0 for k in range(3)])
    pos = lattice(np.zeros(3), period, counts)
    P = 1 + 0.1 * np.sin(2 * np.pi * pos[:, 0])
    p, _, _ = _state(pos, np.full(len(pos), 1 / len(pos)), 1.5 * P, period, scheme=scheme,
                     dim=dim, n_ngb={1: 5.0, 2: 10.0, 3: 24.0}[dim])
    exact = -0.2 * np.pi * np.cos(2 * np.pi * p.pos[:, 0]) / p.rho
    err = np.max(np.abs(p.acc[:, 0] - exact)) / np.max(np.abs(exact))
    assert err < {1: 0.008, 2: 0.008, 3: 0.025}[dim], err
    assert np.max(np.abs(p.acc[:, 1:])) < 1e-10


@pytest.mark.parametrize("scheme", list(SCHEMES))
@pytest.mark.parametrize("viscosity", ["cullen-dehnen", "monaghan-balsara"])
def test_linear_momentum_conserved_to_round_off(scheme, viscosity):
    """Random positions, masses, entropies and velocities: sum_i m_i a_i = 0 to round-off."""
    rng = np.random.default_rng(9)
    n = 3000
    pos = rng.random((n, 3))
    pos[:1000] = 0.3 + 0.1 * pos[:1000]
    vel = rng.standard_normal((n, 3))
    p, _, _ = _state(pos, rng.uniform(0.2, 5.0, n) / n, rng.uniform(0.1, 10.0, n), np.ones(3),
                     scheme=scheme, vel=vel, viscosity=viscosity, alpha=1.0)
    # alpha switched on so the viscous pair terms are exercised
    scale = np.sum(p.mass[:, None] * np.abs(p.acc))
    assert np.max(np.abs(np.sum(p.mass[:, None] * p.acc, axis=0))) < 1e-13 * scale


def test_viscous_heating_balances_kinetic_energy_loss():
    """sum m v.a_visc + sum m du_visc = 0: viscosity converts kinetic to thermal energy exactly."""
    rng = np.random.default_rng(12)
    n = 2000
    p, t, hy = _state(rng.random((n, 3)), np.full(n, 1.0 / n), 1.0, np.ones(3),
                      vel=rng.standard_normal((n, 3)), viscosity="monaghan-balsara", alpha=1.0)
    a_total = p.acc.copy()
    du = p.extra["du_visc"].copy()
    p.extra["alpha_eff"][:] = 0.0                      # the same pass without viscosity
    hy.force(p, t, np.ones(n, bool), heating=p.add_field("du_visc"))
    a_visc = a_total - p.acc
    dekin = np.sum(p.mass * np.sum(p.vel * a_visc, axis=1))
    assert dekin < 0
    assert abs(dekin + np.sum(p.mass * du)) < 1e-12 * abs(dekin)


def test_pressure_entropy_keeps_pressure_smooth_at_a_contact():
    """Density contrast 8 at uniform P: P-SPH's P_bar stays flat, density SPH shows the blip."""
    dev, acc, P0 = {}, {}, {}
    for scheme in SCHEMES:
        lo = lattice(np.zeros(3), [0.5, 1, 1], [16, 32, 32])
        hi = lattice([0.5, 0, 0], [1, 1, 1], [8, 16, 16])      # 8x fewer particles: rho_in = 8
        pos = np.vstack([lo, hi])
        m = np.full(len(pos), 0.5 / len(lo))                     # equal masses
        rho_state = np.where(pos[:, 0] < 0.5, 1.0, 0.125)
        A = 2.5 / rho_state ** (5 / 3)
        p, _, _ = _state(pos, m, A, np.ones(3), scheme=scheme, thermal="A")
        P0[scheme] = np.median(p.P_bar)
        dev[scheme] = np.max(np.abs(p.P_bar / P0[scheme] - 1))
        # in units of P / (rho_low H_low), the pressure force of an O(1) jump
        acc[scheme] = np.max(np.abs(p.acc[:, 0])) / (2.5 / (0.125 * np.max(p.h)))
    # contrast 8 on a lattice: P-SPH's residual is the partition-of-unity error of the kernel
    # (achieved: max deviation 0.19, median P within 0.7 % of 2.5, force 0.05 of the scale; a
    # deterministic set-up, so these bounds are ratchets just above those values)
    assert dev["pressure-entropy"] < 0.21
    assert abs(P0["pressure-entropy"] / 2.5 - 1) < 0.01
    assert acc["pressure-entropy"] < 0.06
    assert dev["density-entropy"] > 5 * dev["pressure-entropy"]
    assert acc["density-entropy"] > 20 * acc["pressure-entropy"]


@pytest.mark.parametrize("scheme", list(SCHEMES))
def test_entropy_rate_conserves_energy_next_to_entropy_contrasts(scheme):
    """E_th(A + eps dA/dt) - E_th(A) = eps sum_k m_k du_k/dt at fixed positions (first order)."""
    rng = np.random.default_rng(21)
    n = 3000
    A = np.where(rng.random(n) < 0.3, 100.0, 1.0) * rng.uniform(0.5, 2.0, n)
    p, t, hy = _state(rng.random((n, 3)), np.full(n, 1.0 / n), A, np.ones(3), scheme=scheme,
                      vel=rng.standard_normal((n, 3)), thermal="A",
                      viscosity="monaghan-balsara", alpha=1.0)
    heat = np.sum(p.mass * p.extra["du_visc"])
    E0 = hy.thermal_energy(p)
    eps = 1e-7 * E0 / heat
    p.A += eps * p.dAdt
    hy.density(p, t, np.ones(n, bool), iterate_h=False)
    dE = hy.thermal_energy(p) - E0
    assert abs(dE / (eps * heat) - 1) < 1e-4, dE / (eps * heat)


@pytest.mark.parametrize("dim", [2, 3])
def test_velocity_gradients_exact_for_linear_fields(dim):
    """v = M x and a = G x: the least-squares estimates give div v = tr M, |curl v|,
    S:S and d(div v)/dt = tr G - tr(M M) exactly (up to round-off)."""
    rng = np.random.default_rng(5)
    n = 2000
    pos = np.zeros((n, 3))
    pos[:, :dim] = rng.random((n, dim))
    M = np.zeros((3, 3))
    G = np.zeros((3, 3))
    M[:dim, :dim] = rng.standard_normal((dim, dim))
    G[:dim, :dim] = rng.standard_normal((dim, dim))
    vel = pos @ M.T
    p, t, hy = _state(pos, np.full(n, 1.0 / n), 1.0, np.zeros(3), dim=dim, vel=vel,
                      n_ngb={2: 20.0, 3: 48.0}[dim])
    p.acc[:] = p.pos @ G.T
    hy.density(p, t, np.ones(n, bool), iterate_h=False)
    S = 0.5 * (M + M.T) - np.trace(M) / dim * np.diag([1.0] * dim + [0.0] * (3 - dim))
    curl = np.array([M[2, 1] - M[1, 2], M[0, 2] - M[2, 0], M[1, 0] - M[0, 1]])
    np.testing.assert_allclose(p.div_v, np.trace(M), atol=1e-9)
    curl_v, shear2, ddiv_dt = np.zeros(n), np.zeros(n), np.zeros(n)   # the switches' inputs
    hy._sums(p, t, np.ones(n, bool), np.inf, p.vel, p.acc, np.empty(n),
             (curl_v, shear2, ddiv_dt))
    np.testing.assert_allclose(curl_v, np.linalg.norm(curl), atol=1e-9)
    np.testing.assert_allclose(shear2, np.sum(S[:dim, :dim] ** 2), atol=1e-9)
    np.testing.assert_allclose(ddiv_dt, np.trace(G) - np.trace(M @ M), atol=1e-8)


# -- the viscosity switches, the Courant step, the prediction and the entropy from u -----------

def _cd(alpha, div_v, ddiv_dt, shear2, R, active=True, dt=0.1):
    """One CD10 update with H = 0.1, v_sig = 4 (v_s = 2), alpha_max = 2, alpha_min = 0.05,
    decay length 0.05; returns the new alpha."""
    out = []
    mask = np.array([active, False])
    for rows in (DENSE, np.flatnonzero(mask)):           # over the mask, over its rows
        a = np.array([alpha, 0.7])
        cullen_dehnen_update(a, np.array([div_v, div_v]), np.array([ddiv_dt, ddiv_dt]),
                             np.array([shear2, shear2]), np.array([R, R]), np.full(2, 4.0),
                             np.full(2, 0.1), np.full(2, dt), mask, rows, 0.05, 2.0, 0.05)
        assert a[1] == 0.7                               # inactive: untouched
        out.append(a[0])
    assert out[0] == out[1]
    return out[0]


def test_cullen_dehnen_switch_values():
    # pure compression, R = 0, no shear: xi = 1, A = 400, H^2 A = 4 = v_s^2: alpha_loc = 1
    assert _cd(0.1, -1.0, -400.0, 0.0, 0.0) == pytest.approx(1.0, rel=1e-14)
    # above alpha_loc it decays with exp(-2 l v_s dt / H) = exp(-0.2)
    assert _cd(1.5, -1.0, -400.0, 0.0, 0.0) == pytest.approx(1 + 0.5 * np.exp(-0.2), rel=1e-14)
    # the limiter: X = 2 (1 - R)^4 div v = -1/8 at R = 1/2; S:S = X^2 gives xi = 1/2,
    # H^2 A = 2, alpha_loc = 2 * 2 / (4 + 2)
    assert _cd(0.1, -1.0, -400.0, 1 / 64, 0.5) == pytest.approx(2 / 3, rel=1e-14)
    # expansion, or compression that is slowing down: no source, decay to alpha_min
    assert _cd(1.0, 1.0, -400.0, 0.0, 0.0) == pytest.approx(np.exp(-0.2), rel=1e-14)
    assert _cd(1.0, -1.0, 400.0, 0.0, 0.0) == pytest.approx(np.exp(-0.2), rel=1e-14)
    assert _cd(0.06, 1.0, 0.0, 0.0, 0.0, dt=100.0) == 0.05


def test_balsara_factor_values():
    div = np.array([-3.0, -3.0, 0.0, 2.0])
    curl = np.array([4.0, 0.0, 5.0, 0.0])
    active = np.array([True, True, True, False])
    for rows in (DENSE, np.flatnonzero(active)):         # over the mask, over its rows
        out = np.full(4, -1.0)
        balsara(div, curl, np.ones(4), np.full(4, 0.1), 0.8, active, rows, out)
        np.testing.assert_allclose(out[:3], 0.8 * np.array([3 / 7.001, 3 / 3.001, 0.0]),
                                   rtol=1e-14)
        assert out[3] == -1.0


def test_courant_step_and_signal_velocity_of_a_uniform_compression():
    """At rest v_sig = 2c, so dt = C H / c; in a uniform 1D compression v = -k x the fastest
    approaching neighbour within H adds 3 k r_max: v_sig = 2c + 3 k r_max."""
    m = 64
    pos = lattice(np.zeros(3), [1.0, 0, 0], [m, 0, 0])
    p, t, hy = _state(pos, np.full(m, 1 / m), 1.0, np.array([1.0, 0, 0]), dim=1, n_ngb=5.0)
    everyone = np.ones(m, bool)
    np.testing.assert_allclose(hy.courant_dt(p, 0.1, everyone), 0.1 * p.h / p.c, rtol=1e-12)
    k, i = 0.5, m // 2
    d = p.pos[:, 0] - p.pos[i, 0]
    d -= np.round(d)
    p.vel[:, 0] = -k * d
    hy.force(p, t, everyone, heating=p.add_field("du_visc"))
    r = np.abs(d)
    r_max = r[(r < np.maximum(p.h, p.h[i])) & (r > 0)].max()
    assert p.v_sig[i] == pytest.approx(2 * p.c[i] + 3 * k * r_max, rel=1e-12)


@pytest.mark.parametrize("scheme", list(SCHEMES))
def test_predict_matches_a_density_pass_after_a_homologous_expansion(scheme):
    """v = k x on a periodic lattice, drifted by dt with the entropy raised by 10 %: the predicted
    rho, rho_bar, P and c equal a new density pass to O((k dt)^2)."""
    m = 16
    pos = lattice(np.zeros(3), np.ones(3), [m, m, m]) - 0.5
    n = len(pos)
    k, dt = 0.2, 5e-3
    p, t, hy = _state(pos, np.full(n, 1 / n), 1.0, np.zeros(3), scheme=scheme, vel=k * pos,
                      thermal="A")
    inner = np.all(np.abs(p.pos) < 0.5 - 1.2 * p.h.max(), axis=1)    # away from the edge
    assert inner.sum() > 500
    np.testing.assert_allclose(p.div_v[inner], 3 * k, rtol=1e-10)
    p.A *= 1.1
    hy.predict(p, np.ones(n, bool), dt)
    pred = {f: getattr(p, f)[inner].copy() for f in ("rho", "rho_bar", "P_bar", "c")}
    p.pos *= 1 + k * dt
    p.h *= 1 + k * dt
    tree.refit(t, p.pos, p.h)
    hy.density(p, t, np.ones(n, bool), iterate_h=False)
    for f, v in pred.items():
        np.testing.assert_allclose(v, getattr(p, f)[inner], rtol=5 * (k * dt) ** 2, err_msg=f)


@pytest.mark.parametrize("scheme", list(SCHEMES))
def test_entropy_from_internal_energy_round_trip(scheme):
    """init_entropy(u) then u = A rho_bar^(gamma-1)/(gamma-1) returns the given u, also where u
    varies by x100 between neighbours (P-SPH's rho_bar depends on the neighbours' A)."""
    rng = np.random.default_rng(8)
    n = 1500
    u = 10 ** rng.uniform(0, 2, n)
    p, t, hy = _state(rng.random((n, 3)), rng.uniform(1, 10, n) / n, u, np.ones(3),
                      scheme=scheme)
    u_back = p.A * p.rho_bar ** (2 / 3) / (2 / 3)
    np.testing.assert_allclose(u_back, u[p.ids - 1], rtol=1e-6)
    if scheme == "pressure-entropy":
        assert np.max(np.abs(p.rho_bar / p.rho - 1)) > 0.1    # rho_bar really differs from rho


def test_conduction_flows_from_hot_to_cold_at_a_pressure_jump():
    """u = 1 | 4 at equal density and rest: the conductive du/dt heats the cold side, cools the hot
    side, conserves sum m u exactly, and vanishes without the pressure jump (the limiter)."""
    pos = lattice(np.zeros(3), [1.0, 0, 0], [128, 0, 0])
    period = np.array([1.0, 0, 0])
    u = np.where((pos[:, 0] > 0.25) & (pos[:, 0] < 0.75), 4.0, 1.0)
    p, t, hy = _state(pos, np.full(128, 1 / 128), u, period, dim=1, n_ngb=5.0,
                      conductivity=0.25)
    hot = (p.pos[:, 0] > 0.25) & (p.pos[:, 0] < 0.75)
    du = p.extra["du_visc"]
    assert np.sum(p.mass[hot] * du[hot]) < 0 < np.sum(p.mass[~hot] * du[~hot])
    scale = np.max(np.abs(du))
    assert np.all(du[hot] < 1e-6 * scale) and np.all(du[~hot] > -1e-6 * scale)
    assert abs(np.sum(p.mass * du)) < 1e-12 * np.sum(p.mass * np.abs(du))
    p2, _, hy2 = _state(pos, np.where(u > 2, 0.25, 1.0) / 128, u, period, dim=1, n_ngb=5.0,
                        conductivity=0.25)      # rho x4 on the hot side: P is uniform
    assert np.max(np.abs(p2.extra["du_visc"])) < 1e-5 * scale     # achieved: 6e-8
