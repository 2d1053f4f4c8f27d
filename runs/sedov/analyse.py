"""Shock radius of the last snapshot(s) against Sedov-Taylor, R_s = 1.1517 (E t^2/rho)^(1/5)
(peak of the density in 40 radial bins over half the box); writes profile.png."""
from pathlib import Path

from galsph.validation.reports import sedov_report

if __name__ == "__main__":
    sedov_report(Path(__file__).resolve().parent)
