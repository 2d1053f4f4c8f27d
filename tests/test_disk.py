"""Disk-galaxy initial conditions (ics/disks.py, problem = "disk"): the AGORA disk with a static
halo, its components' masses and surface densities, and the gas on circular orbits in the
potential an independent direct sum gives."""
import numpy as np
import pytest
from scipy.spatial import cKDTree

from galsph import units
from galsph.gravity import direct_sum
from galsph.ics.disks import DISK_SCHEMA, hernquist_from_nfw, make_disk
from galsph.physics.potentials import ExternalPotential

BOX = np.full(3, 1000.0)


def _params(**kw):
    p = {k: v.default for k, v in DISK_SCHEMA.items()}
    p |= {"halo": "static", "n_gas": 4000, "n_disk": 4000, "n_bulge": 400, "hse_iterations": 2}
    return p | kw


def _halo(p):
    G = units.G_CODE
    R200 = G * p["M200"] / p["V200"] ** 2
    M, a = hernquist_from_nfw(p["M200"], R200, p["concentration"])
    return ExternalPotential("hernquist", G * M, 0.5 * BOX, a=a)


@pytest.fixture(scope="module")
def agora():
    p = _params()
    halo = _halo(p)
    parts = make_disk(p, {"dim": 3, "box": BOX, "seed": 7, "gamma": 5.0 / 3.0,
                          "potential": halo})
    return p, halo, parts


def test_hernquist_halo_matches_the_nfw_inside_r200():
    """M_H (R_200/(R_200 + a))^2 = M_200 and the inner density M_H/(2 pi a^2 r) equals the NFW's
    M_200/(4 pi A(c) r_s^2 r) (r_s = R_200/c)."""
    M200, R200, c = 107.4, 205.3, 10.0
    M, a = hernquist_from_nfw(M200, R200, c)
    assert M * (R200 / (R200 + a)) ** 2 == pytest.approx(M200, rel=1e-12)
    A = np.log1p(c) - c / (1 + c)
    assert M / (2 * np.pi * a ** 2) == pytest.approx(M200 / (4 * np.pi * A * (R200 / c) ** 2), rel=1e-12)


def test_disk_components_masses_and_exponential_profiles(agora):
    """Each component has its mass; the gas's and the stars' surface densities follow
    e^(-R/R_d) cut at 6 R_d (each annulus within 4 Poisson sigma)."""
    p, halo, parts = agora
    for t, M in ((0, p["gas_mass"]), (2, p["disk_mass"]), (3, p["bulge_mass"])):
        assert parts.mass[parts.ptype == t].sum() == pytest.approx(M, rel=1e-12)
    assert not np.any(parts.ptype == 1)
    d = parts.pos - 0.5 * BOX
    R = np.hypot(d[:, 0], d[:, 1])
    Rd = p["disk_scale_length"]
    edges = np.linspace(0, 6 * Rd, 13)
    F = lambda r: 1 - (1 + r / Rd) * np.exp(-r / Rd)
    for t in (0, 2):
        n, _ = np.histogram(R[parts.ptype == t], edges)
        want = np.sum(parts.ptype == t) * np.diff(F(edges)) / F(6 * Rd)
        assert np.all(np.abs(n - want) < 4 * np.sqrt(want) + 1), (t, n, want)


def test_gas_rotates_with_the_potential_of_a_direct_sum(agora):
    """In annuli from 1.5 to 15 kpc the gas's mean v_phi^2 equals the mean R |g_R| of a direct-
    summation force of every particle plus the halo at its particles, to 2 % (the pressure term
    c_s^2 R dln rho/dR is ~ 0.5 % of V_c^2; a single particle's force scatters by ~6 % about
    the azimuthal mean the ICs use), and the gas disk is thinner than the stellar z_0."""
    p, halo, parts = agora
    g = parts.ptype == 0
    pick = np.flatnonzero(g)
    acc, _ = direct_sum(parts.pos, parts.mass, 0.3, G=units.G_CODE, targets=pick)
    acc = acc + halo.field(parts.pos[pick])[0]
    d = parts.pos[pick] - 0.5 * BOX
    R = np.hypot(d[:, 0], d[:, 1])
    gR = (acc[:, 0] * d[:, 0] + acc[:, 1] * d[:, 1]) / R
    v = parts.vel[pick]
    vphi = (d[:, 0] * v[:, 1] - d[:, 1] * v[:, 0]) / R
    edges = np.array([1.5, 3.0, 4.5, 6.0, 8.0, 11.0, 15.0])
    k = np.digitize(R, edges) - 1
    ratio = np.array([np.mean(vphi[k == j] ** 2) / np.mean(-R[k == j] * gR[k == j])
                      for j in range(len(edges) - 1)])
    assert np.all(np.abs(ratio - 1) < 0.02), ratio
    assert np.median(np.abs(d[:, 2])) < p["disk_scale_height"]


def test_a_static_halo_must_be_the_configured_potential():
    p = _params()
    wrong = ExternalPotential("hernquist", 1.0, 0.5 * BOX, a=10.0)
    with pytest.raises(ValueError, match='type = "hernquist", M = 156.866, a = 42.812'):
        make_disk(p, {"dim": 3, "box": BOX, "seed": 7, "gamma": 5 / 3, "potential": wrong})


