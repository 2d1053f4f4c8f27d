"""Octree neighbour search equals brute force, open and periodic, random and clustered."""
import numpy as np
import pytest

from galsph import tree


def _sets(rng, n):
    uniform = rng.random((n, 3))
    clustered = rng.random((n, 3))
    k = n // 2
    clustered[:k] = 0.5 + 0.02 * rng.standard_normal((k, 3))       # a tight clump
    clustered[k:k + n // 8] = 0.999 * rng.random((n // 8, 3)) ** 4  # piled towards a corner
    clustered %= 1.0
    return {"uniform": uniform, "clustered": clustered}


def _brute(pos, h, period, symmetric):
    d = pos[:, None, :] - pos[None, :, :]
    for k in range(3):
        if period[k] > 0:
            d[:, :, k] -= period[k] * np.round(d[:, :, k] / period[k])
    r = np.sqrt((d ** 2).sum(-1))
    hh = np.maximum(h[:, None], h[None, :]) if symmetric else h[:, None]
    return r < hh


@pytest.mark.parametrize("periodic", [False, True])
@pytest.mark.parametrize("symmetric", [False, True])
@pytest.mark.parametrize("which", ["uniform", "clustered"])
def test_neighbours_equal_brute_force(periodic, symmetric, which):
    rng = np.random.default_rng(7)
    pos = _sets(rng, 2500)[which]
    h = rng.uniform(0.01, 0.12, len(pos))
    if which == "clustered":
        h[: len(pos) // 2] = rng.uniform(0.002, 0.02, len(pos) // 2)
    period = np.ones(3) if periodic else np.zeros(3)
    order = tree.sort_order(pos, period)
    pos, h = pos[order], h[order]
    t = tree.build(pos, h, period, leaf_size=12)
    offsets, nb = tree.neighbour_lists(t, pos, h, period, symmetric=symmetric)
    truth = _brute(pos, h, period, symmetric)
    for i in range(len(pos)):
        assert np.array_equal(np.sort(nb[offsets[i]:offsets[i + 1]]), np.nonzero(truth[i])[0]), i


def test_nodes_cover_contiguous_ranges():
    rng = np.random.default_rng(3)
    pos = rng.random((5000, 3))
    period = np.zeros(3)
    pos = pos[tree.sort_order(pos, period)]
    t = tree.build(pos, np.full(len(pos), 0.01), period, leaf_size=16)
    assert t.count[0] == len(pos)
    assert np.all(t.count[t.leaves] <= 16)
    # leaves tile the particle range in order
    starts = t.start[t.leaves]
    assert np.all(np.diff(starts) > 0)
    assert starts[0] == 0 and starts[-1] + t.count[t.leaves[-1]] == len(pos)
    for k in range(len(t.start)):
        if t.first_child[k] >= 0:
            ch = np.arange(t.first_child[k], t.first_child[k] + t.n_child[k])
            assert t.count[ch].sum() == t.count[k]
        sl = slice(t.start[k], t.start[k] + t.count[k])
        assert np.all(pos[sl] >= t.lo[k]) and np.all(pos[sl] <= t.hi[k])


def test_sort_is_stable_and_deterministic():
    rng = np.random.default_rng(5)
    pos = rng.random((4000, 3))
    pos[100:200] = pos[100]          # duplicates keep their input order
    period = np.ones(3)
    o1 = tree.sort_order(pos, period)
    o2 = tree.sort_order(pos.copy(), period)
    assert np.array_equal(o1, o2)
    dup = o1[np.isin(o1, np.arange(100, 200))]
    assert np.all(np.diff(dup) > 0)


def test_reorder_permutes_every_array_of_the_store_once():
    """The Morton re-sort permutes in place only the span of rows that move: every core and
    extra array, one array under two names once, a read-only one by a copy."""
    from galsph.particles import Particles
    rng = np.random.default_rng(5)
    n = 1000
    p = Particles.gas(rng.random((n, 3)), rng.random((n, 3)), rng.random(n))
    p.extra["x"] = rng.random((n, 2))
    p.extra["same"] = p.mass
    p.extra["ro"] = np.broadcast_to(np.arange(n, dtype=float), (n,))
    local = np.arange(n)
    local[100:200] = rng.permutation(np.arange(100, 200))
    local[[500, 501]] = [501, 500]
    for order in (local, rng.permutation(n), np.arange(n)):
        before = {k: v.copy() for k, v in list(p.arrays().items()) + list(p.extra.items())}
        p.reorder(order)
        for k, v in list(p.arrays().items()) + list(p.extra.items()):
            np.testing.assert_array_equal(v, before[k][order], err_msg=k)
        assert p.extra["same"] is p.mass
