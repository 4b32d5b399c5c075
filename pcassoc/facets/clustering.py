"""Connected parts of point sets on a raster, and building objects in plan view.

Connectivity is computed on the occupied cells only (sorted cell keys, neighbours found by
binary search, components by :func:`scipy.sparse.csgraph.connected_components`), not on a
dense raster of the bounding box: memory follows the number of points, so two tiles
kilometres apart or one stray point cost nothing.  It needs no neighbour lists (a 1 m ball
holds ~50 AHN points), is linear-logarithmic and deterministic, which is why it is used
instead of DBSCAN.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

__all__ = ["cluster_objects", "connected_parts"]

# half of the 8-neighbourhood: the other half is the same edges seen from the other cell
_NEIGHBOURS = ((0, 1), (1, -1), (1, 0), (1, 1))


def connected_parts(xy: np.ndarray, cell_m: float) -> np.ndarray:
    """Labels of 8-connected parts of 2-D points on a raster of ``cell_m``.

    Parameters
    ----------
    xy : (N, 2) float64
        Coordinates, metres (plan view, or in-plane coordinates of a facet).
    cell_m : float
        Raster cell size, metres.

    Returns
    -------
    (N,) int64
        Part label 0 … K-1 per point, numbered in raster order of each part's first cell.

    Examples
    --------
    >>> import numpy as np
    >>> connected_parts(np.array([[0.0, 0.0], [0.4, 0.4], [5.0, 5.0]]), 0.5).tolist()
    [0, 0, 1]
    """
    if len(xy) == 0:
        return np.zeros(0, dtype=np.int64)
    ij = np.floor((xy - xy.min(axis=0)) / cell_m).astype(np.int64)
    width = int(ij[:, 1].max()) + 3  # room for j - 1 and j + 1 without wrapping
    keys = ij[:, 0] * width + (ij[:, 1] + 1)
    cells, inverse = np.unique(keys, return_inverse=True)
    sources, targets = [], []
    for di, dj in _NEIGHBOURS:
        wanted = cells + di * width + dj
        found = np.minimum(np.searchsorted(cells, wanted), len(cells) - 1)
        hit = cells[found] == wanted
        sources.append(np.flatnonzero(hit))
        targets.append(found[hit])
    a, b = np.concatenate(sources), np.concatenate(targets)
    graph = coo_matrix((np.ones(len(a), dtype=np.int8), (a, b)), shape=(len(cells), len(cells)))
    _, labels = connected_components(graph, directed=False)
    return labels.astype(np.int64)[inverse.ravel()]


def cluster_objects(xy: np.ndarray, cell_m: float = 0.5, min_points: int = 50) -> np.ndarray:
    """Label connected groups of points in plan view (building objects).

    Two points are in the same object when a chain of occupied raster cells of size
    ``cell_m`` (8-connected) joins them, i.e. gaps up to ~``cell_m`` are bridged and gaps
    wider than ~2 ``cell_m`` separate objects.  Plan view is used so that sparse facade
    points, which lie under the roof edge, join the building of their roof.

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
        Object label 0 … K-1 per point, in raster order of the object's first cell
        (deterministic), or -1.

    Examples
    --------
    >>> import numpy as np
    >>> xy = np.array([[0.0, 0.0], [0.3, 0.0], [10.0, 0.0], [10.2, 0.1]])
    >>> cluster_objects(xy, 0.5, min_points=2).tolist()
    [0, 0, 1, 1]
    """
    if len(xy) == 0:
        return np.zeros(0, dtype=np.int64)
    raw = connected_parts(xy, cell_m)
    counts = np.bincount(raw)
    keep = counts >= min_points
    new_label = np.full(len(counts), -1, dtype=np.int64)
    new_label[keep] = np.arange(int(keep.sum()))
    return new_label[raw]
