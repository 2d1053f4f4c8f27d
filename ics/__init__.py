"""Initial-condition generators: problem name -> (parameter schema, make function).

`make(params, ctx)` returns a Particles store with positions, velocities, masses, an initial
support-radius guess and either `extra["A"]` (the entropy, when the problem is defined by
pressures) or `extra["u"]` (the specific internal energy, when it is defined by energies; the
run converts u to A consistently with the chosen scheme, iterating for pressure-entropy).
"""
from . import clouds, cosmological, disks, file, flows, pancake, shocks, spheres

PROBLEMS = {
    "riemann": (shocks.RIEMANN_SCHEMA, shocks.make_riemann),
    "sedov": (shocks.SEDOV_SCHEMA, shocks.make_sedov),
    "noh": (shocks.NOH_SCHEMA, shocks.make_noh),
    "evrard": (spheres.EVRARD_SCHEMA, spheres.make_evrard),
    "plummer": (spheres.PLUMMER_SCHEMA, spheres.make_plummer),
    "square": (flows.SQUARE_SCHEMA, flows.make_square),
    "kelvin_helmholtz": (flows.KH_SCHEMA, flows.make_kelvin_helmholtz),
    "gresho": (flows.GRESHO_SCHEMA, flows.make_gresho),
    "keplerian": (disks.KEPLERIAN_SCHEMA, disks.make_keplerian),
    "disk": (disks.DISK_SCHEMA, disks.make_disk),
    "blob": (clouds.BLOB_SCHEMA, clouds.make_blob),
    "uniform": (flows.UNIFORM_SCHEMA, flows.make_uniform),
    "file": (file.FILE_SCHEMA, file.make_file),
    "zeldovich_pancake": (pancake.SCHEMA, pancake.make_zeldovich_pancake),
    "cosmic_mean": (pancake.MEAN_SCHEMA, pancake.make_cosmic_mean),
    "cosmological": (cosmological.SCHEMA, cosmological.make_cosmological),
}
