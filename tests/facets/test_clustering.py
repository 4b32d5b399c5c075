import numpy as np
import pytest

from pcassoc import InputError
from pcassoc.facets.clustering import cluster_objects, connected_parts, first_cells, raster_cells


def test_two_buildings_separated_by_a_gap():
    rng = np.random.default_rng(0)
    a = rng.random((400, 2)) * [8, 10]
    b = rng.random((400, 2)) * [8, 10] + [10.0, 0]  # 2 m gap
    labels = cluster_objects(np.vstack([a, b]), cell_m=0.5, min_points=50)
    assert len(np.unique(labels[:400])) == 1 and len(np.unique(labels[400:])) == 1
    assert labels[0] != labels[400]


def test_small_clusters_are_noise_and_empty_input():
    xy = np.array([[0.0, 0.0], [50.0, 50.0]])
    assert cluster_objects(xy, 0.5, min_points=2).tolist() == [-1, -1]
    assert cluster_objects(np.zeros((0, 2))).shape == (0,)


def test_raster_is_anchored_at_the_origin_not_at_the_extent():
    # 0.95 and 1.55 lie in cells 1 and 3 of a 0.5 m raster: apart, whatever else is there
    pair = np.array([[0.95, 0.0], [1.55, 0.0]])
    assert connected_parts(pair, 0.5).tolist() == [0, 1]
    far = np.vstack([pair, [[-100.3, 7.0]]])
    labels = connected_parts(far, 0.5)
    assert labels[0] != labels[1]
    np.testing.assert_array_equal(raster_cells(far, 0.5)[:2], raster_cells(pair, 0.5))


def test_objects_are_numbered_by_their_first_cell_and_survive_cropping():
    rng = np.random.default_rng(5)
    blocks = [(84410.3, 447400.1), (84400.2, 447430.7), (84400.2, 447390.0), (84430.9, 447360.4)]
    xy = np.vstack([rng.random((400, 2)) * 6 + corner for corner in blocks])
    labels = cluster_objects(xy, 0.5, min_points=50)
    cells = first_cells(raster_cells(xy, 0.5), labels, labels.max() + 1)
    # numbered in lexicographic order of the first cells
    assert [tuple(c) for c in cells] == sorted(tuple(c) for c in cells)
    assert len(np.unique(labels)) == 4
    # a crop keeping three blocks whole: the same objects and first cells, renumbered
    keep = xy[:, 0] < 84420.0
    sub = cluster_objects(xy[keep], 0.5, min_points=50)
    sub_cells = first_cells(raster_cells(xy[keep], 0.5), sub, sub.max() + 1)
    for old, new in zip(labels[keep], sub):
        assert tuple(cells[old]) == tuple(sub_cells[new])


def test_first_cells_needs_every_label():
    with pytest.raises(InputError, match="labels"):
        first_cells(np.zeros((2, 2), np.int64), np.array([0, 2]), 3)


def test_connected_parts_equal_scipy_components_numbered_by_first_cell():
    """The compiled union-find against scipy's connected components of the same
    8-neighbour cell graph (built here by brute force), parts renumbered by first cell."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    rng = np.random.default_rng(11)
    for _ in range(40):
        n = int(rng.integers(1, 400))
        xy = rng.random((n, 2)) * rng.uniform(1, 25) - rng.uniform(-30, 30, 2)
        cell_m = float(rng.choice([0.5, 1.0, 2.0]))
        cells, inverse = np.unique(raster_cells(xy, cell_m), axis=0, return_inverse=True)
        gap = np.abs(cells[:, None, :] - cells[None, :, :]).max(axis=2)
        a, b = np.nonzero(gap <= 1)
        _, parts = connected_components(coo_matrix((np.ones(len(a)), (a, b))), directed=False)
        # cells are in raster (lexicographic) order: number parts by their first cell
        _, first = np.unique(parts, return_index=True)
        rank = np.empty(len(first), dtype=np.int64)
        rank[np.argsort(first)] = np.arange(len(first))
        expected = rank[parts][inverse.ravel()]
        np.testing.assert_array_equal(connected_parts(xy, cell_m), expected)


def test_first_cells_are_each_labels_lexicographic_minimum():
    # against a sort of (label, i, j): ties in i broken by j, unlabelled points left out
    rng = np.random.default_rng(6)
    cells = rng.integers(-50, 50, (20_000, 2))
    labels = rng.integers(-1, 300, 20_000)
    keep = labels >= 0
    order = np.lexsort((cells[keep, 1], cells[keep, 0], labels[keep]))
    _, first = np.unique(labels[keep][order], return_index=True)
    np.testing.assert_array_equal(first_cells(cells, labels, 300), cells[keep][order[first]])
