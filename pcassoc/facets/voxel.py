"""Voxel-grid downsampling of LiDAR points.

Done with integer grid keys (a compiled pass, a parallel stable radix sort, a parallel
compiled reduction) rather
than open3d's ``voxel_down_sample``: it keeps per-point attributes (class, sigma, tile)
without a round trip through open3d, is deterministic, anchors the voxels at the CRS
origin (tiles give the voxels of the merged scene) and measured faster here on AHN-like
tiles (benchmarks/bench_lidar.py prints the ratio).
"""

from __future__ import annotations

import math

import numpy as np

from .._numba import numba
from ..errors import InputError
from ..extent import column_max, column_min
from ..sorting import run_starts, stable_order
from ..types import Points

__all__ = ["voxel_downsample"]

_AXIS_BITS = 18


def voxel_downsample(points: Points, voxel_m: float) -> Points:
    """Replace the points of each (voxel, class) cell by their mean.

    Points of different classes never merge, so a voxel on a roof edge keeps its
    building and its ground point apart.

    Parameters
    ----------
    points : Points
        Input cloud, (N, 3) coordinates in metres.
    voxel_m : float
        Edge of the cubic voxel, metres; 0 returns ``points`` unchanged.

    Returns
    -------
    Points
        One point per occupied (voxel, class) cell, ordered by class, then voxel (i, j,
        k); voxels are the cubes ``[i, i + 1) × [j, j + 1) × [k, k + 1)`` times
        ``voxel_m`` in CRS coordinates, so a crop of the cloud keeps the voxels (and
        means) of the whole wherever it holds all of a voxel's points.  The mean is
        summed in input order.  Its sigma is the mean sigma of the merged points (a mean
        of n points is more precise, but LiDAR errors within a few decimetres are
        correlated, so no 1/sqrt(n) is applied).  Its tile is the tile of the cell's
        first point in input order.

    Examples
    --------
    >>> import numpy as np
    >>> from pcassoc.types import Points
    >>> xyz = np.array([[0.01, 0.0, 0.0], [0.02, 0.0, 0.0], [5.0, 0.0, 0.0]])
    >>> p = Points(xyz, np.array([2, 2, 2], np.uint8), np.full(3, 0.1), np.zeros(3, np.int32))
    >>> len(voxel_downsample(p, 0.25))
    2
    """
    if voxel_m < 0 or not np.isfinite(voxel_m):
        raise InputError(f"voxel size: expected a finite value >= 0 m, got {voxel_m}")
    if voxel_m == 0 or len(points) == 0:
        return points
    xyz = np.ascontiguousarray(points.xyz, dtype=np.float64)
    # cells anchored at the CRS origin (multiples of voxel_m), so a tile read with a halo
    # gets the same voxels, and the same means, as the merged scene
    low = np.floor(column_min(xyz) / voxel_m).astype(np.int64)
    # the floor is monotonic: the highest cell is the highest point's
    span = np.floor(column_max(xyz) / voxel_m).astype(np.int64) - low + 1
    keys = np.empty(len(xyz), dtype=np.int64)
    if np.any(span > 1 << _AXIS_BITS) or not _voxel_keys(
            xyz, points.classification, float(voxel_m), low, span, keys):
        raise InputError(
            f"voxel size {voxel_m} m: the cloud spans more than {1 << _AXIS_BITS} voxels "
            "along an axis; use a larger voxel or split the tiles"
        )
    # stable: the points of a voxel are summed in input order, which a tile and the
    # merged scene share (read_lidar's block order)
    order, sorted_keys = stable_order(keys)
    del keys
    start = run_starts(sorted_keys)
    del sorted_keys
    mean, sigma, first = _voxel_means(order, start, xyz,
                                      np.ascontiguousarray(points.sigma_m, dtype=np.float64))
    return Points(
        mean,
        points.classification[first],
        sigma,
        points.tile[first],
        points.tiles,
        points.crs,
    )


@numba.njit(cache=True, nogil=True, parallel=True)
def _voxel_keys(xyz, classification, voxel_m, low, span, keys) -> bool:
    """The (class, i, j, k) of each point's voxel as one int64 in ``keys`` (N,), in the
    order of the tuples: ``((class · span₀ + i) · span₁ + j) · span₂ + k`` with the cell
    indices relative to ``low`` (3,) and below ``span`` (3,) (at most 2¹⁸ each, so the
    key fits 62 bits); False when a point falls outside (a NaN coordinate).

    Compiled: one pass instead of NumPy's floor, cast, subtract and shifts over (N, 3)
    temporaries (2.8 s → ~0.2 s on 24 M points); compact, so the sort has fewer bits.
    """
    bad = 0
    for p in numba.prange(len(keys)):
        key = np.int64(classification[p])
        for axis in range(3):
            value = xyz[p, axis] / voxel_m
            cell = np.int64(math.floor(value)) - low[axis] if math.isfinite(value) else -1
            if cell < 0 or cell >= span[axis]:
                bad += 1
                cell = 0
            key = key * span[axis] + cell
        keys[p] = key
    return bad == 0


@numba.njit(cache=True, nogil=True, parallel=True)
def _voxel_means(order, start, xyz, sigma):
    """Mean position (V, 3) and sigma (V,) of the points ``order[start[v]:start[v + 1]]``
    of each voxel v, summed in that order, and its first point (V,)."""
    n = len(start) - 1
    mean = np.empty((n, 3))
    mean_sigma = np.empty(n)
    first = np.empty(n, dtype=np.int64)
    for v in numba.prange(n):
        sx = sy = sz = ss = 0.0
        for q in range(start[v], start[v + 1]):
            r = order[q]
            sx += xyz[r, 0]
            sy += xyz[r, 1]
            sz += xyz[r, 2]
            ss += sigma[r]
        count = start[v + 1] - start[v]
        mean[v, 0], mean[v, 1], mean[v, 2] = sx / count, sy / count, sz / count
        mean_sigma[v] = ss / count
        first[v] = order[start[v]]
    return mean, mean_sigma, first
