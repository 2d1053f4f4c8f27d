"""GADGET/GIZMO-style HDF5 snapshots (DESIGN §4.4, ecosystem.md §1).

`yt.load(path)` with no arguments picks yt's gizmo frontend (the `GIZMO_version` header attribute)
and reads the run as cosmological exactly when `ComovingIntegrationOn` is 1.  Code units are the
GADGET defaults (kpc, 1e10 Msun, km/s), which yt assumes, so no `unit_base` is needed.

The datasets are declared once in `FIELDS`; `write_snapshot` and `read_snapshot` both walk it.
Comoving runs write GADGET's conventions: positions, smoothing lengths, densities comoving (per h),
`Velocities` = sqrt(a) dx/dt = p / a^(3/2) (the header's `VelocityConvention`), `InternalEnergy`
physical, `Entropy` physical, `Pressure` comoving (P_c = a^(3 gamma) P); every dataset carries
`a_scaling` and `h_scaling`: physical = stored * a**a_scaling * h**h_scaling.  The reader returns
the stored values (ics/file.py converts them for a run).
"""
from __future__ import annotations

import os
from typing import Callable, NamedTuple

import h5py
import numpy as np

from galsph.io.atomic import atomic_h5
from galsph.particles import N_TYPES, Particles
from galsph.units import UNIT_LENGTH_CGS, UNIT_MASS_CGS, UNIT_VELOCITY_CGS

ALL_TYPES = tuple(range(N_TYPES))
GAS_ONLY = (0,)
GIZMO_VERSION = 2022   # makes yt choose its gizmo frontend (explicit ComovingIntegrationOn)


class Field(NamedTuple):
    name: str                   # HDF5 dataset name inside /PartTypeN
    attr: str | None            # Particles attribute it is read into (None: not read back)
    derive: Callable | None     # (parts, idx, ctx) -> array written instead of parts.<attr>[idx]
    dtype: type
    units: tuple | None         # exponents of (length, mass, velocity); None: depends on gamma
    a_exp: float | None         # physical = stored * a**a_exp * h**h_exp (comoving runs)
    h_exp: float | None
    ptypes: tuple               # particle types that carry the dataset
    required: bool              # missing on read -> ValueError


def _wrapped_positions(parts, idx, ctx):
    """Positions, wrapped into [0, L) along each periodic dimension of non-zero side L."""
    pos = parts.pos[idx].copy()
    if ctx["periodic"]:
        for d, side in enumerate(ctx["box"]):
            if side > 0:
                x = pos[:, d]
                np.mod(x, side, out=x)
                x[x >= side] -= side                  # mod of tiny negatives rounds to L
    return pos


def _internal_energy(parts, idx, ctx):
    """u = A rho_bar^(gamma-1) / (gamma-1) (psph.md; = A rho^(gamma-1)/(gamma-1) when rho_bar = rho),
    physical: rho_bar = rho_bar_c / a^3."""
    g = ctx["gamma"]
    u = parts.rho_bar[idx] / ctx["a"] ** 3            # in place from here: one array
    u **= g - 1.0
    u *= parts.A[idx]
    u /= g - 1.0
    return u


def _velocities(parts, idx, ctx):
    """Comoving: GADGET's sqrt(a) dx/dt = p / a^(3/2) (p = a^2 dx/dt); else v."""
    return parts.vel[idx] * ctx["a"] ** -1.5 if ctx["comoving"] else parts.vel[idx]


VELOCITY_CONVENTION = "sqrt(a) dx/dt"      # GADGET; physical peculiar v = sqrt(a) * stored


