"""galsph: pressure-entropy SPH for galaxy and cosmological hydrodynamics."""
from __future__ import annotations

import hashlib
import os
import sys
import tempfile
from importlib.util import find_spec
from pathlib import Path

__version__ = "0.1.0"

KEEP_CACHES = 8          # newest source versions whose compiled code stays on disk


def _source_hash() -> str:
    """SHA-256 of every Python source of galsph, galsph.ics and galsph.physics (paths + bytes)."""
    digest = hashlib.sha256(__version__.encode())
    roots = [Path(__file__).parent]
    for sub in ("galsph.ics", "galsph.physics"):
        spec = find_spec(sub)
        roots += [Path(p) for p in (spec.submodule_search_locations or [])]
    for root in roots:
        for path in sorted(root.rglob("*.py")):
            digest.update(path.relative_to(root.parent).as_posix().encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def _use_source_keyed_numba_cache() -> str:
    """Point numba's cache at a directory named by the source hash, before anything compiles.

    numba validates a cached function against its own file only; functions it inlined or called
    from other modules (kernels, grad-h factor, tree walks) are frozen in the cached machine code.
    Keying the directory on all of galsph's sources means an edit anywhere recompiles everything
    that might depend on it.  The base directory is $GALSPH_CACHE_DIR, else $XDG_CACHE_HOME/galsph
    (~/.cache/galsph), else the temporary directory; the newest KEEP_CACHES versions are kept."""
    base = os.environ.get("GALSPH_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"),
        "galsph")
    name = "numba-" + _source_hash()
    for root in (Path(base), Path(tempfile.gettempdir()) / f"galsph-{os.getuid()}"):
        try:
            (root / name).mkdir(parents=True, exist_ok=True)
            os.utime(root / name)
            break
        except OSError:
            continue
    else:
        raise OSError(f"galsph: no writable numba cache directory (tried {base}); set "
                      "GALSPH_CACHE_DIR")
    _prune(root, name)
    path = str(root / name)
    os.environ["NUMBA_CACHE_DIR"] = path        # read when numba is imported, re-read on change
    if "numba" in sys.modules:
        sys.modules["numba"].core.config.CACHE_DIR = path
    return path


def _prune(root: Path, current: str) -> None:
    """Remove the caches of all but the KEEP_CACHES most recently used source versions."""
    import shutil
    try:
        old = sorted((d for d in root.glob("numba-*") if d.name != current),
                     key=lambda d: d.stat().st_mtime, reverse=True)[KEEP_CACHES - 1:]
    except OSError:
        return
    for d in old:
        shutil.rmtree(d, ignore_errors=True)


NUMBA_CACHE_DIR = _use_source_keyed_numba_cache()
