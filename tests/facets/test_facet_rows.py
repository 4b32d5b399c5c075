"""The facet table's members: coordinates from the cloud and covariances from each point's
own precision, checked against the covariance model written out independently."""

import numpy as np
import pyproj
import pytest

from pcassoc.facets import extract_facets
from pcassoc.facets.options import FacetParams
from pcassoc.types import Points


def _box_on_ground(sigma_of_point):
    """A flat-roofed 20 m × 10 m box, 9 m high, on flat ground; (N,) sigmas from the
    callable given each point's row."""
    rng = np.random.default_rng(0)
    roof = np.column_stack([rng.random((3000, 2)) * [20, 10], np.full(3000, 9.0)])
    g = rng.random((12000, 2)) * [50, 40] - [15, 15]
    g = g[~((g[:, 0] > 0) & (g[:, 0] < 20) & (g[:, 1] > 0) & (g[:, 1] < 10))]
    xyz = np.vstack([roof, np.column_stack([g, np.zeros(len(g))])]) + [84000, 447000, 0]
    classes = np.r_[np.full(3000, 6), np.full(len(g), 2)].astype(np.uint8)
    sigma = sigma_of_point(np.arange(len(xyz)))
    return Points(xyz, classes, sigma, np.zeros(len(xyz), np.int32),
                  crs=pyproj.CRS("EPSG:7415"))


@pytest.mark.parametrize("covariance", ["anisotropic", "isotropic"])
def test_each_scanned_member_has_its_own_point_s_precision(covariance):
    # three precisions mixed within every facet: each member's covariance must follow
    # its own point's, not its facet's first or most common one
    points = _box_on_ground(lambda row: np.array([0.05, 0.1, 0.2])[row % 3])
    facets = extract_facets(points, FacetParams(covariance=covariance), processes=1)
    scanned = facets.point_source >= 0
    assert scanned.sum() > 10000
    np.testing.assert_array_equal(facets.point_xyz[scanned],
                                  points.xyz[facets.point_source[scanned]])
    sigma = points.sigma_m[facets.point_source[scanned]]
    cov = facets.point_cov[scanned]
    facet = facets.point_facet[scanned]
    normal = facets.normal[facet]
    # a unit vector in each member's plane
    helper = np.where(np.abs(normal[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    along = np.cross(normal, helper)
    along /= np.linalg.norm(along, axis=1, keepdims=True)
    across_var = np.einsum("ki,kij,kj->k", normal, cov, normal)
    along_var = np.einsum("ki,kij,kj->k", along, cov, along)
    if covariance == "isotropic":
        np.testing.assert_allclose(across_var, sigma**2, rtol=1e-12)
        np.testing.assert_allclose(along_var, sigma**2, rtol=1e-12)
    else:
        spacing2 = facets.area_m2[facet] / facets.n_points[facet]
        np.testing.assert_allclose(along_var, spacing2 / 12 + sigma**2, rtol=1e-9)
        np.testing.assert_allclose(across_var, np.maximum(facets.rmse_m[facet], 0.01)**2,
                                   rtol=1e-9)
