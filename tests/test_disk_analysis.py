"""The disk-galaxy helpers of galsph.analysis on a snapshot whose answers are known by
construction: annuli of gas and stars with set particle counts (Σ, v_φ, Σ_SFR), stars formed at
set times (the star-formation history), slabs of gas moving through the planes |z| = 10 and
20 kpc (the mass fluxes), and the face-on and edge-on maps (mass, orientation, weighted means)."""
import numpy as np
import pytest
from astropy import units as u

from galsph import analysis
from galsph.coupling import Field
from galsph.io.snapshot import write_snapshot
from galsph.particles import Particles
from galsph.units import UNIT_DENSITY_CGS, UNIT_MASS_CGS, UNIT_TIME_CGS

C, GAMMA = 100.0, 5.0 / 3.0
M_GAS, M_STAR = 1e-5, 2e-5                  # code masses (1e10 Msun)
EDGES = np.array([0.0, 2.0, 4.0, 6.0, 8.0])
N_GAS, N_DISK = [400, 800, 1200, 1600], [300, 600, 900, 1200]
SFR_PER_PARTICLE = 1e-4                     # Msun/yr
T_FORM = np.array([5.0, 30.0, 60.0, 80.0])  # Myr, the formation times of four star groups
N_FORM = [100, 200, 50, 150]
T_GAS, Z_DISK, Z_WIND = 2.0e4, 0.02, 0.05
MODULE_FIELDS = [("Metallicity", Field(np.float64, (), "Metallicity", ptypes=(0, 4))),
                 ("StellarFormationTime", Field(np.float64, (), "StellarFormationTime",
                                                ptypes=(4,))),
                 ("StarFormationRate", Field(np.float64, (), "StarFormationRate"))]


def _annuli(rng, counts, z_half):
    R = np.concatenate([np.sqrt(rng.uniform(a * a, b * b, n))
                        for a, b, n in zip(EDGES[:-1], EDGES[1:], counts)])
    phi = rng.uniform(0, 2 * np.pi, len(R))
    return np.stack([R * np.cos(phi), R * np.sin(phi), rng.uniform(-z_half, z_half, len(R))], 1)


def _slab(rng, n, z, R_max=5.0, R_min=0.0):
    R = np.sqrt(rng.uniform(R_min ** 2, R_max ** 2, n))
    phi = rng.uniform(0, 2 * np.pi, n)
    return np.stack([R * np.cos(phi), R * np.sin(phi), z + rng.uniform(-0.8, 0.8, n)], 1)


@pytest.fixture(scope="module")
def snapshot(tmp_path_factory):
    """Gas: a disk (|z| < 0.2 kpc, v_φ = 200 km/s, Z = 0.02, 1e-4 Msun/yr each) and wind slabs
    (Z = 0.05) at z = +10 (v_z = +300 km/s, 100), -10 (v_z = -300, 100), +20 (v_z = -100,
    falling in, 100) within R < 5 kpc and 50 at z = +10, R = 40-45 kpc (v_z = +300); a stellar
    disk (PartType2) and stars formed at T_FORM (PartType4) in the same annuli; all gas at
    T_GAS with mu = 1.22."""
    rng = np.random.default_rng(7)
    disk_gas = _annuli(rng, N_GAS, 0.2)
    slabs = [_slab(rng, 100, 10.0), _slab(rng, 100, -10.0), _slab(rng, 100, 20.0),
             _slab(rng, 50, 10.0, R_max=45.0, R_min=40.0)]
    vz = np.repeat([300.0, -300.0, -100.0, 300.0], [100, 100, 100, 50])
    stars2 = _annuli(rng, N_DISK, 0.3)
    stars4 = _annuli(rng, [125, 125, 125, 125], 0.3)
    gas = np.concatenate([disk_gas] + slabs)
    n_gas, n_disk = len(gas), len(disk_gas)
    parts = Particles.empty(n_gas + len(stars2) + len(stars4))
    parts.pos[:] = C + np.concatenate([gas, stars2, stars4])
    parts.ptype[:] = np.repeat([0, 2, 4], [n_gas, len(stars2), len(stars4)])
    parts.mass[:] = np.repeat([M_GAS, M_STAR, M_STAR], [n_gas, len(stars2), len(stars4)])
    parts.ids[:] = np.arange(1, parts.n + 1)
    R = np.hypot(disk_gas[:, 0], disk_gas[:, 1])
    parts.vel[:n_disk, 0] = -200.0 * disk_gas[:, 1] / R
    parts.vel[:n_disk, 1] = 200.0 * disk_gas[:, 0] / R
    parts.vel[n_disk:n_gas, 2] = vz
    parts.rho[:] = parts.rho_bar[:] = 1e-3
    parts.h[:] = np.repeat([1.0, 1.5, 1.0], [n_disk, n_gas - n_disk, parts.n - n_gas])
    u_code = (1.380649e-16 * T_GAS / ((GAMMA - 1) * 1.22 * 1.67262192e-24)) / 1e10  # (km/s)^2
    parts.A[:] = (GAMMA - 1) * u_code / parts.rho ** (GAMMA - 1)
    parts.extra["Metallicity"] = np.where(np.arange(parts.n) < n_disk, Z_DISK, Z_WIND)
    t = np.repeat(T_FORM, N_FORM) * 3.15576e13 / UNIT_TIME_CGS            # Myr -> code
    parts.extra["StellarFormationTime"] = np.concatenate([np.zeros(n_gas + len(stars2)), t])
    parts.extra["StarFormationRate"] = np.where(np.arange(parts.n) < n_disk, SFR_PER_PARTICLE, 0.)
    path = tmp_path_factory.mktemp("disk") / "snap.hdf5"
    write_snapshot(path, parts, time=0.1, box_size=[2 * C] * 3, dimensions=3, gamma=GAMMA,
                   scheme="pressure-entropy", kernel="cubic", periodic=False,
                   params={"hydro:mean_molecular_weight": 1.22}, module_fields=MODULE_FIELDS)
    return path


