"""Long-range (particle-mesh) gravity of a TreePM solver in a periodic cube (GADGET-2, Springel
2005, MNRAS 364, 1105, section 2.2).

The potential of a point mass m is split in Fourier space at the scale r_s,

    phi_k = -4 pi G m / k^2 = phi_long_k + phi_short_k,   phi_long_k = phi_k exp(-k^2 r_s^2),

which in real space is

    phi_long(r) = -G m erf(r / (2 r_s)) / r,      phi_short(r) = -G m erfc(r / (2 r_s)) / r.

The mesh computes the long-range part of all particles, their periodic images and the
neutralising background (the k = 0 mode removed); a tree adds the short-range part, which
multiplies the Newtonian pair force and potential by `short_range_factors` and is dropped beyond
r_cut = RCUT r_s (where the force factor is still 1.7e-2 and the potential factor 1.5e-3).

Mesh (n^3 points at (i - o) H, H = L/n, periodic, o the mesh offset in cells): cloud-in-cell
assignment

    rho_p = H^-3 sum_i m_i W(x_i - x_p),   W(d) = prod_a max(0, 1 - |d_a|/H),

the long-range Green's function with the CIC window deconvolved twice (assignment and
interpolation),

    phi_k = -4 pi G rho_k exp(-k^2 r_s^2) / (k^2 S(k)^2),   S(k) = prod_a sinc^2(k_a H / 2),
    phi_0 = 0,

the spectral gradient a_k = -i k phi_k, whose Nyquist components (k_a = pi/H, where i k_a of a
real field is undefined) are set to zero, and CIC interpolation with the weights of the
assignment.  The spectral gradient is exact for the band-limited long-range field
(exp(-k^2 r_s^2) = 2e-7 at the Nyquist frequency for r_s = 1.25 H), while the 4-point finite
difference k -> k [1 - (kH)^4/30 + ...] underestimates the force by ~1 % at k = 1/r_s; it costs
three inverse FFTs instead of one, small beside a tree walk.  Both operators are odd, so with
the same weights for assignment and interpolation the mesh force between two particles is
antisymmetric, a particle exerts no force on itself and the total momentum is conserved to
round-off.

Interlacing (default): the result is the mean of the meshes with offsets o = 0 and o = 1/2 along
every axis.  The pair force of one CIC mesh depends on where the pair sits in the cell through
the aliases of the assignment and of the interpolation; half of these alias products change sign
under the half-cell shift and cancel in the mean.  With r_s = 1.25 H this lowers the pair-force
error against Ewald summation about fourfold (99th percentile ~0.5 % instead of ~2 % for
separations 0.02-0.5 L, n = 64) for twice the mesh work; `interlace=False` is the single mesh of
GADGET-2 (which also differentiates by finite differences).

The potential is the CIC interpolation of the mesh potential minus each particle's own mesh
potential m_i sum_{a,b} w_a w_b Phi(p_a - p_b) (a, b over its 8 cells, Phi the mesh potential of
a unit mass on one mesh point), so pot_i = sum_{j != i} m_j phi_mesh(i, j) exactly.  phi_long on
the mesh plus phi_short over the images is the zero-mean Ewald potential (`galsph.ewald`) minus
the box mean of the short-range part, 4 pi G M r_s^2 / L^3 (M the total mass), because phi_long
has zero mean and erfc(r/(2 r_s))/r integrates to 4 pi r_s^2 (`short_range_mean`, which
galsph.gravity adds back).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

ASMTH = 1.25        # r_s = ASMTH L / n_mesh (GADGET-2's ASMTH, in mesh cells)
RCUT = 4.5          # short-range cut-off r_cut = RCUT r_s (GADGET-2's RCUT)

_SQRT_PI = math.sqrt(math.pi)


def default_split(L, n_mesh):
    """(r_s, r_cut) = (ASMTH L / n_mesh, RCUT r_s)."""
    r_s = ASMTH * L / n_mesh
    return r_s, RCUT * r_s


def short_range_mean(M, L, r_s, G=1.0):
    """4 pi G M r_s^2 / L^3: the box mean of the short-range potential of a mass M spread over
    the box (∫ erfc(r/(2 r_s))/r d^3r = 4 pi r_s^2), which TreePM adds to the potential to make
    it the zero-mean (Ewald) one."""
    return 4.0 * np.pi * G * M * r_s * r_s / L ** 3


@njit(cache=True, inline="always")
def short_range_factors(r, r_s):
    """(f_force, f_pot) multiplying the Newtonian pair force -G m r_vec / r^3 and potential
    -G m / r for the short-range part (u = r / (2 r_s)):

        f_force = erfc(u) + r / (r_s sqrt(pi)) exp(-u^2),     f_pot = erfc(u)."""
    u = 0.5 * r / r_s
    e = math.erfc(u)
    return e + r / (r_s * _SQRT_PI) * math.exp(-u * u), e


@njit(cache=True, inline="always")
def _cic_axis(x, inv_h, offset, n):
    """Lower and upper (periodic) mesh index of coordinate x and their CIC weights; the mesh
    points are at (i - offset) H."""
    u = x * inv_h + offset
    fl = math.floor(u)
    f = u - fl
    i0 = int(fl) % n
    if i0 < 0:
        i0 += n
    i1 = i0 + 1
    if i1 == n:
        i1 = 0
    return i0, i1, 1.0 - f, f


@njit(cache=True)
def cic_deposit(pos, mass, n, L, offset=0.0):
    """rho_p = H^-3 sum_i m_i W(x_i - x_p) on the n^3 periodic mesh with points at
    (p - offset) H (serial: no write races, a fixed summation order)."""
    rho = np.zeros((n, n, n))
    inv_h = n / L
    for i in range(pos.shape[0]):
        x0, x1, wx0, wx1 = _cic_axis(pos[i, 0], inv_h, offset, n)
        y0, y1, wy0, wy1 = _cic_axis(pos[i, 1], inv_h, offset, n)
        z0, z1, wz0, wz1 = _cic_axis(pos[i, 2], inv_h, offset, n)
        m = mass[i]
        rho[x0, y0, z0] += m * wx0 * wy0 * wz0
        rho[x0, y0, z1] += m * wx0 * wy0 * wz1
        rho[x0, y1, z0] += m * wx0 * wy1 * wz0
        rho[x0, y1, z1] += m * wx0 * wy1 * wz1
        rho[x1, y0, z0] += m * wx1 * wy0 * wz0
        rho[x1, y0, z1] += m * wx1 * wy0 * wz1
        rho[x1, y1, z0] += m * wx1 * wy1 * wz0
        rho[x1, y1, z1] += m * wx1 * wy1 * wz1
    rho *= inv_h * inv_h * inv_h
    return rho


@njit(cache=True, parallel=True)
def cic_interpolate(fields, pos, L, offset=0.0):
    """f_c(x_i) = sum_p W(x_i - x_p) f_c,p for the mesh fields [F, n, n, n] (the weights of
    `cic_deposit`); returns [N, F].  Each particle writes its own row: no races."""
    nf = fields.shape[0]
    n = fields.shape[1]
    inv_h = n / L
    out = np.empty((pos.shape[0], nf))
    for i in prange(pos.shape[0]):
        x0, x1, wx0, wx1 = _cic_axis(pos[i, 0], inv_h, offset, n)
        y0, y1, wy0, wy1 = _cic_axis(pos[i, 1], inv_h, offset, n)
        z0, z1, wz0, wz1 = _cic_axis(pos[i, 2], inv_h, offset, n)
        for c in range(nf):
            f = fields[c]
            out[i, c] = (wx0 * (wy0 * (wz0 * f[x0, y0, z0] + wz1 * f[x0, y0, z1])
                                + wy1 * (wz0 * f[x0, y1, z0] + wz1 * f[x0, y1, z1]))
                         + wx1 * (wy0 * (wz0 * f[x1, y0, z0] + wz1 * f[x1, y0, z1])
                                  + wy1 * (wz0 * f[x1, y1, z0] + wz1 * f[x1, y1, z1])))
    return out


@njit(cache=True, parallel=True)
def cic_self_potential(phi_near, pos, mass, L, n, offset=0.0):
    """m_i sum_{a,b} w_a w_b Phi(p_a - p_b) over the 8 CIC cells a, b of each particle: its own
    contribution to its interpolated mesh potential.  phi_near[1 + d] = Phi(d) for d in
    {-1, 0, 1}^3 (`mesh_point_potential`); per axis the weight of the cell offset d = a - b is
    c(-1) = c(1) = w_0 w_1, c(0) = w_0^2 + w_1^2."""
    inv_h = n / L
    out = np.empty(pos.shape[0])
    for i in prange(pos.shape[0]):
        _, _, x0, x1 = _cic_axis(pos[i, 0], inv_h, offset, n)
        _, _, y0, y1 = _cic_axis(pos[i, 1], inv_h, offset, n)
        _, _, z0, z1 = _cic_axis(pos[i, 2], inv_h, offset, n)
        cx = (x0 * x1, x0 * x0 + x1 * x1, x0 * x1)
        cy = (y0 * y1, y0 * y0 + y1 * y1, y0 * y1)
        cz = (z0 * z1, z0 * z0 + z1 * z1, z0 * z1)
        s = 0.0
        for a in range(3):
            for b in range(3):
                for c in range(3):
                    s += cx[a] * cy[b] * cz[c] * phi_near[a, b, c]
        out[i] = mass[i] * s
    return out


def wavenumbers(n, L):
    """k_x, k_y, k_z (2 pi / L times the integer frequencies) of the rfftn mesh, broadcastable to
    [n, n, n // 2 + 1]."""
    k = 2.0 * np.pi * np.fft.fftfreq(n, d=L / n)
    kz = 2.0 * np.pi * np.fft.rfftfreq(n, d=L / n)
    return k[:, None, None], k[None, :, None], kz[None, None, :]


def long_range_green(n, L, r_s, G=1.0):
    """-4 pi G exp(-k^2 r_s^2) / (k^2 S(k)^2) with S = prod_a sinc^2(k_a H / 2), 0 at k = 0."""
    kx, ky, kz = wavenumbers(n, L)
    k2 = kx * kx + ky * ky + kz * kz
    h = L / n
    # np.sinc(t) = sin(pi t) / (pi t): sinc(k H / 2) = np.sinc(k H / (2 pi))
    s = (np.sinc(kx * h / (2 * np.pi)) * np.sinc(ky * h / (2 * np.pi))
         * np.sinc(kz * h / (2 * np.pi))) ** 2
    k2[0, 0, 0] = 1.0
    green = -4.0 * np.pi * G * np.exp(-k2 * r_s * r_s) / (k2 * s * s)
    green[0, 0, 0] = 0.0
    return green


def _gradient_wavenumbers(n, L):
    """The wavenumbers of `wavenumbers` with the Nyquist ones (index n/2, n even) set to zero,
    so that i k is odd on the mesh and the derivative of a real field is real."""
    ks = [np.array(k) for k in wavenumbers(n, L)]
    if n % 2 == 0:
        ks[0][n // 2] = 0.0
        ks[1][:, n // 2] = 0.0
        ks[2][:, :, n // 2] = 0.0
    return ks


def mesh_fields(rho, green, L):
    """[a_x, a_y, a_z, phi] on the mesh for the density rho: phi_k = green_k rho_k,
    a_k = -i k phi_k (Nyquist components zero)."""
    n = rho.shape[0]
    phi_k = green * np.fft.rfftn(rho)
    out = np.empty((4, n, n, n))
    for c, k in enumerate(_gradient_wavenumbers(n, L)):
        out[c] = np.fft.irfftn(-1j * k * phi_k, s=rho.shape, axes=(0, 1, 2))
    out[3] = np.fft.irfftn(phi_k, s=rho.shape, axes=(0, 1, 2))
    return out


def mesh_point_potential(green, L):
    """Phi(d) for d in {-1, 0, 1}^3, as [3, 3, 3] indexed by 1 + d: the mesh potential at offset d
    of a unit mass on one mesh point (density H^-3 there), irfftn(green) / H^3."""
    n = green.shape[0]
    phi = np.fft.irfftn(green, s=(n, n, n), axes=(0, 1, 2)) * (n / L) ** 3
    idx = np.array([-1, 0, 1]) % n
    return np.ascontiguousarray(phi[np.ix_(idx, idx, idx)])


def _pm_one_mesh(pos, mass, L, n, green, phi_near, offset):
    """(acc, pot) from the mesh with offset `offset` (cells), own mesh potential removed."""
    rho = cic_deposit(pos, mass, n, L, offset)
    f = cic_interpolate(mesh_fields(rho, green, L), pos, L, offset)
    pot = f[:, 3] - cic_self_potential(phi_near, pos, mass, L, n, offset)
    return f[:, :3], pot


def pm_accelerations(pos, mass, L, n_mesh, r_s=None, G=1.0, interlace=True):
    """Long-range accelerations and potentials (acc[N, 3], pot[N]) of particles in the periodic
    cube [0, L)^3 (positions outside are wrapped) on an n_mesh^3 mesh (module docstring), the mean
    of the meshes offset by 0 and 1/2 cell if `interlace`; r_s defaults to ASMTH L / n_mesh.
    pot_i = sum_{j != i} m_j phi_long(x_i - x_j) (the particle's own mesh potential removed)."""
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    n = len(pos)
    mass = np.ascontiguousarray(np.broadcast_to(np.asarray(mass, dtype=np.float64), (n,)))
    r_s = ASMTH * L / n_mesh if r_s is None else r_s
    green = long_range_green(n_mesh, L, r_s, G)
    phi_near = mesh_point_potential(green, L)
    offsets = (0.0, 0.5) if interlace else (0.0,)
    acc = np.zeros((n, 3))
    pot = np.zeros(n)
    for o in offsets:
        a, p = _pm_one_mesh(pos, mass, L, n_mesh, green, phi_near, o)
        acc += a / len(offsets)
        pot += p / len(offsets)
    return acc, pot
