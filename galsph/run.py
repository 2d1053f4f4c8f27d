"""A run directory: config -> ICs -> integrator -> snapshots, energy.csv, log, progress."""
from __future__ import annotations

import shutil
import sys
import time as wallclock
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import __version__
from . import config as cfgmod
from . import kernels, units
from .config import ConfigError
from .hydro import DEFAULT_NGB, Hydro, HydroError, HydroParams, periodic_h_limit
from .integrator import Integrator, StateError
from .io.snapshot import flatten_params, write_snapshot


class RunError(RuntimeError):
    """The run stopped on a physical/numerical failure (exit code 1, diagnostic snapshot written)."""


@dataclass
class Setup:
    config: cfgmod.Config
    ics: dict
    parts: object
    thermal: dict            # {"u": array} or {"A": array}
    hydro_params: HydroParams
    period: np.ndarray
    box: np.ndarray


def _problems():
    from galsph.ics import PROBLEMS     # registry read by the run layer only (DESIGN §1)
    return PROBLEMS


def prepare(rundir: Path, overrides: dict | None = None) -> Setup:
    """Validate the config and build the ICs; touches nothing on disk."""
    rundir = Path(rundir)
    if not rundir.is_dir():
        raise ConfigError(f"{rundir}: not a run directory (no such directory)")
    cfile = rundir / "config.toml"
    cfg = cfgmod.load(cfile, overrides)
    problems = _problems()
    ics = dict(cfg.ics)
    name = ics.get("problem")
    if name not in problems:
        raise ConfigError(f"{cfile}: [ics] problem = {cfgmod._toml_repr(name)}: must be one of "
                          + ", ".join(f'"{k}"' for k in problems))
    schema, make = problems[name]
    ics = cfgmod.parse_section(ics, schema, str(cfile), "ics")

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
    hp = HydroParams(scheme=hyd["scheme"], kernel=hyd["kernel"], dim=dim, n_ngb=n_ngb,
                     gamma=hyd["gamma"], viscosity=hyd["viscosity"], alpha=hyd["alpha"],
                     alpha_min=hyd["alpha_min"], alpha_max=hyd["alpha_max"],
                     viscosity_decay=hyd["viscosity_decay"], h_tolerance=hyd["h_tolerance"],
                     h_max_iterations=hyd["h_max_iterations"], h_min=hyd["h_min"],
                     h_max=hyd["h_max"] or np.inf)
    ctx = {"dim": dim, "box": box, "gamma": hyd["gamma"], "n_ngb": n_ngb, "seed": sim["seed"]}
    try:
        parts = make(ics, ctx)
    except ValueError as exc:
        raise ConfigError(f"{cfile}: [ics] {exc}") from None
    if float(np.max(parts.h)) >= periodic_h_limit(period):
        raise ConfigError(f"{cfile}: [simulation] box_size = {cfgmod._toml_repr(sim['box_size'])}: "
                          f"too small for [hydro] n_ngb = {n_ngb:g} at this resolution (support "
                          f"radius {float(np.max(parts.h)):.3g} must stay below half the "
                          f"shortest periodic side)")
    if cfg.gravity["on"] and period.any() and not (dim == 3 and np.all(box == box[0])):
        raise ConfigError(f"{cfile}: [simulation] box_size = {cfgmod._toml_repr(sim['box_size'])}: "
                          "periodic gravity needs a cube in 3D (TreePM mesh); use periodic = "
                          "false for other boxes")
    thermal = {k: parts.extra.pop(k) for k in ("u", "A") if k in parts.extra}
    if len(thermal) != 1:
        raise RuntimeError(f"IC generator {name!r} must set exactly one of extra['u'], extra['A']")
    return Setup(cfg, ics, parts, thermal, hp, period, box)


