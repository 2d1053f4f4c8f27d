"""Work sharing between threads (galsph/threads.py): every item is taken exactly once."""
import numba
import numpy as np
import pytest
from numba import njit, prange

from galsph.threads import n_workers, take, work_counter


@njit(parallel=True)
def _take_all(n, n_threads, work):
    """Each thread takes items until none are left; item i spins work[i] times."""
    taken = np.zeros(n, np.int64)
    by = np.full(n, -1, np.int64)
    counter = work_counter()
    for worker in prange(n_threads):
        while True:
            i = take(counter)
            if i >= n:
                break
            s = 0.0
            for k in range(work[i]):
                s += np.sqrt(k + 1.0)
            taken[i] += 1 if s >= 0.0 else 2
            by[i] = worker
    return taken, by


@pytest.mark.parametrize("threads", [1, 2])
def test_every_item_is_taken_once(threads):
    if threads > numba.config.NUMBA_NUM_THREADS:
        pytest.skip("needs 2 numba threads")
    before = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        n = 2001
        work = np.where(np.arange(n) < n // 4, 20000, 10)   # the first quarter the heavy part
        assert n_workers(n) == threads and n_workers(1) == 1 and n_workers(0) == 1
        taken, by = _take_all(n, n_workers(n), work)
    finally:
        numba.set_num_threads(before)
    assert np.all(taken == 1)
    assert set(np.unique(by)) <= set(range(threads))
