"""Isochoric cooling of a uniform box against solve_ivp of the same rates, and the cooling curve.

`--run` first runs the variants into output_<label>/ (about 6 minutes on 2 cores after the
numba compilation): both schemes; n_H = 0.1 and 1e-3 cm^-3, without a UV background and with
FG09's z = 0 rates, each at timestep_factor 0.1, 0.03 and 0.01; and n_H = 10 with FG09 at z = 3
and no cooling timestep (courant steps longer than the cooling time, up to 1e4 times it at the
H peak).  For every output_*/ prints the largest |T/T_exact - 1| over the steps where the exact
|d ln T / d ln t| <= 5, the error of the times T passes 1e5 and 2e4 K, the final T against the
exact one (the equilibrium, where there is a UVB) and the energy accounting max |(E - sources)
/ E_0 - 1| from energy.csv (the energy the factor-2 limit of a kick holds back, in the steps
longer than the cooling time, is not in the sources); writes cooling_box.png: T(t) of every variant over the exact
curves, and the collisional-equilibrium cooling curve with its processes (KWH96 Fig. 1).
"""
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np

from galsph import units
from galsph.exact import cooling as ref
from galsph.physics import cooling as C

HERE = Path(__file__).resolve().parent
FG09 = C.read_treecool(C.DATA / "TREECOOL_fg09")
CASES = {   # label: (n_H, uvb, redshift, t_end, more settings)
    "nH0.1": (0.1, "none", 0.0, 0.03, []),
    "nH0.1_fg09": (0.1, "fg09", 0.0, 0.03, []),
    "nH1e-3": (1e-3, "none", 0.0, 2.5, ["time.courant=0.3"]),
    "nH1e-3_fg09": (1e-3, "fg09", 0.0, 2.5, ["time.courant=0.3"]),
    "nH10_fg09_z3_long_steps": (10.0, "fg09", 3.0, 0.1, ["cooling.timestep_factor=0"]),
}
FACTORS = (0.1, 0.03, 0.01)


def variants():
    for scheme in ("pressure-entropy", "density-entropy"):
        for case, (nH, uvb, z, t_end, more) in CASES.items():
            for f in (FACTORS if "long" not in case else (0,)):
                label = f"{scheme.split('-')[0]}_{case}" + (f"_f{f}" if f else "")
                rho = nH * C.M_H / C.X_H / units.UNIT_DENSITY_CGS
                sets = [f"hydro.scheme={scheme}", f"ics.rho={rho}", f'cooling.uvb="{uvb}"',
                        f"cooling.redshift={z}", f"cooling.timestep_factor={f}",
                        f"simulation.t_end={t_end}", f"output.interval={t_end}",
                        f"time.dt_max={t_end / 50}", "output.energy_every=1",
                        f"output.directory=output_{label}"] + more
                yield label, (nH, uvb, z), sets


def run_all():
    for label, _, sets in variants():
        args = ["galsph", "run", str(HERE), "--overwrite", "--quiet"]
        for s in sets:
            args += ["--set", s]
        subprocess.run(args, check=True)


def history(out, uvb, z):
    """t (code), T (K) at every step, n_H of the box (its SPH density), energy drift."""
    e = np.genfromtxt(out / "energy.csv", delimiter=",", names=True)
    with h5py.File(out / "snapshot_000.hdf5") as h:
        g = h["PartType0"]
        M, rho = g["Masses"][:].sum(), g["Density"][:].mean()
    cooling = C.Cooling(None if uvb == "none" else FG09)
    T, _ = cooling.temperature(e["thermal"] / M, rho, z)
    drift = np.max(np.abs((e["total"] - e["sources"]) / e["total"][0] - 1.0))
    return e["time"], T, C.X_H * rho * units.UNIT_DENSITY_CGS / C.M_H, drift


def crossing(t, T, level):
    k = int(np.flatnonzero(T < level)[0])
    w = np.log(T[k - 1] / level) / np.log(T[k - 1] / T[k])
    return t[k - 1] + w * (t[k] - t[k - 1])


