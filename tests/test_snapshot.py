"""Snapshot write/read (DESIGN §4.4): roundtrip, atomic writes, and what yt makes of the file."""
import os

import h5py
import numpy as np
import pytest

from galsph.io import snapshot
from galsph.io.snapshot import flatten_params, read_snapshot, write_snapshot
from galsph.particles import Particles
from galsph.units import UNIT_LENGTH_CGS, UNIT_MASS_CGS

GAMMA = 5.0 / 3.0
COMMON = dict(time=0.25, dimensions=3, gamma=GAMMA, scheme="pressure-entropy",
              kernel="wendland-c4")


def random_parts(n_gas=50, n_dm=30, seed=1):
    rng = np.random.default_rng(seed)
    gas = Particles.gas(rng.random((n_gas, 3)), rng.normal(size=(n_gas, 3)),
                        rng.random(n_gas) + 0.1, h=rng.random(n_gas) + 0.05)
    for name in ("A", "rho", "rho_bar", "P_bar", "alpha"):
        getattr(gas, name)[:] = rng.random(n_gas) + 0.5
    gas.time_bin[:] = rng.integers(0, 20, n_gas)
    dm = Particles.gas(rng.random((n_dm, 3)), rng.normal(size=(n_dm, 3)), rng.random(n_dm) + 0.1,
                       ids=np.arange(n_gas + 1, n_gas + n_dm + 1))
    dm.ptype[:] = 1
    return Particles.concatenate([gas, dm])


def test_roundtrip(tmp_path):
    parts = random_parts()
    params = flatten_params({"simulation": {"dimensions": 3, "periodic": True,
                                            "box_size": [1.0, 1.0, 1.0], "name": "x",
                                            "nothing": None},
                             "hydro": {"gamma": GAMMA, "scheme": "pressure-entropy",
                                       "sub": {"deep": 2}}})
    assert params["hydro:sub:deep"] == 2 and params["simulation:box_size"] == [1.0, 1.0, 1.0]
    path = tmp_path / "snap.hdf5"
    write_snapshot(path, parts, box_size=(1.0, 1.0, 1.0), params=params, **COMMON)
    back, header = read_snapshot(path)

    gas = parts.ptype == 0
    for name in ("pos", "vel", "mass", "ids", "ptype"):
        assert np.array_equal(getattr(back, name), getattr(parts, name)), name
    for name in ("A", "h", "rho", "rho_bar", "P_bar", "alpha", "time_bin"):
        assert np.array_equal(getattr(back, name)[gas], getattr(parts, name)[gas]), name
    assert back.pos.dtype == np.float64 and back.ids.dtype == np.int64

    assert header["Time"] == 0.25 and isinstance(header["Time"], float)
    assert header["Dimensions"] == 3 and header["Code"] == "galsph"
    assert header["SPHScheme"] == "pressure-entropy" and header["Kernel"] == "wendland-c4"
    assert list(header["NumPart_ThisFile"]) == [50, 30, 0, 0, 0, 0]
    assert header["ComovingIntegrationOn"] == 0 and header["HubbleParam"] == 1.0
    assert np.array_equal(header["BoxSizeXYZ"], [1.0, 1.0, 1.0])

    with h5py.File(path) as f:
        assert set(f) == {"Header", "Parameters", "PartType0", "PartType1"}
        assert f["PartType0/ParticleIDs"].dtype == np.uint64
        assert f["PartType0/Masses"].dtype == np.float64
        assert set(f["PartType1"]) == {"Coordinates", "Velocities", "ParticleIDs", "Masses"}
        u = f["PartType0/InternalEnergy"][...]
        assert np.allclose(u, parts.A[gas] * parts.rho_bar[gas] ** (GAMMA - 1) / (GAMMA - 1))
        hdr = f["Header"].attrs
        assert hdr["NumPart_Total"].dtype == np.uint32 and hdr["GIZMO_version"] == 2022
        assert hdr["Flag_DoublePrecision"] == 1 and hdr["MassTable"].shape == (6,)
        p = f["Parameters"].attrs
        assert p["simulation:periodic"] == 1 and p["hydro:gamma"] == GAMMA
        assert p["simulation:name"] == b"x" and "simulation:nothing" not in p
        assert np.array_equal(p["simulation:box_size"], [1.0, 1.0, 1.0])


