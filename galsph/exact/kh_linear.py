"""Linear growth rate of the Kelvin-Helmholtz instability of a parallel shear flow U(y) with
uniform density rho0 and pressure P0 (sound speed c = sqrt(gamma P0 / rho0)).

Perturbations ~ exp(i (k x - omega t)), phase speed c_ph = omega / k, growth rate
sigma = Im omega = k Im c_ph (the kinetic energy of v_y then grows like exp(2 sigma t)).
With W = U - c_ph and p the (isentropic, p = c^2 rho') pressure perturbation, the linearised
Euler equations

    omega u = k U u - i U' v + k p / rho0
    omega v = k U v - i p' / rho0
    omega p = k U p + rho0 c^2 (k u - i v')

reduce to the compressible Rayleigh (Pridmore-Brown) equation

    p'' - (2 U' / W) p' - k^2 (1 - W^2 / c^2) p = 0,

with p and p' continuous where U' jumps.  Where U is uniform, p ~ exp(+-kappa y),
kappa^2 = k^2 (1 - W^2 / c^2).  In the incompressible limit c -> oo this is the Rayleigh equation
in pressure form; for the linear ramp U = U0 y / d it has the exact solutions
p = (a W -+ 1) exp(+-a W), a = k d / U0.

The shear-layer profile is that of SWIFT's KelvinHelmholtzGrowthRate_2D test: a periodic box of
height L with U = U0 (y - L/4) / d for |y - L/4| < d, U = -U0 (y - 3L/4) / d for |y - 3L/4| < d,
U = +U0 between the layers and -U0 outside them.

The critical point W = 0 is only an apparent singularity of the equation (Frobenius exponents 0
and 3 and no logarithm, since U'' = 0 inside the ramp), so p is analytic across it.

Two solvers:

* shear_layer_growth_rate: shooting for stationary modes, c_ph = i s (the profile is odd about
  each layer centre y0; the fastest subsonic mode does not propagate, as growth_rate confirms).
  The uniform bands are exact (cosh / sinh transfer matrices); the ramp is integrated with
  solve_ivp along a semicircle in the complex y plane below the critical point, starting from the
  solution p decaying as y -> -oo (one isolated layer) or even / odd about the band centre
  (periodic box with both layers).  q(y) = conj p(2 y0 - y) solves the same equation and satisfies
  the condition on the other side, and W^2 (p q' - p' q) is constant and real for real s; its
  zeros in 0 <= s <= U0 (Howard's semicircle bound) are bracketed by a scan and refined by brentq.
* growth_rate: the first-order system above as a matrix eigenvalue problem for omega on a
  periodic staggered grid (v on the nodes, u and p at the cell centres; second order, finds every
  mode of any periodic profile, travelling ones included, with no initial guess).

Reference results used for checks: the incompressible broken-line layer (Rayleigh 1880; Drazin &
Reid 2004, section 23), matching p and p' at y = +-d:

    sigma = (U0 / (2 d)) sqrt(max(exp(-4 k d) - (1 - 2 k d)^2, 0)),   unstable for k d < 0.6392,

and the compressible vortex sheet (d -> 0, Miles 1958), whose dispersion relation for equal
densities and sound speeds, streams at +-U0,

    (omega - k U0)^2 / kappa_+ + (omega + k U0)^2 / kappa_- = 0,   Re kappa_+- > 0,

gives c_ph^2 = c^2 (1 + M^2 - sqrt(1 + 4 M^2)), M = U0 / c, i.e.

    sigma = k c sqrt(sqrt(1 + 4 M^2) - 1 - M^2),   stable for 2 U0 > 2 sqrt(2) c.
"""

import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import eigvals
from scipy.optimize import brentq
from scipy.sparse import coo_matrix
from scipy.sparse.linalg import eigs


