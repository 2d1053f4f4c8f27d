"""Kick-drift-kick leapfrog with individual power-of-two timesteps (DESIGN §3, psph.md §4).

Particle i steps over [t_0, t_0 + dt_i], dt_i = T / 2^b_i on the integer timeline of the current
segment (timestep.py; segments end at the output times, where every particle is synchronised):

    v_full = v(t_0) + a(t_0) dt_i/2,   A_full = A(t_0) + (dA/dt)(t_0) dt_i/2       (opening kick)
    x <- x + v_full (t' - t)                          (every particle, at every sync time t')
    v(t) = v_full + a (t - t_0 - dt_i/2),  A(t) likewise                            (prediction)
    at t_0 + dt_i: density and force passes -> a, dA/dt;  v = v_full + a dt_i/2, A likewise

Only particles whose step ends at the next sync time are active there; the others are predicted
(v, A, H, rho, rho_bar, P, c; psph.md §1.3, §6.5) so that every pass sees the state of the current
time.  After the closing kick an active particle takes a new bin from the criteria (Courant
2 C H / v_sig, dt_max, source terms) and the limiter (at most 2 bins above any neighbour, growth
one bin at a time on the grid); inactive neighbours left more than 2 bins above it are woken up
(Saitoh & Makino 2009) with the kick correction of Durier & Dalla Vecchia (2012): their opening
kick is replaced by the kick up to now, their step restarts now in the shorter bin.

The tree is rebuilt (Morton re-sort) once the particles made active since the last build reach
`rebuild_fraction` of the gas; in between its node boxes are refitted to the drifted positions.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from . import timestep as ts
from . import tree as treemod
from .hydro import Hydro
from .particles import FIELDS, Particles


class StateError(RuntimeError):
    """Non-finite or non-physical particle state; the run stops with a diagnostic snapshot.
    `ids`: the particles concerned."""

    def __init__(self, message, ids=()):
        super().__init__(message)
        self.ids = [int(i) for i in ids]


@njit(cache=True, parallel=True)
def drift_predict(pos, vel, vel_full, acc, A, A_full, dAdt, h, div_v, gas, ti_begin, time_bin,
                  t_next, t_a, T, ticks, ddt, dim):
    """x += v_full ddt;  v = v_full + a tau, A = max(A_full + dA/dt tau, A_full/2) with
    tau = t_next - (t_0 + dt/2) the time since the middle of the particle's step;
    H *= exp(div v ddt / d) (gas)."""
    for i in prange(pos.shape[0]):
        t_mid = t_a + T * (ti_begin[i] / ticks) + 0.5 * T / float(np.int64(1) << time_bin[i])
        tau = t_next - t_mid
        for k in range(3):
            pos[i, k] += vel_full[i, k] * ddt
            vel[i, k] = vel_full[i, k] + acc[i, k] * tau
        if gas[i]:
            A[i] = max(A_full[i] + dAdt[i] * tau, 0.5 * A_full[i])
            h[i] *= math.exp(min(max(div_v[i] * ddt / dim, -0.7), 0.7))


@njit(cache=True)
def kick(idx, time_bin, T, vel, vel_full, acc, A, A_full, dAdt, A_min, close):
    """Half kicks of the particles idx, dt = T / 2^b:
    opening  v_full = v + a dt/2,   A_full = max(A + dA/dt dt/2, A/2);
    closing  v = v_full += a dt/2,  A = A_full = max(A_full + dA/dt dt/2, A_full/2, A_min)
    (A_min aligned with idx, or empty for no floor)."""
    floor = A_min.shape[0] > 0
    for t in range(idx.shape[0]):
        i = idx[t]
        half = 0.5 * (T / float(np.int64(1) << time_bin[i]))
        if close:
            for k in range(3):
                vel_full[i, k] += acc[i, k] * half
                vel[i, k] = vel_full[i, k]
            a = A_full[i] + dAdt[i] * half
            if a < 0.5 * A_full[i]:             # comparisons keep a NaN for check_state
                a = 0.5 * A_full[i]
            if floor and not a >= A_min[t]:     # a NaN floor gives NaN too
                a = A_min[t]
            A_full[i] = a
            A[i] = a
        else:
            for k in range(3):
                vel_full[i, k] = vel[i, k] + acc[i, k] * half
            a = A[i] + dAdt[i] * half
            if a < 0.5 * A[i]:
                a = 0.5 * A[i]
            A_full[i] = a


@njit(cache=True)
def state_ok(idx, ptype, acc, pos, vel, vel_full, dAdt, mass, A, A_full, h, rho_bar, P_bar):
    """True if every particle of idx has finite state and the gas has A > 0, rho_bar > 0."""
    for t in range(idx.shape[0]):
        i = idx[t]
        s = dAdt[i] + mass[i] + A[i] + A_full[i] + h[i] + rho_bar[i] + P_bar[i]
        for k in range(3):
            s += acc[i, k] + pos[i, k] + vel[i, k] + vel_full[i, k]
        if not np.isfinite(s):          # an inf, a NaN, or an overflow of the sum: look closer
            return False
        if ptype[i] == 0 and not (A[i] > 0.0 and rho_bar[i] > 0.0):
            return False
    return True


@njit(cache=True)
def kinetic_energy_momentum(mass, vel):
    """E_kin = sum m v^2 / 2,  p = sum m v."""
    e = 0.0
    mom = np.zeros(3)
    for i in range(mass.shape[0]):
        for k in range(3):
            mv = mass[i] * vel[i, k]
            mom[k] += mv
            e += 0.5 * mv * vel[i, k]
    return e, mom


class Integrator:
    def __init__(self, parts, hydro: Hydro, period, *, courant, dt_max, dt_min, t_begin,
                 individual=True, limiter=True, u_min=0.0, sources=(), rebuild_fraction=0.1,
                 gravity=None, eta_grav=0.025):
        self.parts = parts
        self.hydro = hydro
        self.period = np.asarray(period, dtype=np.float64)
        self.courant = courant
        self.dt_max = dt_max
        self.dt_min = dt_min
        self.individual = individual
        self.limiter = limiter
        self.u_min = u_min
        self.sources = list(sources)
        self.rebuild_fraction = rebuild_fraction
        self.gravity = gravity              # galsph.gravity.Gravity or None
        self.eta_grav = eta_grav
        self.t = t_begin
        self.timeline = None
        self.ti = 0                  # current integer time on the timeline
        self.step_count = 0
        self.tree = None
        self.updates = 0             # particle updates done (one = density + force of one particle)
        self.active_since_build = 0
        self.last = {}               # statistics of the last step, for timesteps.csv

    # -- set-up --------------------------------------------------------------------------------
    def start(self, u=None, A=None):
        """Sort, converge H, set A (given, or from u consistently with the scheme), first forces."""
        p = self.parts
        key, values = ("A", A) if A is not None else ("u", u)
        p.extra[key] = values
        self._sort_and_build()                 # reorders extra[key] with the store
        values = p.extra.pop(key)
        self.hydro.init_entropy(p, self.tree, **{key: values})
        treemod.refit_hmax(self.tree, p.h)
        if self.hydro.p.viscosity == "cullen-dehnen":
            p.alpha[:] = self.hydro.p.alpha_min
            self.hydro.alpha_eff[:] = p.alpha
        p.v_sig[:] = 2.0 * p.c
        gas = self.gas
        self.hydro.force(p, self.tree, gas)
        everyone = np.ones(p.n, np.bool_)
        p.acc[~gas] = 0.0                     # collisionless: no hydro part
        self._gravity(everyone)
        for src in self.sources:              # accelerations and rates at t_begin (no change: dt = 0)
            src.apply(p, everyone, np.zeros(p.n), self)
        if self.u_min > 0:
            p.A[gas] = np.maximum(p.A[gas], self.hydro.entropy_floor(p, gas, self.u_min))
        p.vel_full[:] = p.vel
        p.A_full[:] = p.A
        p.time_bin[:] = 0
        p.ti_begin[:] = 0
        self.check_state()

    @property
    def gas(self):
        return self.parts.ptype == 0

    # -- timestep choice -------------------------------------------------------------------------
    def _wanted_dt(self, sel):
        """The criteria: 2 C H / v_sig (gas), sqrt(2 eta eps/|a|) (gravity), the source terms'
        constraints (per particle of sel; inf where none applies, then dt_max decides)."""
        p = self.parts
        idx = np.flatnonzero(sel) if sel.dtype == np.bool_ else sel
        dt = np.full(len(idx), np.inf)
        g = p.ptype[idx] == 0
        dt[g] = self.hydro.courant_dt(p, self.courant, idx[g])
        if self.gravity is not None:
            dt = np.minimum(dt, self.gravity.timestep(p, self.eta_grav, p.acc)[idx])
        for src in self.sources:
            c = src.timestep(p, self)
            if c is not None:
                dt = np.minimum(dt, np.asarray(c)[sel])
        if self.dt_min > 0 and np.any(dt < self.dt_min):
            bad = dt < self.dt_min
            ids = p.ids[sel][bad][:5].tolist()
            raise StateError(f"timestep {float(dt[bad].min()):.3e} below [time] dt_min = "
                             f"{self.dt_min:g} for {int(bad.sum())} particle(s) (ids {ids}) "
                             f"at t = {self.t:.6g}", p.ids[sel][bad])
        return dt

    def _bins(self, dt, sel):
        tl = self.timeline
        b = tl.bins_for(dt, tl.max_step_bin(self.dt_max))
        if np.any(b > ts.MAX_BIN):
            bad = b > ts.MAX_BIN
            ids = self.parts.ids[sel][bad][:5].tolist()
            raise StateError(f"timestep {float(dt[bad].min()):.3e} is below the timeline "
                             f"resolution T/2^{ts.MAX_BIN} for particle(s) {ids} at t = {self.t:.6g}",
                             self.parts.ids[sel][bad])
        return b

    def _begin_segment(self, t_end):
        """New timeline from the (synchronised) current time to t_end; bins and opening kicks."""
        p = self.parts
        everyone = np.ones(p.n, np.bool_)
        old = self.timeline
        dt = self._wanted_dt(everyone)
        if old is not None:                     # grow by at most 2x across segments too
            dt = np.minimum(dt, 2.0 * old.dt(p.time_bin))
        self.timeline = ts.Timeline(self.t, t_end)
        self.ti = 0
        b = self._bins(dt, everyone)
        if not self.individual:
            b[:] = b.max()
        p.time_bin[:] = b
        if self.individual and self.limiter:
            self._limit_all(self.gas)
        p.ti_begin[:] = 0
        self._open_kick(np.arange(p.n))

    def _limit_all(self, sel):
        """Raise bins until no particle is more than LIMITER_DELTA bins above a neighbour: one
        gather over all, then only the neighbours of the particles just raised."""
        p = self.parts
        mb = np.zeros(p.n, np.int64)
        todo = sel
        for _ in range(64):
            ts.neighbour_max_bin(*treemod.walk_args(self.tree, todo), p.pos, p.h, p.time_bin,
                                 todo, self.period, self.gas, mb)
            raised = todo & (p.time_bin < mb - ts.LIMITER_DELTA)
            if not np.any(raised):
                return
            p.time_bin[raised] = mb[raised] - ts.LIMITER_DELTA
            todo = np.zeros(p.n, np.bool_)        # neighbours now too far below a raised one
            ts.flag_wakeups(*treemod.walk_args(self.tree, raised), p.pos, p.h, p.time_bin,
                            raised, self.period, self.gas, todo, raised)
            todo &= sel

    def _new_bins(self, active):
        """New bins of the active particles (index array): their criteria, the limiter against
        the neighbour bins of the force pass, growth rules; then the limiter among neighbours
        that are active together (whose new bins the force pass could not know)."""
        p = self.parts
        old = p.time_bin[active].astype(np.int64)
        b = self._bins(self._wanted_dt(active), active)
        if self.limiter:
            b = np.maximum(b, self.hydro.max_ngb_bin[active].astype(np.int64) - ts.LIMITER_DELTA)
        b = ts.restrict_growth(b, old, self.ti)
        if not self.individual:
            b[:] = b.max()
        p.time_bin[active] = b
        p.ti_begin[active] = self.ti
        if self.limiter and self.individual:
            self._limit_active_neighbours(active, active[b > old])

    def _limit_active_neighbours(self, active, shortened):
        """Raise the new bin of every active gas particle to >= max_j b_j - LIMITER_DELTA over its
        active neighbours j; only a particle whose step just shortened can be more than that above
        an active neighbour (the others' bins were bounded by its old bin), so those are the
        sources, and each raised particle becomes one in turn.  A shorter step may start at any
        step boundary, so no alignment is needed."""
        p = self.parts
        is_active = np.zeros(p.n, np.bool_)
        is_active[active] = True
        sources = np.zeros(p.n, np.bool_)
        sources[shortened] = True
        sources &= self.gas
        while np.any(sources):
            low = np.zeros(p.n, np.bool_)          # active neighbours too far below a source
            ts.flag_wakeups(*treemod.walk_args(self.tree, sources), p.pos, p.h, p.time_bin,
                            ~is_active, self.period, self.gas, low, sources)
            low &= self.gas & is_active
            if not np.any(low):
                return
            mb = np.zeros(p.n, np.int64)
            ts.neighbour_max_bin(*treemod.walk_args(self.tree, low), p.pos, p.h, p.time_bin,
                                 low, self.period, self.gas, mb)
            p.time_bin[low] = np.maximum(p.time_bin[low], mb[low] - ts.LIMITER_DELTA)
            sources = low

    def _wake(self, active):
        """Cut the steps of inactive particles > LIMITER_DELTA bins above an active neighbour."""
        p = self.parts
        tl = self.timeline
        wake = np.zeros(p.n, np.bool_)
        # only active particles with an inactive neighbour too far above them need the walk
        # (the force pass found each one's smallest inactive-neighbour bin)
        sources = active & (p.time_bin - ts.LIMITER_DELTA > self.hydro.min_inactive_bin)
        if not np.any(sources):
            return wake
        ts.flag_wakeups(*treemod.walk_args(self.tree, sources), p.pos, p.h, p.time_bin,
                        active, self.period, self.gas, wake, sources)
        wake &= self.gas & ~active
        if not np.any(wake):
            return wake
        mb = np.zeros(p.n, np.int64)
        ts.neighbour_max_bin(*treemod.walk_args(self.tree, wake), p.pos, p.h, p.time_bin, wake,
                             self.period, self.gas, mb)
        old_bin = p.time_bin[wake].astype(np.int64)
        b = ts.align_to(np.maximum(mb[wake] - ts.LIMITER_DELTA, old_bin + 1), self.ti)
        # replace the opening kick a dt_old/2 by the kick from t_0 to now
        corr = (self.t - tl.time(p.ti_begin[wake])) - 0.5 * tl.dt(old_bin)
        p.vel_full[wake] += p.acc[wake] * corr[:, None]
        p.A_full[wake] = np.maximum(p.A_full[wake] + p.dAdt[wake] * corr, 0.5 * p.A_full[wake])
        p.vel[wake] = p.vel_full[wake]
        p.A[wake] = p.A_full[wake]
        p.time_bin[wake] = b
        p.ti_begin[wake] = self.ti
        return wake

    # -- kicks and drift -------------------------------------------------------------------------
    def _open_kick(self, sel):
        """Opening half kick of the particles sel (index array)."""
        p = self.parts
        kick(sel, p.time_bin, self.timeline.T, p.vel, p.vel_full, p.acc, p.A, p.A_full, p.dAdt,
             np.zeros(0), False)

    def _close_kick(self, sel):
        """Closing half kick of the particles sel (index array), the entropy floor on the gas."""
        p = self.parts
        A_min = np.zeros(0)
        if self.u_min > 0:
            A_min = np.zeros(len(sel))
            g = p.ptype[sel] == 0
            A_min[g] = self.hydro.entropy_floor(p, sel[g], self.u_min)
        kick(sel, p.time_bin, self.timeline.T, p.vel, p.vel_full, p.acc, p.A, p.A_full, p.dAdt,
             A_min, True)

    def _drift(self, t_next, inactive):
        """Move every particle to t_next; predict v, A (all) and H, rho, ... (inactive gas)."""
        p = self.parts
        tl = self.timeline
        ddt = t_next - self.t
        drift_predict(p.pos, p.vel, p.vel_full, p.acc, p.A, p.A_full, p.dAdt, p.h, p.div_v,
                      self.gas, p.ti_begin, p.time_bin, t_next, tl.t_begin, tl.T, float(ts.TICKS),
                      ddt, float(self.hydro.p.dim))
        self.hydro.predict(p, inactive, ddt)

    # -- one step ------------------------------------------------------------------------------
    def step(self, t_stop):
        """Advance to the next sync time (at most t_stop, an output time); returns its dt."""
        p = self.parts
        if self.timeline is None or self.timeline.t_end != t_stop:
            if self.timeline is not None and self.ti != ts.TICKS:
                raise RuntimeError(f"step({t_stop}) before the segment ending at "
                                   f"{self.timeline.t_end} is complete")
            self._begin_segment(t_stop)
        tl = self.timeline
        ti_end = p.ti_begin + ts.dti(p.time_bin)
        ti_next = int(ti_end.min())
        t_next = tl.time(ti_next)
        dt = t_next - self.t
        active = ti_end == ti_next
        n_active = int(active.sum())
        self._drift(t_next, self.gas & ~active)
        self.t = t_next
        self.ti = ti_next
        self._update_tree(n_active, p.n)
        active = p.ti_begin + ts.dti(p.time_bin) == ti_next       # in the new order
        gas = self.gas
        active_gas = active & gas
        bins_active = np.bincount(p.time_bin[active], minlength=1)
        step_dt = tl.dt(p.time_bin)
        self.hydro.density(p, self.tree, active_gas, dt=step_dt)
        treemod.refit_hmax(self.tree, p.h)
        self.hydro.force(p, self.tree, active_gas)
        ia = np.flatnonzero(active)             # index arrays: cheap when few are active
        p.acc[ia[p.ptype[ia] != 0]] = 0.0       # collisionless: no hydro part
        self._gravity(active)
        for src in self.sources:
            src.apply(p, active, step_dt, self)
        self._close_kick(ia)
        n_woken = 0
        kicked = ia
        if ti_next < ts.TICKS:
            self._new_bins(ia)
            if self.individual and self.limiter:
                woken = self._wake(active_gas)
                n_woken = int(woken.sum())
                kicked = np.flatnonzero(active | woken)
            self._open_kick(kicked)
        self.step_count += 1
        self.updates += n_active
        self.last = {"n_active": n_active, "bins": bins_active, "woken": n_woken}
        self.check_state(kicked)
        return dt

    def _gravity(self, active):
        """Add self-gravity to the accelerations of the active particles (hydro already set,
        zero for collisionless ones)."""
        if self.gravity is None:
            return
        p = self.parts
        self.gravity.accelerations(p, self.tree, active, p.acc_grav, p.pot)
        ia = np.flatnonzero(active)
        p.acc[ia] += p.acc_grav[ia]

    def _update_tree(self, n_active, n):
        self.active_since_build += n_active
        if self.tree is None or self.active_since_build >= self.rebuild_fraction * n:
            self._sort_and_build()
            self.active_since_build = 0
        else:
            treemod.refit(self.tree, self.parts.pos, self.parts.h)

    def _sort_and_build(self):
        """Wrap periodic positions, Morton sort (the store and the scheme state), build the tree."""
        p = self.parts
        for k in range(3):
            L = self.period[k]
            if L > 0:
                x = p.pos[:, k]
                np.mod(x, L, out=x)
                x[x >= L] -= L
        order = treemod.sort_order(p.pos, self.period)
        p.reorder(order)
        self.hydro.reorder(order)
        self.tree = treemod.build(p.pos, p.h, self.period)

    # -- checkpoints ---------------------------------------------------------------------------
    def state(self) -> tuple[dict, dict]:
        """Everything the next step depends on: arrays {"group/name": ndarray} and scalars
        (the tree too: between rebuilds it is a refitted one, which a rebuild would not
        reproduce bit for bit)."""
        p = self.parts
        arrays = {f"particles/{k}": v for k, v in p.arrays().items()}
        arrays |= {f"extra/{k}": v for k, v in p.extra.items()}
        arrays |= {f"hydro/{k}": v for k, v in self.hydro.state().items()}
        if self.tree is not None:
            arrays |= {f"tree/{k}": v for k, v in self.tree._asdict().items()}
        for n, src in enumerate(self.sources):
            if hasattr(src, "state"):
                arrays |= {f"source{n}/{k}": v for k, v in src.state().items()}
        tl = self.timeline
        scalars = {"t": self.t, "ti": int(self.ti), "step_count": self.step_count,
                   "updates": self.updates, "active_since_build": self.active_since_build,
                   "segment": None if tl is None else [tl.t_begin, tl.t_end]}
        return arrays, scalars

    def restore(self, arrays: dict, scalars: dict) -> None:
        """Continue from `state()` output (the particle store is replaced)."""
        def group(name):
            pre = name + "/"
            return {k[len(pre):]: np.ascontiguousarray(v) for k, v in arrays.items()
                    if k.startswith(pre)}
        fields = group("particles")
        self.parts = Particles(**{k: fields[k] for k in FIELDS}, extra=group("extra"))
        self.hydro.restore(group("hydro"))
        tree = group("tree")
        self.tree = treemod.Tree(**tree) if tree else None
        for n, src in enumerate(self.sources):
            if hasattr(src, "restore"):
                src.restore(group(f"source{n}"))
        self.t = scalars["t"]
        self.ti = int(scalars["ti"])
        self.step_count = scalars["step_count"]
        self.updates = scalars["updates"]
        self.active_since_build = scalars["active_since_build"]
        seg = scalars["segment"]
        self.timeline = None if seg is None else ts.Timeline(*seg)

    # -- diagnostics ---------------------------------------------------------------------------
    def check_state(self, sel=None):
        """Stop on non-finite or non-positive state of the `sel` particles (index array;
        default: all); the others were only predicted from checked values."""
        p = self.parts
        sel = np.arange(p.n) if sel is None else sel
        if state_ok(sel, p.ptype, p.acc, p.pos, p.vel, p.vel_full, p.dAdt, p.mass, p.A, p.A_full,
                    p.h, p.rho_bar, p.P_bar):
            return
        ids = p.ids[sel]
        for name in ("acc", "dAdt", "pos", "vel", "vel_full", "mass", "A", "A_full", "h",
                     "rho_bar", "P_bar"):          # causes (rates) before their effects
            arr = getattr(p, name)[sel]
            if not np.all(np.isfinite(arr)):
                bad = ~np.isfinite(arr) if arr.ndim == 1 else ~np.all(np.isfinite(arr), axis=1)
                raise StateError(f"non-finite {name} for {int(bad.sum())} particle(s) "
                                 f"(ids {ids[bad][:5].tolist()}) at t = {self.t:.6g}", ids[bad])
        gas = p.ptype[sel] == 0
        for name in ("A", "rho_bar"):
            arr = getattr(p, name)[sel][gas]
            if np.any(arr <= 0):
                bad = arr <= 0
                raise StateError(f"non-positive {name} = {float(arr.min()):.3e} for "
                                 f"{int(bad.sum())} particle(s) (ids "
                                 f"{ids[gas][bad][:5].tolist()}) at t = {self.t:.6g}",
                                 ids[gas][bad])

    def energies(self):
        """Kinetic, thermal and gravitational potential energy and momentum at the current time
        (predicted where inactive; the potential from a full tree walk)."""
        p = self.parts
        ekin, mom = kinetic_energy_momentum(p.mass, p.vel)
        eth = self.hydro.thermal_energy(p)
        epot = 0.0 if self.gravity is None else self.gravity.potential_energy(p, self.tree)
        epot += sum(src.potential_energy(p) for src in self.sources
                    if hasattr(src, "potential_energy"))
        return ekin, eth, epot, mom
