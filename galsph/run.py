"""A run directory: config -> ICs or a checkpoint -> integrator -> snapshots, checkpoints,
energy.csv, timesteps.csv, log, progress."""
from __future__ import annotations

import math
import os
import shutil
import signal
import sys
import threading
import time as wallclock
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import __version__
from . import config as cfgmod
from . import kernels, units
from . import timestep as ts
from . import warm
from .checks import check_particles
from .config import ConfigError
from .io import checkpoint as ckpt
from .hydro import DEFAULT_NGB, Hydro, HydroError, HydroParams, periodic_h_limit
from .integrator import Integrator, StateError
from .particles import DEFAULTED, FIELDS
from .io.snapshot import flatten_params, read_header, write_snapshot


class RunError(RuntimeError):
    """The run stopped on a physical/numerical failure (exit code 1, diagnostic snapshot written)."""


@dataclass
class Setup:
    config: cfgmod.Config
    ics: dict
    hydro_params: HydroParams
    period: np.ndarray
    box: np.ndarray
    parts: object = None     # from build_ics (not on --restart)
    thermal: dict = None     # {"u": array} or {"A": array}
    modules: dict = None     # physics section name -> module (galsph.physics.MODULES)
    u_min: float = 0.0       # the energy floor: [hydro] min_u or min_temperature, the larger
    cosmology: object = None  # physics.cosmology.Comoving, or None (physical time)
    span: tuple = (0.0, 1.0)  # the timeline [begin, end]: t, or ln a when comoving
    outputs: list = None     # snapshot points on the timeline, after the begin, the end included


def _problems():
    from galsph.ics import PROBLEMS     # registry read by the run layer only (DESIGN §1)
    return PROBLEMS


def module_sections() -> dict:
    """The physics modules' config sections {name: schema}."""
    from galsph.physics import SECTIONS     # registry read by the run layer only (DESIGN §1)
    return SECTIONS


def load_config(path, overrides: dict | None = None):
    """A config file validated with the modules' sections (no cross-section checks)."""
    return cfgmod.load(path, overrides, module_sections())


def configure(rundir: Path, overrides: dict | None = None, raw: dict | None = None) -> Setup:
    """Validate the config (the TOML file, or `raw` read from it and amended) without the ICs."""
    rundir = Path(rundir)
    if not rundir.is_dir():
        raise ConfigError(f"{rundir}: not a run directory (no such directory)")
    cfile = rundir / "config.toml"
    if raw is None:
        raw = cfgmod.read_toml(cfile)
    cfg = cfgmod.from_dict(raw, str(cfile), overrides, module_sections())
    sim, hyd = cfg.simulation, cfg.hydro
    dim = sim["dimensions"]
    box = np.zeros(3)
    box[:dim] = sim["box_size"]
    period = box.copy() if sim["periodic"] else np.zeros(3)
    n_ngb = hyd["n_ngb"] or DEFAULT_NGB[hyd["kernel"]][dim - 1]
    kid = kernels.KERNELS[hyd["kernel"]]
    n_self = kernels.kappa(dim) * kernels.sigma(kid, dim) * kernels.w_and_dw(0.0, kid, dim)[0]
    if n_ngb < 1.25 * n_self:
        raise ConfigError(f"{cfile}: [hydro] n_ngb = {n_ngb:g}: must be >= {1.25 * n_self:.3g} "
                          f"for the {hyd['kernel']} kernel in {dim}D (the particle itself "
                          f"counts {n_self:.3g})")
    if cfg.gravity["on"] and period.any() and not (dim == 3 and np.all(box == box[0])):
        raise ConfigError(f"{cfile}: [simulation] box_size = {cfgmod.toml_repr(sim['box_size'])}: "
                          "periodic gravity needs a cube in 3D (TreePM mesh); use periodic = "
                          "false for other boxes")
    hp = HydroParams(scheme=hyd["scheme"], kernel=hyd["kernel"], dim=dim, n_ngb=n_ngb,
                     gamma=hyd["gamma"], viscosity=hyd["viscosity"], alpha=hyd["alpha"],
                     alpha_min=hyd["alpha_min"], alpha_max=hyd["alpha_max"],
                     viscosity_decay=hyd["viscosity_decay"], conductivity=hyd["conductivity"],
                     h_tolerance=hyd["h_tolerance"],
                     h_max_iterations=hyd["h_max_iterations"], h_min=hyd["h_min"],
                     h_max=hyd["h_max"] or np.inf)
    with np.errstate(all="ignore"):
        u_floor = units.u_from_temperature(hyd["min_temperature"], hyd["mean_molecular_weight"],
                                           hyd["gamma"]) if hyd["min_temperature"] > 0 else 0.0
    if not np.isfinite(u_floor):
        raise ConfigError(f"{cfile}: [hydro] min_temperature = {hyd['min_temperature']:g}: with "
                          f"mean_molecular_weight = {hyd['mean_molecular_weight']:g} it gives "
                          "an infinite energy floor; must be smaller")
    s = Setup(cfg, dict(cfg.ics), hp, period, box, u_min=max(hyd["min_u"], u_floor))
    from galsph.physics import cosmology
    try:
        s.cosmology = cosmology.from_config(cfg.section("cosmology"),
                                            {"gamma": hyd["gamma"], "dim": dim})
    except ValueError as exc:
        raise ConfigError(f"{cfile}: [cosmology] {exc}") from None
    s.span, s.outputs = timeline(cfg, raw, s.cosmology)
    s.modules = make_modules(cfg, dim, box, s)
    return s


