"""The seed's high-redshift box: spurious entropy and velocity noise of unshocked gas, for
{P-SPH, density SPH} x {timestep limiter on, off} x {Cullen-Dehnen, constant alpha = 1}.

`--run` runs the eight variants into output_<scheme>_<limiter>_<viscosity>/, a ninth, P-SPH
with the limiter and Cullen-Dehnen with the gas on the offset grid (output_..._cubic/), and
that scheme on the glass at 2 x 64^3 (output_..._64/, softening 7 kpc/h: 1/40 of its spacing;
41 minutes on 2 cores, the eight at 2 x 32^3 take 3-5 minutes each) (`--set KEY=VALUE` passes
on to every run).  For every variant and snapshot prints:
  - f(A > 1.1): the fraction of the gas with δ < 1 (ρ < 2 ρ̄: no shell crossing yet, the flow
    is adiabatic) whose entropy A grew by more than 10 % since the start (each particle
    against its own A at z_i); the median log10(A/A_0) of that gas;
  - v_noise: the rms of |v_gas - v_DM| over the same gas, v_DM the dark matter's velocity
    smoothed by CIC on the particle mesh and read at the gas particle (km/s, peculiar), and
    its ratio to the rms dark-matter velocity (linear theory: both move together; the ICs'
    own value is in the table's bracket);
  - P_gas/P_DM at k_Ny/2 and k_Ny (k_Ny = π N^(1/3)/L, CIC on a 2 N^(1/3) mesh): excess gas
    power near the particle Nyquist is particle-order noise.
and writes highz_box.png (median log A/A_0 against δ, f(A > 1.1) against z, P_gas/P_DM at the
last output) and highz_box.md (the table at the last output).
"""
import itertools
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np

from galsph import analysis
from galsph.pm import cic_deposit, cic_interpolate

HERE = Path(__file__).resolve().parent
SCHEMES = ("pressure-entropy", "density-entropy")
LIMITER = (True, False)
VISCOSITY = ("cullen-dehnen", "constant")
DELTA_BINS = np.array([-1.0, -0.5, -0.25, 0.0, 0.25, 0.5, 1.0, 2.0, 4.0, 10.0, 100.0])


def label(scheme, limiter, viscosity, lattice="glass", n=32):
    return (f"{scheme.split('-')[0]}_{'limiter' if limiter else 'nolimiter'}_"
            f"{'cd' if viscosity == 'cullen-dehnen' else 'alpha1'}"
            + ("" if lattice == "glass" else f"_{lattice}") + ("" if n == 32 else f"_{n}"))


def variants():
    """The seed's eight on the config's glass; P-SPH with the limiter and Cullen-Dehnen with
    the gas on the offset grid instead (lattice = "cubic"), which separates what gravity between
    the two species' lattices does to the gas from what the hydro does; and that scheme at
    2 x 64^3."""
    return [(*v, "glass", 32) for v in itertools.product(SCHEMES, LIMITER, VISCOSITY)] + [
        ("pressure-entropy", True, "cullen-dehnen", "cubic", 32),
        ("pressure-entropy", True, "cullen-dehnen", "glass", 64)]


def run_all(sets):
    for scheme, limiter, visc, lattice, n in variants():
        extra = ["--set", "hydro.alpha=1.0"] if visc == "constant" else []
        extra += ["--set", f'ics.lattice="{lattice}"']
        if n != 32:       # the same Plummer-equivalent softening, 1/40 of the spacing
            extra += ["--set", f"ics.resolution={n}", "--set", "gravity.softening={ gas = "
                      f"{14.0 * 32 / n}, dm = {14.0 * 32 / n}, stars = {14.0 * 32 / n} }}"]
        subprocess.run(["galsph", "run", str(HERE), "--overwrite", "--quiet",
                        "--set", f"hydro.scheme={scheme}",
                        "--set", f"time.limiter={str(limiter).lower()}",
                        "--set", f'hydro.viscosity="{visc}"', *extra,
                        "--set", f"output.directory=output_{label(scheme, limiter, visc, lattice, n)}",
                        *sets], check=True)


def read(path):
    """Gas and dark matter of a snapshot: dicts of ids, pos, vel (peculiar km/s), mass, and the
    gas's A, rho; with a, L."""
    with h5py.File(path, "r") as f:
        a, L = float(f["Header"].attrs["Time"]), float(f["Header"].attrs["BoxSize"])
        out = {}
        for t in ("PartType0", "PartType1"):
            g = f[t]
            d = {"ids": g["ParticleIDs"][...], "pos": g["Coordinates"][...],
                 "vel": g["Velocities"][...] * np.sqrt(a), "mass": g["Masses"][...]}
            if t == "PartType0":
                d["A"], d["rho"] = g["Entropy"][...], g["Density"][...]
            out[t] = d
    return out, a, L


