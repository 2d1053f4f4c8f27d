"""Lagrangian radii and energy of the Plummer sphere over 10 dynamical times; writes profile.png."""
from pathlib import Path

from galsph.validation.reports import equilibrium_report

if __name__ == "__main__":
    equilibrium_report(Path(__file__).resolve().parent)
