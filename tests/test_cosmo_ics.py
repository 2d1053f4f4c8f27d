"""Cosmological initial conditions from a power spectrum (galsph/ics/cosmological.py;
galaxy_physics.md §C.3-C.4): the white noise, the LPT fields, the particles against the input
field and spectrum, the species, the file written by `galsph ics` and the config errors."""
import subprocess
import sys

import h5py
import numpy as np
import pytest

from galsph.analysis import density_modes, power_spectrum
from galsph.config import parse_section
from galsph.ics import PROBLEMS
from galsph.ics import cosmological as cic
from galsph.particles import DM
from galsph.physics import linear
from galsph.physics.cosmology import Comoving
from galsph.units import G_CODE, u_from_temperature

L = 25000.0                     # kpc/h
H0 = 0.1
OM, OB, OL, HP = 0.3, 0.048, 0.7, 0.68


def _ctx(z=49.0, **kw):
    cosmo = Comoving.from_parameters(OM, OL, OB, HP, H0, 1 / (1 + z), 1.0)
    ctx = dict(dim=3, box=np.full(3, L), periodic=True, gamma=5 / 3, n_ngb=48.0, seed=1,
               a_begin=cosmo.a_begin, Omega0=OM, OmegaLambda=OL, OmegaBaryon=OB,
               HubbleParam=HP, H0=H0, G=G_CODE, cosmology=cosmo, rundir=None)
    return ctx | kw


def _params(**kw):
    return parse_section(kw, cic.SCHEMA, "config.toml", "ics")


def _growth(z):
    cosmo = Comoving.from_parameters(OM, OL, OB, HP, H0, 1 / (1 + z), 1.0)
    g = linear.Growth(cosmo.model)
    a = 1 / (1 + z)
    return g, float(g.D1(a) / g.D1(1.0)), a * float(cosmo.H(np.log(a)))


def test_registered():
    schema, make = PROBLEMS["cosmological"]
    assert make is cic.make_cosmological and schema["lpt_order"].default == 2


# -------------------------------------------------------------------------------- white noise

def test_noise_is_hermitian_gaussian_and_the_same_at_every_resolution():
    """w_k: rfftn(irfftn(w)) = w (a real field: the k_z = 0 plane is Hermitian), zero at k = 0
    and the Nyquist planes, <|w|^2> = 1 with Gaussian real and imaginary parts of variance 1/2,
    and the modes of the 16^3 grid equal those of the 32^3 grid (same seed); another seed
    gives other numbers."""
    w16, w32 = cic.mode_noise(16, 7), cic.mode_noise(32, 7)
    back = np.fft.rfftn(np.fft.irfftn(w32, s=(32, 32, 32), axes=(0, 1, 2)))
    np.testing.assert_allclose(back, w32, atol=1e-12)
    assert w32[0, 0, 0] == 0 and np.all(w32[16] == 0) and np.all(w32[:, 16] == 0)
    assert np.all(w32[..., 16] == 0)
    m = np.fft.fftfreq(16, 1 / 16).astype(int)
    for i in (1, 2, 5, -3, -7):
        for j in (0, 3, -6):
            for k in (0, 1, 7):
                if (i, j, k) != (0, 0, 0):
                    assert w16[i % 16, j % 16, k] == w32[i % 32, j % 32, k]
    inner = cic.mode_noise(64, 7)[:32, :32, 1:32]      # 31,744 modes, no Nyquist rows
    assert np.mean(np.abs(inner) ** 2) == pytest.approx(1.0, abs=4 / np.sqrt(inner.size))
    re = np.concatenate([inner.real.ravel(), inner.imag.ravel()]) * np.sqrt(2)
    assert np.std(re) == pytest.approx(1.0, abs=4 / np.sqrt(2 * re.size))
    assert np.mean(re ** 4) == pytest.approx(3.0, abs=4 * np.sqrt(96 / re.size))   # Gaussian
    assert abs(np.corrcoef(inner.real.ravel(), inner.imag.ravel())[0, 1]) < 4 / np.sqrt(inner.size)
    assert not np.allclose(cic.mode_noise(16, 8)[1:4, 1:4, 1:4], w16[1:4, 1:4, 1:4])
    assert m[1] == 1


# ------------------------------------------------------------------------------- LPT fields

def _plane_waves(n, A, B, kx=2, ky=3):
    """δ = A cos(k_a x) + B cos(k_b y) on the grid, as rfftn modes."""
    x = np.arange(n) * L / n
    X, Y, _ = np.meshgrid(x, x, x, indexing="ij")
    ka, kb = 2 * np.pi * kx / L, 2 * np.pi * ky / L
    delta = A * np.cos(ka * X) + B * np.cos(kb * Y)
    return np.fft.rfftn(delta) / n ** 3, X, Y, ka, kb


