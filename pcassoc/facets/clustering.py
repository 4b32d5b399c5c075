"""Connected parts of point sets on a raster, and building objects in plan view.

Connectivity is computed on the occupied cells only (sorted cell keys, neighbours found by
binary search, components by union-find in one compiled pass), not on a dense raster of
the bounding box: memory follows the number of points, so two tiles kilometres apart or
one stray point cost nothing.  The pass is compiled because it runs for every plane of
every building (~10⁴ calls a tile): scipy's ``connected_components`` on a sparse graph
took ~1 ms a call in set-up alone, most of the time.  It needs no neighbour lists (a 1 m ball
holds ~50 AHN points), is linear-logarithmic and deterministic, which is why it is used
instead of DBSCAN.

Rasters are anchored at the coordinate origin: cell (i, j) covers
[i·cell, (i+1)·cell) × [j·cell, (j+1)·cell).  Cell boundaries therefore do not move with
the extent of the cloud, and a tile of a scene sees the same cells as the whole scene.
"""

from __future__ import annotations

import numpy as np

from .._numba import numba
from ..errors import InputError
from ..extent import column_min
from ..sorting import stable_order

__all__ = ["cluster_objects", "connected_parts", "first_cells", "raster_cells"]

# half of the 8-neighbourhood, (di, dj): the other half is the same edges seen from the
# other cell
_NEIGHBOURS = np.array([[0, 1], [1, -1], [1, 0], [1, 1]], dtype=np.int64)


def raster_cells(xy: np.ndarray, cell_m: float) -> np.ndarray:
    """Raster cell (i, j) = floor(xy / cell_m) of each point, anchored at the origin.

    Parameters
    ----------
    xy : (N, 2) float64
        Coordinates, metres (CRS coordinates, or in-plane coordinates of a facet).
    cell_m : float
        Raster cell size, metres.

    Returns
    -------
    (N, 2) int64
        Cell indices; negative for negative coordinates.

    Examples
    --------
    >>> import numpy as np
    >>> raster_cells(np.array([[84400.2, 447350.7], [-0.1, 0.0]]), 0.5).tolist()
    [[168800, 894701], [-1, 0]]
    """
    return np.floor(np.asarray(xy, dtype=np.float64) / cell_m).astype(np.int64)


def first_cells(cells: np.ndarray, labels: np.ndarray, n_labels: int) -> np.ndarray:
    """First cell in raster order (lexicographic (i, j) minimum) of each label.

    Parameters
    ----------
    cells : (N, 2) int64
        Cell of each point (:func:`raster_cells`).
    labels : (N,) int64
        Label per point, 0 … ``n_labels`` - 1, or -1 (ignored).
    n_labels : int
        Number of labels; every label must occur.

    Returns
    -------
    (n_labels, 2) int64

    Examples
    --------
    >>> import numpy as np
    >>> cells = np.array([[3, 1], [2, 5], [2, 4], [7, 0]])
    >>> first_cells(cells, np.array([0, 0, 0, 1]), 2).tolist()
    [[2, 4], [7, 0]]
    """
    best, seen = _first_cells(np.asarray(cells, dtype=np.int64),
                              np.asarray(labels, dtype=np.int64), int(n_labels))
    if seen != n_labels:
        raise InputError(f"labels: expected each of 0 … {n_labels - 1} to occur, found "
                         f"{seen} distinct labels")
    return best


@numba.njit(cache=True, nogil=True)
def _first_cells(cells, labels, n_labels):
    """(L, 2) lexicographic minimum cell of each label and the number of labels seen: one
    pass, no sort (a label out of 0 … L − 1 other than −1 counts as not seen)."""
    best = np.zeros((n_labels, 2), dtype=np.int64)
    found = np.zeros(n_labels, dtype=np.bool_)
    for p in range(len(labels)):
        label = labels[p]
        if label < 0 or label >= n_labels:
            continue
        i, j = cells[p, 0], cells[p, 1]
        if not found[label] or i < best[label, 0] or (i == best[label, 0]
                                                       and j < best[label, 1]):
            best[label, 0], best[label, 1] = i, j
            found[label] = True
    return best, int(found.sum())


