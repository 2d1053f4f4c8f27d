"""A non-radiative LCDM box of gas and dark matter, P-SPH against density SPH: the gas's
power against the dark matter's, the T-rho diagram against the adiabat, and the baryon
fraction of the halos at z = 0.

`--run` runs the box with both schemes into output/ (P-SPH) and output_density/ (`--set
KEY=VALUE` passes on to both, e.g. --set ics.resolution=16).  Then for each run prints, at
every snapshot:
  - P_gas/P_DM: the mean of the ratio of the CIC power spectra over the shells k < k_Ny/8 (the
    large scales: 1 while the gas follows the dark matter) and at k_Ny/4 and k_Ny/2
    (k_Ny = π N^(1/3)/L; pressure smooths the gas there once it is hot);
  - the adiabat: T_ad(ρ) = T_i (a_i/a)^2 (ρ/ρ̄)^(2/3) is the temperature of gas that has only
    been compressed or expanded since z_i (T_i the ICs' uniform temperature); for the gas with
    δ < 1 (no shell crossing yet) the median of log10(T/T_ad) and the fraction with
    T > 1.1 T_ad (shock-heated or numerically heated);
and at z = 0: the FoF (b = 0.2) halos of >= MIN_N dark matter particles, their M_200c (about
the shrinking-sphere centre) and baryon fraction f_b = M_gas/M_200c in units of Ω_b/Ω_m
(non-radiative simulations give 0.8-1: Crain et al. 2007), which must hold for the halos of
>= RESOLVED dark matter particles inside R_200c.  Writes cosmo_gas.png (T-rho
diagrams at z = 10 and 0 for both schemes, P_gas/P_DM against k, f_b against M_200c),
cosmo_gas.md (the z = 0 table) and, with yt, the projections of gas density and temperature
at z = 0 (projection_<run>_*.png).
"""
import subprocess
import sys
import tomllib
from pathlib import Path

import h5py
import numpy as np

from galsph import analysis

HERE = Path(__file__).resolve().parent
RUNS = {"P-SPH": ("output", "pressure-entropy"), "density SPH": ("output_density",
                                                                  "density-entropy")}
MIN_N = 50
RESOLVED = 500          # dark matter particles in R_200c: gas resolved by ~100 SPH particles


def run_all(sets):
    for label, (out, scheme) in RUNS.items():
        subprocess.run(["galsph", "run", str(HERE), "--overwrite", "--quiet",
                        "--set", f'hydro.scheme="{scheme}"', "--set", f"output.directory={out}",
                        *sets], check=True)


def species(path):
    """a, L, and {0: (pos, mass), 1: (pos, mass)} of gas and dark matter."""
    with h5py.File(path, "r") as f:
        a, L = float(f["Header"].attrs["Time"]), float(f["Header"].attrs["BoxSize"])
        return a, L, {t: (f[f"PartType{t}/Coordinates"][...], f[f"PartType{t}/Masses"][...])
                      for t in (0, 1)}


def power_ratio(path, n_side):
    """(k [h/Mpc], P_gas/P_DM) on a 2 N^(1/3) CIC mesh (no shot noise: both start on a
    lattice)."""
    a, L, s = species(path)
    k, Pg, _ = analysis.power_spectrum(*s[0], L, 2 * n_side, shot_noise=False)
    _, Pd, _ = analysis.power_spectrum(*s[1], L, 2 * n_side, shot_noise=False)
    return k * 1e3, Pg / Pd


def adiabat(path, a_i, T_i, mu):
    """log10(ρ/ρ̄), log10(T / T_ad) and mass of the gas (analysis.phase_diagram's T)."""
    _, _, _, (x, y, m) = analysis.phase_diagram(path, mean_molecular_weight=mu)
    with h5py.File(path, "r") as f:
        a = float(f["Header"].attrs["Time"])
    return x, y - np.log10(T_i * (a_i / a) ** 2) - 2.0 / 3.0 * x, m, a