def test_lpt_fields_of_two_crossed_plane_waves():
    """δ = A cos(k_a x) + B cos(k_b y): ψ1 = (-A sin(k_a x)/k_a, -B sin(k_b y)/k_b, 0)
    (∇·ψ1 = -δ, infall onto the crests); ∇²φ2 = φ1,xx φ1,yy = A B cos(k_a x) cos(k_b y), so
    ψ2 = ∇φ2 = A B (k_a sin(k_a x) cos(k_b y), k_b cos(k_a x) sin(k_b y), 0) / (k_a^2 + k_b^2);
    one plane wave alone has ψ2 = 0 (Zel'dovich is exact in 1D)."""
    n, A, B = 16, 0.3, 0.2
    dk, X, Y, ka, kb = _plane_waves(n, A, B)
    psi1, psi2 = cic.displacement_fields(dk, n, L, 2)
    p1 = np.stack([cic._real(f, n) for f in psi1])
    p2 = np.stack([cic._real(f, n) for f in psi2])
    s = 1e-12 * L
    np.testing.assert_allclose(p1[0], -A * np.sin(ka * X) / ka, atol=s)
    np.testing.assert_allclose(p1[1], -B * np.sin(kb * Y) / kb, atol=s)
    np.testing.assert_allclose(p1[2], 0, atol=s)
    c = A * B / (ka ** 2 + kb ** 2)
    np.testing.assert_allclose(p2[0], c * ka * np.sin(ka * X) * np.cos(kb * Y), atol=s)
    np.testing.assert_allclose(p2[1], c * kb * np.cos(ka * X) * np.sin(kb * Y), atol=s)
    np.testing.assert_allclose(p2[2], 0, atol=s)
    one, *_ = _plane_waves(n, A, 0.0)
    _, psi2 = cic.displacement_fields(one, n, L, 2)
    assert max(np.max(np.abs(cic._real(f, n))) for f in psi2) < 1e-12 * L
    # the phase shift evaluates a field half a cell along all axes
    shifted = cic._on_grid(psi1, n, L, 0.5 * L / n)
    np.testing.assert_allclose(shifted[0], -A * np.sin(ka * (X + 0.5 * L / n)) / ka, atol=s)


# ---------------------------------------------------------------------------------- particles

def _make(**kw):
    ctx = kw.pop("ctx", None) or _ctx()
    return cic.make_cosmological(_params(**kw), ctx)


def _lagrangian(n, shift):
    i = np.arange(n) * L / n
    return np.stack(np.meshgrid(i, i, i, indexing="ij"), axis=-1).reshape(-1, 3) + shift


def _wrap(d):
    return d - L * np.round(d / L)


def test_species_masses_offsets_and_temperature():
    """m = Omega rho_crit V / n^3 per species (gas Omega_b, dark matter Omega0 - Omega_b);
    with no power the particles sit on the grid shifted by -½ (Omega_c/Omega0) Δ (gas) and
    +½ (Omega_b/Omega0) Δ (dark matter) at rest; T = T_CMB (1+z)^2/151 = 45 K at z = 49;
    ids 1..2n^3, gas first."""
    n = 8
    p = _make(resolution=n, sigma_8=1e-12)
    rho_crit = 3 * H0 ** 2 / (8 * np.pi * G_CODE)
    gas, dm = p.ptype == 0, p.ptype == DM
    assert gas.sum() == dm.sum() == n ** 3
    assert p.mass[gas].sum() == pytest.approx(OB * rho_crit * L ** 3, rel=1e-12)
    assert p.mass[dm].sum() == pytest.approx((OM - OB) * rho_crit * L ** 3, rel=1e-12)
    D = L / n
    np.testing.assert_allclose(_wrap(p.pos[gas] - _lagrangian(n, -0.5 * (OM - OB) / OM * D)),
                               0, atol=1e-6)
    np.testing.assert_allclose(_wrap(p.pos[dm] - _lagrangian(n, 0.5 * OB / OM * D)), 0,
                               atol=1e-6)
    assert np.abs(p.vel).max() < 1e-6
    T = 2.7255 * 50 ** 2 / 151
    assert T == pytest.approx(45.1, abs=0.1)
    np.testing.assert_allclose(p.extra["u"][gas], u_from_temperature(T, 1.22, 5 / 3), rtol=1e-12)
    assert np.all(p.extra["u"][dm] == 0)
    np.testing.assert_array_equal(np.sort(p.ids), np.arange(1, 2 * n ** 3 + 1))
    assert cic.initial_temperature(200.0) == pytest.approx(2.7255 * 201)
    only = _make(resolution=n, sigma_8=1e-12, gas=False)
    assert np.all(only.ptype == DM)
    assert only.mass.sum() == pytest.approx(OM * rho_crit * L ** 3, rel=1e-12)
    np.testing.assert_allclose(_wrap(only.pos - _lagrangian(n, 0.0)), 0, atol=1e-6)


