"""numba's on-disk cache follows galsph's sources, also across modules (galsph/__init__.py)."""
import json
import os
import shutil
import subprocess
import sys
from importlib.util import find_spec
from pathlib import Path

import galsph

PROBE = """
import json, numpy as np
import galsph
from galsph.hydro import density
lx = np.zeros((density.N_ROWS, 1))
lx[density._R2, 0] = 0.25
n, dn = density._number_sums(1.0, lx, 1, 0, 3, 1.0)
print(json.dumps({"n": n, "hits": sum(density._number_sums.stats.cache_hits.values()),
                  "dir": galsph.NUMBA_CACHE_DIR, "file": galsph.__file__}))
"""


def _copy_package(dst: Path) -> Path:
    """galsph with galsph.ics and galsph.physics inside it, importable from dst."""
    pkg = dst / "galsph"
    skip = shutil.ignore_patterns("__pycache__")
    shutil.copytree(Path(galsph.__file__).parent, pkg, ignore=skip)
    for sub in ("ics", "physics"):
        src = find_spec(f"galsph.{sub}").submodule_search_locations[0]
        shutil.rmtree(pkg / sub, ignore_errors=True)
        shutil.copytree(src, pkg / sub, ignore=skip)
    return pkg


def _probe(root, cache):
    env = dict(os.environ, PYTHONPATH=str(root), GALSPH_CACHE_DIR=str(cache),
               NUMBA_NUM_THREADS="1")
    res = subprocess.run([sys.executable, "-c", PROBE], cwd=root, env=env, capture_output=True,
                         text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout.strip().splitlines()[-1])


def test_an_edit_in_an_inlined_function_of_another_module_takes_effect(tmp_path):
    """density._number_sums inlines kernels.w_and_dw: editing only kernels.py must change
    what the (cached) _number_sums computes, with no cache deleted by hand."""
    pkg = _copy_package(tmp_path)
    cache = tmp_path / "cache"
    first = _probe(tmp_path, cache)
    assert Path(first["file"]).parent == pkg                   # the copy is what ran
    # one neighbour at q = r/H = 1/2 of the cubic kernel, sigma = 1: n = w(1/2) = 2 (1/2)^3 = 1/4
    assert abs(first["n"] - 0.25) < 1e-15 and first["hits"] == 0
    again = _probe(tmp_path, cache)
    assert again["hits"] == 1 and again["dir"] == first["dir"]  # the cache is really used
    kernels = pkg / "kernels.py"
    src = kernels.read_text()
    old = "return 2.0 * t1 * t1 * t1 - 8.0 * t2 * t2 * t2, "
    assert src.count(old) == 1
    kernels.write_text(src.replace(old, "return 4.0 * t1 * t1 * t1 - 16.0 * t2 * t2 * t2, "))
    edited = _probe(tmp_path, cache)
    assert edited["n"] == 2 * first["n"] and edited["hits"] == 0
    assert edited["dir"] != first["dir"]
