"""Seeded-mode amplitude against time and density maps of every output*/ directory of this run
(one per scheme); writes kh_rollup.png."""
from pathlib import Path

from galsph.validation.reports import kh_rollup_report

if __name__ == "__main__":
    kh_rollup_report(Path(__file__).resolve().parent)
