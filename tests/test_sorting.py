"""The compiled counting sorts and gathers against NumPy's stable argsort and fancy index."""

import numpy as np
import pytest

from pcassoc.sorting import bucket_order, ranked_counting_order, take_rows


@pytest.mark.parametrize("n, n_keys", [(0, 1), (1, 1), (15, 4), (1000, 3), (100_000, 70_000),
                                       (200_000, 50)])
def test_the_bucket_order_is_numpys_stable_argsort(n, n_keys):
    # few keys (long runs of equal ones: their input order kept), as many keys as rows,
    # fewer rows than the sort's slices
    keys = np.random.default_rng(n).integers(0, n_keys, n)
    np.testing.assert_array_equal(bucket_order(keys, n_keys)[0], np.argsort(keys, kind="stable"))


def test_ranks_from_a_table():
    rng = np.random.default_rng(2)
    cell = rng.integers(0, 30, 5000)
    table = rng.permutation(30)
    np.testing.assert_array_equal(ranked_counting_order(cell, table, 30),
                                  np.argsort(table[cell], kind="stable"))


@pytest.mark.parametrize("shape", [(0, 6), (1000, 6), (1000, 3), (1000,)])
def test_take_rows_is_the_fancy_index(shape):
    rng = np.random.default_rng(3)
    values = rng.normal(size=shape)
    order = rng.permutation(shape[0])
    out = take_rows(values, order)
    assert out.shape == values.shape and out.flags.c_contiguous
    np.testing.assert_array_equal(out, values[order])


def test_take_rows_of_some_columns_of_a_wider_array():
    values = np.random.default_rng(4).normal(size=(500, 3))
    order = np.arange(500)[::-1]
    np.testing.assert_array_equal(take_rows(values[:, :2], order), values[order, :2])
    np.testing.assert_array_equal(take_rows(values[:, 2], order), values[order, 2])
    assert take_rows(values[:, 2], order).flags.c_contiguous


@pytest.mark.parametrize("n, low, high", [(0, 0, 1), (1000, 0, 3), (70_000, 0, 3),
                                          (200_000, -(1 << 40), 1 << 40),
                                          (100_000, -(1 << 62), 1 << 62),
                                          (100_000, 5, 6)])
def test_the_stable_order_is_numpys_stable_argsort(n, low, high):
    # long runs of equal keys (their input order kept), keys of 41 and 63 bits' span,
    # one key only, and fewer keys than the radix passes are worth
    from pcassoc.sorting import stable_order
    keys = np.random.default_rng(n).integers(low, high, n)
    order, ordered = stable_order(keys)
    np.testing.assert_array_equal(order, np.argsort(keys, kind="stable"))
    np.testing.assert_array_equal(ordered, keys[order])


@pytest.mark.parametrize("n, n_buckets", [(0, 1), (10, 4), (100_000, 300), (50_000, 40_000)])
def test_the_bucket_order_leaves_out_negative_keys_and_says_where_buckets_start(n, n_buckets):
    keys = np.random.default_rng(n).integers(-1, n_buckets, n)  # -1: left out
    order, start = bucket_order(keys, n_buckets)
    kept = np.flatnonzero(keys >= 0)
    np.testing.assert_array_equal(order, kept[np.argsort(keys[kept], kind="stable")])
    expected = np.r_[0, np.cumsum(np.bincount(keys[kept], minlength=n_buckets))]
    np.testing.assert_array_equal(start, expected)


@pytest.mark.parametrize("n", [0, 1, 17, 100_000])
def test_run_starts_are_where_each_run_of_equal_keys_begins(n):
    from pcassoc.sorting import run_starts
    keys = np.sort(np.random.default_rng(n).integers(0, max(n // 7, 1), n))
    expected = np.r_[np.flatnonzero(np.r_[True, keys[1:] != keys[:-1]]) if n else [], n]
    np.testing.assert_array_equal(run_starts(keys), expected.astype(np.int64))
