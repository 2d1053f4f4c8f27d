"""Tree gravity: softening kernel, node moments, accuracy against direct summation."""
import numpy as np
import pytest
from scipy.integrate import quad

from galsph import gravity, kernels
from galsph.ics.spheres import hernquist, plummer


def test_softening_is_the_potential_of_a_cubic_spline_mass():
    h = 0.7
    s3 = kernels.sigma(kernels.CUBIC, 3)
    for r in [0.01, 0.1, 0.3, 0.349, 0.351, 0.5, 0.69, 0.7, 0.71, 2.0]:
        g, p = gravity.softened(r, h)
        # g = p'(r) / r
        eps = 1e-6
        dp = (gravity.softened(r + eps, h)[1] - gravity.softened(r - eps, h)[1]) / (2 * eps)
        assert g == pytest.approx(dp / r, rel=1e-6)
        # g r^3 = M(<r) of a unit mass distributed as W(r, h)
        w = lambda x: 4 * np.pi * x * x * kernels.kernel_values(np.array([x]), h, kernels.CUBIC,
                                                                3, s3)[0][0]
        m_in = quad(w, 0.0, min(r, h), points=[0.5 * h])[0]
        assert g * r ** 3 == pytest.approx(m_in, rel=1e-8)
    assert gravity.softened(2.0, h) == (1 / 8.0, -0.5)


def _errors(pos, mass, soft, **kw):
    acc, pot, ni = gravity.accelerations(pos, mass, soft, return_interactions=True, **kw)
    ref, pref = gravity.direct_sum(pos, mass, np.broadcast_to(soft, len(pos)).copy(), 1.0)
    err = np.linalg.norm(acc - ref, axis=1) / np.linalg.norm(ref, axis=1)
    perr = np.abs(pot / pref - 1)
    return err, perr, ni, acc, ref


def _uniform_cube(n, seed=2):
    rng = np.random.default_rng(seed)
    return rng.random((n, 3)), np.full(n, 1.0 / n)


MODELS = {
    "cube": lambda n: _uniform_cube(n),
    "plummer": lambda n: plummer(n, r_max=20.0)[0::2],
    "hernquist": lambda n: hernquist(n, r_max=50.0),
}


@pytest.mark.parametrize("model", list(MODELS))
def test_tree_force_against_direct_sum(model):
    n = 20000
    pos, mass = MODELS[model](n)
    soft = 0.01 if model != "cube" else 0.002
    p99 = {}
    for theta in (0.5, 0.7, 1.0):
        err, perr, ni, acc, ref = _errors(pos, mass, soft, theta=theta)
        p99[theta] = np.percentile(err, 99)
        assert np.percentile(perr, 99) < p99[theta]      # potentials are more accurate
        assert np.mean(ni) < 0.2 * n                    # and cheaper than the direct sum
    assert p99[0.7] < 0.02, p99
    assert p99[0.5] < p99[0.7] < p99[1.0], p99
    err, _, _, _, _ = _errors(pos, mass, soft, opening="relative", err_tol_force=0.005)
    assert np.percentile(err, 99) < 0.02


def test_total_momentum_change_is_small():
    pos, mass = MODELS["plummer"](5000)
    acc, _ = gravity.accelerations(pos, mass, 0.01, theta=0.7)
    f = np.sum(mass[:, None] * acc, axis=0)
    assert np.linalg.norm(f) < 1e-3 * np.sum(mass * np.linalg.norm(acc, axis=1))


def test_pairs_within_a_softening_stay_softened():
    """Softening ten times the spacing, theta = 0.3: the tree's error stays at its multipole
    level (what reaches a particle from within a softening length is always the softened pair
    sum, never an unsoftened leaf or node)."""
    rng = np.random.default_rng(6)
    n = 4000
    pos = rng.random((n, 3))
    mass = np.full(n, 1.0 / n)
    err, perr, _, _, _ = _errors(pos, mass, 0.05, theta=0.3)
    assert np.percentile(err, 99) < 2e-3 and err.max() < 1e-2, (np.percentile(err, 99), err.max())
    assert perr.max() < 1e-4