F8, U8, I4 = np.float64, np.uint64, np.int32
FIELDS = [
    #     name               attr        derive              dtype units       a_exp h_exp ptypes    required
    Field("Coordinates",     "pos",      _wrapped_positions, F8, (1, 0, 0),   1.0, -1.0, ALL_TYPES, True),
    Field("Velocities",      "vel",      _velocities,        F8, (0, 0, 1),   0.5, 0.0,  ALL_TYPES, True),
    Field("ParticleIDs",     "ids",      None,               U8, (0, 0, 0),   0.0, 0.0,  ALL_TYPES, True),
    Field("Masses",          "mass",     None,               F8, (0, 1, 0),   0.0, -1.0, ALL_TYPES, True),
    Field("InternalEnergy",  None,       _internal_energy,   F8, (0, 0, 2),   0.0, 0.0,  GAS_ONLY,  False),
    Field("Density",         "rho",      None,               F8, (-3, 1, 0),  -3.0, 2.0, GAS_ONLY,  False),
    Field("SmoothingLength", "h",        None,               F8, (1, 0, 0),   1.0, -1.0, GAS_ONLY,  False),
    # P_c = a^(3 gamma) P: a_scaling -3 gamma (set per run); A = P / rho^gamma physical: units
    # M^(1-g) L^(3g-3) V^2, h_scaling 2 - 2 gamma
    Field("Pressure",        "P_bar",    None,               F8, (-3, 1, 2),  None, 2.0, GAS_ONLY,  False),
    Field("Entropy",         "A",        None,               F8, None,        0.0,  None, GAS_ONLY, False),
    Field("WeightedDensity", "rho_bar",  None,               F8, (-3, 1, 0),  -3.0, 2.0, GAS_ONLY,  False),
    Field("Alpha",           "alpha",    None,               F8, (0, 0, 0),   0.0, 0.0,  GAS_ONLY,  False),
    Field("TimeBin",         "time_bin", None,               I4, (0, 0, 0),   0.0, 0.0,  GAS_ONLY,  False),
]

FLAGS = ("Flag_Sfr", "Flag_Cooling", "Flag_StellarAge", "Flag_Metals", "Flag_Feedback",
         "Flag_Entropy_ICs")


def _code_version() -> str:
    import galsph
    version = getattr(galsph, "__version__", None)
    if version is None:
        from importlib.metadata import PackageNotFoundError, version as dist_version
        try:
            version = dist_version("galsph")
        except PackageNotFoundError:
            version = "unknown"
    return str(version)


def flatten_params(nested: dict, prefix: str = "") -> dict:
    """{"hydro": {"gamma": 5/3}} -> {"hydro:gamma": 5/3}; deeper tables join with ':' too."""
    flat = {}
    for key, value in nested.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(flatten_params(value, name + ":"))
        else:
            flat[name] = value
    return flat


def _attr_value(key, value):
    """A value as an HDF5 attribute with an explicit numpy dtype (None -> None: skip it)."""
    if value is None:
        return None
    if isinstance(value, (bool, np.bool_)):
        return np.int32(int(value))
    if isinstance(value, (str, bytes)):
        return np.bytes_(value.encode("utf-8") if isinstance(value, str) else value)
    if isinstance(value, np.generic):
        return value
    if isinstance(value, int):
        return np.int64(value)
    if isinstance(value, float):
        return np.float64(value)
    if isinstance(value, (list, tuple, np.ndarray)):
        arr = np.asarray(value)
        if arr.dtype.kind == "U":
            return np.char.encode(arr, "utf-8")
        if arr.dtype.kind == "b":
            return arr.astype(np.int32)
        if arr.dtype.kind in "iufS":
            return arr
    raise TypeError(f"snapshot attribute {key!r}: cannot store a {type(value).__name__}")