def entropy_gain(path, first):
    """For the gas with δ < 1 (SPH density ρ, not P-SPH's ρ̄): the fraction whose own entropy
    A grew by more than 10 % since z_i and the median log10 A/A_i.  P-SPH's u (so yt's T) is
    A ρ̄^(γ-1)/(γ-1), with ρ̄ weighted by the neighbours' entropies: a cold particle beside hot
    ones shows a high T while its A, and so its heat, is unchanged."""
    def load(p):
        with h5py.File(p, "r") as f:
            g = f["PartType0"]
            L = float(f["Header"].attrs["BoxSize"])
            return (g["ParticleIDs"][...], g["Entropy"][...], g["Density"][...],
                    g["Masses"][...].sum() / L ** 3)
    ids, A, rho, mean = load(path)
    ids0, A0, _, _ = load(first)
    A_i = np.empty(ids0.max() + 1)
    A_i[ids0] = A0
    ratio = A / A_i[ids]
    calm = rho / mean < 2.0
    return float(np.mean(ratio[calm] > 1.1)), float(np.median(np.log10(ratio[calm])))


def baryon_fractions(path, fb_cosmic):
    """FoF halos of >= MIN_N dark matter particles: (M_200c [Msun/h], f_b / (Ω_b/Ω_m))."""
    h = analysis.halos(path, min_particles=MIN_N)
    if not len(h["mass"]):
        return np.zeros(0), np.zeros(0)
    so = analysis.spherical_overdensity(path, h["position"], h["mass"])
    ok = np.isfinite(so["M"])
    return so["M"][ok], so["M_gas"][ok] / so["M"][ok] / fb_cosmic


