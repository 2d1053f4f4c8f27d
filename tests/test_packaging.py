"""The package list of pyproject.toml names every package of the source tree (a plain
`pip install .` installs only the listed ones)."""
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_package_is_listed():
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(cfg["packages"])
    dirs = {v: k for k, v in cfg.get("package-dir", {}).items()}
    found = set()
    for init in ROOT.glob("**/__init__.py"):
        rel = init.parent.relative_to(ROOT)
        if rel.parts[0] in ("tests", "build", "runs", "bench") or "egg-info" in str(rel):
            continue
        top = dirs.get(rel.parts[0], rel.parts[0])
        found.add(".".join([top, *rel.parts[1:]]))
    assert found == listed, (found - listed, listed - found)


def test_the_run_layer_imports_no_scipy_module_that_a_run_does_not_use():
    """The ICs registry and the exact solutions are imported by every run; scipy.integrate and
    scipy.spatial (44 MB resident, 0.3 s) only where a generator or a solution calls them."""
    import subprocess
    import sys
    code = ("import sys; import galsph.run, galsph.ics, galsph.exact, galsph.physics; "
            "print(sorted(m for m in sys.modules if m in ('scipy.integrate', 'scipy.spatial')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout
