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
