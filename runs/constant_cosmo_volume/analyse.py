"""Constant comoving volume (SWIFT's ConstantCosmoVolume): a uniform gas glass at rest, no gravity.

`--run` first runs both schemes (output_pressure/, output_density/).  For every output*/
directory and every snapshot, with particles matched by ParticleIDs against the first snapshot
(z_0 = z_begin), prints
  - the comoving density constancy, max |rho/rho_0 - 1| per particle (reported),
  - the entropy constancy, max |A/A_0 - 1| (must be < 1e-4),
  - T from InternalEnergy (mu from [ics] mean_molecular_weight, 1.22) against the adiabatic
    T_0 ((1+z)/(1+z_0))^2, T_0 = [ics] T_initial: the max relative deviation per particle
    (reported; for gamma = 5/3 it is fixed by A and rho_bar: T/T_exact = A/A_0 (rho_bar/rho_bar_0)^(2/3)),
  - the rms peculiar velocity (physical v_pec = sqrt(a) * Velocities) over the mean sound speed
    sqrt(gamma (gamma - 1) u) (must be < 1e-3),
then PASS/FAIL per criterion (worst snapshot) and writes constant_volume.png: T against (1+z)^2
(log-log, the exact line) and the density, entropy, temperature and velocity diagnostics
against 1+z.
"""
import subprocess
import sys
import tomllib
from pathlib import Path

import h5py
import numpy as np

from galsph.io.snapshot import read_snapshot
from galsph.units import u_from_temperature

HERE = Path(__file__).resolve().parent
SCHEMES = ("pressure-entropy", "density-entropy")
A_LIMIT = 1e-4           # max |A/A_0 - 1|
V_LIMIT = 1e-3           # rms v_pec / mean c_s


def run_all():
    for scheme in SCHEMES:
        subprocess.run(["galsph", "run", str(HERE), "--overwrite", "--quiet",
                        "--set", f"hydro.scheme={scheme}",
                        "--set", f"output.directory=output_{scheme.split('-')[0]}"], check=True)


def gas_state(path):
    """ids, rho_c, A, u (physical), v_pec (physical, km/s), z, scheme of a snapshot's gas,
    sorted by ParticleIDs."""
    parts, hdr = read_snapshot(path)
    g = parts.ptype == 0
    with h5py.File(path, "r") as f:
        u = f["PartType0/InternalEnergy"][...]
    order = np.argsort(parts.ids[g])
    v = parts.vel[g] * np.sqrt(hdr["Time"])            # stored sqrt(a) dx/dt -> a dx/dt
    return (parts.ids[g][order], parts.rho[g][order], parts.A[g][order], u[order],
            v[order], hdr["Redshift"], hdr["SPHScheme"])


def measure(out, gamma, mu, T_i, z_0):
    """Per snapshot of one output directory: z, mean T, min T, max T, max |rho/rho_0 - 1|,
    max |A/A_0 - 1|, max |T/T_exact - 1|, v_rms / <c_s>."""
    snaps = sorted(out.glob("snapshot_*.hdf5"))
    ids0, rho0, A0, _, _, _, scheme = gas_state(snaps[0])
    u_per_K = u_from_temperature(1.0, mu, gamma)
    rows = []
    for s in snaps:
        ids, rho, A, u, v, z, _ = gas_state(s)
        if not np.array_equal(ids, ids0):
            raise ValueError(f"{s}: ParticleIDs differ from {snaps[0]}")
        T = u / u_per_K
        T_exact = T_i * ((1.0 + z) / (1.0 + z_0)) ** 2
        c_s = np.sqrt(gamma * (gamma - 1.0) * u)
        v_rms = np.sqrt(np.mean(np.sum(v * v, axis=1)))
        rows.append((z, T.mean(), T.min(), T.max(),
                     float(np.max(np.abs(rho / rho0 - 1.0))),
                     float(np.max(np.abs(A / A0 - 1.0))),
                     float(np.max(np.abs(T / T_exact - 1.0))),
                     float(v_rms / np.mean(c_s))))
    return scheme, np.array(rows)