def _header(parts, *, time, box, dimensions, gamma, scheme, kernel, grav_const, comoving,
            cosmology, extra_header):
    counts = np.array([np.count_nonzero(parts.ptype == t) for t in range(N_TYPES)], dtype=np.int64)
    if comoving:
        if cosmology is None:
            raise ValueError("write_snapshot: comoving=True needs a cosmology dict")
        om = float(cosmology.get("Omega0", cosmology.get("Omega_Matter")))
        ol = float(cosmology.get("OmegaLambda", cosmology.get("Omega_Lambda")))
        ob = float(cosmology.get("OmegaBaryon", cosmology.get("Omega_Baryon", 0.0)))
        orad = float(cosmology.get("Omega_Radiation", 0.0))
        hub = float(cosmology.get("HubbleParam"))
        redshift = 1.0 / time - 1.0
    else:
        om = ol = ob = orad = 0.0
        hub = 1.0
        redshift = 0.0
    head = {
        "NumPart_ThisFile": (counts & 0xFFFFFFFF).astype(np.uint32),
        "NumPart_Total": (counts & 0xFFFFFFFF).astype(np.uint32),
        "NumPart_Total_HighWord": (counts >> 32).astype(np.uint32),
        "MassTable": np.zeros(N_TYPES, dtype=np.float64),
        "Time": np.float64(time),
        "Redshift": np.float64(redshift),
        "BoxSize": np.float64(box.max()),
        "BoxSizeXYZ": box.astype(np.float64),
        "Dimensions": np.int32(dimensions),
        "NumFilesPerSnapshot": np.int32(1),
        "Omega0": np.float64(om),
        "OmegaLambda": np.float64(ol),
        "OmegaBaryon": np.float64(ob),
        "HubbleParam": np.float64(hub),
        "Omega_Matter": np.float64(om),
        "Omega_Lambda": np.float64(ol),
        "Omega_Baryon": np.float64(ob),
        "Omega_Radiation": np.float64(orad),
        "ComovingIntegrationOn": np.int32(1 if comoving else 0),
        "VelocityConvention": np.bytes_((VELOCITY_CONVENTION if comoving else "dx/dt").encode()),
        "GIZMO_version": np.int32(GIZMO_VERSION),
        **{flag: np.int32(0) for flag in FLAGS},
        "Flag_DoublePrecision": np.int32(1),
        "Code": np.bytes_(b"galsph"),
        "CodeVersion": np.bytes_(_code_version().encode()),
        "SPHScheme": np.bytes_(str(scheme).encode()),
        "Kernel": np.bytes_(str(kernel).encode()),
        "GravConst": np.float64(grav_const),
        "Gamma": np.float64(gamma),
        "UnitLength_In_CGS": np.float64(UNIT_LENGTH_CGS),
        "UnitMass_In_CGS": np.float64(UNIT_MASS_CGS),
        "UnitVelocity_In_CGS": np.float64(UNIT_VELOCITY_CGS),
    }
    for key, value in (extra_header or {}).items():
        value = _attr_value(key, value)
        if value is not None:   # an override keeps the default's dtype (Flag_* stay int32)
            head[key] = np.asarray(value, dtype=head[key].dtype) if key in head else value
    return head


def _write(f, parts, head, params, ctx, module_fields=()):
    hdr = f.create_group("Header")
    for key, value in head.items():
        hdr.attrs[key] = value
    if params:
        grp = f.create_group("Parameters")
        for key, value in params.items():
            value = _attr_value(key, value)
            if value is not None:
                grp.attrs[key] = value
    for t in range(N_TYPES):
        idx = np.flatnonzero(parts.ptype == t)
        if idx.size == 0:
            continue
        if idx[-1] - idx[0] + 1 == idx.size:          # one run (a gas-only store): views
            idx = slice(int(idx[0]), int(idx[-1]) + 1)
        grp = f.create_group(f"PartType{t}")
        for fld in FIELDS:
            if t not in fld.ptypes:
                continue
            data = fld.derive(parts, idx, ctx) if fld.derive else getattr(parts, fld.attr)[idx]
            ds = grp.create_dataset(fld.name, data=np.ascontiguousarray(data, dtype=fld.dtype))
            if ctx["comoving"]:
                g = ctx["gamma"]
                ds.attrs["a_scaling"] = np.float64(-3.0 * g if fld.a_exp is None else fld.a_exp)
                ds.attrs["h_scaling"] = np.float64(2.0 - 2.0 * g if fld.h_exp is None
                                                   else fld.h_exp)
                if fld.name == "Velocities":
                    ds.attrs["convention"] = np.bytes_(VELOCITY_CONVENTION.encode())
        for name, fld in module_fields:       # galsph.coupling.Field of a physics module
            if t in fld.ptypes and fld.dataset:
                ds = grp.create_dataset(fld.dataset, data=np.ascontiguousarray(
                    parts.extra[name][idx], dtype=fld.dtype))
                if ctx["comoving"]:
                    ds.attrs["a_scaling"] = np.float64(fld.a_scaling)
                    ds.attrs["h_scaling"] = np.float64(fld.h_scaling)


