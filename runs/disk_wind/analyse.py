"""The AGORA disk with cooling, SH03 star formation and kinetic winds in a hot corona,
pressure-entropy against density-entropy SPH.

`--run` runs both schemes into output_pressure/ and output_density/ (`--set KEY=VALUE` passes
on; a stopped run continues with `galsph run runs/disk_wind --restart --set
hydro.scheme=... --set output.directory=...`).  For each scheme, from the snapshots:
  - SFR(t) in 10 Myr bins from the stars' formation times, and its mean over the last 100 Myr;
  - the Kennicutt-Schmidt relation: Σ_SFR (the gas's instantaneous SFR) against Σ_gas in 1 kpc
    annuli within |z| < 2 kpc, averaged over the snapshots of the last 100 Myr, against
    Kennicutt (1998), Σ_SFR = 2.5e-4 (Σ_gas / M☉ pc⁻²)^1.4 M☉ yr⁻¹ kpc⁻²: the fitted slope and the
    median ratio to it where Σ_gas > 5 M☉/pc²;
  - the gas's mass flux out through |z| = 10 and 20 kpc (R < 20 kpc) against η SFR(t - z/v_w);
  - the measured difference at the contacts between the disk, the wind and the corona: the rms
    of ln P of each gas particle about the linear fit to its 32 nearest gas neighbours' ln P
    (the pressure blip), for particles whose neighbours span a temperature ratio > 10 (the
    contacts) and < 2 (smooth gas), within 20 kpc of the centre, over the snapshots of the last
    100 Myr; and the mass fraction of the wind material
    (metal-enriched gas at 5 < |z| < 20 kpc) hotter than 10^5.5 K;
  - energy: max |Δ(total − sources)| over the run, and the energy the winds put in and cooling
    took out, over the initial kinetic energy K₀;
and writes disk_wind.png (SFR, KS, fluxes, contact scatter), disk_wind_maps.png (face-on and
edge-on gas density and temperature, 100 kpc, both schemes at the same times) and disk_wind.md.
"""
import sys
from pathlib import Path

import h5py
import numpy as np
from scipy.spatial import cKDTree

from galsph import analysis, units
from galsph.validation.plots import pyplot
from galsph.validation.reports import run_if_asked

HERE = Path(__file__).resolve().parent
SCHEMES = ("pressure", "density")
MYR = units.UNIT_TIME_CGS / (1e6 * 365.25 * 86400)        # code time in Myr
ETA, V_WIND = 2.0, 483.0                                    # the config's mass loading; km/s
KS_EDGES = np.arange(0.0, 15.01, 1.0)
LATE = 100.0                                                # Myr: the settled stretch
LAG = 10.0 / (V_WIND * 1.0227e-3)                           # Myr to 10 kpc (1 km/s = 1.0227e-3 kpc/Myr)
MSUN_PC2 = 3.0856775814913673e18 ** 2 / 1.98841e33          # g/cm² -> M☉/pc²
X_H = 0.76


def contact_scatter(path, k=32, r_max=20.0):
    """(rms of ln P about the linear fit to its k nearest gas neighbours' ln P at contacts,
    where the neighbours' T spans a factor > 10; the same where it spans < 2; the wind
    material's mass fraction above 10^5.5 K; the number of contact particles) of one snapshot,
    for the gas within r_max (kpc) of the centre."""
    with h5py.File(path, "r") as f:
        c = 0.5 * np.asarray(f["Header"].attrs["BoxSize"], dtype=np.float64)
        g = f["PartType0"]
        x = g["Coordinates"][...] - c
        P, u = g["Pressure"][...], g["InternalEnergy"][...]
        Z, m = g["Metallicity"][...], g["Masses"][...]
        ne = g["ElectronAbundance"][...]
    mu = 4.0 / (1.0 + 3.0 * X_H + 4.0 * X_H * ne)
    T = (2.0 / 3.0) * mu * 1.67262192e-24 * u * 1e10 / 1.380649e-16
    near = np.flatnonzero(np.linalg.norm(x, axis=1) < r_max)
    _, nb = cKDTree(x).query(x[near], k + 1)
    lnP, lnT = np.log(P), np.log(T)
    X = np.concatenate([np.ones(nb[:, 1:].shape + (1,)), x[nb[:, 1:]] - x[near][:, None]], axis=2)
    beta = np.linalg.solve(np.einsum("nki,nkj->nij", X, X),
                           np.einsum("nki,nk->ni", X, lnP[nb[:, 1:]])[..., None])
    dev = lnP[near] - beta[:, 0, 0]                  # ln P_i against the neighbours' plane at x_i
    span = lnT[nb].max(axis=1) - lnT[nb].min(axis=1)
    contact, smooth = span > np.log(10.0), span < np.log(2.0)
    wind = (Z > 0) & (np.abs(x[:, 2]) > 5.0) & (np.abs(x[:, 2]) < 20.0)
    f_hot = float(m[wind & (T > 10 ** 5.5)].sum() / m[wind].sum()) if wind.any() else np.nan
    rms = lambda d: float(np.sqrt(np.mean(d ** 2))) if len(d) else np.nan
    return rms(dev[contact]), rms(dev[smooth]), f_hot, int(contact.sum())


