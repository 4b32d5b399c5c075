"""Candidates for association: LiDAR points and facet member points as Gaussians N(μ_i, Q_i).

A facet member (a scanned point on a roof, facade or ground facet, or a point sampled on a
facade reconstructed from roof outlines) carries the covariance and labels of the facet
step.  A LiDAR point on no facet (vegetation, clutter, small structures) carries σ² I with
its own precision and the surface kind its class implies (ground for class 2, else other).
Each LiDAR point is a candidate once.  With facets, the wall–ground junctions become
``dihedral`` candidates of the walls' buildings (:mod:`pcassoc.association.wall_base`).
"""

from __future__ import annotations

import math

import numpy as np

from .._numba import numba
from ..constants import Surface
from ..errors import CrsError, InputError
from ..types import Candidates, Facets, Points
from .candidate_columns import fill_member_rows, fill_point_rows
from .curbs import mark_curbs
from .wall_base import DEFAULT_DIHEDRAL_BAND_M, mark_wall_bases, walls_of

__all__ = ["candidates_from"]


#: cells of the density a free point's area comes from, metres (anchored at the CRS origin:
#: a tile with its halo counts the same points as the whole scene)
_AREA_CELL_M = 1.0


def _free_point_area_m2(xyz: np.ndarray, own: np.ndarray, free_xy: np.ndarray) -> np.ndarray:
    """(K,) the horizontal area each point on no facet (free_xy (K, 2), m) stands for, m²:
    the 3 × 3 cells of :data:`_AREA_CELL_M` around it over the number of the LiDAR's
    points in them (the candidates ``xyz`` (P, 3) m where ``own`` (P,) bool, not the
    points sampled on reconstructed walls) — the local density of the whole cloud, so a
    tree's points share its crown, and a lone ground point between facets is one of many.

    Counted by compiled passes over the rows: NumPy's floors, casts and masks over
    copies of the coordinates took 1.5 s and 0.5 GiB on a 1 km² tile.
    """
    if not len(free_xy):
        return np.zeros(0)
    # a NaN position: the search refuses it, naming the candidate; 1 m² meanwhile
    area = np.ones(len(free_xy))
    good = np.flatnonzero(_finite_rows(free_xy))
    low, high, n_own = _own_extent(xyz, own)
    if not (len(good) and n_own):
        return area
    # the floor is monotonic: the cells' extent is that of the lowest and highest point;
    # one cell beyond them all round
    low = np.floor(low / _AREA_CELL_M).astype(np.int64) - 1
    shape = np.floor(high / _AREA_CELL_M).astype(np.int64) - low + 2
    if int(shape[0]) * int(shape[1]) > 1 << 26:  # a regional extent: sparse counts
        rows = np.flatnonzero(own & _finite_rows(xyz[:, :2]))
        area[good] = _sparse_area(xyz[rows, :2], free_xy[good])
        return area
    grid = _cell_counts(xyz, own, low, int(shape[0]), int(shape[1]), _AREA_CELL_M)
    area[good] = _area_in_window(grid, low, np.ascontiguousarray(free_xy[good]), _AREA_CELL_M,
                                 9.0 * _AREA_CELL_M**2)
    return area


@numba.njit(cache=True, nogil=True, parallel=True)
def _finite_rows(xy):
    """(N,) bool: both of each row's (N, 2) coordinates finite."""
    good = np.empty(len(xy), dtype=np.bool_)
    for i in numba.prange(len(xy)):
        good[i] = math.isfinite(xy[i, 0]) and math.isfinite(xy[i, 1])
    return good


@numba.njit(cache=True, nogil=True)
def _own_extent(xyz, own):
    """(2,) lowest and (2,) highest x, y of the rows of ``xyz`` where ``own`` with finite
    x and y, and how many there are."""
    low = np.full(2, np.inf)
    high = np.full(2, -np.inf)
    n = 0
    for i in range(len(own)):
        x, y = xyz[i, 0], xyz[i, 1]
        if own[i] and math.isfinite(x) and math.isfinite(y):
            low[0], low[1] = min(low[0], x), min(low[1], y)
            high[0], high[1] = max(high[0], x), max(high[1], y)
            n += 1
    return low, high, n


@numba.njit(cache=True, nogil=True)
def _cell_counts(xyz, own, low, columns, rows, cell_m):
    """(rows, columns) int64: the rows of ``xyz`` where ``own`` (x, y finite) in each
    cell of ``cell_m``, the lowest cell ``low`` (2,)."""
    grid = np.zeros((rows, columns), dtype=np.int64)
    for i in range(len(own)):
        x, y = xyz[i, 0], xyz[i, 1]
        if own[i] and math.isfinite(x) and math.isfinite(y):
            grid[np.int64(math.floor(y / cell_m)) - low[1],
                 np.int64(math.floor(x / cell_m)) - low[0]] += 1
    return grid


@numba.njit(cache=True, nogil=True, parallel=True)
def _area_in_window(grid, low, free_xy, cell_m, window_m2):
    """(K,) the area of each of free_xy (K, 2) m (inside the grid), m²: ``window_m2``, the
    3 × 3 cells', over the counts of ``grid`` (lowest cell ``low`` (2,)) in them."""
    area = np.empty(len(free_xy))
    for k in numba.prange(len(free_xy)):
        column = np.int64(math.floor(free_xy[k, 0] / cell_m)) - low[0]
        row = np.int64(math.floor(free_xy[k, 1] / cell_m)) - low[1]
        total = 0
        for dy in range(-1, 2):
            for dx in range(-1, 2):
                total += grid[row + dy, column + dx]
        area[k] = window_m2 / max(float(total), 1.0)
    return area