def test_cylindrical_profiles_count_the_annuli(snapshot):
    """Σ_gas, Σ_stars (the disk and the formed stars), Σ_SFR and v_φ in the annuli, exactly:
    the wind slabs lie outside |z| < 2 kpc."""
    p = analysis.disk_profiles(snapshot, EDGES, z_max=2.0)
    area_pc2 = np.pi * np.diff(EDGES ** 2) * 1e6
    m_sun = UNIT_MASS_CGS / 1.98841e33
    np.testing.assert_array_equal(p["n_gas"], N_GAS)
    np.testing.assert_allclose(p["Sigma_gas"], np.array(N_GAS) * M_GAS * m_sun / area_pc2, rtol=1e-4)
    stars = np.array(N_DISK) + 125
    np.testing.assert_allclose(p["Sigma_stars"], stars * M_STAR * m_sun / area_pc2, rtol=1e-4)
    np.testing.assert_allclose(p["Sigma_sfr"], np.array(N_GAS) * SFR_PER_PARTICLE / (area_pc2 / 1e6),
                               rtol=1e-4)
    np.testing.assert_allclose(p["v_phi"], 200.0, rtol=1e-4)
    np.testing.assert_allclose(p["R"], [1, 3, 5, 7])


def test_star_formation_history_from_the_formation_times(snapshot):
    """SFR in 25 Myr bins: the mass of each group over the bin's width."""
    bins = np.arange(0.0, 101.0, 25.0)
    t, sfr = analysis.star_formation_history(snapshot, bins)
    m = M_STAR * UNIT_MASS_CGS / 1.98841e33
    np.testing.assert_allclose(t, [12.5, 37.5, 62.5, 87.5])
    np.testing.assert_allclose(sfr, np.array(N_FORM) * m / 25e6, rtol=1e-4)


def test_plane_fluxes_of_the_slabs(snapshot):
    """Out through |z| = 10: 200 particles at 300 km/s over 2 kpc (plus 50 at R > 40 kpc unless
    the cylinder excludes them); in through |z| = 20: 100 at 100 km/s."""
    m = M_GAS * UNIT_MASS_CGS / 1.98841e33
    rate = lambda n, v: float(n * m * (v * u.km / u.s).to_value(u.kpc / u.yr) / 2.0)
    f = analysis.plane_fluxes(snapshot, heights=(10.0, 20.0), thickness=2.0, radius=20.0)
    assert f[10.0] == pytest.approx((rate(200, 300), 0.0), rel=1e-4)
    assert f[20.0] == pytest.approx((0.0, rate(100, 100)), rel=1e-4)
    everywhere = analysis.plane_fluxes(snapshot, heights=(10.0,))
    assert everywhere[10.0][0] == pytest.approx(rate(250, 300), rel=1e-4)


