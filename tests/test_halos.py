"""Friends-of-friends halos and the mass function (galsph.analysis): groups planted in a
uniform background are found with their exact membership, mass and centre, also across the
periodic boundary; the catalogue file; dn/dlog M of a known set of masses."""
import h5py
import numpy as np
import pytest

from galsph import analysis
from galsph.units import UNIT_LENGTH_CGS, UNIT_MASS_CGS, UNIT_VELOCITY_CGS

L = 10000.0
M_P = 0.01                      # 1e10 Msun/h per particle


def _snapshot(path, pos):
    n = len(pos)
    with h5py.File(path, "w") as f:
        h = f.create_group("Header")
        attrs = dict(NumPart_ThisFile=np.array([0, n, 0, 0, 0, 0]),
                     NumPart_Total=np.array([0, n, 0, 0, 0, 0]),
                     NumPart_Total_HighWord=np.zeros(6, int),
                     MassTable=np.array([0, M_P, 0, 0, 0, 0]), Time=0.5, Redshift=1.0,
                     BoxSize=L, NumFilesPerSnapshot=1, Omega0=0.3, OmegaLambda=0.7,
                     HubbleParam=0.7, Flag_Sfr=0, Flag_Cooling=0, Flag_StellarAge=0,
                     Flag_Metals=0, Flag_Feedback=0, Flag_DoublePrecision=1,
                     UnitLength_In_CGS=UNIT_LENGTH_CGS, UnitMass_In_CGS=UNIT_MASS_CGS,
                     UnitVelocity_In_CGS=UNIT_VELOCITY_CGS)
        h.attrs.update(attrs)
        g = f.create_group("PartType1")
        g["Coordinates"] = pos
        g["Velocities"] = np.zeros((n, 3))
        g["ParticleIDs"] = np.arange(1, n + 1)


def test_planted_groups_are_found_exactly(tmp_path):
    """Four Gaussian clumps (400, 150, 60, 20 particles, sigma = 15 kpc/h) in 3000 uniform
    particles (mean spacing 690 kpc/h, linking length 0.2 of it = 138 kpc/h; the background is
    far below the linking density): FoF returns exactly the four, most massive first, with
    M = N m_p and the members' centre of mass; the clump on the box corner is one
    group centred across the boundary; min_particles = 32 drops the smallest two."""
    rng = np.random.default_rng(1)
    sizes = [400, 150, 60, 20]
    centres = np.array([[5000.0, 8600.0, 2150.0], [10.0, 9990.0, 5.0],
                        [7600.0, 4300.0, 5400.0], [1200.0, 7000.0, 5300.0]])
    clumps = [c + rng.normal(0, 15.0, (n, 3)) for c, n in zip(centres, sizes)]
    pos = np.mod(np.concatenate(clumps + [rng.uniform(0, L, (3000, 3))]), L)
    _snapshot(tmp_path / "snap.hdf5", pos)
    h = analysis.halos(tmp_path / "snap.hdf5", tmp_path / "halos.hdf5", min_particles=10)
    np.testing.assert_array_equal(h["n"], sizes)
    np.testing.assert_allclose(h["mass"], np.array(sizes) * M_P * 1e10, rtol=1e-10)
    for clump, x in zip(clumps, h["position"]):         # (the clumps' own centres of mass)
        d = x - clump.mean(axis=0)
        d -= L * np.round(d / L)
        assert np.all(np.abs(d) < 1e-6 * L), (clump.mean(axis=0), x)
    with h5py.File(tmp_path / "halos.hdf5") as f:
        np.testing.assert_array_equal(f["NumPart"][...], sizes)
        assert f.attrs["Redshift"] == pytest.approx(1.0) and f.attrs["LinkingLength"] == 0.2
        assert f["Mass"].attrs["units"] == "Msun/h"
    big = analysis.halos(tmp_path / "snap.hdf5", min_particles=32)
    np.testing.assert_array_equal(big["n"], [400, 150, 60])


def test_mass_function_counts_and_poisson_errors():
    """dn/dlog10 M = counts / (V dlog10 M) with V in (Mpc/h)^3 and sqrt(counts) errors."""
    m = np.array([1e11, 2e11, 4e11, 1.5e12, 2e12])
    centres, dn, err, counts = analysis.mass_function(m, 50000.0, np.array([11, 11.5, 12, 12.5]))
    np.testing.assert_array_equal(counts, [2, 1, 2])
    np.testing.assert_allclose(dn, counts / 50.0 ** 3 / 0.5)
    np.testing.assert_allclose(err, np.sqrt(counts) / 50.0 ** 3 / 0.5)
    np.testing.assert_allclose(centres, [11.25, 11.75, 12.25])


def test_spherical_overdensity_of_an_isothermal_sphere(tmp_path):
    """A singular isothermal sphere, M(<r) = M_0 r / r_0 (radii uniform in [0, r_0]), of
    dark matter and gas in the mass ratio 5:1, centred near a box corner and started from a
    centre 40 kpc/h off: mean enclosed density 3 M_0 / (4π r_0 r^2), so R_200 = (3 M_0 /
    (4π r_0 200 ρ_crit(z)))^(1/2) with ρ_crit(z) a^3 = ρ̄_m E(z)^2 a^3 / Ω_m (astropy's E(z),
    ρ̄_m the box's mean); M_200 = M_0 R_200 / r_0 and the gas a sixth of it, to the sampling
    noise; the centre is found to 1 % of R_200."""
    from astropy.cosmology import FlatLambdaCDM
    from galsph.io.snapshot import write_snapshot
    from galsph.particles import Particles
    rng = np.random.default_rng(3)
    n, r0, a = 60000, 2000.0, 0.5
    r = rng.uniform(0, r0, n)
    u = rng.normal(size=(n, 3))
    centre = np.array([100.0, 9950.0, 30.0])
    pos = np.mod(centre + r[:, None] * u / np.linalg.norm(u, axis=1)[:, None], L)
    parts = Particles.empty(n)
    parts.pos[:] = pos
    parts.ptype[:] = np.where(np.arange(n) % 6 == 0, 0, 1)
    parts.mass[:] = M_P
    parts.ids[:] = np.arange(1, n + 1)
    parts.rho[:] = parts.rho_bar[:] = parts.h[:] = parts.A[:] = 1.0
    cosmo = {"Omega0": 0.3, "OmegaLambda": 0.7, "OmegaBaryon": 0.05, "HubbleParam": 0.7}
    write_snapshot(tmp_path / "sis.hdf5", parts, time=a, box_size=[L] * 3, dimensions=3,
                   gamma=5 / 3, scheme="pressure-entropy", kernel="cubic", comoving=True,
                   cosmology=cosmo)
    so = analysis.spherical_overdensity(tmp_path / "sis.hdf5", [centre + 40.0], [1e13])
    rho_c = n * M_P / L ** 3 / 0.3 * FlatLambdaCDM(70, 0.3).efunc(1 / a - 1) ** 2 * a ** 3
    M0 = n * M_P
    R200 = np.sqrt(3 * M0 / (4 * np.pi * r0 * 200 * rho_c))
    assert 100 < R200 < 0.8 * r0
    assert so["R"][0] == pytest.approx(R200, rel=0.02)
    assert so["M"][0] == pytest.approx(M0 * R200 / r0 * 1e10, rel=0.03)
    assert so["M_gas"][0] / so["M"][0] == pytest.approx(1 / 6, rel=0.03)
    d = so["centre"][0] - centre
    assert np.linalg.norm(d - L * np.round(d / L)) < 0.01 * R200
