"""Outline polygons of planar point sets (alpha shapes).

A Delaunay triangulation (scipy/Qhull) of the points in the plane, minus triangles with an
edge longer than ``alpha_m``, covers the point set; the edges of exactly one kept triangle
are its outline, which shapely polygonizes.  shapely's own ``concave_hull`` takes only a
relative ratio, which cannot be tied to the point spacing in metres.  Qhull's Delaunay
(~3.5 µs a point, measured here; matplotlib's and GEOS's triangulations took as long) is
most of the time; the steps around it are compiled loops, since every facet of a tile
(~10⁴) is outlined and NumPy's temporaries cost as much as the arithmetic.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from scipy.spatial import Delaunay, QhullError

from .._numba import numba

__all__ = ["alpha_outline"]


def _thin_interior(uv: np.ndarray, cell_m: float) -> np.ndarray:
    """Keep every point of boundary raster cells and one point per interior cell.

    The outline depends only on points near the boundary; one point per interior cell of
    ``alpha / 3`` keeps neighbours closer than alpha (cell diagonal of two cells: 0.94
    alpha), so the interior stays filled while Delaunay and the union get 3-10x fewer
    points.
    """
    ij = np.floor((uv - uv.min(axis=0)) / cell_m).astype(np.int64) + 1
    return uv[_thin_mask(ij)]


@numba.njit(cache=True, nogil=True)
def _thin_mask(ij: np.ndarray) -> np.ndarray:
    """(N,) bool: the first point of each cell, and every point of a cell with an empty
    cell among its 8 neighbours (``ij`` (N, 2) cells, from 1: row and column 0 and the
    last ones stay empty)."""
    n = len(ij)
    rows, columns = ij[:, 0].max() + 2, ij[:, 1].max() + 2
    occupied = np.zeros((rows, columns), dtype=np.bool_)
    for p in range(n):
        occupied[ij[p, 0], ij[p, 1]] = True
    seen = np.zeros((rows, columns), dtype=np.bool_)
    keep = np.empty(n, dtype=np.bool_)
    for p in range(n):
        i, j = ij[p, 0], ij[p, 1]
        if not seen[i, j]:
            seen[i, j] = True
            keep[p] = True
            continue
        interior = True
        for di in range(-1, 2):
            for dj in range(-1, 2):
                interior &= occupied[i + di, j + dj]
        keep[p] = not interior
    return keep


@numba.njit(cache=True, nogil=True)
def _short_triangles(uv: np.ndarray, simplices: np.ndarray, alpha_m: float) -> np.ndarray:
    """(T,) bool: triangles with no edge longer than ``alpha_m`` and a non-zero area."""
    kept = np.empty(len(simplices), dtype=np.bool_)
    for t in range(len(simplices)):
        a, b, c = simplices[t, 0], simplices[t, 1], simplices[t, 2]
        longest = 0.0
        for p, q in ((a, c), (b, a), (c, b)):
            dx, dy = uv[p, 0] - uv[q, 0], uv[p, 1] - uv[q, 1]
            longest = max(longest, math.sqrt(dx * dx + dy * dy))
        cross = (uv[b, 0] - uv[a, 0]) * (uv[c, 1] - uv[a, 1]) - (
            uv[b, 1] - uv[a, 1]) * (uv[c, 0] - uv[a, 0])
        kept[t] = longest <= alpha_m and abs(cross) > 1e-12
    return kept


def alpha_outline(
    uv: np.ndarray, alpha_m: float, simplify_m: float = 0.0
) -> shapely.Polygon | None:
    """Largest polygon of the alpha shape of 2-D points.

    Parameters
    ----------
    uv : (N, 2) float64
        In-plane coordinates, metres (centre them first for precision).
    alpha_m : float
        Longest triangle edge kept, metres (a few times the point spacing).
    simplify_m : float
        Douglas-Peucker tolerance applied to the result, metres (0: none).

    Returns
    -------
    shapely.Polygon or None
        The largest connected polygon (holes kept), or None for fewer than 3 points or
        when no triangle is short enough.

    Examples
    --------
    >>> import numpy as np
    >>> g = np.stack(np.meshgrid(np.arange(5.0), np.arange(3.0)), -1).reshape(-1, 2)
    >>> round(alpha_outline(g, 1.5).area, 6)
    8.0
    """
    if len(uv) < 3:
        return None
    uv = _thin_interior(uv, alpha_m / 3.0)
    try:
        triangulation = Delaunay(uv)
    except QhullError:
        try:
            triangulation = Delaunay(uv, qhull_options="QJ")
        except QhullError:
            return None
    simplices = triangulation.simplices
    kept = _short_triangles(uv, simplices, float(alpha_m))
    if not kept.any():
        return None
    # the outline is made of the edges of exactly one kept triangle: those of a kept
    # triangle whose neighbour across them (Qhull's, -1: none) is not kept; polygonizing
    # those few segments is ~2x faster than a union of all triangles
    neighbours = triangulation.neighbors
    across_kept = np.where(neighbours >= 0, kept[neighbours], False)
    triangle, corner = np.nonzero(kept[:, None] & ~across_kept)
    # the edge opposite each corner, as (lower, higher) vertex, in the order of those keys
    a = simplices[triangle, (corner + 1) % 3].astype(np.int64)
    b = simplices[triangle, (corner + 2) % 3].astype(np.int64)
    n = np.int64(len(uv))
    boundary = np.sort(np.minimum(a, b) * n + np.maximum(a, b))
    segments = uv[np.column_stack([boundary // n, boundary % n])]
    union = shapely.polygonize(shapely.linestrings(segments))
    if simplify_m > 0:
        union = shapely.simplify(union, simplify_m, preserve_topology=True)
    parts = list(union.geoms) if hasattr(union, "geoms") else [union]
    parts = [p for p in parts if isinstance(p, shapely.Polygon) and not p.is_empty]
    if not parts:
        return None
    return max(parts, key=lambda p: p.area)
