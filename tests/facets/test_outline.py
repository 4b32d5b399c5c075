import numpy as np
import pytest

from pcassoc.facets.outline import DEEP_CELLS, _thinned, alpha_outline


def test_alpha_outline_of_an_l_shape_is_concave():
    rng = np.random.default_rng(4)
    uv = rng.random((6000, 2)) * 20
    uv = uv[~((uv[:, 0] > 10) & (uv[:, 1] > 10))]  # L: 300 m²
    polygon = alpha_outline(uv - uv.mean(axis=0), 1.5)
    assert polygon.area == pytest.approx(300, rel=0.03)
    assert polygon.convex_hull.area > 1.1 * polygon.area  # hull of the L: 350 m²


def test_degenerate_inputs():
    assert alpha_outline(np.zeros((2, 2)), 1.0) is None
    collinear = np.column_stack([np.arange(10.0), np.zeros(10)])
    assert alpha_outline(collinear, 2.0) is None or alpha_outline(collinear, 2.0).area < 1e-6


@pytest.mark.parametrize("shape", ["l", "annulus", "sparse", "dense"])
def test_outline_is_the_union_of_the_short_delaunay_triangles(shape):
    """Against the definition, on all points (no thinning): the largest polygon of the
    union of Delaunay triangles whose edges are all within alpha."""
    import shapely
    from scipy.spatial import Delaunay

    rng = np.random.default_rng({"l": 1, "annulus": 2, "sparse": 3, "dense": 4}[shape])
    uv = rng.random((5000, 2)) * 20 - 10
    if shape == "dense":
        # 40 points per m², a courtyard and a notch: wide interiors with no empty cell,
        # whose points the triangulation leaves out (cells deeper than DEEP_CELLS)
        uv = rng.random((36_000, 2)) * 30 - 15
        uv = uv[~((np.abs(uv[:, 0] - 3) < 4) & (np.abs(uv[:, 1] + 2) < 3))]
        uv = uv[~((uv[:, 0] > 10) & (np.abs(uv[:, 1]) < 1.2))]
        depth = _thinned(uv, 0.5)[1]
        assert (depth >= DEEP_CELLS).sum() > 1000
    elif shape == "l":
        uv = uv[~((uv[:, 0] > 0) & (uv[:, 1] > 0))]
    elif shape == "annulus":
        radius = np.hypot(*uv.T)
        uv = uv[(radius > 4) & (radius < 9.5)]
    else:
        uv = uv[:400]  # ~1 point per m²: alpha 1.5 m leaves ragged edges and holes
    alpha_m = 1.5
    triangles = uv[Delaunay(uv).simplices]
    longest = np.linalg.norm(triangles - np.roll(triangles, 1, axis=1), axis=2).max(axis=1)
    union = shapely.union_all(shapely.polygons(triangles[longest <= alpha_m]))
    parts = list(union.geoms) if hasattr(union, "geoms") else [union]
    expected = max(parts, key=lambda p: p.area)
    polygon = alpha_outline(uv, alpha_m)
    assert len(polygon.interiors) == len(expected.interiors)
    assert polygon.symmetric_difference(expected).area < 1e-9 * expected.area
