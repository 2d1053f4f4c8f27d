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
    of others, removes some stars, decouples and recouples some gas (test module; keyed random
    numbers)."""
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
        ctx.decouple(gas[(ug >= 0.04) & (ug < 0.07)])
        ctx.decouple(gas[(ug >= 0.07) & (ug < 0.09)], on=False)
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
        assert np.any(arrays["particles/decoupled"])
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



class Launcher(Module):
    """At the first events, decouples the gas particle `pid` and kicks it by dv (or, with
    remove, takes it out of the run); puts it back after t_back (test module)."""
    NAME = "launcher"

    def __init__(self, pid, dv, t_back, remove=False):
        self.pid, self.dv, self.t_back, self.remove = pid, dv, t_back, remove
        self.launched = False

    def events(self, ctx, rows):
        me = rows[ctx.ids(rows) == self.pid]
        if not me.size:
            return
        if self.remove:
            ctx.remove(me)
        elif not self.launched:
            ctx.decouple(me)
            ctx.kick(me, np.array([[self.dv, 0.0, 0.0]]))
            self.launched = True
        elif ctx.time > self.t_back and ctx.decoupled(me)[0]:
            ctx.decouple(me, on=False)


def _seen_density(p, i, H, kid, sig, exclude=None):
    """Brute-force sum_j m_j W(r_ij, H) over the non-decoupled gas (but the rows `exclude`) and
    i itself (periodic box 1)."""
    from galsph.kernels import kernel_values
    d = p.pos - p.pos[i]
    d -= np.round(d)
    r = np.sqrt(np.sum(d * d, axis=1))
    keep = ~p.decoupled if exclude is None else ~p.decoupled & ~exclude
    keep[i] = True
    w, _, _ = kernel_values(r[keep], H, kid, 3, sig)
    return float(np.sum(p.mass[keep] * w))


def _by_id(p, name, skip):
    order = np.argsort(p.ids)
    order = order[p.ids[order] != skip]
    return getattr(p, name)[order]


@pytest.mark.parametrize("scheme", ["pressure-entropy", "density-entropy"])
def test_a_decoupled_particle_has_no_hydro_interaction_until_it_is_put_back(scheme):
    """A gas particle of a uniform gas at rest, decoupled and kicked to Mach 4: the rest of the
    gas evolves as if it had been removed (positions, velocities and A to 1e-9; the gas closes
    the hole it leaves); its own velocity and A do not change (no hydro force, no heating); the
    gas's densities are sums over the seen particles only, its own keeps the self term.  Put
    back, it is braked and heats the gas, and the total momentum is conserved."""
    from galsph.kernels import KERNELS, sigma
    m = 5
    pos = lattice([0, 0, 0], [1, 1, 1], [m, m, m], "bcc")
    n = len(pos)
    period = np.ones(3)
    c_s = np.sqrt(5.0 / 3.0 * 2.0 / 3.0)           # u = 1, gamma = 5/3
    pid, dv, t_back = 37, 4.0 * c_s, 0.06
    hp = HydroParams(scheme=scheme, dim=3, n_ngb=48.0)

    def integrator(remove):
        p = Particles.gas(pos, np.zeros((n, 3)), np.full(n, 1.0 / n), h=np.full(n, 0.4))
        it = Integrator(p, Hydro(hp, period), period, courant=0.1, dt_max=0.01, dt_min=0.0,
                        t_begin=0.0, modules=[Launcher(pid, dv, t_back, remove)])
        it.start(u=np.ones(n))
        return it

    it, ref = integrator(False), integrator(True)
    A0 = it.parts.A[0]
    for x in (it, ref):
        while x.t < t_back - 1e-12:
            x.step(t_back)
            p = x.parts
            if x is it:
                w = np.flatnonzero(p.ids == pid)[0]
                assert p.decoupled[w] and np.sum(p.decoupled) == 1
                np.testing.assert_allclose(p.vel[w], [dv, 0, 0], rtol=0, atol=1e-12 * dv)
                assert abs(p.A[w] / A0 - 1) < 1e-12
    p, q = it.parts, ref.parts
    assert np.abs(_by_id(q, "vel", pid)).max() > 1e-3 * c_s            # the hole closes
    for name, scale in (("pos", 1.0), ("vel", c_s), ("A", A0)):
        np.testing.assert_allclose(_by_id(p, name, pid), _by_id(q, name, pid), rtol=0,
                                   atol=1e-9 * scale, err_msg=name)
    w = np.flatnonzero(p.ids == pid)[0]
    others = np.flatnonzero(p.ids != pid)
    kid, sig = KERNELS["cubic"], sigma(KERNELS["cubic"], 3)
    d = p.pos - p.pos[w]
    d -= np.round(d)
    near = others[np.argsort(np.sum(d[others] ** 2, axis=1))[:4]]
    for i in list(near) + [w]:       # all active at this sync (dt_max); w: with its self term
        assert p.rho[i] == pytest.approx(_seen_density(p, i, p.h[i], kid, sig), rel=1e-10)
    mom0 = np.sum(p.mass[:, None] * p.vel, axis=0)
    while it.t < 2 * t_back - 1e-12:
        it.step(2 * t_back)
    p = it.parts
    w = np.flatnonzero(p.ids == pid)[0]
    assert not p.decoupled[w]
    braking = p.mass[w] * (dv - p.vel[w, 0])
    assert braking > 0.1 * p.mass[w] * dv                          # braked by the gas
    assert np.max(p.A / A0) > 1.001                                # and heats it
    # the gas takes up what it loses (to the individual steps' O(dt) asymmetry)
    change = np.sum(p.mass[:, None] * p.vel, axis=0) - mom0
    assert np.abs(change).max() < 0.1 * braking


def test_module_fields_come_back_from_a_snapshot(tmp_path, churn_registered):
    """A run --from-snapshot reads the modules' datasets of the snapshot back into their fields."""
    full = tmp_path / "full"
    _run(full, [])
    src = full / "output" / "snapshot_001.hdf5"
    with h5py.File(src) as f:
        ids = np.concatenate([f[f"PartType{t}/ParticleIDs"][...] for t in (0, 4)])
        gen = np.concatenate([f[f"PartType{t}/Generation"][...] for t in (0, 4)])
    assert np.any(gen == 1)
    again = tmp_path / "again"
    again.mkdir()
    shutil.copy(full / "config.toml", again / "config.toml")
    Run(again, cli._overrides(["output.progress=false", "churn.on=true", "simulation.t_end=0.01",
                              "output.times=[]"]),
        from_snapshot=src, max_steps=1).execute()
    with h5py.File(again / "output" / "snapshot_000.hdf5") as f:
        ids2 = np.concatenate([f[f"PartType{t}/ParticleIDs"][...] for t in (0, 4)])
        gen2 = np.concatenate([f[f"PartType{t}/Generation"][...] for t in (0, 4)])
    np.testing.assert_array_equal(gen2[np.argsort(ids2)], gen[np.argsort(ids)])