def timeline(cfg, raw, cosmo) -> tuple[tuple, list]:
    """The run's timeline span ([simulation] t_begin, t_end, or ln a of [cosmology]) and its
    snapshot points (the listed times, redshifts or scale factors, every interval, the end)."""
    sim, out, f = cfg.simulation, cfg.output, cfg.file
    if cosmo is not None:
        given = [k for k in ("t_begin", "t_end") if sim[k] != 0]
        if given:
            raise ConfigError(f"{f}: [simulation] {given[0]} = {sim[given[0]]:g}: not used by a "
                              "comoving run; give [cosmology] a_begin/z_begin and a_end/z_end")
        if out["times"]:
            raise ConfigError(f"{f}: [output] times = {cfgmod.toml_repr(out['times'])}: a "
                              "comoving run takes redshifts or scale_factors")
        a0, a1 = cosmo.a_begin, cosmo.a_end
        points = []
        for key, to_a in (("redshifts", lambda z: 1.0 / (1.0 + z)), ("scale_factors", float)):
            for v in out[key]:
                a = to_a(v) if v > -1 else -1.0
                if not a0 < a <= a1 * (1 + 1e-12):
                    raise ConfigError(f"{f}: [output] {key} contains {v:g}: must be in the run "
                                      f"(a in ({a0:.6g}, {a1:.6g}], z in [{1 / a1 - 1:.6g}, "
                                      f"{1 / a0 - 1:.6g}))")
                points.append(min(math.log(a), math.log(a1)))
        span = (math.log(a0), math.log(a1))
    else:
        for key in ("redshifts", "scale_factors"):
            if out[key]:
                raise ConfigError(f"{f}: [output] {key} = {cfgmod.toml_repr(out[key])}: needs "
                                  "[cosmology] on = true (use times)")
        if sim["t_end"] <= sim["t_begin"]:
            what = "is required" if "t_end" not in raw.get("simulation", {}) else \
                f"= {sim['t_end']:g}"
            raise ConfigError(f"{f}: [simulation] t_end {what}: must be > t_begin = "
                              f"{sim['t_begin']:g} (or [cosmology] on = true with a_end)")
        for t in out["times"]:
            if not sim["t_begin"] <= t <= sim["t_end"]:
                raise ConfigError(f"{f}: [output] times contains {t:g}: must be in "
                                  f"[t_begin, t_end] = [{sim['t_begin']:g}, {sim['t_end']:g}]")
        points = list(out["times"])
        span = (sim["t_begin"], sim["t_end"])
    t0, t1 = span
    length = t1 - t0
    if out["interval"] > 0 and length / out["interval"] > cfgmod.MAX_OUTPUTS:
        what = "ln a" if cosmo is not None else "[t_begin, t_end]"
        raise ConfigError(f"{f}: [output] interval = {out['interval']:g}: gives "
                          f"{length / out['interval']:.3g} snapshots in {what}; must be >= "
                          f"{length / cfgmod.MAX_OUTPUTS:.3g} (at most {cfgmod.MAX_OUTPUTS})")
    times = set(points)
    if out["interval"] > 0:
        k = 1
        while t0 + k * out["interval"] < t1 - 1e-12 * max(abs(t1), length):
            times.add(t0 + k * out["interval"])
            k += 1
    times.add(t1)
    return span, sorted(t for t in times if t > t0)


def make_modules(cfg, dim, box, s) -> dict:
    """The configured physics modules: {section name: module} (galsph.coupling protocol).  A
    module's from_config rejects values that only fail together (ValueError "key = value: must
    be ..."), reported as [section]."""
    from galsph.physics import MODULES      # registry read by the run layer only (DESIGN §1)
    setup = {"dim": dim, "box": box, "G_physical": units.G_CODE,
             "periodic": bool(s.period.any()), "comoving": s.cosmology is not None,
             "t_begin": s.span[0], "t_end": s.span[1], "gamma": s.hydro_params.gamma,
             "u_min": s.u_min, "rundir": str(Path(cfg.file).parent),
             "cosmology": dict(cfg.section("cosmology")) if s.cosmology is not None else None}
    out = {}
    setup["modules"] = out          # those built so far (registry order): star formation's
    #                                 multiphase gas takes over from the cooling module
    for name, module in MODULES.items():
        try:
            m = module.from_config(cfg.section(name), setup)
        except ValueError as exc:
            raise ConfigError(f"{cfg.file}: [{name}] {exc}") from None
        if m is not None:
            out[name] = m
    return out


