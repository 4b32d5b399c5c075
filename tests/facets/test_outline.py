import numpy as np
import pytest

from pcassoc.facets.outline import alpha_outline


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
