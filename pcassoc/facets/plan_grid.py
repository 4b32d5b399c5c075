"""Median heights of the points within a radius in plan view, from a grid of cells.

The walls are footed on the median ground height near each probe outside a roof edge
(4 m, widened where there is none).  On an urban tile that is ~10⁵ probes, each over
hundreds of the tile's ~10⁷ ground points.  A k-d tree (``cKDTree.query_ball_point``)
returns each probe's hits as a Python list and the medians then sort them all again; the
compiled loop here reads the points of the cells each ball covers and takes the median
of the heights it found, with no list and no build of a tree (a sort of the cell keys).
A point is within the radius when ``dx*dx + dy*dy <= r*r``, the test ``cKDTree`` makes,
and the median is the middle height or the mean of the two middle ones, as ``np.median``
gives.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._numba import numba

__all__ = ["PlanGrid", "ball_medians", "plan_grid"]


@dataclass(frozen=True)
class PlanGrid:
    """Points bucketed in square plan-view cells of ``cell_m`` metres.

    ``xy`` (N, 2) and ``z`` (N,) are the points sorted by their cell's key
    ``row * columns + column`` (``keys`` (N,) int64, ascending), cells counted from the
    corner ``low`` (2,), metres, over ``rows`` × ``columns`` cells.
    """

    xy: np.ndarray
    z: np.ndarray
    keys: np.ndarray
    low: np.ndarray
    cell_m: float
    rows: int
    columns: int


def plan_grid(xyz: np.ndarray, cell_m: float) -> PlanGrid:
    """The grid of (N, 3) points (projected CRS, metres) in cells of ``cell_m``."""
    xyz = np.asarray(xyz, dtype=np.float64)
    if len(xyz) == 0:
        return PlanGrid(np.zeros((0, 2)), np.zeros(0), np.zeros(0, np.int64), np.zeros(2),
                        float(cell_m), 0, 0)
    low = xyz[:, :2].min(axis=0)
    ij = np.floor((xyz[:, :2] - low) / cell_m).astype(np.int64)
    columns = int(ij[:, 0].max()) + 1
    keys = ij[:, 1] * columns + ij[:, 0]
    order = np.argsort(keys, kind="stable")
    return PlanGrid(np.ascontiguousarray(xyz[order, :2]), np.ascontiguousarray(xyz[order, 2]),
                    keys[order], low, float(cell_m), int(ij[:, 1].max()) + 1, columns)


def ball_medians(grid: PlanGrid, probes: np.ndarray, radius_m: float
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Median height (S,) of the grid's points within ``radius_m`` of each of ``probes``
    (S, 2) in plan view (NaN: none) and how many there are (S,) int64."""
    probes = np.ascontiguousarray(probes, dtype=np.float64).reshape(-1, 2)
    if grid.rows == 0:
        return np.full(len(probes), np.nan), np.zeros(len(probes), dtype=np.int64)
    return _ball_medians(grid.xy, grid.z, grid.keys, grid.low, grid.cell_m, grid.rows,
                         grid.columns, probes, float(radius_m))


@numba.njit(cache=True, nogil=True)
def _ball_medians(xy: np.ndarray, z: np.ndarray, keys: np.ndarray, low: np.ndarray,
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
            start = np.searchsorted(keys, row * columns + column0)
            stop = np.searchsorted(keys, row * columns + column1, side="right")
            for p in range(start, stop):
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
