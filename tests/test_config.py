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
    from galsph.physics import SECTIONS
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.toml").write_text(GOOD)
    res = _run(["run", str(run), "--quiet"], tmp_path)
    assert res.returncode == 0, res.stderr
    used = tomllib.loads((run / "output" / "used_parameters.toml").read_text())
    for sec, keys in (SCHEMA | SECTIONS).items():
        assert set(keys) <= set(used[sec]), sec
    assert used["hydro"]["scheme"] == "pressure-entropy"
    assert used["ics"]["lattice"] == "auto" and used["ics"]["spacing"] == "density"
    assert used["hydro"]["n_ngb"] == 5.0 and used["hydro"]["h_max"] == 1.0
    assert used["time"]["dt_max"] == pytest.approx(0.01)
    # the file is itself a valid config for the same run
    reload = tmp_path / "again"
    reload.mkdir()
    (reload / "config.toml").write_text((run / "output" / "used_parameters.toml").read_text())
    cfg = runmod.load_config(reload / "config.toml")
    assert cfg.hydro["n_ngb"] == 5.0


# -- property-based: random malformed configs --------------------------------------------------
import contextlib
import io
import math
import os
import tempfile
import tomllib
from pathlib import Path

import tomli_w
from hypothesis import HealthCheck, example, given, settings, strategies as st

from galsph import cli
from galsph import config as cfgmod, run as runmod
from galsph.config import ICS_SECTION, SCHEMA, ConfigError, Key, toml_repr, plain
from galsph.ics import PROBLEMS
from galsph.physics import SECTIONS

BASE = tomllib.loads(GOOD)
SCHEMAS = dict(SCHEMA) | dict(SECTIONS) | {ICS_SECTION: PROBLEMS["riemann"][0]}
NAMES = st.from_regex(r"[a-z][a-z_]{0,11}", fullmatch=True)
STRINGS = st.text(st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=8)
ODD_NUMBERS = st.sampled_from([math.nan, math.inf, -math.inf, 10 ** 400])   # never allowed


def _wrong_type(key: Key):
    """TOML values that no key of this kind accepts."""
    numbers = st.one_of(st.integers(-10 ** 6, 10 ** 6), st.floats(allow_nan=False, width=32))
    tables = st.dictionaries(NAMES, st.integers(), min_size=1, max_size=2)
    if key.kind in ("float", "int"):
        bad = [STRINGS, st.booleans(), st.lists(st.integers(), max_size=3), tables, ODD_NUMBERS]
        if key.kind == "int":
            bad.append(st.floats())                       # 3.0 is no integer either
            bad.append(st.integers(2 ** 63, 2 ** 70))     # beyond every int key's max
        return st.one_of(*bad)
    if key.kind == "bool":
        return st.one_of(numbers, STRINGS, st.lists(st.booleans(), max_size=2), tables, ODD_NUMBERS)
    if key.kind == "str":
        control = st.text(st.characters(categories=("Cc",)), min_size=1, max_size=3)
        return st.one_of(numbers, st.booleans(), st.lists(STRINGS, max_size=2), tables,
                         ODD_NUMBERS, st.tuples(STRINGS, control).map("".join))
    if key.kind == "floats":
        return st.one_of(STRINGS, st.booleans(), tables, ODD_NUMBERS,
                         st.lists(st.one_of(STRINGS, st.booleans(), tables, ODD_NUMBERS),
                                  min_size=1, max_size=3))
    return st.one_of(numbers, STRINGS, st.booleans(), ODD_NUMBERS,
                     st.lists(st.integers(), max_size=2))          # table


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
    """(TOML text, what was broken, extra CLI arguments): one guaranteed-invalid change to a
    valid config, written into the file or given with --set."""
    doc = {k: dict(v) for k, v in BASE.items()}
    kind = draw(st.sampled_from(["section", "key", "type", "range", "syntax"]))
    if kind == "section":
        name = draw(NAMES.filter(lambda n: n not in SCHEMAS))
        doc[name] = {"x": 1}
        return tomli_w.dumps(doc), kind, []
    if kind == "syntax":
        return tomli_w.dumps(doc) + "\n[[[" + draw(STRINGS) + "\n", kind, []
    sec = draw(st.sampled_from(sorted(SCHEMAS)))
    doc.setdefault(sec, {})
    if kind == "key":
        doc[sec][draw(NAMES.filter(lambda n: n not in SCHEMAS[sec]))] = draw(st.integers())
        return tomli_w.dumps(doc), kind, []
    keys = sorted(k for k, v in SCHEMAS[sec].items() if kind == "type" or
                  _out_of_range(v) is not None)
    name = draw(st.sampled_from(keys))
    key = SCHEMAS[sec][name]
    value = draw(_wrong_type(key) if kind == "type" else _out_of_range(key))
    what = f"{kind} of [{sec}] {name}"
    if draw(st.booleans()):
        return tomli_w.dumps(doc), what, ["--set", f"{sec}.{name}={toml_repr(value)}"]
    doc[sec][name] = value
    return tomli_w.dumps(doc), what, []