def test_a_live_halo_and_the_bulge_are_in_virial_equilibrium():
    """halo = "live": type-1 particles carrying M_H - M_disks - M_bulge (the 99 % inside the
    sampled radius), and the halo's and the bulge's isotropic Jeans velocities satisfy the
    virial theorem of each component in the total field, 2 K = -sum m x.g, to 5 % (a direct
    sum; the disks' mass is spherical in their Jeans integral)."""
    p = _params(halo="live", n_halo=6000, n_gas=1500, n_disk=1500, n_bulge=600)
    parts = make_disk(p, {"dim": 3, "box": BOX, "seed": 3, "gamma": 5.0 / 3.0})
    G = units.G_CODE
    M, a = hernquist_from_nfw(p["M200"], G * p["M200"] / p["V200"] ** 2, p["concentration"])
    halo = parts.ptype == 1
    M_rest = p["disk_mass"] + p["gas_mass"] + p["bulge_mass"]
    assert parts.mass[halo].sum() == pytest.approx(0.99 * (M - M_rest), rel=1e-12)
    acc, _ = direct_sum(parts.pos, parts.mass, 0.02, G=G)      # well inside the bulge's a
    x = parts.pos - 0.5 * BOX
    for t in (1, 3):
        s = parts.ptype == t
        K2 = np.sum(parts.mass[s] * np.sum(parts.vel[s] ** 2, axis=1))
        W = np.sum(parts.mass[s] * np.sum(x[s] * acc[s], axis=1))
        assert K2 / -W == pytest.approx(1.0, abs=0.05), (t, K2 / -W)


def test_the_corona_follows_its_beta_profile_in_hydrostatic_equilibrium():
    """A hot corona (corona_mass > 0): its mass in shells follows the beta model (4 sigma per
    shell), and its pressure P = (gamma - 1) rho u falls between two radii by ∫ rho G M(<r)/r^2
    dr, M(<r) counted from all the particles plus the static halo (2 % outside the disk); its
    starting smoothing lengths hold about N_ngb neighbours."""
    p = _params(n_gas=2000, n_disk=2000, n_bulge=200, corona_mass=3.0)   # its own gravity: ~10 %
    halo = _halo(p)
    gam = 5.0 / 3.0
    parts = make_disk(p, {"dim": 3, "box": BOX, "seed": 5, "gamma": gam, "potential": halo,
                          "n_ngb": 48})
    m_gas = p["gas_mass"] / p["n_gas"]
    c = parts.ptype == 0
    c[np.flatnonzero(c)[:p["n_gas"]]] = False                      # the corona's rows
    r = np.linalg.norm(parts.pos[c] - 0.5 * BOX, axis=1)
    assert c.sum() == pytest.approx(p["corona_mass"] / m_gas, rel=0.02)   # little lies in the disk
    assert r.max() <= p["corona_radius"] and np.all(parts.mass[c] == m_gas)
    far = np.flatnonzero(c)[(r > 15.0) & (r < 60.0)]     # starting H: ~N_ngb gas neighbours
    ngb = cKDTree(parts.pos[parts.ptype == 0]).query_ball_point(parts.pos[far], parts.h[far],
                                                                 return_length=True)
    assert 0.7 * 48 < np.median(ngb) < 1.4 * 48, np.median(ngb)
    rc, beta = p["corona_core_radius"], p["corona_beta"]
    grid = np.linspace(0, p["corona_radius"], 20001)
    cum = np.concatenate([[0], np.cumsum(4 * np.pi * grid[1:] ** 2 * (1 + (grid[1:] / rc) ** 2)
                                         ** (-1.5 * beta) * np.diff(grid))])
    edges = np.array([10.0, 20.0, 35.0, 50.0, 70.0, 100.0])
    expect = np.diff(np.interp(edges, grid, cum)) / cum[-1] * p["corona_mass"] / m_gas
    counts = np.histogram(r, edges)[0]
    assert np.all(np.abs(counts - expect) < 4 * np.sqrt(expect)), (counts, expect)
    rho0 = p["corona_mass"] / cum[-1]
    rho = lambda x: rho0 * (1 + (x / rc) ** 2) ** (-1.5 * beta)
    P = (gam - 1) * rho(r) * parts.extra["u"][c]
    r_all = np.sort(np.linalg.norm(parts.pos - 0.5 * BOX, axis=1))
    m_all = np.cumsum(parts.mass[np.argsort(np.linalg.norm(parts.pos - 0.5 * BOX, axis=1))])
    G = units.G_CODE
    for r1, r2 in ((15.0, 30.0), (30.0, 60.0), (60.0, 90.0)):
        x = np.linspace(r1, r2, 2001)
        M = np.interp(x, r_all, m_all) + halo.GM / G * x ** 2 / (x + halo.a) ** 2
        dP = np.trapezoid(rho(x) * G * M / x ** 2, x)
        P1, P2 = (np.interp(q, np.sort(r), P[np.argsort(r)]) for q in (r1, r2))
        assert P1 - P2 == pytest.approx(dP, rel=0.02), (r1, r2)
