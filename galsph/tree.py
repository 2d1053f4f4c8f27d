"""Octree on Morton-sorted particles: build, node bounds, neighbour candidates (open or periodic).

Particles are sorted by a 63-bit Morton key (21 bits per axis) so that every node covers a
contiguous index range [start, start + count).  Children of a node are stored contiguously
(breadth-first), so a parent always has a smaller index than its children and bottom-up passes
run over the nodes in reverse order.  Leaves hold at most `leaf_size` particles.

Neighbour search works per group (a node of up to ~48 particles): one walk collects the index
ranges of all leaves whose bounding box lies within a search radius of the group's box and copies
their particles into a contiguous buffer with the box of each leaf (small neighbouring leaves
share one); each particle of the group then skips the boxes out of its own reach and scans the
others.  The groups inside a super-group (a larger node, `super_groups`) can share one walk
(`ranges_within`) or one buffer (`group_boxes`).  `period[k] > 0` makes axis k periodic with
that length (minimum image); 0 means open.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit, prange

MAX_LEVEL = 21
# the `symmetric` flag of collect_candidates as numpy bools: a literal True or False would make
# numba compile it (and gather_ranges) once for each, ~5 s of a cold start
SYMMETRIC, NOT_SYMMETRIC = np.bool_(True), np.bool_(False)
BOX_SIZE = 16                # candidates per pruning box at most (a leaf holds up to leaf_size)


class Tree(NamedTuple):
    start: np.ndarray       # int64[M] first particle of node
    count: np.ndarray       # int64[M] number of particles
    first_child: np.ndarray  # int64[M] index of first child, -1 for leaves
    n_child: np.ndarray     # int64[M]
    lo: np.ndarray          # float64[M,3] bounding box of the particles
    hi: np.ndarray          # float64[M,3]
    hmax: np.ndarray        # float64[M] largest support radius in the node
    leaves: np.ndarray      # int64[L] leaf node indices in Morton order
    groups: np.ndarray      # int64[G] walk groups: the largest nodes with <= group_size particles


@njit(cache=True, inline="always")
def _spread_bits(v):
    """Insert two zero bits between each of the lowest 21 bits of v."""
    v &= np.uint64(0x1FFFFF)
    v = (v | (v << np.uint64(32))) & np.uint64(0x1F00000000FFFF)
    v = (v | (v << np.uint64(16))) & np.uint64(0x1F0000FF0000FF)
    v = (v | (v << np.uint64(8))) & np.uint64(0x100F00F00F00F00F)
    v = (v | (v << np.uint64(4))) & np.uint64(0x10C30C30C30C30C3)
    v = (v | (v << np.uint64(2))) & np.uint64(0x1249249249249249)
    return v


@njit(cache=True, parallel=True)
def morton_keys(pos, lo, size):
    """key = interleave(floor(2^21 (x - lo)/size)) for each axis (x, y, z)."""
    n = pos.shape[0]
    keys = np.empty(n, dtype=np.uint64)
    scale = (1 << MAX_LEVEL) / size
    top = (1 << MAX_LEVEL) - 1
    for i in prange(n):
        k = np.uint64(0)
        for d in range(3):
            c = int((pos[i, d] - lo[d]) * scale)
            c = min(max(c, 0), top)
            k |= _spread_bits(np.uint64(c)) << np.uint64(2 - d)
        keys[i] = k
    return keys


@njit(cache=True, parallel=True)
def wrap_periodic(pos, period):
    """x = x mod L in [0, L) on the periodic axes (L > 0), in place."""
    for i in prange(pos.shape[0]):
        for k in range(3):
            L = period[k]
            if L > 0.0:
                x = pos[i, k] % L
                if x >= L:                  # -tiny % L rounds to L
                    x -= L
                pos[i, k] = x


def sort_order(pos: np.ndarray, period: np.ndarray) -> np.ndarray:
    """Stable Morton-order permutation of the particles (deterministic, thread-independent)."""
    lo, size = _root_cube(pos, period)
    keys = morton_keys(pos, lo, size)
    return np.argsort(keys, kind="stable")


@njit(cache=True)
def bounding_box(pos):
    """(lo, hi): per-axis minimum and maximum of the positions."""
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for i in range(pos.shape[0]):
        for d in range(3):
            lo[d] = min(lo[d], pos[i, d])
            hi[d] = max(hi[d], pos[i, d])
    return lo, hi


def _root_cube(pos, period):
    lo, hi = bounding_box(pos)
    for k in range(3):
        if period[k] > 0:
            lo[k], hi[k] = 0.0, period[k]
    size = float(np.max(hi - lo)) * (1.0 + 1e-12)
    if size <= 0.0:
        size = 1.0
    return lo, size


@njit(cache=True)
def _build_nodes(keys, leaf_size, cap):
    start = np.empty(cap, np.int64)
    count = np.empty(cap, np.int64)
    first = np.full(cap, -1, np.int64)
    nchild = np.zeros(cap, np.int64)
    level = np.empty(cap, np.int64)
    n = keys.shape[0]
    start[0] = 0
    count[0] = n
    level[0] = 0
    nnodes = 1
    k = 0
    while k < nnodes:
        if count[k] > leaf_size and level[k] < MAX_LEVEL:
            shift = np.uint64(3 * (MAX_LEVEL - 1 - level[k]))
            s = start[k]
            e = s + count[k]
            first[k] = nnodes
            i = s
            while i < e:
                octant = (keys[i] >> shift) & np.uint64(7)
                # end of this octant: binary search for the first key with a larger octant
                a = i
                b = e
                while b - a > 1:
                    m = (a + b) // 2
                    if ((keys[m] >> shift) & np.uint64(7)) == octant:
                        a = m
                    else:
                        b = m
                if nnodes >= cap:
                    return start, count, first, nchild, -1
                start[nnodes] = i
                count[nnodes] = b - i
                level[nnodes] = level[k] + 1
                nnodes += 1
                nchild[k] += 1
                i = b
        k += 1
    return start, count, first, nchild, nnodes


@njit(cache=True)
def _refit_hmax(start, count, first, nchild, h, hmax):
    for k in range(start.shape[0] - 1, -1, -1):
        if first[k] < 0:
            hm = 0.0
            for i in range(start[k], start[k] + count[k]):
                hm = max(hm, h[i])
            hmax[k] = hm
        else:
            hm = 0.0
            for c in range(first[k], first[k] + nchild[k]):
                hm = max(hm, hmax[c])
            hmax[k] = hm


def build(pos: np.ndarray, h: np.ndarray, period: np.ndarray, leaf_size: int = 16,
          group_size: int = 48) -> Tree:
    """Octree over particles that are already in Morton order (see `sort_order`).

    Small leaves give tight boxes to prune candidates per particle; neighbour walks are done
    once per group of up to `group_size` particles, which share the candidate list."""
    lo, size = _root_cube(pos, period)
    keys = morton_keys(pos, lo, size)
    n = pos.shape[0]
    cap = max(64, 4 * (n // max(leaf_size, 1)) + 64)
    while True:
        start, count, first, nchild, nnodes = _build_nodes(keys, leaf_size, cap)
        if nnodes > 0:
            break
        cap *= 2
    start, count, first, nchild = (a[:nnodes].copy() for a in (start, count, first, nchild))
    blo = np.empty((nnodes, 3))
    bhi = np.empty((nnodes, 3))
    hmax = np.empty(nnodes)
    leaves = np.nonzero(first < 0)[0].astype(np.int64)
    leaves = leaves[np.argsort(start[leaves], kind="stable")]
    _leaf_bounds(leaves, start, count, pos, h, blo, bhi, hmax)
    _internal_bounds(first, nchild, blo, bhi, hmax)
    groups = _groups(count, first, nchild, group_size)
    groups = groups[np.argsort(start[groups], kind="stable")]
    return Tree(start, count, first, nchild, blo, bhi, hmax, leaves, groups)


@njit(cache=True)
def _groups(count, first, nchild, group_size):
    """Nodes with count <= group_size whose parent has more (or the root if it is small)."""
    is_group = np.zeros(count.shape[0], np.bool_)
    if count[0] <= group_size or first[0] < 0:
        is_group[0] = True
    for k in range(count.shape[0]):
        if first[k] >= 0 and (count[k] > group_size):
            for c in range(first[k], first[k] + nchild[k]):
                if count[c] <= group_size or first[c] < 0:
                    is_group[c] = True
    return np.nonzero(is_group)[0].astype(np.int64)


def refit_hmax(tree: Tree, h: np.ndarray) -> None:
    """Update the node hmax after the smoothing lengths changed (positions unchanged)."""
    _refit_hmax(tree.start, tree.count, tree.first_child, tree.n_child, h, tree.hmax)


def walk_args(tree: Tree, select: np.ndarray | None = None) -> tuple:
    """Arguments of the numba neighbour passes: node arrays and the groups to visit.

    With `select`, only the groups holding a selected particle are visited, listed contiguously
    so that the parallel loop shares them evenly between threads (a few active groups in one
    corner of the Morton order would otherwise all fall to one thread)."""
    groups = tree.groups
    if select is not None and not np.all(select):
        counts = np.add.reduceat(select.astype(np.int64), tree.start[groups])
        groups = groups[counts > 0]
    return (tree.start, tree.count, tree.first_child, tree.n_child, tree.lo, tree.hi,
            tree.hmax, groups)


def super_groups(tree: Tree, select: np.ndarray, size: int) -> tuple:
    """The walk groups holding a selected particle and the super-groups sharing a walk over
    them: the largest nodes with <= size particles, those holding such a group; super-group si
    holds groups[group_lo[si]:group_hi[si]].  Returns (supers, group_lo, group_hi, groups)."""
    groups = walk_args(tree, select)[-1]
    supers = _groups(tree.count, tree.first_child, tree.n_child, size)
    supers = supers[np.argsort(tree.start[supers], kind="stable")]
    g0 = tree.start[groups]
    group_lo = np.searchsorted(g0, tree.start[supers])
    group_hi = np.searchsorted(g0, tree.start[supers] + tree.count[supers])
    keep = group_hi > group_lo
    supers, group_lo, group_hi = supers[keep], group_lo[keep], group_hi[keep]
    last = groups[group_hi - 1]                 # each group must lie inside its super-group
    if np.any(tree.start[last] + tree.count[last] > tree.start[supers] + tree.count[supers]):
        raise ValueError(f"the tree's walk groups exceed the super-group size ({size} particles)")
    return supers, group_lo, group_hi, groups


@njit(cache=True, parallel=True)
def _leaf_bounds(leaves, start, count, pos, h, lo, hi, hmax):
    """Bounding box and largest support radius of each leaf's particles."""
    for li in prange(leaves.shape[0]):
        k = leaves[li]
        for d in range(3):
            lo[k, d] = np.inf
            hi[k, d] = -np.inf
        hm = 0.0
        for i in range(start[k], start[k] + count[k]):
            for d in range(3):
                lo[k, d] = min(lo[k, d], pos[i, d])
                hi[k, d] = max(hi[k, d], pos[i, d])
            hm = max(hm, h[i])
        hmax[k] = hm