@pytest.mark.parametrize("order", [1, 2])
def test_displacements_and_velocities_follow_the_growing_mode(order):
    """v_pec = a H f1 D1 ψ1 (+ a H f2 D2 ψ2): first order, v = a H f1 (x - q) particle by
    particle; second order, the parts recombine with f2 of the growth solution, and are
    D1(a)/D1(1) ψ1 and D2(a)/D1(1)^2 ψ2 of the unit-growth fields."""
    n, z = 16, 49.0
    p = _make(resolution=n, lpt_order=order, gas=False, ctx=_ctx(z))
    g, D1, aH = _growth(z)
    a = 1 / (1 + z)
    d = _wrap(p.pos - _lagrangian(n, 0.0))
    if order == 1:
        np.testing.assert_allclose(p.vel, aH * float(g.f1(a)) * d, rtol=1e-9, atol=1e-9)
        return
    first = _make(resolution=n, lpt_order=1, gas=False, ctx=_ctx(z))
    d1 = _wrap(first.pos - _lagrangian(n, 0.0))
    d2 = d - d1                                    # the second-order displacement D2 ψ2
    D2 = float(g.D2(a)) / float(g.D1(1.0)) ** 2
    assert D2 < 0
    f1, f2 = float(g.f1(a)), float(g.f2(a))
    np.testing.assert_allclose(p.vel, aH * (f1 * d1 + f2 * d2), rtol=1e-7, atol=1e-7)
    params = _params(resolution=n, lpt_order=2, gas=False)
    delta = cic.linear_field(n, L, cic.power_spectrum(params, _ctx(z)), params["seed"])
    psi1, psi2 = cic.displacement_fields(delta, n, L, 2)   # unit growth, a = 1 normalisation
    D1 = float(g.D1(a)) / float(g.D1(1.0))
    for want, (Dk, psi) in ((d1, (D1, psi1)), (d2, (D2, psi2))):
        np.testing.assert_allclose(want, Dk * cic._on_grid(psi, n, L, 0.0).reshape(3, -1).T,
                                   rtol=1e-6, atol=1e-6 * np.abs(want).max())
    rms1, rms2 = np.sqrt(np.mean(d1 ** 2)), np.sqrt(np.mean(d2 ** 2))
    assert 1e-4 < rms2 / rms1 < 0.05          # second order: ~ D1 σ_δ smaller at z = 49


def test_fixed_and_paired_fields():
    """fixed_amplitude: |δ_k|^2 = P(k)/V for every mode (phases kept); invert_phases: the pair
    of the same seed, ψ1 -> -ψ1 and ψ2 (even in δ) unchanged, so the pair's mean position is
    q + D2 ψ2 and its mean velocity a H f2 D2 ψ2, particle by particle."""
    n = 16
    params = _params(resolution=n, fixed_amplitude=True)
    P = cic.power_spectrum(params, _ctx())
    kx, ky, kz = cic._k(n, L)
    want = P(np.sqrt(kx * kx + ky * ky + kz * kz) * 1e3) * 1e9 / L ** 3
    fixed = cic.linear_field(n, L, P, 1, fixed=True)
    free = cic.linear_field(n, L, P, 1)
    live = free != 0
    np.testing.assert_allclose(np.abs(fixed[live]) ** 2, want[live], rtol=1e-12)
    np.testing.assert_allclose(np.angle(fixed[live]), np.angle(free[live]), atol=1e-12)
    a = _make(resolution=n, gas=False)
    b = _make(resolution=n, gas=False, invert_phases=True)
    g, D1, aH = _growth(49.0)
    da, db = _wrap(a.pos - _lagrangian(n, 0.0)), _wrap(b.pos - _lagrangian(n, 0.0))
    psi = cic.displacement_fields(free, n, L, 2)[1]
    D2 = float(g.D2(0.02)) / float(g.D1(1.0)) ** 2
    d2 = D2 * cic._on_grid(psi, n, L, 0.0).reshape(3, -1).T
    scale = np.abs(da).max()
    np.testing.assert_allclose(0.5 * (da + db), d2, atol=1e-9 * scale)
    np.testing.assert_allclose(0.5 * (a.vel + b.vel), aH * float(g.f2(0.02)) * d2,
                               atol=1e-9 * np.abs(a.vel).max())
    assert np.abs(d2).max() > 1e-4 * scale


def test_cic_modes_divide_out_the_window():
    """200,000 particles drawn from ρ ∝ 1 + ε cos(k x), k = 8 k_f, on a 32^3 mesh (the mesh's
    Nyquist/2, where the CIC window is sinc^2(π/4) = 0.81): δ_k = ε/2 at (±8, 0, 0) to the
    Poisson noise (1/√N), the other modes noise; and power_spectrum's shell 8 holds those two
    modes' power V ε^2/4 over its modes, the shot noise V/N removed."""
    rng = np.random.default_rng(5)
    eps, m, N = 0.5, 8, 200_000
    x = rng.uniform(0, L, 4 * N)
    keep = rng.uniform(0, 1 + eps, x.size) < 1 + eps * np.cos(2 * np.pi * m * x / L)
    x = x[keep][:N]
    pos = np.column_stack([x, rng.uniform(0, L, (N, 2))])
    d = density_modes(pos, np.ones(N), L, 32)
    noise = 4 / np.sqrt(N)
    assert abs(d[m, 0, 0] - eps / 2) < noise and abs(d[-m, 0, 0] - eps / 2) < noise
    assert abs(d[0, m, 0]) < noise and abs(d[m, m, 0]) < noise
    k, P, modes = power_spectrum(pos, np.ones(N), L, 32)
    i = np.argmin(np.abs(k * L / (2 * np.pi) - m))
    assert P[i] * modes[i] == pytest.approx(L ** 3 * eps ** 2 / 4 * 2, rel=0.05)


