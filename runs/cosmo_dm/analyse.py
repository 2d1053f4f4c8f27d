"""A dark-matter-only LCDM box: linear growth, 1LPT against 2LPT, the FoF mass function and the
Layzer-Irvine equation.

`--run` runs the box four times, from 2LPT (output/) and 1LPT (output_1lpt/) initial
conditions of the same seed at z = 49, and from each with its phases inverted (output_inverted/,
output_1lpt_inverted/: the pairs) (`--set KEY=VALUE` passes on, e.g. --set
ics.resolution=32).  Then for each run prints, at every snapshot:
  - growth: max over the shells k < k_Ny/8 of |P(k, z) / (P(k, z_i) D1(z)^2 / D1(z_i)^2) - 1|
    (the realisation's own initial spectrum, so no cosmic variance; flagged above 2 % down to
    z = 2), and chi^2 per shell of P(k, z) against the input linear P(k) D1^2 below k_Ny/4
    (cosmic variance: ~1 while linear);
  - the number of FoF (b = 0.2) halos with >= 100 particles;
and, at z = 0, the FoF mass function against Warren et al. (2006), the FoF fit of colossus,
bin by bin in Poisson sigmas (halos.hdf5 in the output directory is the catalogue); the
Layzer-Irvine residual max |(K + W) - (K + W)_0 + ∫ (2K + W) dln a| / max |W| over the run
(from energy.csv), which must be < 1 %; the 1LPT/2LPT power ratio at each z (transients); and
the growth error of the pair's mean spectrum, in which the δ1 δ2 cross term of one
realisation cancels (Angulo & Pontzen 2016), flagged above 2 % down to z = 2.
Writes cosmo_dm.png.
"""
import subprocess
import sys
import tomllib
from pathlib import Path

import h5py
import numpy as np

from galsph import analysis
from galsph.physics import linear
from galsph.physics.cosmology import Comoving

HERE = Path(__file__).resolve().parent
RUNS = {"2LPT": ("output", []), "1LPT": ("output_1lpt", ["--set", "ics.lpt_order=1"]),
        "2LPT inverted": ("output_inverted", ["--set", "ics.invert_phases=true"]),
        "1LPT inverted": ("output_1lpt_inverted", ["--set", "ics.lpt_order=1",
                                                   "--set", "ics.invert_phases=true"])}
MIN_N = 100


def run_all(sets):
    for label, (out, extra) in RUNS.items():
        subprocess.run(["galsph", "run", str(HERE), "--overwrite", "--quiet",
                        "--set", f"output.directory={out}", *extra, *sets], check=True)


def snapshot_power(path, n_mesh):
    """(a, k [h/Mpc], P [(Mpc/h)^3], modes) of the dark matter of a snapshot."""
    with h5py.File(path, "r") as f:
        a, L = float(f["Header"].attrs["Time"]), float(f["Header"].attrs["BoxSize"])
        pos = f["PartType1/Coordinates"][...]
        m = f["PartType1/Masses"][...]
    k, P, modes = analysis.power_spectrum(pos, m, L, n_mesh, shot_noise=False)
    return a, k * 1e3, P * 1e-9, modes


def layzer_irvine(energy_csv):
    """(a, residual / max |W| so far): (K + W) - (K + W)_0 + ∫ (2K + W) dln a (trapezoid over
    the rows).  W is the zero-mean (Ewald) potential energy; the lattice of the initial
    conditions has W > 0 in that convention (a constant comoving W_c, which satisfies the
    equation by itself), so W crosses zero early and the residual is measured against the
    largest |W| reached."""
    e = np.genfromtxt(energy_csv, delimiter=",", names=True)
    a, K, W = e["a"], e["kinetic"], e["potential"]
    lna = np.log(a)
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (2 * K + W)[1:] * np.diff(lna)
                                                + 0.5 * (2 * K + W)[:-1] * np.diff(lna))])
    return a, (K + W - (K[0] + W[0]) + integral) / np.maximum.accumulate(np.abs(W))