@njit(cache=True)
def _internal_bounds(first, nchild, lo, hi, hmax):
    """Boxes and hmax of internal nodes from their children, bottom-up (children come later)."""
    for k in range(first.shape[0] - 1, -1, -1):
        c0 = first[k]
        if c0 < 0:
            continue
        for d in range(3):
            lo[k, d] = lo[c0, d]
            hi[k, d] = hi[c0, d]
        hm = hmax[c0]
        for c in range(c0 + 1, c0 + nchild[k]):
            for d in range(3):
                lo[k, d] = min(lo[k, d], lo[c, d])
                hi[k, d] = max(hi[k, d], hi[c, d])
            hm = max(hm, hmax[c])
        hmax[k] = hm


def refit(tree: Tree, pos: np.ndarray, h: np.ndarray) -> None:
    """Update node boxes and hmax after the particles moved, keeping the node ranges.

    The tree stays valid (every box holds its particles) but loosens as the Morton order ages;
    the integrator rebuilds it once enough particles have been active since the last build."""
    _leaf_bounds(tree.leaves, tree.start, tree.count, pos, h, tree.lo, tree.hi, tree.hmax)
    _internal_bounds(tree.first_child, tree.n_child, tree.lo, tree.hi, tree.hmax)


@njit(cache=True, inline="always")
def box_gap2(lo1, hi1, lo2, hi2, period):
    """Squared distance between two axis-aligned boxes (minimum image on periodic axes)."""
    d2 = 0.0
    for d in range(3):
        dc = abs(0.5 * (lo1[d] + hi1[d]) - 0.5 * (lo2[d] + hi2[d]))
        L = period[d]
        if L > 0.0 and dc > 0.5 * L:      # (dc < 1.5 L: refitted boxes reach a little past [0, L))
            dc = abs(dc - L)
        g = dc - 0.5 * (hi1[d] - lo1[d]) - 0.5 * (hi2[d] - lo2[d])
        if g > 0.0:
            d2 += g * g
    return d2


