"""Element-wise kernels over a selection: the loop over its rows and the loop over its mask give
the same particles the same values, and touch no other particle."""
import numpy as np
import pytest

from galsph.hydro import SCHEMES
from galsph.selection import DENSE, SPARSE, dense, rows_of


def test_rows_of_picks_the_rows_of_a_sparse_mask_and_dense_otherwise():
    n = 1000
    few = np.zeros(n, bool)
    few[[3, 500, 999]] = True
    np.testing.assert_array_equal(rows_of(few), [3, 500, 999])
    assert rows_of(np.zeros(n, bool)).shape == (0,)            # none: no work
    assert rows_of(np.ones(n, bool)) is DENSE
    many = np.arange(n) < int(SPARSE * n)
    assert rows_of(many) is DENSE
    assert dense(DENSE) and not dense(rows_of(few)) and not dense(rows_of(~np.ones(n, bool)))


def _fields(n, rng):
    return {k: 0.5 + rng.random(n) for k in ("y", "rho", "x", "mass", "A", "P", "rho_bar", "c",
                                              "du", "S", "div_v")}


@pytest.mark.parametrize("scheme", list(SCHEMES))
def test_scheme_kernels_over_rows_equal_those_over_the_mask(scheme):
    mod = SCHEMES[scheme]
    rng = np.random.default_rng(5)
    n = 4000
    mask = rng.random(n) < 0.05
    gamma = 5.0 / 3.0
    runs = []
    for rows in (DENSE, np.flatnonzero(mask)):
        f = _fields(n, np.random.default_rng(6))
        f["div_v"] -= 1.0
        mod.finish_density(f["y"], f["rho"], f["x"], f["mass"], f["A"], gamma, mask, rows,
                           f["P"], f["rho_bar"], f["c"])
        out = np.full(n, -7.0)
        mod.entropy_rate(f["du"], f["A"], f["rho_bar"], f["y"], f["P"], f["S"], gamma, mask,
                         rows, out)
        f["dAdt"] = out
        g = _fields(n, np.random.default_rng(8))
        mod.predict(mask, rows, g["div_v"] - 1.0, 0.01, g["A"], gamma, g["rho"], g["rho_bar"],
                    g["y"], g["P"], g["c"])
        runs.append((f, g))
    (f0, g0), (f1, g1) = runs
    fresh, fresh_g = _fields(n, np.random.default_rng(6)), _fields(n, np.random.default_rng(8))
    for k in ("P", "rho_bar", "c"):
        np.testing.assert_array_equal(f0[k], f1[k])
        np.testing.assert_array_equal(f0[k][~mask], fresh[k][~mask])     # others untouched
        assert np.all(f0[k][mask] != fresh[k][mask])
    np.testing.assert_array_equal(f0["dAdt"], f1["dAdt"])
    assert np.all(f0["dAdt"][~mask] == -7.0) and np.all(f0["dAdt"][mask] > 0)
    for k in ("rho", "rho_bar", "y", "P", "c"):
        np.testing.assert_array_equal(g0[k], g1[k])
        np.testing.assert_array_equal(g0[k][~mask], fresh_g[k][~mask])
        assert np.all(g0[k][mask] != fresh_g[k][mask])
