"""galsph: pressure-entropy SPH for galaxy and cosmological hydrodynamics."""
from __future__ import annotations

import hashlib
import os
import stat
import sys
import tempfile
from importlib.util import find_spec
from pathlib import Path

__version__ = "0.1.0"

KEEP_CACHES = 8          # newest source versions whose compiled code stays on disk


def _source_hash() -> str:
    """SHA-256 of every Python source of galsph, galsph.ics and galsph.physics (paths + bytes),
    of the numba version and of the interpreter."""
    try:
        from importlib.metadata import version
        numba_version = version("numba")
    except Exception:                       # not installed: nothing will be compiled anyway
        numba_version = "none"
    digest = hashlib.sha256(f"{__version__} {numba_version} {sys.implementation.cache_tag}"
                            .encode())
    roots = [Path(__file__).parent]
    for sub in ("galsph.ics", "galsph.physics"):
        spec = find_spec(sub)
        roots += [Path(p) for p in (spec.submodule_search_locations or [])] if spec else []
    for root in roots:
        for path in sorted(root.rglob("*.py")):
            if path.name.startswith("."):   # editor lock files, often dangling links
                continue
            try:
                digest.update(path.relative_to(root.parent).as_posix().encode())
                digest.update(path.read_bytes())
            except OSError:
                continue
    return digest.hexdigest()[:16]


def _private_dir(path: Path) -> bool:
    """Create path (mode 0700) if needed; True if it is ours and no one else may write to it."""
    try:
        path.mkdir(mode=0o700, parents=True, exist_ok=True)
        st = path.stat()
    except OSError:
        return False
    return st.st_uid == os.getuid() and not st.st_mode & (stat.S_IWGRP | stat.S_IWOTH)


def _use_source_keyed_numba_cache() -> str:
    """Point numba's cache at a directory named by the source hash, before anything compiles.

    numba validates a cached function against its own file only; functions it inlined or called
    from other modules (kernels, grad-h factor, tree walks) are frozen in the cached machine code.
    Keying the directory on all of galsph's sources means an edit anywhere recompiles everything
    that might depend on it.  The base directory is $GALSPH_CACHE_DIR (it must be writable), else
    $XDG_CACHE_HOME/galsph (~/.cache/galsph), else a private galsph-<uid> folder in the temporary
    directory; the KEEP_CACHES most recently created versions are kept."""
    name = "numba-" + _source_hash()
    explicit = os.environ.get("GALSPH_CACHE_DIR")
    if explicit:
        bases = [Path(explicit)]
    else:
        home = Path(os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"))
        bases = [home / "galsph"] if home.is_absolute() else []
        bases.append(Path(tempfile.gettempdir()) / f"galsph-{os.getuid()}")
    for base in bases:
        if not _private_dir(base):
            continue
        new = not (base / name).exists()
        try:
            (base / name).mkdir(mode=0o700, exist_ok=True)
        except OSError:
            continue
        if new:
            _prune(base, name)
        break
    else:
        raise OSError(f"galsph: no writable private numba cache directory (tried "
                      f"{', '.join(map(str, bases))}); set GALSPH_CACHE_DIR")
    path = str(base / name)
    os.environ["NUMBA_CACHE_DIR"] = path        # read when numba is imported, re-read on change
    if "numba" in sys.modules:
        sys.modules["numba"].core.config.CACHE_DIR = path
    return path


def _prune(root: Path, current: str) -> None:
    """Remove the caches of all but the KEEP_CACHES most recently created source versions."""
    import shutil
    try:
        old = sorted((d for d in root.glob("numba-*") if d.name != current),
                     key=lambda d: d.stat().st_mtime, reverse=True)[KEEP_CACHES - 1:]
    except OSError:
        return
    for d in old:
        shutil.rmtree(d, ignore_errors=True)


NUMBA_CACHE_DIR = _use_source_keyed_numba_cache()