@njit(cache=True, inline="always")
def nearest_image(dx, L):
    """Minimum-image separation along one axis (|dx| < L assumed; L = 0 means open)."""
    if L > 0.0:
        if dx > 0.5 * L:
            dx -= L
        elif dx < -0.5 * L:
            dx += L
    return dx


@njit(cache=True)
def _grown(ranges, shifts, n):
    """ranges and shifts in arrays twice as long, their first n rows copied (element loops:
    they compile faster than slice assignments)."""
    r2 = np.empty((2 * ranges.shape[0], 3), np.int64)
    s2 = np.empty((2 * ranges.shape[0], 4))
    for i in range(n):
        for d in range(3):
            r2[i, d] = ranges[i, d]
        for d in range(4):
            s2[i, d] = shifts[i, d]
    return r2, s2


@njit(cache=True, inline="always")
def _leaf_range(k, lo1, hi1, tree_start, tree_count, tlo, thi, period, ranges, shifts, nr):
    """Row nr of ranges and shifts (gather_ranges) for leaf k seen from the box lo1, hi1."""
    if nr >= ranges.shape[0]:
        ranges, shifts = _grown(ranges, shifts, nr)
    ranges[nr, 0] = tree_start[k]
    ranges[nr, 1] = tree_start[k] + tree_count[k]
    ranges[nr, 2] = k
    exact = 1.0
    for d in range(3):
        L = period[d]
        sh = 0.0
        if L > 0.0:
            dc = 0.5 * (tlo[k, d] + thi[k, d]) - 0.5 * (lo1[d] + hi1[d])
            if dc >= 0.5 * L:             # |dc| < 1.5 L
                sh = -L
            elif dc < -0.5 * L:
                sh = L
            span = abs(dc + sh) + 0.5 * (thi[k, d] - tlo[k, d]) + 0.5 * (hi1[d] - lo1[d])
            if span >= 0.5 * L:
                exact = 0.0
        shifts[nr, d] = sh
    shifts[nr, 3] = exact
    return ranges, shifts


