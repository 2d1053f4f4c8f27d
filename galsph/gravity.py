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

Acceptance (per walk group of the tree, <= 48 particles, d = distance from c to the group's
bounding box; the node's box must also lie farther than every softening length from the group's
box):
    "bh":        l < theta d                                     (Barnes & Hut 1986)
    "relative":  G M l^2 / d^4 <= alpha |a_old|_min over the group  (GADGET-2 relative criterion)
The groups of a super-group (a node of <= SUPER_SIZE particles) share the top of their walks: the
nodes accepted for the super-group's box are accepted for each box inside it.  With open
boundaries the sums over accepted nodes and over particles beyond every softening run in float32
on positions relative to the box centre of the group (of the super-group for its shared nodes),
as SWIFT's gravity does; the softened pairs and TreePM's short range in float64.  (float32 r^-7
overflows below r ~ 3e-6 length units: softenings are far larger in any unit system used.)
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from . import tree as treemod
from .kernels import FASTMATH
from .pm import default_split, pm_accelerations, short_range_factors, short_range_mean
from .threads import n_workers, take, work_counter
from .tree import nearest_image

OPENINGS = ("bh", "relative")
SUPER_SIZE = 384     # particles of a super-group at most: its walk is shared by its groups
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


ONE32, HALF32, FIVE_HALVES32 = np.float32(1.0), np.float32(0.5), np.float32(2.5)


@njit(cache=True, inline="always")
def _fill_nodes(b, nodes, M, com, Q, cx, cy, cz):
    """Rows M, c - (cx, cy, cz) (3), Q (6) of the listed nodes: column t for nodes[t]."""
    for t in range(nodes.shape[0]):
        k = nodes[t]
        b[0, t] = M[k]
        b[1, t] = com[k, 0] - cx
        b[2, t] = com[k, 1] - cy
        b[3, t] = com[k, 2] - cz
        for a in range(6):
            b[4 + a, t] = Q[k, a]


@njit(cache=True, inline="always")
def _node_rows(nodes, M, com, Q, short, cx, cy, cz):
    """(float64 rows with absolute positions, float32 rows relative to (cx, cy, cz)) of the
    listed nodes: the first for TreePM's short range, the second for open boundaries (the other
    one empty)."""
    if short:
        b = np.empty((10, nodes.shape[0]))
        _fill_nodes(b, nodes, M, com, Q, 0.0, 0.0, 0.0)
        return b, np.empty((10, 0), np.float32)
    b32 = np.empty((10, nodes.shape[0]), np.float32)
    _fill_nodes(b32, nodes, M, com, Q, cx, cy, cz)
    return np.empty((10, 0)), b32


@njit(cache=True, inline="always")
def _n_particles(leaves, count):
    n = 0
    for t in range(leaves.shape[0]):
        n += count[leaves[t]]
    return n


@njit(cache=True, inline="always")
def _fill_particles(b, idx, leaves, start, count, pos, mass, soft, cx, cy, cz):
    """Rows x - (cx, cy, cz) (3), m and, if b has a fifth, h of the listed leaves' particles, and
    their indices."""
    n = 0
    for t in range(leaves.shape[0]):
        k = leaves[t]
        for j in range(start[k], start[k] + count[k]):
            b[0, n] = pos[j, 0] - cx
            b[1, n] = pos[j, 1] - cy
            b[2, n] = pos[j, 2] - cz
            b[3, n] = mass[j]
            if b.shape[0] > 4:
                b[4, n] = soft[j]
            idx[n] = j
            n += 1


@njit(cache=True, inline="always")
def _nodes_sum(b, x, y, z):
    """Monopole + quadrupole sum over the nodes of float32 rows `b` (positions relative to a
    centre, as x, y, z): (ax, ay, az, phi) / G in float32."""
    ax = np.float32(0.0)
    ay = np.float32(0.0)
    az = np.float32(0.0)
    ph = np.float32(0.0)
    for t in range(b.shape[1]):
        dx = x - b[1, t]
        dy = y - b[2, t]
        dz = z - b[3, t]
        rinv = ONE32 / np.sqrt(dx * dx + dy * dy + dz * dz)
        rinv2 = rinv * rinv
        r3 = rinv * rinv2
        r5 = r3 * rinv2
        qx = b[4, t] * dx + b[7, t] * dy + b[8, t] * dz
        qy = b[7, t] * dx + b[5, t] * dy + b[9, t] * dz
        qz = b[8, t] * dx + b[9, t] * dy + b[6, t] * dz
        rqr = dx * qx + dy * qy + dz * qz
        f = -b[0, t] * r3 - FIVE_HALVES32 * rqr * r5 * rinv2
        ax += f * dx + qx * r5
        ay += f * dy + qy * r5
        az += f * dz + qz * r5
        ph -= b[0, t] * rinv + HALF32 * rqr * r5
    return ax, ay, az, ph