def ics_params(ics: dict, cfile) -> tuple[str, dict]:
    """The [ics] problem name and its parameters, validated against the problem's schema."""
    problems = _problems()
    name = ics.get("problem")
    if not isinstance(name, str) or name not in problems:
        given = "is required:" if name is None else f"= {cfgmod.toml_repr(name)}:"
        raise ConfigError(f"{cfile}: [ics] problem {given} must be one of "
                          + ", ".join(f'"{k}"' for k in problems))
    return name, cfgmod.parse_section(ics, problems[name][0], str(cfile), "ics")


def module_fields(s: Setup) -> list:
    """(name, galsph.coupling.Field) of every field the run's modules add."""
    return [(k, f) for m in s.modules.values() for k, f in m.FIELDS.items()]


def build_ics(s: Setup, rundir: Path) -> None:
    """Make the ICs of `s` ([ics] problem), validate them and fill s.parts, s.thermal."""
    cfile = Path(rundir) / "config.toml"
    cfg = s.config
    from galsph.ics.file import ICFileError
    from galsph.ics.lattice import MAX_PARTICLES, TooManyParticles
    name, s.ics = ics_params(s.ics, cfile)
    make = _problems()[name][1]
    given = ", ".join(f"{k} = {cfgmod.toml_repr(cfgmod.plain(v))}" for k, v in cfg.ics.items()
                      if k != "problem")
    sim = cfg.simulation
    dim = s.hydro_params.dim
    ctx = {"dim": dim, "box": s.box, "gamma": s.hydro_params.gamma, "n_ngb": s.hydro_params.n_ngb,
           "seed": sim["seed"], "rundir": Path(rundir), "periodic": sim["periodic"],
           "period": s.period, "scheme": s.hydro_params.scheme,
           "potential": s.modules.get("potential"), "comoving": s.cosmology is not None,
           "module_fields": module_fields(s)}
    if s.cosmology is not None:
        c = cfg.section("cosmology")
        ctx |= {"a_begin": s.cosmology.a_begin, "Omega0": c["Omega0"],
                "OmegaLambda": c["OmegaLambda"], "OmegaBaryon": c["OmegaBaryon"],
                "HubbleParam": c["HubbleParam"], "H0": s.cosmology.H0, "G": units.G_CODE,
                "cosmology": s.cosmology}
    try:
        with np.errstate(all="ignore"):                 # check_particles names what went wrong
            parts = make(s.ics, ctx)
    except ICFileError as exc:                          # names the IC file itself
        raise ConfigError(str(exc)) from None
    except TooManyParticles as exc:
        key = "resolution" if "resolution" in s.ics else "problem"
        raise ConfigError(f"{cfile}: [ics] {key} = {cfgmod.toml_repr(s.ics[key])}: would make "
                          f"{exc} particles with [simulation] box_size = "
                          f"{cfgmod.toml_repr(sim['box_size'])} and [ics] {given}; must give at "
                          f"most {MAX_PARTICLES:.3g} (the memory of this machine)") from None
    except ValueError as exc:
        raise ConfigError(f"{cfile}: [ics] {exc}") from None
    except MemoryError:
        raise ConfigError(f"{cfile}: [ics] problem = \"{name}\" ({given}): not enough memory "
                          "for these initial conditions") from None
    except ArithmeticError as exc:                      # a value too large or too small
        raise ConfigError(f"{cfile}: [ics] problem = \"{name}\" ({given}): no usable initial "
                          f"conditions from these values ({exc.__class__.__name__}: {exc}); a "
                          "value is too large or too small") from None
    thermal = {k: parts.extra.pop(k) for k in ("u", "A") if k in parts.extra}
    if len(thermal) != 1:
        raise RuntimeError(f"IC generator {name!r} must set exactly one of extra['u'], extra['A']")
    source = f"{cfile}: [ics]"
    if name == "file":
        source = Path(s.ics["path"]) if Path(s.ics["path"]).is_absolute() else \
            Path(rundir) / s.ics["path"]
    try:
        with np.errstate(all="ignore"):
            check_particles(parts, thermal, dim=dim, box=s.box, periodic=sim["periodic"])
    except ValueError as exc:
        raise ConfigError(f"{source}: {exc}") from None
    if float(np.max(parts.h)) >= periodic_h_limit(s.period):
        raise ConfigError(f"{cfile}: [simulation] box_size = {cfgmod.toml_repr(sim['box_size'])}: "
                          f"too small for [hydro] n_ngb = {s.hydro_params.n_ngb:g} at this "
                          f"resolution (support radius {float(np.max(parts.h)):.3g} must stay "
                          f"below half the shortest periodic side)")
    if s.cosmology is not None:          # ICs give peculiar velocities: p = a v_pec
        parts.vel *= s.cosmology.a_begin
    s.parts, s.thermal = parts, thermal


