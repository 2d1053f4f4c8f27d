"""Hydro schemes behind one interface, chosen by `[hydro] scheme`.

Each scheme module exports the names in `SCHEME_API`: NAME, weights(mass, A, gamma, x) (into x),
finish_density(...) (P, rho_bar, c from the density sums and their weights x),
entropy_from_u(u, rho_bar, gamma), coupling_weights(Q, gamma) -> Z (Q = x P / y^2),
entropy_rate(du, A, rho_bar, y, P, S, gamma, sel, rows, out) (dA/dt where sel; rows: its
indices, or DENSE, galsph.selection),
predict(...) (drift rho, rho_bar, y, P, c of particles that get no density pass) and
thermal_energy(mass, A, rho_bar, x_density, y, S, gas, gamma) -> E_th.
`Hydro` runs the passes in order on a `Particles` store and a `tree.Tree`.

Comoving runs (a `Frame` a, H, dH/dt given to the passes; galaxy_physics.md §A.3, §A.4): the sums
are the flat-space ones in comoving x, H_c, rho_c = a^3 rho, P_c = A rho_c^gamma = a^(3 gamma) P and
the velocity variable p = a^2 dx/dt, so c_c = a^(3(gamma-1)/2) c.  The pair approach speed is the
physical one, (Δp.Δx + a^2 H r^2)/r = a w (Δv_phys = Δp/a + a H Δx, Δr = a Δx), times
fac_mu = a^((3 gamma - 5)/2): w_c = a^(3(gamma-1)/2) w in the units of c_c, so v_sig,c =
c_c,i + c_c,j - 3 w_c = a^(3(gamma-1)/2) v_sig and Pi_c = -(alpha/2) v_sig,c w_c / rho_c =
a^(3 gamma - 6) Pi.  The viscous acceleration -sum m Pi grad_r W = a^(6 - 3 gamma) a^-4
(-sum m Pi_c grad_x W_c) scales as the pressure term (a^(2 - 3 gamma)), so both go into one
acceleration (integrator.py kicks it with ∫dt/a^(3(gamma-1))).  The heating
du/dt = 1/2 sum m Pi w dW/dr = a^(6 - 3 gamma) a^(-3(gamma-1)/2) a^-4 (du/dt)_c = a^((7 - 9 gamma)/2)
(du/dt)_c, and the conduction term (u_c = a^(3(gamma-1)) u) scales alike, so
dA/dt = (gamma-1) rho^(1-gamma) du/dt = a^(3(gamma-1)) a^((7 - 9 gamma)/2) (dA/dt)_c =
a^((1 - 3 gamma)/2) (dA/dt)_c (pressure-entropy: its denominator y^(gamma-1)/(gamma-1) + S scales
as rho^(gamma-1) too).  `dAdt` holds (dA/dt)_c, kicked with ∫dt/a^((3 gamma - 1)/2) (∫dt/a^2 for
gamma = 5/3; SWIFT's pressure-entropy scheme multiplies by a further a^-2).  The viscosity
switches take the physical velocity gradient: with u = p/a^2 = dx/dt (integrator.py),
div_r v = div_x u + d H, d(div v)/dt = tr grad(du/dt) - tr((grad u)^2) + d dH/dt, the shear and
curl of u unchanged (H 1 has neither), c = a^(-3(gamma-1)/2) c_c, H = a H_c.  H_c and rho_c are
predicted with div_x u over physical time.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .. import kernels
from ..selection import DENSE, rows_of
from ..threads import n_workers
from ..tree import super_groups, walk_args
from . import psph, sph
from .density import HIT_H_MAX, solve_h_and_sums
from .force import force_pass
from .viscosity import balsara, cullen_dehnen_update

SCHEMES = {psph.NAME: psph, sph.NAME: sph}
# particles of a super-group at most: the groups of the tree inside it share one walk of the
# tree (and in the force pass one table of the candidates' quantities)
SUPER_SIZE = 384
SCHEME_API = ("NAME", "weights", "finish_density", "entropy_from_u", "coupling_weights",
              "entropy_rate", "predict", "thermal_energy")

# default N_ngb per kernel and dimension (support-radius convention)
DEFAULT_NGB = {
    "cubic": (5.0, 20.0, 48.0),
    "quintic": (8.0, 30.0, 113.0),
    "wendland_c2": (6.0, 25.0, 100.0),
    "wendland_c4": (8.0, 34.0, 200.0),
}


def periodic_h_limit(period) -> float:
    """Largest support radius the minimum-image sums allow: half the shortest periodic side."""
    per = np.asarray(period)[np.asarray(period) > 0]
    return 0.5 * float(per.min()) if per.size else np.inf


class HydroError(RuntimeError):
    """A hydro pass could not be completed (smoothing lengths, non-positive state).
    `ids`: the particles concerned."""

    def __init__(self, message, ids=()):
        super().__init__(message)
        self.ids = [int(i) for i in ids]


# the scheme's per-particle state between passes, kept in the particle store (parts.extra):
# the density sums, the grad-h factor, the force pass's outputs and Cullen & Dehnen's R (their
# S:S and d(div v)/dt are the density pass's own, read by the switch update in the same pass);
# with the Balsara switch also |curl v| and the alpha B_i the force pass takes (the other
# switches give it parts.alpha itself)
f8, i1 = np.float64, np.int8
STATE_FIELDS = {
    "y": ((), f8), "h_status": ((), i1), "F": ((), f8), "R": ((), f8),
    "max_ngb_bin": ((), i1), "min_inactive_bin": ((), i1), "S": ((), f8),
    "x_density": ((), f8),
}
BALSARA_FIELDS = {"curl_v": ((), f8), "alpha_eff": ((), f8)}
NO_ARRAY = np.empty(0)              # a density-pass output that this run does not need


class _State:
    """Attribute access to the scheme's arrays of a store (fields: name -> (shape, dtype))."""

    def __init__(self, extra, fields):
        self.__dict__.update({k: extra[k] for k in fields})