def test_particle_density_is_the_linear_field_and_spectrum():
    """The CIC density of the dark matter at z = 49 (on a mesh of 4 n: a mesh of the lattice's
    own spacing aliases it, r = 0.95) is D1 times the input field, mode by mode: over
    k < k_Ny/4 the cross-correlation with the realisation is > 0.995 and the power ratio
    within 2 % (a sign error of ψ gives r = -1, a missing D1 a factor 1e-3); the shell powers
    scatter about the input P(k) D1^2 as cosmic variance allows (chi^2 per shell < 2); the
    grid fields have ∇·ψ1 = -δ."""
    n, z, mesh = 32, 49.0, 128
    p = _make(resolution=n, gas=False, lpt_order=1, ctx=_ctx(z))
    _, D1, _ = _growth(z)
    power = cic.power_spectrum(_params(), _ctx())
    want = cic.linear_field(mesh, L, power, 1) * D1
    got = density_modes(p.pos, p.mass, L, mesh)
    kx, ky, kz = cic._k(mesh, L)
    kk = np.sqrt(kx ** 2 + ky ** 2 + kz ** 2)
    low = (kk > 0) & (kk < 0.25 * np.pi * n / L)
    r = np.sum((got * np.conj(want)).real[low]) / np.sqrt(np.sum(np.abs(got[low]) ** 2)
                                                          * np.sum(np.abs(want[low]) ** 2))
    assert r > 0.995
    ratio = np.sum(np.abs(got[low]) ** 2) / np.sum(np.abs(want[low]) ** 2)
    assert ratio == pytest.approx(1.0, abs=0.02)
    k, P, modes = power_spectrum(p.pos, p.mass, L, mesh, shot_noise=False)
    Pl = power(k * 1e3) * 1e9 * D1 ** 2
    sel = k < 0.5 * np.pi * n / L
    chi2 = np.sum((P[sel] / Pl[sel] - 1) ** 2 * modes[sel] / 2) / sel.sum()
    assert chi2 < 2.0
    # the grid fields (real space, as the particles take them): ∇·ψ1 = -δ, spectrally
    field = cic.linear_field(n, L, power, 1)
    psi1, _ = cic.displacement_fields(field, n, L, 1)
    grid = cic._on_grid(psi1, n, L, 0.0)
    kx, ky, kz = cic._k(n, L)
    div = sum(1j * c * np.fft.rfftn(grid[d]) / n ** 3 for d, c in enumerate((kx, ky, kz)))
    np.testing.assert_allclose(div, -field, rtol=0, atol=1e-10 * np.abs(field).max())


def test_the_same_seed_at_twice_the_resolution_keeps_the_large_scales():
    """16^3 and 32^3 from one seed: the density modes of k <= 3 k_f (on a 64^3 mesh) agree to
    1 % (the noise is the same mode by mode; the finer grid adds only small scales); another
    seed does not."""
    a = _make(resolution=16, gas=False, lpt_order=1)
    b = _make(resolution=32, gas=False, lpt_order=1)
    c = _make(resolution=16, gas=False, lpt_order=1, seed=2)
    da, db, dc = (density_modes(p.pos, p.mass, L, 64) for p in (a, b, c))
    kx, ky, kz = cic._k(64, L)
    kk = np.sqrt(kx ** 2 + ky ** 2 + kz ** 2) * L / (2 * np.pi)
    low = (kk > 0) & (kk <= 3)
    err = np.sqrt(np.sum(np.abs(da[low] - db[low]) ** 2) / np.sum(np.abs(db[low]) ** 2))
    other = np.sqrt(np.sum(np.abs(dc[low] - db[low]) ** 2) / np.sum(np.abs(db[low]) ** 2))
    assert err < 0.01 and other > 1.0