class Former(Module):
    """At the first events: spawns half-mass stars from three gas particles, converts one and
    decouples one (test module)."""
    NAME = "former"

    def __init__(self, spawn, convert, decouple):
        self.spawn, self.convert, self.decouple = spawn, convert, decouple
        self.done = False

    def events(self, ctx, rows):
        if self.done:
            return
        ids = ctx.ids(rows)
        parents = rows[np.isin(ids, self.spawn)]
        ctx.spawn(parents, 0.5 * ctx.mass(parents), 4)
        ctx.convert(rows[np.isin(ids, self.convert)], 4)
        ctx.decouple(rows[np.isin(ids, self.decouple)])
        self.done = True


@pytest.mark.parametrize("scheme", ["pressure-entropy", "density-entropy"])
def test_the_neighbours_sums_are_recomputed_after_a_spawn_a_conversion_and_a_decoupling(scheme):
    """Right after the events of a uniform gas (equal A: rho_bar = rho) that spawned three
    half-mass stars, converted one particle and decoupled another, every gas particle's rho
    and rho_bar are the sums over the seen gas at its H with the new masses (1e-10): not the
    stale sums of the step's density pass, which are off by ~1 % beside a spawn."""
    from galsph.kernels import KERNELS, sigma
    m = 6
    pos = lattice([0, 0, 0], [1, 1, 1], [m, m, m], "bcc")
    n = len(pos)
    p = Particles.gas(pos, np.zeros((n, 3)), np.full(n, 1.0 / n), h=np.full(n, 0.4))
    hp = HydroParams(scheme=scheme, dim=3, n_ngb=48.0)
    it = Integrator(p, Hydro(hp, np.ones(3)), np.ones(3), courant=0.1, dt_max=0.01, dt_min=0.0,
                    t_begin=0.0, modules=[Former([10, 100, 200], [50], [150])])
    it.start(u=np.ones(n))
    it.step(0.01)
    p = it.parts
    assert it.t == 0.01 and np.sum(p.ptype == 4) == 4 and np.sum(p.decoupled) == 1
    kid, sig = KERNELS["cubic"], sigma(KERNELS["cubic"], 3)
    gas = np.flatnonzero(p.ptype == 0)
    want = np.array([_seen_density(p, i, p.h[i], kid, sig, exclude=p.ptype != 0)
                     for i in gas])
    np.testing.assert_allclose(p.rho[gas], want, rtol=1e-10)
    np.testing.assert_allclose(p.rho_bar[gas], want, rtol=1e-10)