def test_periodic_wrap(tmp_path):
    parts = random_parts(n_gas=4, n_dm=0)
    parts.pos[:] = [[-0.25, 0.5, 1.25], [1.0, -1e-17, 0.0], [0.5, 0.5, 0.5], [3.0, 2.5, -0.5]]
    write_snapshot(tmp_path / "w.hdf5", parts, box_size=(2.0, 1.0, 0.0), **COMMON)
    back, _ = read_snapshot(tmp_path / "w.hdf5")
    assert np.allclose(back.pos, [[1.75, 0.5, 1.25], [1.0, 0.0, 0.0], [0.5, 0.5, 0.5],
                                  [1.0, 0.5, -0.5]])
    assert np.all(back.pos[:, :2] < [2.0, 1.0]) and np.all(back.pos[:, :2] >= 0)
    assert parts.pos[0, 0] == -0.25          # the store itself is not modified
    write_snapshot(tmp_path / "nw.hdf5", parts, box_size=(2.0, 1.0, 0.0), periodic=False,
                   **COMMON)
    assert np.array_equal(read_snapshot(tmp_path / "nw.hdf5")[0].pos, parts.pos)


def test_non_cubic_box(tmp_path):
    path = tmp_path / "tube.hdf5"
    write_snapshot(path, random_parts(n_dm=0), box_size=(2.0, 0.125, 0.125), **COMMON)
    with h5py.File(path) as f:
        assert f["Header"].attrs["BoxSize"].shape == ()
        assert f["Header"].attrs["BoxSize"] == 2.0
        assert np.array_equal(f["Header"].attrs["BoxSizeXYZ"], [2.0, 0.125, 0.125])
    _, header = read_snapshot(path)
    assert header["BoxSize"] == 2.0
    assert np.array_equal(header["BoxSizeXYZ"], [2.0, 0.125, 0.125])


def test_atomic_write_keeps_old_file(tmp_path, monkeypatch):
    path = tmp_path / "snap.hdf5"
    write_snapshot(path, random_parts(), box_size=(1, 1, 1), **COMMON)
    before = path.read_bytes()

    def boom(parts, idx, ctx):
        raise RuntimeError("disk on fire")

    broken = [f._replace(derive=boom) if f.name == "Pressure" else f for f in snapshot.FIELDS]
    monkeypatch.setattr(snapshot, "FIELDS", broken)
    with pytest.raises(RuntimeError, match="disk on fire"):
        write_snapshot(path, random_parts(seed=2), box_size=(1, 1, 1), **COMMON)
    assert path.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["snap.hdf5"]
    # and a fresh path is not created at all
    with pytest.raises(RuntimeError):
        write_snapshot(tmp_path / "new.hdf5", random_parts(), box_size=(1, 1, 1), **COMMON)
    assert sorted(os.listdir(tmp_path)) == ["snap.hdf5"]


def test_missing_required_dataset(tmp_path):
    path = tmp_path / "snap.hdf5"
    write_snapshot(path, random_parts(), box_size=(1, 1, 1), **COMMON)
    with h5py.File(path, "a") as f:
        del f["PartType1/Velocities"]
        del f["PartType0/Alpha"]                 # optional: no error
    with pytest.raises(ValueError, match=r"snap\.hdf5.*PartType1/Velocities"):
        read_snapshot(path)


def test_comoving_header(tmp_path):
    path = tmp_path / "cosmo.hdf5"
    cosmo = {"Omega0": 0.3, "OmegaLambda": 0.7, "OmegaBaryon": 0.05, "HubbleParam": 0.7}
    write_snapshot(path, random_parts(), box_size=(10, 10, 10), comoving=True, cosmology=cosmo,
                   **{**COMMON, "time": 0.5})
    _, h = read_snapshot(path)
    assert h["ComovingIntegrationOn"] == 1 and h["Redshift"] == pytest.approx(1.0)
    assert h["Omega_Lambda"] == h["OmegaLambda"] == 0.7 and h["Omega_Radiation"] == 0.0
    assert h["HubbleParam"] == 0.7


