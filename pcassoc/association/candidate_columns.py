"""The candidate table's columns, filled in place by parallel compiled passes.

On a 1 km² tile the table has ~18 M rows: the facet members' coordinates, covariance
terms and labels, then the LiDAR points on no facet.  NumPy's strided copies, takes and
``where`` each walk the rows on one core (about 1.2 s in all); these kernels write every
column of a row in one visit, on every core.  They only copy, so the values
are NumPy's to the bit (the variances are squared by NumPy).
"""

from __future__ import annotations

import numpy as np

from .._numba import numba
from ..constants import LAS_CLASS_GROUND, Surface
from ..types import COV6_TERMS, Facets, Points

__all__ = ["fill_member_rows", "fill_point_rows"]

_TERMS = np.array(COV6_TERMS, dtype=np.int64)
_GROUND, _OTHER = int(Surface.GROUND), int(Surface.OTHER)


def fill_member_rows(facets: Facets, xyz: np.ndarray, cov6: np.ndarray, facet_id: np.ndarray,
                     object_id: np.ndarray, surface: np.ndarray, source: np.ndarray,
                     area: np.ndarray) -> None:
    """Write the facet members' rows (the first ``len(facets.point_xyz)`` rows of each
    column, in member order): coordinates (M, 3) m, the six covariance terms (M, 6) m²,
    their facet's id, object and surface, their source row in the cloud, and the area
    each stands for, m² (the facet's area over its members)."""
    per_member = facets.area_m2 / np.maximum(facets.n_points, 1)
    _member_rows(np.ascontiguousarray(facets.point_xyz, dtype=np.float64),
                 np.ascontiguousarray(facets.point_cov, dtype=np.float64),
                 np.ascontiguousarray(facets.point_facet, dtype=np.int64),
                 np.ascontiguousarray(facets.point_source, dtype=np.int64),
                 np.ascontiguousarray(facets.facet_id, dtype=np.int64),
                 np.ascontiguousarray(facets.object_id, dtype=np.int64),
                 np.ascontiguousarray(facets.surface, dtype=np.uint8),
                 np.ascontiguousarray(per_member, dtype=np.float64), _TERMS,
                 xyz, cov6, facet_id, object_id, surface, source, area)


def fill_point_rows(points: Points, index: np.ndarray, sigma_m: float | None, start: int,
                    xyz: np.ndarray, cov6: np.ndarray, surface: np.ndarray,
                    source: np.ndarray) -> None:
    """Write the rows from ``start`` on: the LiDAR points ``index`` (K,) on no facet, each
    σ² I (its own sigma, or ``sigma_m`` for all), ground for class 2, else other."""
    # squared by NumPy in the sigmas' own dtype (a float32 sigma as float32), then widened
    variance = np.square(points.sigma_m[index] if sigma_m is None else np.full(1, sigma_m))
    _point_rows(np.ascontiguousarray(points.xyz, dtype=np.float64),
                np.ascontiguousarray(variance, dtype=np.float64), sigma_m is not None,
                np.ascontiguousarray(points.classification), np.ascontiguousarray(index),
                start, xyz, cov6, surface, source)


@numba.njit(cache=True, nogil=True, parallel=True)
def _member_rows(point_xyz, point_cov, point_facet, point_source, facet_ids, objects,
                 surfaces, per_member, terms, xyz, cov6, facet_id, object_id, surface,
                 source, area):
    for i in numba.prange(len(point_facet)):
        f = point_facet[i]
        for a in range(3):
            xyz[i, a] = point_xyz[i, a]
        for k in range(6):
            cov6[i, k] = point_cov[i, terms[k, 0], terms[k, 1]]
        facet_id[i] = facet_ids[f]
        object_id[i] = objects[f]
        surface[i] = surfaces[f]
        source[i] = point_source[i]
        area[i] = per_member[f]


@numba.njit(cache=True, nogil=True, parallel=True)
def _point_rows(points_xyz, variances, one, classification, index, start, xyz, cov6,
                surface, source):
    for k in numba.prange(len(index)):
        row = start + k
        p = index[k]
        for a in range(3):
            xyz[row, a] = points_xyz[p, a]
        variance = variances[0] if one else variances[k]
        cov6[row, 0] = variance
        cov6[row, 3] = variance
        cov6[row, 5] = variance
        surface[row] = _GROUND if classification[p] == LAS_CLASS_GROUND else _OTHER
        source[row] = p