def rayleigh_broken_line(k, d, U0):
    """sigma = (U0 / (2 d)) sqrt(max(exp(-4 k d) - (1 - 2 k d)^2, 0)) (incompressible, one layer)."""
    a = k * d
    return U0 / (2.0 * d) * np.sqrt(np.maximum(np.exp(-4.0 * a) - (1.0 - 2.0 * a) ** 2, 0.0))


def vortex_sheet_growth_rate(k, U0, c):
    """sigma = k c sqrt(sqrt(1 + 4 M^2) - 1 - M^2), M = U0 / c (-> k U0 for c -> oo; 0 for M >= sqrt 2)."""
    if np.isinf(c):
        return k * U0
    M2 = (U0 / c) ** 2
    return k * c * np.sqrt(max(np.sqrt(1.0 + 4.0 * M2) - 1.0 - M2, 0.0))


def vortex_sheet_omega(k, rho1, U1, c1, rho2, U2, c2):
    """omega of the growing mode of a compressible vortex sheet between two uniform streams
    (Miles 1958; pressure balance and interface displacement continuity):

        rho1 (omega - k U1)^2 / kappa1 + rho2 (omega - k U2)^2 / kappa2 = 0,
        kappa_i^2 = k^2 - (omega - k U_i)^2 / c_i^2,   Re kappa_i > 0,

    by Newton iteration from the incompressible root omega = k (rho1 U1 + rho2 U2) / (rho1 +
    rho2) + i k |U1 - U2| sqrt(rho1 rho2) / (rho1 + rho2).  (Equal rho and c: the closed form of
    vortex_sheet_growth_rate.)"""
    from scipy.optimize import newton

    def f(om):
        w1, w2 = om - k * U1, om - k * U2
        return (rho1 * w1 ** 2 / np.sqrt(k * k - w1 ** 2 / c1 ** 2 + 0j)
                + rho2 * w2 ** 2 / np.sqrt(k * k - w2 ** 2 / c2 ** 2 + 0j))

    om0 = k * (rho1 * U1 + rho2 * U2) / (rho1 + rho2) \
        + 1j * k * abs(U1 - U2) * np.sqrt(rho1 * rho2) / (rho1 + rho2)
    return complex(newton(f, om0, tol=1e-13 * abs(om0), maxiter=200))


def profile_growth_rate(k, rho_of_y, U_of_y, P0, gamma, n=3200, box=1.0):
    """Growth rate of the fastest mode of a smooth periodic profile rho(y), U(y) at uniform
    pressure P0 (growth_rate with rho): a dense solve on 200 nodes finds the mode, shift-invert
    on n and 2n uniform nodes refines it, and the two are extrapolated to the continuum
    (first-order convergence: sigma = 2 sigma_2n - sigma_n).  Returns (sigma, |sigma_2n -
    sigma_n|) -- the rate and an error estimate."""
    c = np.sqrt(gamma * P0)
    guess = None
    out = []
    for m in (200, n, 2 * n):
        y = np.arange(m) * (box / m)
        guess = growth_rate(k, y, U_of_y(y), c, period=box, guess=guess, return_omega=True,
                            rho=rho_of_y(y))
        out.append(guess.imag)
    return 2.0 * out[2] - out[1], abs(out[2] - out[1])


def shear_layer_profile(y, d, U0, box=1.0):
    """U(y) of the periodic two-layer set-up: linear ramps of half-width d at box/4 (rising) and 3 box/4."""
    s = np.mod(np.asarray(y, dtype=float), box)
    return U0 * np.clip((np.abs(s - 0.5 * box) - 0.25 * box) / -d, -1.0, 1.0)


def shear_layer_grid(d, n_layer, n_band, box=1.0):
    """Piecewise-uniform periodic grid on [0, box), nodes on the kinks y = box/4 +- d, 3 box/4 +- d."""
    kinks = np.array([0.25 * box - d, 0.25 * box + d, 0.75 * box - d, 0.75 * box + d, 1.25 * box - d])
    counts = [n_layer, n_band, n_layer, n_band]
    y = [np.linspace(a, b, n, endpoint=False) for a, b, n in zip(kinks[:-1], kinks[1:], counts)]
    return np.sort(np.mod(np.concatenate(y), box))