def _sparse_area(all_xy: np.ndarray, free_xy: np.ndarray) -> np.ndarray:
    """:func:`_free_point_area_m2` from the LiDAR's points ``all_xy`` (P, 2) m of a
    regional extent, by a lookup of their occupied cells (all positions finite)."""
    keys, counts = np.unique(np.floor(all_xy / _AREA_CELL_M).astype(np.int64), axis=0,
                             return_counts=True)
    lookup = {tuple(k): int(c) for k, c in zip(keys.tolist(), counts.tolist())}
    mine = np.floor(free_xy / _AREA_CELL_M).astype(np.int64)
    total = np.array([sum(lookup.get((x + dx, y + dy), 0) for dx in (-1, 0, 1)
                          for dy in (-1, 0, 1)) for x, y in mine.tolist()], dtype=float)
    return 9.0 * _AREA_CELL_M**2 / np.maximum(total, 1.0)


def candidates_from(points: Points | None = None, facets: Facets | None = None, *,
                    sigma_m: float | None = None,
                    dihedral_band_m: float | None = DEFAULT_DIHEDRAL_BAND_M,
                    curbs: bool = False) -> Candidates:
    """Candidates from LiDAR points, facets, or both (see the module doc).

    Parameters
    ----------
    points : Points, optional
        LiDAR points (after any downsampling).  Points that are members of a facet are
        taken from ``facets``; the others become isotropic candidates.
    facets : Facets, optional
        Facets with their member points and covariances (scanned and reconstructed).
    sigma_m : float, optional
        1-sigma precision, metres, for the isotropic candidates, overriding the points'
        own ``sigma_m``.
    dihedral_band_m : float or None
        Width of the wall–ground junctions made ``dihedral``, metres
        (:func:`~pcassoc.association.wall_base.mark_wall_bases`); None: none.
    curbs : bool
        Also make the ground at the foot of steps ``curb``
        (:func:`~pcassoc.association.curbs.mark_curbs`; about as long again as the rest
        of this function on AHN-like ground).

    Returns
    -------
    Candidates
        Facet members first (in facet-member order), then the remaining points (in
        input order).

    Examples
    --------
    >>> points = Points(np.array([[0.0, 0, 0.1], [1, 0, 0.1], [0, 1, 0.1], [5, 5, 6.0]]),
    ...                 np.array([2, 2, 2, 6], np.uint8), np.full(4, 0.1), np.zeros(4, np.int32))
    >>> [Surface(s).label for s in candidates_from(points).surface]  # no facets: by class
    ['ground', 'ground', 'ground', 'other']
    """
    if points is None and facets is None:
        raise InputError("candidates_from: give LiDAR points, facets or both")
    if points is not None and facets is not None and points.crs is not None \
            and facets.crs is not None and not points.crs.equals(facets.crs):
        raise CrsError(f"candidates: points are in {points.crs.name} but facets in "
                       f"{facets.crs.name}")
    if sigma_m is not None and not (np.isfinite(sigma_m) and sigma_m > 0):
        raise InputError(f"sigma_m: expected a precision > 0 m, got {sigma_m}")
    members = facets is not None and len(facets.point_xyz) > 0
    n_members = len(facets.point_xyz) if members else 0
    index = np.zeros(0, dtype=np.int64)
    if points is not None:
        free = np.ones(len(points), dtype=bool)
        if facets is not None:
            sources = facets.point_source[facets.point_source >= 0]
            if len(sources) and sources.max() >= len(points):
                raise InputError("candidates: the facets were not extracted from these points "
                                 f"(member index {int(sources.max())} ≥ {len(points)} points)")
            free[sources] = False
        index = np.flatnonzero(free)
    if n_members == 0 and points is None:
        raise InputError("candidates: the facets have no member points and no LiDAR points "
                         "were given")
    # the columns are filled in place, part by part: no second copy of tens of millions
    # of rows (a concatenation of parts would hold both)
    n = n_members + len(index)
    xyz, cov6 = np.empty((n, 3)), np.zeros((n, 6))
    facet_id, object_id = np.full(n, -1, dtype=np.int64), np.full(n, -1, dtype=np.int64)
    surface, source = np.empty(n, dtype=np.uint8), np.empty(n, dtype=np.int64)
    area = np.empty(n)
    if members:
        fill_member_rows(facets, xyz, cov6, facet_id, object_id, surface, source, area)
    if points is not None:
        fill_point_rows(points, index, sigma_m, n_members, xyz, cov6, surface, source)
    if len(index):
        # the density of the sensor's own points: not of the points sampled on walls
        area[n_members:] = _free_point_area_m2(xyz, source >= 0, xyz[n_members:, :2])
    crs = facets.crs if facets is not None else points.crs
    candidates = Candidates(xyz, cov6, facet_id, object_id, surface, source, crs=crs,
                            area_m2=area,
                            walls=walls_of(facets) if facets is not None else None)
    if facets is not None and dihedral_band_m is not None:
        candidates = mark_wall_bases(candidates, facets, dihedral_band_m)
    if curbs:
        candidates = mark_curbs(candidates)
    return candidates