def main():
    if "--run" in sys.argv:
        run_all()
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(2, 3, figsize=(15, 8.5))
    panels = {"nH0.1": axes[0, 0], "nH0.1_fg09": axes[0, 1], "nH1e-3": axes[0, 2],
              "nH1e-3_fg09": axes[1, 0], "nH10_fg09_z3_long_steps": axes[1, 1]}
    print(f"{'variant':44s} {'steps':>6s} {'max|dT/T|':>10s} {'t(1e5K)':>9s} {'t(2e4K)':>9s} "
          f"{'T_end':>9s} {'energy':>8s}")
    drawn = set()
    for label, (nH0, uvb, z), _ in variants():
        out = HERE / f"output_{label}"
        if not (out / "energy.csv").exists():
            continue
        t, T, nH, drift = history(out, uvb, z)
        bg = None if uvb == "none" else tuple(C.uvb_at(FG09, z))
        want = ref.isochoric(nH, T[0], t[1:] * units.UNIT_TIME_CGS, z=z, uvb=bg)
        t, T = t[1:], T[1:]
        if "long" in label:     # the exact T is at the equilibrium after the first step
            err = dt1 = dt2 = np.nan
        else:
            calm = np.abs(np.gradient(np.log(want), np.log(t))) <= 5.0
            err = np.max(np.abs(T[calm] / want[calm] - 1))
            dt1, dt2 = (crossing(t, T, lv) / crossing(t, want, lv) - 1 for lv in (1e5, 2e4))
        print(f"{label:44s} {len(t):6d} {err:10.2e} {dt1:+9.1e} {dt2:+9.1e} "
              f"{T[-1] / want[-1] - 1:+9.1e} {drift:8.1e}")
        rest = label.split("_", 1)[1]
        case = rest if rest in CASES else rest.rsplit("_f", 1)[0]
        ax = panels[case]
        myr = units.UNIT_TIME_CGS / 3.15576e13
        if case not in drawn:
            ax.plot(t * myr, want, "k-", lw=3, alpha=0.3, label="solve_ivp, same rates")
            drawn.add(case)
        note = f" (max {100 * err:.2f} %)" if np.isfinite(err) else ""
        ax.plot(t * myr, T, "-" if label.startswith("pressure") else "--", lw=1,
                label=label.replace(f"_{case}", "") + note)
    for case, ax in panels.items():
        nH, uvb, z, _, _ = CASES[case]
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("t [Myr]")
        ax.set_ylabel("T [K]")
        ax.set_title(f"n_H = {nH:g} cm$^{{-3}}$, UVB {uvb}" + (f" z = {z:g}" if uvb != "none"
                                                               else ""), fontsize=10)
        ax.legend(fontsize=7)
    ax = axes[1, 2]
    lt = np.arange(3.9, 8.5, 0.01)
    lam, _ = C.cooling_curve(lt, 1.0)
    parts = [ref.lambda_parts(1.0, 10 ** x, 0.0, None) for x in lt]
    groups = {"H0 excitation": ["exc_H0"], "He+ excitation": ["exc_Hep"],
              "collisional ionisation": ["ion_H0", "ion_He0", "ion_Hep"],
              "recombination": ["rec_Hp", "rec_Hep", "rec_Hepp", "diel"], "free-free": ["ff"]}
    ax.plot(lt, lam, "k-", lw=2, label="galsph total")
    for name, keys in groups.items():
        ax.plot(lt, [sum(p[k] for k in keys) for p in parts], lw=1, label=name)
    ax.set_yscale("log")
    ax.set_ylim(1e-25, 3e-22)
    ax.set_xlabel("log$_{10}$ T [K]")
    ax.set_ylabel(r"$\Lambda/n_{\rm H}^2$ [erg cm$^3$ s$^{-1}$]")
    ax.set_title("collisional equilibrium, no UVB (KWH96 Fig. 1)", fontsize=10)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(HERE / "cooling_box.png", dpi=110)
    print(f"wrote {HERE / 'cooling_box.png'}")


if __name__ == "__main__":
    main()
