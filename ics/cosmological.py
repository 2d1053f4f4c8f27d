"""Cosmological initial conditions from a linear power spectrum (`[ics] problem =
"cosmological"`; galaxy_physics.md §C.1-C.4).

The linear density field of today, on the n^3 grid of the particles (box L, V = L^3),

    δ(x) = Σ_k δ_k e^{i k·x},   δ_k = w_k sqrt(P(k) / V),

with w_k complex Gaussian white noise (<|w_k|^2> = 1) that is a hash of (seed, the integer
wavevector): a mode has the same value at every resolution and thread count, so the same seed at
2n keeps the large-scale modes of n.  The k = 0 and Nyquist modes are zero.  `fixed_amplitude`
sets |w_k| = 1 and `invert_phases` w_k -> -w_k (Angulo & Pontzen 2016's "fixed" and "paired"
fields, monofonIC's DoFixing and DoInversion): the mean of a pair's spectra has no term odd in
δ1 (the δ1 δ2 cross term that a single box keeps), which leaves the growth of its largest
modes to linear theory.  Lagrangian
perturbation theory (Zel'dovich; Scoccimarro 1998, Crocce, Pueblas & Scoccimarro 2006) moves
each particle from its Lagrangian point q:

    x = q + D̃1 ψ1(q) + D̃2 ψ2(q),   v_pec = a H(a) (f1 D̃1 ψ1 + f2 D̃2 ψ2),
    ψ1_k = i k δ_k / k^2                      (∇·ψ1 = -δ),
    ψ2 = ∇φ2,  ∇²φ2 = Σ_{i<j} [φ1,ii φ1,jj - φ1,ij^2],  φ1,ij_k = k_i k_j δ_k / k^2,

with D̃1 = D1(a)/D1(1), D̃2 = D2(a)/D1(1)^2 (negative) and the exact growth rates f1, f2 of the
run's background (physics/linear.py); `lpt_order = 1` drops ψ2.  Dark matter sits on the grid
shifted by +½ (Ω_b/Ω_m) Δ on each axis and gas by -½ (Ω_c/Ω_m) Δ (MP-Gadget's offsets: the
centre of mass stays on the grid, the species a body-centred half cell apart), each with the
fields evaluated at its own q by a Fourier phase shift (exact); gas on a glass
(`lattice = "glass"`) takes them by CIC interpolation of the grid fields.  Masses
m = Ω_species ρ_crit V / n^3.  The gas has one temperature, T_initial, or, with T_initial = 0,
the CMB-coupled estimate T = T_CMB (1+z) above z_dec = 150 and T_CMB (1+z)^2 / (1+z_dec) below
(adiabatic after decoupling), u = k_B T / ((γ-1) μ m_H) with the neutral μ = 1.22.

Units: lengths kpc/h (the power spectrum is in Mpc/h), velocities peculiar km/s (the run
converts them; `galsph ics` writes GADGET's sqrt(a) dx/dt), masses 1e10 Msun/h.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from galsph.config import Key, toml_repr
from galsph.coupling import keyed_uniform
from galsph.particles import DM, Particles
from galsph.physics import linear
from galsph.pm import cic_interpolate
from galsph.units import G_CODE, u_from_temperature

from .lattice import check_count, support_radius
from .pancake import critical_density

Z_DEC = 150.0           # gas decouples from the CMB (Compton) below it
T_CMB = linear.T_CMB
POWER = ("eisenstein_hu", "colossus")

SCHEMA = {
    "problem": Key("str", "cosmological"),
    "resolution": Key("int", 32, min=4, max=1024,
                      help="particles per box side of each species (even)"),
    "seed": Key("int", 1, min=0, max=2 ** 62, help="seed of the white noise (per mode)"),
    "lpt_order": Key("int", 2, choices=(1, 2), help="1: Zel'dovich; 2: 2LPT"),
    "power_spectrum": Key("str", "eisenstein_hu",
                          help='"eisenstein_hu" (the no-wiggle fit), "colossus" (colossus\'s '
                               "Eisenstein & Hu with baryon wiggles), or a CAMB matterpower "
                               "file (k [h/Mpc], P [(Mpc/h)^3] at z = 0) relative to the run "
                               "directory"),
    "sigma_8": Key("float", 0.81, min=0.0, max=10.0,
                   help="sigma(8 Mpc/h) at z = 0 (0: a table's own amplitude)"),
    "n_s": Key("float", 0.965, min=0.0, max=3.0, help="primordial spectral index"),
    "gas": Key("bool", True, help="gas particles (Omega_b); false: dark matter only"),
    "dark_matter": Key("bool", True, help="dark-matter particles (Omega0 - Omega_b)"),
    "lattice": Key("str", "cubic", choices=("cubic", "glass"),
                   help="Lagrangian points of the gas: the offset grid or a glass"),
    "fixed_amplitude": Key("bool", False, help="|w_k| = 1: P(k) of every mode is the mean"),
    "invert_phases": Key("bool", False, help="w_k -> -w_k: the pair of the same seed"),
    "T_initial": Key("float", 0.0, min=0.0,
                     help="K, gas temperature at the start (0: the CMB-coupled estimate)"),
    "mean_molecular_weight": Key("float", 1.22, min=0.0, exclusive_min=True, max=100.0,
                                 help="mu of the initial u (1.22: neutral primordial)"),
}


def initial_temperature(z):
    """T_CMB (1+z) above Z_DEC, T_CMB (1+z)^2 / (1+Z_DEC) below (K)."""
    return T_CMB * (1.0 + z) * np.minimum(1.0, (1.0 + z) / (1.0 + Z_DEC))


def mode_noise(n, seed):
    """w_k on the rfftn grid [n, n, n//2+1]: complex normal (<|w|^2> = 1) keyed on the
    integer wavevector, Hermitian (the kz = 0 plane holds w(-k) = conj w(k)), zero at k = 0 and
    wherever a component is the Nyquist -n/2."""
    m = np.fft.fftfreq(n, 1.0 / n).astype(np.int64)
    mz = np.arange(n // 2 + 1, dtype=np.int64)
    kx, ky, kz = np.meshgrid(m, m, mz, indexing="ij")
    canonical = (kz > 0) | (kx > 0) | ((kx == 0) & (ky > 0))
    sgn = np.where(canonical, 1, -1)
    off = np.int64(1 << 20)
    key = ((((sgn * kx + off) << 42) | ((sgn * ky + off) << 21) | (sgn * kz + off))
           .astype(np.uint64).ravel())
    u1 = keyed_uniform(seed, 0, 0, key)
    u2 = keyed_uniform(seed, 0, 1, key)
    w = (np.sqrt(-np.log1p(-u1)) * np.exp(2j * np.pi * u2)).reshape(kx.shape)
    w = np.where(canonical, w, np.conj(w))
    nyq = -(n // 2)
    w[(kx == nyq) | (ky == nyq) | (kz == n // 2) | ((kx == 0) & (ky == 0) & (kz == 0))] = 0.0
    return w


def _k(n, L):
    k = 2.0 * np.pi * np.fft.fftfreq(n, d=L / n)
    kz = 2.0 * np.pi * np.fft.rfftfreq(n, d=L / n)
    return np.meshgrid(k, k, kz, indexing="ij", sparse=True)


def linear_field(n, L, power, seed, fixed=False, inverted=False):
    """δ_k (rfftn grid, the convention δ(x) = Σ δ_k e^{ikx}) of today's linear field; L in
    kpc/h, power(k [h/Mpc]) in (Mpc/h)^3; fixed: |w_k| = 1, inverted: -w_k."""
    kx, ky, kz = _k(n, L)
    kmag = np.sqrt(kx * kx + ky * ky + kz * kz)
    P = power(kmag * 1e3) * 1e9                          # (kpc/h)^3
    w = mode_noise(n, seed)
    if fixed:
        w = np.divide(w, np.abs(w), out=np.zeros_like(w), where=w != 0)
    return (-w if inverted else w) * np.sqrt(P / L ** 3)


def _real(field_k, n):
    """Σ_k F_k e^{ikx} on the grid (numpy's irfftn divides by n^3)."""
    return np.fft.irfftn(field_k, s=(n, n, n), axes=(0, 1, 2)) * float(n) ** 3


def displacement_fields(delta_k, n, L, order):
    """[ψ1_k, ψ2_k]: the 3-vectors of Fourier components of the unit-growth displacements
    (ψ2 None at first order)."""
    kx, ky, kz = _k(n, L)
    ks = (kx, ky, kz)
    k2 = kx * kx + ky * ky + kz * kz
    k2[0, 0, 0] = 1.0
    psi1 = [1j * k * delta_k / k2 for k in ks]
    if order == 1:
        return psi1, None
    phi = {(i, j): _real(ks[i] * ks[j] * delta_k / k2, n) for i in range(3) for j in range(i, 3)}
    S = (phi[0, 0] * phi[1, 1] + phi[0, 0] * phi[2, 2] + phi[1, 1] * phi[2, 2]
         - phi[0, 1] ** 2 - phi[0, 2] ** 2 - phi[1, 2] ** 2)
    S_k = np.fft.rfftn(S) / float(n) ** 3
    S_k[0, 0, 0] = 0.0
    psi2 = [-1j * k * S_k / k2 for k in ks]
    return psi1, psi2


def _on_grid(fields_k, n, L, shift):
    """[3, n, n, n]: the fields at the grid points shifted by `shift` (kpc/h, all axes)."""
    kx, ky, kz = _k(n, L)
    phase = np.exp(1j * (kx + ky + kz) * shift)
    return np.stack([_real(f * phase, n) for f in fields_k])


def _check(params, ctx):
    if ctx["dim"] != 3:
        raise ValueError('problem = "cosmological" is three-dimensional: set [simulation] '
                         "dimensions = 3")
    if ctx.get("cosmology") is None:
        raise ValueError('problem = "cosmological" needs comoving integration: set '
                         "[cosmology] on = true")
    box = np.asarray(ctx["box"], dtype=np.float64)
    if not (ctx.get("periodic", True) and np.all(box == box[0]) and box[0] > 0):
        raise ValueError(f'problem = "cosmological" needs a periodic cubic box, not '
                         f"[simulation] box_size = {box.tolist()}")
    if params["resolution"] % 2:
        raise ValueError(f"resolution = {params['resolution']}: must be even (the grid's "
                         "Nyquist mode)")
    if params["lattice"] == "glass" and params["gas"] and params["resolution"] % 16:
        raise ValueError(f"resolution = {params['resolution']}: must be a multiple of 16 with "
                         'lattice = "glass" (the periodic glass tile has 16^3 particles)')
    if not (params["gas"] or params["dark_matter"]):
        raise ValueError("gas = false, dark_matter = false: at least one species")
    om, ob = float(ctx["Omega0"]), float(ctx["OmegaBaryon"])
    if params["gas"] and not ob > 0:
        raise ValueError(f"OmegaBaryon = {ob:g}: must be > 0 with [ics] gas = true")
    if params["gas"] and params["dark_matter"] and not om > ob:
        raise ValueError(f"OmegaBaryon = {ob:g}: must be < Omega0 = {om:g} with gas and dark "
                         "matter")
    ps = params["power_spectrum"]
    if ps == "colossus" and abs(float(ctx["Omega0"]) + float(ctx["OmegaLambda"]) - 1) > 1e-9:
        raise ValueError('power_spectrum = "colossus": set up here for flat models only '
                         f"(Omega0 + OmegaLambda = {om + float(ctx['OmegaLambda']):g})")
    if params["sigma_8"] == 0 and ps in POWER:
        raise ValueError(f'sigma_8 = 0 keeps a table\'s amplitude: power_spectrum = "{ps}" '
                         "needs sigma_8 > 0")
    return float(box[0]), om, ob


def power_spectrum(params, ctx):
    """The linear P(k, a = 1) of the [ics] keys (physics/linear.py)."""
    om, ob, h = (float(ctx[k]) for k in ("Omega0", "OmegaBaryon", "HubbleParam"))
    ps, s8, ns = params["power_spectrum"], params["sigma_8"], params["n_s"]
    if ps == "eisenstein_hu":
        return linear.LinearPower("eisenstein_hu", om, ob, h, ns, s8)
    if ps == "colossus":
        return linear.LinearPower("colossus:eisenstein98", om, ob, h, ns, s8, colossus_params={
            "flat": True, "H0": 100.0 * h, "Om0": om, "Ob0": ob, "sigma8": s8, "ns": ns,
            "relspecies": False})
    path = ctx["rundir"] / ps if ctx.get("rundir") is not None else ps
    if not Path(path).is_file():
        raise ValueError(f"power_spectrum = {toml_repr(ps)}: no such file ({path}); must be "
                         f"{' or '.join(POWER)} or a CAMB matterpower file")
    try:
        k, P = linear.read_camb(path)
    except (OSError, ValueError) as e:
        raise ValueError(f"power_spectrum = {toml_repr(ps)}: {e}") from None
    L, n = float(np.asarray(ctx["box"])[0]), params["resolution"]
    need = (2e3 * np.pi / L, 1e3 * np.sqrt(3.0) * np.pi * n / L)       # h/Mpc
    if k[0] > need[0] or k[-1] < need[1]:
        raise ValueError(f"power_spectrum = {toml_repr(ps)}: the table covers k = {k[0]:.3g}-"
                         f"{k[-1]:.3g} h/Mpc; the box's modes need {need[0]:.3g}-{need[1]:.3g}")
    return linear.LinearPower("camb", om, ob, h, ns, s8, table=(k, P))


def make_cosmological(params, ctx) -> Particles:
    """Gas (ptype 0, ids 1..n^3) and dark matter (ptype 1, after them) at a_begin: comoving
    positions in [0, L), peculiar velocities (km/s), masses, the gas's support-radius guess and
    extra["u"]."""
    L, om, ob = _check(params, ctx)
    n = params["resolution"]
    species = [s for s in ("gas", "dark_matter") if params[s]]
    check_count(float(n) ** 3 * len(species))
    cosmo = ctx["cosmology"]
    a = float(cosmo.a_begin)
    growth = linear.Growth(cosmo.model, a_max=max(1.0, a))
    D0 = float(growth.D1(1.0))
    D1, D2 = float(growth.D1(a)) / D0, float(growth.D2(a)) / D0 ** 2
    f1, f2 = float(growth.f1(a)), float(growth.f2(a))
    aH = a * float(cosmo.H(np.log(a)))
    order = params["lpt_order"]
    delta = linear_field(n, L, power_spectrum(params, ctx), params["seed"],
                         params["fixed_amplitude"], params["invert_phases"])
    psi1, psi2 = displacement_fields(delta, n, L, order)
    rho_crit = critical_density(float(ctx["H0"]), float(ctx["G"]) or G_CODE)
    spacing = L / n
    i = np.arange(n) * spacing                 # the FFT grid's nodes, in its (C) order
    grid = np.stack(np.meshgrid(i, i, i, indexing="ij"), axis=-1).reshape(-1, 3)
    out = []
    for s in species:
        if len(species) == 1:
            shift, omega = 0.0, (ob if s == "gas" else om)
        elif s == "gas":
            shift, omega = -0.5 * (om - ob) / om * spacing, ob
        else:
            shift, omega = 0.5 * ob / om * spacing, om - ob
        if s == "gas" and params["lattice"] == "glass":
            from .glass import tiled
            q = tiled(np.zeros(3), np.full(3, L), spacing, 3)[0]
            f1g = cic_interpolate(_on_grid(psi1, n, L, 0.0), q, L)
            f2g = None if psi2 is None else cic_interpolate(_on_grid(psi2, n, L, 0.0), q, L)
        else:
            q = grid + shift
            f1g = _on_grid(psi1, n, L, shift).reshape(3, -1).T
            f2g = None if psi2 is None else _on_grid(psi2, n, L, shift).reshape(3, -1).T
        pos = q + D1 * f1g
        vel = aH * f1 * D1 * f1g
        if f2g is not None:
            pos += D2 * f2g
            vel += aH * f2 * D2 * f2g
        pos = np.mod(pos, L)
        pos[pos >= L] = 0.0
        out.append((s, pos, vel, omega * rho_crit * L ** 3 / len(q)))
    first = 1
    stores = []
    for s, pos, vel, m in out:
        N = len(pos)
        ids = np.arange(first, first + N)
        first += N
        if s == "gas":
            h = np.full(N, support_radius(N / L ** 3, ctx["n_ngb"], 3))
            p = Particles.gas(pos, vel, np.full(N, m), h=h, ids=ids)
            T = params["T_initial"] or float(initial_temperature(1.0 / a - 1.0))
            p.extra["u"] = np.full(N, u_from_temperature(T, params["mean_molecular_weight"],
                                                         ctx["gamma"]))
        else:
            p = Particles.gas(pos, vel, np.full(N, m), ids=ids)
            p.ptype[:] = DM
            p.extra["u"] = np.zeros(N)
        stores.append(p)
    if len(stores) == 1:
        return stores[0]
    u = np.concatenate([p.extra.pop("u") for p in stores])
    parts = Particles.concatenate(stores)
    parts.extra["u"] = u
    return parts
