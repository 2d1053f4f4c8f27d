"""Struct-of-arrays particle store (DESIGN §2).

All particles of a run live in one `Particles` object: contiguous arrays, one per quantity.
Vectors are always (N, 3); in 1D/2D runs the unused coordinates are zero.  `h` is the kernel
*support radius* H (W = 0 for r >= H).  The core fields are `FIELDS`; every other per-particle
array (the hydro scheme's state between passes, the physics modules' fields) lives in `extra`,
registered with `add_field`, so that the Morton re-sort, the checkpoint, `append` and `remove`
walk one store.  New particles take ids from `next_id` (kept in checkpoints; ids are never
reused).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

GAS, DM, DISK, BULGE, STARS, BH = 0, 1, 2, 3, 4, 5
N_TYPES = 6

# name -> (trailing shape, dtype).  Every per-particle array of the store.
FIELDS = {
    "pos": ((3,), np.float64),
    "vel": ((3,), np.float64),
    "mass": ((), np.float64),
    "ids": ((), np.int64),
    "ptype": ((), np.int8),
    # thermodynamics / SPH (meaningful for gas only)
    "A": ((), np.float64),          # entropic function, P = A rho^gamma
    "h": ((), np.float64),          # kernel support radius H
    "rho": ((), np.float64),        # mass density sum_j m_j W_ij(H_i)
    "rho_bar": ((), np.float64),    # pressure-entropy density (P_bar/A)^(1/gamma); = rho in density SPH
    "P_bar": ((), np.float64),      # pressure used in the EOM
    "c": ((), np.float64),          # sound speed
    "alpha": ((), np.float64),      # artificial-viscosity coefficient
    "div_v": ((), np.float64),
    "dAdt": ((), np.float64),
    "v_sig": ((), np.float64),
    # accelerations of the last force pass, each kicked with its own factor (integrator.py)
    "acc": ((3,), np.float64),      # hydro (the others: OPTIONAL)
    # individual timesteps (integrator.py / timestep.py): `vel` and `A` are the values at the
    # current time (predicted for inactive particles); the kicked ones drift the particle
    "vel_full": ((3,), np.float64),  # velocity after the last half kick: x += vel_full dt
    "A_full": ((), np.float64),     # entropy after the last half kick
    "time_bin": ((), np.int8),      # step dt = T / 2^time_bin on the timeline of length T
    "ti_begin": ((), np.int64),     # integer time at which the particle's current step began
    # hydro coupling: a decoupled gas particle (a wind, set by a module's event) still gets the
    # density and force passes but is no one's neighbour, and feels no hydro force
    "decoupled": ((), np.bool_),
}
DEFAULTED = ("decoupled",)          # zero when an older checkpoint lacks them

# the other accelerations and the potential, which only some runs have: they live in `extra`
# where the integrator registers them (its gravity, mesh, modules); elsewhere the attribute is
# an empty array, which the kernels read as zero
OPTIONAL = {
    "acc_grav": ((3,), np.float64),  # self-gravity, tree (short range in periodic boxes)
    "acc_pm": ((3,), np.float64),   # self-gravity, long range (TreePM mesh)
    "acc_ext": ((3,), np.float64),  # external (physics modules: potentials, driving), physical
    "pot": ((), np.float64),        # gravitational potential of the last force pass
}


def _optional(name):
    shape, dtype = OPTIONAL[name]
    empty = np.zeros((0,) + shape, dtype)
    return property(lambda self: self.extra.get(name, empty),
                    doc=f"extra[{name!r}], or an empty array in a run without it")


@dataclass
class Particles:
    pos: np.ndarray
    vel: np.ndarray
    mass: np.ndarray
    ids: np.ndarray
    ptype: np.ndarray
    A: np.ndarray
    h: np.ndarray
    rho: np.ndarray
    rho_bar: np.ndarray
    P_bar: np.ndarray
    c: np.ndarray
    alpha: np.ndarray
    div_v: np.ndarray
    dAdt: np.ndarray
    v_sig: np.ndarray
    acc: np.ndarray
    vel_full: np.ndarray
    A_full: np.ndarray
    time_bin: np.ndarray
    ti_begin: np.ndarray
    decoupled: np.ndarray
    extra: dict = field(default_factory=dict)   # scheme state and module fields, same length
    next_id: int = 0                            # the id of the next new particle (0: unset)
    acc_grav = _optional("acc_grav")
    acc_pm = _optional("acc_pm")
    acc_ext = _optional("acc_ext")
    pot = _optional("pot")

    @classmethod
    def empty(cls, n: int) -> "Particles":
        arrays = {name: np.zeros((n,) + shape, dtype=dt) for name, (shape, dt) in FIELDS.items()}
        return cls(**arrays)

    @classmethod
    def gas(cls, pos, vel, mass, *, h=None, ids=None) -> "Particles":
        """Gas particles from positions, velocities, masses (entropy set later by the ICs)."""
        pos = np.ascontiguousarray(pos, dtype=np.float64)
        n = pos.shape[0]
        p = cls.empty(n)
        p.pos[:] = pos
        p.vel[:] = np.asarray(vel, dtype=np.float64)
        p.mass[:] = np.asarray(mass, dtype=np.float64)
        p.ids[:] = np.arange(1, n + 1) if ids is None else ids
        if h is not None:
            p.h[:] = h
        return p

    def gas_mask(self) -> np.ndarray:
        """Who gets the density and force passes: the gas."""
        return self.ptype == GAS

    def neighbour_mask(self) -> np.ndarray:
        """Who is seen as a neighbour in the hydro passes: the gas that is not decoupled."""
        return (self.ptype == GAS) & ~self.decoupled

    @property
    def n(self) -> int:
        return self.pos.shape[0]

    def arrays(self) -> dict:
        """The core arrays {name: array} (FIELDS order)."""
        return {name: getattr(self, name) for name in FIELDS}

    def rows_of(self, name, rows) -> np.ndarray:
        """An OPTIONAL field at rows (zeros in a run without it)."""
        arr = getattr(self, name)
        if arr.shape[0] == 0 and self.n:
            return np.zeros((self.n,) + arr.shape[1:])[rows]
        return arr[rows]

    def add_field(self, name, shape=(), dtype=np.float64) -> np.ndarray:
        """The extra array `name` (zeros of (n,) + shape when it is new)."""
        arr = self.extra.get(name)
        if arr is None or arr.shape != (self.n,) + tuple(shape):
            arr = self.extra[name] = np.zeros((self.n,) + tuple(shape), dtype=dtype)
        return arr

    def _apply(self, f) -> None:
        """Replace every array (core and extra) by f(array)."""
        for name in FIELDS:
            setattr(self, name, f(getattr(self, name)))
        for name, arr in self.extra.items():
            self.extra[name] = f(arr)

    def reorder(self, order: np.ndarray) -> None:
        """Permute every array by `order` (a stable sort index), in place over the span of rows
        that move (none, after a step in which no particle changed places)."""
        moved = np.flatnonzero(order != np.arange(order.shape[0]))
        if moved.size == 0:
            return
        lo, hi = int(moved[0]), int(moved[-1]) + 1
        span = order[lo:hi]                 # a permutation of lo..hi-1
        done = set()

        def permuted(a):
            if id(a) in done:               # one array under two names: permuted once
                return a
            if not a.flags.writeable:
                return np.take(a, order, axis=0)
            a[lo:hi] = np.take(a, span, axis=0)
            done.add(id(a))
            return a
        self._apply(permuted)

    def remove(self, rows) -> None:
        """Drop the particles at rows (index array or mask); the others keep every field."""
        keep = np.ones(self.n, np.bool_)
        keep[rows] = False
        self._apply(lambda a: a[keep])

    def new_ids(self, count: int) -> np.ndarray:
        """count fresh ids from next_id (set to max(ids) + 1 the first time)."""
        if self.next_id <= 0:
            self.next_id = int(self.ids.max()) + 1 if self.n else 1
        out = np.arange(self.next_id, self.next_id + count, dtype=np.int64)
        self.next_id += count
        return out

    def append(self, new: "Particles") -> None:
        """Add the particles of `new` at the end; an extra field one side lacks is zero there.
        The state of the particles already here (predicted or not) is kept as it is."""
        for name in set(new.extra) - set(self.extra):
            arr = new.extra[name]
            self.extra[name] = np.zeros((self.n,) + arr.shape[1:], arr.dtype)
        for name in set(self.extra) - set(new.extra):
            arr = self.extra[name]
            new.extra[name] = np.zeros((new.n,) + arr.shape[1:], arr.dtype)
        for name in FIELDS:
            setattr(self, name, np.concatenate([getattr(self, name), getattr(new, name)]))
        for name in self.extra:
            self.extra[name] = np.concatenate([self.extra[name], new.extra[name]])

    @staticmethod
    def concatenate(parts: list["Particles"]) -> "Particles":
        new = Particles(**{name: np.concatenate([getattr(p, name) for p in parts])
                           for name in FIELDS})
        return new