def main():
    args = sys.argv[1:]
    if "--run" in args:
        args.remove("--run")
        run_all(args)
    cfg = tomllib.loads((HERE / "config.toml").read_text())
    c = cfg["cosmology"]
    cosmo = Comoving.from_parameters(c["Omega0"], c["OmegaLambda"], c["OmegaBaryon"],
                                     c["HubbleParam"], 0.1, 1.0 / (1 + c["z_begin"]), 1.0)
    growth = linear.Growth(cosmo.model)
    P_in = linear.LinearPower("eisenstein_hu", c["Omega0"], c["OmegaBaryon"], c["HubbleParam"],
                              cfg["ics"].get("n_s", 0.965), cfg["ics"].get("sigma_8", 0.81))
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(2, 2, figsize=(12, 9.5))
    spectra, ok = {}, True
    for label, (out, _) in RUNS.items():
        outdir = HERE / out
        snaps = analysis.snapshots(outdir)
        if not snaps:
            print(f"{label}: no snapshots in {outdir}")
            continue
        with h5py.File(snaps[0][1], "r") as f:
            n_side = round(int(f["Header"].attrs["NumPart_Total"][1]) ** (1 / 3))
            L = float(f["Header"].attrs["BoxSize"])
        mesh = 2 * n_side
        k_f, k_ny = 2 * np.pi / L * 1e3, np.pi * n_side / L * 1e3
        a0, k, P0, modes = snapshot_power(snaps[0][1], mesh)
        D0 = float(growth.D1(a0))
        print(f"{label}: {n_side}^3 in {L / 1e3:g} Mpc/h; shells k < k_Ny/8 = {k_ny / 8:.3g} "
              f"h/Mpc: {int(np.sum(k < k_ny / 8))}")
        print(f"{'z':>6} {'growth err':>11} {'chi2/shell':>10} {'halos>=100':>10}")
        for t, path in snaps:
            a, k, P, modes = snapshot_power(path, mesh)
            g2 = (float(growth.D1(a)) / D0) ** 2
            low = k < k_ny / 8
            err = float(np.max(np.abs(P[low] / (P0[low] * g2) - 1)))
            lin = P_in(k) * (float(growth.D1(a)) / float(growth.D1(1.0))) ** 2
            quarter = k < k_ny / 4               # chi^2 per shell against the input spectrum
            chi2 = float(np.mean((P[quarter] / lin[quarter] - 1) ** 2 * modes[quarter] / 2))
            z = 1 / a - 1
            h = analysis.halos(path, outdir / "halos.hdf5" if path == snaps[-1][1] else None,
                               min_particles=MIN_N) if z < 6 else {"n": []}
            spectra.setdefault(label, {})[round(z, 2)] = (k, P)
            flag = ""
            if z >= 2 - 1e-6 and err > 0.02:
                flag, ok = "  > 2 %", False
            print(f"{z:6.2f} {err:11.4f} {chi2:10.3f} {len(h['n']):10d}{flag}")
            if label == "2LPT":
                sel = k <= k_ny
                ax[0, 0].loglog(k[sel], P[sel], label=f"z = {z:.1f}")
                ax[0, 0].loglog(k[sel], lin[sel], "k:", lw=0.8)
        if label == "2LPT":
            ax[0, 0].axvline(k_ny / 8, color="gray", lw=0.5)
            ax[0, 0].set(xlabel="k [h/Mpc]", ylabel="P(k) [(Mpc/h)$^3$]",
                         title="dark matter (2LPT); dotted: linear theory")
            ax[0, 0].legend(fontsize=7)
        # the mass function at the last snapshot
        zl = 1 / snaps[-1][0] - 1
        h = analysis.halos(snaps[-1][1], min_particles=MIN_N)
        if len(h["mass"]) and zl < 0.01:                # the panel is z = 0
            m_p = h["mass"][0] / h["n"][0]
            bins = np.arange(np.log10(MIN_N * m_p), np.log10(h["mass"].max()) + 0.25, 0.25)
            cen, dn, err, counts = analysis.mass_function(h["mass"], L, bins)
            fit = _colossus_fof(c, cfg["ics"], cen, zl)
            sig = (dn - fit) / np.maximum(err, 1e-30)
            print(f"{label}: mass function at z = {zl:.2f} (Warren+06 FoF): log10 M, N, "
                  "N_fit, (N - N_fit)/sqrt(N_fit)")
            for lm, n, f_, s in zip(cen, counts, fit * (L / 1e3) ** 3 * 0.25, sig):
                print(f"   {lm:6.2f} {n:5d} {f_:8.1f} {(n - f_) / np.sqrt(max(f_, 1e-9)):+6.2f}")
            mk = "o" if label == "2LPT" else "s"
            ax[1, 0].errorbar(10 ** cen, dn, yerr=err, fmt=mk, ms=4, label=f"FoF {label}")
            if label == "2LPT":
                mm = np.geomspace(10 ** bins[0], 10 ** bins[-1], 50)
                ax[1, 0].loglog(mm, _colossus_fof(c, cfg["ics"], np.log10(mm), zl), "k-",
                                label="Warren et al. 2006")
        a_li, li = layzer_irvine(outdir / "energy.csv")
        worst = float(np.max(np.abs(li)))
        print(f"{label}: Layzer-Irvine max |residual| / max |W| = {worst:.2e}"
              + ("  > 1 %" if worst > 0.01 else ""))
        ok &= worst <= 0.01
        ax[1, 1].semilogx(a_li, li, label=label)
    ax[1, 0].set(xscale="log", yscale="log", xlabel="M [Msun/h]",
                 ylabel="dn/dlog$_{10}$M [h$^3$ Mpc$^{-3}$]", title=f"z = 0, >= {MIN_N} particles")
    ax[1, 0].legend(fontsize=8)
    ax[1, 1].set(xlabel="a", ylabel="Layzer-Irvine residual / max |W|",
                 title="d(K+W)/dt + H(2K+W) = 0")
    ax[1, 1].legend(fontsize=8)
    for lpt in ("2LPT", "1LPT"):
        if lpt not in spectra or f"{lpt} inverted" not in spectra:
            continue
        inv = spectra[f"{lpt} inverted"]
        pair = {z: 0.5 * (spectra[lpt][z][1] + inv[z][1]) for z in spectra[lpt] if z in inv}
        z0 = max(pair)
        k = spectra[lpt][z0][0]
        low = k < k_ny / 8
        print(f"pair mean ({lpt} and inverted): max over k < k_Ny/8 of |P/(P_i D^2/D_i^2) - 1|, "
              "and per shell")
        a0 = 1 / (1 + z0)
        for z in sorted(pair, reverse=True):
            g2 = (float(growth.D1(1 / (1 + z))) / float(growth.D1(a0))) ** 2
            r = pair[z][low] / (pair[z0][low] * g2) - 1
            flag = ""
            if z >= 2 - 1e-6 and np.max(np.abs(r)) > 0.02:
                flag, ok = "  > 2 %", False
            print(f"   z = {z:6.2f}: {np.max(np.abs(r)):.4f}   "
                  + " ".join(f"{x:+.4f}" for x in r) + flag)
    if "1LPT" in spectra and "2LPT" in spectra:
        print("1LPT / 2LPT power at k_Ny/4, k_Ny/2 (transients):")
        for z, (k, P2) in spectra["2LPT"].items():
            if z not in spectra["1LPT"]:
                continue
            k1, P1 = spectra["1LPT"][z]
            r = P1 / P2
            ax[0, 1].semilogx(k[k <= k_ny], r[k <= k_ny], label=f"z = {z:.1f}")
            i4, i2 = np.argmin(np.abs(k - k_ny / 4)), np.argmin(np.abs(k - k_ny / 2))
            print(f"   z = {z:6.2f}: {r[i4]:.4f} {r[i2]:.4f}")
        ax[0, 1].axhline(1, color="k", lw=0.5)
        ax[0, 1].set(xlabel="k [h/Mpc]", ylabel="P(1LPT) / P(2LPT)",
                     title="same seed, z_i = 49: the 1LPT transients")
        ax[0, 1].legend(fontsize=7)
    from matplotlib.ticker import NullFormatter
    for x in ax.ravel():
        x.xaxis.set_minor_formatter(NullFormatter())
    fig.tight_layout()
    fig.savefig(HERE / "cosmo_dm.png", dpi=110)
    print("wrote", HERE / "cosmo_dm.png")
    return 0 if ok else 1


def _colossus_fof(c, ics, log_m, z):
    """Warren et al. (2006) dn/dlog10 M (h^3 Mpc^-3) of FoF halos (colossus), for the initial
    conditions' no-wiggle Eisenstein & Hu spectrum."""
    from colossus.cosmology import cosmology as cc
    from colossus.lss import mass_function
    cc.setCosmology("galsph", flat=True, H0=100 * c["HubbleParam"], Om0=c["Omega0"],
                    Ob0=c["OmegaBaryon"], sigma8=ics.get("sigma_8", 0.81),
                    ns=ics.get("n_s", 0.965), relspecies=False, persistence="")
    return mass_function.massFunction(10 ** np.asarray(log_m), z, mdef="fof", model="warren06",
                                      q_out="dndlnM", ps_args={"model": "eisenstein98_zb"}) \
        * np.log(10.0)


if __name__ == "__main__":
    sys.exit(main())