def prepare(rundir: Path, overrides: dict | None = None, from_snapshot=None) -> Setup:
    """Validate the config and build the ICs (from `from_snapshot` if given: its particles,
    starting at its time); touches nothing on disk."""
    raw = None
    if from_snapshot is not None:
        raw = snapshot_start(Path(rundir) / "config.toml", Path(from_snapshot))
    s = configure(rundir, overrides, raw)
    build_ics(s, rundir)
    return s


def snapshot_start(cfile: Path, snap: Path) -> dict:
    """The raw config of a run restarted from a snapshot: [ics] from the file, the start at its
    Time (t_begin, or the scale factor a_begin of a comoving run), output points before it
    dropped (as GADGET does for a restart from a snapshot)."""
    raw = cfgmod.read_toml(cfile)
    if not all(isinstance(raw.get(k, {}), dict) for k in ("simulation", "output", "cosmology")):
        return raw                      # from_dict names the section that is not a table
    if not snap.is_file():
        raise ConfigError(f"{snap}: no such snapshot file")
    try:
        t = float(read_header(snap).get("Time", 0.0))
    except (OSError, ValueError) as exc:
        raise ConfigError(f"{snap}: not a readable snapshot ({exc})") from None
    out = dict(raw.get("output", {}))
    cosmo = dict(raw.get("cosmology", {}))
    number = lambda v: isinstance(v, (int, float)) and not isinstance(v, bool)
    if cosmo.get("on") is True:
        cosmo.pop("z_begin", None)
        cosmo["a_begin"] = t
        raw["cosmology"] = cosmo
        for key, later in (("redshifts", lambda z: 1.0 / (1.0 + z) > t if z > -1 else True),
                           ("scale_factors", lambda a: a > t)):
            if isinstance(out.get(key), list):
                out[key] = [x for x in out[key] if not number(x) or later(x)]
    else:
        sim = dict(raw.get("simulation", {}))
        if number(sim.get("t_end")) and t >= sim["t_end"]:
            raise ConfigError(f"{cfile}: [simulation] t_end = {sim['t_end']:g}: must be > the "
                              f"snapshot's Time = {t:g} ({snap})")
        sim["t_begin"] = t
        raw["simulation"] = sim
        if isinstance(out.get("times"), list):
            out["times"] = [x for x in out["times"] if not number(x) or x > t]
    raw["output"] = out
    raw["ics"] = {"problem": "file", "path": str(snap.resolve())}
    return raw


def _duration(seconds: float) -> str:
    """12 s, 3.5 min, 2.1 h."""
    if seconds < 120:
        return f"{seconds:.0f} s"
    return f"{seconds / 60:.1f} min" if seconds < 7200 else f"{seconds / 3600:.1f} h"


def grav_const(s: Setup) -> float:
    return s.config.gravity["G"] or units.G_CODE


def write_run_snapshot(path, s: Setup, integ: Integrator, extra_header=None) -> None:
    """A snapshot of the integrator's state with the run's header (comoving conventions when
    comoving) and its resolved parameters."""
    cfg = s.config
    params = flatten_params(cfg.as_dict() | {"ics": cfgmod.plain(s.ics)})
    comoving = s.cosmology is not None
    cosmo = None
    if comoving:
        c = cfg.section("cosmology")
        cosmo = {k: c[k] for k in ("Omega0", "OmegaLambda", "OmegaBaryon", "HubbleParam")}
        cosmo["Omega_Radiation"] = s.cosmology.Omega_radiation
    flags = {"Flag_Cooling": 1} if "cooling" in s.modules else {}
    extra_header = flags | (extra_header or {})
    write_snapshot(path, integ.parts, time=integ.a if comoving else integ.t, box_size=s.box,
                   dimensions=s.hydro_params.dim, gamma=s.hydro_params.gamma,
                   scheme=s.hydro_params.scheme, kernel=s.hydro_params.kernel, params=params,
                   periodic=cfg.simulation["periodic"], grav_const=grav_const(s),
                   comoving=comoving, cosmology=cosmo, extra_header=extra_header,
                   module_fields=module_fields(s))


def pm_mesh(s: Setup, n=None) -> int:
    """TreePM mesh cells per side: [gravity] pm_mesh, or (0) the power of two >= n^(1/3) (n: the
    particles at the start, default the setup's); 0 without periodic gravity."""
    g = s.config.gravity
    if not (g["on"] and s.period[0] > 0):
        return 0
    from .gravity import periodic_mesh
    return g["pm_mesh"] or periodic_mesh(s.parts.n if n is None else n)


def make_gravity(s: Setup, pm_mesh=0):
    """The run's self-gravity (galsph.gravity.Gravity; None when [gravity] on = false), with
    pm_mesh cells per side of the PM mesh in a periodic box."""
    g = s.config.gravity
    if not g["on"]:
        return None
    from .gravity import Gravity
    return Gravity(grav_const(s), g["opening"], g["theta"], g["err_tol_force"],
                   dict(g["softening"]), box_size=float(s.period[0]), pm_mesh=pm_mesh,
                   max_physical=dict(g["max_physical_softening"]))


