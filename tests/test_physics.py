"""Physics modules: external potentials (physics/potentials.py) and their coupling as a source
term (accelerations of every particle type, orbital timestep, potential energy)."""
import numpy as np
import pytest

from galsph.hydro import Hydro, HydroParams
from galsph.integrator import Integrator
from galsph.particles import DM, Particles
from galsph.physics.potentials import ExternalPotential


def test_external_fields_are_minus_grad_phi_and_phi_solves_poisson():
    """g = -grad Phi (central differences), V_c^2 = R |g| in the plane, and for the NFW halo and
    the Miyamoto-Nagai disk the Laplacian of Phi is 4 pi G times their published densities
    (Navarro et al. 1997; Miyamoto & Nagai 1975, eq. 5)."""
    rng = np.random.default_rng(3)
    x = rng.normal(size=(50, 3))
    GM, a, b = 2.0, 0.7, 0.3
    for pot in (ExternalPotential("point_mass", GM, [0.1, 0, 0], softening=0.3),
                ExternalPotential("hernquist", GM, [0, 0.2, 0], a=a),
                ExternalPotential("nfw", GM, [0, 0.2, 0], a=a),
                ExternalPotential("miyamoto_nagai", GM, [0, 0.2, 0.1], a=a, b=b)):
        g, phi = pot.field(x)
        eps = 1e-6
        lap = np.zeros(len(x))
        for k in range(3):
            dx = np.zeros(3)
            dx[k] = eps
            num = -(pot.field(x + dx)[1] - pot.field(x - dx)[1]) / (2 * eps)
            np.testing.assert_allclose(g[:, k], num, rtol=1e-6, atol=1e-9)
            h = 1e-3
            dx[k] = h
            lap += (pot.field(x + dx)[1] - 2 * phi + pot.field(x - dx)[1]) / h ** 2
        d = x - pot.centre
        R, z = np.hypot(d[:, 0], d[:, 1]), d[:, 2]
        r = np.linalg.norm(d, axis=1)
        if pot.kind == 2:
            rho = GM / (4 * np.pi * a ** 3) / ((r / a) * (1 + r / a) ** 2)
        elif pot.kind == 3:
            zb = np.sqrt(z * z + b * b)
            rho = b * b * GM / (4 * np.pi) * (a * R ** 2 + (a + 3 * zb) * (a + zb) ** 2) / (
                (R ** 2 + (a + zb) ** 2) ** 2.5 * zb ** 3)
        if pot.kind in (2, 3):
            np.testing.assert_allclose(lap, 4 * np.pi * rho, rtol=1e-4)
        plane = x.copy()
        plane[:, 2] = pot.centre[2]
        g, _ = pot.field(plane)
        Rp = np.linalg.norm(plane - pot.centre, axis=1)
        np.testing.assert_allclose(pot.circular_velocity(Rp) ** 2,
                                   Rp * np.linalg.norm(g, axis=1), rtol=1e-10)
    pm = ExternalPotential("point_mass", 1.0, [0, 0, 0])
    np.testing.assert_allclose(pm.field(np.array([[2.0, 0, 0]]))[0][0], [-0.25, 0, 0])


def test_collisionless_orbit_in_a_point_mass_potential():
    """One particle on a circular orbit at r = 1 about G M = 1 for 5 orbits: KDK keeps the
    radius to 1e-3 and the energy to 1e-4 with 100 steps per orbit (dt = T/100)."""
    p = Particles.gas(np.array([[1.0, 0.0, 0.0], [3.0, 0.0, 0.0]]),
                      np.array([[0.0, 1.0, 0.0], [0.0, 1 / np.sqrt(3.0), 0.0]]),
                      np.array([1e-3, 1e-3]))
    p.ptype[:] = DM
    pot = ExternalPotential("point_mass", 1.0, [0.0, 0.0, 0.0], timestep_fraction=0.01)
    it = Integrator(p, Hydro(HydroParams(dim=3), np.zeros(3)), np.zeros(3), courant=0.1,
                    dt_max=0.0, dt_min=0.0, t_begin=0.0, modules=[pot])
    it.dt_max = 10 * np.pi
    it.start(A=np.zeros(2))
    e0 = it.energies()
    for t_out in np.linspace(2 * np.pi, 10 * np.pi, 5):
        while it.t < t_out:
            it.step(t_out)
    r = np.linalg.norm(it.parts.pos, axis=1)
    inner = np.argmin(r)
    assert abs(r[inner] - 1) < 1e-3 and abs(r[1 - inner] - 3) < 1e-3, r
    e1 = it.energies()
    assert abs((e1[0] + e1[2]) / (e0[0] + e0[2]) - 1) < 1e-4
    assert e0[2] == pytest.approx(-1e-3 * (1 + 1 / 3.0))        # sum m Phi
    # the outer particle takes longer steps (orbital timestep ~ r^1.5)
    assert it.parts.time_bin[1 - inner] < it.parts.time_bin[inner]


def _driving_field(d, pts):
    from galsph.physics.turbulence import _field
    acc = np.zeros_like(pts)
    _field(pts, np.arange(len(pts)), d.kvec, np.ascontiguousarray(d.amp.real),
           np.ascontiguousarray(d.amp.imag), d.L, acc)
    return acc


def test_turbulence_driving_is_solenoidal_with_the_stated_amplitude_and_correlation():
    """The OU driving field: divergence-free (finite differences against k |a|), each component
    with rms `acceleration` over space and time, and amplitudes correlated as exp(-dt/t_corr)."""
    from galsph.physics.turbulence import Driving
    d = Driving(2.0, 0.3, k_min=1.0, k_max=3.0, t_corr=0.5, dt_update=0.05, seed=3)
    rng = np.random.default_rng(0)
    x = rng.random((200, 3)) * 2.0
    eps = 1e-5
    e = np.eye(3) * eps
    div = sum((_driving_field(d, x + e[k]) - _driving_field(d, x - e[k]))[:, k]
              for k in range(3)) / (2 * eps)
    grad_scale = 2 * np.pi * 3 / 2.0 * np.sqrt(np.mean(_driving_field(d, x) ** 2))
    assert np.max(np.abs(div)) < 1e-6 * grad_scale
    g = (np.arange(12) + 0.5) / 12 * 2.0
    grid = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3).copy()
    ms, amps = [], []
    for t in np.arange(0.0, 100.0, 0.05):
        d.advance(t)
        amps.append(d.amp.copy())
        if len(amps) % 10 == 0:
            ms.append(np.mean(_driving_field(d, grid) ** 2, axis=0))
    assert np.sqrt(np.mean(ms)) == pytest.approx(0.3, rel=0.08)
    a = np.array(amps).reshape(len(amps), -1)
    corr = [np.mean(np.real(np.sum(a[lag:] * np.conj(a[:len(a) - lag]), axis=1)))
            / np.mean(np.sum(np.abs(a) ** 2, axis=1)) for lag in (10, 20)]
    np.testing.assert_allclose(corr, np.exp(-np.array([0.5, 1.0]) / 0.5), atol=0.06)