def _band(W, length, k, inv_c2):
    """Transfer matrix of (p, p') across uniform flow: p = p0 cosh(kappa s) + p0' sinh(kappa s) / kappa."""
    kappa = np.sqrt(k * k * (1.0 - W * W * inv_c2) + 0j)
    ch, sh = np.cosh(kappa * length), np.sinh(kappa * length)
    zero = kappa == 0.0  # sinh(kappa s) / kappa -> s
    return np.array([[ch, np.where(zero, length, sh / np.where(zero, 1.0, kappa))], [kappa * sh, ch]])


def _wronskian(s, k, d, U0, inv_c2, box, mode, rtol):
    """Re (p q' - p' q) / W^2 at the top of the ramp, normalised, for c_ph = i s (zero <=> mode).

    p comes from below (decaying, or even / odd about the band centre), q(y) = conj p(2 y0 - y)
    from above; W^2 (p q' - p' q) is constant and real for real s.  Vectorised over s.
    """
    cph = 1j * np.atleast_1d(np.asarray(s, dtype=float))
    if mode == "single":  # decaying below the layer: p = exp(kappa_- (y + d))
        q0 = np.array([np.ones_like(cph), np.sqrt(k * k * (1.0 - (U0 + cph) ** 2 * inv_c2) + 0j)])
    else:  # even (p' = 0) or odd (p = 0) about the band centre a distance box/4 below the layer centre
        q0 = _band(-U0 - cph, 0.25 * box - d, k, inv_c2)[:, 0 if mode == "even" else 1]

    def rhs(theta, q):  # U = U0 y / d along y = -d exp(i theta), theta = 0 .. pi (lower half-plane)
        p, dp = q.reshape(2, -1)
        y = -d * np.exp(1j * theta)
        W = U0 * y / d - cph
        return 1j * y * np.concatenate([dp, 2.0 * U0 / (d * W) * dp + k * k * (1.0 - W * W * inv_c2) * p])

    sol = solve_ivp(rhs, (0.0, np.pi), q0.astype(complex).ravel(), method="DOP853", rtol=rtol,
                    atol=1e-14 * rtol * np.abs(q0).max())
    if not sol.success:
        raise RuntimeError(f"shear-layer integration failed: {sol.message}")
    p, dp = sol.y[:, -1].reshape(2, -1)
    m, dm = np.conj(q0[0]), -np.conj(q0[1])  # q and q' at the top of the ramp
    W = U0 - cph
    norm = k * np.hypot(abs(p), abs(dp) / k) * np.hypot(abs(m), abs(dm) / k) * abs(W) ** 2
    wr = ((p * dm - dp * m) / (W * W)).real / norm
    return wr if np.ndim(s) else float(wr[0])