def write_snapshot(path, parts: Particles, *, time, box_size, dimensions, gamma, scheme, kernel,
                   params=None, periodic=True, grav_const=0.0, comoving=False, cosmology=None,
                   extra_header=None, module_fields=()) -> None:
    """Write `parts` as one GADGET/GIZMO-style HDF5 file, atomically (path.tmp -> os.replace).

    box_size: the three box sides (0 for unused dimensions of 1D/2D runs); BoxSize gets the
    largest, BoxSizeXYZ all three.  params: flat {"section:key": value} -> /Parameters attributes.
    time: the scale factor when comoving (the store then holds comoving x, p = a^2 dx/dt, rho_c),
    else code time.  extra_header: more /Header
    attributes (e.g. {"Flag_Cooling": 1}), which override the defaults.  module_fields:
    (store name, galsph.coupling.Field) of the physics modules, written as their datasets.
    """
    path = os.fspath(path)
    box = np.asarray(box_size, dtype=np.float64).reshape(-1)
    if box.shape != (3,):
        raise ValueError(f"write_snapshot {path}: box_size must have 3 sides, got {box_size!r}")
    ctx = {"gamma": float(gamma), "box": box, "periodic": bool(periodic),
           "comoving": bool(comoving), "a": float(time) if comoving else 1.0}
    head = _header(parts, time=time, box=box, dimensions=dimensions, gamma=gamma, scheme=scheme,
                   kernel=kernel, grav_const=grav_const, comoving=comoving, cosmology=cosmology,
                   extra_header=extra_header)
    with atomic_h5(path) as f:
        _write(f, parts, head, params, ctx, module_fields)


def _py(value):
    """An HDF5 attribute as a python scalar/str, or a numpy array when it has several elements."""
    if isinstance(value, (bytes, np.bytes_)):
        return value.decode("utf-8")
    if isinstance(value, np.ndarray):
        if value.size == 1:
            return _py(value.reshape(()).item())
        if value.dtype.kind == "S":
            return np.char.decode(value, "utf-8")
        return value
    if isinstance(value, np.generic):
        return value.item()
    return value


def read_header(path) -> dict:
    """The /Header attributes of a snapshot as python values."""
    with h5py.File(os.fspath(path), "r") as f:
        if "Header" not in f:
            raise ValueError(f"{path}: no /Header group (not a GADGET/GIZMO HDF5 snapshot)")
        return {str(k): _py(v) for k, v in f["Header"].attrs.items()}


def _pieces(path, n_files):
    """The files of a snapshot written in n_files pieces NAME.0.hdf5 ... (path: any of them)."""
    stem, dot, ext = path.rpartition(".")
    base, _, index = stem.rpartition(".")
    if not (dot and base and index.isdigit()):
        raise ValueError(f"{path}: NumFilesPerSnapshot = {n_files}, but the name is not "
                         "NAME.<i>.hdf5 (the pieces of a multi-file snapshot)")
    files = [f"{base}.{i}.{ext}" for i in range(n_files)]
    missing = [f for f in files if not os.path.isfile(f)]
    if missing:
        raise ValueError(f"{path}: NumFilesPerSnapshot = {n_files}, but {missing[0]} is missing")
    return files


def read_snapshot(path, module_fields=()):
    """Read a snapshot into (Particles with gas first, header dict of python values).

    Reads galsph snapshots and GADGET/GIZMO HDF5 files of other tools: masses from `Masses` or
    the header `MassTable`; `InternalEnergy` goes to parts.extra["u"] (or, with the GADGET flag
    `Flag_Entropy_ICs` = 1, which means the block holds entropies, to parts.A), `Entropy` to
    parts.A.  Missing optional datasets leave zeros; header["present"] lists, per type, the
    datasets the file has.  module_fields: (name, galsph.coupling.Field) of the run's modules;
    their datasets, where present, go to parts.extra[name] (zeros elsewhere).  A snapshot in
    NumFilesPerSnapshot > 1 pieces NAME.0.hdf5, NAME.1.hdf5, ... is read whole from any piece.
    ValueError (naming the file) for a missing piece, a particle type other than 0-5, a missing
    required dataset or a wrong shape.
    """
    path = os.fspath(path)
    with h5py.File(path, "r") as f:
        n_files = int(_py(f["Header"].attrs.get("NumFilesPerSnapshot", 1))) if "Header" in f \
            else 1
    if n_files <= 1:
        return _read_one(path, module_fields)
    pieces = [_read_one(p, module_fields) for p in _pieces(path, n_files)]
    header = pieces[0][1]
    parts = [p for p, _ in pieces]
    extra = set().union(*(p.extra for p in parts))
    for p in parts:
        for name in extra - set(p.extra):
            like = next(q.extra[name] for q in parts if name in q.extra)
            p.add_field(name, like.shape[1:], like.dtype)
    whole = Particles.concatenate(parts)
    for name in extra:
        whole.extra[name] = np.concatenate([p.extra[name] for p in parts])
    order = np.argsort(whole.ptype, kind="stable")        # by type, file order within one
    whole.reorder(order)
    present = {}
    for _, hdr in pieces:
        for t, names in hdr["present"].items():
            present[t] = sorted(set(present.get(t, [])) | set(names))
    header["present"] = present
    header["NumPart_ThisFile"] = np.bincount(whole.ptype, minlength=N_TYPES).tolist()
    return whole, header


