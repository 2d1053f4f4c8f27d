"""TOML config -> frozen per-section objects, with defaults, validation and used_parameters.toml.

Every key is declared once: the core sections in `SCHEMA`, each physics module's section in that
module (its SCHEMA, passed in as `sections` by the run layer, galsph.physics.SECTIONS).  Unknown
sections or keys, wrong types and out-of-range values raise `ConfigError`, whose message is one
line naming the file, the key and what is allowed.  `[ics]` holds the problem name and that
problem's own keys, validated against the schema the IC generator declares (see galsph.ics).
Checks that need the run's time span (t_end, output times; comoving runs take it from
[cosmology]) are made by galsph.run.configure.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

import tomli_w

from .io.atomic import atomic_text

REQUIRED = object()
INT64 = 2 ** 63 - 1          # the largest integer TOML (and an HDF5 attribute) holds
MAX_OUTPUTS = 100000         # output times a run may have ([output] interval)
MAX_NAME = 255               # bytes in a file or directory name (Linux, macOS)


class ConfigError(ValueError):
    """Bad user input; the message is a single line."""


@dataclass(frozen=True)
class Key:
    kind: str                   # "float", "int", "bool", "str", "floats", "table"
    default: Any = REQUIRED
    choices: tuple | None = None
    min: float | None = None
    max: float | None = None
    exclusive_min: bool = False
    length: tuple | None = None  # allowed list lengths for "floats"
    table: dict | None = None    # sub-schema for "table"
    help: str = ""

    def allowed(self) -> str:
        if self.choices is not None:
            return "one of " + ", ".join(toml_repr(c) for c in self.choices)
        if self.kind == "table":
            return "a table with keys " + ", ".join(self.table)
        what = {"float": "a number", "int": "an integer", "bool": "true or false",
                "str": "a string without control characters",
                "floats": "a list of numbers"}[self.kind]
        if self.length is not None:
            counts = [str(n) for n in self.length]
            what = "a list of " + (" or ".join(counts) if len(counts) < 3 else
                                   ", ".join(counts[:-1]) + " or " + counts[-1]) + " numbers"
        lo, hi = (_bound(b, self.kind) for b in (self.min, self.max))
        if lo is not None and hi is not None:
            what += f" in {'(' if self.exclusive_min else '['}{lo}, {hi}]"
        elif lo is not None:
            what += f" {'>' if self.exclusive_min else '>='} {lo}"
        elif hi is not None:
            what += f" <= {hi}"
        return what


def _bound(b, kind):
    return None if b is None else str(int(b)) if kind == "int" else f"{b:g}"


def _num(lo=None, hi=None, default=REQUIRED, excl=False, kind="float", help=""):
    return Key(kind, default, min=lo, max=hi, exclusive_min=excl, help=help)


SCHEMA: dict[str, dict[str, Key]] = {
    "simulation": {
        "dimensions": Key("int", 3, choices=(1, 2, 3)),
        "box_size": Key("floats", REQUIRED, length=(1, 2, 3), min=0.0, exclusive_min=True),
        "periodic": Key("bool", True),
        "t_begin": _num(0.0, default=0.0, help="physical-time runs (comoving: [cosmology])"),
        "t_end": _num(0.0, default=0.0, help="required for physical-time runs, > t_begin"),
        "seed": _num(0, INT64, default=42, kind="int"),
    },
    "hydro": {
        "scheme": Key("str", "pressure-entropy", choices=("pressure-entropy", "density-entropy")),
        "kernel": Key("str", "cubic", choices=("cubic", "quintic", "wendland_c2", "wendland_c4")),
        "n_ngb": _num(0.0, 1000.0, default=0.0, help="0 = the kernel's default"),
        "gamma": _num(1.0, 10.0, default=5.0 / 3.0, excl=True),
        "viscosity": Key("str", "cullen-dehnen",
                         choices=("cullen-dehnen", "monaghan-balsara", "constant"),
                         help="constant: alpha everywhere (no switch, no Balsara factor)"),
        "alpha": _num(0.0, 10.0, default=0.8, help="Monaghan-Balsara alpha (Cullen-Dehnen "
                                                   "starts at alpha_min)"),
        "alpha_min": _num(0.0, 10.0, default=0.05),
        "alpha_max": _num(0.0, 10.0, default=2.0),
        "viscosity_decay": _num(0.0, 10.0, default=0.05, excl=True),
        "conductivity": _num(0.0, 0.5, default=0.0, help="alpha_C of the artificial conductivity "
                                                         "(0 = off; GIZMO uses 0.25)"),
        "h_tolerance": _num(1e-8, 0.1, default=1e-3),
        "h_max_iterations": _num(5, 1000, default=60, kind="int"),
        "h_min": _num(0.0, default=0.0),
        "h_max": _num(0.0, default=0.0, help="0 = no limit but half the periodic box"),
        "min_u": _num(0.0, default=0.0, help="floor on the specific internal energy (code units)"),
        "min_temperature": _num(0.0, default=0.0, help="floor on the temperature in K (with "
                                                       "mean_molecular_weight)"),
        "mean_molecular_weight": _num(0.0, 100.0, default=0.59, excl=True,
                                      help="mu of min_temperature and of the temperature "
                                           "galsph.analysis.load gives yt (no cooling)"),
    },
    "time": {
        "courant": _num(0.0, 1.0, default=0.1, excl=True),
        "dt_max": _num(0.0, default=0.0, help="0 = t_end - t_begin"),
        "dt_min": _num(0.0, default=0.0, help="a particle needing a shorter step stops the run"),
        "individual": Key("bool", True, help="individual power-of-two steps (false: one global step)"),
        "limiter": Key("bool", True, help="Saitoh & Makino limiter with wake-ups"),
        "eta_grav": _num(0.0, 1.0, default=0.025, excl=True,
                         help="dt = sqrt(2 eta eps / |a|), eps = softening / 2.8"),
    },
    "gravity": {
        "on": Key("bool", False, help="self-gravity of all particles (tree, galsph.gravity)"),
        "G": _num(0.0, default=0.0, help="gravitational constant in code units; 0 = the "
                                         "physical value (kpc, 1e10 Msun, km/s)"),
        "opening": Key("str", "bh", choices=("bh", "relative")),
        "theta": _num(0.0, 2.0, default=0.7, excl=True),
        "err_tol_force": _num(0.0, 1.0, default=0.005, excl=True),
        "pm_mesh": _num(0, 1024, default=0, kind="int",
                        help="TreePM mesh cells per side in periodic boxes (0 = the power of "
                             "two >= N^(1/3), at least 16)"),
        "softening": Key("table", {"gas": 0.0, "dm": 0.0, "stars": 0.0},
                         table={"gas": _num(0.0, default=0.0), "dm": _num(0.0, default=0.0),
                                "stars": _num(0.0, default=0.0)},
                         help="spline-kernel support length per type (Newtonian beyond it); "
                              "comoving in comoving runs"),
        "max_physical_softening": Key("table", {"gas": 0.0, "dm": 0.0, "stars": 0.0},
                                      table={"gas": _num(0.0, default=0.0),
                                             "dm": _num(0.0, default=0.0),
                                             "stars": _num(0.0, default=0.0)},
                                      help="comoving runs: the largest physical support length "
                                           "per type, eps(a) = min(softening, this / a); 0 = "
                                           "no cap"),
    },
    "output": {
        "times": Key("floats", default=[], help="snapshot times (physical-time runs)"),
        "redshifts": Key("floats", default=[], help="snapshot redshifts (comoving runs)"),
        "scale_factors": Key("floats", default=[], help="snapshot scale factors (comoving runs)"),
        "interval": _num(0.0, default=0.0, help="snapshot every this much of the timeline (t, "
                                                "or ln a when comoving); 0 = only the listed "
                                                "times and the end"),
        "directory": Key("str", "output"),
        "basename": Key("str", "snapshot"),
        "energy_every": _num(1, INT64, default=1, kind="int"),
        "progress": Key("bool", True, help="progress line on the terminal (also --quiet)"),
    },
    "restart": {
        "every_minutes": _num(0.0, default=60.0, help="checkpoint every this many minutes of "
                                                     "wall time (0 = never)"),
        "every_steps": _num(0, INT64, default=0, kind="int", help="checkpoint every this many steps "
                                                           "(0 = never)"),
        "keep": _num(1, 1000, default=2, kind="int", help="newest checkpoints kept"),
        "max_run_time": _num(0.0, default=0.0, help="wall-clock hours this process may run: "
                                                    "checkpoint and exit 3 before they run out "
                                                    "(0 = no limit)"),
    },
}

# what a restart may change: everything else must equal the checkpoint's value (DESIGN §4.5)
RESTART_MUTABLE = {"output": None, "restart": None, "simulation": ("t_end",),
                   "cosmology": ("a_end", "z_end")}

# sections of older versions, with the only values the code now runs with: a checkpoint that
# has them continues, one with other values is refused
RETIRED = {"units": {"length_in_cm": 3.085677580962325e21, "mass_in_g": 1.98841586e43,
                     "velocity_in_cm_per_s": 1.0e5}}

ICS_SECTION = "ics"


def _check(value, key: Key, section: str, name: str, file: str):
    """Validate one value against its Key; returns the normalised value."""
    where = f"[{section}] {name}"
    given = value

    def fail():
        shown = toml_repr(given)
        if len(shown) > 80:
            shown = shown[:60] + f"... ({len(shown)} characters)"
        raise ConfigError(f"{file}: {where} = {shown}: must be {key.allowed()}")

    def number(v):
        """v as a finite float, or None if it is no number (bool, text, ...) or out of range."""
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            return None
        try:
            v = float(v)
        except OverflowError:          # an integer beyond the float range
            return None
        return v if math.isfinite(v) else None

    k = key.kind
    if k == "bool":
        if not isinstance(value, bool):
            fail()
        return value
    if k == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            fail()
    elif k == "float":
        value = number(value)
        if value is None:
            fail()
    elif k == "str":
        if not isinstance(value, str) or not value.isprintable():
            fail()
    elif k == "floats":
        if not isinstance(value, list):
            fail()
        floats = [number(v) for v in value]
        if None in floats or (key.length is not None and len(floats) not in key.length):
            fail()
        value = floats
        for v in value:
            if key.min is not None and (v < key.min or (key.exclusive_min and v == key.min)):
                fail()
            if key.max is not None and v > key.max:
                fail()
        return value
    elif k == "table":
        if not isinstance(value, dict):
            fail()
        return MappingProxyType(parse_section(value, key.table, file, f"{section}.{name}"))
    if key.choices is not None and value not in key.choices:
        fail()
    if k in ("int", "float"):
        if key.min is not None and (value < key.min or (key.exclusive_min and value == key.min)):
            fail()
        if key.max is not None and value > key.max:
            fail()
    return value


def toml_repr(value) -> str:
    """A value as the user wrote it in TOML (true/false, "text", numbers, lists)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):      # escaped so that the message stays one printable line
        return '"' + "".join("\\" + ch if ch in '"\\' else
                             f"\\u{ord(ch):04x}" if not ch.isprintable() else ch
                             for ch in value) + '"'
    if isinstance(value, list):
        return "[" + ", ".join(toml_repr(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {toml_repr(v)}" for k, v in value.items()) + "}"
    return repr(value)


def parse_section(raw: dict, schema: dict[str, Key], file: str, section: str) -> dict:
    """Values of one section with defaults filled in; raises ConfigError on any bad key."""
    if not isinstance(raw, dict):
        raise ConfigError(f"{file}: {section} = {toml_repr(raw)}: must be a table [{section}] "
                          "with keys " + ", ".join(schema))
    out = {}
    for name, value in raw.items():
        if name not in schema:
            raise ConfigError(f"{file}: [{section}] unknown key {name!r}; allowed keys: "
                              + ", ".join(schema))
        out[name] = _check(value, schema[name], section, name, file)
    for name, key in schema.items():
        if name not in out:
            if key.default is REQUIRED:
                raise ConfigError(f"{file}: [{section}] {name} is required: {key.allowed()}")
            out[name] = key.default.copy() if isinstance(key.default, list) else key.default
    return out


@dataclass(frozen=True)
class Config:
    file: str
    simulation: MappingProxyType
    hydro: MappingProxyType
    time: MappingProxyType
    gravity: MappingProxyType
    output: MappingProxyType
    restart: MappingProxyType
    modules: dict                  # module section name -> MappingProxyType of its keys
    ics: MappingProxyType          # raw; validated by the problem's own schema in run.py

    def section(self, name) -> MappingProxyType:
        """A core or module section by name."""
        return self.modules[name] if name in self.modules else getattr(self, name)

    def as_dict(self) -> dict:
        return {s: plain(getattr(self, s)) for s in SCHEMA} | \
            {s: plain(v) for s, v in self.modules.items()} | {ICS_SECTION: plain(self.ics)}


def read_toml(path: Path) -> dict:
    path = Path(path)
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except (tomllib.TOMLDecodeError, ValueError) as exc:    # also: not UTF-8, a huge integer
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot be read ({exc.strerror})") from None


def from_dict(raw: dict, file: str, overrides: dict | None = None,
              sections: dict | None = None) -> Config:
    """Validate a parsed TOML document (plus `section.key` overrides) into a Config; sections:
    the modules' {section name: schema}."""
    schemas = dict(SCHEMA) | dict(sections or {})
    raw = {k: (dict(v) if isinstance(v, dict) else v) for k, v in raw.items()}
    for dotted, value in (overrides or {}).items():     # section.key or section.table.key
        *path, key = dotted.split(".")
        table = raw
        for i, name in enumerate(path):
            inner = table.setdefault(name, {})
            if not isinstance(inner, dict):
                raise ConfigError(f"{file}: --set {dotted}: [{'.'.join(path[:i + 1])}] is "
                                  f"{toml_repr(inner)}, not a table")
            table[name] = inner = dict(inner)
            table = inner
        table[key] = value
    for name in raw:
        if name not in schemas and name != ICS_SECTION:
            raise ConfigError(f"{file}: unknown section [{toml_repr(name)[1:-1]}]; allowed sections: "
                              + ", ".join([*schemas, ICS_SECTION]))
    sections = {name: MappingProxyType(parse_section(raw.get(name, {}), schema, file, name))
                for name, schema in schemas.items()}
    ics = raw.get(ICS_SECTION)
    if not isinstance(ics, dict):
        given = "is required" if ics is None else f"= {toml_repr(ics)}: must be"
        raise ConfigError(f"{file}: [ics] {given} a table with problem = ... and its "
                          "parameters")
    sim = sections["simulation"]
    if len(sim["box_size"]) != sim["dimensions"]:
        raise ConfigError(f"{file}: [simulation] box_size = {toml_repr(sim['box_size'])}: must "
                          f"have one entry per dimension (dimensions = {sim['dimensions']})")
    hyd = sections["hydro"]
    if hyd["alpha_min"] > hyd["alpha_max"]:
        raise ConfigError(f"{file}: [hydro] alpha_min = {hyd['alpha_min']:g}: must be <= "
                          f"alpha_max = {hyd['alpha_max']:g}")
    out = sections["output"]
    base = out["basename"]
    if not base or "/" in base or base in (".", "..") or len(base.encode()) > MAX_NAME - 20:
        raise ConfigError(f"{file}: [output] basename = {toml_repr(base)}: must be a file name "
                          f"(not empty, no '/', at most {MAX_NAME - 20} bytes)")
    grav = sections["gravity"]
    if grav["on"] and grav["softening"]["gas"] <= 0:
        raise ConfigError(f"{file}: [gravity] softening.gas = {grav['softening']['gas']:g}: must "
                          "be > 0 when gravity is on (spline support length)")
    d = sections["output"]["directory"]
    if (not d or Path(d).is_absolute() or ".." in Path(d).parts or Path(d) == Path(".")
            or any(len(part.encode()) > MAX_NAME for part in Path(d).parts)):
        raise ConfigError(f"{file}: [output] directory = {toml_repr(d)}: must be a relative "
                          f"path inside the run directory (no '..', names of at most {MAX_NAME} "
                          "bytes)")
    tm = sections["time"]
    if tm["dt_min"] > 0 and tm["dt_max"] > 0 and tm["dt_min"] > tm["dt_max"]:
        raise ConfigError(f"{file}: [time] dt_min = {tm['dt_min']:g}: must be <= dt_max")
    core = {k: v for k, v in sections.items() if k in SCHEMA}
    modules = {k: v for k, v in sections.items() if k not in SCHEMA}
    return Config(file=file, ics=MappingProxyType(ics), modules=modules, **core)


def load(path, overrides: dict | None = None, sections: dict | None = None) -> Config:
    return from_dict(read_toml(path), str(path), overrides, sections)


def write_used(config: Config, resolved_ics: dict, path: Path, resolved: dict | None = None):
    """Write every parameter with its resolved value (defaults included, `0 = default` keys
    replaced by the values used), so the file is itself a valid config for the same run."""
    doc = config.as_dict()
    doc[ICS_SECTION] = plain(resolved_ics)
    for sec, values in (resolved or {}).items():
        doc[sec].update(values)
    text = "# galsph: every parameter of this run with its resolved value\n" + tomli_w.dumps(doc)
    atomic_text(path, text)


def physics_changes(old: dict, new: dict, sections: dict | None = None
                    ) -> list[tuple[str, str, Any, Any]]:
    """(section, key, old value, new value) of every setting a restart may not change.  A key
    the checkpoint's (older) config does not have counts as its default, so a newer galsph
    continues an older run as long as the new settings keep their defaults; a retired section
    counts as absent when it has the values the code now runs with.  sections: the modules'
    schemas (for their defaults)."""
    schemas = dict(SCHEMA) | dict(sections or {})
    out = []
    old = dict(old)
    for sec, values in RETIRED.items():
        if sec in old and sec not in new and all(old[sec].get(k, v) == v
                                                 for k, v in values.items()):
            del old[sec]
    for sec in sorted(set(old) | set(new)):
        mutable = RESTART_MUTABLE.get(sec, ())
        if sec in RESTART_MUTABLE and mutable is None:
            continue
        a, b = old.get(sec, {}), new.get(sec, {})
        for key in sorted(set(a) | set(b)):
            if key in mutable:
                continue
            schema = schemas.get(sec, {}).get(key)
            was = a.get(key, plain(schema.default) if key not in a and schema is not None
                        and schema.default is not REQUIRED else None)
            if was != b.get(key):
                out.append((sec, key, was, b.get(key)))
    return out


def plain(v):
    if isinstance(v, (dict, MappingProxyType)):
        return {k: plain(x) for k, x in v.items()}
    return v
