"""Sedov-Taylor point explosion in a uniform, cold medium (planar, cylindrical, spherical).

Similarity ansatz with lam = r / R(t), shock radius R = xi0 (E t^2 / rho0)^(1/(d+2)),
shock speed D = dR/dt = 2 R / ((d+2) t):

    v = D f(lam),   rho = rho0 g(lam),   P = rho0 D^2 h(lam).

Inserting this into the radial Euler equations gives, with w = f - lam,

    w g' + g f'            = -(d-1) g f / lam        (mass)
    w f' + h' / g          = (d/2) f                 (momentum)
    w (h' - gamma h g'/g)  = d h                     (entropy)

which are integrated numerically (in ln lam) from the strong-shock jump conditions at lam = 1
inwards.  xi0 then follows from energy conservation.

Energy convention: E is the total energy in all of space with the d-dimensional volume
element dV = S_d r^(d-1) dr, S_1 = 2 (both sides of the plane; E per unit area),
S_2 = 2 pi (E per unit length), S_3 = 4 pi.  Tables that count only the half-space x > 0 in
the planar case (Sedov's alpha_1, Kamm & Timmes' planar E) correspond to E_here = 2 E_table.
"""

from functools import lru_cache

import numpy as np

_LAM_MIN = 1e-8  # inner end of the integration

_SURFACE = {1: 2.0, 2: 2.0 * np.pi, 3: 4.0 * np.pi}


def _check(gamma, dim):
    gamma = float(gamma)
    dim = int(dim)
    if dim not in _SURFACE:
        raise ValueError(f"dim must be 1, 2 or 3, got {dim}")
    if not gamma > 1.0:
        raise ValueError(f"gamma must be > 1, got {gamma}")
    return gamma, dim


def _rhs(s, y, gamma, dim):
    """d/d(ln lam) of (f, ln g, h): the linear system in the module docstring solved for f', g', h'.

    Written with 1/c^2 = g / (gamma h), which underflows harmlessly to 0 where g -> 0.
    """
    lam = np.exp(s)
    f, lng, h = y
    w = f - lam
    inv_c2 = np.exp(lng) / (gamma * h)
    geo = (dim - 1) * f / lam
    df = (0.5 * dim * f * w * inv_c2 - dim / gamma + geo) / (w * w * inv_c2 - 1.0)
    dlng = -(geo + df) / w
    dh = dim * h / w + gamma * h * dlng
    return [lam * df, lam * dlng, lam * dh]


@lru_cache(maxsize=64)
def _similarity(gamma, dim):
    """Dense solution of the similarity ODEs from the shock (lam = 1) inwards, plus the core cut.

    Towards the centre the solution approaches f = lam/gamma, h = const,
    g ~ lam^(d/(gamma-1)), but inward integration is unstable there (a spurious mode grows
    like a negative power of lam).  We integrate until that mode blows up, then cut at the
    lam where |gamma f/lam - 1| is smallest and use the power-law core below it.
    """
    y0 = [2.0 / (gamma + 1.0), np.log((gamma + 1.0) / (gamma - 1.0)), 2.0 / (gamma + 1.0)]
    level = min(0.1, 0.5 * (gamma - 1.0))

    def blow_up(s, y, *args):
        return abs(gamma * y[0] / np.exp(s) - 1.0) - level

    blow_up.terminal = True
    blow_up.direction = 1.0
    from scipy.integrate import solve_ivp   # here: every run imports galsph.exact, few need scipy
    sol = solve_ivp(_rhs, (0.0, np.log(_LAM_MIN)), y0, args=(gamma, dim), method="DOP853",
                    rtol=1e-12, atol=1e-14, dense_output=True, events=blow_up)
    if sol.status < 0 and sol.t[-1] > np.log(0.1):
        raise RuntimeError(f"Sedov similarity integration failed: {sol.message}")
    s_grid = np.linspace(sol.t[-1], np.log(0.5), 4001)
    dev = np.abs(gamma * sol.sol(s_grid)[0] / np.exp(s_grid) - 1.0)
    s_cut = s_grid[np.argmin(dev)]
    return sol, s_cut, sol.sol(s_cut)


