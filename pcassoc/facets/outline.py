"""Outline polygons of planar point sets (alpha shapes).

A Delaunay triangulation of the points in the plane, minus triangles with an edge longer
than ``alpha_m``, covers the point set; the edges of exactly one kept triangle are its
outline, which shapely polygonizes.  shapely's own ``concave_hull`` takes only a relative
ratio, which cannot be tied to the point spacing in metres.  The triangulation is the
compiled sweep of :mod:`pcassoc.facets.delaunay` (~10x Qhull's ~3 µs a point on these
sets; matplotlib's and GEOS's triangulations took as long as Qhull), with scipy's Qhull
for the sets it cannot verify; the steps around it are compiled loops too, since every
facet of a tile (~10⁴) is outlined and NumPy's temporaries cost as much as the arithmetic."""

from __future__ import annotations

import math

import numpy as np
import shapely
from scipy.spatial import Delaunay, QhullError

from .._numba import numba
from ..extent import column_min
from .delaunay import delaunay

__all__ = ["alpha_outline"]


#: Cells (of alpha / 3) at least this many cells from every empty cell (Chebyshev) lose
#: their point: see :func:`_thinned`.
DEEP_CELLS = 6
#: A triangle whose circumcentre lies at least this many cells from every empty cell is
#: inside the filled region (see :func:`_thinned`).
INSIDE_CELLS = 4