def measure(out):
    snaps = analysis.snapshots(out)
    times = np.array([t for t, _ in snaps]) * MYR
    last = snaps[-1][1]
    bins = np.arange(0.0, times[-1] + 1e-6, 10.0)
    tc, sfr = analysis.star_formation_history(last, bins)
    late = times >= times[-1] - LATE
    res = {"t_end": times[-1], "sfr_t": (tc, sfr),
           "sfr_late": float(sfr[tc > times[-1] - LATE].mean()) if (tc > times[-1] - LATE).any()
           else np.nan}
    Sg, Ss = [], []
    for (t, p), ok in zip(snaps, late):
        if ok:
            prof = analysis.disk_profiles(p, KS_EDGES, z_max=2.0)
            Sg.append(prof["Sigma_gas"])
            Ss.append(prof["Sigma_sfr"])
    Sg, Ss = np.mean(Sg, axis=0), np.mean(Ss, axis=0)
    res["ks"] = (Sg, Ss)
    fit = (Sg > 5.0) & (Ss > 0)
    if fit.sum() >= 3:
        slope, icpt = np.polyfit(np.log10(Sg[fit]), np.log10(Ss[fit]), 1)
        res["ks_slope"] = float(slope)
        res["ks_ratio"] = float(np.median(Ss[fit] / (2.5e-4 * Sg[fit] ** 1.4)))
    else:
        res["ks_slope"] = res["ks_ratio"] = np.nan
    flux = {10.0: [], 20.0: []}
    for _, p in snaps:
        f = analysis.plane_fluxes(p, heights=(10.0, 20.0), thickness=2.0, radius=20.0)
        for z in flux:
            flux[z].append(f[z])
    res["flux"] = {z: np.array(v) for z, v in flux.items()}
    res["times"] = times
    expect = ETA * np.interp(times - LAG, tc, sfr, left=0.0)
    out10 = res["flux"][10.0][:, 0]
    res["loading"] = float(np.mean(out10[late]) / np.mean(expect[late])) if \
        np.mean(expect[late]) > 0 else np.nan
    e = np.genfromtxt(out / "energy.csv", delimiter=",", names=True)
    r = e["total"] - e["sources"]
    res["energy"] = float(np.max(np.abs(r - r[0])) / e["kinetic"][0])
    res["e_winds"], res["e_cooling"] = (float(e[c][-1] / e["kinetic"][0]) for c in
                                        ("sources_winds", "sources_cooling"))
    cs = np.array([contact_scatter(p) for (_, p), ok in zip(snaps, late) if ok])
    res["sigma_contact"], res["sigma_rest"] = float(cs[:, 0].mean()), float(cs[:, 1].mean())
    res["f_hot_wind"], res["n_contact"] = float(np.nanmean(cs[:, 2])), int(cs[:, 3].mean())
    return res


def maps(figure_times):
    from matplotlib.colors import LogNorm
    plt = pyplot()
    rows = [(s, f) for s in SCHEMES for f in ("density", "temperature")]
    fig, ax = plt.subplots(len(rows), 2 * len(figure_times), layout="constrained",
                           figsize=(4.0 * 2 * len(figure_times) + 1.0, 4.0 * len(rows)))
    for j, t_want in enumerate(figure_times):
        for s in SCHEMES:
            snaps = analysis.snapshots(HERE / f"output_{s}")
            if not snaps:
                continue
            t, p = min(snaps, key=lambda q: abs(q[0] * MYR - t_want))
            m = analysis.disk_maps(p, width=100.0, resolution=400, fields=("density", "temperature"))
            for f in ("density", "temperature"):
                i = rows.index((s, f))
                for k, view in enumerate(("face", "edge")):
                    a = ax[i, 2 * j + k]
                    img = m[view, f] * (MSUN_PC2 if f == "density" else 1.0)
                    norm = LogNorm(1e-2, 1e2) if f == "density" else LogNorm(1e4, 1e7)
                    im = a.imshow(img, origin="lower", extent=(-50, 50, -50, 50), norm=norm,
                                  cmap="viridis" if f == "density" else "inferno")
                    a.set_title(f"{s}-entropy, {view}-on, {f}, t = {t * MYR:.0f} Myr", fontsize=8)
                    a.set_xticks([-40, 0, 40])
                    a.set_yticks([-40, 0, 40])
                if j == len(figure_times) - 1:          # one colour bar per row
                    fig.colorbar(im, ax=ax[i, :], fraction=0.02, pad=0.01,
                                 label="Σ (M☉/pc²)" if f == "density" else "T (K)")
    fig.savefig(HERE / "disk_wind_maps.png", dpi=90)