# ---------------------------------------------------------------------------------- yt checks
RHO = 2.5


@pytest.fixture(scope="module")
def cube(tmp_path_factory):
    n, box = 8, 1.0
    dx = box / n
    grid = (np.arange(n) + 0.5) * dx
    pos = np.stack(np.meshgrid(grid, grid, grid, indexing="ij"), axis=-1).reshape(-1, 3)
    parts = Particles.gas(pos, np.zeros_like(pos), np.full(n**3, RHO * box**3 / n**3),
                          h=2.5 * dx)
    parts.rho[:] = RHO
    parts.rho_bar[:] = RHO
    parts.A[:] = (GAMMA - 1.0) / RHO ** (GAMMA - 1.0)         # u = 1 (km/s)^2
    parts.P_bar[:] = parts.A * RHO**GAMMA
    path = tmp_path_factory.mktemp("yt") / "cube.hdf5"
    write_snapshot(path, parts, box_size=(box,) * 3, **{**COMMON, "time": 0.0},
                   params=flatten_params({"simulation": {"box_size": [box] * 3}}))
    return path


@pytest.fixture(scope="module")
def ds(cube):
    yt = pytest.importorskip("yt")
    yt.set_log_level(40)
    return yt.load(str(cube))


def test_yt_frontend_and_units(ds):
    assert type(ds).__name__ == "GizmoDataset"
    assert not ds.cosmological_simulation
    assert float(ds.length_unit.to("kpc").v) == pytest.approx(1.0, rel=1e-12)
    assert float(ds.mass_unit.to("Msun").v) == pytest.approx(1e10, rel=1e-12)
    assert float(ds.domain_width.to("kpc").v[0]) == pytest.approx(1.0)
    ad = ds.all_data()
    rho = ad["gas", "density"].to("g/cm**3").v
    assert rho.size == 512
    assert rho.mean() == pytest.approx(RHO * UNIT_MASS_CGS / UNIT_LENGTH_CGS**3, rel=1e-6)
    # yt 4.4.3 has no ('gas', 'specific_thermal_energy') alias for this frontend: use PartType0
    u = ad["PartType0", "specific_thermal_energy"].to("km**2/s**2").v
    assert u.mean() == pytest.approx(1.0, rel=1e-12)
    # without ElectronAbundance yt takes T = (gamma-1) mu m_H u / k_B with its default mu
    from unyt import kb, mh
    t_expect = ((GAMMA - 1) * ds.mu * mh * (1.0 * ds.units.km / ds.units.s) ** 2 / kb).to("K").v
    assert ad["gas", "temperature"].to("K").v.mean() == pytest.approx(t_expect, rel=1e-6)


def test_yt_projection_png(ds, tmp_path):
    import yt
    out = tmp_path / "proj.png"
    yt.ProjectionPlot(ds, "z", ("gas", "density")).save(str(out))
    assert out.exists() and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_star_particles_roundtrip_as_parttype4(tmp_path):
    parts = random_parts(n_gas=20, n_dm=10)
    parts.ptype[-4:] = 4                                # four of the collisionless are stars
    path = tmp_path / "s.hdf5"
    write_snapshot(path, parts, box_size=(1.0, 1.0, 1.0), **COMMON)
    back, header = read_snapshot(path)
    assert list(header["NumPart_ThisFile"]) == [20, 6, 0, 0, 4, 0]
    order = np.argsort(back.ids)
    ref = np.argsort(parts.ids)
    for name in ("pos", "vel", "mass", "ptype"):
        assert np.array_equal(getattr(back, name)[order], getattr(parts, name)[ref]), name
    with h5py.File(path) as f:
        assert set(f) >= {"PartType0", "PartType1", "PartType4"}