def _read_one(path, module_fields):
    """One file of a snapshot (read_snapshot)."""
    with h5py.File(path, "r") as f:
        if "Header" not in f:
            raise ValueError(f"{path}: no /Header group (not a GADGET/GIZMO HDF5 snapshot)")
        header = {str(k): _py(v) for k, v in f["Header"].attrs.items()}
        for key in ("NumPart_ThisFile", "MassTable"):
            if key not in header:
                raise ValueError(f"{path}: missing /Header attribute {key}")
        unknown = [g for g in f if g.startswith("PartType") and g[8:] not in
                   {str(t) for t in range(N_TYPES)}]
        counts = np.atleast_1d(np.asarray(header["NumPart_ThisFile"], dtype=np.int64))
        if unknown or np.any(counts[N_TYPES:]) or np.any(counts < 0):
            raise ValueError(f"{path}: unknown particle type {(unknown or ['> 5'])[0]} "
                             f"(allowed PartType0-PartType{N_TYPES - 1})")
        masstable = np.atleast_1d(np.asarray(header["MassTable"], dtype=np.float64))
        if "BoxSizeXYZ" not in header:
            header["BoxSizeXYZ"] = np.full(3, float(header.get("BoxSize", 0.0)))
        header["BoxSizeXYZ"] = np.asarray(header["BoxSizeXYZ"], dtype=np.float64).reshape(3)
        entropy_ics = int(header.get("Flag_Entropy_ICs", 0)) == 1

        parts = Particles.empty(int(counts[:N_TYPES].sum()))
        present = {}
        start = 0
        for t in range(N_TYPES):
            n = int(counts[t]) if t < counts.size else 0
            if n == 0:
                continue
            gname = f"PartType{t}"
            if gname not in f:
                raise ValueError(f"{path}: missing group {gname} ({n} particles in the header)")
            grp = f[gname]
            present[t] = sorted(grp)
            sl = slice(start, start + n)
            parts.ptype[sl] = t

            def load(name, target):
                data = grp[name][...]
                if data.shape != target[sl].shape:
                    raise ValueError(f"{path}: dataset {gname}/{name} has shape {data.shape}, "
                                     f"expected {target[sl].shape}")
                target[sl] = data

            for fld in FIELDS:
                if t not in fld.ptypes or fld.attr is None:
                    continue
                if fld.name not in grp:
                    if fld.name == "Masses" and t < masstable.size and masstable[t] != 0:
                        parts.mass[sl] = masstable[t]
                    elif fld.required:
                        why = (f" (and MassTable[{t}] = 0)" if fld.name == "Masses" else "")
                        raise ValueError(f"{path}: missing dataset {gname}/{fld.name}{why}")
                    continue
                load(fld.name, getattr(parts, fld.attr))
            for name, fld in module_fields:
                if t in fld.ptypes and fld.dataset and fld.dataset in grp:
                    load(fld.dataset, parts.add_field(name, fld.shape, fld.dtype))
            if t == 0 and "InternalEnergy" in grp:
                if entropy_ics and "Entropy" not in grp:
                    load("InternalEnergy", parts.A)
                    present[t].append("Entropy")
                elif not entropy_ics:
                    parts.extra["u"] = np.zeros(parts.n)
                    load("InternalEnergy", parts.extra["u"])
            start += n
    header["present"] = present
    return parts, header