def _fgh(lam, gamma, dim):
    """Similarity functions f, g, h at 0 <= lam <= 1 (core: f ~ lam, g ~ lam^(d/(gamma-1)), h = const)."""
    sol, s_cut, (f_c, lng_c, h_c) = _similarity(gamma, dim)
    lam = np.asarray(lam, dtype=float)
    with np.errstate(divide="ignore"):
        s = np.log(lam)
    core = s < s_cut
    f, lng, h = sol.sol(np.clip(s, s_cut, 0.0).ravel())
    f, lng, h = (a.reshape(lam.shape) for a in (f, lng, h))
    ds = s[core] - s_cut
    f[core] = f_c * np.exp(ds)
    lng[core] = lng_c + dim / (gamma - 1.0) * ds
    h[core] = h_c
    return f, np.exp(lng), h


@lru_cache(maxsize=64)
def sedov_xi0(gamma, dim):
    """xi0 from E = S_d rho0 R^d D^2 int_0^1 (g f^2 / 2 + h / (gamma-1)) lam^(d-1) dlam, i.e.

    xi0 = (S_d (2/(d+2))^2 I)^(-1/(d+2)) with I the integral above.
    """
    gamma, dim = _check(gamma, dim)
    sol, s_cut, (f_c, lng_c, h_c) = _similarity(gamma, dim)
    # ODE part: Simpson in s = ln lam, where lam^(d-1) dlam = lam^d ds
    s = np.linspace(s_cut, 0.0, 8001)
    lam = np.exp(s)
    f, g, h = _fgh(lam, gamma, dim)
    integral = _simpson((0.5 * g * f * f + h / (gamma - 1.0)) * lam ** dim, s)
    # power-law core, integrated analytically
    lam_c, g_c, k = np.exp(s_cut), np.exp(lng_c), dim / (gamma - 1.0)
    integral += 0.5 * g_c * f_c ** 2 * lam_c ** dim / (k + 2.0 + dim) + h_c / (gamma - 1.0) * lam_c ** dim / dim
    alpha = 2.0 / (dim + 2.0)
    return float((_SURFACE[dim] * alpha ** 2 * integral) ** (-1.0 / (dim + 2.0)))


def _simpson(y, x):
    """Composite Simpson rule on an odd number of equally spaced points."""
    dx = x[1] - x[0]
    return dx / 3.0 * (y[0] + y[-1] + 4.0 * y[1:-1:2].sum() + 2.0 * y[2:-1:2].sum())


def shock_radius(E, rho0, t, gamma, dim):
    """R(t) = xi0 (E t^2 / rho0)^(1/(d+2))."""
    return sedov_xi0(gamma, dim) * (E * t * t / rho0) ** (1.0 / (dim + 2.0))


def sedov_profile(r, t, E, rho0, gamma, dim):
    """rho = rho0 g, v = D f, P = rho0 D^2 h at lam = |r| / R(t); ambient (rho0, P = 0, v = 0) outside.

    ``r`` is the distance from the explosion centre (|x| in 1D); ``v`` is the radial
    (outward) velocity.  Returns a dict of arrays ``rho``, ``P``, ``v``, ``u = P/((gamma-1) rho)``.
    """
    gamma, dim = _check(gamma, dim)
    if not t > 0.0:
        raise ValueError("sedov_profile needs t > 0")
    r = np.abs(np.asarray(r, dtype=float))
    R = shock_radius(E, rho0, t, gamma, dim)
    D = 2.0 * R / ((dim + 2.0) * t)
    lam = r / R
    inside = lam <= 1.0
    f, g, h = _fgh(np.where(inside, lam, 1.0), gamma, dim)
    rho = np.where(inside, rho0 * g, rho0)
    v = np.where(inside, D * f, 0.0)
    P = np.where(inside, rho0 * D * D * h, 0.0)
    with np.errstate(divide="ignore"):  # u -> infinity at the centre, where rho -> 0
        u = P / ((gamma - 1.0) * rho)
    return {"rho": rho, "P": P, "v": v, "u": u}
