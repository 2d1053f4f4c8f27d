"""The AGORA disk without cooling or star formation: does it stay put for 0.5 Gyr?

`--run` runs both schemes into output_pressure/ and output_density/ (`--set KEY=VALUE` passes
on).  For each, from the snapshots:
  - Sigma(R) of the gas and of the stellar disk in annuli of 0.5 kpc inside 3 R_d: the largest
    change from t = 0 to the last snapshot, relative, for 1.5 < R < 3 R_d and for the inner
    0.5 < R < 1.5 kpc, with the Poisson error of the annuli;
  - the rotation curve, the mass-weighted mean v_phi of the gas in the same annuli: the largest
    relative change outside 1 kpc;
  - Toomre Q(R) of gas (c_s kappa/(pi G Sigma_g)) and stars (sigma_R kappa/(3.36 G Sigma_*)) at
    the start and the end, kappa^2 = R d(Omega^2)/dR + 4 Omega^2 from the gas's rotation curve;
  - the angular momentum L_z(t) of the gas and of all particles (the static halo is spherical:
    no torque on the whole): max |L_z/L_z(0) - 1|, and the gas's median |z| (its vertical
    relaxation);
and writes disk_stable.png and disk_stable.md.
"""
import sys
from pathlib import Path

import h5py
import numpy as np

from galsph import analysis, units
from galsph.validation.plots import pyplot
from galsph.validation.reports import run_if_asked

HERE = Path(__file__).resolve().parent
SCHEMES = ("pressure", "density")
EDGES = np.arange(0.0, 3 * 3.432 + 1e-9, 0.5)
R_D = 3.432
RC = 0.5 * (EDGES[1:] + EDGES[:-1])


def read(path):
    with h5py.File(path, "r") as f:
        t = float(f["Header"].attrs["Time"])
        c = 0.5 * np.asarray(f["Header"].attrs["BoxSize"], dtype=np.float64)
        out = {}
        for name, key in (("gas", "PartType0"), ("stars", "PartType2"), ("bulge", "PartType3")):
            g = f[key]
            d = {"pos": g["Coordinates"][...] - c, "vel": g["Velocities"][...],
                 "m": g["Masses"][...]}
            if name == "gas":
                d["u"] = g["InternalEnergy"][...]
            out[name] = d
    return t, out


def rings(d):
    """Sigma, mean v_phi, sigma_R per annulus, and the counts."""
    x, v, m = d["pos"], d["vel"], d["m"]
    R = np.hypot(x[:, 0], x[:, 1])
    vphi = (x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0]) / R
    vR = (x[:, 0] * v[:, 0] + x[:, 1] * v[:, 1]) / R
    k = np.digitize(R, EDGES) - 1
    nb = len(EDGES) - 1
    area = np.pi * np.diff(EDGES ** 2)
    n = np.bincount(k[k < nb], minlength=nb)
    M = np.bincount(k[k < nb], m[k < nb], minlength=nb)
    sel = k < nb
    mv = np.bincount(k[sel], (m * vphi)[sel], minlength=nb) / np.maximum(M, 1e-300)
    vr2 = np.bincount(k[sel], (m * vR ** 2)[sel], minlength=nb) / np.maximum(M, 1e-300)
    return M / area, mv, np.sqrt(vr2), n


def toomre(gas, stars):
    G = units.G_CODE
    Sg, vphi, _, _ = rings(gas)
    Ss, _, sR, _ = rings(stars)
    Rc = 0.5 * (EDGES[1:] + EDGES[:-1])
    vphi = np.convolve(np.pad(vphi, 1, mode="edge"), np.ones(3) / 3, mode="valid")  # 3 rings
    Omega2 = (vphi / Rc) ** 2
    kappa = np.sqrt(np.maximum(Rc * np.gradient(Omega2, Rc) + 4 * Omega2, 0.0))
    R = np.hypot(gas["pos"][:, 0], gas["pos"][:, 1])
    k = np.digitize(R, EDGES) - 1
    nb = len(EDGES) - 1
    u = np.bincount(k[k < nb], gas["u"][k < nb], minlength=nb) / np.maximum(
        np.bincount(k[k < nb], minlength=nb), 1)
    c_s = np.sqrt(10.0 / 9.0 * u)
    return Rc, c_s * kappa / (np.pi * G * Sg), sR * kappa / (3.36 * G * Ss)


