"""Atomic file writes: write NAME.tmp, flush, fsync, rename onto NAME, fsync the directory.

A reader (or a restart after a crash) sees either the old complete file or the new complete file,
never a partial one; a killed write leaves only NAME.tmp behind.
"""
from __future__ import annotations

import contextlib
import os

import h5py


def fsync_path(path) -> None:
    fd = os.open(os.fspath(path), os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _commit(tmp: str, path: str) -> None:
    fsync_path(tmp)
    os.replace(tmp, path)
    with contextlib.suppress(OSError):      # make the rename itself durable (best effort)
        fsync_path(os.path.dirname(os.path.abspath(path)))


@contextlib.contextmanager
def atomic_h5(path):
    """`with atomic_h5(path) as f:` an h5py.File on path.tmp that replaces path on success."""
    path = os.fspath(path)
    tmp = path + ".tmp"
    try:
        with h5py.File(tmp, "w") as f:
            yield f
            f.flush()
        _commit(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.remove(tmp)
        raise


def atomic_text(path, text: str) -> None:
    """Replace the text file `path` atomically."""
    path = os.fspath(path)
    tmp = path + ".tmp"
    try:
        with open(tmp, "w") as f:
            f.write(text)
        _commit(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.remove(tmp)
        raise