def test_active_subset_gets_the_forces_of_the_full_walk():
    """Walking only the groups (and super-groups) that hold an active particle gives those
    particles exactly the forces of the all-active walk and leaves the other rows alone."""
    from galsph import tree as treemod
    pos, mass = MODELS["plummer"](20000)
    n = len(pos)
    soft = np.full(n, 0.01)
    order = treemod.sort_order(pos, np.zeros(3))
    p, m, h = pos[order], mass[order], soft[order]
    tr = treemod.build(p, h, np.zeros(3))
    full, fpot, _ = gravity.tree_accelerations(tr, p, m, h, theta=0.7)
    rng = np.random.default_rng(3)
    for frac in (0.001, 0.05, 0.5):
        active = rng.random(n) < frac
        acc = np.full((n, 3), 7.0)
        pot = np.full(n, 7.0)
        gravity.tree_accelerations(tr, p, m, h, theta=0.7, active=active,
                                   out=(acc, pot, np.zeros(n, np.int64)))
        assert np.array_equal(acc[active], full[active])
        assert np.array_equal(pot[active], fpot[active])
        assert np.all(acc[~active] == 7.0) and np.all(pot[~active] == 7.0)


def test_walk_groups_must_fit_in_a_super_group():
    from galsph import tree as treemod
    pos, mass = _uniform_cube(3000)
    order = treemod.sort_order(pos, np.zeros(3))
    h = np.full(3000, 0.01)
    tr = treemod.build(pos[order], h, np.zeros(3), group_size=4 * gravity.SUPER_SIZE)
    with pytest.raises(ValueError, match="super-group size"):
        gravity.tree_accelerations(tr, pos[order], mass, h)
    none = np.zeros(3000, np.bool_)
    tr = treemod.build(pos[order], h, np.zeros(3))
    acc, pot, _ = gravity.tree_accelerations(tr, pos[order], mass, h, active=none)
    assert not acc.any() and not pot.any()


def test_quadrupole_node_far_field():
    """A distant compact cluster acts as one accepted node: the quadrupole term removes most of
    the monopole's error (what remains is octupole order)."""
    rng = np.random.default_rng(4)
    cl = 0.1 * rng.standard_normal((200, 3)) * [1.0, 0.5, 0.2]
    far = np.array([[5.0, 3.0, -2.0]])
    pos = np.vstack([cl, far])
    mass = np.concatenate([rng.uniform(0.5, 1.5, 200), [1e-12]])
    acc, pot, ni = gravity.accelerations(pos, mass, 1e-4, theta=0.5, return_interactions=True)
    assert ni[-1] < 10                                   # the cluster came as node(s)
    ref, pref = gravity.direct_sum(pos, mass, np.full(201, 1e-4), 1.0)
    M = mass[:200].sum()
    d = far[0] - (mass[:200, None] * cl).sum(0) / M
    mono = -M * d / np.linalg.norm(d) ** 3
    err_mono = np.linalg.norm(mono - ref[-1]) / np.linalg.norm(ref[-1])
    err = np.linalg.norm(acc[-1] - ref[-1]) / np.linalg.norm(ref[-1])
    assert err < 0.1 * err_mono, (err, err_mono)
    assert abs(pot[-1] / pref[-1] - 1) < 1e-6


# -- periodic (TreePM) ---------------------------------------------------------------------------

def test_periodic_single_particle_matches_ewald():
    from galsph.ewald import ewald_acc
    rng = np.random.default_rng(1)
    src = np.array([[0.3, 0.4, 0.5]])
    d = rng.uniform(-0.5, 0.5, (4000, 3))
    d = d[np.linalg.norm(d, axis=1) > 0.02]
    pos = np.vstack([src, (src + d) % 1.0])
    mass = np.concatenate([[1.0], np.full(len(d), 1e-12)])
    acc, _ = gravity.accelerations(pos, mass, 1e-5, box_size=1.0, pm_mesh=64)
    ref = ewald_acc(d, 1.0)
    err = np.linalg.norm(acc[1:] - ref, axis=1) / np.linalg.norm(ref, axis=1)
    assert np.median(err) < 1e-3 and np.percentile(err, 99) < 0.01, np.percentile(err, 99)


