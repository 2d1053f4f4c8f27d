"""Post-shock density (exact 64), shock radius (exact t/3) and L1(rho) of the last snapshot(s)
against the Noh solution; writes profile.png."""
from pathlib import Path

from galsph.validation.reports import noh_report

if __name__ == "__main__":
    noh_report(Path(__file__).resolve().parent)