@njit(cache=True)
def ranges_within(within, n_within, tree_start, tree_count, tlo, thi, node, radius, period,
                  ranges, shifts):
    """gather_ranges(node, radius, not symmetric) from the leaves of such a walk for a node
    containing `node` with a radius at least as large (within[:n_within], its ranges): the same
    leaves, in the same order and with the same shifts, without walking the tree again (the
    test of each leaf is the walk's; its ancestors pass whenever it does)."""
    nr = np.int64(0)
    lo1 = tlo[node]
    hi1 = thi[node]
    for q in range(n_within):
        k = within[q, 2]
        if box_gap2(lo1, hi1, tlo[k], thi[k], period) >= radius * radius:
            continue
        ranges, shifts = _leaf_range(k, lo1, hi1, tree_start, tree_count, tlo, thi, period,
                                     ranges, shifts, nr)
        nr += 1
    return ranges, shifts, nr


@njit(cache=True)
def gather_ranges(tree_start, tree_count, first, nchild, tlo, thi, thmax,
                  node, radius, symmetric, period, ranges, shifts):
    """Leaves within `radius` of node `node` (or within their own hmax if symmetric).

    ranges[r] = (first particle, end, leaf node); shifts[r, :3] is the periodic image shift to add
    to the leaf's positions, shifts[r, 3] = 1 if that one shift is the minimum image for every
    pair (else the loops apply the minimum image per pair).  Arrays grow when too small.
    Returns (ranges, shifts, n_ranges).
    """
    stack = np.empty(64 * 8, np.int64)
    stack[0] = 0
    sp = 1
    nr = np.int64(0)     # (a literal 0 would compile _grown once more for it)
    lo1 = tlo[node]
    hi1 = thi[node]
    while sp > 0:
        sp -= 1
        k = stack[sp]
        r = radius
        if symmetric and thmax[k] > r:
            r = thmax[k]
        if box_gap2(lo1, hi1, tlo[k], thi[k], period) >= r * r:
            continue
        if first[k] < 0:
            ranges, shifts = _leaf_range(k, lo1, hi1, tree_start, tree_count, tlo, thi, period,
                                         ranges, shifts, nr)
            nr += 1
        else:
            for c in range(first[k], first[k] + nchild[k]):
                stack[sp] = c
                sp += 1
    return ranges, shifts, nr