@njit(cache=True, inline="always")
def _far_sum(b, x, y, z):
    """Newtonian sum over particles beyond every softening (float32 rows x, y, z, m)."""
    ax = np.float32(0.0)
    ay = np.float32(0.0)
    az = np.float32(0.0)
    ph = np.float32(0.0)
    for t in range(b.shape[1]):
        dx = x - b[0, t]
        dy = y - b[1, t]
        dz = z - b[2, t]
        rinv = ONE32 / np.sqrt(dx * dx + dy * dy + dz * dz)
        mr = b[3, t] * rinv
        mr3 = mr * rinv * rinv
        ax -= mr3 * dx
        ay -= mr3 * dy
        az -= mr3 * dz
        ph -= mr
    return ax, ay, az, ph


@njit(cache=True, inline="always")
def _near_sum(b, idx, i, x, y, z, h):
    """Softened sum over particles that may lie within a softening (float64 rows x, y, z, m, h;
    j != i)."""
    ax = 0.0
    ay = 0.0
    az = 0.0
    ph = 0.0
    for t in range(b.shape[1]):
        if idx[t] == i:
            continue
        dx = x - b[0, t]
        dy = y - b[1, t]
        dz = z - b[2, t]
        gg, pp = softened(np.sqrt(dx * dx + dy * dy + dz * dz), max(h, b[4, t]))
        ax -= b[3, t] * gg * dx
        ay -= b[3, t] * gg * dy
        az -= b[3, t] * gg * dz
        ph += b[3, t] * pp
    return ax, ay, az, ph


@njit(cache=True, inline="always")
def _nodes_short(b, x, y, z, period, scale, table):
    """Monopole + quadrupole sum (float64 rows, absolute positions) with minimum image and the
    TreePM short-range factors."""
    ax = 0.0
    ay = 0.0
    az = 0.0
    ph = 0.0
    for t in range(b.shape[1]):
        dx = nearest_image(x - b[1, t], period[0])
        dy = nearest_image(y - b[2, t], period[1])
        dz = nearest_image(z - b[3, t], period[2])
        r2 = dx * dx + dy * dy + dz * dz
        rinv = 1.0 / np.sqrt(r2)
        rinv2 = rinv * rinv
        r3 = rinv * rinv2
        r5 = r3 * rinv2
        qx = b[4, t] * dx + b[7, t] * dy + b[8, t] * dz
        qy = b[7, t] * dx + b[5, t] * dy + b[9, t] * dz
        qz = b[8, t] * dx + b[9, t] * dy + b[6, t] * dz
        rqr = dx * qx + dy * qy + dz * qz
        ff, fp = _short_factors(r2 * rinv, scale, table)
        f = (-b[0, t] * r3 - 2.5 * rqr * r5 * rinv2) * ff
        ax += f * dx + qx * r5 * ff
        ay += f * dy + qy * r5 * ff
        az += f * dz + qz * r5 * ff
        ph -= (b[0, t] * rinv + 0.5 * rqr * r5) * fp
    return ax, ay, az, ph


@njit(cache=True, inline="always")
def _particles_short(b, idx, i, x, y, z, h, period, r_cut2, scale, table):
    """Softened sum with minimum image, the TreePM short-range factors and the cut at r_cut."""
    ax = 0.0
    ay = 0.0
    az = 0.0
    ph = 0.0
    for t in range(b.shape[1]):
        if idx[t] == i:
            continue
        dx = nearest_image(x - b[0, t], period[0])
        dy = nearest_image(y - b[1, t], period[1])
        dz = nearest_image(z - b[2, t], period[2])
        r2 = dx * dx + dy * dy + dz * dz
        if r2 >= r_cut2:
            continue
        r = np.sqrt(r2)
        gg, pp = softened(r, max(h, b[4, t]))
        ff, fp = _short_factors(r, scale, table)
        gg *= ff
        pp *= fp
        ax -= b[3, t] * gg * dx
        ay -= b[3, t] * gg * dy
        az -= b[3, t] * gg * dz
        ph += b[3, t] * pp
    return ax, ay, az, ph


