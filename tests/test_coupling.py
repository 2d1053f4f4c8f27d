"""The module protocol (galsph/coupling.py): registered modules conform, keyed random numbers,
rates that become entropy exactly, and events that append, remove and convert particles with
bit-exact restarts."""
import shutil
from pathlib import Path

import h5py
import numba
import numpy as np
import pytest

from galsph import cli, physics
from galsph.config import Key
from galsph.coupling import Field, Module, keyed_uniform, protocol_problems
from galsph.hydro import Hydro, HydroParams
from galsph.ics.lattice import lattice
from galsph.integrator import Integrator
from galsph.io.snapshot import read_snapshot
from galsph.particles import Particles
from galsph.run import Run

RUNS = Path(__file__).resolve().parents[1] / "runs"


def test_every_registered_module_follows_the_protocol():
    assert physics.MODULES
    for name, module in physics.MODULES.items():
        assert module.NAME == name
        assert protocol_problems(module) == [], name
        assert physics.SECTIONS[name] is module.SCHEMA
    assert protocol_problems(object) == [f"no {k}" for k in ("NAME", "SCHEMA", "FIELDS",
                                                             "from_config", "timestep",
                                                             "rates", "events", "state",
                                                             "restore")]
    assert protocol_problems(Module) == ["from_config must be written (the base class has "
                                         "none)", "NAME must be a non-empty string"]


def test_keyed_random_numbers_depend_on_the_key_only():
    ids = np.arange(1, 20001, dtype=np.int64)
    u = keyed_uniform(7, 12, 0, ids)
    perm = np.random.default_rng(0).permutation(len(ids))
    np.testing.assert_array_equal(keyed_uniform(7, 12, 0, ids[perm]), u[perm])
    assert np.all((u >= 0) & (u < 1)) and abs(u.mean() - 0.5) < 0.01
    assert abs(np.corrcoef(u[:-1], u[1:])[0, 1]) < 0.03
    for other in (keyed_uniform(8, 12, 0, ids), keyed_uniform(7, 13, 0, ids),
                  keyed_uniform(7, 12, 1, ids)):
        assert np.mean(other == u) < 1e-3
    before = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        np.testing.assert_array_equal(keyed_uniform(7, 12, 0, ids), u)
    finally:
        numba.set_num_threads(before)


class Heater(Module):
    """du/dt = q (physical) for every gas particle."""
    NAME = "heater"

    def __init__(self, q):
        self.q = q

    def rates(self, ctx, rows):
        ctx.du_dt[rows[ctx.ptype(rows) == 0]] += self.q


@pytest.mark.parametrize("scheme", ["pressure-entropy", "density-entropy"])
def test_a_heating_rate_becomes_exactly_that_thermal_energy(scheme):
    """A periodic gas (u scattered by 10 %) heated at du/dt = q: E_kin + E_th grows by M q t to
    1e-5 (the scheme's entropy rate of a module's du/dt; the usual (gamma-1) rho^(1-gamma) du/dt
    in P-SPH, or a wrong a-factor, misses by more)."""
    m = 6
    pos = lattice([0, 0, 0], [1, 1, 1], [m, m, m], "bcc")
    n = len(pos)
    rng = np.random.default_rng(2)
    p = Particles.gas(pos, np.zeros((n, 3)), np.full(n, 1.0 / n), h=np.full(n, 0.35))
    period = np.ones(3)
    q = 0.3
    it = Integrator(p, Hydro(HydroParams(scheme=scheme, dim=3, n_ngb=48.0), period), period,
                    courant=0.1, dt_max=0.01, dt_min=0.0, t_begin=0.0, modules=[Heater(q)])
    it.start(u=np.full(n, 1.0) * (1 + 0.1 * rng.random(n)))
    e0 = sum(it.energies()[:2])
    while it.t < 0.5:
        it.step(0.5)
    assert sum(it.energies()[:2]) == pytest.approx(e0 + q * 0.5, rel=1e-5)


class Churn(Module):
    """Every `every`-th step: converts some active gas to stars, spawns half-mass star children
    of others, removes some stars (test module; keyed random numbers)."""
    NAME = "churn"
    SCHEMA = {"on": Key("bool", False), "every": Key("int", 4, min=1, max=100)}
    FIELDS = {"generation": Field(np.float64, (), "Generation", ptypes=(0, 4))}

    def __init__(self, every):
        self.every = every
        self.events_done = 0

    @classmethod
    def from_config(cls, section, setup):
        return cls(section["every"]) if section["on"] else None

    def events(self, ctx, rows):
        if ctx.step % self.every:
            return
        u = ctx.random(rows)
        kind = ctx.ptype(rows)
        gas, star = rows[kind == 0], rows[kind == 4]
        ug, us = u[kind == 0], u[kind == 4]
        ctx.convert(gas[ug < 0.02], 4)
        parents = gas[(ug >= 0.02) & (ug < 0.04)]
        ctx.spawn(parents, 0.5 * ctx.mass(parents), 4,
                  {"generation": ctx.field("generation", parents) + 1})
        ctx.remove(star[us < 0.2])
        ctx.kick(gas[ug > 0.98], np.full((int(np.sum(ug > 0.98)), 3), 0.01))
        self.events_done += 1

    def state(self):
        return {"events_done": np.array([self.events_done])}

    def restore(self, d):
        self.events_done = int(d["events_done"][0])


@pytest.fixture
def churn_registered(monkeypatch):
    monkeypatch.setitem(physics.MODULES, "churn", Churn)
    monkeypatch.setitem(physics.SECTIONS, "churn", Churn.SCHEMA)


def _run(dest, sets, **kw):
    if not dest.exists():
        dest.mkdir(parents=True)
        shutil.copy(RUNS / "sedov" / "config.toml", dest / "config.toml")
    sets = sets + ["output.progress=false", "churn.on=true", "churn.every=3",
                   "ics.resolution=12", "simulation.t_end=0.01", "output.times=[0.004]"]
    return Run(dest, cli._overrides(sets), **kw).execute()


@pytest.mark.parametrize("threads", [1, 2])
def test_appended_removed_converted_particles_restart_bit_exactly(tmp_path, churn_registered,
                                                                   threads):
    from test_restart import _assert_same_run, _final_state
    if threads > numba.config.NUMBA_NUM_THREADS:
        pytest.skip("needs 2 numba threads")
    before = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        full = tmp_path / "full"
        _run(full, [])
        arrays, meta = _final_state(full)
        n_steps = meta["integrator"]["step_count"]
        first, _ = read_snapshot(full / "output" / "snapshot_000.hdf5")
        last, _ = read_snapshot(full / "output" / "snapshot_002.hdf5")
        kinds = arrays["particles/ptype"]
        assert np.sum(kinds == 4) > 5 and len(kinds) != first.n     # stars made and removed
        assert last.n == len(kinds)
        ids = arrays["particles/ids"]
        assert len(np.unique(ids)) == len(ids) and ids.max() > first.ids.max()   # new ids
        assert meta["integrator"]["next_id"] > ids.max()
        assert np.any(arrays["extra/generation"] == 1)
        with h5py.File(full / "output" / "snapshot_002.hdf5") as f:   # a module's dataset
            assert np.any(f["PartType4/Generation"][...] == 1)
        split = tmp_path / "split"
        out = _run(split, [], max_steps=n_steps // 2)
        assert out.stopped == f"--max-steps {n_steps // 2}"
        out = _run(split, [], restart=True)
        assert out.stopped is None
    finally:
        numba.set_num_threads(before)
    _assert_same_run(full, split)
