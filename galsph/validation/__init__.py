"""Validation of the engine on test problems with analytic or reference results; nothing in the
engine imports it (only `galsph validate`, `runs/<name>/analyse.py` and the tests do).

    measures   the problems' measurements (numbers from particles, snapshots or a run's set-up)
    plots      their figures (one PNG each)
    problems   the problems of `galsph validate`: variants, levels, the table rows of each
    suite      running the variants (skip, continue, restart), status, the table
    reports    the run-directory reports called by runs/<name>/analyse.py

The analytic solutions are in `galsph.exact`, outside this package because the IC generators may
use them; the generic snapshot helpers are in `galsph.analysis`.
"""
