"""Physics coupled to the core: the background cosmology and the modules of the
galsph.coupling protocol (cooling, star formation, winds, potentials, driving, ...).

`MODULES` registers each protocol module class by its config section (NAME), `SECTIONS` every
section a physics file owns with its keys (SCHEMA), cosmology's included; `galsph.run` reads
both, and the engine never imports these modules.  Energy changes enter the schemes as rates
over a step (psph.md §6.2).
"""
from __future__ import annotations

from . import cosmology
from .cooling import Cooling
from .potentials import ExternalPotential
from .star_formation import StarFormation
from .turbulence import Driving
from .winds import Winds

# in the order of their rates and events: star formation after cooling (its effective EOS
# replaces the cooling of multiphase gas; the Jeans floor lifts what cooling left), winds after
# star formation (launched from the gas it did not convert) and the potential (their sigma)
MODULES = {m.NAME: m for m in (Cooling, StarFormation, ExternalPotential, Winds, Driving)}
SECTIONS = {cosmology.NAME: cosmology.SCHEMA} | {m.NAME: m.SCHEMA for m in MODULES.values()}
