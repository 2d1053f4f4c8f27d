"""Energy conservation (max |E/E0 - 1|) and radial density, entropy and velocity profiles of the
last snapshot(s) of the Evrard collapse; writes profile.png."""
from pathlib import Path

from galsph.validation.reports import evrard_report

if __name__ == "__main__":
    evrard_report(Path(__file__).resolve().parent)
