"""Outline polygons of planar point sets (alpha shapes).

A Delaunay triangulation (scipy/Qhull) of the points in the plane, minus triangles with an
edge longer than ``alpha_m``, covers the point set; the edges of exactly one kept triangle
are its outline, which shapely polygonizes.  shapely's own ``concave_hull`` takes only a relative ratio, which
cannot be tied to the point spacing in metres.
"""

from __future__ import annotations

import numpy as np
import shapely
from scipy.ndimage import binary_erosion
from scipy.spatial import Delaunay, QhullError

__all__ = ["alpha_outline"]

_NEIGHBOURS_3X3 = np.ones((3, 3), dtype=bool)


def _thin_interior(uv: np.ndarray, cell_m: float) -> np.ndarray:
    """Keep every point of boundary raster cells and one point per interior cell.

    The outline depends only on points near the boundary; one point per interior cell of
    ``alpha / 3`` keeps neighbours closer than alpha (cell diagonal of two cells: 0.94
    alpha), so the interior stays filled while Delaunay and the union get 3-10x fewer
    points.
    """
    ij = np.floor((uv - uv.min(axis=0)) / cell_m).astype(np.int64) + 1
    shape = tuple(ij.max(axis=0) + 2)  # an empty margin of one cell all round
    occupied = np.zeros(shape, dtype=bool)
    occupied[ij[:, 0], ij[:, 1]] = True
    # interior: the cell and its 8 neighbours occupied
    interior = binary_erosion(occupied, structure=_NEIGHBOURS_3X3, border_value=0)
    flat = ij[:, 0] * shape[1] + ij[:, 1]
    in_interior = interior.ravel()[flat]
    _, first = np.unique(flat, return_index=True)
    keep = ~in_interior
    keep[first] = True
    return uv[keep]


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
    corners = uv[simplices]  # (T, 3, 2)
    edges = corners - np.roll(corners, 1, axis=1)
    longest = np.sqrt((edges**2).sum(axis=2)).max(axis=1)
    cross = (corners[:, 1, 0] - corners[:, 0, 0]) * (corners[:, 2, 1] - corners[:, 0, 1]) - (
        corners[:, 1, 1] - corners[:, 0, 1]
    ) * (corners[:, 2, 0] - corners[:, 0, 0])
    kept = simplices[(longest <= alpha_m) & (np.abs(cross) > 1e-12)]
    if len(kept) == 0:
        return None
    # the outline is made of the edges that belong to exactly one kept triangle;
    # polygonizing those few segments is ~2x faster than a union of all triangles
    pairs = np.sort(np.concatenate([kept[:, [0, 1]], kept[:, [1, 2]], kept[:, [2, 0]]]), axis=1)
    n = np.int64(len(uv))
    keys, counts = np.unique(pairs[:, 0].astype(np.int64) * n + pairs[:, 1], return_counts=True)
    boundary = keys[counts == 1]
    segments = uv[np.column_stack([boundary // n, boundary % n])]
    union = shapely.polygonize(shapely.linestrings(segments))
    if simplify_m > 0:
        union = shapely.simplify(union, simplify_m, preserve_topology=True)
    parts = list(union.geoms) if hasattr(union, "geoms") else [union]
    parts = [p for p in parts if isinstance(p, shapely.Polygon) and not p.is_empty]
    if not parts:
        return None
    return max(parts, key=lambda p: p.area)