def measures(snap, first, n_side):
    """The metrics of one snapshot against the first (module docstring)."""
    s, a, L = read(snap)
    s0, _, _ = read(first)
    gas, dm = s["PartType0"], s["PartType1"]
    A0 = dict(zip(s0["PartType0"]["ids"], s0["PartType0"]["A"]))
    ratio = gas["A"] / np.array([A0[i] for i in gas["ids"]])
    rho_mean = gas["mass"].sum() / L ** 3
    delta = gas["rho"] / rho_mean - 1.0
    calm = delta < 1.0
    frac = float(np.mean(ratio[calm] > 1.1))
    med = float(np.median(np.log10(ratio[calm])))
    mesh = n_side
    pos = np.ascontiguousarray(np.mod(dm["pos"], L))
    m = np.ascontiguousarray(dm["mass"])
    rho_dm = cic_deposit(pos, m, mesh, L)
    fields = np.stack([cic_deposit(pos, m * dm["vel"][:, k], mesh, L) for k in range(3)])
    v_dm = fields / np.maximum(rho_dm, 1e-300)
    at = cic_interpolate(np.ascontiguousarray(v_dm), np.ascontiguousarray(
        np.mod(gas["pos"], L)), L)
    dv = np.sqrt(np.sum((gas["vel"] - at) ** 2, axis=1))
    noise = float(np.sqrt(np.mean(dv[calm] ** 2)))
    v_rms = float(np.sqrt(np.mean(np.sum(dm["vel"] ** 2, axis=1))))
    k, Pg, _ = analysis.power_spectrum(gas["pos"], gas["mass"], L, 2 * n_side, shot_noise=False)
    _, Pd, _ = analysis.power_spectrum(dm["pos"], dm["mass"], L, 2 * n_side, shot_noise=False)
    k_ny = np.pi * n_side / L
    r = Pg / Pd
    r2, r1 = (float(r[np.argmin(np.abs(k - x))]) for x in (0.5 * k_ny, k_ny))
    bins = np.digitize(delta, DELTA_BINS) - 1
    median_by_delta = np.array([np.median(np.log10(ratio[bins == b])) if np.any(bins == b)
                                else np.nan for b in range(len(DELTA_BINS) - 1)])
    return {"z": 1 / a - 1, "frac": frac, "median": med, "noise": noise, "noise_rel":
            noise / v_rms, "r_half": r2, "r_ny": r1, "by_delta": median_by_delta,
            "k": k * 1e3, "ratio": r, "calm": float(np.mean(calm))}


def main():
    args = sys.argv[1:]
    if "--run" in args:
        args.remove("--run")
        run_all(args)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 3, figsize=(16, 4.8))
    table = ["| scheme | limiter | viscosity | gas | z | f(A/A₀ > 1.1), δ < 1 | median log A/A₀ | "
             "v_noise (km/s; at z_i) | v_noise / v_rms,DM | P_gas/P_DM at k_Ny/2 | at k_Ny |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    centres = 0.5 * (DELTA_BINS[1:] + DELTA_BINS[:-1])
    for scheme, limiter, visc, lattice, n in variants():
        name = label(scheme, limiter, visc, lattice, n)
        snaps = analysis.snapshots(HERE / f"output_{name}")
        if not snaps:
            print(f"{name}: no snapshots")
            continue
        with h5py.File(snaps[0][1], "r") as f:
            n_side = round(int(f["Header"].attrs["NumPart_Total"][0]) ** (1 / 3))
        print(f"{name} ({n_side}^3 gas)")
        print(f"   {'z':>6} {'f(A>1.1)':>9} {'med logA':>9} {'v_noise':>8} {'/v_rms':>7} "
              f"{'Pg/Pd k_Ny/2':>12} {'k_Ny':>6} {'f(δ<1)':>7}")
        rows = [measures(p, snaps[0][1], n_side) for _, p in snaps]
        for r in rows:
            print(f"   {r['z']:6.2f} {r['frac']:9.4f} {r['median']:9.5f} {r['noise']:8.4f} "
                  f"{r['noise_rel']:7.4f} {r['r_half']:12.4f} {r['r_ny']:6.3f} {r['calm']:7.3f}")
        first, last = rows[0], rows[-1]
        rows = rows[1:]
        if not rows:
            continue
        style = "-" if limiter else ":"
        mk = "o" if limiter else "x"
        color = {("pressure-entropy", "cullen-dehnen"): "C0", ("pressure-entropy", "constant"):
                 "C3", ("density-entropy", "cullen-dehnen"): "C2",
                 ("density-entropy", "constant"): "C1"}[scheme, visc]
        if lattice != "glass":
            color, style, mk = "k", "--", "s"
        if n != 32:
            color, style, mk = "m", "-", "d"
        ax[0].plot(centres, last["by_delta"], style, marker=mk, color=color, label=name)
        ax[1].semilogy([r["z"] for r in rows], [max(r["frac"], 1e-5) for r in rows], style,
                       marker=mk, color=color, label=name)
        ax[2].semilogx(last["k"], last["ratio"], style, color=color, label=name)
        table.append(f"| {scheme} | {'on' if limiter else 'off'} | {visc} | {lattice}"
                     f"{'' if n == 32 else f', 2×{n}³'} | "
                     f"{last['z']:.1f} | "
                     f"{last['frac']:.4f} | {last['median']:.4f} | {last['noise']:.2f} "
                     f"({first['noise']:.2f}) | {last['noise_rel']:.3f} | {last['r_half']:.3f} | "
                     f"{last['r_ny']:.3f} |")
    ax[0].set(xscale="symlog", xlabel="δ = ρ/ρ̄ - 1", ylabel="median log10 A/A₀",
              title="entropy gained (last output)")
    ax[0].axvline(1.0, color="gray", lw=0.5)
    ax[1].set(xlabel="z", ylabel="f(A/A₀ > 1.1) of the gas with δ < 1",
              title="spurious heating (0 drawn at 1e-5)")
    ax[1].invert_xaxis()
    ax[2].set(xlabel="k [h/Mpc]", ylabel="P_gas / P_DM", title="last output")
    ax[2].axhline(1.0, color="k", lw=0.5)
    from matplotlib.ticker import NullFormatter
    for x in ax:
        x.legend(fontsize=6)
        x.xaxis.set_minor_formatter(NullFormatter())
    fig.tight_layout()
    fig.savefig(HERE / "highz_box.png", dpi=110)
    (HERE / "highz_box.md").write_text("\n".join(table) + "\n")
    print("\n".join(table))
    print("wrote", HERE / "highz_box.png", "and", HERE / "highz_box.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
