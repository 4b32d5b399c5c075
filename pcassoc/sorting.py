"""Compiled stable counting sorts and row gathers for arrays of tens of millions of rows.

NumPy's ``argsort(kind="stable")`` of 18 M integer keys takes about a second, and a fancy
index of an (N, k) array (``a[order]``) gathers on one core; the kernels here sort
integer keys of a bounded range by counting, over fixed slices of the rows in parallel
(the slices are a constant, not the thread count: the same permutation on any machine,
the one stable order anyway), and gather rows in parallel.
"""

from __future__ import annotations

import numpy as np

from ._numba import numba

__all__ = ["counting_order", "ranked_counting_order", "take_rows"]

#: Fixed slices of the rows counted apart by the parallel counting sort
_COUNT_SLICES = 16


def counting_order(keys: np.ndarray, n_keys: int) -> np.ndarray:
    """(N,) int64 ``np.argsort(keys, kind="stable")`` of the (N,) integer ``keys``, each
    in ``0 … n_keys − 1``."""
    keys = np.ascontiguousarray(keys, dtype=np.int64)
    return ranked_counting_order(keys, np.arange(n_keys, dtype=np.int64), n_keys)


@numba.njit(cache=True, nogil=True, parallel=True)
def ranked_counting_order(cell, table, n_ranks):
    """The stable permutation (N,) sorting rows by ``table[cell]`` (ranks < n_ranks):
    a counting sort over fixed slices of the rows, in parallel."""
    n = len(cell)
    slices = _COUNT_SLICES if n_ranks * _COUNT_SLICES <= n else 1  # bounded table
    size = (n + slices - 1) // slices
    count = np.zeros((slices, n_ranks), dtype=np.int64)
    for c in numba.prange(slices):
        for i in range(c * size, min(n, (c + 1) * size)):
            count[c, table[cell[i]]] += 1
    # where each (rank, slice) run starts: ranks in order, slices in order within a rank
    total = 0
    for r in range(n_ranks):
        for c in range(slices):
            run = count[c, r]
            count[c, r] = total
            total += run
    order = np.empty(n, dtype=np.int64)
    for c in numba.prange(slices):
        for i in range(c * size, min(n, (c + 1) * size)):
            r = table[cell[i]]
            order[count[c, r]] = i
            count[c, r] += 1
    return order


def take_rows(values: np.ndarray, order: np.ndarray) -> np.ndarray:
    """``values[order]`` of an (N, k) or (N,) float64 array (a view of some columns of a
    wider one is read in place, not copied), C-contiguous, gathered in parallel (the new
    array's pages are touched on every core too)."""
    values = np.asarray(values, dtype=np.float64)
    order = np.ascontiguousarray(order, dtype=np.int64)
    flat = values.reshape(len(values), int(np.prod(values.shape[1:], dtype=np.int64)))
    return _take_rows(flat, order).reshape((len(order),) + values.shape[1:])


@numba.njit(cache=True, nogil=True, parallel=True)
def _take_rows(values, order):
    out = np.empty((len(order), values.shape[1]))
    for i in numba.prange(len(order)):
        k = order[i]
        for j in range(values.shape[1]):
            out[i, j] = values[k, j]
    return out
