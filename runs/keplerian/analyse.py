"""Survival of the Keplerian ring in every output*/ directory of this run (orbits on circular
orbits, angular-momentum profile against Kepler); writes keplerian.png."""
from pathlib import Path

from galsph.validation.reports import keplerian_report

if __name__ == "__main__":
    keplerian_report(Path(__file__).resolve().parent)