@njit(cache=True)
def collect_candidates(tstart, tcount, first, nchild, tlo, thi, thmax, node, radius, symmetric,
                       period, pos, h, cj, cx, only, lr, lb, runs):
    """Candidate neighbours of the particles of `node`, copied into contiguous buffers by leaf.

    cj[k] is the particle index and cx[0:3, k] its position shifted to the periodic image
    nearest the node, cx[3, k] its support radius (rows are contiguous so scans vectorise).
    The candidates come in boxes: box b holds cj[lr[b, 0]:lr[b, 1]] (a leaf, or consecutive
    small leaves up to BOX_SIZE candidates), lb[b] the bounds of their shifted positions (lo
    xyz, hi xyz) and their largest H^2, so that a particle can skip the boxes out of its reach
    (`runs_in_reach`, whose output buffer `runs` grows with lr).  Returns (cj, cx, n, exact,
    lr, lb, runs, n_boxes); exact is False when one shift per leaf is not the minimum image for
    every pair (tiny periodic boxes), and the caller then applies `nearest_image` per pair (and
    `runs_in_reach` skips no box).  Only particles with only[j] are taken (the gas, for the
    hydro passes).  Buffers grow when too small.
    """
    ranges = np.empty((64, 3), np.int64)
    shifts = np.empty((64, 4))
    ranges, shifts, nr = gather_ranges(tstart, tcount, first, nchild, tlo, thi, thmax,
                                       node, radius, symmetric, period, ranges, shifts)
    return copy_candidates(ranges, shifts, nr, pos, h, cj, cx, only, lr, lb, runs)