def _thinned(uv: np.ndarray, cell_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The points the outline needs, and the grid that says where the region is filled.

    Raster cells of ``cell_m`` = alpha / 3; ``depth`` is each cell's Chebyshev distance
    (in cells) to the nearest empty cell.  Kept: every point of a cell next to an empty
    cell (depth 1), the first point of each cell of depth 2 … :data:`DEEP_CELLS` - 1;
    none deeper.  One point a cell keeps neighbours closer than alpha (a diagonal of two
    cells is 0.94 alpha), so the thinned set has the same alpha shape.

    Dropping the deep cells' points as well leaves the outline exactly as it is.  Every
    point inside the circumcircle of a triangle with an edge longer than alpha (radius
    over alpha / 2) lies within alpha of an empty cell, i.e. within 3 cells: such
    triangles, their vertices and their circumcentres stay at depth <= 3 and survive the
    deletion, as does every triangle without a deleted vertex (a Delaunay triangle stays
    Delaunay in a subset).  The triangles that fill the hole left by the deletion tile
    exactly the short triangles that had a deleted vertex; each is short or has its
    circumcentre at depth >= DEEP_CELLS - 1 (its empty circumcircle holds a deep cell and
    so no empty one).  Keeping those with a circumcentre at depth >= :data:`INSIDE_CELLS`
    therefore restores the region, and its boundary edges are the same.  On a ground cell
    (25 m, 0.5 m cells) that takes half the points out of the triangulation.

    Returns the kept points (K, 2), in input order, the (R, C) int32 depth grid and the
    grid's lower-left corner (2,), metres.
    """
    # from 1: a row and column of empty cells around the points
    corner = column_min(uv)
    ij = _cells_from_one(uv, corner, cell_m)
    low = corner - cell_m  # the corner of cell (0, 0), near enough for a centre
    keep, depth = _thin_mask(ij, DEEP_CELLS)
    return uv[keep], depth, low


@numba.njit(cache=True, nogil=True)
def _cells_from_one(uv: np.ndarray, corner: np.ndarray, cell_m: float) -> np.ndarray:
    """(N, 2) int64 ``floor((uv - corner) / cell_m) + 1``, without NumPy's temporaries."""
    ij = np.empty(uv.shape, dtype=np.int64)
    for p in range(len(uv)):
        for k in range(2):
            ij[p, k] = np.int64(math.floor((uv[p, k] - corner[k]) / cell_m)) + 1
    return ij


@numba.njit(cache=True, nogil=True)
def _thin_mask(ij: np.ndarray, deep: int) -> tuple[np.ndarray, np.ndarray]:
    """(N,) bool kept points and the (R, C) depth grid of :func:`_thinned` (``ij`` (N, 2)
    cells, from 1: row and column 0 and the last ones stay empty)."""
    n = len(ij)
    rows, columns = ij[:, 0].max() + 2, ij[:, 1].max() + 2
    big = rows + columns
    depth = np.zeros((rows, columns), dtype=np.int32)
    for p in range(n):
        depth[ij[p, 0], ij[p, 1]] = big
    # two-pass chessboard distance transform: exact for the Chebyshev metric
    for i in range(1, rows - 1):
        for j in range(1, columns - 1):
            if depth[i, j]:
                depth[i, j] = min(depth[i, j], depth[i - 1, j - 1] + 1, depth[i - 1, j] + 1,
                                  depth[i - 1, j + 1] + 1, depth[i, j - 1] + 1)
    for i in range(rows - 2, 0, -1):
        for j in range(columns - 2, 0, -1):
            if depth[i, j]:
                depth[i, j] = min(depth[i, j], depth[i + 1, j + 1] + 1, depth[i + 1, j] + 1,
                                  depth[i + 1, j - 1] + 1, depth[i, j + 1] + 1)
    seen = np.zeros((rows, columns), dtype=np.bool_)
    keep = np.empty(n, dtype=np.bool_)
    for p in range(n):
        i, j = ij[p, 0], ij[p, 1]
        d = depth[i, j]
        if d >= deep:
            keep[p] = False
        elif not seen[i, j]:
            seen[i, j] = True
            keep[p] = True
        else:
            keep[p] = d == 1
    return keep, depth


@numba.njit(cache=True, nogil=True)
def _kept_triangles(uv: np.ndarray, simplices: np.ndarray, alpha_m: float, depth: np.ndarray,
                    low: np.ndarray, cell_m: float, inside: int) -> np.ndarray:
    """(T,) bool: triangles with no edge longer than ``alpha_m`` and a non-zero area, or
    with their circumcentre in a cell of ``depth`` >= ``inside`` (:func:`_thinned`)."""
    kept = np.empty(len(simplices), dtype=np.bool_)
    rows, columns = depth.shape
    for t in range(len(simplices)):
        a, b, c = simplices[t, 0], simplices[t, 1], simplices[t, 2]
        longest = 0.0
        for p, q in ((a, c), (b, a), (c, b)):
            dx, dy = uv[p, 0] - uv[q, 0], uv[p, 1] - uv[q, 1]
            longest = max(longest, math.sqrt(dx * dx + dy * dy))
        bx, by = uv[b, 0] - uv[a, 0], uv[b, 1] - uv[a, 1]
        cx, cy = uv[c, 0] - uv[a, 0], uv[c, 1] - uv[a, 1]
        cross = bx * cy - by * cx
        kept[t] = longest <= alpha_m and abs(cross) > 1e-12
        if not kept[t] and abs(cross) > 1e-12:
            b2, c2 = bx * bx + by * by, cx * cx + cy * cy
            ox = uv[a, 0] + (cy * b2 - by * c2) / (2.0 * cross)
            oy = uv[a, 1] + (bx * c2 - cx * b2) / (2.0 * cross)
            i = math.floor((ox - low[0]) / cell_m)
            j = math.floor((oy - low[1]) / cell_m)
            if 0 <= i < rows and 0 <= j < columns:
                kept[t] = depth[i, j] >= inside
    return kept


def _qhull_delaunay(uv: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """(simplices, neighbors) of Qhull's Delaunay, joggled (``QJ``) where the plain one
    fails; None where both fail.  For the sets the compiled sweep cannot verify."""
    try:
        triangulation = Delaunay(uv)
    except QhullError:
        try:
            triangulation = Delaunay(uv, qhull_options="QJ")
        except QhullError:
            return None
    return triangulation.simplices, triangulation.neighbors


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
    cell_m = alpha_m / 3.0
    uv, depth, low = _thinned(uv, cell_m)
    triangulation = delaunay(uv) or _qhull_delaunay(uv)
    if triangulation is None:
        return None
    simplices, neighbours = triangulation
    kept = _kept_triangles(uv, simplices, float(alpha_m), depth, low, cell_m, INSIDE_CELLS)
    if not kept.any():
        return None
    # the outline is made of the edges of exactly one kept triangle: those of a kept
    # triangle whose neighbour across them (-1: none) is not kept; polygonizing those few
    # segments is ~2x faster than a union of all triangles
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