def test_face_on_and_edge_on_maps(snapshot):
    """The maps of a 50 kpc cube: the column density integrates to the gas mass inside it
    (2 %); edge-on, the disk's mass is in the rows |z| < 2 kpc and the slabs' rows near
    z = ±10 and 20 kpc carry Z = 0.05, the disk's 0.02; face-on, the disk fills the centre;
    the temperature is T_GAS wherever there is gas; moved off centre, the disk moves along the
    maps' columns (x) and the edge-on map's rows (z, ... at z = +5)."""
    n = 200
    maps = analysis.disk_maps(snapshot, width=50.0, resolution=n)
    pix = (50.0 / n * u.kpc).to_value(u.cm) ** 2
    m_cgs = M_GAS * UNIT_MASS_CGS
    n_inside = sum(N_GAS) + 300
    for view in ("face", "edge"):
        Sigma = maps[view, "density"]
        assert Sigma.shape == (n, n)
        assert Sigma.sum() * pix == pytest.approx(n_inside * m_cgs, rel=0.02), view
        T = maps[view, "temperature"][Sigma > 1e-3 * Sigma.max()]
        np.testing.assert_allclose(T, T_GAS, rtol=0.01)
    z = -25.0 + (np.arange(n) + 0.5) * 50.0 / n                   # the rows' centres
    edge = maps["edge", "density"]
    rows = edge.sum(axis=1) * pix / m_cgs                         # particles per row
    assert rows[np.abs(z) < 2.0].sum() == pytest.approx(sum(N_GAS), rel=0.02)
    assert rows[np.abs(z - 10.0) < 3.0].sum() == pytest.approx(100, rel=0.05)
    assert rows[np.abs(z - 20.0) < 3.0].sum() == pytest.approx(100, rel=0.05)
    Z = maps["edge", "metallicity"]
    assert np.median(Z[np.abs(z) < 0.5][edge[np.abs(z) < 0.5] > 0.1 * edge.max()]) == \
        pytest.approx(Z_DISK, rel=0.02)
    assert np.median(Z[np.abs(z + 10.0) < 0.5][edge[np.abs(z + 10.0) < 0.5] > 0]) == \
        pytest.approx(Z_WIND, rel=0.02)
    face = maps["face", "density"]
    r = np.hypot(z[None, :], z[:, None])
    assert face[r > 10.0].sum() < 0.01 * face.sum()
    off = analysis.disk_maps(snapshot, width=50.0, resolution=n, fields=("density",),
                             centre=(C + 10.0, C, C - 5.0))           # the disk at x = -10 ...
    face, edge = off["face", "density"], off["edge", "density"]
    mean = lambda w: np.sum(z * w) / np.sum(w)
    assert mean(face.sum(axis=0)) == pytest.approx(-10.0, abs=0.3)   # columns: x
    assert mean(face.sum(axis=1)) == pytest.approx(0.0, abs=0.3)     # rows: y
    assert mean(edge[np.abs(z - 5.0) < 2].sum(axis=0)) == pytest.approx(-10.0, abs=0.3)
    assert mean(edge[:, np.abs(z + 10.0) < 10].sum(axis=1)) == pytest.approx(5.0, abs=0.3)


def test_phase_diagram_in_n_H(snapshot):
    """density = "n_H": every gas particle at log10(X rho/m_p) and T_GAS, all the mass in the
    default bins."""
    xe, ye, H, (x, y, m) = analysis.phase_diagram(snapshot, density="n_H")
    n_H = 0.76 * 1e-3 * UNIT_DENSITY_CGS / 1.67262192e-24
    np.testing.assert_allclose(x, np.log10(n_H), atol=1e-6)
    np.testing.assert_allclose(y, np.log10(T_GAS), atol=5e-3)
    assert len(x) == sum(N_GAS) + 350 and H.sum() == pytest.approx(1.0, rel=1e-12)
    assert xe[0] <= x.min() and xe[-1] >= x.max()


def test_star_formation_history_of_a_comoving_run(tmp_path):
    """In a comoving run StellarFormationTime is the scale factor: the stars formed at a = 0.25
    and 0.5 fall in the bins of the universe's age then (astropy's FlatLambdaCDM), with their
    masses in Msun (the snapshot's 1e10 Msun/h)."""
    from astropy.cosmology import FlatLambdaCDM
    parts = Particles.empty(30)
    parts.pos[:] = np.random.default_rng(1).uniform(0, 1000.0, (30, 3))
    parts.ptype[:] = np.repeat([0, 4], [10, 20])
    parts.mass[:] = M_STAR
    parts.ids[:] = np.arange(1, 31)
    parts.rho[:] = parts.rho_bar[:] = parts.h[:] = parts.A[:] = 1.0
    parts.extra["StellarFormationTime"] = np.repeat([0.0, 0.25, 0.5], [10, 5, 15])
    parts.extra["Metallicity"] = parts.extra["StarFormationRate"] = np.zeros(30)
    write_snapshot(tmp_path / "c.hdf5", parts, time=0.6, box_size=[1000.0] * 3, dimensions=3,
                   gamma=GAMMA, scheme="pressure-entropy", kernel="cubic", comoving=True,
                   cosmology={"Omega0": 0.3, "OmegaLambda": 0.7, "OmegaBaryon": 0.05,
                              "HubbleParam": 0.7}, module_fields=MODULE_FIELDS)
    age = FlatLambdaCDM(70, 0.3).age([3.0, 1.0]).to_value(u.Myr)
    bins = np.array([age[0] - 50, age[0] + 50, age[1] - 50, age[1] + 50])
    t, sfr = analysis.star_formation_history(tmp_path / "c.hdf5", bins)
    m = M_STAR * UNIT_MASS_CGS / 1.98841e33 / 0.7          # comoving masses are 1e10 Msun/h
    np.testing.assert_allclose(sfr, [5 * m / 100e6, 0.0, 15 * m / 100e6], rtol=1e-4)
