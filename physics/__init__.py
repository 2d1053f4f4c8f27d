"""Source-term physics coupled to the hydro core (cooling, star formation, winds, potentials...).

Each module implements the `SourceTerm` interface of DESIGN §3 and is registered in `MODULES`
(config section name -> factory(section, ctx) returning the source term or None), which
`galsph.run` reads; the core never imports these modules directly.  Energy changes enter
pressure-entropy SPH as rates over a step (psph.md §6.2).  Optional methods:
`potential_energy(parts)` (added to energy.csv's potential column), `state()` -> dict of arrays
and `restore(dict)` (what the module carries between steps, for checkpoints).
"""
from __future__ import annotations

from typing import Protocol

import numpy as np


class SourceTerm(Protocol):
    def timestep(self, parts, state) -> np.ndarray | None:
        """Optional per-particle timestep constraint."""

    def apply(self, parts, active, dt, state) -> None:
        """Change A, v, mass or types of the active particles over dt."""


from . import cosmology, potentials, turbulence

MODULES = {"potential": potentials.from_config, "turbulence": turbulence.from_config}
# every section a module owns: its keys (validated by galsph.config); cosmology is the service
# of the timeline (physics/cosmology.py from_config), not a source term
SECTIONS = {m.NAME: m.SCHEMA for m in (cosmology, potentials, turbulence)}