def main():
    run_if_asked(HERE, sys.argv[1:])
    plt = pyplot()
    fig, ax = plt.subplots(1, 4, figsize=(19, 4.6))
    table = ["| scheme | t (Myr) | SFR, last 100 Myr (M☉/yr) | KS slope (Kennicutt 1.4) | "
             "Σ_SFR / Kennicutt (median) | flux(10 kpc) / η SFR(t − 20 Myr) | "
             "rms Δln P: contacts, smooth gas | hot wind fraction (> 10^5.5 K) | "
             "max \\|Δ(E − sources)\\|, winds' and cooling's E (/ K₀) |",
             "|---|---|---|---|---|---|---|---|---|"]
    results = {}
    for s, col in zip(SCHEMES, ("C0", "C3")):
        out = HERE / f"output_{s}"
        if len(analysis.snapshots(out)) < 2:
            print(f"{s}: no snapshots")
            continue
        r = results[s] = measure(out)
        table.append(f"| {s}-entropy | {r['t_end']:.0f} | {r['sfr_late']:.2f} | "
                     f"{r['ks_slope']:.2f} | {r['ks_ratio']:.2f} | {r['loading']:.2f} | "
                     f"{r['sigma_contact']:.3f}, {r['sigma_rest']:.3f} "
                     f"({r['n_contact']} contact particles) | {r['f_hot_wind']:.2f} | "
                     f"{r['energy']:.1e}, {r['e_winds']:.3f}, {r['e_cooling']:.3f} |")
        tc, sfr = r["sfr_t"]
        ax[0].step(tc, sfr, where="mid", color=col, label=f"{s}-entropy")
        Sg, Ss = r["ks"]
        ok = Ss > 0
        ax[1].loglog(Sg[ok], Ss[ok], "o", color=col, label=f"{s}-entropy (1 kpc annuli)")
        for z, ls in ((10.0, "-"), (20.0, "--")):
            ax[2].plot(r["times"], r["flux"][z][:, 0], ls, color=col, label=f"{s}: out, |z| = {z:.0f}")
        ax[2].plot(r["times"], ETA * np.interp(r["times"] - LAG, tc, sfr, left=0.0), ":", color=col,
                   label=f"{s}: η SFR(t − {LAG:.0f} Myr)")
    S = np.geomspace(1, 1e3, 20)
    ax[1].loglog(S, 2.5e-4 * S ** 1.4, "k-", lw=0.8, label="Kennicutt (1998)")
    if results:
        names = list(results)
        xs = np.arange(len(names))
        ax[3].bar(xs - 0.2, [results[s]["sigma_contact"] for s in names], 0.4, label="contacts")
        ax[3].bar(xs + 0.2, [results[s]["sigma_rest"] for s in names], 0.4, label="smooth gas")
        ax[3].set_xticks(xs, [f"{s}-entropy" for s in names])
    ax[0].set(xlabel="t (Myr)", ylabel="M☉/yr", title="star formation rate")
    ax[1].set(xlabel="Σ_gas (M☉/pc²)", ylabel="Σ_SFR (M☉/yr/kpc²)", title="Kennicutt-Schmidt")
    ax[2].set(xlabel="t (Myr)", ylabel="M☉/yr", title="wind mass flux, R < 20 kpc")
    ax[3].set(ylabel="rms of ln P_i about its 32 neighbours' fit", title="pressure blips")
    for a in ax:
        a.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(HERE / "disk_wind.png", dpi=110)
    if results:
        t_end = min(r["t_end"] for r in results.values())
        maps([0.5 * t_end, t_end])
    (HERE / "disk_wind.md").write_text("\n".join(table) + "\n")
    print("\n".join(table))
    return 0


if __name__ == "__main__":
    sys.exit(main())
