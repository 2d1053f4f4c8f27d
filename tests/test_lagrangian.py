"""The equation of motion against the Lagrangian it is derived from (Hopkins 2013 §2).

Both schemes are L = sum_k m_k v_k^2 / 2 - E_th(x), with the smoothing lengths fixed by the
number-density constraint kappa_d H_i^d sum_j W_ij(H_i) = N_ngb, and

    pressure-entropy:  E_th = 1/(gamma-1) sum_i x_i y_i^(gamma-1),  x_i = m_i A_i^(1/gamma),
                       y_i = sum_j x_j W_ij(H_i)
    density-entropy:   E_th = 1/(gamma-1) sum_i m_i A_i rho_i^(gamma-1),  rho_i = sum_j m_j W_ij(H_i).

So at fixed entropies m_k a_k = -dE_th/dx_k, with every H re-solved when x_k moves: this pins the
pair force, f_ij and the grad-h terms together.  E_th here is an independent O(N^2) numpy sum
(only the kernel function is galsph's), its H solved by Newton to round-off; the derivative is a
central difference.  With viscosity and conductivity on, the energy E_kin + E_th of the code's
rates (a, dA/dt) must be conserved: d/dt E_th along (v, dA/dt) = -sum m v.a, and at fixed
positions dE_th/dt = sum m du_visc.
"""
import numpy as np
import pytest

from galsph import kernels, tree
from galsph.hydro import SCHEMES, Hydro, HydroParams
from galsph.particles import Particles

GAMMA = 5.0 / 3.0
CASES = {1: (80, 5.0), 2: (300, 20.0), 3: (700, 48.0)}     # dim: (N, N_ngb), cubic kernel


def _separations(pos, dim):
    """Minimum-image distance matrix r_ij in the unit periodic box."""
    d = pos[:, None, :dim] - pos[None, :, :dim]
    d -= np.round(d)
    return np.sqrt(np.sum(d * d, axis=-1))


def _kernel(q, kid, dim):
    """sigma w(q) and sigma dw/dq, i.e. W and dW/dr for H = 1, elementwise on a matrix."""
    W, dW, _ = kernels.kernel_values(q.ravel(), 1.0, kid, dim, kernels.sigma(kid, dim))
    return W.reshape(q.shape), dW.reshape(q.shape)


def _solve_h(r, H, kid, dim, n_ngb, h_min=0.0):
    """Newton on kappa_d sum_j sigma w(r_ij/H_i) = N_ngb for every i, to round-off; H >= h_min."""
    kappa = kernels.kappa(dim)
    H = np.maximum(H, h_min)
    for _ in range(100):
        q = r / H[:, None]
        W, dW = _kernel(q, kid, dim)
        N = kappa * W.sum(1)
        dN = -kappa * np.sum(q * dW, axis=1) / H
        step = np.where(H > h_min, (N - n_ngb) / dN, 0.0)
        H = np.maximum(H - step, h_min)
        if np.max(np.abs(step / H)) < 1e-15:
            break
    return H


def _thermal_energy(pos, mass, A, H, scheme, kid, dim, n_ngb, h_min=0.0):
    r = _separations(pos, dim)
    H = _solve_h(r, H, kid, dim, n_ngb, h_min)
    W = _kernel(r / H[:, None], kid, dim)[0] / H[:, None] ** dim
    if scheme == "pressure-entropy":
        x = mass * A ** (1.0 / GAMMA)
        return np.sum(x * (W @ x) ** (GAMMA - 1.0)) / (GAMMA - 1.0)
    return np.sum(mass * A * (W @ mass) ** (GAMMA - 1.0)) / (GAMMA - 1.0)


def _random_set(dim, seed, vel_scale=0.0, case=None):
    """Random positions, masses spanning x10 and entropies x100 (log-uniform)."""
    n, n_ngb = case or CASES[dim]
    rng = np.random.default_rng(seed)
    pos = np.zeros((n, 3))
    pos[:, :dim] = rng.random((n, dim))
    mass = rng.uniform(1.0, 10.0, n) / n
    A = 10.0 ** rng.uniform(0.0, 2.0, n)
    vel = np.zeros((n, 3))
    vel[:, :dim] = vel_scale * rng.standard_normal((n, dim))
    return pos, vel, mass, A, n_ngb


def _code_state(pos, vel, mass, A, scheme, dim, n_ngb, **kw):
    """galsph's density and force passes, at smoothing lengths converged to round-off."""
    n = len(pos)
    period = np.array([1.0 if k < dim else 0.0 for k in range(3)])
    h0 = (n_ngb / (kernels.kappa(dim) * n)) ** (1.0 / dim) * np.ones(n)
    p = Particles.gas(pos, vel, mass, h=h0)
    p.extra["A"] = A.copy()
    p.reorder(tree.sort_order(p.pos, period))
    t = tree.build(p.pos, p.h, period)
    hy = Hydro(HydroParams(scheme=scheme, dim=dim, n_ngb=n_ngb, gamma=GAMMA, **kw), period)
    hy.init_entropy(p, t, A=p.extra["A"])
    kid = kernels.KERNELS[kw.get("kernel", "cubic")]
    p.h[:] = _solve_h(_separations(p.pos, dim), p.h.copy(), kid, dim, n_ngb, kw.get("h_min", 0.0))
    tree.refit_hmax(t, p.h)
    everyone = np.ones(n, bool)
    hy.density(p, t, everyone, iterate_h=False)
    hy.force(p, t, everyone, heating=p.add_field("du_visc"))
    return p, hy


