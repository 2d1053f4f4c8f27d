"""Kick-drift-kick leapfrog with individual power-of-two timesteps (DESIGN §3, psph.md §4), in
physical time or comoving (galaxy_physics.md §A).

Particle i steps over [t_0, t_0 + dt_i], dt_i = T / 2^b_i on the integer timeline of the current
segment (timestep.py; segments end at the output times, where every particle is synchronised).
The hydro, gravity (tree), long-range PM and external accelerations are separate arrays, each
kicked with its own factor, and so is the entropy:

    v_full = v(t_0) + Σ_k acc_k K_k(t_0, t_mid),  A_full = A(t_0) + dA/dt K_A(t_0, t_mid)  (opening)
    x <- x + v_full D(t, t')                         (every particle, at every sync time t')
    v(t) = v_full + Σ_k acc_k K_k(t_mid, t),  A(t) likewise                           (prediction)
    at t_0 + dt_i: density and force passes -> acc_k, dA/dt;  v = v_full + Σ_k acc_k K_k(t_mid, t_1)

In physical time every factor is the time interval (D = K_k = K_A = Δt).  Comoving (the
timeline runs in x = ln a; GADGET-2 variables, galaxy_physics.md §A.1): positions x comoving,
the velocity variable p = a^2 dx/dt, densities rho_c = a^3 rho, A physical (P = A rho^gamma),
so the scheme's sums in comoving variables give P_c = A rho_c^gamma = a^(3 gamma) P,
c_c = a^(3(gamma-1)/2) c and v_sig,c likewise.  The factors are ∫ dt / a^p over the interval:

    D        p = 2            dx/dt = p / a^2
    hydro    p = 3(gamma-1)   dp/dt = a F (p = a v_pec, dv_pec/dt = -H v_pec + F) with
                              F = -grad_r P / rho = -a^(2 - 3 gamma) grad_x P_c / rho_c, so
                              dp/dt = A_hyd,c / a^(3(gamma-1)), A_hyd,c the flat-space SPH
                              acceleration of the comoving sums (both schemes: every term is a
                              P_c / rho_c^2 grad_x W_c; the viscosity too, hydro/__init__.py)
    gravity  p = 1            F = -grad_r phi = g_c / a^2 with g_c = -grad_x phi_c from comoving
                              x and m (the PM part too, its k = 0 mode removed): dp/dt = g_c / a
    external p = -1           dp/dt = a g for a physical peculiar acceleration g of a module
    entropy  p = (3 gamma - 1)/2   dA/dt = a^((1 - 3 gamma)/2) (dA/dt)_c, (dA/dt)_c the rate of
                              the comoving sums (derived in hydro/__init__.py; a^-2 for
                              gamma = 5/3, *not* the a^-4 of SWIFT's pressure-entropy scheme)

The density pass takes velocity gradients of u = dx/dt = p / a^2 (comoving) with
du/dt = (dp/dt) / a^2 - 2 H u, so that H_c and rho_c are predicted with div u over physical
time, and the viscosity switches see the physical velocity gradient grad_r v = grad_x u + H 1
(hydro/__init__.py).  Every timestep criterion is a physical dt, converted to the timeline with
Δ ln a = H Δt; dt_max and dt_min are on the timeline (Δ ln a when comoving).

Only particles whose step ends at the next sync time are active there; the others are predicted
(v, A, H, rho, rho_bar, P, c; psph.md §1.3, §6.5) so that every pass sees the state of the current
time.  After the closing kick an active particle takes a new bin from the criteria (Courant
2 C H / v_sig, gravity, dt_max, source terms) and the limiter (at most 2 bins above any
neighbour, growth one bin at a time on the grid); inactive neighbours left more than 2 bins above
it are woken up (Saitoh & Makino 2009) with the kick correction of Durier & Dalla Vecchia (2012):
their opening kick is replaced by the kick up to now, their step restarts now in the shorter bin.

The tree is rebuilt (Morton re-sort) once the particles made active since the last build reach
`rebuild_fraction` of the gas; in between its node boxes are refitted to the drifted positions.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from . import timestep as ts
from . import tree as treemod
from .pm import default_split
from .timestep import DRIFT, ENTROPY, EXTERNAL, GRAVITY, HYDRO, table_value
from .coupling import StepContext
from .hydro import Frame, Hydro
from .particles import DEFAULTED, FIELDS, OPTIONAL, Particles
from .threads import n_workers


class StateError(RuntimeError):
    """Non-finite or non-physical particle state; the run stops with a diagnostic snapshot.
    `ids`: the particles concerned."""

    def __init__(self, message, ids=()):
        super().__init__(message)
        self.ids = [int(i) for i in ids]


@njit(cache=True, inline="always")
def _span(K, dK, x0, dx, row, lo, hi):
    """∫ dt / a^p of table row `row` between the timeline values lo and hi."""
    return table_value(K, dK, x0, dx, row, hi) - table_value(K, dK, x0, dx, row, lo)


@njit(cache=True, inline="always")
def _kicked(v, i, k, acc, fh, acc_grav, fg, acc_pm, f_pm, acc_ext, fe, g, pm, ext):
    """v + acc fh + acc_grav fg + acc_pm f_pm + acc_ext fe, component k of particle i (the
    terms whose flag g, pm, ext is off left out): the drift's and kicks' velocity updates, the
    gradient field's rate and the state check's sum."""
    v += acc[i, k] * fh
    if g:
        v += acc_grav[i, k] * fg
    if pm:
        v += acc_pm[i, k] * f_pm
    if ext:
        v += acc_ext[i, k] * fe
    return v


@njit(cache=True, parallel=True)
def drift_predict(pos, vel, vel_full, acc, acc_grav, acc_pm, acc_ext, A, A_full, dAdt, h, div_v,
                  gas, ti_begin, time_bin, t_next, t_a, T, ticks, drift, ddt, dim, comoving,
                  K, dK, x0, dx, f_pm):
    """x += v_full D (D = ∫dt/a² from now to t_next, or t_next - t);  the prediction at t_next
    from the middle of each particle's step, v = v_full + Σ_k acc_k K_k(t_mid, t_next) (hydro,
    tree gravity, external) + acc_pm f_pm (f_pm = K_g from the middle of the PM step to t_next),
    A = max(A_full + dA/dt K_A(t_mid, t_next), A_full/2) (each K is t_next - t_mid in physical
    time);  H *= exp(div v ddt / d) (gas; ddt the physical time).  An empty acc_grav, acc_pm or
    acc_ext is zero."""
    g, pm, ext = acc_grav.shape[0] > 0, acc_pm.shape[0] > 0, acc_ext.shape[0] > 0
    kh = kg = ke = kA = 0.0
    if comoving:
        kh = table_value(K, dK, x0, dx, HYDRO, t_next)
        kg = table_value(K, dK, x0, dx, GRAVITY, t_next)
        ke = table_value(K, dK, x0, dx, EXTERNAL, t_next)
        kA = table_value(K, dK, x0, dx, ENTROPY, t_next)
    for i in prange(pos.shape[0]):
        t_mid = t_a + T * (ti_begin[i] / ticks) + 0.5 * T / float(np.int64(1) << time_bin[i])
        if comoving:
            fh = kh - table_value(K, dK, x0, dx, HYDRO, t_mid)
            fg = kg - table_value(K, dK, x0, dx, GRAVITY, t_mid)
            fe = ke - table_value(K, dK, x0, dx, EXTERNAL, t_mid)
            fA = kA - table_value(K, dK, x0, dx, ENTROPY, t_mid)
        else:
            fh = fg = fe = fA = t_next - t_mid
        for k in range(3):
            pos[i, k] += vel_full[i, k] * drift
            vel[i, k] = _kicked(vel_full[i, k], i, k, acc, fh, acc_grav, fg, acc_pm, f_pm,
                                acc_ext, fe, g, pm, ext)
        if gas[i]:
            A[i] = max(A_full[i] + dAdt[i] * fA, 0.5 * A_full[i])
            h[i] *= math.exp(min(max(div_v[i] * ddt / dim, -0.7), 0.7))


@njit(cache=True, parallel=True)
def kick(idx, time_bin, ti_begin, t_a, T, ticks, comoving, K, dK, x0, dx, vel, vel_full, acc,
         acc_grav, acc_pm, acc_ext, A, A_full, dAdt, A_min, close, f_pm):
    """Half kicks of the particles idx (step dt = T / 2^b from t_0 = t_a + T ti_begin / ticks),
    each acceleration with its own factor K_k over the half step (dt/2 in physical time); the
    long-range PM acceleration is kicked on the PM step, so v_full holds it to the middle of
    the PM step, f_pm = K_g from now to there (opening) or from there to now (closing):
    opening  v_full = v + Σ_k acc_k K_k(t_0, t_mid) + acc_pm f_pm,  A_full = max(A + dA/dt K_A,
             A/2);
    closing  v_full += Σ_k acc_k K_k(t_mid, t_1),  v = v_full + acc_pm f_pm,  A = A_full =
             max(A_full + dA/dt K_A, A_full/2, A_min)  (A_min aligned with idx, or empty).
    An empty acc_grav, acc_pm or acc_ext is zero.  The rows of idx are distinct (kicked in
    parallel)."""
    floor = A_min.shape[0] > 0
    g, pm, ext = acc_grav.shape[0] > 0, acc_pm.shape[0] > 0, acc_ext.shape[0] > 0
    for t in prange(idx.shape[0]):
        i = idx[t]
        half = 0.5 * (T / float(np.int64(1) << time_bin[i]))
        if comoving:
            lo = t_a + T * (ti_begin[i] / ticks)
            if close:
                lo += half
            hi = lo + half
            fh = _span(K, dK, x0, dx, HYDRO, lo, hi)
            fg = _span(K, dK, x0, dx, GRAVITY, lo, hi)
            fe = _span(K, dK, x0, dx, EXTERNAL, lo, hi)
            fA = _span(K, dK, x0, dx, ENTROPY, lo, hi)
        else:
            fh = fg = fe = fA = half
        if close:
            for k in range(3):
                v = _kicked(vel_full[i, k], i, k, acc, fh, acc_grav, fg, acc_pm, f_pm, acc_ext,
                            fe, g, False, ext)
                vel_full[i, k] = v
                vel[i, k] = v + acc_pm[i, k] * f_pm if pm else v
            a = A_full[i] + dAdt[i] * fA
            if a < 0.5 * A_full[i]:             # comparisons keep a NaN for check_state
                a = 0.5 * A_full[i]
            if floor and not a >= A_min[t]:     # a NaN floor gives NaN too
                a = A_min[t]
            A_full[i] = a
            A[i] = a
        else:
            for k in range(3):
                vel_full[i, k] = _kicked(vel[i, k], i, k, acc, fh, acc_grav, fg, acc_pm, f_pm,
                                         acc_ext, fe, g, pm, ext)
            a = A[i] + dAdt[i] * fA
            if a < 0.5 * A[i]:
                a = 0.5 * A[i]
            A_full[i] = a


@njit(cache=True, parallel=True)
def gradient_fields(vel, acc, acc_grav, acc_pm, acc_ext, f_v, f_h, f_g, f_e, f_u, u, dudt):
    """The velocity field whose gradients the density pass takes and its rate:
    u = f_v v,  du/dt = f_h acc + f_g (acc_grav + acc_pm) + f_e acc_ext + f_u u
    (physical time: u = v, du/dt = the total acceleration; comoving: see the module docstring);
    an empty acc_grav, acc_pm or acc_ext is zero."""
    g, pm, ext = acc_grav.shape[0] > 0, acc_pm.shape[0] > 0, acc_ext.shape[0] > 0
    for i in prange(vel.shape[0]):
        for k in range(3):
            u[i, k] = f_v * vel[i, k]
            dudt[i, k] = _kicked(f_u * u[i, k], i, k, acc, f_h, acc_grav, f_g, acc_pm, f_g,
                                 acc_ext, f_e, g, pm, ext)


@njit(cache=True, parallel=True)
def state_ok(idx, ptype, acc, acc_grav, acc_pm, acc_ext, pos, vel, vel_full, dAdt, mass, A,
             A_full, h, rho_bar, P_bar):
    """True if every particle of idx has finite state and the gas has A > 0, rho_bar > 0
    (an empty acc_grav, acc_pm or acc_ext: none)."""
    g, pm, ext = acc_grav.shape[0] > 0, acc_pm.shape[0] > 0, acc_ext.shape[0] > 0
    bad = 0
    for t in prange(idx.shape[0]):
        i = idx[t]
        s = dAdt[i] + mass[i] + A[i] + A_full[i] + h[i] + rho_bar[i] + P_bar[i]
        for k in range(3):
            s = _kicked(s + pos[i, k] + vel[i, k] + vel_full[i, k], i, k, acc, 1.0, acc_grav,
                        1.0, acc_pm, 1.0, acc_ext, 1.0, g, pm, ext)
        # an inf, a NaN, or an overflow of the sum (the caller looks closer), or A, rho_bar <= 0
        bad += (not np.isfinite(s)) or (ptype[i] == 0 and not (A[i] > 0.0 and rho_bar[i] > 0.0))
    return bad == 0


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
                 individual=True, limiter=True, u_min=0.0, modules=(), rebuild_fraction=0.1,
                 gravity=None, eta_grav=0.025, cosmology=None, seed=0):
        """dt_max, dt_min and t_begin are on the timeline (t, or ln a when comoving); modules:
        physics modules (galsph.coupling protocol); seed: of their keyed random numbers."""
        self.parts = parts
        self.hydro = hydro
        self.period = np.asarray(period, dtype=np.float64)
        self.courant = courant
        self.dt_max = dt_max
        self.dt_min = dt_min
        self.individual = individual
        self.limiter = limiter
        self.u_min = u_min
        self.modules = list(modules)
        self.seed = int(seed)
        for m in self.modules:                  # the modules' fields join the store
            for name, f in m.FIELDS.items():    # (on a restart the checkpoint's store has them)
                if parts is not None:
                    parts.add_field(name, f.shape, f.dtype)
        self.rebuild_fraction = rebuild_fraction
        self.gravity = gravity              # galsph.gravity.Gravity or None
        self.eta_grav = eta_grav
        self.cosmology = cosmology          # physics.cosmology.Comoving, or None: physical time
        self.comoving = cosmology is not None
        self.gamma = hydro.p.gamma
        if self.comoving:
            self._tables = (cosmology.K, cosmology.dK, cosmology.x0, cosmology.dx)
        else:
            self._tables = (np.zeros((6, 2)), np.zeros((6, 2)), 0.0, 1.0)
        self.t = t_begin                    # the timeline variable: t, or ln a when comoving
        self.timeline = None
        self.ti = 0                  # current integer time on the timeline
        self.step_count = 0
        self.tree = None
        self.updates = 0             # particle updates done (one = density + force of one particle)
        # energy each module added over completed steps (e_sources): its rates, jumps and kicks
        self.e_closed = np.zeros(len(self.modules))
        self.active_since_build = 0
        self.last = {}               # statistics of the last step, for timesteps.csv
        # the long-range (PM) force of periodic TreePM on its own step [ti_pm, ti_pm + 2^-pm_bin]
        self.pm = gravity is not None and gravity.box_size > 0
        self.pm_open = False         # a PM step under way (its opening half kick given)
        self.pm_bin = 0
        self.ti_pm = 0
        if parts is not None:
            self._optional_fields()

    def _optional_fields(self):
        """Register the accelerations and potential this run has (particles.OPTIONAL): the
        tree's and its potential with gravity, the mesh's with PM, the external with modules."""
        p = self.parts
        names = (["acc_grav", "pot"] if self.gravity is not None else []) + (
            ["acc_pm"] if self.pm else []) + (["acc_ext"] if self.modules else [])
        for name in names:
            p.add_field(name, *OPTIONAL[name])

    # -- the background --------------------------------------------------------------------------
    @property
    def a(self) -> float:
        """The scale factor now (1 in physical time)."""
        return math.exp(self.t) if self.comoving else 1.0

    def frame(self):
        """(a, H, dH/dt) now, for the hydro passes; None in physical time."""
        if not self.comoving:
            return None
        c = self.cosmology
        return Frame(self.a, float(c.H(self.t)), float(c.H_dot(self.t)))

    def physical_time(self, x0, x1):
        """Physical time between the timeline values x0 and x1 (scalars or arrays)."""
        if not self.comoving:
            return np.asarray(x1, dtype=np.float64) - x0
        return self.cosmology.time(x1) - self.cosmology.time(x0)

    def _u_factor(self):
        """u_c / u: the comoving specific energy A rho_bar_c^(gamma-1)/(gamma-1) of a physical u,
        a^(3(gamma-1)) (rho_c = a^3 rho)."""
        return self.a ** (3.0 * (self.gamma - 1.0))

    # -- set-up --------------------------------------------------------------------------------
    def start(self, u=None, A=None):
        """Sort, converge H, set A (given, or from the physical u consistently with the scheme),
        first forces."""
        p = self.parts
        key, values = ("A", A) if A is not None else ("u", u)
        p.extra[key] = values
        self._sort_and_build()                 # reorders extra[key] with the store
        values = p.extra.pop(key)
        if key == "u":
            values = values * self._u_factor()
        u_grad, dudt = self._gradient_fields()        # (accelerations still zero)
        self.hydro.init_entropy(p, self.tree, **{key: values}, vel=u_grad, acc=dudt,
                                frame=self.frame())
        treemod.refit_hmax(self.tree, p.h)
        if self.hydro.p.viscosity == "cullen-dehnen":
            p.alpha[:] = self.hydro.p.alpha_min
        p.v_sig[:] = 2.0 * p.c
        gas = self.gas
        everyone = np.ones(p.n, np.bool_)
        p.A_full[:] = p.A                       # where the first rates start (ctx.u_begin)
        if self.pm:
            self._long_range()
        self._forces(everyone, gas, np.zeros(p.n), density=False)   # density: init_entropy
        if self.u_min > 0:
            p.A[gas] = np.maximum(p.A[gas], self.hydro.entropy_floor(p, gas, self._u_min_c()))
        p.vel_full[:] = p.vel
        p.A_full[:] = p.A
        p.time_bin[:] = 0
        p.ti_begin[:] = 0
        self.check_state()

    @property
    def gas(self):
        """Who gets the hydro passes (particles.py)."""
        return self.parts.gas_mask()

    @property
    def seen(self):
        """Who is a neighbour in the hydro passes and the limiter (not the decoupled)."""
        return self.parts.neighbour_mask()

    def _u_min_c(self):
        return self.u_min * self._u_factor()

    # -- timestep choice -------------------------------------------------------------------------
    def _wanted_dt(self, sel):
        """The criteria as physical time steps, 2 C H / v_sig (gas), sqrt(2 eta eps/|a|)
        (gravity), the source terms' constraints (per particle of sel; inf where none applies,
        then dt_max decides), converted to the timeline (Δ ln a = H Δt when comoving)."""
        p = self.parts
        idx = np.flatnonzero(sel) if sel.dtype == np.bool_ else sel
        g = p.ptype[idx] == 0
        a, gam = self.a, self.gamma
        # physical 2 C H / v_sig = 2 C (a H_c) / (a^(-3(gamma-1)/2) v_sig,c)
        to_phys = a ** (0.5 * (3.0 * gam - 1.0))
        if np.all(g):                           # gas only: no index copies
            dt = self.hydro.courant_dt(p, self.courant, idx)
            dt *= to_phys
        else:
            dt = np.full(len(idx), np.inf)
            dt[g] = self.hydro.courant_dt(p, self.courant, idx[g]) * to_phys
        del g
        if self.gravity is not None:
            # physical peculiar acceleration (galaxy_physics.md §A.5): g_c / a^2 + A_hyd /
            # a^(3 gamma - 2) + a_ext, physical softening a eps_c
            acc = ((p.acc_grav[idx] + p.rows_of("acc_pm", idx)) / a ** 2
                   + p.acc[idx] / a ** (3.0 * gam - 2.0) + p.rows_of("acc_ext", idx))
            dt = np.minimum(dt, self.gravity.timestep(p.ptype[idx], self.eta_grav, acc, a))
        if self.modules:
            ctx = self._context()
            for m in self.modules:
                c = m.timestep(ctx, idx)
                if c is not None:
                    dt = np.minimum(dt, c)
        if self.comoving:
            dt = self.cosmology.dx_of_dt(dt, self.t)
        if self.dt_min > 0 and np.any(dt < self.dt_min):
            bad = dt < self.dt_min
            ids = p.ids[sel][bad][:5].tolist()
            raise StateError(f"timestep {float(dt[bad].min()):.3e} below [time] dt_min = "
                             f"{self.dt_min:g} for {int(bad.sum())} particle(s) (ids {ids}) "
                             f"at {self.where()}", p.ids[sel][bad])
        return dt

    def where(self) -> str:
        """The current time as the user reads it: t = ..., or a = ... (z = ...)."""
        if self.comoving:
            return f"a = {self.a:.6g} (z = {1.0 / self.a - 1.0:.6g})"
        return f"t = {self.t:.6g}"

    def _bins(self, dt, sel):
        tl = self.timeline
        b = tl.bins_for(dt, max(tl.max_step_bin(self.dt_max), self.pm_bin if self.pm_open else 0))
        if np.any(b > ts.MAX_BIN):
            bad = b > ts.MAX_BIN
            ids = self.parts.ids[sel][bad][:5].tolist()
            raise StateError(f"timestep {float(dt[bad].min()):.3e} is below the timeline "
                             f"resolution T/2^{ts.MAX_BIN} for particle(s) {ids} at "
                             f"{self.where()}", self.parts.ids[sel][bad])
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
            self._limit_all(self.seen)
        p.ti_begin[:] = 0
        if self.pm:
            self._pm_begin()
        self._open_kick(np.arange(p.n))

    def _limit_all(self, sel):
        """Raise bins until no particle is more than LIMITER_DELTA bins above a neighbour: one
        gather over all, then only the neighbours of the particles just raised."""
        p = self.parts
        mb = np.zeros(p.n, np.int8)
        todo = sel
        for _ in range(64):
            self._neighbour_max_bin(todo, mb)
            raised = todo & (p.time_bin < mb - ts.LIMITER_DELTA)
            if not np.any(raised):
                return
            p.time_bin[raised] = mb[raised] - ts.LIMITER_DELTA
            todo = np.zeros(p.n, np.bool_)        # neighbours now too far below a raised one
            ts.flag_wakeups(*treemod.walk_args(self.tree, raised), p.pos, p.h, p.time_bin,
                            raised, self.period, self.seen, todo, raised)
            todo &= sel

    def _neighbour_max_bin(self, sel, out):
        """out_i = the largest bin among the gas neighbours of each sel particle."""
        p = self.parts
        supers, group_lo, group_hi, groups = treemod.super_groups(self.tree, sel, ts.SUPER_SIZE)
        ts.neighbour_max_bin(*treemod.walk_args(self.tree)[:7], groups, supers, group_lo,
                             group_hi, n_workers(supers.shape[0]), p.pos, p.h, p.time_bin, sel,
                             self.period, self.seen, out)

    def _new_bins(self, active):
        """New bins of the active particles (index array): their criteria, the limiter against
        the neighbour bins of the force pass, growth rules; then the limiter among neighbours
        that are active together (whose new bins the force pass could not know)."""
        p = self.parts
        old = p.time_bin[active]
        b = self._bins(self._wanted_dt(active), active)
        if self.limiter:
            np.maximum(b, p.extra["max_ngb_bin"][active] - ts.LIMITER_DELTA, out=b)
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
        sources &= self.seen
        while np.any(sources):
            low = np.zeros(p.n, np.bool_)          # active neighbours too far below a source
            ts.flag_wakeups(*treemod.walk_args(self.tree, sources), p.pos, p.h, p.time_bin,
                            ~is_active, self.period, self.seen, low, sources)
            low &= self.seen & is_active
            if not np.any(low):
                return
            mb = np.zeros(p.n, np.int8)
            self._neighbour_max_bin(low, mb)
            p.time_bin[low] = np.maximum(p.time_bin[low], mb[low] - ts.LIMITER_DELTA)
            sources = low

    def _wake(self, active):
        """Cut the steps of inactive particles > LIMITER_DELTA bins above an active neighbour."""
        p = self.parts
        # only active particles with an inactive neighbour too far above them need the walk
        # (the force pass found each one's smallest inactive-neighbour bin)
        sources = active & self.seen & (p.time_bin - ts.LIMITER_DELTA > p.extra["min_inactive_bin"])
        return self._wake_from(sources, active)

    def _wake_from(self, sources, active):
        """Cut the steps of the particles (not active) > LIMITER_DELTA bins above a source."""
        p = self.parts
        wake = np.zeros(p.n, np.bool_)
        if not np.any(sources):
            return wake
        ts.flag_wakeups(*treemod.walk_args(self.tree, sources), p.pos, p.h, p.time_bin,
                        active, self.period, self.seen, wake, sources)
        wake &= self.seen & ~active
        if not np.any(wake):
            return wake
        mb = np.zeros(p.n, np.int8)
        self._neighbour_max_bin(wake, mb)
        self._sources_closed(np.flatnonzero(wake), False)
        old_bin = p.time_bin[wake].astype(np.int64)
        b = ts.align_to(np.maximum(mb[wake] - ts.LIMITER_DELTA, old_bin + 1), self.ti)
        # their new opening kick starts from the predicted v and A of now (drift_predict), i.e.
        # the kick to the middle of the old step is replaced by the kick from t_0 to now
        p.time_bin[wake] = b
        p.ti_begin[wake] = self.ti
        return wake

    # -- the PM step ---------------------------------------------------------------------------
    # GADGET-2's long-range step (Springel 2005, §3.2; galaxy_physics.md §B): every particle
    # gets the PM kick at the two ends of a global step that is at least as long as every
    # particle's, so the mesh is solved once per PM step; v_full holds the PM kick to the middle
    # of the PM step (the kicks' f_pm), the prediction v adds acc_pm K_g(PM middle, t).
    DISPLACEMENT = 0.25          # the PM step moves the rms particle by < this min(r_s, spacing)

    def _pm_mid(self):
        """Timeline value of the middle of the PM step under way (now when none is)."""
        if not self.pm_open:
            return self.t
        tl = self.timeline
        return tl.t_begin + tl.T * (self.ti_pm / float(ts.TICKS)) + 0.5 * tl.T / float(
            1 << self.pm_bin)

    def _pm_factor(self, lo, hi):
        """K_g = ∫ dt / a between the timeline values lo and hi (hi - lo in physical time)."""
        if not self.pm or lo == hi:
            return 0.0
        if not self.comoving:
            return float(hi - lo)
        c = self.cosmology
        return float(c.integral(c.powers[GRAVITY], lo, hi))

    def _long_range(self):
        """The PM acceleration and potential of every particle at the present positions."""
        p = self.parts
        p.extra["pot_pm"] = self.gravity.long_range(p, p.acc_pm)

    def _pm_close(self):
        """Closing PM half kick of every particle (all end a step at the end of a PM step),
        with the mesh force of the end of the step (KDK)."""
        p = self.parts
        p.vel_full += p.acc_pm * self._pm_factor(self._pm_mid(), self.t)
        self.pm_open = False

    def _pm_begin(self):
        """Begin a PM step now (every particle synchronised, before their opening kicks, which
        give the PM half kick): its bin is the longest particle step, shortened to the
        displacement and dt_max limits; the particle steps are cut to it."""
        p = self.parts
        tl = self.timeline
        L, n = self.gravity.box_size, self.gravity.pm_mesh
        x = p.vel / self.a ** 2 if self.comoving else p.vel          # dx/dt
        v_rms = math.sqrt(float(np.mean(np.sum(x * x, axis=1))))
        r_s, _ = default_split(L, n)
        dx = self.DISPLACEMENT * min(r_s, L / p.n ** (1.0 / 3.0))
        dt = np.array([dx / v_rms if v_rms > 0 else np.inf])
        if self.comoving:
            dt = self.cosmology.dx_of_dt(dt, self.t)
        b = int(tl.bins_for(dt, tl.max_step_bin(self.dt_max))[0])
        b = int(ts.align_to(np.array([max(b, int(p.time_bin.min()))]), self.ti)[0])
        p.time_bin[:] = np.maximum(p.time_bin, b)
        self.pm_bin, self.ti_pm, self.pm_open = b, int(self.ti), True

    # -- kicks and drift -------------------------------------------------------------------------
    def _kick(self, sel, A_min, close):
        p = self.parts
        tl = self.timeline
        kick(sel, p.time_bin, p.ti_begin, tl.t_begin, tl.T, float(ts.TICKS), self.comoving,
             *self._tables, p.vel, p.vel_full, p.acc, p.acc_grav, p.acc_pm, p.acc_ext, p.A,
             p.A_full, p.dAdt, A_min, close,
             self._pm_factor(self._pm_mid(), self.t) if close else
             self._pm_factor(self.t, self._pm_mid()))

    # energy the modules' rates added: e_closed over completed (half) steps, and for a step under
    # way m du/dt (t - t_0) with the rate of its opening kick, as the prediction has it (to
    # first order: the factor-2 limit of a kick and the floor are not counted)
    def _t0(self, sel):
        tl = self.timeline
        return tl.t_begin + tl.T * (self.parts.ti_begin[sel] / float(ts.TICKS))

    def _sources_closed(self, sel, close):
        """e_closed += what the rows' step so far added: to now (a woken step), or over the
        whole step at its closing kick (the opening half at the old rate, the closing half at
        the new one)."""
        p = self.parts
        if "du_open" not in p.extra:
            return
        t0 = self._t0(sel)
        m = p.mass[sel][:, None]
        if close:
            half = 0.5 * self.timeline.dt(p.time_bin[sel])
            e = m * (p.extra["du_open"][sel] * self.physical_time(t0, t0 + half)[:, None]
                     + p.extra["du_src"][sel] * self.physical_time(t0 + half, t0 + 2.0 * half)[
                         :, None])
        else:
            e = m * p.extra["du_open"][sel] * self.physical_time(
                t0, np.full(len(sel), self.t))[:, None]
        self.e_closed += np.sum(e, axis=0)
        p.extra["du_open"][sel] = 0.0

    @property
    def e_sources(self):
        """Energy the modules' rates, jumps and kicks added since the start (physical)."""
        return float(np.sum(self.e_modules))

    @property
    def e_modules(self):
        """e_sources by module (array in the order of self.modules)."""
        p = self.parts
        if "du_open" not in p.extra:
            return self.e_closed.copy()
        on = np.flatnonzero(np.any(p.extra["du_open"] != 0.0, axis=1))
        if not len(on):
            return self.e_closed.copy()
        dt = self.physical_time(self._t0(on), np.full(len(on), self.t))
        return self.e_closed + np.sum(p.mass[on, None] * p.extra["du_open"][on] * dt[:, None],
                                      axis=0)

    def _open_kick(self, sel):
        """Opening half kick of the particles sel (index array), after the module rates of the
        rows whose new step is not the one their rates were solved over (_resolve_rates)."""
        p = self.parts
        if "du_src" in p.extra:
            self._resolve_rates(sel)
            p.extra["du_open"][sel] = p.extra["du_src"][sel]
        self._kick(sel, np.zeros(0), False)

    def _close_kick(self, sel):
        """Closing half kick of the particles sel (index array), the entropy floor on the gas."""
        p = self.parts
        A_min = np.zeros(0)
        if self.u_min > 0:
            A_min = np.zeros(len(sel))
            g = p.ptype[sel] == 0
            A_min[g] = self.hydro.entropy_floor(p, sel[g], self._u_min_c())
        self._sources_closed(sel, True)
        self._kick(sel, A_min, True)

    def _drift(self, t_next, inactive):
        """Move every particle to t_next; predict v, A (all) and H, rho, ... (inactive gas)."""
        p = self.parts
        tl = self.timeline
        ddt = float(self.physical_time(self.t, t_next))
        drift = ddt
        if self.comoving:                   # x += p ∫dt/a^2
            c = self.cosmology
            drift = float(c.integral(c.powers[DRIFT], self.t, t_next))
        drift_predict(p.pos, p.vel, p.vel_full, p.acc, p.acc_grav, p.acc_pm, p.acc_ext, p.A,
                      p.A_full, p.dAdt, p.h, p.div_v, self.gas, p.ti_begin, p.time_bin, t_next,
                      tl.t_begin, tl.T, float(ts.TICKS), drift, ddt, float(self.hydro.p.dim),
                      self.comoving, *self._tables, self._pm_factor(self._pm_mid(), t_next))
        self.hydro.predict(p, inactive, ddt)

    def _gradient_fields(self):
        """(u, du/dt) for the density pass's gradients: in physical time v and the total
        acceleration; comoving u = dx/dt = p / a^2 and its rate (module docstring)."""
        p = self.parts
        if not (self.comoving or any(k in p.extra for k in ("acc_grav", "acc_pm", "acc_ext"))):
            return p.vel, p.acc
        if getattr(self, "_grad_buf", None) is None or self._grad_buf[0].shape[0] != p.n:
            self._grad_buf = (np.empty((p.n, 3)), np.empty((p.n, 3)))
        u, dudt = self._grad_buf
        if self.comoving:
            a, H = self.a, float(self.cosmology.H(self.t))
            f = (a ** -2, a ** (-2.0 - 3.0 * (self.gamma - 1.0)), a ** -3, 1.0 / a, -2.0 * H)
        else:
            f = (1.0, 1.0, 1.0, 1.0, 0.0)
        gradient_fields(p.vel, p.acc, p.acc_grav, p.acc_pm, p.acc_ext, *f, u, dudt)
        return u, dudt

    # -- one step ------------------------------------------------------------------------------
    def step(self, t_stop):
        """Advance to the next sync time (at most t_stop, an output time); returns its step on
        the timeline."""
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
        del ti_end                                  # (8 bytes a particle through the step)
        n_active = int(active.sum())
        self._drift(t_next, self.gas & ~active)
        self.t = t_next
        self.ti = ti_next
        self._update_tree(n_active, p.n)
        active = p.ti_begin + ts.dti(p.time_bin) == ti_next       # in the new order
        if self.pm_open and ti_next == self.ti_pm + int(ts.dti(self.pm_bin)):
            if not np.all(active):
                raise RuntimeError(f"the PM step ends at {self.where()} with particles inside "
                                   "a step")
            self._long_range()                  # the closing PM kick takes the new force
            self._pm_close()
        gas = self.gas
        active_gas = active & gas
        bins_active = np.bincount(p.time_bin[active], minlength=1)
        step_dt = tl.dt(p.time_bin)                 # each particle's step, physical
        if self.comoving:                           # (read for the active ones only)
            ia = np.flatnonzero(active)
            step_dt[ia] = self.physical_time(t_next - step_dt[ia], np.full(len(ia), t_next))
        ia = self._forces(active, active_gas, step_dt)
        self._close_kick(ia)
        n_woken = 0
        kicked = ia
        if ti_next < ts.TICKS:
            self._new_bins(ia)
            if self.pm and not self.pm_open:
                self._pm_begin()
            if self.individual and self.limiter:
                woken = self._wake(active_gas)
                n_woken = int(woken.sum())
                kicked = np.flatnonzero(active | woken)
            self._open_kick(kicked)
        self.step_count += 1
        self.updates += n_active
        self.last = {"n_active": n_active, "bins": bins_active, "woken": n_woken}
        self.check_state(kicked)
        if self.modules:
            self._apply_events(ia, step_dt)
        return dt

    def _resolve_rates(self, sel):
        """A module rate solved over a step dt_src from the middle of the step just ended acts
        over the span to the middle of the next: where the next step is another (a new bin, a
        woken particle, the start of a run or a segment) the rows' module rates are solved
        again, from now over the opening half (ctx.u_begin = the present u)."""
        p = self.parts
        t0 = np.full(len(sel), self.t)
        half = self.physical_time(t0, t0 + 0.5 * self.timeline.dt(p.time_bin[sel]))
        redo = sel[np.abs(p.extra["dt_src"][sel] - 2.0 * half) > 1e-12 * half]
        if not len(redo):
            return
        step = np.zeros(p.n)
        step[redo] = half[np.abs(p.extra["dt_src"][sel] - 2.0 * half) > 1e-12 * half]
        p.acc_ext[redo] = 0.0
        p.dAdt[redo] -= p.extra["dAdt_src"][redo]
        self._module_rates(redo, step, begin=p.A)

    def _module_rates(self, ia, step_dt, begin=None):
        """acc_ext and dA/dt of the modules' rates for the rows ia, each over step_dt from
        ctx.u_begin (the middle of the step just ended, or `begin`)."""
        p = self.parts
        ctx = self._context(step_dt, begin)
        if "du_src" not in p.extra:
            for name in ("dt_src", "dAdt_src", "dA_du"):
                p.add_field(name, (), np.float64)
            for name in ("du_src", "du_open"):          # by module, for energy.csv
                p.add_field(name, (len(self.modules),), np.float64)
        du_src = p.extra["du_src"]
        for k, m in enumerate(self.modules):
            before = ctx.du_dt[ia]
            m.rates(ctx, ia)
            du_src[ia, k] = ctx.du_dt[ia] - before
        g = ia[p.ptype[ia] == 0]
        if begin is None:       # dA/dt per physical du/dt of the force pass's state (linear);
            # a rate solved again after the closing kick keeps it: its A and the density pass's
            # sums (P-SPH's y, S) no longer belong together
            p.extra["dA_du"][g] = self.hydro.entropy_rate(p, g, np.full(len(g), self.a ** (
                0.5 * (9.0 * self.gamma - 7.0))))
        p.extra["dt_src"][ia] = step_dt[ia]
        p.extra["dAdt_src"][ia] = 0.0
        p.extra["dAdt_src"][g] = p.extra["dA_du"][g] * ctx.du_dt[g]
        p.dAdt[g] += p.extra["dAdt_src"][g]

    def _forces(self, active, active_gas, step_dt, density=True):
        """Density and force passes of the active gas, gravity and the source terms of the
        active particles (hydro, gravity, PM and external accelerations in their own arrays);
        returns the active particles as an index array."""
        p = self.parts
        frame = self.frame()
        if density:
            u, dudt = self._gradient_fields()
            self.hydro.density(p, self.tree, active_gas, dt=step_dt, vel=u, acc=dudt,
                               frame=frame)
            treemod.refit_hmax(self.tree, p.h)
        self.hydro.force(p, self.tree, active_gas, frame=frame)
        ia = np.flatnonzero(active)             # index arrays: cheap when few are active
        p.acc[ia[p.ptype[ia] != 0]] = 0.0       # collisionless: no hydro part
        self._gravity(active)
        if self.modules:
            p.acc_ext[ia] = 0.0
            self._module_rates(ia, step_dt)
        return ia

    def _context(self, step_dt=None, begin=None):
        """The modules' view of the step now (galsph.coupling.StepContext); begin: the entropies
        ctx.u_begin reads (default A_full)."""
        p = self.parts
        if getattr(self, "_du_dt", None) is None or self._du_dt.shape[0] != p.n:
            self._du_dt = np.zeros(p.n)
        self._du_dt[:] = 0.0
        return StepContext(p, t=self.t, time=self._physical_now(), a=self.a,
                           H=float(self.cosmology.H(self.t)) if self.comoving else 0.0,
                           step=self.step_count, seed=self.seed, gamma=self.gamma,
                           dt=np.zeros(p.n) if step_dt is None else step_dt,
                           acc_ext=p.acc_ext, du_dt=self._du_dt, period=self.period,
                           begin=p.A_full if begin is None else begin)

    def _physical_now(self):
        """Physical time since the start of the run (t itself in physical time)."""
        if not self.comoving:
            return self.t
        return float(self.cosmology.time(self.t))

    def _apply_events(self, ia, step_dt):
        """The modules' events of the particles that just completed a step (ctx.dt: the length
        of that step, physical; a row's next step may not be known yet, at a segment's end); a
        change of the store's size re-sorts it and rebuilds the tree."""
        p = self.parts
        ctx = self._context(step_dt)
        for k, m in enumerate(self.modules):
            ctx.who = k
            m.events(ctx, ia)
        changed = {}                            # module -> ids whose neighbours' sums change
        for k, rows in ([(s[0], s[1]) for s in ctx.spawns] + [(c[0], c[1]) for c in
                        ctx.conversions] + [(c[0], c[1]) for c in ctx.couplings]):
            changed.setdefault(k, []).append(p.ids[rows])
        children = [self._children(*s[1:]) for s in ctx.spawns]  # the parents' state before it all
        for k, rows, mass, ptype, _ in ctx.spawns:
            if ptype != 0:                      # the new star's mass of gas takes its u along
                g = p.ptype[rows] == 0
                self.e_closed[k] -= float(np.sum(mass[g] * ctx.u(rows[g])))
            p.mass[rows] -= mass
        for k, rows, u in ctx.jumps:            # A jumps at rho_bar, A_full keeps its kick
            self.e_closed[k] += float(np.sum(p.mass[rows] * (u - ctx.u(rows))))
            A = self.hydro.entropy_floor(p, rows, u * self._u_factor())
            p.A_full[rows] += A - p.A[rows]
            p.A[rows] = A
        for k, rows, dv in ctx.kicks:           # p = a v_pec, after the opening kick
            v = p.vel[rows] / self.a
            self.e_closed[k] += 0.5 * float(np.sum(p.mass[rows] * (np.sum((v + dv) ** 2, axis=1)
                                                                  - np.sum(v * v, axis=1))))
            p.vel[rows] += self.a * dv
            p.vel_full[rows] += self.a * dv
        for k, rows, ptype in ctx.conversions:  # gas turned into stars takes its u along
            g = rows[p.ptype[rows] == 0]
            self.e_closed[k] -= float(np.sum(p.mass[g] * ctx.u(g))) if ptype != 0 else 0.0
            p.ptype[rows] = ptype
        for _, rows, on in ctx.couplings:
            p.decoupled[rows] = on
        p.decoupled &= p.ptype == 0             # only gas can be decoupled
        if ctx.spawns or ctx.removals:
            self._grow(ctx, children)
        for k, ids in changed.items():
            self._refresh_around(np.isin(p.ids, np.concatenate(ids)), k)
        back = [p.ids[rows] for _, rows, on in ctx.couplings if not on]
        if back and self.individual and self.limiter and self.ti < ts.TICKS:
            # the recoupled enter their neighbours' sums now: wake those on much longer steps
            # (and give them the opening kick of their new step, as step() does; not those
            # whose step begins now: they had theirs)
            woken = self._wake_from(np.isin(p.ids, np.concatenate(back)) & self.seen,
                                    p.ti_begin == self.ti)
            if np.any(woken):
                self._open_kick(np.flatnonzero(woken))

    def _refresh_around(self, sources, k):
        """The density sums of the gas within reach (r < max(H_i, H_j)) of the sources and of
        the sources themselves, again (Hydro.refresh), after their mass, type or coupling
        changed: P-SPH's neighbours feel a spawned star at once (galaxy_physics.md §E.1).  The
        change of their thermal energy (u at fixed A follows rho_bar) goes to module k."""
        p = self.parts
        gas = self.gas
        bins = np.where(sources, ts.LIMITER_DELTA + 1, 0).astype(p.time_bin.dtype)
        near = np.zeros(p.n, np.bool_)      # flag_wakeups with these bins: every gas neighbour
        ts.flag_wakeups(*treemod.walk_args(self.tree, sources), p.pos, p.h, bins,
                        np.zeros(p.n, np.bool_), self.period, gas, near, sources)
        near |= sources & gas
        if np.any(near):
            ctx = self._context()
            rows = np.flatnonzero(near)
            u0 = ctx.u(rows)
            self.hydro.refresh(p, self.tree, near)
            self.e_closed[k] += float(np.sum(p.mass[rows] * (ctx.u(rows) - u0)))

    def _grow(self, ctx, children):
        """Append the spawned particles, drop the removed, re-sort and rebuild the tree."""
        p = self.parts
        for child in children:
            child.ids[:] = p.new_ids(child.n)
            p.append(child)
        if ctx.removals:
            for k, rows in ctx.removals:        # what the removed take out of the run
                g = rows[p.ptype[rows] == 0]
                self.e_closed[k] -= float(np.sum(p.mass[g] * ctx.u(g)) + 0.5 * np.sum(
                    p.mass[rows] * np.sum((p.vel[rows] / self.a) ** 2, axis=1)))
            p.remove(np.concatenate([rows for _, rows in ctx.removals]))
        self._sort_and_build()
        self.active_since_build = 0

    def _children(self, rows, mass, ptype, fields):
        """New particles: copies of the parents' whole state (before this step's events), with
        the spawn's mass, type and module fields (ids given when they are appended)."""
        p = self.parts
        child = Particles(**{k: getattr(p, k)[rows].copy() for k in FIELDS},
                          extra={k: v[rows].copy() for k, v in p.extra.items()})
        child.mass[:] = mass
        child.ptype[:] = ptype
        child.decoupled[:] = False
        for k in ("du_src", "du_open", "dAdt_src"):     # the parent's rates stay with it
            if k in child.extra:
                child.extra[k][:] = 0.0
        for k, v in fields.items():
            child.extra[k][:] = v
        return child

    def _gravity(self, active):
        """Self-gravity of the active particles: short range (tree) and long range (PM)."""
        if self.gravity is None:
            return
        p = self.parts
        self.gravity.accelerations(p, self.tree, active, p.acc_grav, p.pot, acc_long=p.acc_pm,
                                   scale_factor=self.a, long_range=not self.pm)
        if self.pm:                             # the mesh part of the PM step
            ia = np.flatnonzero(active)
            p.pot[ia] += p.extra["pot_pm"][ia]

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
        treemod.wrap_periodic(p.pos, self.period)
        p.reorder(treemod.sort_order(p.pos, self.period))
        self.tree = treemod.build(p.pos, p.h, self.period)

    # -- checkpoints ---------------------------------------------------------------------------
    def state(self) -> tuple[dict, dict]:
        """Everything the next step depends on: arrays {"group/name": ndarray} and scalars
        (the tree too: between rebuilds it is a refitted one, which a rebuild would not
        reproduce bit for bit)."""
        p = self.parts
        arrays = {f"particles/{k}": v for k, v in p.arrays().items()}
        arrays |= {f"extra/{k}": v for k, v in p.extra.items()}
        if self.tree is not None:
            arrays |= {f"tree/{k}": v for k, v in self.tree._asdict().items()}
        for m in self.modules:
            arrays |= {f"module/{m.NAME}/{k}": v for k, v in m.state().items()}
        tl = self.timeline
        scalars = {"t": self.t, "ti": int(self.ti), "step_count": self.step_count,
                   "updates": self.updates, "active_since_build": self.active_since_build,
                   "e_closed": [float(e) for e in self.e_closed],
                   "next_id": int(p.next_id),
                   "segment": None if tl is None else [tl.t_begin, tl.t_end],
                   "pm": [bool(self.pm_open), int(self.pm_bin), int(self.ti_pm)]}
        return arrays, scalars

    def restore(self, arrays: dict, scalars: dict) -> None:
        """Continue from `state()` output (the particle store is replaced)."""
        def group(name):
            pre = name + "/"
            return {k[len(pre):]: np.ascontiguousarray(v) for k, v in arrays.items()
                    if k.startswith(pre)}
        fields = group("particles")
        n = fields["ids"].shape[0]
        for k in DEFAULTED:
            if k not in fields:
                shape, dtype = FIELDS[k]
                fields[k] = np.zeros((n,) + shape, dtype)
        extra = group("extra")
        for k in OPTIONAL:                      # an older checkpoint keeps them with the core
            if k in fields:
                extra[k] = fields[k]
        self.parts = Particles(**{k: fields[k] for k in FIELDS}, extra=extra,
                               next_id=int(scalars.get("next_id", 0)))
        self._optional_fields()
        tree = group("tree")
        self.tree = treemod.Tree(**tree) if tree else None
        for m in self.modules:
            m.restore(group(f"module/{m.NAME}"))
        self.t = scalars["t"]
        self.ti = int(scalars["ti"])
        self.step_count = scalars["step_count"]
        self.updates = scalars["updates"]
        e = np.atleast_1d(np.asarray(scalars.get("e_closed", 0.0), dtype=np.float64))
        self.e_closed = np.zeros(len(self.modules))
        self.e_closed[:len(e)] = e[:len(self.modules)]
        for name in ("du_src", "du_open"):      # an older checkpoint: one column for all
            v = self.parts.extra.get(name)
            if v is not None and v.ndim == 1:
                self.parts.extra[name] = np.zeros((len(v), len(self.modules)))
                self.parts.extra[name][:, 0] = v
        self.active_since_build = scalars["active_since_build"]
        seg = scalars["segment"]
        self.timeline = None if seg is None else ts.Timeline(*seg)
        self.pm_open, self.pm_bin, self.ti_pm = scalars.get("pm", [False, 0, 0])
        self.pm_open, self.pm_bin, self.ti_pm = bool(self.pm_open), int(self.pm_bin), int(
            self.ti_pm)

    # -- diagnostics ---------------------------------------------------------------------------
    def check_state(self, sel=None):
        """Stop on non-finite or non-positive state of the `sel` particles (index array;
        default: all); the others were only predicted from checked values."""
        p = self.parts
        sel = np.arange(p.n) if sel is None else sel
        if state_ok(sel, p.ptype, p.acc, p.acc_grav, p.acc_pm, p.acc_ext, p.pos, p.vel,
                    p.vel_full, p.dAdt, p.mass, p.A, p.A_full, p.h, p.rho_bar, p.P_bar):
            return
        ids = p.ids[sel]
        for name in ("acc", "acc_grav", "acc_pm", "acc_ext", "dAdt", "pos", "vel", "vel_full", "mass", "A", "A_full", "h",
                     "rho_bar", "P_bar"):          # causes (rates) before their effects
            arr = getattr(p, name)
            if arr.shape[0] < p.n:              # an OPTIONAL field this run does not have
                continue
            arr = arr[sel]
            if not np.all(np.isfinite(arr)):
                bad = ~np.isfinite(arr) if arr.ndim == 1 else ~np.all(np.isfinite(arr), axis=1)
                raise StateError(f"non-finite {name} for {int(bad.sum())} particle(s) "
                                 f"(ids {ids[bad][:5].tolist()}) at {self.where()}", ids[bad])
        gas = p.ptype[sel] == 0
        for name in ("A", "rho_bar"):
            arr = getattr(p, name)[sel][gas]
            if np.any(arr <= 0):
                bad = arr <= 0
                raise StateError(f"non-positive {name} = {float(arr.min()):.3e} for "
                                 f"{int(bad.sum())} particle(s) (ids "
                                 f"{ids[gas][bad][:5].tolist()}) at {self.where()}",
                                 ids[gas][bad])

    def energies(self):
        """Kinetic, thermal and gravitational potential energy and momentum at the current time
        (predicted where inactive; the potential from a full tree walk).  Comoving: of the
        peculiar motion, physical, v_pec = p / a, u = u_c / a^(3(gamma-1)), phi = phi_c / a."""
        p = self.parts
        a = self.a
        ekin, mom = kinetic_energy_momentum(p.mass, p.vel)
        ekin, mom = ekin / a ** 2, mom / a
        eth = self.hydro.thermal_energy(p) / self._u_factor()
        epot = 0.0 if self.gravity is None else \
            self.gravity.potential_energy(p, self.tree, self.a) / a
        if self.modules:
            ctx = self._context()
            epot += sum(m.potential_energy(ctx) for m in self.modules
                        if hasattr(m, "potential_energy"))
        return ekin, eth, epot, mom
