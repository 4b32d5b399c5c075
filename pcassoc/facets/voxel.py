"""Voxel-grid downsampling of LiDAR points.

Done with numpy integer grid keys rather than open3d's ``voxel_down_sample``: it keeps
per-point attributes (class, sigma, tile) without a round trip through open3d, is
deterministic, and measured ~3x faster here on AHN-like tiles.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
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
        One point per occupied (voxel, class) cell, ordered by cell key (deterministic).
        Its sigma is the mean sigma of the merged points (a mean of n points is more
        precise, but LiDAR errors within a few decimetres are correlated, so no 1/sqrt(n)
        is applied).  Its tile is the tile of one of the cell's points (the same for the same input).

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
    origin = points.xyz.min(axis=0)
    cell = np.floor((points.xyz - origin) / voxel_m).astype(np.int64)
    # pack (class, i, j, k) into one int64 so a 1-D sort groups the cells (a row-wise
    # np.unique(axis=0) is ~10x slower); 18 bits per axis cover 65 km at 0.25 m
    if cell.max(initial=0) >= 1 << _AXIS_BITS:
        raise InputError(
            f"voxel size {voxel_m} m: the cloud spans more than {1 << _AXIS_BITS} voxels "
            "along an axis; use a larger voxel or split the tiles"
        )
    keys = (points.classification.astype(np.int64) << (3 * _AXIS_BITS)) | (
        (cell[:, 0] << (2 * _AXIS_BITS)) | (cell[:, 1] << _AXIS_BITS) | cell[:, 2]
    )
    # one sort gives the groups, their first points and (by reduceat) their sums;
    # cheaper than np.unique with inverse indices plus bincount
    order = np.argsort(keys)  # introsort: deterministic for the same input, 2x a stable sort
    sorted_keys = keys[order]
    starts = np.flatnonzero(np.r_[True, sorted_keys[1:] != sorted_keys[:-1]])
    counts = np.diff(np.r_[starts, len(keys)])
    first = order[starts]
    # column by column: reduceat over contiguous 1-D arrays is 2x reduceat over rows
    mean = np.column_stack(
        [np.add.reduceat(points.xyz[order, axis], starts) for axis in range(3)]
    ) / counts[:, None]
    sigma = np.add.reduceat(points.sigma_m[order], starts) / counts
    return Points(
        mean,
        points.classification[first],
        sigma,
        points.tile[first],
        points.tiles,
        points.crs,
    )