def main():
    args = sys.argv[1:]
    if "--run" in args:
        args.remove("--run")
        run_all(args)
    cfg = tomllib.loads((HERE / "config.toml").read_text())
    c = cfg["cosmology"]
    fb_cosmic = c["OmegaBaryon"] / c["Omega0"]
    mu = cfg.get("hydro", {}).get("mean_molecular_weight")   # T at this mu (no dynamics)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(2, 3, figsize=(16, 9.5))
    table, ok = [], True
    for col, (label, (out, _)) in enumerate(RUNS.items()):
        snaps = analysis.snapshots(HERE / out)
        if not snaps:
            print(f"{label}: no snapshots in {HERE / out}")
            continue
        with h5py.File(snaps[0][1], "r") as f:
            n_side = round(int(f["Header"].attrs["NumPart_Total"][1]) ** (1 / 3))
            L = float(f["Header"].attrs["BoxSize"])
        k_ny = np.pi * n_side / L * 1e3
        a_i = snaps[0][0]
        T_i = float(np.median(analysis.phase_diagram(snaps[0][1], mean_molecular_weight=mu)[3][1]))
        T_i = 10 ** T_i
        print(f"{label}: 2 x {n_side}^3 in {L / 1e3:g} Mpc/h, T_i = {T_i:.1f} K at "
              f"z = {1 / a_i - 1:.1f}")
        print(f"{'z':>6} {'Pg/Pd k<kNy/8':>14} {'kNy/4':>7} {'kNy/2':>7} "
              f"{'med log T/T_ad':>15} {'f(T>1.1T_ad)':>13} {'f(A>1.1A_i)':>12} "
              f"{'med log A/A_i':>14}")
        phase = {}
        for t, path in snaps:
            z = 1 / t - 1
            k, r = power_ratio(path, n_side)
            low = k < k_ny / 8
            i4, i2 = np.argmin(np.abs(k - k_ny / 4)), np.argmin(np.abs(k - k_ny / 2))
            x, dy, m, _ = adiabat(path, a_i, T_i, mu)
            calm = x < np.log10(2.0)
            med = float(np.median(dy[calm]))
            hot = float(np.sum(m[calm & (dy > np.log10(1.1))]) / np.sum(m[calm]))
            f_A, med_A = entropy_gain(path, snaps[0][1])
            print(f"{z:6.2f} {np.mean(r[low]):14.3f} {r[i4]:7.3f} {r[i2]:7.3f} {med:15.4f} "
                  f"{hot:13.4f} {f_A:12.4f} {med_A:14.4f}")
            if abs(z - 10) < 0.05 or path == snaps[-1][1]:
                phase[round(z, 1)] = path
            if any(abs(z - zz) < 0.05 for zz in (2.0, 0.0)):
                sel = k <= k_ny
                ax[1, 0].semilogx(k[sel], r[sel], "-" if col == 0 else "--",
                                  label=f"{label}, z = {z:.0f}")
        for row, (z, path) in enumerate(sorted(phase.items(), reverse=True)[:2]):
            xe, ye, H, _ = analysis.phase_diagram(path, mean_molecular_weight=mu)
            a = 1 / (1 + z)
            axp = ax[row, 1 + col] if row == 0 else ax[row, 1 + col]
            axp.pcolormesh(xe, ye, np.log10(np.maximum(H.T, 1e-6)), cmap="viridis",
                           vmin=-5, vmax=-1)
            xx = np.linspace(xe[0], xe[-1], 10)
            axp.plot(xx, np.log10(T_i * (a_i / a) ** 2) + 2 / 3 * xx, "w--", lw=1,
                     label="adiabat from z$_i$")
            axp.set(xlabel=r"log$_{10}$ ρ/ρ̄", ylabel="log$_{10}$ T [K]",
                    title=f"{label}, z = {z:.1f} (mass fraction, log)")
            axp.legend(loc="upper left", fontsize=8)
        zl = 1 / snaps[-1][0] - 1
        M, fb = baryon_fractions(snaps[-1][1], fb_cosmic)
        if len(M):
            print(f"{label}: z = {zl:.2f}, {len(M)} halos of >= {MIN_N} dark matter particles: "
                  f"f_b/(Ω_b/Ω_m) median {np.median(fb):.3f}, mass-weighted "
                  f"{np.sum(fb * M) / np.sum(M):.3f}, range {fb.min():.3f}-{fb.max():.3f}")
            for Mi, fi in list(zip(M, fb))[:10]:
                print(f"   M_200c = {Mi:.3e} Msun/h   f_b/(Ω_b/Ω_m) = {fi:.3f}")
            m_dm = species(snaps[-1][1])[2][1][1][0] * 1e10         # Msun/h per DM particle
            big = M * (1 - fb * fb_cosmic) / m_dm >= RESOLVED
            fb_big = float(np.median(fb[big])) if big.any() else float("nan")
            print(f"{label}: {int(big.sum())} halos of >= {RESOLVED} dark matter particles in "
                  f"R_200c: median f_b/(Ω_b/Ω_m) {fb_big:.3f}")
            ax[0, 0].semilogx(M, fb, "o" if col == 0 else "s", mfc="none", label=label)
            table.append((label, zl, len(M), float(np.median(fb)),
                          float(np.sum(fb * M) / np.sum(M)), float(fb.min()), float(fb.max()),
                          int(big.sum()), fb_big))
            ok &= 0.8 <= fb_big <= 1.05
        try:
            analysis.projection(snaps[-1][1], HERE / f"projection_{out}",
                                mean_molecular_weight=mu)
        except Exception as err:            # yt missing or a plot failure: the numbers stand
            print(f"{label}: no projection ({err})")
    ax[0, 0].axhspan(0.8, 1.0, color="gray", alpha=0.2)
    ax[0, 0].set(xlabel="M$_{200c}$ [Msun/h]", ylabel="f$_b$ / (Ω$_b$/Ω$_m$)",
                 title=f"baryon fraction in R$_{{200c}}$ at z = 0 (FoF >= {MIN_N} DM)")
    ax[0, 0].legend(fontsize=8)
    ax[1, 0].axhline(1, color="k", lw=0.5)
    ax[1, 0].set(xlabel="k [h/Mpc]", ylabel="P$_{gas}$ / P$_{DM}$", title="gas against dark matter")
    ax[1, 0].legend(fontsize=7)
    from matplotlib.ticker import NullFormatter
    for x in (ax[0, 0], ax[1, 0]):
        x.xaxis.set_minor_formatter(NullFormatter())
    fig.tight_layout()
    fig.savefig(HERE / "cosmo_gas.png", dpi=100)
    lines = ["| run | z | halos | median f_b/(Ω_b/Ω_m) | mass-weighted | min | max | "
             f"halos >= {RESOLVED} DM | their median |",
             "|---|---|---|---|---|---|---|---|---|"]
    lines += [f"| {r[0]} | {r[1]:.2f} | {r[2]} | {r[3]:.3f} | {r[4]:.3f} | {r[5]:.3f} | "
              f"{r[6]:.3f} | {r[7]} | {r[8]:.3f} |" for r in table]
    (HERE / "cosmo_gas.md").write_text("\n".join(lines) + "\n")
    print("wrote", HERE / "cosmo_gas.png", HERE / "cosmo_gas.md")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
