"""Bad configs: exit 2, a one-line message naming file and key, and nothing written."""
import subprocess
import sys

import pytest

GOOD = """
[simulation]
dimensions = 1
box_size = [2.0]
t_end = 0.01

[ics]
problem = "riemann"
left  = { rho = 1.0,   P = 1.0, v = 0.0 }
right = { rho = 0.125, P = 0.1, v = 0.0 }
resolution = 32

[hydro]
gamma = 1.4
n_ngb = 5
"""

BAD = {
    "unknown key": ("[hydro]\n", "[hydro]\nviscosty = 1\n", "unknown key 'viscosty'"),
    "unknown section": ("[hydro]\n", "[hydrodynamics]\n", "unknown section [hydrodynamics]"),
    "wrong scheme": ("[hydro]\n", "[hydro]\nscheme = \"sph\"\n", '"pressure-entropy"'),
    "wrong type": ("t_end = 0.01", "t_end = \"soon\"", "[simulation] t_end"),
    "negative gamma": ("gamma = 1.4", "gamma = -1.4", "[hydro] gamma"),
    "gamma one": ("gamma = 1.4", "gamma = 1.0", "[hydro] gamma"),
    "bad kernel": ("[hydro]\n", "[hydro]\nkernel = \"gauss\"\n", '"wendland_c4"'),
    "box size length": ("box_size = [2.0]", "box_size = [2.0, 1.0]", "box_size"),
    "negative box": ("box_size = [2.0]", "box_size = [-2.0]", "box_size"),
    "t_end before begin": ("t_end = 0.01", "t_end = 0.01\nt_begin = 0.5", "t_end"),
    "dimension 4": ("dimensions = 1", "dimensions = 4", "[simulation] dimensions"),
    "unknown problem": ('problem = "riemann"', 'problem = "sodd"', "[ics] problem"),
    "missing state key": ("right = { rho = 0.125, P = 0.1, v = 0.0 }", "right = { rho = 0.125 }",
                          "[ics.right] P is required"),
    "negative density": ("rho = 0.125,", "rho = -0.125,", "[ics.right] rho"),
    "unknown ics key": ("resolution = 32", "resolution = 32\nresolutoin = 3", "unknown key"),
    "bool for int": ("resolution = 32", "resolution = true", "[ics] resolution"),
    "output time outside": ("[hydro]\n", "[output]\ntimes = [5.0]\n[hydro]\n", "[output] times"),
    "courant zero": ("[hydro]\n", "[time]\ncourant = 0.0\n[hydro]\n", "[time] courant"),
    "not toml": ("[hydro]\n", "[hydro\n", "not valid TOML"),
    "output dir escapes": ("[hydro]\n", "[output]\ndirectory = \"..\"\n[hydro]\n",
                           "[output] directory"),
    "too few neighbours": ("n_ngb = 5", "n_ngb = 2", "[hydro] n_ngb = 2: must be >="),
    "box too small for kernel": ("resolution = 32", "resolution = 2", "[simulation] box_size"),
    "missing ics": ('problem = "riemann"', 'problem = "riemann"', None),  # handled below
}


