"""Merging the tiles' links: the numbering of the keys the tiles report."""

import numpy as np
import pytest

from pcassoc.tile_merge import _rank


@pytest.mark.parametrize("width", [1, 3, 4])
def test_rank_is_the_row_of_each_key_in_the_table_or_minus_one(width):
    rng = np.random.default_rng(width)
    table = np.unique(rng.integers(-3, 4, (200, width)), axis=0)
    # half of them rows of the table, half drawn (some of those in it, some not)
    keys = np.vstack([table[rng.integers(len(table), size=500)],
                      rng.integers(-4, 5, (500, width))])
    rows = {tuple(row): k for k, row in enumerate(table.tolist())}
    expected = [rows.get(tuple(key), -1) for key in keys.tolist()]
    assert -1 in expected and len(set(expected)) > len(table) // 2
    assert _rank(keys, table).tolist() == expected
    # any order of the table's rows: each key still finds its row
    shuffled = rng.permutation(len(table))
    back = np.argsort(shuffled)
    assert _rank(keys, table[shuffled]).tolist() == [
        -1 if e < 0 else int(back[e]) for e in expected]


def test_rank_of_nothing_or_in_an_empty_table():
    assert _rank(np.zeros((0, 3), np.int64), np.ones((2, 3), np.int64)).shape == (0,)
    assert _rank(np.ones((2, 3), np.int64), np.zeros((0, 3), np.int64)).tolist() == [-1, -1]