def main():
    cfg = tomllib.loads((HERE / "config.toml").read_text())
    if "--run" in sys.argv:
        run_all()
    gamma = cfg["hydro"]["gamma"]
    mu = cfg["ics"].get("mean_molecular_weight", 1.22)
    T_i = cfg["ics"]["T_initial"]
    z_0 = cfg["cosmology"]["z_begin"]
    series = {}
    for out in sorted(HERE.glob("output*")):
        if not out.is_dir() or not sorted(out.glob("snapshot_*.hdf5")):
            continue
        scheme, rows = measure(out, gamma, mu, T_i, z_0)
        series[out.name] = (scheme, rows)
        print(f"{out.name}: {scheme}, {len(rows)} snapshots, z = {rows[0, 0]:.4g} -> "
              f"{rows[-1, 0]:.4g}")
        for z, Tm, _, _, drho, dA, dT, vr in rows:
            print(f"  z = {z:7.3f}: T = {Tm:10.5g} K (exact {T_i * ((1 + z) / (1 + z_0)) ** 2:10.5g}),"
                  f" max|rho/rho_0-1| {drho:.3e}, max|A/A_0-1| {dA:.3e}, "
                  f"max|T/T_exact-1| {dT:.3e}, v_rms/c_s {vr:.3e}")
        drho, dA, dT, vr = (rows[:, k].max() for k in (4, 5, 6, 7))
        print(f"  comoving density: max |rho/rho_0 - 1| = {drho:.3e} (reported)")
        print(f"  entropy: max |A/A_0 - 1| = {dA:.3e} (< {A_LIMIT:g}): "
              f"{'PASS' if dA < A_LIMIT else 'FAIL'}")
        print(f"  temperature: max |T / (T_0 ((1+z)/(1+z_0))^2) - 1| = {dT:.3e} (reported)")
        print(f"  peculiar velocity: max over snapshots of v_rms / <c_s> = {vr:.3e} "
              f"(< {V_LIMIT:g}): {'PASS' if vr < V_LIMIT else 'FAIL'}")
    if series:
        plot(series, T_i, z_0)


def plot(series, T_i, z_0):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(13, 5))
    markers = ("o", "x", "s", "^", "v", "D")
    zs = np.concatenate([rows[:, 0] for _, rows in series.values()])
    x = np.geomspace((1 + zs.min()) ** 2, (1 + zs.max()) ** 2, 200)
    ax0.plot(x, T_i * x / (1 + z_0) ** 2, "k-", lw=1, label="exact T_0 ((1+z)/(1+z_0))^2")
    quantities = ((4, "max |rho/rho_0 - 1|", "C0"), (5, "max |A/A_0 - 1|", "C1"),
                  (6, "max |T/T_exact - 1|", "C2"), (7, "v_rms / <c_s>", "C3"))
    zeros = []
    for k, (name, (scheme, rows)) in enumerate(series.items()):
        m = markers[k % len(markers)]
        zp1 = 1 + rows[:, 0]
        ax0.errorbar(zp1 ** 2, rows[:, 1], yerr=[rows[:, 1] - rows[:, 2], rows[:, 3] - rows[:, 1]],
                     fmt=m, ms=6, mfc="none", capsize=2, label=f"{name} ({scheme}): mean, min-max")
        ls = ("-", "--", ":", "-.")[k % 4]
        for col, lab, colour in quantities:
            y = rows[1:, col]                        # the first snapshot is the reference z_0
            if not np.any(y > 0):
                zeros.append(f"{lab} = 0 exactly, {name}")
                continue
            ax1.plot(zp1[1:], np.where(y > 0, y, np.nan), ls, marker=m, mfc="none",
                     color=colour, label=f"{lab}, {name}")
    ax0.set_xscale("log")
    ax0.set_yscale("log")
    ax0.set_xlabel("(1 + z)^2")
    ax0.set_ylabel("T (K)")
    ax0.set_title("gas temperature (from InternalEnergy, mu = 1.22)")
    ax0.legend(fontsize=8)
    ax1.axhline(A_LIMIT, color="C1", lw=0.8, alpha=0.6, label=f"limit of |A/A_0 - 1|: {A_LIMIT:g}")
    ax1.axhline(V_LIMIT, color="C3", lw=0.8, alpha=0.6, label=f"limit of v_rms/<c_s>: {V_LIMIT:g}")
    if zeros:
        ax1.text(0.02, 0.98, "not drawn (log axis):\n" + "\n".join(zeros), transform=ax1.transAxes,
                 fontsize=7, va="top")
    ax1.set_xscale("log")
    ax1.set_yscale("log")
    ax1.invert_xaxis()
    ax1.set_xlabel("1 + z")
    ax1.set_title("deviations from z_0 = z_begin (per particle, by ParticleIDs)")
    ax1.legend(fontsize=6, ncol=2)
    fig.suptitle(f"Constant comoving volume, z = {z_0:g} -> {zs.min():g}")
    fig.tight_layout()
    fig.savefig(HERE / "constant_volume.png", dpi=120)
    print(f"plot written to {HERE / 'constant_volume.png'}")


if __name__ == "__main__":
    main()