def _run(args, cwd):
    return subprocess.run([sys.executable, "-m", "galsph", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("name", [k for k in BAD if k != "missing ics"])
def test_bad_config_exit_2_one_line_nothing_written(tmp_path, name):
    old, new, expect = BAD[name]
    text = GOOD.replace(old, new, 1)
    assert text != GOOD or old == new
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.toml").write_text(text)
    res = _run(["run", str(run)], tmp_path)
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert "Traceback" not in res.stderr
    assert "config.toml" in lines[0]
    assert expect in lines[0], lines[0]
    assert not (run / "output").exists()


def test_missing_ics_section(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    text = GOOD.split("[ics]")[0] + "[hydro]\ngamma = 1.4\n"
    (run / "config.toml").write_text(text)
    res = _run(["run", str(run)], tmp_path)
    assert res.returncode == 2 and "[ics] is required" in res.stderr


def test_missing_rundir_and_bad_override(tmp_path):
    res = _run(["run", str(tmp_path / "nope")], tmp_path)
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.toml").write_text(GOOD)
    res = _run(["run", str(run), "--set", "hydro.gamma=banana"], tmp_path)
    assert res.returncode == 2 and "[hydro] gamma" in res.stderr
    res = _run(["frobnicate"], tmp_path)
    assert res.returncode == 2


def test_existing_output_is_not_overwritten(tmp_path):
    run = tmp_path / "run"
    (run / "output").mkdir(parents=True)
    (run / "config.toml").write_text(GOOD)
    keep = run / "output" / "snapshot_000.hdf5"
    keep.write_bytes(b"precious")
    res = _run(["run", str(run)], tmp_path)
    assert res.returncode == 2 and "--overwrite" in res.stderr
    assert keep.read_bytes() == b"precious"


def test_used_parameters_has_every_default(tmp_path):
    import tomllib
    from galsph.config import SCHEMA
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.toml").write_text(GOOD)
    res = _run(["run", str(run), "--quiet"], tmp_path)
    assert res.returncode == 0, res.stderr
    used = tomllib.loads((run / "output" / "used_parameters.toml").read_text())
    for sec, keys in SCHEMA.items():
        assert set(keys) <= set(used[sec]), sec
    assert used["hydro"]["scheme"] == "pressure-entropy"
    assert used["ics"]["lattice"] == "auto" and used["ics"]["spacing"] == "density"
    assert used["hydro"]["n_ngb"] == 5.0 and used["hydro"]["h_max"] == 1.0
    assert used["time"]["dt_max"] == pytest.approx(0.01)
    # the file is itself a valid config for the same run
    from galsph.config import load
    reload = tmp_path / "again"
    reload.mkdir()
    (reload / "config.toml").write_text((run / "output" / "used_parameters.toml").read_text())
    cfg = load(reload / "config.toml")
    assert cfg.hydro["n_ngb"] == 5.0


# -- property-based: random malformed configs --------------------------------------------------
import contextlib
import io
import tempfile
import tomllib
from pathlib import Path

import tomli_w
from hypothesis import HealthCheck, example, given, settings, strategies as st

from galsph import cli
from galsph.config import ICS_SECTION, SCHEMA, Key
from galsph.ics import PROBLEMS

BASE = tomllib.loads(GOOD)
SCHEMAS = dict(SCHEMA) | {ICS_SECTION: PROBLEMS["riemann"][0]}
NAMES = st.from_regex(r"[a-z][a-z_]{0,11}", fullmatch=True)
STRINGS = st.text(st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=8)


def _wrong_type(key: Key):
    """TOML values that no key of this kind accepts."""
    numbers = st.one_of(st.integers(-10 ** 6, 10 ** 6), st.floats(allow_nan=False, width=32))
    tables = st.dictionaries(NAMES, st.integers(), min_size=1, max_size=2)
    if key.kind in ("float", "int"):
        bad = [STRINGS, st.booleans(), st.lists(st.integers(), max_size=3), tables]
        if key.kind == "int":
            bad.append(st.floats(allow_nan=False))        # 3.0 is no integer either
        return st.one_of(*bad)
    if key.kind == "bool":
        return st.one_of(numbers, STRINGS, st.lists(st.booleans(), max_size=2))
    if key.kind == "str":
        return st.one_of(numbers, st.booleans(), st.lists(STRINGS, max_size=2))
    if key.kind == "floats":
        return st.one_of(STRINGS, st.booleans(), tables,
                         st.lists(STRINGS, min_size=1, max_size=3))
    return st.one_of(numbers, STRINGS, st.booleans())          # table


def _out_of_range(key: Key):
    cast = int if key.kind == "int" else float
    options = []
    if key.min is not None:
        options.append(st.integers(1, 10 ** 6).map(lambda d: cast(key.min - d)))
    if key.max is not None:
        options.append(st.integers(1, 10 ** 6).map(lambda d: cast(key.max + d)))
    if key.choices is not None:
        options.append(STRINGS.filter(lambda s: s not in key.choices) if key.kind == "str"
                       else st.integers(5, 99))
    return st.one_of(*options) if options else None


@st.composite
def malformed(draw):
    """(TOML text, what was broken): one guaranteed-invalid change to a valid config."""
    doc = {k: dict(v) for k, v in BASE.items()}
    kind = draw(st.sampled_from(["section", "key", "type", "range", "syntax"]))
    if kind == "section":
        name = draw(NAMES.filter(lambda n: n not in SCHEMAS))
        doc[name] = {"x": 1}
        return tomli_w.dumps(doc), kind
    if kind == "syntax":
        return tomli_w.dumps(doc) + "\n[[[" + draw(STRINGS) + "\n", kind
    sec = draw(st.sampled_from(sorted(SCHEMAS)))
    doc.setdefault(sec, {})
    if kind == "key":
        doc[sec][draw(NAMES.filter(lambda n: n not in SCHEMAS[sec]))] = draw(st.integers())
        return tomli_w.dumps(doc), kind
    keys = sorted(k for k, v in SCHEMAS[sec].items() if kind == "type" or
                  _out_of_range(v) is not None)
    name = draw(st.sampled_from(keys))
    key = SCHEMAS[sec][name]
    doc[sec][name] = draw(_wrong_type(key) if kind == "type" else _out_of_range(key))
    return tomli_w.dumps(doc), f"{kind} of [{sec}] {name}"


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(malformed())
@example((GOOD + '[gravity]\nopening = "\u001e"\n', "control character in a string"))
def test_random_malformed_configs_exit_2_with_one_line(case):
    text, what = case
    with tempfile.TemporaryDirectory() as tmp:
        run = Path(tmp) / "run"
        run.mkdir()
        (run / "config.toml").write_text(text)
        err = io.StringIO()
        with contextlib.redirect_stderr(err):
            rc = cli.main(["run", str(run), "--quiet"])
        lines = err.getvalue().strip().splitlines()
        assert rc == 2, (what, err.getvalue())
        assert len(lines) == 1 and lines[0].startswith("galsph: "), (what, lines)
        assert "config.toml" in lines[0] and "Traceback" not in lines[0], (what, lines)
        assert not (run / "output").exists(), what


def test_restart_check_treats_keys_an_older_checkpoint_lacks_as_defaults():
    from galsph.config import physics_changes
    old = {"hydro": {"gamma": 1.4}, "output": {"interval": 0.1}}
    assert physics_changes(old, {"hydro": {"gamma": 1.4, "conductivity": 0.0},
                                 "turbulence": {"on": False}, "output": {"interval": 0.5}}) == []
    assert physics_changes(old, {"hydro": {"gamma": 1.4, "conductivity": 0.25}}) == \
        [("hydro", "conductivity", 0.0, 0.25)]
    assert physics_changes(old, {"hydro": {"gamma": 1.5}}) == [("hydro", "gamma", 1.4, 1.5)]