@njit(cache=True, parallel=True)
def walk_nodes(lo, hi, com, size, hs, M):
    """The nodes as the walk reads them, one row each: box centre (3), half sides (3), centre of
    mass (3), size^2, largest softening, mass."""
    W = np.empty((M.shape[0], 12))
    for k in prange(M.shape[0]):
        for a in range(3):
            W[k, a] = 0.5 * (lo[k, a] + hi[k, a])
            W[k, 3 + a] = 0.5 * (hi[k, a] - lo[k, a])
            W[k, 6 + a] = com[k, a]
        W[k, 9] = size[k] * size[k]
        W[k, 10] = hs[k]
        W[k, 11] = M[k]
    return W


@njit(cache=True, inline="always")
def _test(W, k, g, hg, amin, relative, th2, alpha, G, period, short_max2, r_cut2):
    """Node k seen from the box of node g: (live, accepted, beyond every softening, d_max^2),
    d_max the largest distance from k's centre of mass to g's box; separations are the minimum
    image min(dc, |dc - L|) on axes of period L > 0."""
    gap2 = 0.0                              # g's box to k's box
    d2 = 0.0                                # g's box to k's centre of mass
    dmax2 = 0.0
    for a in range(3):
        L = period[a]
        dc = abs(W[k, a] - W[g, a])
        dc = min(dc, abs(dc - L))
        gap2 += max(dc - W[k, 3 + a] - W[g, 3 + a], 0.0) ** 2
        dm = abs(W[k, 6 + a] - W[g, a])
        dm = min(dm, abs(dm - L))
        d2 += max(dm - W[g, 3 + a], 0.0) ** 2
        dmax2 += (dm + W[g, 3 + a]) ** 2
    live = (W[k, 11] != 0.0) & (gap2 <= r_cut2)
    hmax = max(W[k, 10], hg)
    beyond = gap2 > hmax * hmax
    if relative:
        ok = G * W[k, 11] * W[k, 9] <= alpha * amin * d2 * d2
    else:
        ok = W[k, 9] < th2 * d2
    ok = live & beyond & ok & (W[k, 9] <= short_max2)
    return live, ok, beyond, dmax2


@njit(cache=True, inline="always")
def _room(a, n, need):
    """a, grown if fewer than `need` entries are free after the first n."""
    while n + need > a.shape[0]:
        a = _grow(a)
    return a


@njit(cache=True, inline="always")
def _walk_super(first, nchild, W, s, hg, amin, amax, relative, th2, alpha, G, period,
                short_max2, r_cut2):
    """The walk of super-group s (a node holding one or more walk groups): the nodes accepted for
    its whole box (so for each group inside it) and the frontier, the nodes it does not accept
    that its groups walk on from: leaves, and nodes small enough to pass the size test at the
    farthest point of the box (size^2 < theta^2 d_max^2, or G M l^2 <= alpha a_max d_max^4, and
    for TreePM size <= SHORT_NODE r_s), which some group inside might accept.  Every other node
    is opened here for all its groups at once."""
    nodes = np.empty(256, np.int64)
    front = np.empty(64, np.int64)
    stack = np.empty(64, np.int64)
    n_nodes = 0
    n_front = 0
    stack[0] = 0
    sp = 1
    if first[0] < 0:                        # the root is a leaf
        front[0] = 0
        return nodes, 0, front, 1
    while sp > 0:
        sp -= 1
        c0 = first[stack[sp]]
        c1 = c0 + nchild[stack[sp]]
        nodes = _room(nodes, n_nodes, c1 - c0)
        front = _room(front, n_front, c1 - c0)
        stack = _room(stack, sp, c1 - c0)
        for k in range(c0, c1):
            live, ok, _, dmax2 = _test(W, k, s, hg, amin, relative, th2, alpha, G, period,
                                       short_max2, r_cut2)
            if relative:
                hope = G * W[k, 11] * W[k, 9] <= alpha * amax * dmax2 * dmax2
            else:
                hope = W[k, 9] < th2 * dmax2
            hope &= W[k, 9] <= short_max2
            leaf = first[k] < 0
            rest = live & (not ok)
            nodes[n_nodes] = k
            n_nodes += ok
            front[n_front] = k
            n_front += rest & (leaf | hope)
            stack[sp] = k
            sp += rest & (not leaf) & (not hope)
    return nodes, n_nodes, front, n_front