def _exit_2_with_one_line(text, args=(), what=""):
    """Run `galsph run` in-process on a run directory holding `text` as its config.toml."""
    with tempfile.TemporaryDirectory() as tmp:
        run = Path(tmp) / "run"
        run.mkdir()
        (run / "config.toml").write_text(text)
        err = io.StringIO()
        with contextlib.redirect_stderr(err):
            rc = cli.main(["run", str(run), "--quiet", *args])
        lines = err.getvalue().strip().splitlines()
        assert rc == 2, (what, err.getvalue())
        assert len(lines) == 1 and lines[0].startswith("galsph: "), (what, lines)
        assert "config.toml" in lines[0] and "Traceback" not in lines[0], (what, lines)
        assert not (run / "output").exists(), what
        return lines[0]


def _ics(line):
    """GOOD with its [ics] problem line replaced."""
    return (GOOD.replace('problem = "riemann"', line), line, [])


# examples that once failed (problem = [] crashed with "unhashable type: 'list'")
FAILED_ONCE = [_ics("problem = []"), _ics("problem = { a = 1 }"), _ics("problem = 3"),
               _ics("problem = true"), _ics("problem = nan"),
               (GOOD + '[gravity]\nopening = "\u001e"\n', "control character in a string", []),
               (GOOD, "problem = [] by --set", ["--set", "ics.problem=[]"]),
               (GOOD, "nested --set", ["--set", "ics.left.rho={ a = 1 }"]),
               (GOOD, "--set into a number", ["--set", "hydro.gamma.x=1"]),
               (GOOD.replace("gamma = 1.4", "gamma = 1" + "0" * 400), "integer beyond float", []),
               ("units = 5\n" + GOOD, "section not a table", []),
               (GOOD.replace("resolution = 32", "resolution = 100000"), "too many particles",
                ["--set", "simulation.dimensions=3", "--set", "simulation.box_size=[2.0, 1.0, 1.0]"]),
               (GOOD + "[output]\ninterval = 1e-300\n", "endless output times", [])]


def _with_examples(test):
    for case in FAILED_ONCE:
        test = example(case)(test)
    return test