class FastLauncher(Launcher):
    """A Launcher whose decoupled particle keeps short steps (as a wind's)."""

    def timestep(self, ctx, rows):
        dt = np.full(len(rows), np.inf)
        dt[(ctx.ids(rows) == self.pid) & ctx.decoupled(rows)] = 1e-4
        return dt


def test_a_recoupled_particle_wakes_its_neighbours_at_once():
    """In the events that recouple a particle on short steps, every gas neighbour on a step more
    than LIMITER_DELTA bins longer is woken: its step begins now, at most LIMITER_DELTA bins
    above the recoupled particle's (without the wake they would stay ~6 bins above)."""
    from galsph import timestep as ts
    m = 5
    pos = lattice([0, 0, 0], [1, 1, 1], [m, m, m], "bcc")
    n = len(pos)
    pid = 37
    p = Particles.gas(pos, np.zeros((n, 3)), np.full(n, 1.0 / n), h=np.full(n, 0.4))
    it = Integrator(p, Hydro(HydroParams(dim=3, n_ngb=48.0), np.ones(3)), np.ones(3),
                    courant=0.1, dt_max=0.01, dt_min=0.0, t_begin=0.0,
                    modules=[FastLauncher(pid, 0.5, 0.013)])
    it.start(u=np.ones(n))
    was = False
    while it.t < 0.05 - 1e-12:
        it.step(0.05)
        p = it.parts
        w = np.flatnonzero(p.ids == pid)[0]
        if was and not p.decoupled[w]:
            break
        was = bool(p.decoupled[w])
    else:
        pytest.fail("never recoupled")
    d = p.pos - p.pos[w]
    d -= np.round(d)
    r = np.sqrt(np.sum(d * d, axis=1))
    near = (r < np.maximum(p.h, p.h[w])) & (p.ptype == 0)
    near[w] = False
    assert near.sum() > 20
    assert p.time_bin[w] >= np.median(p.time_bin) + 5
    assert np.all(p.time_bin[near] >= p.time_bin[w] - ts.LIMITER_DELTA)
    assert np.all(p.ti_begin[near] == it.ti)
