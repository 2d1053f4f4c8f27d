"""Power-of-two bins, the limiter and wake-ups, and the individual-timestep integrator."""
import numpy as np
import pytest

from galsph import timestep as ts
from galsph import tree
from galsph.coupling import Module
from galsph.hydro import Hydro, HydroParams
from galsph.ics.lattice import lattice
from galsph.integrator import Integrator, StateError
from galsph.particles import OPTIONAL, Particles


# -- the timeline --------------------------------------------------------------------------------

def test_bins_are_the_largest_power_of_two_step_within_the_criterion():
    tl = ts.Timeline(0.3, 0.8)
    dt = np.array([1.0, 0.5, 0.4999999, 0.25, 0.1, 1e-6, 0.5 / 2 ** 20])
    b = tl.bins_for(dt)
    step = tl.dt(b)
    assert np.all(step <= dt)
    assert np.all((b == 0) | (2 * step > dt))          # the next larger step would be too long
    assert b.tolist()[:4] == [0, 0, 1, 1] and b[-1] == 20
    assert tl.bins_for(np.array([0.4]), b_min=3)[0] == 3
    assert tl.max_step_bin(0.2) == 2 and tl.max_step_bin(0.0) == 0
    assert tl.time(ts.TICKS) == 0.8 and tl.time(0) == 0.3
    assert tl.time(ts.TICKS // 4) == pytest.approx(0.425, abs=1e-15)


def test_growth_only_one_bin_and_only_on_the_grid():
    b_old = np.array([5, 5, 5, 0])
    ti = 3 * ts.dti(5)                                   # a multiple of dti(5) but not of dti(4)
    assert ts.restrict_growth(np.array([2, 5, 7, 0]), b_old, ti).tolist() == [5, 5, 7, 0]
    ti = 2 * ts.dti(5)                                   # on the grid of bin 4
    assert ts.restrict_growth(np.array([2, 5, 7, 0]), b_old, ti).tolist() == [4, 5, 7, 0]
    assert ts.align_to(np.array([2, 3, 6]), 3 * ts.dti(5)).tolist() == [5, 5, 6]


def _brute_ngb_max_bin(pos, h, bins, period, gas=None):
    d = pos[:, None, :] - pos[None, :, :]
    for k in range(3):
        if period[k] > 0:
            d[:, :, k] -= period[k] * np.round(d[:, :, k] / period[k])
    r = np.sqrt((d ** 2).sum(-1))
    ngb = (r < np.maximum(h[:, None], h[None, :])) & ~np.eye(len(pos), dtype=bool)
    if gas is not None:                                  # neighbours among the gas only
        ngb &= gas[None, :]
    return np.where(ngb, bins[None, :], -1).max(1), ngb


@pytest.mark.parametrize("periodic", [True, False])
def test_limiter_neighbour_loops_equal_brute_force(periodic):
    rng = np.random.default_rng(3)
    n = 700
    pos = rng.random((n, 3))
    pos[:200] = 0.4 + 0.1 * rng.random((200, 3))
    period = np.ones(3) if periodic else np.zeros(3)
    order = tree.sort_order(pos, period)
    pos = pos[order]
    h = 0.05 + 0.1 * rng.random(n)
    bins = rng.integers(0, 9, n).astype(np.int8)
    t = tree.build(pos, h, period)
    targs = (t.start, t.count, t.first_child, t.n_child, t.lo, t.hi, t.hmax, t.groups)
    expect, ngb = _brute_ngb_max_bin(pos, h, bins, period)
    # random bins, and one bin but for a few (most particles settle on their own group)
    few = np.full(n, 3, np.int8)
    few[rng.choice(n, 12, replace=False)] = 7
    gas = rng.random(n) < 0.9
    for b, g in ((bins, np.ones(n, bool)), (few, np.ones(n, bool)), (few, gas)):
        want = _brute_ngb_max_bin(pos, h, b, period, g)[0]
        for select in (np.ones(n, bool), rng.random(n) < 0.1):      # all, and a few
            supers, group_lo, group_hi, groups = tree.super_groups(t, select, ts.SUPER_SIZE)
            out = np.full(n, 99, np.int8)
            ts.neighbour_max_bin(*targs[:7], groups, supers, group_lo, group_hi, 2, pos, h, b,
                                 select, period, g, out)
            np.testing.assert_array_equal(out[select], want[select])
            assert np.all(out[~select] == 99)
    assert 20 < (_brute_ngb_max_bin(pos, h, few, period)[0] == 7).sum() < n - 100
    active = rng.random(n) < 0.2
    wake = np.zeros(n, bool)
    sources = active & (rng.random(n) < 0.5)
    ts.flag_wakeups(*targs, pos, h, bins, active, period, np.ones(n, bool), wake, sources)
    want = np.zeros(n, bool)
    for i in np.nonzero(sources)[0]:
        want |= ngb[i] & ~active & (bins < bins[i] - 2)        # steps more than 4x longer
    assert want.sum() > 10
    np.testing.assert_array_equal(wake, want)


# -- the integrator ------------------------------------------------------------------------------

class _Timestep(Module):
    """Module imposing dt on the particles selected by `pick(ids, t)`; optional uniform
    external acceleration g (a rate)."""
    NAME = "test_timestep"

    def __init__(self, pick, dt, g=None):
        self.pick, self.dt, self.g = pick, dt, g

    def timestep(self, ctx, rows):
        out = np.full(len(rows), np.inf)
        out[self.pick(ctx.ids(rows), ctx.t)] = self.dt
        return out

    def rates(self, ctx, rows):
        if self.g is not None:
            ctx.acc_ext[rows] += self.g


def _uniform(m=8, bulk=(0.0, 0.0, 0.0), kind="bcc"):
    pos = lattice([0, 0, 0], [1, 1, 1], [m, m, m], kind)
    n = len(pos)
    vel = np.tile(np.asarray(bulk, float), (n, 1))
    p = Particles.gas(pos, vel, np.full(n, 1.0 / n), h=np.full(n, 2.3 / (2 ** (1 / 3) * m)))
    return p


def _integrator(p, modules=(), individual=True, limiter=True, courant=0.1, dt_max=0.0, t_end=1.0):
    period = np.ones(3)
    hy = Hydro(HydroParams(dim=3, n_ngb=48.0), period)
    it = Integrator(p, hy, period, courant=courant, dt_max=dt_max or t_end, dt_min=0.0,
                    t_begin=0.0, individual=individual, limiter=limiter, modules=modules)
    it.start(A=np.full(p.n, 0.6))
    return it


def _run(it, t_end):
    stats = []
    while it.t < t_end:
        it.step(t_end)
        stats.append(dict(it.last))
    return stats


def test_uniform_state_with_mixed_bins_stays_uniform_and_conserves_momentum():
    bulk = (142.3, -31.4, 7.0)
    p = _uniform(bulk=bulk)
    x0 = p.pos.copy()
    ids0 = p.ids.copy()
    half = _Timestep(lambda ids, t: ids % 3 == 0, 1.0 / 1024)
    it = _integrator(p, [half], dt_max=1.0 / 256, t_end=1.0 / 32)
    rho0 = p.rho.copy()
    stats = _run(it, 1.0 / 32)
    assert min(s["n_active"] for s in stats) < p.n     # really mixed bins
    assert set(np.unique(p.time_bin).tolist()) == {3, 5}     # dt_max = T/8, 1/1024 = T/32
    order = np.argsort(p.ids)
    shift = np.asarray(bulk) * it.t
    moved = (x0[np.argsort(ids0)] + shift) % 1.0
    d = p.pos[order] - moved
    d -= np.round(d)
    assert np.max(np.abs(d)) < 1e-11
    np.testing.assert_allclose(p.vel, np.tile(bulk, (p.n, 1)), rtol=0, atol=1e-9)
    np.testing.assert_allclose(p.rho, rho0.mean(), rtol=1e-10)
    mom = np.sum(p.mass[:, None] * p.vel, axis=0)
    np.testing.assert_allclose(mom, np.asarray(bulk) * p.mass.sum(), rtol=1e-13)


def test_constant_acceleration_is_integrated_exactly_through_wake_ups():
    """v = v0 + g t for every particle, whatever its bins and wake-ups (leapfrog is exact for
    a constant acceleration, and so must be the wake-up correction of the opening kick)."""
    g = np.array([0.3, -0.2, 0.1])
    p = _uniform()
    # particle 1, in a 4x shorter step than its neighbours, drops to a tiny step at t > 0.004,
    # at one of its own step boundaries: its neighbours are then inactive and get woken up
    src = [_Timestep(lambda ids, t: ids == 1, 1.0 / 512, g=g),
           _Timestep(lambda ids, t: (ids == 1) & (t > 0.004), 1.0 / 4096)]
    it = _integrator(p, src, dt_max=1.0 / 128, t_end=1.0 / 32)
    stats = _run(it, 1.0 / 32)
    assert sum(s["woken"] for s in stats) > 0
    # exact but for the pressure forces from the O(g dt^2) position offsets of the woken
    # particles; a wrong or missing kick correction errs by up to g dt_max / 2 = 1.4e-3
    err = np.max(np.abs(p.vel - g * it.t))
    assert err < 1e-2 * np.linalg.norm(g) * (1 / 128) / 2, err
    # the limiter holds: no neighbour of particle 1 is more than 2 bins above it (a step at
    # most 4x longer, Saitoh & Makino 2009)
    k = int(np.nonzero(p.ids == 1)[0][0])
    assert p.time_bin[k] == 7                            # 1/4096 = T / 2^7
    d = p.pos - p.pos[k]
    d -= np.round(d)
    r = np.sqrt((d ** 2).sum(1))
    ngb = r < np.maximum(p.h, p.h[k])
    assert ngb.sum() > 40
    assert p.time_bin[ngb].min() == 7 - 2


def _wave(m=64, amp=1e-3):
    pos = np.zeros((m, 3))
    pos[:, 0] = (np.arange(m) + 0.5) / m
    vel = np.zeros((m, 3))
    vel[:, 0] = amp * np.sin(2 * np.pi * pos[:, 0])
    return Particles.gas(pos, vel, np.full(m, 1.0 / m), h=np.full(m, 2.5 / m))


def _wave_run(individual, modules):
    p = _wave()
    period = np.array([1.0, 0.0, 0.0])
    hy = Hydro(HydroParams(dim=1, n_ngb=5.0), period)
    it = Integrator(p, hy, period, courant=0.1, dt_max=1 / 64, dt_min=0.0, t_begin=0.0,
                    individual=individual, limiter=True, modules=modules)
    it.start(A=np.full(p.n, 0.6))
    _run(it, 0.5)
    order = np.argsort(p.ids)
    return p.vel[order, 0], it


def test_mixed_bins_follow_the_global_step_solution_of_a_sound_wave():
    even = _Timestep(lambda ids, t: ids % 2 == 0, 1 / 2048)
    v_glob, itg = _wave_run(False, [even])             # everybody in the shortest bin
    v_mix, itm = _wave_run(True, [even])
    assert itm.updates < 0.8 * itg.updates                # fewer updates than global steps
    assert np.max(np.abs(v_mix - v_glob)) < 0.02 * 1e-3, np.max(np.abs(v_mix - v_glob))
    assert np.max(np.abs(v_glob)) > 0.3e-3                # the wave is still there


def test_dt_min_stops_the_run_naming_the_particle():
    p = _uniform(m=6)
    src = _Timestep(lambda ids, t: ids == 5, 1e-9)
    period = np.ones(3)
    hy = Hydro(HydroParams(dim=3, n_ngb=48.0), period)
    it = Integrator(p, hy, period, courant=0.1, dt_max=0.01, dt_min=1e-6, t_begin=0.0,
                    modules=[src])
    it.start(A=np.full(p.n, 0.6))
    with pytest.raises(StateError, match=r"dt_min.*ids \[5\]"):
        it.step(0.1)


def test_entropy_floor_from_min_u():
    p = _uniform(m=6)
    period = np.ones(3)
    hy = Hydro(HydroParams(dim=3, n_ngb=48.0), period)
    u_min = 2.0                                          # the gas starts at u = 0.9
    it = Integrator(p, hy, period, courant=0.1, dt_max=0.01, dt_min=0.0, t_begin=0.0,
                    u_min=u_min)
    it.start(A=np.full(p.n, 0.6))
    it.step(0.01)
    u = p.A * p.rho_bar ** (2 / 3) / (2 / 3)
    assert np.all(u >= u_min * (1 - 1e-12))
    np.testing.assert_allclose(u, u_min, rtol=1e-6)
    # the floor is for the gas: a collisionless particle (rho_bar 0) keeps A = 0 through a kick
    p.ptype[0], p.A_full[0], p.dAdt[0], p.rho_bar[0] = 1, 0.0, 0.0, 0.0
    it._close_kick(np.array([0, 1]))
    assert p.A[0] == 0.0 and p.A[1] >= 0.6


def test_state_check_finds_each_bad_field_and_kick_keeps_nan():
    from galsph.integrator import kick, state_ok
    n = 6
    p = Particles.gas(np.random.default_rng(0).uniform(size=(n, 3)), np.zeros((n, 3)),
                      np.ones(n), h=np.full(n, 0.3))
    p.A[:] = p.A_full[:] = p.rho_bar[:] = p.P_bar[:] = 1.0
    p.ptype[5] = 1                                      # collisionless: A = 0 is fine
    p.A[5] = p.A_full[5] = 0.0
    args = lambda: (p.ptype, p.acc, p.acc_grav, p.acc_pm, p.acc_ext, p.pos, p.vel, p.vel_full,
                    p.dAdt, p.mass, p.A, p.A_full, p.h, p.rho_bar, p.P_bar)
    idx = np.arange(n)
    assert p.acc_grav.shape == (0, 3) and state_ok(idx, *args())    # no gravity, PM, modules
    p.vel[3, 1] = np.nan
    assert not state_ok(idx, *args())
    p.vel[3, 1] = 0.0
    for name in OPTIONAL:                               # a run with gravity, PM and modules
        p.add_field(name, *OPTIONAL[name])
    assert state_ok(idx, *args())
    for name, i, value in (("acc", 2, np.nan), ("acc_pm", 0, np.inf), ("acc_ext", 4, np.nan),
                           ("vel_full", 1, np.inf), ("h", 0, np.nan),
                           ("A", 3, -1e-3), ("rho_bar", 4, 0.0)):
        arr = getattr(p, name)
        old = arr[i].copy()
        arr[i] = value
        assert not state_ok(idx, *args()), name
        assert state_ok(np.delete(idx, i), *args()), name       # only the selected are checked
        arr[i] = old
    # a NaN rate survives the half kick (no max() swallowing it), so the check sees it
    p.dAdt[1] = np.nan
    kick(np.array([1]), p.time_bin, p.ti_begin, 0.0, 1.0, 1.0, False, np.zeros((6, 2)),
         np.zeros((6, 2)), 0.0, 1.0, p.vel, p.vel_full, p.acc, p.acc_grav, p.acc_pm, p.acc_ext,
         p.A, p.A_full, p.dAdt, np.zeros(0), True, 0.0)
    assert np.isnan(p.A[1]) and not state_ok(idx, *args())


def test_limiter_holds_between_neighbours_that_are_active_together():
    """All particles share one bin when particle 1 drops to a 32x shorter step: its neighbours,
    active at the same moment, must take bins within 2 of its new one at once (they are not
    inactive, so no wake-up would correct them)."""
    p = _uniform()
    src = _Timestep(lambda ids, t: (ids == 1) & (t > 0.004), 1.0 / 4096)
    it = _integrator(p, [src], dt_max=1.0 / 128, t_end=1.0 / 32)
    worst = 0
    while it.t < 1.0 / 32:
        it.step(1.0 / 32)
        k = int(np.nonzero(p.ids == 1)[0][0])
        d = p.pos - p.pos[k]
        d -= np.round(d)
        ngb = np.sqrt((d ** 2).sum(1)) < np.maximum(p.h, p.h[k])
        worst = max(worst, int(p.time_bin[k]) - int(p.time_bin[ngb].min()))
    assert p.time_bin[k] == 7 and worst == 2, worst