@njit(cache=True)
def copy_candidates(ranges, shifts, nr, pos, h, cj, cx, only, lr, lb, runs):
    """The candidates of the leaf ranges (gather_ranges) into the buffers of
    collect_candidates; returns what it returns."""
    total = 0
    exact = True
    for r in range(nr):
        total += ranges[r, 1] - ranges[r, 0]
        if shifts[r, 3] == 0.0:
            exact = False
    if total > cj.shape[0]:
        cap = max(total, 2 * cj.shape[0])
        cj = np.empty(cap, np.int64)
        cx = np.empty((4, cap))
    if nr > lr.shape[0]:
        lr = np.empty((max(nr, 2 * lr.shape[0]), 2), np.int64)
        lb = np.empty((lr.shape[0], 7))
        runs = np.empty((lr.shape[0], 2), np.int64)
    k = 0
    nb = 0
    for r in range(nr):
        sx = shifts[r, 0]
        sy = shifts[r, 1]
        sz = shifts[r, 2]
        # a leaf continuing the previous one in memory with the same shift joins its box while
        # the box holds at most BOX_SIZE candidates (tiny leaves are not worth a box each)
        if (nb == 0 or ranges[r, 0] != ranges[r - 1, 1] or sx != shifts[r - 1, 0]
                or sy != shifts[r - 1, 1] or sz != shifts[r - 1, 2]
                or k - lr[nb - 1, 0] + ranges[r, 1] - ranges[r, 0] > BOX_SIZE):
            lr[nb, 0] = k
            lb[nb, 0] = lb[nb, 1] = lb[nb, 2] = np.inf
            lb[nb, 3] = lb[nb, 4] = lb[nb, 5] = -np.inf
            lb[nb, 6] = 0.0
            nb += 1
        b = nb - 1
        x0 = lb[b, 0]
        y0 = lb[b, 1]
        z0 = lb[b, 2]
        x1 = lb[b, 3]
        y1 = lb[b, 4]
        z1 = lb[b, 5]
        h2 = lb[b, 6]
        for j in range(ranges[r, 0], ranges[r, 1]):
            px = pos[j, 0] + sx
            py = pos[j, 1] + sy
            pz = pos[j, 2] + sz
            cj[k] = j
            cx[0, k] = px
            cx[1, k] = py
            cx[2, k] = pz
            cx[3, k] = h[j]
            if only[j]:
                x0 = min(x0, px)
                y0 = min(y0, py)
                z0 = min(z0, pz)
                x1 = max(x1, px)
                y1 = max(y1, py)
                z1 = max(z1, pz)
                h2 = max(h2, h[j] * h[j])
                k += 1
        lr[b, 1] = k
        lb[b, 0] = x0
        lb[b, 1] = y0
        lb[b, 2] = z0
        lb[b, 3] = x1
        lb[b, 4] = y1
        lb[b, 5] = z1
        lb[b, 6] = h2
    return cj, cx, k, exact, lr, lb, runs, nb


@njit(cache=True, inline="always")
def runs_in_reach(lr, lb, nb, xi, yi, zi, R2, symmetric, exact, runs):
    """The candidates a particle at (xi, yi, zi) must scan: the boxes within R (or, if
    symmetric, within their own largest H) of it, as runs[q] = (first, end) in the buffer,
    adjacent boxes joined so that the scans stay long; every box if not exact.  Returns the
    number of runs."""
    q = 0
    a = -1
    b = -1
    for l in range(nb):
        if exact:
            gx = max(lb[l, 0] - xi, 0.0, xi - lb[l, 3])
            gy = max(lb[l, 1] - yi, 0.0, yi - lb[l, 4])
            gz = max(lb[l, 2] - zi, 0.0, zi - lb[l, 5])
            g2 = gx * gx + gy * gy + gz * gz
            if g2 >= R2 and (not symmetric or g2 >= lb[l, 6]):
                continue
        if lr[l, 0] == b:
            b = lr[l, 1]
            continue
        if a >= 0:
            runs[q, 0] = a
            runs[q, 1] = b
            q += 1
        a = lr[l, 0]
        b = lr[l, 1]
    if a >= 0:
        runs[q, 0] = a
        runs[q, 1] = b
        q += 1
    return q


@njit(cache=True, inline="always")
def group_boxes(lr, lb, nb, lo, hi, R, exact, glr, glb):
    """The candidate boxes of a super-group's buffer that a group (node box lo, hi, inside the
    super-group's) can reach: within R of its box or within their own largest H (lb[b, 6] =
    H^2), into glr, glb (every box if not exact); returns their number.  The buffer's positions
    are shifted to the images nearest the super-group, so its gaps need no periodic wrap."""
    n = np.int64(0)     # (a literal 0 would have the caller's callee compiled once more for it)
    for b in range(nb):
        gx = max(lb[b, 0] - hi[0], 0.0, lo[0] - lb[b, 3])
        gy = max(lb[b, 1] - hi[1], 0.0, lo[1] - lb[b, 4])
        gz = max(lb[b, 2] - hi[2], 0.0, lo[2] - lb[b, 5])
        g2 = gx * gx + gy * gy + gz * gz
        if exact and g2 >= R * R and g2 >= lb[b, 6]:
            continue
        glr[n, 0] = lr[b, 0]
        glr[n, 1] = lr[b, 1]
        for k in range(7):
            glb[n, k] = lb[b, k]
        n += 1
    return n


