"""Zel'dovich pancake against the analytic solution before the caustic, profiles after it.

`--run` first runs both schemes (output_pressure/, output_density/).  For every output*/
directory and every snapshot before the caustic (z > z_caustic) prints the mean relative error
of the gas's comoving density and temperature, mean |rho/rho_exact - 1| and mean
|T/T_exact - 1|, and of the velocity, mean |v - v_exact| / max |v_exact| (each must be < 2 %),
and writes pancake.png: density, velocity and temperature against x at every snapshot, the
analytic curves before the caustic (galsph/exact/zeldovich.py).

At 32^3 the gas meets the 2 % at z = 3 and 2; by z = 1.5 the pancake's core (|x| < 4 Mpc/h,
exact peak density 5) is shocked before the caustic (T 10^4-10^6 times the adiabatic value in
the core, density 5-10 % low), which the 16^3 version is not (README, Comoving integration).
"""
import subprocess
import sys
import tomllib
from pathlib import Path

import h5py
import numpy as np

from galsph.exact import zeldovich
from galsph.io.snapshot import read_snapshot
from galsph.units import u_from_temperature

HERE = Path(__file__).resolve().parent
SCHEMES = ("pressure-entropy", "density-entropy")
LIMIT = 0.02


def run_all():
    for scheme in SCHEMES:
        subprocess.run(["galsph", "run", str(HERE), "--overwrite", "--quiet",
                        "--set", f"hydro.scheme={scheme}",
                        "--set", f"output.directory=output_{scheme.split('-')[0]}"], check=True)


def gas_state(path, gamma, mu):
    """x - L/2, rho_c / mean, v_pec (km/s), T (K), z of a snapshot's gas."""
    parts, hdr = read_snapshot(path)
    g = parts.ptype == 0
    with h5py.File(path, "r") as f:
        u = f["PartType0/InternalEnergy"][...]
    L = hdr["BoxSize"]
    a = hdr["Time"]
    rho_mean = parts.mass[g].sum() / L ** 3
    T = u / u_from_temperature(1.0, mu, gamma)
    return (parts.pos[g, 0] - 0.5 * L, parts.rho[g] / rho_mean, parts.vel[g, 0] * np.sqrt(a),
            T, hdr["Redshift"], L)


def errors(x, rho, v, T, z, cfg, L):
    ics, c = cfg["ics"], cfg["cosmology"]
    ex = zeldovich.pancake_profile(x, z, ics["z_caustic"], L, T_i=ics["T_initial"],
                                   z_i=c["z_begin"], H0=0.1)
    return (float(np.mean(np.abs(rho / ex["rho"] - 1))),
            float(np.mean(np.abs(v - ex["v"])) / np.max(np.abs(ex["v"]))),
            float(np.mean(np.abs(T / ex["T"] - 1))))


def main():
    cfg = tomllib.loads((HERE / "config.toml").read_text())
    if "--run" in sys.argv:
        run_all()
    gamma = cfg["hydro"]["gamma"]
    mu = cfg["ics"].get("mean_molecular_weight", 1.22)
    z_c = cfg["ics"]["z_caustic"]
    series = {}
    ok = True
    for out in sorted(HERE.glob("output*")):
        snaps = sorted(out.glob("snapshot_*.hdf5"))
        if not snaps:
            continue
        series[out.name] = []
        for s in snaps:
            x, rho, v, T, z, L = gas_state(s, gamma, mu)
            series[out.name].append((z, x, rho, v, T, L))
            if z > z_c + 1e-9 and z < cfg["cosmology"]["z_begin"] - 1e-9:
                e = errors(x, rho, v, T, z, cfg, L)
                ok &= max(e) < LIMIT
                print(f"{out.name} z = {z:.3g}: rho {e[0]:.4f}, v {e[1]:.4f}, T {e[2]:.4f}")
    if series:
        print("all within 2 %" if ok else "NOT all within 2 %")
        plot(series, cfg)


def plot(series, cfg):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    names = list(series)
    fig, axes = plt.subplots(3, len(names), figsize=(6.5 * len(names), 10), squeeze=False)
    ics, c = cfg["ics"], cfg["cosmology"]
    for col, name in enumerate(names):
        snaps = series[name]
        colours = plt.cm.viridis(np.linspace(0, 0.9, len(snaps)))
        for colour, (z, x, rho, v, T, L) in zip(colours, snaps):
            order = np.argsort(x)
            for row, y in enumerate((rho, v, T)):
                axes[row, col].plot(x[order] / 1e3, y[order], ".", ms=1, color=colour,
                                    label=f"z = {z:.2g}" if row == 0 else None)
            if ics["z_caustic"] < z < c["z_begin"] - 1e-9:
                xs = np.linspace(-L / 2, L / 2, 2001)
                ex = zeldovich.pancake_profile(xs, z, ics["z_caustic"], L, T_i=ics["T_initial"],
                                               z_i=c["z_begin"], H0=0.1)
                for row, key in enumerate(("rho", "v", "T")):
                    axes[row, col].plot(xs / 1e3, ex[key], "-", lw=0.8, color=colour)
        axes[0, col].set_title(f"{name}: gas (points), analytic before the caustic (lines)")
        axes[0, col].set_yscale("log")
        axes[2, col].set_yscale("log")
        for row, lab in enumerate(("rho_c / mean", "v_pec (km/s)", "T (K)")):
            axes[row, col].set_ylabel(lab)
        axes[2, col].set_xlabel("x - L/2 (comoving Mpc/h)")
        axes[0, col].legend(fontsize=7, markerscale=8)
    fig.tight_layout()
    fig.savefig(HERE / "pancake.png", dpi=110)
    print(f"plot written to {HERE / 'pancake.png'}")


if __name__ == "__main__":
    main()
