"""Exact reference solutions for test problems: Riemann shock tubes, Sedov-Taylor blast waves and
the Noh implosion."""

from .noh import noh_density, noh_shock_radius
from .riemann import RiemannState, riemann_solution, star_state
from .sedov import sedov_profile, sedov_xi0, shock_radius

__all__ = ["RiemannState", "riemann_solution", "star_state", "sedov_profile", "sedov_xi0",
           "shock_radius", "noh_density", "noh_shock_radius"]