def output_times(cfg) -> list[float]:
    sim, out = cfg.simulation, cfg.output
    t0, t1 = sim["t_begin"], sim["t_end"]
    times = set(out["times"])
    if out["interval"] > 0:
        k = 1
        while t0 + k * out["interval"] < t1 * (1 - 1e-12):
            times.add(t0 + k * out["interval"])
            k += 1
    times.add(t1)
    return sorted(t for t in times if t > t0)


class Run:
    def __init__(self, rundir, overrides=None, overwrite=False, quiet=False):
        self.rundir = Path(rundir)
        self.setup = prepare(self.rundir, overrides)
        cfg = self.setup.config
        self.outdir = self.rundir / cfg.output["directory"]
        inside = self.outdir.resolve()
        if inside == self.rundir.resolve() or self.rundir.resolve() not in inside.parents:
            raise ConfigError(f"{self.rundir / 'config.toml'}: [output] directory: must be inside "
                              "the run directory")
        if self.outdir.exists() and any(self.outdir.iterdir()) and not overwrite:
            raise ConfigError(f"{self.outdir}: output directory exists and is not empty; "
                              "use --overwrite to replace it")
        self.overwrite = overwrite
        self.quiet = quiet or not cfg.output["progress"]
        self.snap_index = 0

    # -- files ---------------------------------------------------------------------------------
    def _open_outputs(self):
        if self.outdir.exists() and self.overwrite:
            shutil.rmtree(self.outdir)
        self.outdir.mkdir(parents=True, exist_ok=True)
        cfgmod.write_used(self.setup.config, self.setup.ics, self.outdir / "used_parameters.toml",
                          self.resolved())
        self.log = open(self.outdir / "galsph.log", "w", buffering=1)
        self.energy = open(self.outdir / "energy.csv", "w", buffering=1)
        self.energy.write("time,kinetic,thermal,potential,total,px,py,pz\n")
        self.timesteps = open(self.outdir / "timesteps.csv", "w", buffering=1)
        self.timesteps.write("step,time,dt,active,woken,wall,active_per_bin\n")

    def resolved(self) -> dict:
        """Values that the config leaves to the code (0 = default), as actually used."""
        s = self.setup
        sim = s.config.simulation
        hmax = min(s.hydro_params.h_max, periodic_h_limit(s.period))
        dt_max = s.config.time["dt_max"] or (sim["t_end"] - sim["t_begin"])
        out = {"hydro": {"n_ngb": s.hydro_params.n_ngb}, "time": {"dt_max": dt_max}}
        if np.isfinite(hmax):
            out["hydro"]["h_max"] = hmax
        return out

    def grav_const(self) -> float:
        g = self.setup.config.gravity
        return g["G"] or units.G_CODE

    def gravity(self):
        g = self.setup.config.gravity
        if not g["on"]:
            return None
        from .gravity import Gravity
        L = float(self.setup.period[0])
        return Gravity(self.grav_const(), g["opening"], g["theta"], g["err_tol_force"],
                       dict(g["softening"]), box_size=L, pm_mesh=g["pm_mesh"])

    def say(self, msg):
        self.log.write(f"[{wallclock.strftime('%H:%M:%S')}] {msg}\n")

    def snapshot(self, name=None):
        cfg = self.setup.config
        s = self.setup
        if name is None:
            name = f"{cfg.output['basename']}_{self.snap_index:03d}.hdf5"
            self.snap_index += 1
        path = self.outdir / name
        params = flatten_params(cfg.as_dict() | {"ics": cfgmod.plain(s.ics)})
        write_snapshot(path, self.integ.parts, time=self.integ.t, box_size=s.box,
                       dimensions=s.hydro_params.dim, gamma=s.hydro_params.gamma,
                       scheme=s.hydro_params.scheme, kernel=s.hydro_params.kernel,
                       params=params, periodic=cfg.simulation["periodic"],
                       grav_const=self.grav_const())
        self.say(f"snapshot {path.name} at t = {self.integ.t:.6g}")
        return path

    def energy_row(self):
        ekin, eth, epot, mom = self.integ.energies()
        self.energy.write(f"{self.integ.t:.12e},{ekin:.12e},{eth:.12e},{epot:.12e},"
                          f"{ekin + eth + epot:.12e},{mom[0]:.12e},{mom[1]:.12e},{mom[2]:.12e}\n")

    def timestep_row(self, dt, wall):
        """step, time, dt, active and woken-up particles, wall seconds, 'bin:count ...' of the active."""
        last = self.integ.last
        bins = " ".join(f"{b}:{n}" for b, n in enumerate(last["bins"]) if n)
        self.timesteps.write(f"{self.integ.step_count},{self.integ.t:.12e},{dt:.6e},"
                             f"{last['n_active']},{last['woken']},{wall:.4e},{bins}\n")

    # -- the loop ------------------------------------------------------------------------------
    def execute(self) -> list[Path]:
        s = self.setup
        cfg = s.config
        self._open_outputs()
        wall0 = wallclock.time()
        hydro = Hydro(s.hydro_params, s.period)
        tm = cfg.time
        t0, t1 = cfg.simulation["t_begin"], cfg.simulation["t_end"]
        hyd = cfg.hydro
        u_min = max(hyd["min_u"], units.u_from_temperature(
            hyd["min_temperature"], hyd["mean_molecular_weight"], hyd["gamma"]))
        self.integ = Integrator(s.parts, hydro, s.period, courant=tm["courant"],
                                dt_max=tm["dt_max"] or (t1 - t0), dt_min=tm["dt_min"],
                                t_begin=t0, individual=tm["individual"], limiter=tm["limiter"],
                                u_min=u_min, gravity=self.gravity(), eta_grav=tm["eta_grav"])
        self.say(f"galsph {__version__}: {s.parts.n} particles, scheme {s.hydro_params.scheme}, "
                 f"kernel {s.hydro_params.kernel}, N_ngb {s.hydro_params.n_ngb:g}, "
                 f"dimensions {s.hydro_params.dim}")
        written = []
        try:
            self.integ.start(**s.thermal)
            written.append(self.snapshot())
            self.energy_row()
            for t_out in output_times(cfg):
                while self.integ.t < t_out:
                    wall = wallclock.time()
                    dt = self.integ.step(t_out)
                    wall = wallclock.time() - wall
                    self.timestep_row(dt, wall)
                    if self.integ.step_count % cfg.output["energy_every"] == 0:
                        self.energy_row()
                    self.progress(t0, t1, dt, wall)
                written.append(self.snapshot())
        except (HydroError, StateError) as exc:
            diag = self.snapshot("diagnostic.hdf5")
            self.say(f"stopped: {exc}")
            raise RunError(f"{exc}; state written to {diag}") from None
        finally:
            self.finish_progress()
        wall = wallclock.time() - wall0
        rate = self.integ.updates / wall if wall > 0 else 0.0
        self.say(f"done: {self.integ.step_count} steps in {wall:.1f} s "
                 f"({rate:.3g} particle updates/s incl. set-up)")
        self.log.close()
        self.energy.close()
        self.timesteps.close()
        return written

    def progress(self, t0, t1, dt, wall_step):
        if self.quiet:
            return
        frac = (self.integ.t - t0) / (t1 - t0)
        rate = self.integ.last["n_active"] / wall_step if wall_step > 0 else 0.0
        bar = "#" * int(30 * frac)
        line = (f"\r[{bar:<30}] {100 * frac:5.1f}%  t = {self.integ.t:.5g}  dt = {dt:.3e}  "
                f"step {self.integ.step_count}  {rate:.3g} updates/s")
        if sys.stderr.isatty():
            sys.stderr.write(line)
            sys.stderr.flush()
        elif self.integ.step_count % 50 == 0:
            sys.stderr.write(line[1:] + "\n")

    def finish_progress(self):
        if not self.quiet and sys.stderr.isatty():
            sys.stderr.write("\n")