@njit(cache=True)
def candidate_buffers():
    """Empty buffers for `collect_candidates` (they grow as needed)."""
    return (np.empty(512, np.int64), np.empty((4, 512)), np.empty((64, 2), np.int64),
            np.empty((64, 7)), np.empty((64, 2), np.int64))


@njit(cache=True, inline="always")
def separation(cx, k, xi, yi, zi, exact, period):
    """(dx, dy, dz) = x_candidate - x_i, minimum image when the buffer shift is not exact."""
    dx = cx[0, k] - xi
    dy = cx[1, k] - yi
    dz = cx[2, k] - zi
    if not exact:
        dx = nearest_image(dx, period[0])
        dy = nearest_image(dy, period[1])
        dz = nearest_image(dz, period[2])
    return dx, dy, dz


@njit(cache=True)
def _neighbours_of_group(tstart, tcount, first, nchild, tlo, thi, thmax, g, pos, h,
                         period, symmetric, counts, offsets, out, fill):
    s = tstart[g]
    e = s + tcount[g]
    radius = 0.0
    for i in range(s, e):
        radius = max(radius, h[i])
    cj, cx, lr, lb, runs = candidate_buffers()
    cj, cx, nc, exact, lr, lb, runs, nb = collect_candidates(
        tstart, tcount, first, nchild, tlo, thi, thmax, g, radius, symmetric, period, pos, h,
        cj, cx, np.ones(pos.shape[0], np.bool_), lr, lb, runs)
    for i in range(s, e):
        c = offsets[i] if fill else 0
        nrun = runs_in_reach(lr, lb, nb, pos[i, 0], pos[i, 1], pos[i, 2], h[i] * h[i],
                             symmetric, exact, runs)
        for q in range(nrun):
            for k in range(runs[q, 0], runs[q, 1]):
                dx, dy, dz = separation(cx, k, pos[i, 0], pos[i, 1], pos[i, 2], exact, period)
                d2 = dx * dx + dy * dy + dz * dz
                hj = h[i]
                if symmetric and cx[3, k] > hj:
                    hj = cx[3, k]
                if d2 < hj * hj:
                    if fill:
                        out[c] = cj[k]
                    c += 1
        if not fill:
            counts[i] = c


@njit(cache=True, parallel=True)
def _neighbour_counts(tstart, tcount, first, nchild, tlo, thi, thmax, groups, pos, h,
                      period, symmetric, counts):
    dummy = np.zeros(1, np.int64)
    for gi in prange(groups.shape[0]):
        _neighbours_of_group(tstart, tcount, first, nchild, tlo, thi, thmax, groups[gi], pos, h,
                             period, symmetric, counts, dummy, dummy, False)


@njit(cache=True, parallel=True)
def _fill_neighbours(tstart, tcount, first, nchild, tlo, thi, thmax, groups, pos, h,
                     period, symmetric, offsets, out):
    dummy = np.zeros(1, np.int64)
    for gi in prange(groups.shape[0]):
        _neighbours_of_group(tstart, tcount, first, nchild, tlo, thi, thmax, groups[gi], pos, h,
                             period, symmetric, dummy, offsets, out, True)


def neighbour_lists(tree: Tree, pos, h, period, symmetric=False):
    """CSR neighbour lists: j with |r_ij| < H_i (or < max(H_i, H_j) if symmetric), self included.

    For tests and analysis; the hydro passes walk the ranges directly.
    """
    n = pos.shape[0]
    counts = np.zeros(n, np.int64)
    args = (tree.start, tree.count, tree.first_child, tree.n_child, tree.lo, tree.hi, tree.hmax,
            tree.groups, pos, h, period, symmetric)
    _neighbour_counts(*args, counts)
    offsets = np.zeros(n + 1, np.int64)
    np.cumsum(counts, out=offsets[1:])
    out = np.empty(offsets[-1], np.int64)
    _fill_neighbours(*args, offsets, out)
    return offsets, out
