import numpy as np

from pcassoc.facets.clustering import cluster_objects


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
