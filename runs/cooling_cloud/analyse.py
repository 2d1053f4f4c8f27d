"""A cooling cloud in a hot halo: P-SPH against density SPH, the cooling as a rate against
GADGET-2's jump of A.

`--run` first runs the four variants into output_<scheme>_<coupling>/.  For each prints, at
every snapshot and summarised over the run: the velocity noise of the halo at the contact, the
rms tangential velocity of the halo particles that start within 1.0-1.4 cloud radii, in units
of the halo's sound speed (a spherical flow has none: it is the integrated force error of the
contact, where the entropy jumps 900-fold); their mean radial velocity (the cooling flow onto the
cloud); the pressure scatter std(P)/mean(P) of that shell; the cloud's mass-weighted T and rms
radius; and the conservation of energy, max |(E - sources)/E_0 - 1| (sources: the radiated
energy) and of momentum, max |p| / (M c_halo), from energy.csv.  Writes cooling_cloud.png.
"""
import subprocess
import sys
import tomllib
from pathlib import Path

import h5py
import numpy as np

from galsph.physics import cooling as C

HERE = Path(__file__).resolve().parent
# (scheme, coupling, timestep_factor): the config's 0.1, and P-SPH with no cooling timestep,
# where one step takes the cloud from 1e5 K to its equilibrium
VARIANTS = [(s, c, 0.1) for s in ("pressure-entropy", "density-entropy")
            for c in ("rate", "instant")] + [("pressure-entropy", c, 0) for c in ("rate", "instant")]


def label(scheme, coupling, factor):
    return f"{scheme.split('-')[0]}_{coupling}" + ("_no_cooling_timestep" if factor == 0 else "")


def run_all():
    for scheme, coupling, factor in VARIANTS:
        subprocess.run(["galsph", "run", str(HERE), "--overwrite", "--quiet",
                        "--set", f"hydro.scheme={scheme}",
                        "--set", f'cooling.coupling="{coupling}"',
                        "--set", f"cooling.timestep_factor={factor}",
                        "--set", f"output.directory=output_{label(scheme, coupling, factor)}"],
                       check=True)


def load(path):
    with h5py.File(path) as f:
        g = f["PartType0"]
        d = {k: g[k][...] for k in ("ParticleIDs", "Coordinates", "Velocities", "Masses",
                                    "Density", "InternalEnergy", "Pressure",
                                    "ElectronAbundance")}
        d["t"] = f["Header"].attrs["Time"]
    order = np.argsort(d["ParticleIDs"])
    return {k: (v[order] if np.ndim(v) else v) for k, v in d.items()}


def measures(out, cfg):
    ics = cfg["ics"]
    centre, R = np.array(ics["centre"]), ics["radius"]
    c_halo = ics["v_wind"] / ics["mach"]
    snaps = sorted(out.glob("snapshot_*.hdf5"))
    s0 = load(snaps[0])
    cloud = s0["Density"] > np.sqrt(ics["chi"]) * ics["rho"]
    r0 = np.linalg.norm(s0["Coordinates"] - centre, axis=1)
    shell = ~cloud & (r0 > R) & (r0 < 1.4 * R)
    cooling = C.Cooling(C.read_treecool(C.DATA / "TREECOOL_fg09"))
    rows = []
    for path in snaps:
        s = load(path)
        dx = s["Coordinates"] - centre
        r = np.linalg.norm(dx, axis=1)
        n = dx / r[:, None]
        v = s["Velocities"]
        vr = np.sum(v * n, axis=1)
        vt = np.sqrt(np.maximum(np.sum(v * v, axis=1) - vr ** 2, 0.0))
        m = s["Masses"]
        T, _ = cooling.temperature(s["InternalEnergy"][cloud], s["Density"][cloud], 0.0,
                                   s["ElectronAbundance"][cloud])
        P = s["Pressure"][shell]
        rows.append((s["t"], np.sqrt(np.mean(vt[shell] ** 2)) / c_halo,
                     np.mean(vr[shell]) / c_halo, np.std(P) / np.mean(P),
                     np.sum(m[cloud] * T) / np.sum(m[cloud]),
                     np.sqrt(np.sum(m[cloud] * r[cloud] ** 2) / np.sum(m[cloud])) / R))
    e = np.genfromtxt(out / "energy.csv", delimiter=",", names=True)
    M = s0["Masses"].sum()
    drift = float(np.max(np.abs((e["total"] - e["sources"]) / e["total"][0] - 1.0)))
    mom = float(np.max(np.sqrt(e["px"] ** 2 + e["py"] ** 2 + e["pz"] ** 2)) / (M * c_halo))
    radiated = float(-e["sources"][-1] / e["total"][0])
    return np.array(rows), drift, mom, radiated


def main():
    if "--run" in sys.argv:
        run_all()
    cfg = tomllib.loads((HERE / "config.toml").read_text())
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(2, 2, figsize=(11, 8))
    print(f"{'variant':38s} {'max vt/c':>9s} {'vr/c end':>9s} {'std P/P':>8s} {'T_cloud end':>11s}"
          f" {'r_cloud/R end':>13s} {'energy':>8s} {'|p|/Mc':>8s} {'radiated':>8s}")
    for scheme, coupling, factor in VARIANTS:
        name = label(scheme, coupling, factor)
        out = HERE / f"output_{name}"
        if not (out / "energy.csv").exists():
            continue
        rows, drift, mom, radiated = measures(out, cfg)
        t = rows[:, 0] * 977.8
        print(f"{name:38s} {rows[:, 1].max():9.2e} {rows[-1, 2]:+9.2e} "
              f"{rows[:, 3].max():8.3f} {rows[-1, 4]:11.4g} {rows[-1, 5]:13.3f} {drift:8.1e} "
              f"{mom:8.1e} {radiated:8.3f}")
        style = dict(ls="-" if coupling == "rate" else "--",
                     color="C3" if scheme.startswith("density") else ("C0" if factor else "C2"),
                     label=f"{scheme}, {coupling}" + (", no cooling dt" if not factor else ""))
        axes[0, 0].plot(t, rows[:, 1], **style)
        axes[0, 1].plot(t, rows[:, 3], **style)
        axes[1, 0].plot(t, rows[:, 4], **style)
        axes[1, 1].plot(t, rows[:, 5], **style)
    for ax, what in zip(axes.flat, ("halo shell: rms tangential v / c_halo",
                                    "halo shell: std(P) / mean(P)",
                                    "cloud: mass-weighted T [K]", "cloud: rms radius / R")):
        ax.set_xlabel("t [Myr]")
        ax.set_title(what, fontsize=10)
    axes[1, 0].set_yscale("log")
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(HERE / "cooling_cloud.png", dpi=110)
    print(f"wrote {HERE / 'cooling_cloud.png'}")


if __name__ == "__main__":
    main()