@njit(cache=True, inline="always")
def _walk_group(first, nchild, W, g, hg, amin, relative, th2, alpha, G, period, short,
                short_max2, r_cut2, seeds):
    """The walk of group g from the nodes `seeds` (its super-group's frontier): the accepted
    nodes, the leaves beyond every softening of theirs and the group's (open boundaries only)
    and the other leaves it reaches, each as (array, count).  Nodes are classified and appended
    without branches (each list gets every node, its count grows by the test)."""
    n_seeds = seeds.shape[0]
    nodes = np.empty(max(256, n_seeds), np.int64)
    far = np.empty(max(64, n_seeds), np.int64)
    near = np.empty(max(64, n_seeds), np.int64)
    stack = np.empty(max(64, n_seeds), np.int64)
    n_nodes = 0
    n_far = 0
    n_near = 0
    sp = 0
    c0 = 0
    c1 = n_seeds
    parent = -1                             # the seeds first, then the children of opened nodes
    while True:
        for c in range(c0, c1):
            k = seeds[c] if parent < 0 else c
            live, ok, beyond, _ = _test(W, k, g, hg, amin, relative, th2, alpha, G, period,
                                        short_max2, r_cut2)
            leaf = first[k] < 0
            rest = live & (not ok)          # opened, or summed particle by particle
            is_far = rest & leaf & beyond & (not short)
            nodes[n_nodes] = k
            n_nodes += ok
            far[n_far] = k
            n_far += is_far
            near[n_near] = k
            n_near += rest & leaf & (not is_far)
            stack[sp] = k
            sp += rest & (not leaf)
        if sp == 0:
            break
        sp -= 1
        parent = stack[sp]
        c0 = first[parent]
        c1 = c0 + nchild[parent]
        nodes = _room(nodes, n_nodes, c1 - c0)
        far = _room(far, n_far, c1 - c0)
        near = _room(near, n_near, c1 - c0)
        stack = _room(stack, sp, c1 - c0)
    return nodes, n_nodes, far, n_far, near, n_near


@njit(cache=True, inline="always")
def _group_limits(s, e, soft, a_old, active):
    """Largest softening, smallest and largest |a_old| of the active particles in s..e-1."""
    hg = 0.0
    amin = np.inf
    amax = 0.0
    for i in range(s, e):
        hg = max(hg, soft[i])
        if active[i]:
            amin = min(amin, a_old[i])
            amax = max(amax, a_old[i])
    return hg, amin, amax


