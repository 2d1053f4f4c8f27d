"""Mutation check: deliberate mistakes in a copy of galsph, each of which the test suite must catch.

    python tests/mutants.py                 # every mutant, two at a time (~1 h on 2 cores)
    python tests/mutants.py NAME [NAME ...]  # some of them
    python tests/mutants.py --list
    python tests/mutants.py --every NAME    # every test of its own files that catches it

Each mutant is one text edit (file, original, replacement) applied to a fresh copy of this
checkout's tracked files as they are now in the working tree.  The suite runs on the
copy (`pytest -x`, the tests meant to catch it first, then all of tests/ but the two that
edit source text), with its own numba cache; a mutant is caught when a test fails.  Prints the
table mutant -> first failing test and exits 1 if any mutant survives.  A new physics module adds its mistakes here;
tests/test_mutants.py checks in the default suite that every edit still applies.
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import NamedTuple

ROOT = Path(__file__).resolve().parents[1]


class Mutant(NamedTuple):
    file: str            # relative to the checkout
    old: str             # must occur exactly once in the file
    new: str
    first: tuple         # test files or node ids run first


# tests of the harness and of the cache edit source text, not physics: not counted
IGNORE = ("--ignore=tests/test_mutants.py", "--ignore=tests/test_cache.py")
H, T, P = "tests/test_hydro.py", "tests/test_timestep.py", "tests/test_physics.py"
L = "tests/test_lagrangian.py"
C = "tests/test_comoving.py"
K = "tests/test_coupling.py"
CO = "tests/test_cooling.py"
CI, LI = "tests/test_cosmo_ics.py", "tests/test_linear.py"
SF, W = "tests/test_star_formation.py", "tests/test_winds.py"
D, DA = "tests/test_disk.py", "tests/test_disk_analysis.py"

MUTANTS = {
    "grad-h factor F = 0": Mutant(
        "galsph/hydro/density.py", "return H * dy_dH / (dim * n) / z",
        "return 0.0 * (H * dy_dH / (dim * n) / z)", (L, H)),
    "F's sign flipped in the force": Mutant(
        "galsph/hydro/force.py", "((pr[_X, t] - Fi) * Qi * dWi + (xi - pr[_F, t]) * pr[_Q, t] * dWj)",
        "((pr[_X, t] + Fi) * Qi * dWi + (xi + pr[_F, t]) * pr[_Q, t] * dWj)", (L, H)),
    "P_bar = y^(1/gamma)": Mutant(
        "galsph/hydro/psph.py", "rho_bar[i] = mass[i] * y[i] / x[i]\n    P[i] = y[i] ** gamma",
        "rho_bar[i] = mass[i] * y[i] / x[i]\n    P[i] = y[i] ** (1.0 / gamma)", (L, H)),
    "P-SPH weight x = m A^(1 - 1/gamma)": Mutant(
        "galsph/hydro/psph.py", "x[j] = mass[j] * A[j] ** (1.0 / gamma)",
        "x[j] = mass[j] * A[j] ** (1.0 - 1.0 / gamma)", (L, H)),
    "kernel normalisation +2 % (cubic, 3D)": Mutant(
        "galsph/kernels.py", "40.0 / (7.0 * math.pi), 8.0 / math.pi]",
        "40.0 / (7.0 * math.pi), 8.16 / math.pi]", ("tests/test_kernels.py",)),
    "viscous heating halved": Mutant(
        "galsph/hydro/force.py", "du += 0.5 * pr[_M, t] * Pi * w_ * dWb",
        "du += 0.25 * pr[_M, t] * Pi * w_ * dWb", (L, H)),
    "signal velocity beta 3 -> 2": Mutant(
        "galsph/hydro/force.py", "v = ci + pr[_C, t] - 3.0 * w_", "v = ci + pr[_C, t] - 2.0 * w_", (H,)),
    "conduction runs uphill": Mutant(
        "galsph/hydro/force.py", "(ui - pr[_U, t]) * dWbar[t]", "(pr[_U, t] - ui) * dWbar[t]", (L, H)),
    "pair force not antisymmetric (Q_i twice)": Mutant(
        "galsph/hydro/force.py", "(xi - pr[_F, t]) * pr[_Q, t] * dWj",
        "(xi - pr[_F, t]) * Qi * dWj", (L, H)),
    "P-SPH entropy rate without S_k": Mutant(
        "galsph/hydro/psph.py", "dAt = du[i] / (P[i] / y[i] / (gamma - 1.0) + S[i])",
        "dAt = du[i] / (P[i] / y[i] / (gamma - 1.0))", (L, H)),
    "P-SPH coupling weights Z = 0 (no S_k in the entropy rate)": Mutant(
        "galsph/hydro/psph.py", "    return Q\n", "    return np.zeros_like(Q)\n", (L, H)),
    "P-SPH u -> A with rho_bar^gamma": Mutant(
        "galsph/hydro/psph.py", "return (gamma - 1.0) * u / rho_bar ** (gamma - 1.0)",
        "return (gamma - 1.0) * u / rho_bar ** gamma", (H,)),
    "prediction expands a compression": Mutant(
        "galsph/hydro/psph.py", "f = math.exp(min(max(-div_v[i] * dt, -2.0), 2.0))",
        "f = math.exp(min(max(div_v[i] * dt, -2.0), 2.0))", (H,)),
    "grad-h term kept at h_min": Mutant(
        "galsph/hydro/__init__.py", "s.F[active & (parts.h <= p.h_min)] = 0.0", "pass",
        (L,)),
    "CD10 decay twice as slow": Mutant(
        "galsph/hydro/viscosity.py", "math.exp(-2.0 * decay_length * vs * dt_i / H)",
        "math.exp(-1.0 * decay_length * vs * dt_i / H)", (H,)),
    "Balsara factor ignores the curl": Mutant(
        "galsph/hydro/viscosity.py", "ad / (ad + curl_v[i] + 1e-4 * c[i] / h[i])",
        "ad / (ad + 1e-4 * c[i] / h[i])", (H,)),
    "Courant step without its factor 2": Mutant(
        "galsph/hydro/__init__.py", "return 2.0 * courant * parts.h[active] / parts.v_sig[active]",
        "return courant * parts.h[active] / parts.v_sig[active]", (H,)),
    "a step grows off its grid (aligned_bin one bin too coarse)": Mutant(
        "galsph/timestep.py", "((ti_now & -ti_now).bit_length() - 1), 0)",
        "((ti_now & -ti_now).bit_length()), 0)", (T,)),
    "limiter allows 8x (delta 2 -> 3)": Mutant(
        "galsph/timestep.py", "LIMITER_DELTA = 2 ", "LIMITER_DELTA = 3 ", (T,)),
    "limiter: a group's own scan takes neighbours that are not gas": Mutant(
        "galsph/timestep.py", "if j == i or not gas[j]:", "if j == i:", (T,)),
    "limiter: the scan stops at the first neighbour, whatever its bin": Mutant(
        "galsph/timestep.py", "                                if bmax == top:     # (uniform",
        "                                if bmax >= 0:     # (uniform", (T,)),
    "selection: the rows of a sparse mask without its first": Mutant(
        "galsph/selection.py", "    return np.flatnonzero(mask)\n", "    return np.flatnonzero(mask)[1:]\n",
        ("tests/test_selection.py", H)),
    "limiter ignores neighbours active together": Mutant(
        "galsph/integrator.py", "self._limit_active_neighbours(active, active[b > old])", "pass",
        (T,)),
    "PM step closed with the mesh force of its start": Mutant(
        "galsph/integrator.py",
        "            self._long_range()                  # the closing PM kick takes the new force\n"
        "            self._pm_close()\n",
        "            self._pm_close()\n            self._long_range()\n", ("tests/test_cosmo_ics.py",)),
    "wake-up: opening kick from the old half-kicked state": Mutant(
        "galsph/integrator.py", "vel_full[i, k] = _kicked(vel[i, k], i, k,",
        "vel_full[i, k] = _kicked(vel_full[i, k], i, k,", (T,)),
    "gravity softening support halved": Mutant(
        "galsph/gravity.py", "    if r >= h:\n        rinv = 1.0 / r\n",
        "    h = 0.5 * h\n    if r >= h:\n        rinv = 1.0 / r\n", ("tests/test_gravity.py",)),
    "gravity: far leaves within half a softening summed unsoftened": Mutant(
        "galsph/gravity.py", "    beyond = gap2 > hmax * hmax\n",
        "    beyond = gap2 > 0.25 * hmax * hmax\n", ("tests/test_gravity.py",)),
    "gravity: quadrupole force term of the float32 node sum with the wrong sign": Mutant(
        "galsph/gravity.py", "        ax += f * dx + qx * r5\n        ay += f * dy + qy * r5\n",
        "        ax += f * dx - qx * r5\n        ay += f * dy - qy * r5\n",
        ("tests/test_gravity.py",)),
    "gravity: super-group frontier without the nodes a group might accept": Mutant(
        "galsph/gravity.py", "n_front += rest & (leaf | hope)", "n_front += rest & leaf",
        ("tests/test_gravity.py",)),
    "gravity: shared nodes summed about the group's centre, not the super-group's": Mutant(
        "galsph/gravity.py", "_nodes_sum(bs32, np.float32(xi - sx)", "_nodes_sum(bs32, np.float32(xi - cx)",
        ("tests/test_gravity.py",)),
    "gravity: super-groups holding a single walk group skipped": Mutant(
        "galsph/tree.py", "keep = group_hi > group_lo\n", "keep = group_hi > group_lo + 1\n",
        ("tests/test_gravity.py",)),
    "cosmology: z = 1/a instead of 1/a - 1": Mutant(
        "physics/cosmology.py", "np.exp(-np.asarray(x, dtype=float)) - 1.0",
        "np.exp(-np.asarray(x, dtype=float))", ("tests/test_cosmology.py",)),
    "cosmology: table slopes of the wrong power": Mutant(
        "physics/cosmology.py", "self.dK[r] = 1.0 / (np.exp(p * grid) * Hx)",
        "self.dK[r] = 1.0 / (np.exp((p + 1) * grid) * Hx)", ("tests/test_cosmology.py",)),
    "comoving: no Hubble flow in the pair speed": Mutant(
        "galsph/hydro/force.py", "dvz * dz + hubble_a2 * r2) * rinv", "dvz * dz) * rinv", (C,)),
    "comoving: pair speed without fac_mu": Mutant(
        "galsph/hydro/__init__.py", "fac_mu = frame.a ** (0.5 * (3.0 * p.gamma - 5.0))",
        "fac_mu = 1.0", (C,)),
    "comoving: entropy kicked with ∫dt/a^4 (SWIFT's P-SPH)": Mutant(
        "galsph/timestep.py", "0.5 * (3.0 * gamma - 1.0), -1.0)", "0.5 * (3.0 * gamma + 3.0), -1.0)",
        (C,)),
    "comoving: hydro kick ∫dt/a^(3 gamma - 2)": Mutant(
        "galsph/timestep.py", "3.0 * (gamma - 1.0), 0.5", "3.0 * gamma - 2.0, 0.5", (C,)),
    "comoving: drift ∫dt/a": Mutant(
        "galsph/timestep.py", "return (0.0, 2.0, 1.0,", "return (0.0, 1.0, 1.0,", (C,)),
    "comoving: gravity kick ∫dt": Mutant(
        "galsph/timestep.py", "return (0.0, 2.0, 1.0,", "return (0.0, 2.0, 0.0,", (C,)),
    "comoving: snapshot u without a^-3 on rho_bar": Mutant(
        "galsph/io/snapshot.py", "u = parts.rho_bar[idx] / ctx[\"a\"] ** 3",
        "u = parts.rho_bar[idx] * 1.0", (C,)),
    "comoving: IC u taken as comoving": Mutant(
        "galsph/integrator.py", "values = values * self._u_factor()", "pass", (C,)),
    "decoupled: seen by the neighbours' force pass": Mutant(
        "galsph/hydro/__init__.py", "s.min_inactive_bin, s.S, seen, track)",
        "s.min_inactive_bin, s.S, gas, track)", (K,)),
    "decoupled: its hydro acceleration kept": Mutant(
        "galsph/hydro/__init__.py", "parts.acc[off] = 0.0", "pass", (K,)),
    "decoupled: no self term in its own density": Mutant(
        "galsph/hydro/density.py", "            lx[row, m] = 0.0\n        m += 1",
        "            lx[row, m] = 0.0", (K,)),
    "neighbour boxes skipped by H_i alone in the symmetric scans": Mutant(
        "galsph/tree.py", "if g2 >= R2 and (not symmetric or g2 >= lb[l, 6]):", "if g2 >= R2:",
        ("tests/test_tree.py", H)),
    "force pass: a group's candidate boxes taken by its H alone": Mutant(
        "galsph/tree.py", "if exact and g2 >= R * R and g2 >= lb[b, 6]:", "if exact and g2 >= R * R:",
        (H,)),
    "force pass: a super-group's search radius from its first half": Mutant(
        "galsph/hydro/force.py", "for i in range(tstart[sup], tstart[sup] + tcount[sup]):",
        "for i in range(tstart[sup], tstart[sup] + tcount[sup] // 2):", (H,)),
    "threads: take returns the counter after its increment (item 0 never taken)": Mutant(
        "galsph/threads.py", "return _fetch_add(counter, 1)", "return _fetch_add(counter, 1) + 1",
        ("tests/test_threads.py", H)),
    "density pass: the last super-group left to no thread": Mutant(
        "galsph/hydro/density.py", "            if si >= supers.shape[0]:",
        "            if si >= supers.shape[0] - 1:", (H,)),
    "density pass: a super-group's walk without the groups' 5 % margin": Mutant(
        "galsph/hydro/density.py", "sup, 1.05 * sradius, NOT_SYMMETRIC, period,",
        "sup, sradius, NOT_SYMMETRIC, period,", (H,)),
    "h bisection brackets carried over from the previous group of a thread": Mutant(
        "galsph/hydro/density.py", "                hi_b[i - s] = np.inf\n", "", (H,)),
    "periodic box gap without the minimum image": Mutant(
        "galsph/tree.py", "if L > 0.0 and dc > 0.5 * L:", "if L > 0.0 and dc > L:",
        ("tests/test_tree.py", H)),
    "neighbour box gap measured from its low side on x": Mutant(
        "galsph/tree.py", "gx = max(lb[l, 0] - xi, 0.0, xi - lb[l, 3])",
        "gx = max(lb[l, 0] - xi, 0.0, xi - lb[l, 0])", ("tests/test_tree.py", H)),
    "re-sort leaves the last moved row out of its span": Mutant(
        "galsph/particles.py", "lo, hi = int(moved[0]), int(moved[-1]) + 1",
        "lo, hi = int(moved[0]), int(moved[-1])", ("tests/test_tree.py",)),
    "external acceleration dropped from the closing kick": Mutant(
        "galsph/integrator.py", "acc_ext,\n                            fe, g, False, ext)",
        "acc_ext,\n                            fe, g, False, False)", (T, P)),
    "Hernquist field with (r + a)^3": Mutant(
        "physics/potentials.py", "f = -GM / (r * (r + a) ** 2)", "f = -GM / (r * (r + a) ** 3)",
        (P,)),
    "cooling: alpha_H+ with T^-0.6 for T^-1/2": Mutant(
        "physics/cooling.py", "tab[:, A_HP] = 8.4e-11 / np.sqrt(T)",
        "tab[:, A_HP] = 8.4e-11 * T ** -0.6", (CO,)),
    "cooling: H0 excitation e^(-11834.8/T)": Mutant(
        "physics/cooling.py", "7.5e-19 * np.exp(-118348.0 / T)", "7.5e-19 * np.exp(-11834.8 / T)",
        (CO,)),
    "cooling: free-free with 2 n_He++": Mutant(
        "physics/cooling.py", "(nHp + nHep + 4.0 * nHepp)", "(nHp + nHep + 2.0 * nHepp)", (CO,)),
    "cooling: free-free prefactor x1.1": Mutant(
        "physics/cooling.py", "tab[:, L_FF] = 1.42e-27 *", "tab[:, L_FF] = 1.562e-27 *", (CO,)),
    "cooling: Compton (1+z)^3": Mutant(
        "physics/cooling.py", "COMPTON * (1.0 + z) ** 4", "COMPTON * (1.0 + z) ** 3", (CO,)),
    "cooling: Compton against T_CMB0, not T_CMB(z)": Mutant(
        "physics/cooling.py", "(T - T_CMB0 * (1.0 + z))", "(T - T_CMB0)", (CO,)),
    "cooling: photo-heating cools": Mutant(
        "physics/cooling.py", "return lam - heat, ne, nH0", "return lam + heat, ne, nH0", (CO,)),
    "cooling: n_H = rho / m_H (no X_H)": Mutant(
        "physics/cooling.py", "return X_H * np.asarray(rho", "return np.asarray(rho", (CO,)),
    "cooling: code density with h, not h^2": Mutant(
        "physics/cooling.py", "self.h ** 2 / M_H", "self.h / M_H", (CO, C)),
    "cooling: SDIRK extrapolation 1/g": Mutant(
        "physics/cooling.py", "us = u0 + (1.0 - SDIRK) / SDIRK * (v1 - u0)",
        "us = u0 + 1.0 / SDIRK * (v1 - u0)", (CO,)),
    "cooling: Rahmati exponent 1.46": Mutant(
        "physics/cooling.py", "x ** 1.64", "x ** 1.46", (CO,)),
    "cooling: UVB at log10(z + 2)": Mutant(
        "physics/cooling.py", "lz = math.log10(1.0 + z)", "lz = math.log10(z + 2.0)", (CO,)),
    "cooling: rate solved from u, not u_begin": Mutant(
        "physics/cooling.py", "u0 = ctx.u_begin(g)", "u0 = ctx.u(g)",
        (CO, "tests/test_restart.py")),
    "cooling: metal lines below 1e4 K": Mutant(
        "physics/cooling.py", "hot = logT > 4.0", "hot = logT > 3.0", (CO,)),
    "cooling: rate (u - u0) * dt": Mutant(
        "physics/cooling.py", "(u - u0) / np.where(pos, dt, 1.0)",
        "(u - u0) * np.where(pos, dt, 1.0)", (CO,)),
    "module rates: opening half solved over the whole step": Mutant(
        "galsph/integrator.py", "t0 + 0.5 * self.timeline.dt(p.time_bin[sel])",
        "t0 + self.timeline.dt(p.time_bin[sel])", (CO, K)),
    "SH03: x = 1 + 1/(2y) + sqrt(...)": Mutant(
        "physics/star_formation.py", "1.0 + 1.0 / (2.0 * y) - np.sqrt(", "1.0 + 1.0 / (2.0 * y) + np.sqrt(",
        (SF,)),
    "SH03: A_evp exponent -0.4": Mutant(
        "physics/star_formation.py", "A_evp = A0 * q ** -0.8", "A_evp = A0 * q ** -0.4", (SF,)),
    "SH03: t_* without the sqrt": Mutant(
        "physics/star_formation.py", "t_star = t0 / np.sqrt(q)", "t_star = t0 / q", (SF,)),
    "SH03: SFR without (1 - beta)": Mutant(
        "physics/star_formation.py", "sfr[sf] = (1.0 - self.beta) * x *", "sfr[sf] = x *", (SF,)),
    "SH03: threshold with x_th/(1 - x_th)": Mutant(
        "physics/star_formation.py", "x_th / (1.0 - x_th) ** 2 *", "x_th / (1.0 - x_th) *", (SF,)),
    "SH03: t_0* in Gyr/h off by h": Mutant(
        "physics/star_formation.py", "return units.UNIT_TIME_CGS / self.h     # s per code time unit",
        "return units.UNIT_TIME_CGS * self.h     # s per code time unit", (SF,)),
    "star formation: p = f (not m/m_* f)": Mutant(
        "physics/star_formation.py", "p = m / self.m_star * f", "p = f", (SF,)),
    "star formation: t_ff with 16 G": Mutant(
        "physics/star_formation.py", "np.sqrt(3.0 * np.pi / (32.0 * self.G * rho[sf]))",
        "np.sqrt(3.0 * np.pi / (16.0 * self.G * rho[sf]))", (SF,)),
    "star formation: Jeans floor with H, not H^2": Mutant(
        "physics/star_formation.py", "self.G * ctx.support(rows) ** 2 * ctx.rho(rows)",
        "self.G * ctx.support(rows) * ctx.rho(rows)", (SF,)),
    "star formation: the parent's rate not rescaled": Mutant(
        "physics/star_formation.py", "ctx.own(name)[parents] *= left", "ctx.own(name)[parents] *= 1.0",
        (SF,)),
    "events: a star keeps its u in the energy": Mutant(
        "galsph/integrator.py", "self.e_closed[k] -= float(np.sum(mass[g] * ctx.u(rows[g])))",
        "self.e_closed[k] -= 0.0", (SF,)),
    "events: neighbours' sums not recomputed": Mutant(
        "galsph/integrator.py", "            self.hydro.refresh(p, self.tree, near)",
        "            pass", (K,)),
    "events: recoupling wakes no one": Mutant(
        "galsph/integrator.py", "if back and self.individual and self.limiter and self.ti < ts.TICKS:",
        "if False:", (K,)),
    "events: a kick's energy not counted": Mutant(
        "galsph/integrator.py", "            self.e_closed[k] += 0.5 * float(", "            self.e_closed[k] += 0.0 * float(",
        (W,)),
    "winds: v_w without 1/eta": Mutant(
        "physics/winds.py", "/ ((1.0 - beta) * eta))", "/ (1.0 - beta))", (W,)),
    "winds: p_w = 1 - (1 - f)^(1/eta)": Mutant(
        "physics/winds.py", "return -np.expm1(eta * np.log1p(", "return -np.expm1(1.0 / eta * np.log1p(",
        (W,)),
    "winds: polar along v, not g x v": Mutant(
        "physics/winds.py", "c = np.cross(g, v)", "c = v.copy()", (W,)),
    "winds: recouple when denser than the limit": Mutant(
        "physics/winds.py", "(ctx.rho(off) < self.rho_back)", "(ctx.rho(off) > self.rho_back)",
        (W,)),
    "winds: free travel in kpc, not kpc/h": Mutant(
        "physics/winds.py", "self.length = free_travel_length * self.h",
        "self.length = free_travel_length / self.h", (W,)),
    "winds: launched not decoupled": Mutant(
        "physics/winds.py", "        ctx.decouple(g)\n", "", (W,)),
    "ICs: psi1 = -i k delta / k^2": Mutant(
        "ics/cosmological.py", "psi1 = [1j * k * delta_k / k2 for k in ks]",
        "psi1 = [-1j * k * delta_k / k2 for k in ks]", (CI,)),
    "ICs: psi2 with the sign of psi1": Mutant(
        "ics/cosmological.py", "psi2 = [-1j * k * S_k / k2 for k in ks]",
        "psi2 = [1j * k * S_k / k2 for k in ks]", (CI,)),
    "ICs: velocities without f1": Mutant(
        "ics/cosmological.py", "vel = aH * f1 * D1 * f1g", "vel = aH * D1 * f1g", (CI,)),
    "ICs: D2 divided by D1(1), not D1(1)^2": Mutant(
        "ics/cosmological.py", "float(growth.D2(a)) / D0 ** 2", "float(growth.D2(a)) / D0",
        (CI,)),
    "ICs: delta_k with a (2 pi)^3 in the variance": Mutant(
        "ics/cosmological.py", "np.sqrt(P / L ** 3)", "np.sqrt(P / L ** 3 / (2 * np.pi) ** 3)",
        (CI,)),
    "ICs: k passed to P(k) in h/kpc": Mutant(
        "ics/cosmological.py", "P = power(kmag * 1e3) * 1e9", "P = power(kmag) * 1e9", (CI,)),
    "ICs: gas offset the dark matter's way": Mutant(
        "ics/cosmological.py", "shift, omega = -0.5 * (om - ob) / om * spacing, ob",
        "shift, omega = 0.5 * (om - ob) / om * spacing, ob", (CI,)),
    "growth: D2 started at +3/7 a^2": Mutant(
        "physics/linear.py", "[d1, d1p, -3.0 / 7.0 * d1 ** 2, -6.0 / 7.0 * d1 * d1p]",
        "[d1, d1p, 3.0 / 7.0 * d1 ** 2, 6.0 / 7.0 * d1 * d1p]", (LI,)),
    "growth: D2 source +D1^2": Mutant(
        "physics/linear.py", "1.5 * om * (d2 - d1 * d1)", "1.5 * om * (d2 + d1 * d1)", (LI,)),
    "growth: dlnE/dx without radiation's 4": Mutant(
        "physics/linear.py", "dlnE = -(4.0 * Or / a ** 4", "dlnE = -(3.0 * Or / a ** 4", (LI,)),
    "Eisenstein-Hu: Theta instead of Theta^2": Mutant(
        "physics/linear.py", "q = k * theta ** 2 / gamma_eff", "q = k * theta / gamma_eff",
        (LI,)),
    "power spectrum: CIC window kept": Mutant(
        "galsph/analysis.py", "    return delta_k / w\n", "    return delta_k\n", (CI,)),
    "SO radius: rho_crit(z) without Omega_Lambda": Mutant(
        "galsph/analysis.py", "(om + (1.0 - om - ol) * a + ol * a ** 3) / om",
        "(om + (1.0 - om - ol) * a) / om", ("tests/test_halos.py",)),
    "disk ICs: Hernquist matching b = A(c)/c^2": Mutant(
        "ics/disks.py", "b = 2.0 * A / c ** 2", "b = A / c ** 2", (D,)),
    "corona: u = P/rho (no gamma - 1)": Mutant(
        "ics/disks.py", "P / (rho0 * shape)) / (gamma - 1.0)", "P / (rho0 * shape))", (D,)),
    "corona: its own mass left out of M(<r)": Mutant(
        "ics/disks.py", "(M_in(r_grid) + M_corona)", "(M_in(r_grid) + 0.0 * M_corona)", (D,)),
    "corona: beta exponent -beta/2": Mutant(
        "ics/disks.py", "** (-1.5 * params[\"corona_beta\"])", "** (-0.5 * params[\"corona_beta\"])", (D,)),
    "corona: starting H from the profile's shape, not its density": Mutant(
        "ics/disks.py", "rho0 * _beta_density(r[keep], params), u", "_beta_density(r[keep], params), u",
        (D,)),
    "cooling: decoupled winds held to the cooling timestep": Mutant(
        "physics/cooling.py", "self._gas(ctx, rows)) & ~ctx.decoupled(rows)", "self._gas(ctx, rows))",
        (W,)),
    "disk maps: the edge-on map not turned to [z, x]": Mutant(
        "galsph/analysis.py", 'np.asarray(img).T if view == "edge"', 'np.asarray(img).T if view == "face"',
        (DA,)),
    "plane fluxes: the slab's thickness left out": Mutant(
        "galsph/analysis.py", "np.abs(vz[slab & up]))) / thickness", "np.abs(vz[slab & up])))", (DA,)),
    "disk profiles: v_phi with the wrong sign of x v_y - y v_x": Mutant(
        "galsph/analysis.py", "vphi = (x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0]) / R",
        "vphi = (x[:, 1] * v[:, 0] - x[:, 0] * v[:, 1]) / R", (DA,)),
    "SFH: comoving formation times read as code times": Mutant(
        "galsph/analysis.py", "if ds.cosmological_simulation else", "if False else", (DA,)),
    "compile helper: the force pass primed with other types than the run's": Mutant(
        "galsph/warm.py", "    gas = integ.gas\n", "    gas = integ.gas.astype(np.uint8)\n",
        ("tests/test_warm.py",)),
}


def apply(mutant: Mutant, root: Path) -> None:
    """Apply the edit in the tree at root; ValueError if the original is not there exactly once."""
    path = root / mutant.file
    text = path.read_text()
    if text.count(mutant.old) != 1:
        raise ValueError(f"{mutant.file}: {mutant.old!r} occurs {text.count(mutant.old)} times")
    path.write_text(text.replace(mutant.old, mutant.new))


def checkout_files() -> list[str]:
    """The tracked files (as they are in the working tree; untracked work in progress is left
    out, so that its tests cannot be what catches a mutant)."""
    out = subprocess.run(["git", "ls-files", "--cached"], cwd=ROOT, capture_output=True,
                         text=True, check=True).stdout
    return [f for f in out.splitlines() if (ROOT / f).is_file()]


def _pytest(cmd, cwd, env, timeout):
    """Run pytest in its own process group; on a timeout the whole group (the runs it started
    too) is killed.  Returns the CompletedProcess, or None on a timeout."""
    proc = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    RUNNING.add(proc)
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        _kill(proc)
        return None
    finally:
        RUNNING.discard(proc)
    return subprocess.CompletedProcess(cmd, proc.returncode, out)


RUNNING: set = set()          # pytest processes of the mutants being run


def _kill(proc):
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait()


def make_copy(dst: Path, files: list[str]) -> None:
    """The checkout's files under dst, importable as galsph (with galsph.ics, galsph.physics)."""
    for f in files:
        (dst / f).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / f, dst / f)
    for sub in ("ics", "physics"):
        (dst / "galsph" / sub).symlink_to(Path("..") / sub)


