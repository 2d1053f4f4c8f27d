"""Velocity power spectrum at steady state and rms Mach number of every output*/ directory of
this run (one per scheme); writes turbulence.png."""
from pathlib import Path

from galsph.validation.reports import turbulence_report

if __name__ == "__main__":
    turbulence_report(Path(__file__).resolve().parent)
