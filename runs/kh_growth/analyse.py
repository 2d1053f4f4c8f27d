"""Metrics of the last snapshot of every output*/ directory of this run (one per scheme: run the
density-SPH twin with `galsph run runs/kh_growth --scheme density-entropy`); writes kh_growth.png."""
from pathlib import Path

from galsph.validation.reports import kh_growth_report

if __name__ == "__main__":
    kh_growth_report(Path(__file__).resolve().parent)
