"""Compare the last snapshot(s) of this run with the exact Riemann solution.

Prints mean |rho - rho_exact| over 0.6 <= x <= 1.5 for every output*/ directory (one per
scheme) and writes profile.png beside this script.
"""
from pathlib import Path

from galsph.validation.reports import riemann_report

if __name__ == "__main__":
    riemann_report(Path(__file__).resolve().parent, window=(0.6, 1.5))
