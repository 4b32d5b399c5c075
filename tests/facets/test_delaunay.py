"""The compiled Delaunay triangulation, against scipy's Qhull and brute-force checks."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import ConvexHull, Delaunay

from pcassoc.facets import outline
from pcassoc.facets.delaunay import _verified, delaunay


def _triangle_set(simplices: np.ndarray) -> set[tuple[int, ...]]:
    return {tuple(sorted(t)) for t in simplices.tolist()}


def _empty_circumcircles(uv: np.ndarray, simplices: np.ndarray) -> bool:
    """Every triangle's circumcircle holds no point strictly inside (brute force)."""
    a, b, c = uv[simplices[:, 0]], uv[simplices[:, 1]], uv[simplices[:, 2]]
    d = 2 * (a[:, 0] * (b[:, 1] - c[:, 1]) + b[:, 0] * (c[:, 1] - a[:, 1])
             + c[:, 0] * (a[:, 1] - b[:, 1]))
    a2, b2, c2 = (a ** 2).sum(1), (b ** 2).sum(1), (c ** 2).sum(1)
    ox = (a2 * (b[:, 1] - c[:, 1]) + b2 * (c[:, 1] - a[:, 1]) + c2 * (a[:, 1] - b[:, 1])) / d
    oy = (a2 * (c[:, 0] - b[:, 0]) + b2 * (a[:, 0] - c[:, 0]) + c2 * (b[:, 0] - a[:, 0])) / d
    r2 = (a[:, 0] - ox) ** 2 + (a[:, 1] - oy) ** 2
    inside = (uv[None, :, 0] - ox[:, None]) ** 2 + (uv[None, :, 1] - oy[:, None]) ** 2
    return bool(np.all(inside >= r2[:, None] * (1 - 1e-9)))


@pytest.mark.parametrize("seed", range(6))
def test_random_points_give_qhulls_triangles_and_neighbours(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 4000))
    uv = rng.normal(size=(n, 2)) * rng.uniform(0.05, 80.0)
    simplices, neighbors = delaunay(uv)
    qhull = Delaunay(uv)
    assert _triangle_set(simplices) == _triangle_set(qhull.simplices)
    # the triangle across from each corner is the same triangle as Qhull's
    index = {tuple(sorted(t)): k for k, t in enumerate(qhull.simplices.tolist())}
    for t, corners in enumerate(simplices.tolist()):
        k = index[tuple(sorted(corners))]
        for j, vertex in enumerate(corners):
            theirs = qhull.neighbors[k, list(qhull.simplices[k]).index(vertex)]
            ours = neighbors[t, j]
            assert (ours < 0) == (theirs < 0)
            if ours >= 0:
                assert sorted(simplices[ours]) == sorted(qhull.simplices[theirs])
    # counter-clockwise, as documented
    a, b, c = uv[simplices[:, 0]], uv[simplices[:, 1]], uv[simplices[:, 2]]
    cross = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    assert np.all(cross > 0)


def test_a_regular_grid_is_a_delaunay_triangulation_of_its_hull():
    # every cell's four corners are cocircular: the diagonals may differ from Qhull's,
    # but each triangle's circumcircle is empty and the triangles tile the hull
    g = np.stack(np.meshgrid(np.arange(30.0), np.arange(17.0)), -1).reshape(-1, 2) * 0.5
    simplices, _ = delaunay(g)
    assert len(simplices) == len(Delaunay(g).simplices) == 2 * 29 * 16
    assert _empty_circumcircles(g, simplices)
    a, b, c = g[simplices[:, 0]], g[simplices[:, 1]], g[simplices[:, 2]]
    area = 0.5 * np.abs((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1])
                        - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))
    assert area.sum() == pytest.approx(ConvexHull(g).volume, rel=1e-12)


def test_duplicates_are_triangulated_once_and_collinear_points_refused():
    rng = np.random.default_rng(7)
    uv = rng.uniform(0, 10, size=(300, 2))
    doubled = np.concatenate([uv, uv[:40]])[rng.permutation(340)]
    simplices, _ = delaunay(doubled)

    def corners(points, triangles):
        return {tuple(sorted(map(tuple, points[t].tolist()))) for t in triangles}

    assert corners(doubled, simplices) == corners(uv, Delaunay(uv).simplices)
    line = np.column_stack([np.arange(10.0), 2 * np.arange(10.0)])
    assert delaunay(line) is None
    assert delaunay(np.zeros((5, 2))) is None


def test_the_verification_rejects_a_flipped_diagonal():
    # a convex quadrilateral: the Delaunay diagonal passes, the other one does not
    uv = np.array([[0.0, 0.0], [4.0, 0.0], [4.2, 1.0], [0.0, 1.0]])
    good = delaunay(uv)
    assert good is not None
    triangles = np.array([0, 1, 2, 0, 2, 3], dtype=np.int32)
    twins = np.array([-1, -1, 3, 2, -1, -1], dtype=np.int32)
    flipped = np.array([0, 1, 3, 1, 2, 3], dtype=np.int32)
    flipped_twins = np.array([-1, 5, -1, -1, -1, 1], dtype=np.int32)
    delaunay_diagonal_is_0_2 = _triangle_set(good[0]) == {(0, 1, 2), (0, 2, 3)}
    assert _verified(uv, triangles, twins) == delaunay_diagonal_is_0_2
    assert _verified(uv, flipped, flipped_twins) != delaunay_diagonal_is_0_2


@pytest.mark.parametrize("seed", range(4))
def test_alpha_outlines_are_the_same_with_qhulls_triangles(seed, monkeypatch):
    rng = np.random.default_rng(100 + seed)
    # a roof-like patch with a notch and a hole, at LiDAR spacing
    uv = rng.uniform(-6, 6, size=(3000, 2))
    uv = uv[~((uv[:, 0] > 2) & (uv[:, 1] > 2)) & ~(np.hypot(uv[:, 0] + 2, uv[:, 1]) < 1.2)]
    ours = outline.alpha_outline(uv, 0.9)
    monkeypatch.setattr(outline, "delaunay", lambda _uv: None)
    theirs = outline.alpha_outline(uv, 0.9)
    assert ours is not None and theirs is not None
    assert ours.equals_exact(theirs, 0.0)
