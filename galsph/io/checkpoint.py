"""Checkpoints (DESIGN §4.5): the complete state of a run, to continue it bit for bit.

One HDF5 file holds named arrays (the particle store, the scheme's per-particle state, the tree,
...) exactly as in memory, and one JSON document `meta` (times, counters, the resolved config,
the code version).  The file carries a SHA-256 over every array (name, dtype, shape, bytes) and
`meta`; `read_checkpoint` recomputes it, so a truncated, corrupt or half-written file is never
taken for a valid one.  Files are written atomically (atomic.py) as `restart/checkpoint_NNN.hdf5`,
the newest `keep` are kept, and `restart/latest` names the newest for other tools.
"""
from __future__ import annotations

import hashlib
import json
import os
import re
from pathlib import Path

import h5py
import numpy as np

from .atomic import atomic_h5, atomic_text

FORMAT = "galsph-checkpoint"
FORMAT_VERSION = 1
PATTERN = re.compile(r"checkpoint_(\d+)\.hdf5$")


class CheckpointError(RuntimeError):
    """A checkpoint file is missing, unreadable, truncated or fails its checksum."""


def checksum(arrays: dict, meta_json: str) -> str:
    """SHA-256 over (name, dtype, shape, bytes) of every array in name order, then meta."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    h.update(meta_json.encode())
    return h.hexdigest()


def write_checkpoint(path, arrays: dict, meta: dict) -> None:
    """Write arrays ({"group/name": ndarray}) and meta (JSON-able) to path atomically."""
    meta_json = json.dumps(meta, sort_keys=True)
    digest = checksum(arrays, meta_json)
    with atomic_h5(path) as f:
        f.attrs["format"] = FORMAT
        f.attrs["format_version"] = FORMAT_VERSION
        f.attrs["meta"] = meta_json
        for name, a in arrays.items():
            f.create_dataset(name, data=np.ascontiguousarray(a))
        f.attrs["sha256"] = digest


def read_checkpoint(path) -> tuple[dict, dict]:
    """(arrays, meta) of a checkpoint, verified against its checksum; CheckpointError if not."""
    path = Path(path)
    arrays = {}
    try:
        with h5py.File(path, "r") as f:
            if f.attrs.get("format") != FORMAT:
                raise CheckpointError(f"{path}: not a galsph checkpoint")
            meta_json = f.attrs["meta"]
            stored = f.attrs["sha256"]

            def grab(name, obj):
                if isinstance(obj, h5py.Dataset):
                    arrays[name] = obj[()]
            f.visititems(grab)
    except CheckpointError:
        raise
    except (OSError, KeyError, ValueError, RuntimeError) as exc:
        raise CheckpointError(f"{path}: unreadable ({exc.__class__.__name__}: {exc})") from None
    if checksum(arrays, meta_json) != stored:
        raise CheckpointError(f"{path}: checksum mismatch (corrupt or modified)")
    return arrays, json.loads(meta_json)


def read_meta(path) -> dict:
    """The meta document alone (not verified; for `galsph info`)."""
    with h5py.File(path, "r") as f:
        return json.loads(f.attrs["meta"])


def is_checkpoint(path) -> bool:
    try:
        with h5py.File(path, "r") as f:
            return f.attrs.get("format") == FORMAT
    except OSError:
        return False


def index_of(path) -> int:
    return int(PATTERN.search(Path(path).name).group(1))


def checkpoints(directory) -> list[Path]:
    """checkpoint_NNN.hdf5 files in `directory`, newest (highest NNN) first."""
    directory = Path(directory)
    if not directory.is_dir():
        return []
    found = [p for p in directory.iterdir() if PATTERN.fullmatch(p.name)]
    return sorted(found, key=index_of, reverse=True)


def save(directory, index: int, arrays: dict, meta: dict, keep: int) -> Path:
    """Write checkpoint_<index>.hdf5, point `latest` at it, delete all but the newest `keep`."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"checkpoint_{index:03d}.hdf5"
    write_checkpoint(path, arrays, meta)
    atomic_text(directory / "latest", path.name + "\n")
    for old in checkpoints(directory)[keep:]:
        os.remove(old)
    return path


def newest_valid(directory, report=None) -> tuple[Path, dict, dict]:
    """The newest checkpoint that verifies: (path, arrays, meta).  Each one that does not is
    passed to report(message) and renamed to NAME.corrupt (kept for diagnosis, out of the way
    of the numbering).  CheckpointError if none is valid."""
    problems = []
    for path in checkpoints(directory):
        try:
            arrays, meta = read_checkpoint(path)
        except CheckpointError as exc:
            problems.append(str(exc))
            if report is not None:
                report(f"skipping {exc}")
            os.replace(path, str(path) + ".corrupt")
            continue
        return path, arrays, meta
    why = "; ".join(problems) if problems else "none found"
    raise CheckpointError(f"{directory}: no valid checkpoint ({why})")