def test_glass_gas_samples_the_same_field(monkeypatch):
    """Gas on irregular Lagrangian points (CIC-interpolated fields; here a jittered lattice
    stands in for the glass) moves with the dark matter: at z = 9 the two species' density
    modes at k < k_Ny/4 correlate to > 0.98, and the gas's CIC-smoothed power is within 15 %
    of the dark matter's there."""
    from galsph.ics import glass
    rng = np.random.default_rng(3)
    n = 16

    def jittered(lo, hi, spacing, dim):
        return np.mod(_lagrangian(n, 0.5 * spacing) + rng.uniform(-0.3, 0.3, (n ** 3, 3))
                      * spacing, L), None

    monkeypatch.setattr(glass, "tiled", jittered)
    p = _make(resolution=n, lattice="glass", lpt_order=1, ctx=_ctx(9.0))
    gas, dm = p.ptype == 0, p.ptype == DM
    dg = density_modes(p.pos[gas], p.mass[gas], L, n)
    dd = density_modes(p.pos[dm], p.mass[dm], L, n)
    kx, ky, kz = cic._k(n, L)
    kk = np.sqrt(kx ** 2 + ky ** 2 + kz ** 2) * L / (2 * np.pi)
    low = (kk > 0) & (kk < n / 8)
    r = np.sum((dg * np.conj(dd)).real[low]) / np.sqrt(np.sum(np.abs(dg[low]) ** 2)
                                                       * np.sum(np.abs(dd[low]) ** 2))
    assert r > 0.98
    assert np.sum(np.abs(dg[low]) ** 2) / np.sum(np.abs(dd[low]) ** 2) == pytest.approx(1, abs=0.15)


# ------------------------------------------------------------------- files and the command line

RUN = """[simulation]
dimensions = 3
box_size = [25000.0, 25000.0, 25000.0]
periodic = true
[cosmology]
on = true
Omega0 = 0.3
OmegaLambda = 0.7
OmegaBaryon = 0.048
HubbleParam = 0.68
z_begin = 49.0
z_end = 45.0
[ics]
problem = "cosmological"
resolution = 8
[gravity]
on = true
softening = { gas = 250.0, dm = 250.0, stars = 250.0 }
[output]
progress = false
"""


def _rundir(tmp_path, text=RUN, name="run"):
    d = tmp_path / name
    d.mkdir()
    (d / "config.toml").write_text(text)
    return d