class Frame(NamedTuple):
    """The background of a comoving step: scale factor, Hubble rate and its time derivative."""
    a: float
    H: float
    H_dot: float


@dataclass(frozen=True)
class HydroParams:
    scheme: str = "pressure-entropy"
    kernel: str = "cubic"
    dim: int = 3
    n_ngb: float = 48.0
    gamma: float = 5.0 / 3.0
    viscosity: str = "cullen-dehnen"
    alpha: float = 0.8           # Monaghan-Balsara alpha, or initial alpha for CD10
    alpha_min: float = 0.05
    alpha_max: float = 2.0
    viscosity_decay: float = 0.05
    conductivity: float = 0.0    # alpha_C of the artificial conductivity (0: off)
    h_tolerance: float = 1e-3
    h_max_iterations: int = 60
    h_min: float = 0.0
    h_max: float = np.inf


class Hydro:
    def __init__(self, p: HydroParams, period: np.ndarray):
        self.p = p
        self.scheme = SCHEMES[p.scheme]
        self.kid = kernels.KERNELS[p.kernel]
        self.sigma = kernels.sigma(self.kid, p.dim)
        self.kappa = kernels.kappa(p.dim)
        self.period = np.asarray(period, dtype=np.float64)
        self.h_periodic = periodic_h_limit(self.period)
        self.h_max = min(p.h_max, self.h_periodic)
        self.fields = STATE_FIELDS | (BALSARA_FIELDS if p.viscosity == "monaghan-balsara" else {})

    def state(self, parts) -> "_State":
        """The scheme's per-particle arrays in the store (created, zero, when missing)."""
        for name, (shape, dtype) in self.fields.items():
            parts.add_field(name, shape, dtype)
        return _State(parts.extra, self.fields)

    def alpha_used(self, parts) -> np.ndarray:
        """The alpha of each particle's viscous pair terms: alpha B_i with the Balsara switch,
        alpha itself otherwise."""
        return parts.extra["alpha_eff"] if "alpha_eff" in self.fields else parts.alpha

    # -- passes ------------------------------------------------------------------------------
    def density(self, parts, tree, active, dt=0.0, iterate_h=True, vel=None, acc=None,
                frame=None):
        """Smoothing lengths, density sums, P, rho_bar, c, F, gradients and the viscosity switch.

        dt: the step each active particle just completed (scalar or per particle; physical
        time), for the viscosity-switch decay.  vel, acc: the velocity field of the gradients
        and its rate (default parts.vel, parts.acc; comoving: u and du/dt, module docstring)."""
        p = self.p
        n = parts.n
        s = self.state(parts)
        dt = np.asarray(dt, dtype=np.float64)
        if dt.shape != (n,) or not (dt.flags.writeable and dt.flags.c_contiguous):
            dt = np.full(1 if dt.ndim == 0 else n, dt)   # writable (a read-only array would
                                                         # compile the switch update twice)
        cd = p.viscosity == "cullen-dehnen"
        curl = s.curl_v if p.viscosity == "monaghan-balsara" else NO_ARRAY
        # the CD switch's S:S and d(div v)/dt: this pass's own (d(div v)/dt zero where no
        # particle is active: a comoving run adds d dH/dt to all of it)
        shear2, ddiv = (np.empty(n), np.zeros(n)) if cd else (NO_ARRAY, NO_ARRAY)
        x = s.x_density                               # the weights of this pass, reused by force()
        self._sums(parts, tree, active, p.h_tolerance if iterate_h else np.inf,
                   parts.vel if vel is None else vel, parts.acc if acc is None else acc, x,
                   (curl, shear2, ddiv))
        user_cap = self.h_max < self.h_periodic
        if user_cap:
            # a user cap: accept H = h_max, without grad-h term for those particles
            capped = active & (parts.h >= self.h_max)
            s.h_status[capped & (s.h_status == HIT_H_MAX)] = 0
        bad = (s.h_status != 0) & active
        if np.any(bad):
            nbad = int(bad.sum())
            hit = int(((s.h_status == HIT_H_MAX) & active).sum())
            ids = parts.ids[bad][:5].tolist()
            why = (f"{hit} reached the maximum support radius {self.h_max:g}" if hit else
                   f"no convergence in {p.h_max_iterations} iterations")
            raise HydroError(f"smoothing length failed for {nbad} particle(s) (ids {ids}...): {why}",
                             parts.ids[bad])
        rows = rows_of(active)
        self._finish(parts, active, x, rows)
        if user_cap:
            s.F[capped] = 0.0
        if p.h_min > 0:                   # H held at h_min: no constraint, no grad-h term
            s.F[active & (parts.h <= p.h_min)] = 0.0
        div, v_sig, c, h = parts.div_v, parts.v_sig, parts.c, parts.h
        if frame is not None:               # physical gradients, speeds and lengths
            div, ddiv = self.physical_div_v(parts, frame), ddiv + p.dim * frame.H_dot
            to_c = frame.a ** (-1.5 * (p.gamma - 1.0))
            v_sig, c, h = v_sig * to_c, c * to_c, h * frame.a
        if cd:
            cullen_dehnen_update(parts.alpha, div, ddiv, shear2, s.R, v_sig, h, dt,
                                 active, rows, p.alpha_min, p.alpha_max, p.viscosity_decay)
        elif p.viscosity == "constant":
            parts.alpha[active] = p.alpha
        else:
            parts.alpha[active] = p.alpha
            balsara(div, s.curl_v, c, h, p.alpha, active, rows, s.alpha_eff)

    def refresh(self, parts, tree, sel):
        """The density sums of the gas sel again, at their present H (the sums of `density`:
        rho = sum_j m_j W(r_ij, H_i), P-SPH's y and P_bar, rho_bar, c, F), after their
        neighbours changed: a star spawned (less mass), gas converted or (de)coupled.  The
        velocity gradients, the viscosity switch and H keep the values of their last pass."""
        s = self.state(parts)
        ia = np.flatnonzero(sel)
        F = s.F[ia]
        x = np.empty(parts.n)
        self._sums(parts, tree, sel, np.inf, parts.vel, parts.acc, x)
        self._finish(parts, sel, x, rows_of(sel))
        s.F[ia] = np.where(F == 0.0, 0.0, s.F[ia])     # capped H: still no grad-h term
        s.x_density[ia] = x[ia]           # their weights now (thermal_energy: y of these weights)

    def _sums(self, parts, tree, sel, tol, vel, acc, x, grads=None):
        """The neighbour sums of the gas sel (H iterated to tol; inf: at the present H) over
        the seen gas: rho, y, F and, given grads = (|curl v|, S:S, d(div v)/dt) (arrays to
        fill, or NO_ARRAY), div v and those, at the weights it puts in x."""
        p = self.p
        s = self.state(parts)
        gradients = grads is not None
        curl, shear2, ddiv = grads if gradients else (NO_ARRAY,) * 3
        self.scheme.weights(parts.mass, parts.A, p.gamma, x)
        supers, group_lo, group_hi, groups = super_groups(tree, sel, SUPER_SIZE)
        solve_h_and_sums(*walk_args(tree)[:7], groups, supers, group_lo, group_hi,
                         n_workers(supers.shape[0]), parts.pos, vel, acc, parts.mass, x,
                         parts.h, sel, self.period, p.dim, self.kid, self.sigma, self.kappa,
                         p.n_ngb, tol, p.h_min, self.h_max, p.h_max_iterations,
                         (parts.rho, s.y, s.F, parts.div_v, curl, shear2, ddiv),
                         gradients, s.h_status, p.viscosity == "cullen-dehnen",
                         parts.neighbour_mask())

    def _finish(self, parts, sel, x, rows):
        """P_bar, rho_bar and c of the gas sel (rows: rows_of(sel)) from its sums (at the
        weights x)."""
        p, s = self.p, self.state(parts)
        self.scheme.finish_density(s.y, parts.rho, x, parts.mass, parts.A, p.gamma, sel, rows,
                                   parts.P_bar, parts.rho_bar, parts.c)

    def physical_div_v(self, parts, frame):
        """div_r v = div_x u + d H (comoving; the module docstring)."""
        return parts.div_v + self.p.dim * frame.H

    def force(self, parts, tree, active, frame=None, heating=None):
        """Hydro accelerations and dA/dt for active particles (after `density`); comoving with
        a frame (module docstring).  heating: an array to receive the active particles' du/dt
        of viscosity and conduction (else the pass keeps it to itself)."""
        p = self.p
        hubble_a2, fac_mu, div = 0.0, 1.0, parts.div_v
        if frame is not None:
            hubble_a2 = frame.a ** 2 * frame.H
            fac_mu = frame.a ** (0.5 * (3.0 * p.gamma - 5.0))
            div = self.physical_div_v(parts, frame)
        s = self.state(parts)
        x = s.x_density
        gas = parts.gas_mask()
        seen = parts.neighbour_mask()
        bins = parts.time_bin[gas]
        track = bool(bins.size) and bool(bins.min() != bins.max())
        with np.errstate(invalid="ignore", divide="ignore"):   # 0/0 for non-gas, never read
            Q = x * parts.P_bar               # x P / y^2 without temporaries
            Q /= s.y
            Q /= s.y
        Z = self.scheme.coupling_weights(Q, p.gamma)
        if p.conductivity > 0:
            u = parts.A * parts.rho_bar ** (p.gamma - 1.0) / (p.gamma - 1.0)
        else:
            u = parts.P_bar                     # not read
        du = np.empty(parts.n) if heating is None else heating
        supers, group_lo, group_hi, groups = super_groups(tree, active, SUPER_SIZE)
        force_pass(*walk_args(tree)[:7], groups, supers, group_lo, group_hi,
                   n_workers(supers.shape[0]), parts.pos,
                   parts.vel, parts.mass, parts.h, x, Q, s.F, parts.rho, parts.c,
                   self.alpha_used(parts), div, parts.time_bin, Z, active, self.period, p.dim,
                   self.kid, self.sigma,
                   u, parts.P_bar, p.conductivity, hubble_a2, fac_mu,
                   parts.acc, du, parts.v_sig, s.R, s.max_ngb_bin,
                   s.min_inactive_bin, s.S, seen, track)
        if not track and bins.size:     # one bin b for all gas: the neighbour bins are b too
            b = bins[0]
            s.max_ngb_bin[active] = b
            s.min_inactive_bin[active] = 127 if np.all(active[gas]) else b
        off = np.flatnonzero(active & ~seen & gas)    # decoupled: no hydro force or heating,
        parts.acc[off] = 0.0                           # neither limits nor is limited
        du[off] = 0.0
        s.max_ngb_bin[off] = 0
        s.min_inactive_bin[off] = 127
        del Z, Q
        # in place over the active rows: no gathered copies
        self.scheme.entropy_rate(du, parts.A, parts.rho_bar, s.y, parts.P_bar, s.S,
                                 p.gamma, active, rows_of(active), parts.dAdt)

    def predict(self, parts, mask, dt):
        """Drift the density-pass state (rho, rho_bar, y, P, c) of the `mask` particles by dt, at
        their entropy of the new time (predicted by the integrator beforehand)."""
        if "y" not in parts.extra:
            return
        self.scheme.predict(mask, rows_of(mask), parts.div_v, dt, parts.A, self.p.gamma,
                            parts.rho, parts.rho_bar, parts.extra["y"], parts.P_bar, parts.c)

    def entropy_rate(self, parts, rows, du):
        """dA/dt of the rows that turns the specific heating rate du (of the comoving sums' units)
        into exactly that thermal energy (the scheme's entropy rate, psph.md §6.2)."""
        s = self.state(parts)
        out = np.empty(len(du))
        self.scheme.entropy_rate(du, parts.A[rows], parts.rho_bar[rows], s.y[rows],
                                 parts.P_bar[rows], s.S[rows], self.p.gamma,
                                 np.ones(len(du), np.bool_), DENSE, out)
        return out

    def entropy_floor(self, parts, mask, u_min):
        """The entropy of u = u_min at the mask particles' rho_bar: (gamma - 1) u_min / rho_bar^(gamma - 1)."""
        g = self.p.gamma
        return self.scheme.entropy_from_u(u_min, parts.rho_bar[mask], g)

    def init_entropy(self, parts, tree, u=None, A=None, tol=1e-6, max_iter=100, **density):
        """Set A (given directly, or from u: for pressure-entropy iterate A <-> rho_bar at fixed H,
        psph.md §6.1) and converge H; returns the number of iterations used.  density: the
        velocity field and frame of the density passes (see `density`)."""
        p = self.p
        active = parts.ptype == 0                      # the gas; other types keep A = 0
        if A is not None:
            parts.A[:] = np.where(active, A, 0.0)
            self.density(parts, tree, active, **density)
            return 0
        if not np.any(active):                         # (no gas: the scheme's fields only)
            parts.A[:] = 0.0
            self.density(parts, tree, active, **density)
            return 0
        parts.A[:] = np.where(active, 1.0, 0.0)
        self.density(parts, tree, active, **density)              # converges H, gives rho (x = m for SPH)
        rho_bar = parts.rho[active]
        parts.A[active] = self.scheme.entropy_from_u(u[active], rho_bar, p.gamma)
        if self.scheme is sph:
            self.density(parts, tree, active, iterate_h=False, **density)
            return 0
        for it in range(1, max_iter + 1):
            self.density(parts, tree, active, iterate_h=False, **density)
            change = float(np.max(np.abs(parts.rho_bar[active] / rho_bar - 1.0)))
            rho_bar = parts.rho_bar[active]
            parts.A[active] = self.scheme.entropy_from_u(u[active], rho_bar, p.gamma)
            if change < tol:
                break
        else:
            raise HydroError(f"entropy from internal energy did not converge in {max_iter} "
                             f"iterations (max |d rho_bar/rho_bar| = {change:.2e} > {tol:g})")
        self.density(parts, tree, active, iterate_h=False, **density)
        return it

    def courant_dt(self, parts, courant, active):
        """dt_i = 2 C H_i / v_sig,i."""
        return 2.0 * courant * parts.h[active] / parts.v_sig[active]

    def thermal_energy(self, parts):
        """E_th = sum m A rho_bar^(gamma-1)/(gamma-1) at the current entropies.

        For pressure-entropy, rho_bar depends on the neighbours' entropies; the density pass used
        the predicted ones (x_density), so the sum is carried to the current A to first order with
        dE/dAt_k = m_k (y_k^(gamma-1)/(gamma-1) + S_k) (see psph.py)."""
        gas = parts.ptype == 0
        if "y" not in parts.extra:
            rb = parts.rho_bar                      # x_density, y, S: not read by sph
            return sph.thermal_energy(parts.mass, parts.A, rb, rb, rb, rb, gas, self.p.gamma)
        s = self.state(parts)
        return self.scheme.thermal_energy(parts.mass, parts.A, parts.rho_bar, s.x_density,
                                          s.y, s.S, gas, self.p.gamma)