def _worst_force_error(p, scheme, dim, n_ngb, kernel="cubic", count=6, h_min=0.0, rows=None):
    """max over `count` random particles (or `rows`) of |m a + dE_th/dx| / |dE_th/dx|."""
    kid = kernels.KERNELS[kernel]
    eps = 1e-5 * np.mean(p.h)
    worst = 0.0
    rows = np.random.default_rng(7).choice(p.n, count, replace=False) if rows is None else rows
    for k in rows:
        grad = np.zeros(3)
        for c in range(dim):
            E = []
            for s in (1.0, -1.0):
                q = p.pos.copy()
                q[k, c] += s * eps
                E.append(_thermal_energy(q, p.mass, p.A, p.h.copy(), scheme, kid, dim, n_ngb,
                                         h_min))
            grad[c] = (E[0] - E[1]) / (2 * eps)
        worst = max(worst, np.linalg.norm(p.mass[k] * p.acc[k] + grad) / np.linalg.norm(grad))
    return worst


@pytest.mark.parametrize("scheme", list(SCHEMES))
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_force_is_minus_the_gradient_of_the_thermal_energy(scheme, dim):
    pos, vel, mass, A, n_ngb = _random_set(dim, seed=100 + dim)
    p, hy = _code_state(pos, vel, mass, A, scheme, dim, n_ngb)
    worst = _worst_force_error(p, scheme, dim, n_ngb)
    assert worst < 1e-6, worst                   # achieved: 1e-9 to 1.4e-8


KERNEL_CASES = [(1, "quintic", 80, 8.0), (1, "wendland_c2", 80, 6.0), (1, "wendland_c4", 80, 8.0),
                (2, "quintic", 600, 30.0), (2, "wendland_c2", 500, 25.0),
                (2, "wendland_c4", 700, 34.0), (3, "wendland_c2", 1500, 100.0)]


@pytest.mark.parametrize("dim,kernel,n,n_ngb", KERNEL_CASES,
                         ids=[f"{d}-{k}" for d, k, _, _ in KERNEL_CASES])
def test_force_is_minus_the_gradient_for_the_other_kernels(dim, kernel, n, n_ngb):
    """The same for the quintic and Wendland kernels (their dW/dH enters F), pressure-entropy."""
    pos, vel, mass, A, n_ngb = _random_set(dim, seed=400 + dim, case=(n, n_ngb))
    p, hy = _code_state(pos, vel, mass, A, "pressure-entropy", dim, n_ngb, kernel=kernel)
    worst = _worst_force_error(p, "pressure-entropy", dim, n_ngb, kernel, count=3)
    assert worst < 1e-6, worst


@pytest.mark.parametrize("scheme", list(SCHEMES))
@pytest.mark.parametrize("dim", [1, 3])
def test_viscous_and_conductive_rates_conserve_energy(scheme, dim):
    """E_th(x + eps v, A + eps dA/dt) - E_th(x - eps v, A - eps dA/dt) = -2 eps sum m v.a, and
    at fixed x the entropy rates carry exactly sum m du_visc of heat."""
    pos, vel, mass, A, n_ngb = _random_set(dim, seed=200 + dim, vel_scale=3.0)
    p, hy = _code_state(pos, vel, mass, A, scheme, dim, n_ngb, viscosity="constant",
                        alpha=1.0, conductivity=0.25)
    heat = np.sum(p.mass * p.extra["du_visc"])
    power = np.sum(p.mass * np.sum(p.vel * p.acc, axis=1))        # dE_kin/dt
    scale = np.sum(p.mass * np.abs(np.sum(p.vel * p.acc, axis=1)))
    assert heat > 0.01 * scale                                      # viscosity really acts
    E = lambda ds, dA: _thermal_energy(p.pos + ds, p.mass, p.A + dA, p.h.copy(), scheme, 0,
                                       dim, n_ngb)
    eps = 1e-6 * np.mean(p.h) / np.max(np.abs(p.vel))
    dE = (E(eps * p.vel, eps * p.dAdt) - E(-eps * p.vel, -eps * p.dAdt)) / (2 * eps)
    assert abs(dE + power) < 1e-7 * scale, (dE, -power, scale)     # achieved: 2e-11 to 7e-10
    zero = np.zeros_like(p.pos)
    dE_A = (E(zero, eps * p.dAdt) - E(zero, -eps * p.dAdt)) / (2 * eps)
    assert abs(dE_A / heat - 1) < 1e-7, dE_A / heat              # achieved: 4e-12 to 4e-10


@pytest.mark.parametrize("scheme", list(SCHEMES))
def test_smoothing_lengths_held_at_h_min_have_no_grad_h_term(scheme):
    """Where H stops at h_min the constraint is not met and H is a constant: the force is then
    the gradient of E_th with those H fixed (and the others re-solved)."""
    pos, vel, mass, A, n_ngb = _random_set(3, seed=300)
    pos[:150] = 0.4 + 0.12 * pos[:150]                    # a clump 30x denser
    h_min = 0.12
    p, hy = _code_state(pos, vel, mass, A, scheme, 3, n_ngb, h_min=h_min)
    floored = p.h <= h_min
    assert 50 < floored.sum() < p.n - 50
    rows = np.concatenate([np.flatnonzero(floored)[:3], np.flatnonzero(~floored)[:3]])
    worst = _worst_force_error(p, scheme, 3, n_ngb, h_min=h_min, rows=rows)
    assert worst < 1e-6, worst                   # without the fix: 0.6 to 0.8
