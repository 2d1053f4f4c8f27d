"""Driven turbulence (`[turbulence]`, its keys in SCHEMA): a solenoidal Ornstein-Uhlenbeck
acceleration field in a periodic box (Eswaran & Pope 1988; Bauer & Springel 2012; Price &
Federrath 2010).

    a(x, t) = sum_n 2 Re[a_n(t) exp(2 pi i n.x / L)],   k_min <= |n| <= k_max (half space)
    a_n(t + dt_u) = f a_n(t) + sqrt(1 - f^2) sigma P_n (g1 + i g2),  f = exp(-dt_u / t_corr)

with P_n = 1 - n n^T/|n|^2 (solenoidal projection), g1, g2 standard normal 3-vectors and
sigma chosen so that each Cartesian component of the field has rms `acceleration` (space and
time average; rms |a| = sqrt(3) acceleration).  The amplitudes change at
the update times m dt_u only, from a generator keyed on (seed, m), so the field does not depend
on how the particles are stepped; the amplitudes are part of the checkpoint (state/restore).
A module of the galsph.coupling protocol: `rates` adds the field to the gas rows' external
accelerations.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from galsph.config import Key
from galsph.coupling import Module

NAME = "turbulence"
SCHEMA = {
    "on": Key("bool", False, help="solenoidal Ornstein-Uhlenbeck driving (periodic 3D cube)"),
    "acceleration": Key("float", 0.2, min=0.0, exclusive_min=True,
                        help="rms of each Cartesian component of the field (rms |a| is "
                             "sqrt(3) times this)"),
    "k_min": Key("float", 1.0, min=0.0, max=32.0, exclusive_min=True,
                 help="driven |n| range, k = 2 pi n / L"),
    "k_max": Key("float", 3.0, min=0.0, max=32.0, exclusive_min=True),
    "t_corr": Key("float", 1.0, min=0.0, exclusive_min=True,
                  help="correlation time of the OU process"),
    "dt_update": Key("float", 0.01, min=0.0, exclusive_min=True,
                     help="the field changes at multiples of this"),
    "seed": Key("int", 1, min=0, max=2 ** 63 - 1),
}


@njit(cache=True, parallel=True)
def _field(pos, idx, kvec, amp_re, amp_im, L, acc):
    """acc[i] += sum_n 2 (Re a_n cos(k_n.x_i) - Im a_n sin(k_n.x_i)),  k_n = 2 pi n / L."""
    for q in prange(idx.shape[0]):
        i = idx[q]
        ax = 0.0
        ay = 0.0
        az = 0.0
        for n in range(kvec.shape[0]):
            ph = 2.0 * np.pi * (kvec[n, 0] * pos[i, 0] + kvec[n, 1] * pos[i, 1]
                                + kvec[n, 2] * pos[i, 2]) / L
            cs = np.cos(ph)
            sn = np.sin(ph)
            ax += 2.0 * (amp_re[n, 0] * cs - amp_im[n, 0] * sn)
            ay += 2.0 * (amp_re[n, 1] * cs - amp_im[n, 1] * sn)
            az += 2.0 * (amp_re[n, 2] * cs - amp_im[n, 2] * sn)
        acc[i, 0] += ax
        acc[i, 1] += ay
        acc[i, 2] += az


def wavevectors(k_min, k_max):
    """Integer n with k_min <= |n| <= k_max in the half space (n_x > 0, or n_x = 0 and n_y > 0,
    or n_x = n_y = 0 and n_z > 0): each real mode once."""
    r = int(np.ceil(k_max))
    g = np.arange(-r, r + 1)
    n = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    k = np.linalg.norm(n, axis=1)
    half = (n[:, 0] > 0) | ((n[:, 0] == 0) & (n[:, 1] > 0)) | \
        ((n[:, 0] == 0) & (n[:, 1] == 0) & (n[:, 2] > 0))
    return n[(k >= k_min) & (k <= k_max) & half].astype(np.float64)


class Driving(Module):
    def __init__(self, L, acceleration, k_min=1.0, k_max=3.0, t_corr=1.0, dt_update=0.01,
                 seed=1, t_begin=0.0):
        self.L = float(L)
        self.kvec = wavevectors(k_min, k_max)
        nk = len(self.kvec)
        self.proj = np.eye(3)[None] - (self.kvec[:, :, None] * self.kvec[:, None, :]
                                       / np.sum(self.kvec ** 2, axis=1)[:, None, None])
        # <|a|^2> = sum_n 2 <|a_n|^2> = 8 nk sigma^2 (E|P g|^2 = 2 for each of the real and
        # imaginary parts): one component has <a_x^2> = 8 nk sigma^2 / 3 = acceleration^2
        self.sigma = acceleration / np.sqrt(2.0 * nk * 4.0 / 3.0)
        self.f = np.exp(-dt_update / t_corr)
        self.dt_update = float(dt_update)
        self.seed = int(seed)
        self.t_begin = float(t_begin)
        self.m = 0                                   # updates done
        self.amp = self._kick(np.zeros((nk, 3), complex), 0, stationary=True)

    def _kick(self, amp, m, stationary=False):
        """One OU update with the draws of update m (from the stationary distribution at m = 0)."""
        g = np.random.default_rng([self.seed, m]).standard_normal((2, len(self.kvec), 3))
        xi = np.einsum("nab,nb->na", self.proj, g[0]) + 1j * np.einsum("nab,nb->na",
                                                                        self.proj, g[1])
        if stationary:
            return self.sigma * xi
        return self.f * amp + np.sqrt(1.0 - self.f ** 2) * self.sigma * xi

    def advance(self, t):
        """Amplitudes of the update interval containing time t."""
        target = int(np.floor((t - self.t_begin) / self.dt_update + 1e-9))
        while self.m < target:
            self.m += 1
            self.amp = self._kick(self.amp, self.m)

    # -- galsph.coupling protocol ----------------------------------------------------------------
    NAME, SCHEMA, FIELDS = NAME, SCHEMA, {}

    @classmethod
    def from_config(cls, section, setup):
        if not section["on"]:
            return None
        box = np.asarray(setup["box"])
        if not (setup["dim"] == 3 and setup["periodic"] and np.all(box == box[0])):
            raise ValueError("on = true: needs a periodic cube in 3D ([simulation] dimensions = "
                             "3, periodic = true, equal box_size)")
        if setup.get("comoving"):
            raise ValueError("on = true: driving needs a run in physical time ([cosmology] on "
                             "= false)")
        if section["k_max"] < section["k_min"]:
            raise ValueError(f"k_max = {section['k_max']:g}: must be >= k_min")
        span = setup.get("t_end", 0.0) - setup.get("t_begin", 0.0)
        if span / section["dt_update"] > MAX_UPDATES:
            raise ValueError(f"dt_update = {section['dt_update']:g}: gives "
                             f"{span / section['dt_update']:.3g} field updates in [t_begin, "
                             f"t_end]; must be >= (t_end - t_begin) / {MAX_UPDATES} = "
                             f"{span / MAX_UPDATES:.3g}")
        return cls(float(box.max()), section["acceleration"], section["k_min"], section["k_max"],
                   section["t_corr"], section["dt_update"], section["seed"],
                   setup.get("t_begin", 0.0))

    def rates(self, ctx, rows):
        """acc_ext += a(x, t) of the gas rows."""
        self.advance(ctx.time)
        rows = rows[ctx.ptype(rows) == 0]
        acc = np.zeros((len(rows), 3))
        _field(ctx.positions(rows), np.arange(len(rows), dtype=np.int64), self.kvec,
               np.ascontiguousarray(self.amp.real), np.ascontiguousarray(self.amp.imag), self.L,
               acc)
        ctx.acc_ext[rows] += acc

    def state(self) -> dict:
        return {"amp_re": self.amp.real.copy(), "amp_im": self.amp.imag.copy(),
                "m": np.array([self.m])}

    def restore(self, s: dict) -> None:
        self.amp = s["amp_re"] + 1j * s["amp_im"]
        self.m = int(s["m"][0])


MAX_UPDATES = 10 ** 7     # field updates per run (each draws and projects every mode)
