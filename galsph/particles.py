"""Struct-of-arrays particle store (DESIGN §2).

All particles of a run live in one `Particles` object: contiguous float64 arrays, one per
quantity, with gas (ptype 0) first.  Vectors are always (N, 3); in 1D/2D runs the unused
coordinates are zero.  `h` is the kernel *support radius* H (W = 0 for r >= H).
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields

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
    "curl_v": ((), np.float64),
    "dAdt": ((), np.float64),
    "dhdt": ((), np.float64),
    "v_sig": ((), np.float64),
    # accelerations of the last force pass, each kicked with its own factor (integrator.py)
    "acc": ((3,), np.float64),      # hydro
    "acc_grav": ((3,), np.float64),  # self-gravity, tree (short range in periodic boxes)
    "acc_pm": ((3,), np.float64),   # self-gravity, long range (TreePM mesh)
    "acc_ext": ((3,), np.float64),  # external (physics modules: potentials, driving), physical
    "pot": ((), np.float64),        # gravitational potential of the last force pass
    # individual timesteps (integrator.py / timestep.py): `vel` and `A` are the values at the
    # current time (predicted for inactive particles); the kicked ones drift the particle
    "vel_full": ((3,), np.float64),  # velocity after the last half kick: x += vel_full dt
    "A_full": ((), np.float64),     # entropy after the last half kick
    "time_bin": ((), np.int8),      # step dt = T / 2^time_bin on the timeline of length T
    "ti_begin": ((), np.int64),     # integer time at which the particle's current step began
}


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
    curl_v: np.ndarray
    dAdt: np.ndarray
    dhdt: np.ndarray
    v_sig: np.ndarray
    acc: np.ndarray
    acc_grav: np.ndarray
    acc_pm: np.ndarray
    acc_ext: np.ndarray
    pot: np.ndarray
    vel_full: np.ndarray
    A_full: np.ndarray
    time_bin: np.ndarray
    ti_begin: np.ndarray
    extra: dict = field(default_factory=dict)   # physics-module fields, same length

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

    @property
    def n(self) -> int:
        return self.pos.shape[0]

    def arrays(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "extra"}

    def reorder(self, order: np.ndarray) -> None:
        """Permute every array in place by `order` (a stable sort index)."""
        for name, arr in self.arrays().items():
            setattr(self, name, np.take(arr, order, axis=0))
        for name, arr in self.extra.items():
            self.extra[name] = np.take(arr, order, axis=0)

    @staticmethod
    def concatenate(parts: list["Particles"]) -> "Particles":
        new = Particles(**{name: np.concatenate([getattr(p, name) for p in parts])
                           for name in FIELDS})
        return new