def run_mutant(name: str, work: Path, files: list[str], timeout: float,
               every: bool = False) -> tuple[str, str, float]:
    """(verdict, first failing test or note, seconds) for one mutant; every: run only the
    mutant's own tests, to the end, and name all that fail.  A catch outside the mutant's own
    tests is marked "(suite)": check that it is not a failure of its own."""
    mutant = MUTANTS[name]
    copy = work / f"{list(MUTANTS).index(name):02d}_{re.sub(r'[^A-Za-z0-9]+', '_', name)}"
    make_copy(copy, files)
    apply(mutant, copy)
    env = dict(os.environ, PYTHONPATH=str(copy), GALSPH_CACHE_DIR=str(work / "cache"),
               NUMBA_NUM_THREADS="1")
    t0 = time.time()
    stages = [mutant.first] if every else [mutant.first, ("tests",)]   # pytest would merge them
    for tests in stages:
        cmd = [sys.executable, "-m", "pytest", *([] if every else ["-x"]), "-q", "-p",
               "no:cacheprovider", "-rfE", *IGNORE, *tests]
        res = _pytest(cmd, copy, env, timeout)
        if res is None:
            return "timeout", f"{' '.join(tests)} not done in {timeout:.0f} s", time.time() - t0
        failed = re.findall(r"^(?:FAILED|ERROR) (\S+)", res.stdout, re.M)
        if res.returncode == 1 and failed:
            shutil.rmtree(copy, ignore_errors=True)
            what = ", ".join(failed) if every else failed[0]
            return "caught", what + (" (suite)" if tests is stages[-1] and not every and
                                     len(stages) > 1 else ""), time.time() - t0
        if res.returncode != 0:
            return "error", f"pytest exit {res.returncode}: " + res.stdout.strip()[-300:], \
                time.time() - t0
    return "SURVIVED", "every test passed", time.time() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", help="mutants to run (default: all)")
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    ap.add_argument("--jobs", type=int, default=2, help="mutants run at the same time")
    ap.add_argument("--timeout", type=float, default=3600.0, help="seconds per mutant")
    ap.add_argument("--every", action="store_true",
                    help="run each mutant's own tests to the end and list every failing one")
    args = ap.parse_args(argv)
    if args.list:
        for name, m in MUTANTS.items():
            print(f"{name}: {m.file}")
        return 0
    unknown = [n for n in args.names if n not in MUTANTS]
    if unknown:
        print(f"mutants.py: unknown mutant(s) {unknown}; --list shows them", file=sys.stderr)
        return 2
    names = args.names or list(MUTANTS)
    files = checkout_files()
    with tempfile.TemporaryDirectory(prefix="galsph-mutants-") as tmp:
        work = Path(tmp)
        pool = ThreadPoolExecutor(args.jobs)
        jobs = {n: pool.submit(run_mutant, n, work, files, args.timeout, args.every)
                for n in names}
        rows = []
        try:
            for n, job in jobs.items():
                verdict, what, wall = job.result()
                rows.append((n, verdict, what, wall))
                print(f"{verdict:9s} {wall:6.0f} s  {n}  <-  {what}", flush=True)
        except KeyboardInterrupt:
            pool.shutdown(wait=False, cancel_futures=True)
            for proc in list(RUNNING):
                _kill(proc)
            pool.shutdown(wait=True)
            print("mutants.py: interrupted", file=sys.stderr)
            return 130
        pool.shutdown()
    print("\n| mutant | file | caught by |\n|---|---|---|")
    for n, verdict, what, _ in rows:
        print(f"| {n} | `{MUTANTS[n].file}` | {what if verdict == 'caught' else '**' + verdict + '**: ' + what} |")
    return 0 if all(r[1] == "caught" for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
