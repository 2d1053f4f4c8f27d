"""The protocol between the core and the physics modules (DESIGN §3.1).

A module (cooling, star formation, winds, potentials, driving, ...) lives in `physics/`, is
registered there by its config section name (`galsph.physics.MODULES`), and implements:

    NAME: str                 its config section
    SCHEMA: dict              its keys (galsph.config.Key), validated by the core's config reader
    FIELDS: dict              per-particle arrays it adds: name -> Field (dtype, shape, snapshot
                              dataset, units, a- and h-scaling)
    from_config(section, setup) -> module or None (switched off); ValueError "key = value:
                              must be ..." for values that only fail together
    timestep(ctx, rows)       physical dt limit of those rows (array), or None
    rates(ctx, rows)          adds to ctx.acc_ext[rows] (physical peculiar acceleration) and
                              ctx.du_dt[rows] (physical specific energy rate) that act over
                              ctx.dt[rows] from ctx.u_begin(rows); the core turns du/dt into
                              dA/dt with the scheme's exact entropy rate.  Called after the
                              force pass (over the step just ended, from its middle), and again
                              for rows whose next step differs (over its opening half, from now)
    events(ctx, rows)         after the closing kick: ctx.kick (velocity change), ctx.convert
                              (type change), ctx.spawn (new particles), ctx.remove,
                              ctx.decouple (take gas out of the hydro, or put it back),
                              ctx.set_u (a jump of the thermal energy); ctx.dt is then the
                              length of the step each row just completed
    state() -> dict           what it carries between steps (arrays), saved under NAME
    restore(dict)

optional: potential_energy(ctx) for energy.csv.  A module never sees the integrator: it gets a
`StepContext` (time, a, H, the step's rows and their physical step, physical rho, u and T,
random numbers keyed on (seed, step, particle id) so that results do not depend on threads or
restarts) and the store edits that the core applies after `events`.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit, prange


class Field(NamedTuple):
    """A per-particle array a module adds to the store."""
    dtype: type
    shape: tuple = ()                 # trailing shape: () scalar, (3,) vector
    dataset: str | None = None        # snapshot dataset name (None: checkpoints only)
    units: tuple = (0, 0, 0)          # exponents of (length, mass, velocity) in code units
    a_scaling: float = 0.0            # physical = stored a^a_scaling h^h_scaling (comoving)
    h_scaling: float = 0.0
    ptypes: tuple = (0,)              # particle types that carry it in snapshots


class Module:
    """The protocol with do-nothing defaults: a module subclasses it, sets NAME, SCHEMA and
    FIELDS, writes from_config and overrides what it does."""
    NAME: str = ""
    SCHEMA: dict = {}
    FIELDS: dict = {}

    @classmethod
    def from_config(cls, section, setup):
        raise NotImplementedError(f"{cls.__name__}.from_config")

    def timestep(self, ctx, rows) -> np.ndarray | None:
        return None

    def rates(self, ctx, rows) -> None:
        pass

    def events(self, ctx, rows) -> None:
        pass

    def state(self) -> dict:
        return {}

    def restore(self, d: dict) -> None:
        pass


PROTOCOL = ("NAME", "SCHEMA", "FIELDS", "from_config", "timestep", "rates", "events", "state",
            "restore")


def protocol_problems(module) -> list[str]:
    """What a module class lacks or gets wrong against the protocol (empty: it conforms)."""
    from .config import Key
    out = [f"no {name}" for name in PROTOCOL if not hasattr(module, name)]
    if out:
        return out
    if getattr(module.from_config, "__func__", None) is Module.from_config.__func__:
        out.append("from_config must be written (the base class has none)")
    if not isinstance(module.NAME, str) or not module.NAME:
        out.append("NAME must be a non-empty string")
    if not all(isinstance(k, Key) for k in module.SCHEMA.values()):
        out.append("SCHEMA values must be galsph.config.Key")
    if not all(isinstance(f, Field) for f in module.FIELDS.values()):
        out.append("FIELDS values must be galsph.coupling.Field")
    for name in ("timestep", "rates", "events", "state", "restore"):
        if not callable(getattr(module, name)):
            out.append(f"{name} must be a method")
    return out


@njit(cache=True, inline="always")
def _mix(z):
    """splitmix64 finaliser (Steele, Lea & Flood 2014): a bijection of 64-bit words."""
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@njit(cache=True, parallel=True)
def keyed_uniform(seed, step, stream, ids):
    """u_i in [0, 1) from the hash of (seed, step, stream, id_i): the same number for the same
    particle, step and stream whatever the thread count, the visiting order or a restart."""
    out = np.empty(ids.shape[0])
    key = _mix(_mix(_mix(np.uint64(seed)) ^ np.uint64(step)) ^ np.uint64(stream))
    for n in prange(ids.shape[0]):
        z = _mix(key ^ np.uint64(ids[n]) * np.uint64(0x9E3779B97F4A7C15))
        out[n] = (z >> np.uint64(11)) * (1.0 / 9007199254740992.0)
    return out


class StepContext:
    """What a module sees of the step at the current time (read-only views; writes go to the
    rate arrays and the event calls).  rows: index arrays of the store.

    t: the timeline value (t, or ln a);  time: the physical time since the start;  a, z, H (1,
    0, 0 in physical time);  step: the step count;  dt[rows]: the physical length of each
    active particle's step (rates act over it);  acc_ext, du_dt: the module rates, physical."""

    def __init__(self, parts, *, t, time, a, H, step, seed, gamma, dt, acc_ext, du_dt,
                 period, begin=None):
        self._p = parts
        self.t, self.time, self.a, self.H = t, time, a, H
        self.z = 1.0 / a - 1.0
        self.step, self.seed, self.gamma = step, seed, gamma
        self.dt, self.acc_ext, self.du_dt = dt, acc_ext, du_dt
        self.period = period
        self._begin = parts.A_full if begin is None else begin
        self.kicks, self.conversions, self.removals, self.spawns = [], [], [], []
        self.couplings, self.jumps = [], []
        self.who = 0                # the module whose events are queued (energy.csv's columns)

    # -- the state of the rows (copies; physical units) ------------------------------------
    def ids(self, rows):
        return self._p.ids[rows].copy()

    def ptype(self, rows):
        return self._p.ptype[rows].copy()

    def mass(self, rows):
        return self._p.mass[rows].copy()

    def positions(self, rows):
        """Comoving positions (physical ones in physical time)."""
        return self._p.pos[rows].copy()

    def velocities(self, rows):
        """Peculiar velocities, physical: p / a."""
        return self._p.vel[rows] / self.a

    def rho(self, rows):
        """Physical mass density rho_c / a^3."""
        return self._p.rho[rows] / self.a ** 3

    def support(self, rows):
        """Physical kernel support radius a H."""
        return self._p.h[rows] * self.a

    def u(self, rows):
        """Physical specific internal energy A rho_bar^(gamma-1) / (gamma-1)."""
        g = self.gamma
        return self._p.A[rows] * (self._p.rho_bar[rows] / self.a ** 3) ** (g - 1.0) / (g - 1.0)

    def u_begin(self, rows):
        """Physical u where the rates now computed start to act, at the present density: the
        middle of the step just ended (A_full), or now when a rate is solved again for a new
        step's opening half; an implicit source term solves from it over dt[rows]."""
        g = self.gamma
        return (self._begin[rows] * (self._p.rho_bar[rows] / self.a ** 3) ** (g - 1.0)
                / (g - 1.0))

    def temperature(self, rows, mu):
        """T = (gamma - 1) mu m_H u / k_B (K) for the mean molecular weight mu."""
        from .units import u_from_temperature
        return self.u(rows) / u_from_temperature(1.0, mu, self.gamma)

    def gravity(self, rows):
        """Physical peculiar gravitational acceleration: self-gravity g_c/a^2 (tree + PM) and
        the external accelerations of the last rates (a static potential's)."""
        p = self._p
        return ((p.rows_of("acc_grav", rows) + p.rows_of("acc_pm", rows)) / self.a ** 2
                + p.rows_of("acc_ext", rows))

    def potential(self, rows):
        """Physical potential of the self-gravity, phi_c / a (0 without gravity; in a periodic
        box measured from the mean)."""
        return self._p.rows_of("pot", rows) / self.a

    def decoupled(self, rows):
        """True where the row is decoupled from the hydro (DESIGN §3.1)."""
        return self._p.decoupled[rows].copy()

    def field(self, name, rows):
        """A module field of the store (a copy)."""
        return self._p.extra[name][rows].copy()

    def random(self, rows, stream=0):
        """Uniform numbers in [0, 1) keyed on (seed, step, stream, particle id)."""
        return keyed_uniform(self.seed, self.step, stream, self._p.ids[rows])

    # -- events (applied by the core after every module's `events`) ---------------------------
    def kick(self, rows, dv):
        """Add the physical peculiar velocity dv[len(rows), 3] to the rows."""
        self.kicks.append((self.who, np.asarray(rows), np.asarray(dv, dtype=np.float64)))

    def convert(self, rows, ptype):
        """Change the rows' particle type (e.g. gas -> star)."""
        self.conversions.append((self.who, np.asarray(rows), int(ptype)))

    def remove(self, rows):
        self.removals.append((self.who, np.asarray(rows)))

    def set_u(self, rows, u):
        """Set the gas rows' physical specific energy now: a jump of A at the present rho_bar
        (GADGET-2's cooling; in P-SPH the neighbours' pressures feel it at once, psph.md §6.2,
        so rates are the default way in)."""
        self.jumps.append((self.who, np.asarray(rows), np.asarray(u, dtype=np.float64)))

    def decouple(self, rows, on=True):
        """Take gas rows out of the hydro (on=True: no hydro force or heating, no one's
        neighbour; they keep their density pass and gravity) or put them back (on=False)."""
        self.couplings.append((self.who, np.asarray(rows), bool(on)))

    def spawn(self, rows, mass, ptype, fields=None):
        """New particles at the rows' positions and velocities with masses mass[len(rows)] (taken
        from the parents) and type ptype; fields: {name: values} of module fields."""
        self.spawns.append((self.who, np.asarray(rows), np.asarray(mass, dtype=np.float64),
                            int(ptype), dict(fields or {})))

    def own(self, name):
        """A field the module declared in its FIELDS, writable (the module owns it)."""
        return self._p.extra[name]

    @property
    def n(self):
        return self._p.n
