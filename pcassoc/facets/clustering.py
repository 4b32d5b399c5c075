"""Building objects: spatial clustering of building points in plan view.

Clustering is done on a 2-D occupancy raster with :func:`scipy.ndimage.label` rather
than DBSCAN: it is linear in the number of points, needs no neighbour lists (a 1 m ball
holds ~50 AHN points), and is deterministic.  Plan view (x, y) is used so that sparse
facade points, which lie under the roof edge, join the building of their roof.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

__all__ = ["cluster_objects"]


def cluster_objects(xy: np.ndarray, cell_m: float = 0.5, min_points: int = 50) -> np.ndarray:
    """Label connected groups of points in plan view.

    Two points are in the same object when a chain of occupied raster cells of size
    ``cell_m`` (8-connected) joins them, i.e. gaps up to ~``cell_m`` are bridged and gaps
    wider than ~2 ``cell_m`` separate objects.

    Parameters
    ----------
    xy : (N, 2) float64
        Plan coordinates, metres.
    cell_m : float
        Raster cell size, metres.
    min_points : int
        Objects with fewer points are labelled -1 (noise).

    Returns
    -------
    (N,) int64
        Object label 0 … K-1 per point, numbered in raster-scan order of the object's
        first cell (deterministic), or -1.

    Examples
    --------
    >>> import numpy as np
    >>> xy = np.array([[0.0, 0.0], [0.3, 0.0], [10.0, 0.0], [10.2, 0.1]])
    >>> cluster_objects(xy, 0.5, min_points=2).tolist()
    [0, 0, 1, 1]
    """
    n = len(xy)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    origin = xy.min(axis=0)
    ij = np.floor((xy - origin) / cell_m).astype(np.int64)
    shape = tuple(ij.max(axis=0) + 1)
    occupied = np.zeros(shape, dtype=bool)
    occupied[ij[:, 0], ij[:, 1]] = True
    labels_raster, _ = ndimage.label(occupied, structure=np.ones((3, 3), dtype=bool))
    raw = labels_raster[ij[:, 0], ij[:, 1]].astype(np.int64) - 1
    counts = np.bincount(raw)
    keep = counts >= min_points
    new_label = np.full(len(counts), -1, dtype=np.int64)
    new_label[keep] = np.arange(int(keep.sum()))
    return new_label[raw]