def shear_layer_growth_rate(k, d, U0, rho0=1.0, P0=2.5, gamma=5.0 / 3.0, two_layers=True, box=1.0,
                            parity=None, n_scan=32, rtol=1e-11):
    """sigma = k s of the fastest stationary mode c_ph = i s, c = sqrt(gamma P0 / rho0); 0 if none.

    P0 = inf gives the incompressible limit.  two_layers: the periodic box of height ``box`` with
    both layers; parity "even" / "odd" (of p about the band centres) picks one of its two modes,
    None the faster (SWIFT's seed, v_y equal at both layers, excites only the odd one).  Otherwise
    one isolated layer.  Roots are bracketed on s = U0 j / n_scan, j = 0 .. n_scan (s <= U0:
    Howard's semicircle bound).
    """
    if not 0.0 < d < 0.25 * box:
        raise ValueError(f"need 0 < d < box/4, got d = {d}")
    c2 = gamma * P0 / rho0
    inv_c2 = 0.0 if np.isinf(c2) else 1.0 / c2
    if not two_layers:
        modes = ["single"]
    else:
        modes = ["even", "odd"] if parity is None else [parity]
    s_grid = U0 * np.arange(n_scan, -1, -1) / n_scan
    best = 0.0
    for mode in modes:
        f_grid = _wronskian(s_grid, k, d, U0, inv_c2, box, mode, rtol)
        change = np.nonzero(np.sign(f_grid[1:]) != np.sign(f_grid[:-1]))[0]
        if change.size:  # top down: the first sign change brackets the fastest mode
            lo, hi = s_grid[change[0] + 1], s_grid[change[0]]
            args = (k, d, U0, inv_c2, box, mode, rtol)
            f_lo, f_hi = _wronskian(lo, *args), _wronskian(hi, *args)
            if np.sign(f_lo) != np.sign(f_hi):
                root = brentq(_wronskian, lo, hi, args=args, xtol=1e-13 * U0, rtol=1e-13)
            else:  # the scan's vectorised integration put the root within round-off of a grid point
                root = lo if abs(f_lo) < abs(f_hi) else hi
            best = max(best, root)
    return float(k * best)


def growth_rate(k, y, U, c, period=1.0, guess=None, return_omega=False, rho=None):
    """max Im omega of the staggered-grid discretisation of the linearised Euler system (module docstring).

    y: increasing periodic nodes in [y0, y0 + period), U: U(y) at the nodes (put kinks on nodes;
    U' is taken constant per cell).  Uniform rho0 drops out (p / rho0 is the variable).  With
    ``rho`` (the density at the nodes) the pressure is uniform, P0, and ``c`` is sqrt(gamma P0),
    the same rho c^2 everywhere: the momentum equations then carry 1 / rho(y),

        omega u = k U u - i U' v + k p / rho,   omega v = k U v - i p' / rho,
        omega p = k U p + gamma P0 (k u - i v')   (dP0/dy = 0, so no v dP0/dy term).

    With a complex ``guess`` for omega, the eigenvalue nearest to it (sparse shift-invert Arnoldi)
    instead of a dense solve for all 3 len(y) eigenvalues.
    """
    y = np.asarray(y, dtype=float)
    U = np.asarray(U, dtype=float)
    n = y.size
    j = np.arange(n)
    jp, jm = (j + 1) % n, (j - 1) % n
    h = np.diff(np.append(y, y[0] + period))  # cell j = [y_j, y_j+1]
    hn = 0.5 * (h + h[jm])  # dual cell around node j
    Uc, dUc = 0.5 * (U + U[jp]), (U[jp] - U) / h
    rho_n = np.ones(n) if rho is None else np.asarray(rho, dtype=float)
    rho_c = 0.5 * (rho_n + rho_n[jp])
    # real form: with v = i w the system is omega q = A q with real A (omega in conjugate pairs);
    # unknowns u_j, p_j at cell centres, w_j at nodes, stored as q = (u, w, p)
    iu, iw, ip = j, n + j, 2 * n + j
    rows, cols, vals = zip(
        (iu, iu, k * Uc), (iu, iw, 0.5 * dUc), (iu, n + jp, 0.5 * dUc), (iu, ip, k / rho_c),  # u
        (iw, iw, k * U), (iw, ip, -1.0 / (hn * rho_n)), (iw, 2 * n + jm, 1.0 / (hn * rho_n)),  # w
        (ip, ip, k * Uc), (ip, iu, np.full(n, c * c * k)), (ip, n + jp, c * c / h), (ip, iw, -c * c / h),  # p
    )
    A = coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(3 * n, 3 * n))
    if guess is None:
        omega = eigvals(A.toarray())
        best = omega[np.argmax(omega.imag)]
    else:
        best = eigs(A.tocsc().astype(complex), k=1, sigma=complex(guess), return_eigenvectors=False)[0]
    return complex(best) if return_omega else float(best.imag)