def test_periodic_uniform_lattice_feels_no_force():
    m = 16
    g = (np.arange(m) + 0.5) / m
    pos = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    mass = np.full(len(pos), 1.0 / len(pos))
    acc, _ = gravity.accelerations(pos, mass, 0.01, box_size=1.0)
    typical = mass[0] * m ** 2                      # G m / a^2, a the lattice spacing
    assert np.max(np.abs(acc)) < 1e-6 * typical


def test_periodic_clustered_forces_against_ewald_pair_sum():
    from galsph.ewald import ewald_acc
    rng = np.random.default_rng(8)
    n = 400
    pos = np.vstack([0.5 + 0.05 * rng.standard_normal((n // 2, 3)),
                     rng.random((n - n // 2, 3))]) % 1.0
    mass = rng.uniform(0.5, 1.5, n) / n
    acc, _ = gravity.accelerations(pos, mass, 1e-3, box_size=1.0, theta=0.7, pm_mesh=32)
    d = pos[:, None, :] - pos[None, :, :]
    off = ~np.eye(n, dtype=bool)
    pair = np.zeros((n, n, 3))
    pair[off] = ewald_acc(d[off], 1.0)            # acceleration at x_i from unit mass at x_j
    ref = np.sum(mass[None, :, None] * pair, axis=1)
    err = np.linalg.norm(acc - ref, axis=1) / np.linalg.norm(ref, axis=1)
    assert np.percentile(err, 99) < 0.02, np.percentile(err, 99)
    net = np.linalg.norm(np.sum(mass[:, None] * acc, axis=0))
    assert net < 1e-3 * np.sum(mass * np.linalg.norm(acc, axis=1))


def test_treepm_of_a_cosmological_box_against_ewald():
    """A 16^3 dark-matter box of 25 Mpc/h moved by the Zel'dovich displacement of z = 0 (its
    sheets and filaments: a clustered cosmological field), the run's default TreePM (θ = 0.7,
    mesh 16, softening 1/40 of the spacing): the accelerations of 64 particles against the
    Ewald pair sum over all 4096 have an rms error of 0.5 % at most (measured 1.7e-3 for
    these 64, 6.4e-4 over 300; p99 4.9e-3, bound 2 %)."""
    from galsph.config import parse_section
    from galsph.ewald import ewald_acc
    from galsph.ics import cosmological as cic
    from galsph.physics.cosmology import Comoving
    from galsph.units import G_CODE
    L = 25000.0
    cosmo = Comoving.from_parameters(0.3, 0.7, 0.048, 0.68, 0.1, 1.0, 1.5)
    ctx = dict(dim=3, box=np.full(3, L), periodic=True, gamma=5 / 3, n_ngb=48.0, seed=1,
               a_begin=1.0, Omega0=0.3, OmegaLambda=0.7, OmegaBaryon=0.048, HubbleParam=0.68,
               H0=0.1, G=G_CODE, cosmology=cosmo, rundir=None)
    p = cic.make_cosmological(parse_section(dict(resolution=16, gas=False, lpt_order=1),
                                            cic.SCHEMA, "config.toml", "ics"), ctx)
    acc, _ = gravity.accelerations(p.pos, p.mass, L / 16 / 40, G=G_CODE, box_size=L)
    targets = np.random.default_rng(0).choice(len(p.pos), 64, replace=False)
    ref = np.zeros((len(targets), 3))
    for i, t in enumerate(targets):
        d = p.pos[t] - p.pos
        other = np.any(d != 0, axis=1)
        ref[i] = np.sum(p.mass[other, None] * ewald_acc(d[other], L, G_CODE), axis=0)
    err = np.linalg.norm(acc[targets] - ref, axis=1)
    rms = np.sqrt(np.mean(err ** 2) / np.mean(np.sum(ref ** 2, axis=1)))
    assert rms < 5e-3, rms
    assert np.percentile(err / np.linalg.norm(ref, axis=1), 99) < 0.02


def _jeans_quarter_period(G, m=12, amp=1e-3):
    """Zero crossing of the x-velocity mode sin(2 pi x) of a uniform periodic gas (rho = P = 1,
    gamma = 5/3) started with v_x = amp sin(2 pi x): at pi / (2 omega), omega^2 = c^2 k^2 - 4 pi G rho."""
    from galsph.hydro import Hydro, HydroParams
    from galsph.ics.lattice import lattice
    from galsph.integrator import Integrator
    from galsph.particles import Particles
    pos = lattice([0, 0, 0], [1, 1, 1], [m, m, m], "bcc")
    n = len(pos)
    vel = np.zeros((n, 3))
    vel[:, 0] = amp * np.sin(2 * np.pi * pos[:, 0])
    p = Particles.gas(pos, vel, np.full(n, 1.0 / n), h=np.full(n, 2.0 / m))
    period = np.ones(3)
    hydro = Hydro(HydroParams(dim=3, n_ngb=48.0, viscosity="monaghan-balsara", alpha=0.0), period)
    grav = gravity.Gravity(G, softening={"gas": 0.05}, box_size=1.0,
                           pm_mesh=gravity.periodic_mesh(n)) if G > 0 else None
    it = Integrator(p, hydro, period, courant=0.1, dt_max=0.005, dt_min=0.0, t_begin=0.0,
                    gravity=grav)
    it.start(A=np.full(n, 1.0))
    mode = lambda: 2 * np.mean(p.vel[:, 0] * np.sin(2 * np.pi * p.pos[:, 0]))
    ts, modes = [0.0], [mode()]
    while it.t < 0.4 and modes[-1] > 0:
        it.step(0.4)
        ts.append(it.t)
        modes.append(mode())
    k = int(np.nonzero(np.asarray(modes) <= 0)[0][0])
    return ts[k - 1] + (ts[k] - ts[k - 1]) * modes[k - 1] / (modes[k - 1] - modes[k]), it


def test_jeans_oscillation_frequency_with_periodic_gravity():
    ck2 = 5.0 / 3.0 * (2 * np.pi) ** 2
    G = 0.5 * ck2 / (4 * np.pi)                    # 4 pi G rho = c^2 k^2 / 2
    t0, _ = _jeans_quarter_period(0.0)
    tg, it = _jeans_quarter_period(G)
    assert t0 == pytest.approx(np.pi / (2 * np.sqrt(ck2)), rel=0.05), t0    # SPH sound speed
    # gravity against the measured hydro frequency: omega_g^2 = omega_0^2 - 4 pi G rho
    w0 = np.pi / (2 * t0)
    assert tg == pytest.approx(np.pi / (2 * np.sqrt(w0 ** 2 - 0.5 * ck2)), rel=0.03), (tg, t0)
    # the potential is the zero-mean (Ewald) one, phi_i = sum_{j != i} G m_j psi(x_ij) (softened
    # within h): 20 of them
    from galsph.ewald import ewald_pot
    p = it.parts
    acc, pot = np.zeros((p.n, 3)), np.zeros(p.n)
    it.gravity.accelerations(p, it.tree, np.ones(p.n, np.bool_), acc, pot)
    h = 0.05                                        # the softening: -1/r -> p(r, h) inside h
    for i in np.linspace(0, p.n - 1, 20).astype(int):
        d = p.pos[i] - np.delete(p.pos, i, axis=0)
        d -= np.round(d)
        r = np.sqrt(np.sum(d * d, axis=1))
        soft = np.array([gravity.softened(x, h)[1] + 1.0 / x if x < h else 0.0 for x in r])
        ref = G * np.sum(np.delete(p.mass, i) * (ewald_pot(d, 1.0) + soft))
        # (tree errors: 1e-3 G M / L; the box mean of the short range is 0.08 G M / L here)
        assert pot[i] == pytest.approx(ref, abs=1e-3 * G * p.mass.sum()), (i, pot[i], ref)
    e0 = it.energies()
    assert e0[2] == pytest.approx(0.5 * np.sum(p.mass * pot), rel=1e-12)