def test_ics_file_is_gadget_and_runs_again(tmp_path):
    """`galsph ics` writes the generator's particles with GADGET's conventions (comoving
    positions, sqrt(a) dx/dt = v_pec / sqrt(a), Time = a, Redshift, MassTable-free Masses);
    a run from that file (problem = "file") starts from the same state as the generator's."""
    from galsph import cli
    from galsph.io.snapshot import read_snapshot
    run = _rundir(tmp_path)
    assert cli.main(["ics", str(run)]) == 0
    path = run / "output" / "ics.hdf5"
    with h5py.File(path) as f:
        hdr = dict(f["Header"].attrs)
        assert hdr["Time"] == pytest.approx(0.02) and hdr["Redshift"] == pytest.approx(49.0)
        assert int(hdr["ComovingIntegrationOn"]) == 1
        assert list(hdr["NumPart_ThisFile"][:2]) == [512, 512]
    p, _ = read_snapshot(path)
    want = _make(resolution=8)
    order = np.argsort(p.ids)
    np.testing.assert_allclose(p.pos[order], want.pos, atol=1e-9 * L)
    np.testing.assert_allclose(p.vel[order] * np.sqrt(0.02), want.vel, rtol=1e-12, atol=1e-12)
    again = _rundir(tmp_path, RUN.replace('problem = "cosmological"\nresolution = 8',
                                          f'problem = "file"\npath = "{path}"'), "again")
    assert cli.main(["ics", str(again)]) == 0
    q, _ = read_snapshot(again / "output" / "ics.hdf5")
    o2 = np.argsort(q.ids)
    np.testing.assert_allclose(q.pos[o2], p.pos[order], atol=1e-9 * L)
    np.testing.assert_allclose(q.vel[o2], p.vel[order], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(q.rho[o2][:512], p.rho[order][:512], rtol=1e-6)


def test_yt_reads_a_cosmological_snapshot(tmp_path):
    """yt.load(snapshot) with no arguments: a cosmological data set with the run's z and
    cosmology, lengths in comoving kpc/h (the box 25 Mpc/h), the gas's mean density
    Omega_b rho_crit (1+z)^3 physical.  galsph.analysis.load adds the run's mean molecular
    weight: ("gas", "temperature") is then the ICs' CMB-coupled 45.1 K at z = 49 when [hydro]
    mean_molecular_weight is the ICs' 1.22, and scales as mu at another."""
    yt = pytest.importorskip("yt")
    from galsph import analysis, cli
    from galsph.run import Run
    T0 = 2.7255 * 50 ** 2 / 151
    for mu in (1.22, 0.59):
        run = _rundir(tmp_path, RUN + f"[hydro]\nmean_molecular_weight = {mu}\n", f"mu{mu}")
        Run(run, cli._overrides(["output.progress=false", "output.redshifts=[]"])).execute()
        first = sorted((run / "output").glob("snapshot_*.hdf5"))[0]
        ds = yt.load(str(first))
        assert ds.cosmological_simulation and ds.current_redshift == pytest.approx(49.0)
        assert (ds.hubble_constant, ds.omega_matter, ds.omega_lambda) == pytest.approx(
            (HP, OM, OL))
        assert float(ds.domain_width[0].to("Mpccm/h")) == pytest.approx(25.0, rel=1e-12)
        assert float(ds.domain_width[0].to("Mpc")) == pytest.approx(25.0 / HP / 50, rel=1e-12)
        ad = ds.all_data()
        rho_crit = 3 * (100 * HP * 1e5 / 3.0856775814913673e24) ** 2 / (8 * np.pi * 6.6743e-8)
        mean = ad["gas", "mass"].sum().to("g") / ds.domain_width.prod().to("cm**3")
        assert float(mean) == pytest.approx(OB * rho_crit * 50 ** 3, rel=1e-3)
        T = analysis.load(first).all_data()["gas", "temperature"].to("K").d
        np.testing.assert_allclose(T, T0 * mu / 1.22, rtol=2e-3)     # yt's m_p, galsph's m_H
    xe, ye, H, (x, y, m) = analysis.phase_diagram(first)             # (mu = 0.59 here)
    assert H.sum() == pytest.approx(1.0) and np.all(np.abs(x) < 0.2)   # δ of a few % at z = 49
    np.testing.assert_allclose(10 ** y, T0 * 0.59 / 1.22, rtol=2e-3)
    plots = analysis.projection(first, tmp_path / "proj")
    assert set(plots) == {("gas", "density"), ("gas", "temperature")}
    assert len(list(tmp_path.glob("proj*.png"))) == 2


def _split_file(src, dst_stem, n_files):
    """Write the particles of galsph snapshot src as a GADGET IC in n_files pieces."""
    with h5py.File(src) as f:
        hdr = dict(f["Header"].attrs)
        data = {g: {k: f[g][k][...] for k in ("Coordinates", "Velocities", "ParticleIDs",
                                             "Masses")} for g in ("PartType1",)}
    n = len(data["PartType1"]["ParticleIDs"])
    cuts = np.linspace(0, n, n_files + 1).astype(int)
    for i in range(n_files):
        with h5py.File(f"{dst_stem}.{i}.hdf5", "w") as g:
            h = g.create_group("Header")
            for k in ("Time", "Redshift", "BoxSize", "Omega0", "OmegaLambda", "HubbleParam"):
                h.attrs[k] = hdr[k]
            h.attrs["NumPart_ThisFile"] = np.array([0, cuts[i + 1] - cuts[i], 0, 0, 0, 0])
            h.attrs["NumPart_Total"] = np.array([0, n, 0, 0, 0, 0])
            h.attrs["MassTable"] = np.array([0, data["PartType1"]["Masses"][0], 0, 0, 0, 0])
            h.attrs["NumFilesPerSnapshot"] = n_files
            grp = g.create_group("PartType1")
            for k in ("Coordinates", "Velocities", "ParticleIDs"):
                grp.create_dataset(k, data=data["PartType1"][k][cuts[i]:cuts[i + 1]])


def test_multi_file_dark_matter_ics_with_gas_added(tmp_path, capsys):
    """A dark-matter-only GADGET IC in 3 pieces (MassTable masses) is read whole from any
    piece; add_gas = true splits each particle into gas and dark matter half a spacing apart
    (masses Omega_b : Omega_c, centre of mass and velocity kept); a missing piece is a one-line
    error, exit 2."""
    from galsph import cli
    from galsph.io.snapshot import read_snapshot
    run = _rundir(tmp_path, RUN.replace("resolution = 8", "resolution = 8\ngas = false"))
    assert cli.main(["ics", str(run)]) == 0
    ref, _ = read_snapshot(run / "output" / "ics.hdf5")
    _split_file(run / "output" / "ics.hdf5", tmp_path / "dm", 3)
    whole, hdr = read_snapshot(tmp_path / "dm.1.hdf5")
    assert whole.n == 512 and hdr["NumPart_ThisFile"][1] == 512
    np.testing.assert_array_equal(whole.ids, ref.ids)
    np.testing.assert_array_equal(whole.pos, ref.pos)
    text = RUN.replace('problem = "cosmological"\nresolution = 8',
                       f'problem = "file"\npath = "{tmp_path / "dm.0.hdf5"}"\nadd_gas = true')
    split = _rundir(tmp_path, text, "split")
    assert cli.main(["ics", str(split)]) == 0
    p, _ = read_snapshot(split / "output" / "ics.hdf5")
    gas, dm = p.ptype == 0, p.ptype == DM
    assert gas.sum() == dm.sum() == 512
    np.testing.assert_allclose(p.mass[gas].sum() / p.mass.sum(), OB / OM, rtol=1e-12)
    og, od = np.argsort(p.ids[gas]), np.argsort(p.ids[dm])      # gas id = partner's + 512
    np.testing.assert_array_equal(p.ids[gas][og] - 512, p.ids[dm][od])
    sep = _wrap(p.pos[dm][od] - p.pos[gas][og])
    np.testing.assert_allclose(sep, 0.5 * L / 8, rtol=1e-9)
    x0 = ref.pos[np.argsort(ref.ids)]
    com = x0 + _wrap(p.pos[gas][og] - x0) * OB / OM + _wrap(p.pos[dm][od] - x0) * (OM - OB) / OM
    assert np.max(np.abs(_wrap(com - x0))) < 1e-6 * L
    np.testing.assert_allclose(p.vel[gas][og], p.vel[dm][od], rtol=1e-12)
    (tmp_path / "dm.2.hdf5").unlink()
    bad = _rundir(tmp_path, text, "bad")
    assert cli.main(["ics", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "dm.2.hdf5 is missing" in err[0], err


@pytest.mark.parametrize("change,match", [
    ("resolution = 8", "[ics] resolution = 9: must be even"),
    ('problem = "cosmological"', '[ics] problem = "cosmological" needs comoving integration'),
    ("box_size = [25000.0, 25000.0, 25000.0]", "needs a cube"),
    ("[ics]", '[ics] power_spectrum = "nothere.dat": no such file'),
    ("[ics]", "[ics] power_spectrum = \"p.dat\": the table covers k = 0.1-1 h/Mpc"),
    ("[ics]", "[ics] lpt_order = 3: must be one of 1, 2"),
])
def test_bad_input_is_one_line_exit_2(tmp_path, capsys, change, match):
    from galsph import cli
    text = RUN
    if "resolution" in match:
        text = text.replace(change, "resolution = 9")
    elif "comoving" in match:
        text = text.replace("[cosmology]\non = true", "[cosmology]\non = false").replace(
            "periodic = true", "periodic = true\nt_end = 1.0")
    elif "cube" in match:
        text = text.replace(change, "box_size = [25000.0, 25000.0, 20000.0]")
    elif "nothere" in match:
        text = text.replace(change, '[ics]\npower_spectrum = "nothere.dat"')
    elif "covers" in match:
        text = text.replace(change, '[ics]\npower_spectrum = "p.dat"')
    else:
        text = text.replace(change, "[ics]\nlpt_order = 3")
    run = _rundir(tmp_path, text)
    np.savetxt(run / "p.dat", np.column_stack([np.geomspace(0.1, 1, 10), np.ones(10)]))
    assert cli.main(["ics", str(run)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and match in err[0] and "config.toml" in err[0], err
    assert not (run / "output").exists()


def test_the_mesh_is_solved_once_per_pm_step(tmp_path, monkeypatch):
    """The long-range force has its own step (GADGET-2): the mesh is solved at the start and at
    the end of each PM step only, every particle step fits inside the PM step under way, and
    every particle ends a step where the PM step ends."""
    from galsph import gravity
    from galsph.integrator import Integrator
    from galsph.run import Run
    calls, steps = [], []
    orig_long, orig_step = gravity.Gravity.long_range, Integrator.step

    def long_range(self, parts, acc):
        calls.append(1)
        return orig_long(self, parts, acc)

    def step(self, t_stop):
        out = orig_step(self, t_stop)
        p = self.parts
        steps.append((self.pm_open, int(p.time_bin.min()), self.pm_bin))
        return out

    monkeypatch.setattr(gravity.Gravity, "long_range", long_range)
    monkeypatch.setattr(Integrator, "step", step)
    run = _rundir(tmp_path, RUN.replace("z_end = 45.0", "z_end = 40.0"))
    from galsph import cli
    Run(run, cli._overrides(["output.progress=false", "time.dt_max=0.05",
                             "time.eta_grav=0.0002"])).execute()   # particle steps < PM step
    assert len(steps) >= 8
    assert all(b >= pm for is_open, b, pm in steps if is_open)
    assert 2 <= len(calls) < 0.5 * len(steps), (len(calls), len(steps))


def _plane_wave_ics(path, n, mode, amplitude, a_i, H0=0.1):
    """A GADGET IC file: dark matter on the n^3 lattice at (i + ½) L/n, displaced by
    ψ = amplitude k̂ sin(k·q) along k = 2π mode / L, with the growing-mode velocity of
    Einstein-de Sitter (v_pec = a H ψ, H = H0 a^-3/2); Ω0 = 1."""
    i = (np.arange(n) + 0.5) * L / n
    q = np.stack(np.meshgrid(i, i, i, indexing="ij"), -1).reshape(-1, 3)
    k = 2 * np.pi * np.asarray(mode, float) / L
    psi = amplitude * k / np.linalg.norm(k) * np.sin(q @ k)[:, None]
    rho_crit = 3 * H0 ** 2 / (8 * np.pi * G_CODE)
    with h5py.File(path, "w") as f:
        h = f.create_group("Header")
        h.attrs.update(dict(Time=a_i, Redshift=1 / a_i - 1, BoxSize=L, Omega0=1.0,
                            OmegaLambda=0.0, HubbleParam=HP, NumFilesPerSnapshot=1,
                            NumPart_ThisFile=np.array([0, n ** 3, 0, 0, 0, 0]),
                            NumPart_Total=np.array([0, n ** 3, 0, 0, 0, 0]),
                            MassTable=np.array([0, rho_crit * L ** 3 / n ** 3, 0, 0, 0, 0])))
        g = f.create_group("PartType1")
        g["Coordinates"] = q + psi
        g["Velocities"] = H0 * a_i ** -0.5 * psi / np.sqrt(a_i)      # sqrt(a) dx/dt
        g["ParticleIDs"] = np.arange(1, n ** 3 + 1)
    return q, psi


def test_a_plane_wave_grows_as_the_lattice_linear_theory(tmp_path):
    """One longitudinal mode, k = (1, 1, 0) 2π/L, on a 16^3 lattice in Einstein-de Sitter from
    z = 49 to 9 (TreePM, individual steps): the lattice's force on the displaced particles is
    ε 4πGρ̄ψ, with ε measured here from the same gravity (0.98 for this mode: a lattice is not a
    fluid at kΔ = 0.56; Joyce et al. 2005), so the mode grows as δ'' + δ'/2 = (3/2) ε δ in ln a:
    A+ (a/a_i)^α+ + A- (a/a_i)^α-, α± = (-1 ± √(1 + 24ε))/4, with A± from the ICs' δ' = δ.
    The measured amplitude follows it to 1e-3 (measured 2e-4; it is 1.5 % below the fluid's
    a/a_i by z = 9)."""
    from galsph import cli
    from galsph.gravity import accelerations
    from galsph.run import Run
    n, mode, amp, a_i = 16, (1, 1, 0), 1e-3 * L / 16, 0.02
    text = RUN.replace("Omega0 = 0.3", "Omega0 = 1.0").replace("OmegaLambda = 0.7",
                                                               "OmegaLambda = 0.0")
    text = text.replace("OmegaBaryon = 0.048", "OmegaBaryon = 0.0").replace(
        "z_end = 45.0", "z_end = 9.0").replace('problem = "cosmological"\nresolution = 8',
                                               'problem = "file"\npath = "ics.hdf5"')
    text = text.replace("softening = { gas = 250.0, dm = 250.0, stars = 250.0 }",
                        "softening = { gas = 40.0, dm = 40.0, stars = 40.0 }")
    run = _rundir(tmp_path, text)
    q, psi = _plane_wave_ics(run / "ics.hdf5", n, mode, amp, a_i)
    m = np.full(n ** 3, 3 * 0.01 / (8 * np.pi * G_CODE) * L ** 3 / n ** 3)
    kick = [accelerations(q + s * psi, m, 40.0, G=G_CODE, box_size=L, pm_mesh=16)[0]
            for s in (1, -1)]
    four_pi_G_rho = 4 * np.pi * G_CODE * m.sum() / L ** 3
    eps = np.sum(0.5 * (kick[0] - kick[1]) * psi) / np.sum(psi * psi) / four_pi_G_rho
    assert 0.97 < eps < 0.99
    Run(run, cli._overrides(["output.progress=false", "time.dt_max=0.025",
                             "output.redshifts=[30.0, 20.0, 15.0]"])).execute()
    root = np.sqrt(1 + 24 * eps)
    ap, am = (-1 + root) / 4, (-1 - root) / 4
    Ap = (1 - am) / (ap - am)
    khat = np.array(mode, float) / np.linalg.norm(mode)
    s = psi @ khat
    from galsph.analysis import snapshots
    out = []
    for a, path in snapshots(run / "output"):
        with h5py.File(path) as f:
            order = np.argsort(f["PartType1/ParticleIDs"][...])
            d = f["PartType1/Coordinates"][...][order] - q
        d -= L * np.round(d / L)
        got = np.sum((d @ khat) * s) / np.sum(s * s)
        x = a / a_i
        out.append((x, got, Ap * x ** ap + (1 - Ap) * x ** am))
    x, got, want = np.array(out).T
    assert x[-1] == pytest.approx(5.0) and len(x) == 5
    np.testing.assert_allclose(got, want, rtol=1e-3)
    assert got[-1] / x[-1] < 0.99


def test_layzer_irvine_of_a_dark_matter_box(tmp_path):
    """16^3 dark matter in 25 Mpc/h from z = 49 to 3: d(K + W)/dt + H (2K + W) = 0 holds to
    3e-3 of the largest |W| (W zero-mean, so the lattice's constant comoving W_c > 0 drops
    out).  Measured 1.5e-3; closing the PM step with the mesh force of its start gives 5.8e-3."""
    from galsph import cli
    from galsph.run import Run
    run = _rundir(tmp_path, RUN.replace("resolution = 8", "resolution = 16\ngas = false")
                  .replace("z_end = 45.0", "z_end = 3.0"))
    Run(run, cli._overrides(["output.progress=false", "time.dt_max=0.05"])).execute()
    e = np.genfromtxt(run / "output" / "energy.csv", delimiter=",", names=True)
    a, K, W = e["a"], e["kinetic"], e["potential"]
    s = 2 * K + W
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (s[1:] + s[:-1]) * np.diff(np.log(a)))])
    residual = (K + W - (K[0] + W[0]) + integral) / np.maximum.accumulate(np.abs(W))
    assert a[-1] == pytest.approx(0.25) and len(a) > 100
    assert np.max(np.abs(residual)) < 3e-3
