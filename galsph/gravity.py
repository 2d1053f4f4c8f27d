"""Self-gravity on the Morton octree of `galsph.tree` (the neighbour-search tree, not a second one).

Softened pair interaction (cubic-spline softening of GADGET-2, support h = max(h_i, h_j), exactly
Newtonian for r >= h):

    a_i = -G sum_j m_j g(r_ij, h) (x_i - x_j),     phi_i = G sum_j m_j p(r_ij, h)     (j != i)

with g = p'(r)/r; p is the potential of a unit mass spread as the cubic-spline kernel W(r, h)
(`kernels.CUBIC`, support radius h), so g(r) r^3 = M(<r)/m.

Nodes carry mass M, centre of mass c, the traceless quadrupole Q_ab = sum m (3 d_a d_b - d^2
delta_ab) about c, their size l (largest side of the particles' bounding box) and the largest
softening inside.  A node accepted for a walk group acts on each particle of it at r = x - c as

    phi = -G [M/r + (r.Q.r)/(2 r^5)],   a = -G M r/r^3 + G [Q r/r^5 - 5 (r.Q.r) r/(2 r^7)].

Periodic cubes use TreePM (Springel 2005): the long-range force on a mesh (`galsph.pm`), the
short-range force, erfc-truncated, from the tree with minimum-image separations; chosen over an
Ewald-corrected tree because the mesh part costs O(N + M log M) for all particles at once and the
truncated walk visits only nodes within RCUT r_s, which is what makes 1e6-particle
cosmological boxes affordable (an Ewald tree walks the whole box for every particle).

Acceptance (per group of <= 48 particles, d = distance from c to the group's bounding box; the
node's box must also lie farther than every softening length from the group's box):
    "bh":        l < theta d                                     (Barnes & Hut 1986)
    "relative":  G M l^2 / d^4 <= alpha |a_old|_min over the group  (GADGET-2 relative criterion)
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from . import tree as treemod
from .pm import default_split, pm_accelerations, short_range_factors, short_range_mean
from .tree import box_gap2, nearest_image

OPENINGS = ("bh", "relative")
SHORT_NODE = 0.5     # TreePM: nodes larger than SHORT_NODE r_s are always opened within r_cut


@njit(cache=True, inline="always")
def softened(r, h):
    """(g, p): a = -G m g r_vec, phi = G m p for the cubic-spline softening of support h."""
    if r >= h:
        rinv = 1.0 / r
        return rinv * rinv * rinv, -rinv
    hinv = 1.0 / h
    u = r * hinv
    h3 = hinv * hinv * hinv
    if u < 0.5:
        g = h3 * (32.0 / 3.0 + u * u * (32.0 * u - 38.4))
        p = hinv * (-2.8 + u * u * (16.0 / 3.0 + u * u * (6.4 * u - 9.6)))
    else:
        g = h3 * (64.0 / 3.0 - 48.0 * u + 38.4 * u * u - 32.0 / 3.0 * u * u * u
                  - 1.0 / 15.0 / (u * u * u))
        p = hinv * (-3.2 + 1.0 / 15.0 / u
                    + u * u * (32.0 / 3.0 + u * (-16.0 + u * (9.6 - 32.0 / 15.0 * u))))
    return g, p


@njit(cache=True)
def node_moments(start, count, first, nchild, lo, hi, pos, mass, soft):
    """Mass, centre of mass, quadrupole (xx, yy, zz, xy, xz, yz), size and max softening per node."""
    n_nodes = start.shape[0]
    M = np.zeros(n_nodes)
    com = np.zeros((n_nodes, 3))
    Q = np.zeros((n_nodes, 6))
    hs = np.zeros(n_nodes)
    size = np.zeros(n_nodes)
    for k in range(n_nodes - 1, -1, -1):        # children have larger indices
        size[k] = max(hi[k, 0] - lo[k, 0], hi[k, 1] - lo[k, 1], hi[k, 2] - lo[k, 2])
        if first[k] < 0:
            m_tot = 0.0
            c = np.zeros(3)
            hm = 0.0
            for i in range(start[k], start[k] + count[k]):
                m_tot += mass[i]
                for a in range(3):
                    c[a] += mass[i] * pos[i, a]
                hm = max(hm, soft[i])
            if m_tot > 0.0:
                c /= m_tot
            for i in range(start[k], start[k] + count[k]):
                _add_quadrupole(Q[k], mass[i], pos[i, 0] - c[0], pos[i, 1] - c[1], pos[i, 2] - c[2])
        else:
            m_tot = 0.0
            c = np.zeros(3)
            hm = 0.0
            for ch in range(first[k], first[k] + nchild[k]):
                m_tot += M[ch]
                for a in range(3):
                    c[a] += M[ch] * com[ch, a]
                hm = max(hm, hs[ch])
            if m_tot > 0.0:
                c /= m_tot
            for ch in range(first[k], first[k] + nchild[k]):   # parallel-axis theorem
                for b in range(6):
                    Q[k, b] += Q[ch, b]
                _add_quadrupole(Q[k], M[ch], com[ch, 0] - c[0], com[ch, 1] - c[1],
                                com[ch, 2] - c[2])
        M[k] = m_tot
        com[k] = c
        hs[k] = hm
    return M, com, Q, hs, size


@njit(cache=True, inline="always")
def _add_quadrupole(q, m, dx, dy, dz):
    d2 = dx * dx + dy * dy + dz * dz
    q[0] += m * (3.0 * dx * dx - d2)
    q[1] += m * (3.0 * dy * dy - d2)
    q[2] += m * (3.0 * dz * dz - d2)
    q[3] += m * 3.0 * dx * dy
    q[4] += m * 3.0 * dx * dz
    q[5] += m * 3.0 * dy * dz


@njit(cache=True, inline="always")
def _point_box_dist2(c, lo, hi, period):
    """Squared distance from point c (its periodic image nearest the box) to the box [lo, hi]."""
    d2 = 0.0
    for a in range(3):
        x = c[a]
        L = period[a]
        if L > 0.0:
            x -= L * np.floor((x - 0.5 * (lo[a] + hi[a])) / L + 0.5)
        if x < lo[a]:
            d2 += (lo[a] - x) ** 2
        elif x > hi[a]:
            d2 += (x - hi[a]) ** 2
    return d2


SHORT_TABLE = 4096   # entries of the tabulated short-range factors over 0 <= r <= r_cut


@njit(cache=True)
def _short_table(x_cut):
    """short_range_factors(x r_s, r_s) at x = x_cut k / SHORT_TABLE, k = 0..SHORT_TABLE+1."""
    t = np.empty((SHORT_TABLE + 2, 2))
    for k in range(SHORT_TABLE + 2):
        t[k, 0], t[k, 1] = short_range_factors(x_cut * k / SHORT_TABLE, 1.0)
    return t


@njit(cache=True, inline="always")
def _short_factors(r, scale, table):
    """Linear interpolation of the table at u = r scale (scale = SHORT_TABLE / r_cut), zero
    beyond r_cut; relative error below 1e-6 with 4096 entries."""
    u = r * scale
    k = int(u)
    if k >= SHORT_TABLE:
        return 0.0, 0.0                     # beyond r_cut: the mesh carries it all
    w = u - k
    return (table[k, 0] + w * (table[k + 1, 0] - table[k, 0]),
            table[k, 1] + w * (table[k + 1, 1] - table[k, 1]))


@njit(cache=True, inline="always")
def _nodes_sum(nodes, n_nodes, xi, yi, zi, M, com, Q, short, period, scale, table):
    """Monopole + quadrupole sum over the accepted nodes: (ax, ay, az, phi) / G; with `short`
    (a compile-time constant at each call site) minimum image and TreePM factors."""
    ax = 0.0
    ay = 0.0
    az = 0.0
    ph = 0.0
    for t in range(n_nodes):
        k = nodes[t]
        dx = xi - com[k, 0]
        dy = yi - com[k, 1]
        dz = zi - com[k, 2]
        if short:
            dx = nearest_image(dx, period[0])
            dy = nearest_image(dy, period[1])
            dz = nearest_image(dz, period[2])
        r2 = dx * dx + dy * dy + dz * dz
        rinv = 1.0 / np.sqrt(r2)
        rinv2 = rinv * rinv
        r3 = rinv * rinv2
        r5 = r3 * rinv2
        q = Q[k]
        qx = q[0] * dx + q[3] * dy + q[4] * dz
        qy = q[3] * dx + q[1] * dy + q[5] * dz
        qz = q[4] * dx + q[5] * dy + q[2] * dz
        rqr = dx * qx + dy * qy + dz * qz
        ff = 1.0
        fp = 1.0
        if short:
            ff, fp = _short_factors(r2 * rinv, scale, table)
        f = (-M[k] * r3 - 2.5 * rqr * r5 * rinv2) * ff
        ax += f * dx + qx * r5 * ff
        ay += f * dy + qy * r5 * ff
        az += f * dz + qz * r5 * ff
        ph -= (M[k] * rinv + 0.5 * rqr * r5) * fp
    return ax, ay, az, ph


@njit(cache=True, inline="always")
def _leaf_open(j0, j1, i, xi, yi, zi, pos, mass, soft):
    """Softened Newtonian sum over particles j0..j1-1 (j != i): (ax, ay, az, phi) / G."""
    ax = 0.0
    ay = 0.0
    az = 0.0
    ph = 0.0
    for j in range(j0, j1):
        if j == i:
            continue
        dx = xi - pos[j, 0]
        dy = yi - pos[j, 1]
        dz = zi - pos[j, 2]
        r = np.sqrt(dx * dx + dy * dy + dz * dz)
        gg, pp = softened(r, max(soft[i], soft[j]))
        ax -= mass[j] * gg * dx
        ay -= mass[j] * gg * dy
        az -= mass[j] * gg * dz
        ph += mass[j] * pp
    return ax, ay, az, ph


@njit(cache=True, inline="always")
def _leaf_short(j0, j1, i, xi, yi, zi, pos, mass, soft, period, r_cut2, scale, table):
    """The same with minimum image, the TreePM short-range factors and the cut at r_cut."""
    ax = 0.0
    ay = 0.0
    az = 0.0
    ph = 0.0
    for j in range(j0, j1):
        if j == i:
            continue
        dx = nearest_image(xi - pos[j, 0], period[0])
        dy = nearest_image(yi - pos[j, 1], period[1])
        dz = nearest_image(zi - pos[j, 2], period[2])
        r2 = dx * dx + dy * dy + dz * dz
        if r2 >= r_cut2:
            continue
        r = np.sqrt(r2)
        gg, pp = softened(r, max(soft[i], soft[j]))
        ff, fp = _short_factors(r, scale, table)
        gg *= ff
        pp *= fp
        ax -= mass[j] * gg * dx
        ay -= mass[j] * gg * dy
        az -= mass[j] * gg * dz
        ph += mass[j] * pp
    return ax, ay, az, ph


@njit(cache=True, parallel=True, fastmath={"reassoc", "contract", "nsz", "arcp"})
def tree_walk(start, count, first, nchild, lo, hi, groups, M, com, Q, hs, size,
              pos, mass, soft, a_old, active, relative, theta, alpha, G, period, r_s, r_cut,
              acc, pot, n_inter):
    """Accelerations and potentials of the active particles of `groups` (one walk per group, see
    the module docstring).  With r_s > 0 (periodic TreePM) only the short-range part is summed:
    minimum-image separations, forces times erfc(r/2r_s) + r/(r_s sqrt(pi)) exp(-r^2/4r_s^2),
    potentials times erfc(r/2r_s), pairs beyond r_cut skipped, and nodes accepted only if smaller
    than SHORT_NODE r_s as well (a multipole cannot follow the truncation factor across a node
    comparable to r_s; with this, a uniform lattice sums to zero by symmetry)."""
    th2 = theta * theta
    short = r_s > 0.0
    r_cut2 = r_cut * r_cut
    table = _short_table(r_cut / r_s if short else 1.0)
    scale = SHORT_TABLE / r_cut if short else 0.0
    for gi in prange(groups.shape[0]):
        g = groups[gi]
        s = start[g]
        e = s + count[g]
        hg = 0.0
        amin = np.inf
        for i in range(s, e):
            hg = max(hg, soft[i])
            if active[i]:
                amin = min(amin, a_old[i])
        glo = lo[g]
        ghi = hi[g]
        nodes = np.empty(256, np.int64)
        leaves = np.empty(64, np.int64)
        n_nodes = 0
        n_leaves = 0
        stack = np.empty(512, np.int64)
        stack[0] = 0
        sp = 1
        while sp > 0:
            sp -= 1
            k = stack[sp]
            if M[k] == 0.0:
                continue
            gap2 = box_gap2(glo, ghi, lo[k], hi[k], period)
            if short and gap2 > r_cut * r_cut:
                continue
            hmax = max(hs[k], hg)
            if gap2 > hmax * hmax:
                d2 = _point_box_dist2(com[k], glo, ghi, period)
                if relative:
                    ok = G * M[k] * size[k] * size[k] <= alpha * amin * d2 * d2
                else:
                    ok = size[k] * size[k] < th2 * d2
                if short and size[k] > SHORT_NODE * r_s:
                    ok = False          # the truncation factor varies too much across the node
                if ok:
                    if n_nodes == nodes.shape[0]:
                        nodes = _grow(nodes)
                    nodes[n_nodes] = k
                    n_nodes += 1
                    continue
            if first[k] < 0:
                if n_leaves == leaves.shape[0]:
                    leaves = _grow(leaves)
                leaves[n_leaves] = k
                n_leaves += 1
                continue
            if sp + nchild[k] > stack.shape[0]:
                stack = _grow(stack)
            for ch in range(first[k], first[k] + nchild[k]):
                stack[sp] = ch
                sp += 1
        for i in range(s, e):
            if not active[i]:
                continue
            xi = pos[i, 0]
            yi = pos[i, 1]
            zi = pos[i, 2]
            if short:
                ax, ay, az, ph = _nodes_sum(nodes, n_nodes, xi, yi, zi, M, com, Q, True, period,
                                            scale, table)
            else:
                ax, ay, az, ph = _nodes_sum(nodes, n_nodes, xi, yi, zi, M, com, Q, False, period,
                                            scale, table)
            n_pp = 0
            for t in range(n_leaves):
                k = leaves[t]
                if short:
                    bx, by, bz, bp = _leaf_short(start[k], start[k] + count[k], i, xi, yi, zi,
                                                 pos, mass, soft, period, r_cut2, scale, table)
                else:
                    bx, by, bz, bp = _leaf_open(start[k], start[k] + count[k], i, xi, yi, zi,
                                                pos, mass, soft)
                ax += bx
                ay += by
                az += bz
                ph += bp
                n_pp += count[k]
            acc[i, 0] = G * ax
            acc[i, 1] = G * ay
            acc[i, 2] = G * az
            pot[i] = G * ph
            n_inter[i] = n_nodes + n_pp


@njit(cache=True)
def _grow(a):
    b = np.empty(2 * a.shape[0], a.dtype)
    b[:a.shape[0]] = a
    return b


@njit(cache=True, parallel=True)
def _direct(pos, mass, soft, targets, G):
    n = targets.shape[0]
    acc = np.zeros((n, 3))
    pot = np.zeros(n)
    for t in prange(n):
        i = targets[t]
        ax = 0.0
        ay = 0.0
        az = 0.0
        ph = 0.0
        for j in range(pos.shape[0]):
            if j == i:
                continue
            dx = pos[i, 0] - pos[j, 0]
            dy = pos[i, 1] - pos[j, 1]
            dz = pos[i, 2] - pos[j, 2]
            r = np.sqrt(dx * dx + dy * dy + dz * dz)
            gg, pp = softened(r, max(soft[i], soft[j]))
            ax -= mass[j] * gg * dx
            ay -= mass[j] * gg * dy
            az -= mass[j] * gg * dz
            ph += mass[j] * pp
        acc[t, 0] = G * ax
        acc[t, 1] = G * ay
        acc[t, 2] = G * az
        pot[t] = G * ph
    return acc, pot


def direct_sum(pos, mass, soft, G=1.0, targets=None):
    """Reference O(N^2) sum with the same softening: (acc, pot) of the `targets` (default all)."""
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    n = len(pos)
    mass = np.ascontiguousarray(np.broadcast_to(np.asarray(mass, dtype=np.float64), (n,)))
    soft = np.ascontiguousarray(np.broadcast_to(np.asarray(soft, dtype=np.float64), (n,)))
    targets = np.arange(n) if targets is None else np.asarray(targets, dtype=np.int64)
    return _direct(pos, mass, soft, targets, G)


def tree_accelerations(tree, pos, mass, soft, *, opening="bh", theta=0.7, err_tol_force=0.005,
                       a_old=None, G=1.0, active=None, out=None, period=None, r_s=0.0,
                       r_cut=0.0):
    """Tree gravity of particles in the tree's (Morton) order: (acc, pot, interactions) of the
    active ones (default all; with `out` = (acc, pot, n) arrays only their active rows are
    written).  With `period` and r_s > 0: the short-range part of TreePM only."""
    if opening not in OPENINGS:
        raise ValueError(f"opening = {opening!r}: must be one of {OPENINGS}")
    n = len(pos)
    active = np.ones(n, np.bool_) if active is None else active
    period = np.zeros(3) if period is None else np.asarray(period, dtype=np.float64)
    M, com, Q, hs, size = node_moments(tree.start, tree.count, tree.first_child, tree.n_child,
                                       tree.lo, tree.hi, pos, mass, soft)
    relative = opening == "relative"
    if relative and a_old is None:              # GADGET: the first force uses the BH criterion
        a_old = np.linalg.norm(tree_accelerations(tree, pos, mass, soft, theta=theta, G=G,
                                                  active=active, period=period, r_s=r_s,
                                                  r_cut=r_cut)[0], axis=1)
    a_mag = np.zeros(n) if a_old is None else np.ascontiguousarray(a_old, dtype=np.float64)
    acc, pot, n_inter = out if out is not None else (np.zeros((n, 3)), np.zeros(n),
                                                     np.zeros(n, np.int64))
    start, count, first, nchild, lo, hi, _, groups = treemod.walk_args(tree, active)
    tree_walk(start, count, first, nchild, lo, hi, groups, M, com, Q, hs, size, pos, mass, soft,
              a_mag, active, relative, theta, err_tol_force, G, period, r_s, r_cut,
              acc, pot, n_inter)
    return acc, pot, n_inter


def periodic_mesh(n_particles):
    """Default PM mesh: the power of two >= N^(1/3) (at least 16)."""
    m = 16
    while m ** 3 < n_particles:
        m *= 2
    return m


class Gravity:
    """Self-gravity of a run: the `[gravity]` settings, softening per particle type."""

    def __init__(self, G, opening="bh", theta=0.7, err_tol_force=0.005, softening=None,
                 box_size=0.0, pm_mesh=0, max_physical=None):
        """softening: support length per type (comoving in comoving runs); max_physical: its
        largest physical value per type (0 or absent: no cap), eps_c(a) = min(eps_c, max / a)."""
        self.G = G
        self.opening = opening
        self.theta = theta
        self.err_tol_force = err_tol_force
        if box_size > 0 and not pm_mesh > 0:
            raise ValueError("periodic gravity needs the TreePM mesh size (pm_mesh > 0)")
        self.box_size = box_size          # > 0: periodic cube, TreePM
        self.pm_mesh = pm_mesh            # fixed for the run, so the force split stays put
        self.by_type = self._per_type(softening)
        cap = self._per_type(max_physical)
        self.max_physical = np.where(cap > 0, cap, np.inf)

    @staticmethod
    def _per_type(values):
        """{gas, dm, stars} -> per particle type 0..5 (gas, dm, disk, bulge, stars, bh)."""
        v = dict(values or {})
        return np.array([v.get("gas", 0.0), v.get("dm", 0.0), v.get("dm", 0.0), v.get("dm", 0.0),
                         v.get("stars", 0.0), v.get("stars", 0.0)])

    def softening(self, ptype, a=1.0):
        """Support length per particle at scale factor a: min(eps_c, eps_phys,max / a)."""
        return np.minimum(self.by_type, self.max_physical / a)[ptype]

    def accelerations(self, parts, tree, active, acc, pot, acc_long=None, scale_factor=1.0,
                      long_range=True):
        """Write the gravitational acceleration and potential of the active particles (comoving:
        g_c and phi_c of the comoving positions); the long-range PM part into acc_long if given,
        else added to acc; long_range=False: the tree's short range only (the integrator's PM
        step keeps the mesh part, `long_range`)."""
        a_old = None
        if self.opening == "relative":
            a_old = acc if acc_long is None else acc + acc_long
            a_old = np.linalg.norm(a_old, axis=1)
            if not np.any(a_old[active]):
                a_old = None                    # first force: BH criterion
        n = np.zeros(parts.n, np.int64)
        L = self.box_size
        period = np.full(3, L) if L > 0 else np.zeros(3)
        mesh = self.pm_mesh
        r_s, r_cut = default_split(L, mesh) if L > 0 else (0.0, 0.0)
        tree_accelerations(tree, parts.pos, parts.mass, self.softening(parts.ptype, scale_factor),
                           opening=self.opening, theta=self.theta,
                           err_tol_force=self.err_tol_force, a_old=a_old, G=self.G,
                           active=active, out=(acc, pot, n), period=period, r_s=r_s,
                           r_cut=r_cut)
        if L > 0 and long_range:          # long range on the mesh, from all particles
            a_long, p_long = pm_accelerations(parts.pos, parts.mass, L, mesh, r_s, self.G)
            ia = np.flatnonzero(active)
            if acc_long is None:
                acc[ia] += a_long[ia]
            else:
                acc_long[ia] = a_long[ia]
            pot[ia] += p_long[ia] + short_range_mean(float(parts.mass.sum()), L, r_s, self.G)

    def long_range(self, parts, acc):
        """The mesh part of every particle: acc[:] = its acceleration; returns its potential
        (with the box mean of the short range, so that tree + mesh is the zero-mean one)."""
        r_s, _ = default_split(self.box_size, self.pm_mesh)
        a_long, p_long = pm_accelerations(parts.pos, parts.mass, self.box_size, self.pm_mesh,
                                          r_s, self.G)
        acc[:] = a_long
        return p_long + short_range_mean(float(parts.mass.sum()), self.box_size, r_s, self.G)

    def potential_energy(self, parts, tree, scale_factor=1.0):
        """W = 1/2 sum_i m_i phi_i over all particles (a full walk; comoving phi_c)."""
        acc = np.zeros((parts.n, 3))
        pot = np.zeros(parts.n)
        self.accelerations(parts, tree, np.ones(parts.n, np.bool_), acc, pot,
                           scale_factor=scale_factor)
        return 0.5 * float(np.sum(parts.mass * pot))

    def timestep(self, ptype, eta, acc, a=1.0):
        """dt = sqrt(2 eta eps / |acc|) with the Plummer-equivalent eps = softening / 2.8
        (physical: acc the physical acceleration, eps = a eps_c)."""
        g = np.linalg.norm(acc, axis=1)
        eps = a * self.softening(ptype, a) / 2.8
        with np.errstate(divide="ignore"):
            return np.sqrt(2.0 * eta * eps / g)


def accelerations(pos, mass, softening, *, theta=0.7, G=1.0, box_size=None, opening="bh",
                  err_tol_force=0.005, pm_mesh=None, return_interactions=False):
    """Softened gravitational accelerations and potentials of a particle set.

    `softening`: spline-kernel support length per particle (or one number); the force is exactly
    Newtonian beyond it.  `box_size` (a number: the side of a periodic cube [0, L)^3) switches on
    periodic forces by TreePM: mesh of `pm_mesh`^3 cells (default `periodic_mesh(N)`) for the
    long range, the tree for r < RCUT r_s, r_s = ASMTH L / pm_mesh; potentials then are those of
    the periodic Green's function with zero mean (uniform neutralising background).
    Returns (acc[N, 3], pot[N]) in the input order (and the interactions per particle if asked)."""
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    n = len(pos)
    mass = np.ascontiguousarray(np.broadcast_to(np.asarray(mass, dtype=np.float64), (n,)))
    soft = np.ascontiguousarray(np.broadcast_to(np.asarray(softening, dtype=np.float64), (n,)))
    period = np.zeros(3)
    r_s = r_cut = 0.0
    if box_size is not None:
        L = float(box_size)
        pos = np.mod(pos, L)
        period[:] = L
        mesh = pm_mesh or periodic_mesh(n)
        r_s, r_cut = default_split(L, mesh)
    order = treemod.sort_order(pos, period)
    p, m, h = pos[order], mass[order], soft[order]
    tree = treemod.build(p, h, period)
    acc_s, pot_s, n_s = tree_accelerations(tree, p, m, h, opening=opening, theta=theta,
                                           err_tol_force=err_tol_force, G=G, period=period,
                                           r_s=r_s, r_cut=r_cut)
    acc = np.empty_like(acc_s)
    pot = np.empty_like(pot_s)
    acc[order] = acc_s
    pot[order] = pot_s
    if box_size is not None:
        a_long, p_long = pm_accelerations(pos, mass, L, mesh, r_s, G)
        acc += a_long
        pot += p_long + short_range_mean(float(mass.sum()), L, r_s, G)
    if return_interactions:
        ni = np.empty_like(n_s)
        ni[order] = n_s
        return acc, pot, ni
    return acc, pot
