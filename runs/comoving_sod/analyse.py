"""Comoving Sod tube against the flat-space run and the exact solution.

`--run` first runs both schemes comoving (output_comoving_<scheme>/) and in flat space
(output_flat_<scheme>/: [cosmology] off, t_end = t' of the comoving run).  Then, for every
output_* directory, prints L1(rho) = mean |rho - rho_exact| over 0.6 <= x <= 1.5 at the time
t' = ∫dt/a^2 (comoving: computed from the snapshot's a; flat: its Time), the ratio of each
comoving L1 to the flat one of its scheme (must be within 10 %), and writes profile.png.
For gamma = 5/3 the comoving variables x, p = a^2 dx/dt, rho_c, P_c obey the flat equations in
t', so the exact solution is the usual Riemann one at t'.
"""
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np

from galsph.exact import riemann_solution
from galsph.io.snapshot import read_snapshot

HERE = Path(__file__).resolve().parent
WINDOW = (0.6, 1.5)
SCHEMES = ("pressure-entropy", "density-entropy")


def t_prime(a0, a1, H0=0.1):
    """∫dt/a^2 = ∫ da / (a^3 H) = (2 / H0) (a0^-1/2 - a1^-1/2) in Einstein-de Sitter."""
    return 2.0 / H0 * (a0 ** -0.5 - a1 ** -0.5)


def run_all(cfg):
    c = cfg["cosmology"]
    a0, a1 = 1 / (1 + c["z_begin"]), 1 / (1 + c["z_end"])
    for scheme in SCHEMES:
        tag = scheme.split("-")[0]
        base = ["galsph", "run", str(HERE), "--overwrite", "--quiet",
                "--set", f"hydro.scheme={scheme}"]
        subprocess.run(base + ["--set", f"output.directory=output_comoving_{tag}"], check=True)
        subprocess.run(base + ["--set", f"output.directory=output_flat_{tag}",
                               "--set", "cosmology.on=false",
                               "--set", f"simulation.t_end={t_prime(a0, a1)!r}"], check=True)


def main():
    cfg = tomllib.loads((HERE / "config.toml").read_text())
    if "--run" in sys.argv:
        run_all(cfg)
    ics, gamma = cfg["ics"], cfg["hydro"]["gamma"]
    left = (ics["left"]["rho"], ics["left"]["P"], ics["left"]["v"])
    right = (ics["right"]["rho"], ics["right"]["P"], ics["right"]["v"])
    x0 = 0.5 * cfg["simulation"]["box_size"][0]
    a_begin = 1 / (1 + cfg["cosmology"]["z_begin"])
    results = {}
    for out in sorted(HERE.glob("output_*")):
        snaps = sorted(out.glob("snapshot_*.hdf5"))
        if not snaps:
            continue
        parts, hdr = read_snapshot(snaps[-1])
        comoving = hdr["ComovingIntegrationOn"] == 1
        t = t_prime(a_begin, hdr["Time"]) if comoving else hdr["Time"]
        x = parts.pos[:, 0]
        sel = (parts.ptype == 0) & (x >= WINDOW[0]) & (x <= WINDOW[1])
        ex = riemann_solution(x[sel], t, left, right, gamma, x0=x0)
        l1 = float(np.mean(np.abs(parts.rho[sel] - ex["rho"])))
        results[out.name] = (hdr["SPHScheme"], comoving, t, parts, l1, hdr["Time"])
        what = f"a = {hdr['Time']:.6g}, t' = {t:.6g}" if comoving else f"t = {t:.6g}"
        print(f"{out.name}: {hdr['SPHScheme']}, {what}: L1(rho) over {WINDOW} = {l1:.5f}")
    for scheme in SCHEMES:
        tag = scheme.split("-")[0]
        c, f = results.get(f"output_comoving_{tag}"), results.get(f"output_flat_{tag}")
        if c and f:
            print(f"{scheme}: comoving / flat L1(rho) = {c[4] / f[4]:.4f} (must be within 10 %)")
    if results:
        plot(results, left, right, gamma, x0)


def plot(results, left, right, gamma, x0):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    t = next(iter(results.values()))[2]
    xs = np.linspace(0.0, 2.0 * x0, 2000)
    ex = riemann_solution(xs, t, left, right, gamma, x0=x0)
    styles = {(True, "pressure-entropy"): ("C0", "."), (False, "pressure-entropy"): ("C1", "."),
              (True, "density-entropy"): ("C2", "x"), (False, "density-entropy"): ("C3", "x")}
    for scheme, comoving, _, parts, l1, a in results.values():
        g = parts.ptype == 0
        colour, marker = styles[(comoving, scheme)]
        label = f"{scheme}, {'comoving' if comoving else 'flat'} (L1 {l1:.4f})"
        # comoving velocities on disk: sqrt(a) dx/dt = p / a^(3/2); the flat-space twin of p
        v = parts.vel[g, 0] * (a ** 1.5 if comoving else 1.0)
        for ax, y in zip(axes, (parts.rho[g], v, parts.P_bar[g])):
            ax.plot(parts.pos[g, 0], y, marker, ms=1.5, color=colour, alpha=0.4, label=label)
    for ax, key, lab in zip(axes, ("rho", "v", "P"), ("rho_c", "p (= a^2 dx/dt)", "P_c")):
        ax.plot(xs, ex[key], "k-", lw=1, label="exact")
        ax.set_xlabel("x (comoving)")
        ax.set_ylabel(lab)
        ax.set_xlim(0.4, 1.6)
    axes[0].legend(fontsize=7, markerscale=6)
    fig.suptitle(f"Sod tube, gamma = 5/3: comoving z = 999 -> 961.4 and flat space at t = {t:.4g}")
    fig.tight_layout()
    fig.savefig(HERE / "profile.png", dpi=120)
    print(f"plot written to {HERE / 'profile.png'}")


if __name__ == "__main__":
    main()
