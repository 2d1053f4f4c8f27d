"""Surviving cloud mass against t/tau_KH for every output*/ directory of this run (one per scheme)
and density slices; writes blob.png."""
from pathlib import Path

from galsph.validation.reports import blob_report

if __name__ == "__main__":
    blob_report(Path(__file__).resolve().parent)
