"""Metrics of the last snapshot of every output*/ directory of this run (one per scheme: run the
density-SPH twin with `galsph run runs/gresho --scheme density-entropy`); writes gresho.png."""
from pathlib import Path

from galsph.validation.reports import gresho_report

if __name__ == "__main__":
    gresho_report(Path(__file__).resolve().parent)
