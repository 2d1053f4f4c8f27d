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
from galsph.hydro import psph
one = np.ones(1)
F = np.zeros(1)
psph.finish_density(one, 2 * one, one, one, one, one, one, 5 / 3, 3, np.ones(1, bool),
                    np.zeros(1), np.zeros(1), np.zeros(1), F)
print(json.dumps({"F": F[0], "hits": sum(psph.finish_density.stats.cache_hits.values()),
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
    """psph.finish_density inlines density.grad_h_factor: editing only density.py must change
    what the (cached) finish_density computes, with no cache deleted by hand."""
    pkg = _copy_package(tmp_path)
    cache = tmp_path / "cache"
    first = _probe(tmp_path, cache)
    assert Path(first["file"]).parent == pkg                   # the copy is what ran
    # F = (H/(d n)) dy/dH / (1 + (H/(d n)) dn/dH) = 0.5 with H = n = dn/dH = 1, dy/dH = 2, d = 3
    assert abs(first["F"] - 0.5) < 1e-15 and first["hits"] == 0
    again = _probe(tmp_path, cache)
    assert again["hits"] == 1 and again["dir"] == first["dir"]  # the cache is really used
    density = pkg / "hydro" / "density.py"
    src = density.read_text()
    old = "return H * dy_dH / (dim * n) / z"
    assert src.count(old) == 1
    density.write_text(src.replace(old, "return 2.0 * H * dy_dH / (dim * n) / z"))
    edited = _probe(tmp_path, cache)
    assert edited["F"] == 2 * first["F"] and edited["hits"] == 0
    assert edited["dir"] != first["dir"]
