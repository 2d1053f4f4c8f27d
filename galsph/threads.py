"""Work shared between threads by a counter: a thread that finishes early takes the next item.

numba's `prange` hands each thread an equal contiguous share of a loop, fixed before it starts
(`numba.set_parallel_chunksize` only cuts those shares into pieces; the omp and workqueue
layers still assign them in advance).  The neighbour passes and the gravity walk instead run
one `prange` iteration per thread, and each thread takes its items (super-groups) one at a time
from a shared counter, incremented atomically, until none are left: a core slowed by another
process, or a share of the tree with more neighbours, no longer holds the other one idle.
Every item writes only its own particles' results, so they do not depend on which thread took
it, nor on the number of threads.

    counter = work_counter()
    for worker in prange(n_threads):     # n_threads = n_workers(n), from Python
        ...                          # the thread's scratch buffers
        while True:
            si = take(counter)
            if si >= n:
                break
            ...                      # item si
"""
from __future__ import annotations

import numba
import numpy as np
from numba import njit
from numba.core import cgutils, types
from numba.extending import intrinsic


@intrinsic
def _fetch_add(typingctx, counter, value):
    """old = counter[0]; counter[0] += value, as one atomic operation (LLVM atomicrmw add)."""
    if not (isinstance(counter, types.Array) and counter.ndim == 1
            and counter.dtype == types.int64 and isinstance(value, types.Integer)):
        return None

    def codegen(context, builder, sig, args):
        ary = context.make_array(sig.args[0])(context, builder, args[0])
        ptr = cgutils.get_item_pointer(context, builder, sig.args[0], ary,
                                       [context.get_constant(types.intp, 0)])
        v = context.cast(builder, args[1], sig.args[1], types.int64)
        return builder.atomic_rmw("add", ptr, v, "monotonic")

    return types.int64(counter, value), codegen


@njit(cache=True)
def work_counter():
    """A fresh counter (its own 64-byte cache line)."""
    return np.zeros(8, np.int64)


@njit(cache=True, inline="always")
def take(counter):
    """The next item's index (counting from 0 across all threads)."""
    return _fetch_add(counter, 1)


def n_workers(n):
    """Threads to run over n items: numba's present thread count, at most n (at least 1).  Read
    in Python and passed to the kernel: `numba.get_num_threads` inside a kernel would keep numba
    from caching it."""
    return max(1, min(n, numba.get_num_threads()))