@njit(cache=True, parallel=True, error_model="numpy", fastmath=FASTMATH)
def tree_walk(start, count, first, nchild, W, supers, group_lo, group_hi, groups, n_threads,
              M, com, Q, pos, mass, soft, a_old, active, relative, theta, alpha, G, period, r_s,
              r_cut, acc, pot, n_inter):
    """Accelerations and potentials of the active particles of `groups` (one walk per group, see
    the module docstring), walked per super-group: supers[si] holds groups[group_lo[si]:
    group_hi[si]], and the nodes accepted for its box are shared by them.  With r_s > 0
    (periodic TreePM) only the short-range part is summed: minimum-image separations, forces
    times erfc(r/2r_s) + r/(r_s sqrt(pi)) exp(-r^2/4r_s^2), potentials times erfc(r/2r_s), pairs
    beyond r_cut skipped, and nodes accepted only if smaller than SHORT_NODE r_s as well (a
    multipole cannot follow the truncation factor across a node comparable to r_s; with this,
    a uniform lattice sums to zero by symmetry).  The accepted nodes and the particles of the
    opened leaves are copied into contiguous rows, so that the sums over them vectorise: open
    boundaries in float32 relative to the box centre of the (super-)group, with the leaves
    beyond every softening apart (no softening branch); TreePM in float64."""
    th2 = theta * theta
    short = r_s > 0.0
    r_cut2 = r_cut * r_cut if short else np.inf
    short_max2 = (SHORT_NODE * r_s) ** 2 if short else np.inf
    table = _short_table(r_cut / r_s if short else 1.0)
    scale = SHORT_TABLE / r_cut if short else 0.0
    counter = work_counter()
    for worker in prange(n_threads):    # each thread takes the next super-group (threads.py)
        while True:
            si = take(counter)
            if si >= supers.shape[0]:
                break
            sg = supers[si]
            hs_, amin_s, amax_s = _group_limits(start[sg], start[sg] + count[sg], soft, a_old,
                                                active)
            shared, n_shared, front, n_front = _walk_super(first, nchild, W, sg, hs_, amin_s,
                                                           amax_s, relative, th2, alpha, G,
                                                           period, short_max2, r_cut2)
            sx = W[sg, 0]
            sy = W[sg, 1]
            sz = W[sg, 2]
            bs, bs32 = _node_rows(shared[:n_shared], M, com, Q, short, sx, sy, sz)
            for gi in range(group_lo[si], group_hi[si]):
                g = groups[gi]
                s = start[g]
                e = s + count[g]
                hg, amin, _ = _group_limits(s, e, soft, a_old, active)
                nodes, n_nodes, far, n_far, near, n_near = _walk_group(
                    first, nchild, W, g, hg, amin, relative, th2, alpha, G, period, short,
                    short_max2, r_cut2, front[:n_front])
                cx = W[g, 0]
                cy = W[g, 1]
                cz = W[g, 2]
                bn, bn32 = _node_rows(nodes[:n_nodes], M, com, Q, short, cx, cy, cz)
                nf = _n_particles(far[:n_far], count)
                bf = np.empty((4, nf), np.float32)
                jf = np.empty(nf, np.int64)
                _fill_particles(bf, jf, far[:n_far], start, count, pos, mass, soft, cx, cy, cz)
                nq = _n_particles(near[:n_near], count)
                bq = np.empty((5, nq))
                jq = np.empty(nq, np.int64)
                _fill_particles(bq, jq, near[:n_near], start, count, pos, mass, soft, 0.0, 0.0, 0.0)
                for i in range(s, e):
                    if not active[i]:
                        continue
                    xi = pos[i, 0]
                    yi = pos[i, 1]
                    zi = pos[i, 2]
                    if short:
                        ax, ay, az, ph = _nodes_short(bs, xi, yi, zi, period, scale, table)
                        bx, by, bz, bp = _nodes_short(bn, xi, yi, zi, period, scale, table)
                        fx, fy, fz, fp = _particles_short(bq, jq, i, xi, yi, zi, soft[i], period,
                                                          r_cut2, scale, table)
                    else:
                        ax, ay, az, ph = _nodes_sum(bs32, np.float32(xi - sx), np.float32(yi - sy),
                                                    np.float32(zi - sz))
                        xr = np.float32(xi - cx)
                        yr = np.float32(yi - cy)
                        zr = np.float32(zi - cz)
                        bx, by, bz, bp = _nodes_sum(bn32, xr, yr, zr)
                        cx_, cy_, cz_, cp_ = _far_sum(bf, xr, yr, zr)
                        fx, fy, fz, fp = _near_sum(bq, jq, i, xi, yi, zi, soft[i])
                        fx += cx_
                        fy += cy_
                        fz += cz_
                        fp += cp_
                    acc[i, 0] = G * (ax + bx + fx)
                    acc[i, 1] = G * (ay + by + fy)
                    acc[i, 2] = G * (az + bz + fz)
                    pot[i] = G * (ph + bp + fp)
                    n_inter[i] = n_shared + n_nodes + nf + nq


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
    W = walk_nodes(tree.lo, tree.hi, com, size, hs, M)
    supers, group_lo, group_hi, groups = treemod.super_groups(tree, active, SUPER_SIZE)
    tree_walk(tree.start, tree.count, tree.first_child, tree.n_child, W, supers, group_lo,
              group_hi, groups, n_workers(supers.shape[0]), M, com, Q, pos, mass, soft, a_mag,
              active, relative, theta, err_tol_force, G, period, r_s, r_cut, acc, pot, n_inter)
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
