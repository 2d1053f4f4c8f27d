"""Initial conditions from an HDF5 file: a galsph snapshot or a GADGET/GIZMO IC file of another
tool (`[ics] problem = "file"`, and `galsph run RUNDIR --from-snapshot FILE`).

The thermal state is the entropy A when the file is a galsph snapshot of the configured scheme
(bit-compatible), else the internal energy u (converted to A by the run, iterating for
pressure-entropy); `thermal` forces one.  Comoving runs read GADGET's conventions
(galaxy_physics.md §A.7): comoving positions, velocities sqrt(a) dx/dt (returned as peculiar
velocities, as every IC generator gives them), physical InternalEnergy and Entropy, positions
wrapped into the periodic box (IC generators leave some just outside).  Lengths are in kpc/h,
or in the file's UnitLength_In_CGS, or in Mpc/h when the file's BoxSize is the run's box in Mpc/h
(MUSIC, monofonIC).  Comoving gas without InternalEnergy (MUSIC, monofonIC) gets T_initial, as
GADGET's InitGasTemp; `add_gas` makes gas of a dark-matter-only file.  Missing smoothing lengths
are estimated from the distance to the N_ngb-th nearest neighbour (the support radius of a
uniform kernel count).  A snapshot in several files is read whole (io/snapshot.py).  The datasets of the run's module fields (a galsph snapshot's, e.g. a star's age) are read back.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from galsph.config import REQUIRED, Key, toml_repr
from galsph.io.snapshot import read_snapshot
from galsph.particles import Particles

FILE_SCHEMA = {
    "problem": Key("str", "file"),
    "path": Key("str", REQUIRED, help="HDF5 file, relative to the run directory"),
    "thermal": Key("str", "auto", choices=("auto", "entropy", "internal_energy"),
                   help="auto: Entropy for a galsph file of the same scheme, else InternalEnergy"),
    "add_gas": Key("bool", False,
                   help="comoving, dark matter only: split each dark-matter particle into gas "
                        "(Omega_b/Omega0 of its mass) and dark matter, half a mean spacing "
                        "apart, keeping their centre of mass"),
    "T_initial": Key("float", 0.0, min=0.0,
                     help="K, temperature of gas the file gives no energy for (added gas, or "
                          "a comoving file without InternalEnergy; 0: the CMB-coupled estimate)"),
}


class ICFileError(ValueError):
    """Bad IC file: the message names the file (reported as is, exit code 2)."""


def _estimate_h(pos, dim, n_ngb, period):
    """Support radius enclosing n_ngb neighbours (the particle itself included)."""
    x = pos[:, :dim]
    box = None
    if np.all(period[:dim] > 0):
        x = np.mod(x, period[:dim])
        box = period[:dim]
    k = int(min(max(round(n_ngb), 2), len(x)))
    from scipy.spatial import cKDTree       # here: every run imports this registry entry
    d, _ = cKDTree(x, boxsize=box).query(x, k=k)
    return 1.0001 * d[:, -1]


def _length_scale(path, hdr, file_box, box, dim, ctx):
    """kpc/h per length unit of the file: its UnitLength_In_CGS where written (galsph, GADGET
    with units), else 1000 for a periodic file whose BoxSize is the run's box in Mpc/h (MUSIC
    and monofonIC write Mpc/h and no unit), else 1."""
    from galsph.units import UNIT_LENGTH_CGS
    unit = hdr.get("UnitLength_In_CGS", hdr.get("UnitLength_in_cm"))
    if unit:
        return float(unit) / UNIT_LENGTH_CGS
    if ctx.get("periodic") and np.any(file_box > 0):
        used = file_box[:dim].max()
        if np.isclose(used * 1000.0, np.max(box[:dim]), rtol=1e-9, atol=0):
            return 1000.0
    return 1.0


def make_file(params, ctx):
    path = Path(params["path"])
    if not path.is_absolute():
        path = Path(ctx.get("rundir", ".")) / path
    try:
        what = None if path.is_file() else "is a directory" if path.is_dir() else "no such file"
    except OSError as exc:                      # a name too long, no permission
        what = f"cannot be read ({exc.strerror})"
    if what is not None:                        # reported as [ics] of the config file
        raise ValueError(f"path = {toml_repr(params['path'])}: {what} ({path}); must be an "
                         "HDF5 IC file, relative to the run directory or absolute")
    try:
        parts, hdr = read_snapshot(path, ctx.get("module_fields", ()))
    except OSError as exc:
        raise ICFileError(f"{path}: not a readable HDF5 file ({exc.__class__.__name__})") from None
    except ValueError as exc:
        raise ICFileError(str(exc)) from None
    dim, box = ctx["dim"], np.asarray(ctx["box"])
    file_box = np.asarray(hdr["BoxSizeXYZ"], dtype=np.float64)
    scale = _length_scale(path, hdr, file_box, box, dim, ctx)
    if scale != 1.0:                            # a file in Mpc/h (MUSIC, monofonIC)
        parts.pos *= scale
        parts.h *= scale
        parts.rho /= scale ** 3
        file_box = file_box * scale
    if ctx.get("periodic") and np.any(file_box > 0):
        used = file_box[:dim] if np.any(file_box[dim:] == 0) else np.full(dim, file_box.max())
        if not np.allclose(used, box[:dim], rtol=1e-9, atol=0):
            raise ICFileError(f"{path}: box {used.tolist()} differs from [simulation] box_size "
                              f"= {box[:dim].tolist()}")
    if ctx.get("comoving") and ctx.get("periodic"):     # GADGET wraps comoving ICs
        parts.pos[:, :dim] = np.mod(parts.pos[:, :dim], box[:dim])
        parts.pos[:, :dim] = np.where(parts.pos[:, :dim] >= box[:dim], 0.0, parts.pos[:, :dim])
    if ctx.get("comoving"):     # GADGET's sqrt(a) dx/dt -> the peculiar velocity sqrt(a) u
        file_a = float(hdr.get("Time", 0.0))
        if int(hdr.get("ComovingIntegrationOn", 1)) == 1 and file_a > 0 and \
                not np.isclose(file_a, ctx["a_begin"], rtol=1e-9, atol=0):
            raise ICFileError(f"{path}: Time = {file_a:.9g} (a scale factor) differs from the "
                              f"run's start a = {ctx['a_begin']:.9g} ([cosmology] a_begin/z_begin)")
        if hdr.get("VelocityConvention", "sqrt(a) dx/dt") == "sqrt(a) dx/dt":
            parts.vel *= np.sqrt(ctx["a_begin"])
    elif int(hdr.get("ComovingIntegrationOn", 0)) == 1:
        raise ICFileError(f"{path}: a comoving snapshot (ComovingIntegrationOn = 1); the run "
                          "needs [cosmology] on = true")
    if params["add_gas"]:
        parts = _split_gas(parts, path, params, ctx)
    gas = parts.ptype == 0
    have = set(hdr["present"].get(0, []))
    cold = ctx.get("comoving") and gas.any() and not ({"InternalEnergy", "Entropy"} & have)
    if cold and not params["add_gas"]:          # MUSIC, monofonIC: GADGET's InitGasTemp
        parts.extra["u"] = np.where(gas, _u_initial(params, ctx), 0.0)
    if params["add_gas"] or cold:
        have.add("InternalEnergy")
    elif params["T_initial"] > 0:
        raise ValueError("T_initial: sets the temperature of gas that the file gives no "
                         "energy for (add_gas = true, or a comoving file without "
                         "InternalEnergy)")
    if gas.any():
        if "Density" in have and np.any(parts.rho[gas] <= 0):
            bad = gas & (parts.rho <= 0)
            raise ICFileError(f"{path}: non-positive Density for {int(bad.sum())} particle(s) "
                              f"(ids {parts.ids[bad][:5].tolist()})")
        same_scheme = hdr.get("Code") == "galsph" and hdr.get("SPHScheme") == ctx.get("scheme")
        choice = params["thermal"]
        if choice == "auto":
            choice = ("entropy" if "Entropy" in have and (same_scheme or "u" not in parts.extra)
                      else "internal_energy")
        if choice == "entropy" and "Entropy" not in have:
            raise ICFileError(f"{path}: missing dataset PartType0/Entropy ([ics] thermal = "
                              '"entropy")')
        if choice == "internal_energy" and "u" not in parts.extra:
            raise ICFileError(f"{path}: missing dataset PartType0/InternalEnergy (gas needs "
                              "InternalEnergy or Entropy)")
        thermal = ("A", parts.A.copy()) if choice == "entropy" else ("u", parts.extra["u"])
        parts.extra.pop("u", None)
        finite = np.all(np.isfinite(parts.pos[gas]))       # else check_particles reports it
        if finite and ("SmoothingLength" not in have or not np.all(parts.h[gas] > 0)):
            parts.h[gas] = _estimate_h(parts.pos[gas], dim, ctx["n_ngb"], np.asarray(
                ctx.get("period", np.zeros(3))))
    else:
        thermal = ("A", np.zeros(parts.n))
        parts.extra.pop("u", None)
    parts.extra[thermal[0]] = np.where(gas, thermal[1], 0.0)
    parts.h[~gas] = 0.0
    keep = ("pos", "vel", "mass", "ids", "ptype", "h")
    for name, arr in parts.arrays().items():     # evolved state is recomputed by the run
        if name not in keep:
            arr[...] = 0
    return parts


def _u_initial(params, ctx):
    """u of T_initial, or of the CMB-coupled estimate at a_begin, with the neutral mu = 1.22."""
    from galsph.units import u_from_temperature
    from .cosmological import initial_temperature
    T = params["T_initial"] or float(initial_temperature(1.0 / ctx["a_begin"] - 1.0))
    return u_from_temperature(T, 1.22, ctx["gamma"])


def _split_gas(parts, path, params, ctx):
    """Gas from a dark-matter-only comoving file (MP-Gadget's and MUSIC's offsets, galaxy_
    physics.md §C.4): each dark-matter particle at x becomes gas at x - ½ (Omega_c/Omega0) Δ and
    dark matter at x + ½ (Omega_b/Omega0) Δ on all axes (Δ = L / N^(1/3), the mean spacing; the
    centre of mass stays at x), with its velocity and masses in Omega_b : Omega_c; a gas id
    is its partner's plus the file's largest id; its u is that of T_initial (or of the CMB-coupled
    estimate at a_begin) with the neutral mu = 1.22."""
    if not ctx.get("comoving"):
        raise ValueError("add_gas = true: needs comoving integration ([cosmology] on = true)")
    if np.any(parts.ptype == 0):
        raise ICFileError(f"{path}: has gas already ([ics] add_gas = true splits dark matter)")
    dm = np.flatnonzero(parts.ptype == 1)
    if not len(dm) or len(dm) != parts.n:
        raise ICFileError(f"{path}: [ics] add_gas = true needs dark matter (PartType1) only")
    om, ob = float(ctx["Omega0"]), float(ctx["OmegaBaryon"])
    if not 0.0 < ob < om:
        raise ValueError(f"add_gas = true: needs 0 < OmegaBaryon < Omega0 ([cosmology] "
                         f"OmegaBaryon = {ob:g}, Omega0 = {om:g})")
    L = float(np.asarray(ctx["box"])[0])
    spacing = L / len(dm) ** (1.0 / 3.0)
    gas = Particles.empty(len(dm))
    gas.pos[:] = np.mod(parts.pos - 0.5 * (om - ob) / om * spacing, L)
    gas.vel[:] = parts.vel
    gas.mass[:] = parts.mass * ob / om
    gas.ids[:] = parts.ids + parts.ids.max()         # a gas particle's id - max: its partner's
    gas.ptype[:] = 0
    parts.pos[:] = np.mod(parts.pos + 0.5 * ob / om * spacing, L)
    parts.mass *= (om - ob) / om
    both = Particles.concatenate([gas, parts])
    for name, arr in parts.extra.items():           # module fields of the file: none for gas
        both.extra[name] = np.concatenate([np.zeros_like(arr), arr])
    both.extra["u"] = np.where(both.ptype == 0, _u_initial(params, ctx), 0.0)
    both.pos[both.pos >= L] = 0.0
    return both
