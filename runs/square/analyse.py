"""Metrics of the last snapshot of every output*/ directory of this run (one per scheme: run the
density-SPH twin with `galsph run runs/square --scheme density-entropy`); writes square.png."""
from pathlib import Path

from galsph.validation.reports import square_report

if __name__ == "__main__":
    square_report(Path(__file__).resolve().parent)