def connected_parts(xy: np.ndarray, cell_m: float) -> np.ndarray:
    """Labels of 8-connected parts of 2-D points on a raster of ``cell_m``.

    The raster is anchored at the origin (:func:`raster_cells`), so the parts of a point
    set do not depend on other points far away.

    Parameters
    ----------
    xy : (N, 2) float64
        Coordinates, metres (plan view, or in-plane coordinates of a facet).
    cell_m : float
        Raster cell size, metres.

    Returns
    -------
    (N,) int64
        Part label 0 … K-1 per point, numbered in raster order (lexicographic (i, j)) of
        each part's first cell.

    Examples
    --------
    >>> import numpy as np
    >>> connected_parts(np.array([[0.0, 0.0], [0.4, 0.4], [5.0, 5.0]]), 0.5).tolist()
    [0, 0, 1]
    """
    if len(xy) == 0:
        return np.zeros(0, dtype=np.int64)
    ij = raster_cells(xy, cell_m)
    ij -= column_min(ij)  # keys only: a shift keeps the raster order of the cells
    width = int(ij[:, 1].max()) + 3  # room for j - 1 and j + 1 without wrapping
    keys = ij[:, 0] * width + (ij[:, 1] + 1)
    order, _ = stable_order(keys)  # in parallel for a tile's building points
    return _parts_of_keys(keys, order, _NEIGHBOURS[:, 0] * width + _NEIGHBOURS[:, 1])


@numba.njit(cache=True, nogil=True)
def _root(parent: np.ndarray, k: int) -> int:
    while parent[k] != k:
        parent[k] = parent[parent[k]]  # path halving
        k = parent[k]
    return k


@numba.njit(cache=True, nogil=True)
def _parts_of_keys(keys: np.ndarray, order: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """Part label (N,) of each point from its cell key (N,) int64 (``order`` (N,): the
    keys' stable sort); ``steps``: the key offsets of half the neighbourhood.  Parts are
    numbered in key order of their first cell, which is raster order."""
    n = len(keys)
    cells = np.empty(n, dtype=np.int64)
    cell_of = np.empty(n, dtype=np.int64)
    m = 0
    for r in range(n):
        key = keys[order[r]]
        if m == 0 or cells[m - 1] != key:
            cells[m] = key
            m += 1
        cell_of[order[r]] = m - 1
    cells = cells[:m]
    parent = np.arange(m)
    for c in range(m):
        for step in steps:
            wanted = cells[c] + step
            found = np.searchsorted(cells, wanted)
            if found < m and cells[found] == wanted:
                a, b = _root(parent, c), _root(parent, found)
                if a != b:
                    parent[max(a, b)] = min(a, b)
    # the cells in raster order: a part's number is given at its first cell
    label = np.full(m, -1, dtype=np.int64)
    cell_label = np.empty(m, dtype=np.int64)
    parts = 0
    for c in range(m):
        root = _root(parent, c)
        if label[root] < 0:
            label[root] = parts
            parts += 1
        cell_label[c] = label[root]
    return cell_label[cell_of]


def cluster_objects(xy: np.ndarray, cell_m: float = 0.5, min_points: int = 50) -> np.ndarray:
    """Label connected groups of points in plan view (building objects).

    Two points are in the same object when a chain of occupied raster cells of size
    ``cell_m`` (8-connected, anchored at the origin) joins them, i.e. gaps up to
    ~``cell_m`` are bridged and gaps wider than ~2 ``cell_m`` separate objects.  Plan view
    is used so that sparse facade points, which lie under the roof edge, join the building
    of their roof.  An object depends only on its own points: cropping the cloud leaves
    every object that lies wholly inside the crop unchanged (up to its number).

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
        (deterministic; :func:`first_cells` gives those cells), or -1.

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
