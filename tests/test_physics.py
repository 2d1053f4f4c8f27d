"""Physics modules: external potentials (physics/potentials.py) and their coupling as a source
term (accelerations of every particle type, orbital timestep, potential energy)."""
import numpy as np
import pytest

from galsph.hydro import Hydro, HydroParams
from galsph.integrator import Integrator
from galsph.particles import DM, Particles
from galsph.physics.potentials import ExternalPotential


def test_point_mass_and_hernquist_fields_are_minus_grad_phi():
    rng = np.random.default_rng(3)
    x = rng.normal(size=(50, 3))
    for pot in (ExternalPotential("point_mass", 2.0, [0.1, 0, 0], softening=0.3),
                ExternalPotential("hernquist", 2.0, [0, 0.2, 0], a=0.7)):
        g, phi = pot.field(x)
        eps = 1e-6
        for k in range(3):
            dx = np.zeros(3)
            dx[k] = eps
            num = -(pot.field(x + dx)[1] - pot.field(x - dx)[1]) / (2 * eps)
            np.testing.assert_allclose(g[:, k], num, rtol=1e-6, atol=1e-9)
        r = np.linalg.norm(x - pot.centre, axis=1)
        # circular velocity from the radial force
        np.testing.assert_allclose(pot.circular_velocity(r) ** 2,
                                   r * np.linalg.norm(g, axis=1), rtol=1e-10)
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
                    dt_max=0.0, dt_min=0.0, t_begin=0.0, sources=[pot])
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