def make_integrator(s: Setup, gravity=None) -> Integrator:
    """The integrator of a validated set-up (`galsph run`, `galsph ics`, bench/): its scheme,
    timestep settings, gravity (built by the caller: it needs the run's PM mesh), physics
    modules and cosmology."""
    tm = s.config.time
    t0, t1 = s.span
    return Integrator(s.parts, Hydro(s.hydro_params, s.period), s.period, courant=tm["courant"],
                      dt_max=tm["dt_max"] or (t1 - t0), dt_min=tm["dt_min"], t_begin=t0,
                      individual=tm["individual"], limiter=tm["limiter"], u_min=s.u_min,
                      gravity=gravity, eta_grav=tm["eta_grav"], modules=list(s.modules.values()),
                      cosmology=s.cosmology, seed=s.config.simulation["seed"])


@dataclass
class Outcome:
    written: list            # snapshots written by this process
    stopped: str | None      # why the run stopped before t_end (None: it finished)
    checkpoint: Path | None  # the last checkpoint written


class Run:
    """One invocation of `galsph run`: a fresh run, a --restart from the newest valid checkpoint,
    or a start --from-snapshot.  Checkpoints (DESIGN §4.5) every [restart] every_steps steps and
    every_minutes of wall time, at the start and the end, and when the run is asked to stop: SIGTERM/SIGINT,
    a file RUNDIR/STOP, --max-steps, or [restart] max_run_time about to run out."""

    def __init__(self, rundir, overrides=None, overwrite=False, quiet=False, restart=False,
                 from_snapshot=None, max_steps=0):
        self.rundir = Path(rundir)
        self.restart = restart
        self.notes = []              # messages for the log once it is open
        raw = None if restart or from_snapshot is None else \
            snapshot_start(self.rundir / "config.toml", Path(from_snapshot))
        self.setup = configure(self.rundir, overrides, raw)
        cfg = self.setup.config
        self.outdir = self.rundir / cfg.output["directory"]
        shown = cfgmod.toml_repr(cfg.output["directory"])
        try:
            inside = self.outdir.resolve()
            not_dir = self.outdir.exists() and not self.outdir.is_dir()
        except OSError as exc:
            raise ConfigError(f"{self.rundir / 'config.toml'}: [output] directory = {shown}: "
                              f"cannot be used ({exc.strerror})") from None
        if not_dir:
            raise ConfigError(f"{self.rundir / 'config.toml'}: [output] directory = {shown}: "
                              "is a file; must be a directory (or not exist yet)")
        if inside == self.rundir.resolve() or self.rundir.resolve() not in inside.parents:
            raise ConfigError(f"{self.rundir / 'config.toml'}: [output] directory = {shown}: "
                              "must be inside the run directory")
        if restart:
            self._find_checkpoint()
        elif self.outdir.exists() and any(self.outdir.iterdir()):
            if not overwrite:
                raise ConfigError(f"{self.outdir}: output directory exists and is not empty; "
                                  "use --overwrite to replace it or --restart to continue it")
            if from_snapshot is not None and inside in Path(from_snapshot).resolve().parents:
                raise ConfigError(f"{from_snapshot}: is inside the output directory that "
                                  "--overwrite would delete; copy it elsewhere first")
        # a cold cache: the force pass and the step kernels compile on the other core meanwhile
        self.compiler = warm.start(self.rundir, overrides)
        if not restart:
            try:
                build_ics(self.setup, self.rundir)
            except BaseException:
                warm.stop(self.compiler)
                raise
        self.overwrite = overwrite
        self.quiet = quiet or not cfg.output["progress"]
        self.max_steps = max_steps
        self.snap_index = 0
        self.ckpt_index = 0
        self.ckpt_path = None
        self._signal = None
        self.pm_mesh = self._pm_mesh()

    @property
    def restart_dir(self) -> Path:
        return self.outdir / "restart"

    def _find_checkpoint(self):
        """The newest valid checkpoint, and the config check against it (exit 2 on a change)."""
        try:
            path, arrays, meta = ckpt.newest_valid(self.restart_dir, report=self.notes.append)
        except ckpt.CheckpointError as exc:
            raise ConfigError(f"{exc}; start the run without --restart") from None
        for msg in self.notes:
            sys.stderr.write(f"galsph: {msg}\n")
        old = meta["config"]
        new = cfgmod.plain(self.setup.config.as_dict())
        old.pop(cfgmod.ICS_SECTION, None)        # the ICs are not used again
        new.pop(cfgmod.ICS_SECTION, None)
        changes = cfgmod.physics_changes(old, new, module_sections())
        missing = [k for k in FIELDS if f"particles/{k}" not in arrays and k not in DEFAULTED]
        if missing:
            raise ConfigError(f"{path}: no particle field {missing[0]} (written by galsph "
                              f"{meta.get('code_version')}, which kept other accelerations); "
                              "continue it with that version, or start the run again")
        if changes:
            sec, key, a, b = changes[0]
            raise ConfigError(f"{self.rundir / 'config.toml'}: [{sec}] {key} = "
                              f"{cfgmod.toml_repr(b)}: a restart cannot change it (checkpoint "
                              f"{path.name} has {cfgmod.toml_repr(a)}); only [output], [restart] "
                              "and the end ([simulation] t_end, [cosmology] a_end/z_end) may change")
        self.ckpt_loaded = (path, arrays, meta)
        self.setup.ics = meta["ics"]

    # -- files ---------------------------------------------------------------------------------
    def _open_outputs(self):
        if self.restart:
            meta = self.ckpt_loaded[2]
            self.energy = self._reopen("energy.csv", meta["csv_bytes"]["energy.csv"])
            self.timesteps = self._reopen("timesteps.csv", meta["csv_bytes"]["timesteps.csv"])
            self.log = open(self.outdir / "galsph.log", "a", buffering=1)
        else:
            if self.outdir.exists() and self.overwrite:
                shutil.rmtree(self.outdir)
            self.outdir.mkdir(parents=True, exist_ok=True)
            self.log = open(self.outdir / "galsph.log", "w", buffering=1)
            clock, step = ("a", "dlna") if self.setup.cosmology is not None else ("time", "dt")
            self.energy = open(self.outdir / "energy.csv", "w", buffering=1)
            by_module = "".join(f",sources_{name}" for name in self.setup.modules)
            self.energy.write(f"{clock},kinetic,thermal,potential,total,px,py,pz,sources"
                              f"{by_module}\n")
            self.timesteps = open(self.outdir / "timesteps.csv", "w", buffering=1)
            self.timesteps.write(f"step,{clock},{step},active,woken,wall,active_per_bin\n")
        cfgmod.write_used(self.setup.config, self.setup.ics, self.outdir / "used_parameters.toml",
                          self.resolved())
        for msg in self.notes:
            self.say(msg)
        for name, m in self.setup.modules.items():      # what a module derived at start
            for line in (m.log_lines() if hasattr(m, "log_lines") else ()):
                self.say(f"[{name}] {line}")

    def _reopen(self, name, size):
        """A csv file cut back to its length at the checkpoint (rows after it are redone)."""
        path = self.outdir / name
        if not path.exists() or path.stat().st_size < size:
            raise RunError(f"{path}: shorter than at the checkpoint ({size} bytes); rows are "
                           "missing, restart from an earlier checkpoint or start again")
        with open(path, "r+b") as f:
            f.truncate(size)
        return open(path, "a", buffering=1)

    def _close_outputs(self):
        for f in (self.log, self.energy, self.timesteps):
            f.close()

    def resolved(self) -> dict:
        """Values that the config leaves to the code (0 = default), as actually used."""
        s = self.setup
        hmax = min(s.hydro_params.h_max, periodic_h_limit(s.period))
        dt_max = s.config.time["dt_max"] or (s.span[1] - s.span[0])
        out = {"hydro": {"n_ngb": s.hydro_params.n_ngb}, "time": {"dt_max": dt_max}}
        if np.isfinite(hmax):
            out["hydro"]["h_max"] = hmax
        if self.pm_mesh:
            out["gravity"] = {"pm_mesh": self.pm_mesh}
        return out

    def _pm_mesh(self) -> int:
        """TreePM mesh cells per side, fixed for the run and kept in its checkpoints (on a
        restart, the checkpoint's): pm_mesh(setup)."""
        if not self.restart:
            return pm_mesh(self.setup)
        arrays, meta = self.ckpt_loaded[1:]
        mesh = pm_mesh(self.setup, len(arrays["particles/ids"]))
        return (meta.get("pm_mesh") or mesh) if mesh else 0

    def grav_const(self) -> float:
        return grav_const(self.setup)

    def gravity(self):
        return make_gravity(self.setup, self.pm_mesh)

    def say(self, msg):
        self.log.write(f"[{wallclock.strftime('%H:%M:%S')}] {msg}\n")

    def snapshot(self, name=None, extra_header=None):
        cfg = self.setup.config
        s = self.setup
        if name is None:
            name = f"{cfg.output['basename']}_{self.snap_index:03d}.hdf5"
            self.snap_index += 1
        path = self.outdir / name
        write_run_snapshot(path, s, self.integ, extra_header)
        self.say(f"snapshot {path.name} at {self.integ.where()}")
        return path

    def checkpoint(self):
        """Write the next checkpoint (after making the csv rows so far durable)."""
        wall = wallclock.time()
        for f in (self.energy, self.timesteps, self.log):
            f.flush()
            os.fsync(f.fileno())
        arrays, scalars = self.integ.state()
        meta = {"integrator": scalars, "snap_index": self.snap_index,
                "checkpoint_index": self.ckpt_index,
                "csv_bytes": {n: (self.outdir / n).stat().st_size
                              for n in ("energy.csv", "timesteps.csv")},
                "config": cfgmod.plain(self.setup.config.as_dict()),
                "ics": cfgmod.plain(self.setup.ics), "pm_mesh": self.pm_mesh,
                "code_version": __version__,
                "written": wallclock.strftime("%Y-%m-%dT%H:%M:%S%z")}
        self.ckpt_path = ckpt.save(self.restart_dir, self.ckpt_index, arrays, meta,
                                   self.setup.config.restart["keep"])
        self.ckpt_index += 1
        self.last_ckpt_wall = wallclock.time()
        self.max_write_wall = max(self.max_write_wall, self.last_ckpt_wall - wall)
        self.say(f"checkpoint {self.ckpt_path.name} at {self.integ.where()}, step "
                 f"{self.integ.step_count}")

    def _clock(self) -> float:
        """The first column of the csv files: t, or a when comoving."""
        return self.integ.a if self.setup.cosmology is not None else self.integ.t

    def energy_row(self):
        ekin, eth, epot, mom = self.integ.energies()
        self.energy.write(f"{self._clock():.12e},{ekin:.12e},{eth:.12e},{epot:.12e},"
                          f"{ekin + eth + epot:.12e},{mom[0]:.12e},{mom[1]:.12e},{mom[2]:.12e},"
                          f"{self.integ.e_sources:.12e}"
                          + "".join(f",{e:.12e}" for e in self.integ.e_modules) + "\n")

    def timestep_row(self, dt, wall):
        """step, time, dt, active and woken-up particles, wall seconds, 'bin:count ...' of the active."""
        last = self.integ.last
        bins = " ".join(f"{b}:{n}" for b, n in enumerate(last["bins"]) if n)
        self.timesteps.write(f"{self.integ.step_count},{self._clock():.12e},{dt:.6e},"
                             f"{last['n_active']},{last['woken']},{wall:.4e},{bins}\n")

    # -- stopping --------------------------------------------------------------------------------
    def _on_signal(self, signum, frame):
        if self._signal is not None and signum == signal.SIGINT:
            raise KeyboardInterrupt                 # a second Ctrl-C aborts at once
        self._signal = signal.Signals(signum).name

    def _stop_reason(self, steps_here, wall0, max_step_wall):
        if self._signal is not None:
            return self._signal
        stop = self.rundir / "STOP"
        if stop.exists():
            stop.unlink(missing_ok=True)
            return "STOP file"
        if self.max_steps and steps_here >= self.max_steps:
            return f"--max-steps {self.max_steps}"
        limit = 3600.0 * self.setup.config.restart["max_run_time"]
        margin = 2.0 * (max_step_wall + self.max_write_wall)
        if limit > 0 and wallclock.time() - wall0 + margin > limit:
            return f"[restart] max_run_time = {self.setup.config.restart['max_run_time']:g} h"
        return None

    def _checkpoint_due(self):
        r = self.setup.config.restart
        if r["every_steps"] and self.integ.step_count % r["every_steps"] == 0:
            return True
        return bool(r["every_minutes"]) and \
            wallclock.time() - self.last_ckpt_wall >= 60.0 * r["every_minutes"]

    def _sync_points(self):
        """(time, write a snapshot there) still ahead.  After a restart with changed output
        times, the step segment in progress is finished first; output times inside it cannot
        be synchronised to and are skipped (with a warning)."""
        t = self.integ.t
        points = {x: True for x in self.setup.outputs if x > t}
        tl = self.integ.timeline
        if tl is not None and self.integ.ti != ts.TICKS and tl.t_end not in points:
            inside = [x for x in points if x < tl.t_end]
            if inside:
                msg = (f"output times {', '.join(f'{x:g}' for x in sorted(inside))} fall inside "
                       f"the step segment in progress [{tl.t_begin:g}, {tl.t_end:g}] and are "
                       "skipped")
                sys.stderr.write(f"galsph: {msg}\n")
                self.say(msg)
            points = {x: v for x, v in points.items() if x > tl.t_end}
            points[tl.t_end] = False              # (_sync_points_check: <= t_end)
        return sorted(points.items())

    # -- the loop ------------------------------------------------------------------------------
    def execute(self) -> Outcome:
        s = self.setup
        if self.restart:
            self._sync_points_check()
        self._open_outputs()
        wall0 = wallclock.time()
        self.last_ckpt_wall = wall0
        self.max_write_wall = 0.0
        self.integ = make_integrator(s, self.gravity())
        written = []
        handlers = {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGTERM, signal.SIGINT):
                handlers[sig] = signal.signal(sig, self._on_signal)
        try:
            if self.restart:
                self._resume()
            else:
                self.say(f"galsph {__version__}: {s.parts.n} particles, scheme "
                         f"{s.hydro_params.scheme}, kernel {s.hydro_params.kernel}, N_ngb "
                         f"{s.hydro_params.n_ngb:g}, dimensions {s.hydro_params.dim}")
                self.integ.start(**s.thermal)
                s.thermal = None           # (the ICs' u or A: the store holds A now)
                w = wallclock.time()
                written.append(self.snapshot())
                self.max_write_wall = wallclock.time() - w
                self.energy_row()
                self.checkpoint()          # so that --restart works from the first step on
            self.updates0 = self.integ.updates
            stopped = self._loop(written, wall0)
        except (HydroError, StateError) as exc:
            crash = self.snapshot(f"crash_{self.integ.step_count:03d}.hdf5",
                                  {"CrashParticleIDs": np.asarray(exc.ids[:1000] or [-1])})
            self.say(f"stopped: {exc}")
            raise RunError(f"{exc}; state written to {crash}") from None
        finally:
            for sig, old in handlers.items():
                signal.signal(sig, old)
            self.finish_progress()
            warm.stop(self.compiler)
        wall = wallclock.time() - wall0
        rate = (self.integ.updates - self.updates0) / wall if wall > 0 else 0.0
        if stopped:
            self.say(f"stopped ({stopped}) at {self.integ.where()}, step "
                     f"{self.integ.step_count}; continue with --restart")
        else:
            self.say(f"done: {self.integ.step_count} steps in {wall:.1f} s "
                     f"({rate:.3g} particle updates/s)")
        self._close_outputs()
        return Outcome(written, stopped, self.ckpt_path)

    def _sync_points_check(self):
        """Fail on an impossible t_end before anything is opened (restart only)."""
        seg = self.ckpt_loaded[2]["integrator"]["segment"]
        ti = self.ckpt_loaded[2]["integrator"]["ti"]
        t_end = self.setup.span[1]
        if seg is not None and ti != ts.TICKS and seg[1] > t_end:
            if self.setup.cosmology is not None:
                raise ConfigError(f"{self.rundir / 'config.toml'}: [cosmology] a_end = "
                                  f"{math.exp(t_end):.6g}: must be >= {math.exp(seg[1]):.6g} "
                                  "(the end of the step segment in progress at the checkpoint)")
            raise ConfigError(f"{self.rundir / 'config.toml'}: [simulation] t_end = {t_end:g}: "
                              f"must be >= {seg[1]:g} (the end of the step segment in progress "
                              "at the checkpoint)")

    def _resume(self):
        path, arrays, meta = self.ckpt_loaded
        self.integ.restore(arrays, meta["integrator"])
        self.snap_index = meta["snap_index"]
        self.ckpt_index = meta["checkpoint_index"] + 1
        self.ckpt_loaded = None                      # free the arrays
        self.say(f"galsph {__version__}: restarted from {path.name} (written by "
                 f"{meta['code_version']} at {meta['written']}), {self.integ.where()}, "
                 f"step {self.integ.step_count}")

    def _loop(self, written, wall0):
        cfg = self.setup.config
        t0, t1 = self.setup.span
        steps_here = 0
        max_step_wall = 0.0
        for t_sync, is_output in self._sync_points():
            while self.integ.t < t_sync:
                wall = wallclock.time()
                dt = self.integ.step(t_sync)
                wall = wallclock.time() - wall
                steps_here += 1
                max_step_wall = max(max_step_wall, wall)
                self.timestep_row(dt, wall)
                if self.integ.step_count % cfg.output["energy_every"] == 0:
                    self.energy_row()
                self.progress(t0, t1, dt, wall, wall0)
                if self.integ.t == t_sync and is_output:
                    written.append(self.snapshot())
                reason = self._stop_reason(steps_here, wall0, max_step_wall)
                if reason is not None and self.integ.t < t1:
                    self.checkpoint()
                    return reason
                if self._checkpoint_due():
                    self.checkpoint()
        self.checkpoint()                           # at the end: the run can be extended
        return None

    def progress(self, t0, t1, dt, wall_step, wall0):
        """The progress line: fraction of the timeline, t (or z), step, rate, wall time left
        (from the rate of this process so far over the timeline)."""
        if self.quiet:
            return
        t = self.integ.t
        frac = (t - t0) / (t1 - t0)
        rate = self.integ.last["n_active"] / wall_step if wall_step > 0 else 0.0
        bar = "#" * int(30 * frac)
        when = (f"z = {1.0 / self.integ.a - 1.0:.4g}" if self.setup.cosmology is not None
                else f"t = {t:.5g}")
        if not hasattr(self, "_progress0"):
            self._progress0 = t
        done = (t - self._progress0) / (t1 - t0)
        spent = wallclock.time() - wall0
        left = f"  {_duration(spent * (1.0 - frac) / done)} left" if done > 0 else ""
        line = (f"\r[{bar:<30}] {100 * frac:5.1f}%  {when}  dt = {dt:.3e}  step "
                f"{self.integ.step_count}  {rate:.3g} updates/s{left}")
        if sys.stderr.isatty():
            sys.stderr.write(line + " " * 8)
            sys.stderr.flush()
        elif self.integ.step_count % 50 == 0:
            sys.stderr.write(line[1:] + "\n")

    def finish_progress(self):
        if not self.quiet and sys.stderr.isatty():
            sys.stderr.write("\n")
