"""Sod BCC 3D beside SWIFT's pressure-entropy result (mean |rho - rho_exact| = 0.0105 over
0.5 < x < 1.5 at t = 0.2).  Writes profile.png with SWIFT's binned profile overplotted."""
from pathlib import Path

from galsph.validation.reports import riemann_report

HERE = Path(__file__).resolve().parent
SWIFT = HERE.parents[1] / ".." / "shared" / "reference" / "swift_sod_bcc_t0.2.csv"

if __name__ == "__main__":
    res = riemann_report(HERE, window=(0.5, 1.5), reference_csv=SWIFT.resolve())
    for name, l1 in res.items():
        print(f"{name}: {l1:.5f} vs SWIFT pressure-entropy 0.01050 "
              f"({'at or below' if l1 <= 0.0105 else 'above'})")