@pytest.mark.filterwarnings("error")
@settings(max_examples=150, derandomize=True, database=None, deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(malformed())
@_with_examples
def test_random_malformed_configs_exit_2_with_one_line(case):
    """Deterministic in the default suite (the same examples on every run)."""
    text, what, args = case
    _exit_2_with_one_line(text, args, what)


@pytest.mark.fuzz
@pytest.mark.filterwarnings("error")
@settings(max_examples=int(os.environ.get("GALSPH_FUZZ_EXAMPLES", "20000")), deadline=None,
          suppress_health_check=list(HealthCheck))
@given(malformed())
def test_fuzz_malformed_configs(case):
    """The long randomised hunt (python -m pytest -m fuzz); add what it finds to FAILED_ONCE."""
    text, what, args = case
    _exit_2_with_one_line(text, args, what)


# -- every key of every run directory, every wrong kind of value --------------------------------
ROOT = Path(__file__).resolve().parent.parent
RUNDIRS = sorted(ROOT.glob("runs/*/config.toml"))
# [ics] problem = "file" has no run directory: the 1D Sod run reading an IC file instead
FILE_ICS = {"problem": "file", "path": "ics.hdf5"}


class _Accepted(Exception):
    """The config passed every check (Run.execute was reached)."""


def _resolved(path, ics=None):
    """The config of `path` with every default filled in, as in output/used_parameters.toml."""
    cfg = runmod.load_config(path)
    doc = cfg.as_dict()
    doc[ICS_SECTION] = plain(runmod.ics_params(ics or dict(cfg.ics), path)[1])
    return doc


def _schema(doc, section):
    if section == ICS_SECTION:
        return PROBLEMS[doc[ICS_SECTION]["problem"]][0]
    assert section in SCHEMA or section in SECTIONS, f"[{section}] has no schema"
    return SCHEMA.get(section) or SECTIONS[section]


def _keys(doc):
    """([section] or [section.table], key name, Key, path in doc) of every key, tables walked."""
    for sec, values in doc.items():
        schema = _schema(doc, sec)
        assert set(values) == set(schema), sec
        for name, key in schema.items():
            if key.kind == "table":
                for sub, subkey in key.table.items():
                    yield f"{sec}.{name}", sub, subkey, (sec, name, sub)
            yield sec, name, key, (sec, name)


def _wrong_values(key: Key, path):
    """Values of every kind this key does not accept."""
    if path == (ICS_SECTION, "problem"):
        key = Key("str", choices=tuple(PROBLEMS))
    k = key.kind
    out = [math.nan, math.inf, -math.inf, 10 ** 400, "a\u0001b"]
    out += [[1, 2]] if k != "floats" else [["x"], [True], [math.nan], [[1.0]]]
    out += [{"a": 1}] if k != "table" else []
    out += ["x"] if k != "str" or key.choices is not None else []
    out += [True] if k != "bool" else []
    if k not in ("int", "float", "floats"):
        out += [10 ** 12, -1]
    if k == "int":
        assert key.choices or key.max is not None and key.max < 2 ** 63, \
            f"{path}: an int key needs a max (it may be a size or a loop bound)"
        out += [1.0, 2 ** 63, 10 ** 12 if key.max is not None and key.max < 10 ** 12 else None]
    too_big, negative = (1e300, -1.0) if k != "int" else (None, -1)
    if key.max is not None and too_big is not None and too_big > key.max:
        out.append([too_big] if k == "floats" else too_big)
    if key.min is not None and (key.min > -1 or (key.exclusive_min and key.min == -1)):
        out.append([negative] if k == "floats" else negative)
    return [v for v in out if v is not None]


WALK = [(p.parent.name, p, None) for p in RUNDIRS] + [
    ("file", ROOT / "runs" / "sod_1d" / "config.toml", FILE_ICS)]


@pytest.mark.filterwarnings("error")          # a warning on stderr would be a second line
@pytest.mark.parametrize("name,path,ics", WALK, ids=[w[0] for w in WALK])
def test_every_key_rejects_every_wrong_kind(name, path, ics, tmp_path, monkeypatch):
    """Each key of the resolved config (defaults, [ics] with the problem's schema, nested
    tables) set to each kind of value it does not accept, in the file (checked in-process up
    to Run.execute) and, one value per key, with --set through the CLI: a one-line ConfigError
    naming the file, the key, the value and what is allowed; exit 2; nothing written."""
    def execute(self):
        raise _Accepted()
    monkeypatch.setattr(runmod.Run, "execute", execute)
    doc = _resolved(path, ics)
    run = tmp_path / "run"
    run.mkdir()
    cfile = run / "config.toml"

    def message(raw, sets=()):
        if sets:                                # through the file and the command line
            cfile.write_text(tomli_w.dumps(raw))
            err = io.StringIO()
            with contextlib.redirect_stderr(err):
                rc = cli.main(["run", str(run), "--quiet", *sets])
            line, *more = err.getvalue().splitlines() or [""]
            assert rc == 2 and not more and line.startswith("galsph: "), err.getvalue()
            return line[len("galsph: "):]
        # the run layer as `galsph run` calls it, reading `raw` as config.toml (no file I/O)
        monkeypatch.setattr(cfgmod, "read_toml", lambda path: raw)
        try:
            runmod.Run(run, quiet=True)
        except ConfigError as exc:
            return str(exc)
        raise AssertionError("accepted")

    if name != "file":            # the resolved config is itself a valid config of the run
        with pytest.raises(AssertionError, match="accepted"):
            message(doc)
    cases = 0
    for n, (sec, key_name, key, where) in enumerate(_keys(doc)):
        values = _wrong_values(key, where)
        for i, value in enumerate(values):
            bad = {s: dict(v) for s, v in doc.items()}
            table = bad[where[0]]
            if len(where) == 3:
                table[where[1]] = table = dict(table[where[1]])
            table[where[-1]] = value
            what = f"{name}: [{sec}] {key_name} = {value!r}"
            line = message(bad)
            assert line.startswith(f"{cfile}: [{sec}] {key_name} = "), (what, line)
            assert toml_repr(value)[:50] in line and "must be" in line, (what, line)
            assert "\n" not in line and not (run / "output").exists(), what
            if i == n % len(values):          # one kind per key, a different one each key
                assert message(doc, ["--set", f"{'.'.join(where)}={toml_repr(value)}"]) \
                    == line, what
            cases += 1
    assert cases > 100


def _config_of(rundir, ics=None):
    """The text of runs/<rundir>/config.toml, its [ics] table replaced by `ics` if given."""
    doc = tomllib.loads((ROOT / "runs" / rundir / "config.toml").read_text())
    return tomli_w.dumps(doc | ({ICS_SECTION: ics} if ics else {}))


# values inside their key's range that only fail in what is computed from them
LATE = {
    "IC path is a directory": ("sod_1d", {"problem": "file", "path": "."}, [],
                               '[ics] path = ".": is a directory'),
    "IC file missing": ("sod_1d", {"problem": "file", "path": "none.hdf5"}, [],
                        '[ics] path = "none.hdf5": no such file'),
    "1e15 particles": ("sod", None, ["--set", "ics.resolution=100000"], "[ics] resolution = 100000: would make 3.12e+13 particles"),
    "1e300 cells": ("sod", None, ["--set", "simulation.box_size=[1e300, 1e300, 1e300]"],
                    "would make inf"),
    "ring of 1e12": ("keplerian", None, ["--set", "ics.r_out=1e12"], "would make 3.22e+27"),
    "KH rows": ("kh_contrast10", None, ["--set", "ics.rho_in=1e12"], "would make"),
    "glass": ("gresho", None, ["--set", "ics.lattice=glass", "--set", "ics.resolution=100000"],
              "would make 1e+10"),
    "overflowing density": ("sod", None, ["--set", "ics.left.rho=1e300"],
                            "no usable initial conditions"),
    "vanishing density": ("gresho", None, ["--set", "ics.rho=5e-324"], "[ics]: non-"),
    "endless field updates": ("turbulence", None, ["--set", "turbulence.dt_update=1e-12"],
                              "[turbulence] dt_update = 1e-12: gives 1e+13 field updates"),
    "endless output times": ("sod", None, ["--set", "output.interval=1e-300"],
                             "[output] interval = 1e-300"),
    "infinite energy floor": ("sod", None, ["--set", "hydro.min_temperature=1e300",
                                            "--set", "hydro.mean_molecular_weight=1e-300"],
                              "[hydro] min_temperature = 1e+300"),
    "basename with a slash": ("sod", None, ["--set", "output.basename=a/b"],
                              '[output] basename = "a/b"'),
    "--set into a number": ("sod", None, ["--set", "hydro.gamma.x=1"],
                            "--set hydro.gamma.x: [hydro.gamma] is 1.4, not a table"),
    "basename too long": ("sod", None, ["--set", "output.basename=" + "b" * 300],
                          "at most 235 bytes"),
    "directory name too long": ("sod", None, ["--set", "output.directory=" + "d" * 300],
                                "names of at most 255 bytes"),
    "IC path too long": ("sod_1d", {"problem": "file", "path": "p" * 5000}, [],
                         "cannot be read (File name too long)"),
}


@pytest.mark.filterwarnings("error")
@pytest.mark.parametrize("name", LATE)
def test_values_in_range_that_break_what_follows(name):
    rundir, ics, args, expect = LATE[name]
    line = _exit_2_with_one_line(_config_of(rundir, ics), args, name)
    assert expect in line, line


def test_every_problem_is_walked():
    problems = {tomllib.loads(p.read_text())["ics"]["problem"] for p in RUNDIRS}
    assert problems | {FILE_ICS["problem"]} == set(PROBLEMS)


def test_restart_check_treats_keys_an_older_checkpoint_lacks_as_defaults():
    from galsph.config import physics_changes
    old = {"hydro": {"gamma": 1.4}, "output": {"interval": 0.1}}
    assert physics_changes(old, {"hydro": {"gamma": 1.4, "conductivity": 0.0},
                                 "turbulence": {"on": False}, "output": {"interval": 0.5}},
                           SECTIONS) == []
    assert physics_changes(old, {"hydro": {"gamma": 1.4, "conductivity": 0.25}}) == \
        [("hydro", "conductivity", 0.0, 0.25)]
    assert physics_changes(old, {"hydro": {"gamma": 1.5}}) == [("hydro", "gamma", 1.4, 1.5)]
    # the retired [units]: an older checkpoint continues when it ran in today's units
    units = {"length_in_cm": 3.085677580962325e21, "mass_in_g": 1.98841586e43,
             "velocity_in_cm_per_s": 1.0e5}
    assert physics_changes(old | {"units": units}, {"hydro": {"gamma": 1.4}}) == []
    assert physics_changes(old | {"units": units | {"length_in_cm": 3.0857e24}},
                           {"hydro": {"gamma": 1.4}})[0][:2] == ("units", "length_in_cm")


def test_output_directory_that_is_a_file_is_refused_and_kept(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.toml").write_text(GOOD)
    (run / "output").write_text("a file of the user's")
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        rc = cli.main(["run", str(run), "--quiet", "--overwrite"])
    assert rc == 2 and len(err.getvalue().strip().splitlines()) == 1
    assert '[output] directory = "output": is a file' in err.getvalue()
    assert (run / "output").read_text() == "a file of the user's"
