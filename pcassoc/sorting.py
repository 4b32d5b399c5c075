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

__all__ = ["bucket_order", "ranked_counting_order", "run_starts", "stable_order", "take_rows"]

#: Fixed slices of the sorted keys whose run starts are found apart
_RUN_SLICES = 16

#: Fixed slices of the rows counted apart by the parallel counting sort
_COUNT_SLICES = 16
#: Widest digit of :func:`stable_order`'s passes, bits (a 16 × 2¹⁶ table of counts)
_DIGIT_BITS = 16
#: Fewer keys than this are sorted by NumPy: the passes' tables would dominate
_RADIX_MIN_KEYS = 1 << 16


def ranked_counting_order(cell: np.ndarray, table: np.ndarray, n_ranks: int) -> np.ndarray:
    """The stable permutation (N,) sorting rows by ``table[cell]`` (ranks < n_ranks)."""
    return _ranked_buckets(np.ascontiguousarray(cell, dtype=np.int64),
                           np.ascontiguousarray(table, dtype=np.int64), n_ranks, True)[0]


def bucket_order(keys: np.ndarray, n_buckets: int) -> tuple[np.ndarray, np.ndarray]:
    """The rows of the (N,) int64 ``keys`` in ``0 … n_buckets − 1``, stably sorted by key
    (rows with a negative key left out), and (n_buckets + 1,) int64 where each bucket's
    rows start in that order."""
    return _ranked_buckets(np.ascontiguousarray(keys, dtype=np.int64),
                           np.zeros(0, dtype=np.int64), n_buckets, False)


@numba.njit(cache=True, nogil=True, parallel=True)
def _ranked_buckets(cell, table, n_ranks, ranked):
    """The rows stably sorted by rank (``table[cell]`` if ``ranked``, else ``cell``;
    a negative rank: left out) and where each rank's rows start: a counting sort over
    fixed slices of the rows, in parallel."""
    n = len(cell)
    slices = _COUNT_SLICES if n_ranks * _COUNT_SLICES <= n else 1  # bounded table
    size = (n + slices - 1) // slices
    count = np.zeros((slices, n_ranks), dtype=np.int64)
    for c in numba.prange(slices):
        for i in range(c * size, min(n, (c + 1) * size)):
            r = table[cell[i]] if ranked else cell[i]
            if r >= 0:
                count[c, r] += 1
    # where each (rank, slice) run starts: ranks in order, slices in order within a rank
    start = np.empty(n_ranks + 1, dtype=np.int64)
    total = 0
    for r in range(n_ranks):
        start[r] = total
        for c in range(slices):
            run = count[c, r]
            count[c, r] = total
            total += run
    start[n_ranks] = total
    order = np.empty(total, dtype=np.int64)
    for c in numba.prange(slices):
        for i in range(c * size, min(n, (c + 1) * size)):
            r = table[cell[i]] if ranked else cell[i]
            if r >= 0:
                order[count[c, r]] = i
                count[c, r] += 1
    return order, start


def stable_order(keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.argsort(keys, kind="stable")`` of the (N,) int64 ``keys`` of any range, and
    the keys in that order: (N,) int64 each.

    A least-significant-digit radix sort, each pass a parallel counting sort over fixed
    slices (stable, so the passes compose to the one stable order), with as few passes
    of at most :data:`_DIGIT_BITS` bits as the keys' span needs.  On 24 M keys spanning
    35 bits (a 1 km² tile's voxels) its three passes took half as long as NumPy's stable
    sort.
    """
    keys = np.ascontiguousarray(keys, dtype=np.int64)
    low, high = (int(keys.min()), int(keys.max())) if len(keys) else (0, 0)
    # few keys (the passes' tables would dominate), or a span that overflows int64
    if len(keys) < _RADIX_MIN_KEYS or high - low >= 1 << 63:
        order = np.argsort(keys, kind="stable")
        return order, keys[order]
    bits = max((high - low).bit_length(), 1)
    passes = -(-bits // _DIGIT_BITS)
    return _radix_order(keys, low, passes, -(-bits // passes))


@numba.njit(cache=True, nogil=True, parallel=True)
def _radix_order(keys, low, passes, digit_bits):
    """The stable order of ``keys`` and the sorted keys, by ``passes`` counting sorts of
    ``digit_bits``-bit digits of ``keys − low``, lowest first."""
    n = len(keys)
    size = (n + _COUNT_SLICES - 1) // _COUNT_SLICES
    mask = (np.int64(1) << digit_bits) - 1
    order = np.arange(n)
    shifted = keys - low
    next_order = np.empty(n, dtype=np.int64)
    next_shifted = np.empty(n, dtype=np.int64)
    count = np.zeros((_COUNT_SLICES, mask + 1), dtype=np.int64)
    for step in range(passes):
        shift = step * digit_bits
        count[:] = 0
        for c in numba.prange(_COUNT_SLICES):
            for i in range(c * size, min(n, (c + 1) * size)):
                count[c, (shifted[i] >> shift) & mask] += 1
        # where each (digit, slice) run starts: digits in order, slices in order within one
        total = 0
        for d in range(mask + 1):
            for c in range(_COUNT_SLICES):
                run = count[c, d]
                count[c, d] = total
                total += run
        for c in numba.prange(_COUNT_SLICES):
            for i in range(c * size, min(n, (c + 1) * size)):
                d = (shifted[i] >> shift) & mask
                to = count[c, d]
                count[c, d] = to + 1
                next_order[to] = order[i]
                next_shifted[to] = shifted[i]
        order, next_order = next_order, order
        shifted, next_shifted = next_shifted, shifted
    return order, shifted + low


def run_starts(sorted_keys: np.ndarray) -> np.ndarray:
    """(V + 1,) int64: where each run of equal values of the (N,) int64 ``sorted_keys``
    starts, then N (a compiled pass over fixed slices, in parallel)."""
    return _run_starts(np.ascontiguousarray(sorted_keys, dtype=np.int64))


@numba.njit(cache=True, nogil=True, parallel=True)
def _run_starts(sorted_keys):
    n = len(sorted_keys)
    size = (n + _RUN_SLICES - 1) // _RUN_SLICES
    count = np.zeros(_RUN_SLICES + 1, dtype=np.int64)
    for c in numba.prange(_RUN_SLICES):
        for i in range(c * size, min(n, (c + 1) * size)):
            if i == 0 or sorted_keys[i] != sorted_keys[i - 1]:
                count[c + 1] += 1
    for c in range(_RUN_SLICES):
        count[c + 1] += count[c]
    start = np.empty(count[_RUN_SLICES] + 1, dtype=np.int64)
    start[-1] = n
    for c in numba.prange(_RUN_SLICES):
        k = count[c]
        for i in range(c * size, min(n, (c + 1) * size)):
            if i == 0 or sorted_keys[i] != sorted_keys[i - 1]:
                start[k] = i
                k += 1
    return start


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

