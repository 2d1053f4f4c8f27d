"""Element-wise kernels over a selection of particles: a loop over its rows when it is sparse.

A kernel that updates the particles of a mask loops over the mask, or over the indices of the
selected rows (`rows_of`):

    if dense(rows):
        for i in prange(n):
            if mask[i]:
                _one(i, ...)
    else:
        for q in prange(rows.shape[0]):
            _one(rows[q], ...)

Over a mask the compiler vectorises the loop by computing every lane and storing the selected
ones (masked stores, AVX-512): the loop costs the whole array however few particles are
selected (the Cullen & Dehnen update of 10^5 particles: 0.27 ms with 1 % of them selected, or
none).  Over the rows it costs what it selects (0.006 ms there) but runs scalar with gathers
(about twice the mask loop's time when all are selected), so the rows are used below SPARSE of
the particles.  Both loops give each particle the same operations: the results are the same.
"""
from __future__ import annotations

import numpy as np
from numba import njit

SPARSE = 0.25
DENSE = np.array([-1], np.int64)     # "loop over the mask" (writable like the row arrays, so
                                     # that both compile to one signature; never written)


def rows_of(mask: np.ndarray) -> np.ndarray:
    """The indices of the selected rows when they are fewer than SPARSE of the mask (none: an
    empty array, no work), else DENSE."""
    k = np.count_nonzero(mask)
    if k >= SPARSE * mask.shape[0] and k > 0:
        return DENSE
    return np.flatnonzero(mask)


@njit(cache=True, inline="always")
def dense(rows):
    """True for DENSE: the kernel loops over its mask."""
    return rows.shape[0] == 1 and rows[0] < 0