def measure(out):
    snaps = analysis.snapshots(out)
    first, last = snaps[0][1], snaps[-1][1]
    t0, s0 = read(first)
    t1, s1 = read(last)
    res = {"t_Gyr": t1 * units.UNIT_TIME_CGS / (1e9 * 365.25 * 86400)}
    for c in ("gas", "stars"):
        S0, v0, _, n0 = rings(s0[c])
        S1, v1, _, n1 = rings(s1[c])
        rel = np.abs(S1 / np.maximum(S0, 1e-300) - 1)
        noise = np.sqrt(1 / np.maximum(n0, 1) + 1 / np.maximum(n1, 1))
        for part, sel in (("outer", RC > 1.5), ("inner", (RC > 0.5) & (RC < 1.5))):
            res[f"dSigma_{c}_{part}"] = float(rel[sel].max())
            res[f"noise_{c}_{part}"] = float(noise[sel].max())
        res[f"Sigma_{c}"] = (S0, S1)
        if c == "gas":
            res["dv_gas"] = float(np.max(np.abs(v1[RC > 1] / v0[RC > 1] - 1)))
            res["vphi"] = (v0, v1)
    L, Ltot, zmed, times = [], [], [], []
    for _, p in snaps:
        t, s = read(p)
        Lz = {c: np.sum(d["m"] * (d["pos"][:, 0] * d["vel"][:, 1] - d["pos"][:, 1] * d["vel"][:, 0]))
              for c, d in s.items()}
        L.append(Lz["gas"])
        Ltot.append(sum(Lz.values()))
        zmed.append(float(np.median(np.abs(s["gas"]["pos"][:, 2]))))
        times.append(t)
    L, Ltot = np.array(L), np.array(Ltot)
    res["dL"] = float(np.max(np.abs(L / L[0] - 1)))
    res["dLtot"] = float(np.max(np.abs(Ltot / Ltot[0] - 1)))
    res["L"], res["Ltot"] = L / L[0], Ltot / Ltot[0]
    res["zmed"], res["times"] = np.array(zmed), np.array(times)
    res["Q0"], res["Q1"] = toomre(s0["gas"], s0["stars"]), toomre(s1["gas"], s1["stars"])
    return res


def main():
    run_if_asked(HERE, sys.argv[1:])
    plt = pyplot()
    fig, ax = plt.subplots(1, 4, figsize=(19, 4.6))
    Rc = 0.5 * (EDGES[1:] + EDGES[:-1])
    table = ["| scheme | t (Gyr) | max \\|ΔΣ/Σ\\| gas, stars for 1.5 < R < 3 R_d (gas noise, 1σ) | "
             "... for 0.5 < R < 1.5 kpc | max \\|Δv_φ/v_φ\\| gas, R > 1 kpc | "
             "max ΔL_z/L_z gas, all | median \\|z\\| gas, start → end (kpc) | "
             "min Q_gas, Q_* for 1.5 < R < 3 R_d (start → end) |",
             "|---|---|---|---|---|---|---|---|"]
    for s, col in zip(SCHEMES, ("C0", "C3")):
        out = HERE / f"output_{s}"
        if not analysis.snapshots(out):
            print(f"{s}: no snapshots")
            continue
        r = measure(out)
        inner = (Rc > 1.5) & (Rc < 3 * R_D)
        table.append(f"| {s}-entropy | {r['t_Gyr']:.3f} | "
                     + " | ".join(f"{r[f'dSigma_gas_{p}']:.3f}, {r[f'dSigma_stars_{p}']:.3f} "
                                  f"({r[f'noise_gas_{p}']:.3f})" for p in ("outer", "inner"))
                     + " | "
                     f"{r['dv_gas']:.3f} | {r['dL']:.1e}, {r['dLtot']:.1e} | {r['zmed'][0]:.3f} → "
                     f"{r['zmed'][-1]:.3f} | {np.nanmin(r['Q0'][1][inner]):.2f} → "
                     f"{np.nanmin(r['Q1'][1][inner]):.2f}, {np.nanmin(r['Q0'][2][inner]):.2f} → "
                     f"{np.nanmin(r['Q1'][2][inner]):.2f} |")
        for c, ls in (("gas", "-"), ("stars", "--")):
            S0, S1 = r[f"Sigma_{c}"]
            ax[0].semilogy(Rc, S0 * 1e4, ls, color="k", lw=0.8)
            ax[0].semilogy(Rc, S1 * 1e4, ls, color=col, label=f"{s}: {c}, end")
        v0, v1 = r["vphi"]
        ax[1].plot(Rc, v0, color="k", lw=0.8)
        ax[1].plot(Rc, v1, color=col, label=f"{s}: gas v_φ, end")
        for q, ls, lab in ((1, "-", "gas"), (2, "--", "stars")):
            ax[2].plot(Rc, r["Q0"][q], ls, color="k", lw=0.8)
            ax[2].plot(Rc, r["Q1"][q], ls, color=col, label=f"{s}: Q_{lab}, end")
        tg = r["times"] * units.UNIT_TIME_CGS / (1e9 * 365.25 * 86400)
        ax[3].plot(tg, r["L"] - 1, color=col, label=f"{s}: gas L_z/L_z(0) − 1")
        ax[3].plot(tg, r["Ltot"] - 1, ":", color=col, label=f"{s}: all particles")
    ax[0].set(xlabel="R (kpc)", ylabel="Σ (M☉/pc²)", title="surface density (black: t = 0)")
    ax[1].set(xlabel="R (kpc)", ylabel="km/s", title="gas rotation (black: t = 0)")
    ax[2].set(xlabel="R (kpc)", ylabel="Q", yscale="log", title="Toomre Q (black: t = 0)")
    ax[3].set(xlabel="t (Gyr)", title="angular momentum (static spherical halo)")
    for x in ax:
        x.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(HERE / "disk_stable.png", dpi=110)
    (HERE / "disk_stable.md").write_text("\n".join(table) + "\n")
    print("\n".join(table))
    return 0


if __name__ == "__main__":
    sys.exit(main())
