"""Median heights of the points within a radius in plan view, from a grid of cells.

The walls are footed on the median ground height near each probe outside a roof edge
(4 m, widened where there is none).  On an urban tile that is ~10⁵ probes, each over
hundreds of the tile's ~10⁷ ground points.  A k-d tree (``cKDTree.query_ball_point``)
returns each probe's hits as a Python list and the medians then sort them all again; the
compiled loop here reads the points of the cells each ball covers and takes the median
of the heights it found, with no list and no build of a tree (a counting sort of the
points by cell).
A point is within the radius when ``dx*dx + dy*dy <= r*r``, the test ``cKDTree`` makes,
and the median is the middle height or the mean of the two middle ones, as ``np.median``
gives.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._numba import numba
from ..sorting import bucket_order, take_rows

__all__ = ["PlanGrid", "ball_medians", "plan_grid"]


#: Most cells of a grid: beyond, its cells grow (a regional extent, not a tile); what is
#: found does not depend on the cell size, only how many points are read for it
MAX_CELLS = 1 << 24


@dataclass(frozen=True)
class PlanGrid:
    """Points bucketed in square plan-view cells of ``cell_m`` metres.

    ``xy`` (N, 2) and ``z`` (N,) are the finite points in cell order (row-major over
    ``rows`` × ``columns`` cells counted from the corner ``low`` (2,), metres), in input
    order within a cell; ``order`` (N,) int64 their rows in the input; the points of cell
    ``row * columns + column`` are ``cell_start[c]:cell_start[c + 1]`` (``cell_start``
    (rows · columns + 1,) int64).  Points with a NaN or infinite coordinate are left out.
    """

    xy: np.ndarray
    z: np.ndarray
    cell_start: np.ndarray
    low: np.ndarray
    cell_m: float
    rows: int
    columns: int
    order: np.ndarray


def plan_grid(xyz: np.ndarray, cell_m: float, rows: np.ndarray | None = None) -> PlanGrid:
    """The grid of (N, 3) points (projected CRS, metres), or of their ``rows``, in cells
    of ``cell_m`` (larger when more than :data:`MAX_CELLS` would be needed); ``order``
    then indexes ``xyz``.  A counting sort (compiled, parallel): no comparison sort of
    the keys."""
    xyz = np.asarray(xyz, dtype=np.float64)
    rows = np.arange(len(xyz), dtype=np.int64) if rows is None else np.asarray(rows, np.int64)
    low, high = _plan_extent(xyz, rows)
    if not np.isfinite([*low, *high]).all():  # no finite point
        return PlanGrid(np.zeros((0, 2)), np.zeros(0), np.zeros(1, np.int64), np.zeros(2),
                        float(cell_m), 0, 0, np.zeros(0, np.int64))
    cell = float(cell_m)
    while ((high[0] - low[0]) / cell + 1) * ((high[1] - low[1]) / cell + 1) > MAX_CELLS:
        cell *= 2.0
    columns = int(math.floor((high[0] - low[0]) / cell)) + 1
    n_rows = int(math.floor((high[1] - low[1]) / cell)) + 1
    key = _cell_keys(xyz, rows, low, cell, columns, n_rows)
    slots, cell_start = bucket_order(key, columns * n_rows)
    order = rows[slots]
    return PlanGrid(take_rows(xyz[:, :2], order), take_rows(xyz[:, 2], order),
                    cell_start, low, cell, n_rows, columns, order)


@numba.njit(cache=True, nogil=True)
def _plan_extent(xyz, rows):
    """(2,) lowest and (2,) highest x, y of the finite points among ``rows`` of ``xyz``
    (infinities when there is none)."""
    low = np.full(2, np.inf)
    high = np.full(2, -np.inf)
    for r in rows:
        x, y, z = xyz[r, 0], xyz[r, 1], xyz[r, 2]
        if math.isfinite(x) and math.isfinite(y) and math.isfinite(z):
            low[0], low[1] = min(low[0], x), min(low[1], y)
            high[0], high[1] = max(high[0], x), max(high[1], y)
    return low, high


@numba.njit(cache=True, nogil=True, parallel=True)
def _cell_keys(xyz, rows, low, cell_m, columns, n_rows):
    """(R,) the cell ``row * columns + column`` of each of ``rows`` of ``xyz``, −1 for a
    point with a NaN or infinite coordinate."""
    key = np.empty(len(rows), dtype=np.int64)
    for k in numba.prange(len(rows)):
        x, y, z = xyz[rows[k], 0], xyz[rows[k], 1], xyz[rows[k], 2]
        if math.isfinite(x) and math.isfinite(y) and math.isfinite(z):
            column = min(int(math.floor((x - low[0]) / cell_m)), columns - 1)
            row = min(int(math.floor((y - low[1]) / cell_m)), n_rows - 1)
            key[k] = row * columns + column
        else:
            key[k] = -1
    return key


def ball_medians(grid: PlanGrid, probes: np.ndarray, radius_m: float
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Median height (S,) of the grid's points within ``radius_m`` of each of ``probes``
    (S, 2) in plan view (NaN: none) and how many there are (S,) int64."""
    probes = np.ascontiguousarray(probes, dtype=np.float64).reshape(-1, 2)
    if grid.rows == 0:
        return np.full(len(probes), np.nan), np.zeros(len(probes), dtype=np.int64)
    return _ball_medians(grid.xy, grid.z, grid.cell_start, grid.low, grid.cell_m, grid.rows,
                         grid.columns, probes, float(radius_m))


@numba.njit(cache=True, nogil=True)
def _ball_medians(xy: np.ndarray, z: np.ndarray, cell_start: np.ndarray, low: np.ndarray,
                  cell_m: float, rows: int, columns: int, probes: np.ndarray,
                  radius_m: float) -> tuple[np.ndarray, np.ndarray]:
    median = np.full(len(probes), np.nan)
    counts = np.zeros(len(probes), dtype=np.int64)
    found = np.empty(1024)
    r2 = radius_m * radius_m
    for s in range(len(probes)):
        x, y = probes[s, 0], probes[s, 1]
        column0 = max(int(math.floor((x - radius_m - low[0]) / cell_m)), 0)
        column1 = min(int(math.floor((x + radius_m - low[0]) / cell_m)), columns - 1)
        row0 = max(int(math.floor((y - radius_m - low[1]) / cell_m)), 0)
        row1 = min(int(math.floor((y + radius_m - low[1]) / cell_m)), rows - 1)
        n = 0
        for row in range(row0, row1 + 1):
            if column0 > column1:
                break
            for p in range(cell_start[row * columns + column0],
                           cell_start[row * columns + column1 + 1]):
                dx, dy = xy[p, 0] - x, xy[p, 1] - y
                if dx * dx + dy * dy <= r2:
                    if n == len(found):
                        grown = np.empty(2 * n)
                        grown[:n] = found
                        found = grown
                    found[n] = z[p]
                    n += 1
        counts[s] = n
        if n:
            ordered = np.sort(found[:n])
            median[s] = (ordered[(n - 1) // 2] + ordered[n // 2]) / 2
    return median, counts
