"""Candidates for association: LiDAR points and facet member points as Gaussians N(μ_i, Q_i).

A facet member (a scanned point on a roof, facade or ground facet, or a point sampled on a
facade reconstructed from roof outlines) carries the covariance and labels of the facet
step.  A LiDAR point on no facet (vegetation, clutter, small structures) carries σ² I with
its own precision and the surface kind its class implies (ground for class 2, else other).
Each LiDAR point is a candidate once.  With facets, the wall–ground junctions become
``dihedral`` candidates of the walls' buildings (:mod:`pcassoc.association.wall_base`).
"""

from __future__ import annotations

import numpy as np

from ..constants import LAS_CLASS_GROUND, Surface
from ..errors import CrsError, InputError
from ..types import COV6_TERMS, Candidates, Facets, Points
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

    The LiDAR's points are counted a chunk of rows at a time: their coordinates' copy, cells
    and temporaries, all at once, took 0.5 GiB on a 1 km² tile.
    """
    if not len(free_xy):
        return np.zeros(0)
    # a NaN position: the search refuses it, naming the candidate; 1 m² meanwhile
    area = np.ones(len(free_xy))
    good = np.isfinite(free_xy).all(axis=1)
    own = own & np.isfinite(xyz[:, :2]).all(axis=1)
    if not (good.any() and own.any()):
        return area
    counted = _cell_counts(xyz, own)
    if counted is not None:
        area[good] = _area_in_window(*counted, free_xy[good])
    else:  # a regional extent: sparse counts
        area[good] = _sparse_area(xyz[own, :2], free_xy[good])
    return area


#: candidate rows whose cells are counted at a time
_COUNT_CHUNK = 1 << 20


def _cell_counts(xyz: np.ndarray, own: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The number of the candidates ``xyz`` (P, 3) m where ``own`` (P,) bool (at least one,
    all finite) in each cell of :data:`_AREA_CELL_M`: (rows, columns) counts of a grid one
    cell beyond them and its (2,) lowest cell; None for more than 2²⁶ cells."""
    n_own = int(np.count_nonzero(own))
    low_xy = np.array([np.min(xyz[:, k], where=own, initial=np.inf) for k in (0, 1)])
    high_xy = np.array([np.max(xyz[:, k], where=own, initial=-np.inf) for k in (0, 1)])
    # the floor is monotonic: the cells' extent is that of the lowest and highest point
    low = np.floor(low_xy / _AREA_CELL_M).astype(np.int64) - 1
    shape = np.floor(high_xy / _AREA_CELL_M).astype(np.int64) - low + 2
    if int(shape[0]) * int(shape[1]) > 1 << 26:
        return None
    key, done = np.empty(n_own, dtype=np.int64), 0
    for start in range(0, len(xyz), _COUNT_CHUNK):
        xy = xyz[start:start + _COUNT_CHUNK, :2][own[start:start + _COUNT_CHUNK]]
        cells = np.floor(xy / _AREA_CELL_M).astype(np.int64)
        key[done:done + len(xy)] = (cells[:, 1] - low[1]) * shape[0] + (cells[:, 0] - low[0])
        done += len(xy)
    grid = np.bincount(key, minlength=int(shape[0] * shape[1])).reshape(shape[1], shape[0])
    return grid, low


def _area_in_window(grid: np.ndarray, low: np.ndarray, free_xy: np.ndarray) -> np.ndarray:
    """(K,) the area of each of free_xy (K, 2) m, m², from the (rows, columns) ``grid``
    of counts whose lowest cell is ``low`` (2,) (see :func:`_free_point_area_m2`)."""
    # 3 × 3 sums by padded shifts
    padded = np.pad(grid, 1)
    window = sum(padded[1 + dy:1 + dy + grid.shape[0], 1 + dx:1 + dx + grid.shape[1]]
                 for dx in (-1, 0, 1) for dy in (-1, 0, 1))
    mine = np.floor(free_xy / _AREA_CELL_M).astype(np.int64) - low
    total = window[mine[:, 1], mine[:, 0]].astype(float)
    return 9.0 * _AREA_CELL_M**2 / np.maximum(total, 1.0)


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
    if members:
        rows = facets.point_facet
        xyz[:n_members] = facets.point_xyz
        for k, (i, j) in enumerate(COV6_TERMS):
            cov6[:n_members, k] = facets.point_cov[:, i, j]
        np.take(facets.facet_id, rows, out=facet_id[:n_members])
        np.take(facets.object_id, rows, out=object_id[:n_members])
        np.take(facets.surface, rows, out=surface[:n_members])
        source[:n_members] = facets.point_source
    if points is not None:
        sigma = points.sigma_m[index] if sigma_m is None else np.full(len(index), sigma_m)
        for k in (0, 3, 5):  # the diagonal of σ² I
            cov6[n_members:, k] = sigma**2
        np.take(points.xyz, index, axis=0, out=xyz[n_members:])
        surface[n_members:] = np.where(points.classification[index] == LAS_CLASS_GROUND,
                                       Surface.GROUND, Surface.OTHER)
        source[n_members:] = index
    area = np.empty(n)
    if members:
        per_member = facets.area_m2 / np.maximum(facets.n_points, 1)
        np.take(per_member, facets.point_facet, out=area[:n_members])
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
