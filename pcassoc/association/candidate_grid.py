"""The candidate grid: candidates bucketed once into vertical columns for the gated search.

The candidates are sorted into the columns of a 2-D grid of ``cell_m`` and by height
inside each column, so that the compiled search (:mod:`.kernel`) walks, per scatterer,
only the columns and the height interval of the box that bounds its gate.  Here: building
the grid (and refusing a candidate it cannot rank), the automatic column size, the
per-candidate columns in the grid's slot order, and the order in which to visit the
scatterers over the grid.  Column size and visit order decide speed only, never a link.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._numba import numba
from ..errors import InputError
from ..extent import column_max, column_min
from ..sorting import bucket_order, take_rows
from ..types import Candidates
from .symmetric3 import det6

__all__ = ["CandidateGrid", "MAX_COLUMNS", "POINTS_PER_COLUMN", "VISIT_BLOCK_M", "build_grid",
           "candidate_stats", "grid_cell_m", "in_grid_order", "sort_columns_by_height",
           "visit_order"]


@dataclass(frozen=True)
class CandidateGrid:
    """Candidates sorted into vertical grid columns (see the module doc).

    Attributes: ``order`` (P,) the candidate row of each sorted slot; ``xyz`` (P, 3) and
    ``cov6`` (P, 6) sorted (``xyz`` absolute: differences to a scatterer are then the same
    whatever the extent, so a tile with a halo ranks exactly as the merged scene);
    ``origin`` (3,) m the grid's corner; ``logdet`` (P,) ln|Q_i|;
    ``column_start`` (nx·ny + 1,) slot ranges per column; ``cell_m``; ``nx``, ``ny``;
    ``max_eigenvalue_m2`` an upper bound of every Q_i's largest eigenvalue; ``bounds_min``,
    ``bounds_max`` (3,) the candidates' bounding box, m.
    """

    order: np.ndarray
    xyz: np.ndarray
    cov6: np.ndarray
    logdet: np.ndarray
    column_start: np.ndarray
    origin: np.ndarray
    cell_m: float
    nx: int
    ny: int
    max_eigenvalue_m2: float
    bounds_min: np.ndarray
    bounds_max: np.ndarray


#: at most this many grid columns (8 bytes each): bounds the index for regional extents
MAX_COLUMNS = 1 << 24


def build_grid(xyz: np.ndarray, cov6: np.ndarray, cell_m: float = 1.0) -> CandidateGrid:
    """Sort candidates ((P, 3) m, (P, 6) m²) into grid columns of ``cell_m`` (grown if the
    extent would need more than 2²⁴ columns).

    Raises InputError naming the first candidate with a NaN position or a covariance that
    is not positive definite.
    """
    origin = column_min(xyz)
    top = column_max(xyz)
    extent = top[:2] - origin[:2]
    cell = float(cell_m)
    while (math.floor(extent[0] / cell) + 1) * (math.floor(extent[1] / cell) + 1) > MAX_COLUMNS:
        cell *= 2.0
    nx = int(math.floor(extent[0] / cell)) + 1
    ny = int(math.floor(extent[1] / cell)) + 1
    column = _columns(np.ascontiguousarray(xyz, dtype=np.float64), origin, cell, nx, ny)
    # a stable counting sort by column, then each column by height (stable: ties keep the
    # input order) — the same order as lexsort((z, column)), several times faster
    order, column_start = bucket_order(column, nx * ny)
    del column  # each temporary goes before the next: 18 M candidates take 0.14 GiB a column
    sort_columns_by_height(order, np.ascontiguousarray(xyz[:, 2]), column_start)
    sorted_cov = take_rows(cov6, order)
    sorted_xyz = take_rows(xyz, order)
    logdet = np.empty(len(order))
    row_sum = np.empty(len(order))
    bad = np.zeros(len(order), dtype=np.bool_)
    if len(order):
        candidate_stats(sorted_xyz, sorted_cov, logdet, row_sum, bad)
    if bad.any():
        row = int(order[np.flatnonzero(bad)[0]])
        raise InputError(f"candidates: candidate {row} has a NaN position or a covariance "
                         "that is not positive definite")
    # Gershgorin: every eigenvalue of Q_i is ≤ its largest absolute row sum
    max_eigenvalue = float(row_sum.max()) if len(row_sum) else 0.0
    return CandidateGrid(order, sorted_xyz, sorted_cov, logdet, column_start, origin, cell,
                         nx, ny, max_eigenvalue, origin.copy(), top)


@numba.njit(cache=True, nogil=True, parallel=True)
def _columns(xyz, origin, cell, nx, ny):
    """(P,) int64 grid column iy · nx + ix of each candidate (P, 3), m, in the grid of
    ``cell`` m from ``origin`` (3,) m, nx × ny columns (the last row and column take what
    lies on the far edge)."""
    column = np.empty(len(xyz), dtype=np.int64)
    for k in numba.prange(len(xyz)):
        ix = min(np.int64((xyz[k, 0] - origin[0]) / cell), nx - 1)
        iy = min(np.int64((xyz[k, 1] - origin[1]) / cell), ny - 1)
        column[k] = iy * nx + ix
    return column


@numba.njit(cache=True, parallel=True)
def sort_columns_by_height(order, z, column_start):
    """Sort the slots ``order`` (P,) of each column (ranges ``column_start`` (C + 1,)) by
    height ``z`` (P,) m, in place; stable: equal heights keep their order."""
    for col in numba.prange(len(column_start) - 1):
        lo, hi = column_start[col], column_start[col + 1]
        if hi - lo > 1:
            segment = order[lo:hi].copy()
            order[lo:hi] = segment[np.argsort(z[segment], kind="mergesort")]


@numba.njit(cache=True, parallel=True)
def candidate_stats(xyz, cov6, logdet, row_sum, bad):
    """Per sorted candidate (``xyz`` (P, 3) m, ``cov6`` (P, 6) m²), in place: ln|Q_i|
    into ``logdet`` (P,), the largest absolute row sum of Q_i into ``row_sum`` (P,) m², and
    ``bad`` (P,) True for a non-finite position or a covariance not positive definite."""
    for k in numba.prange(cov6.shape[0]):
        a, b, c, d, e, f = cov6[k, 0], cov6[k, 1], cov6[k, 2], cov6[k, 3], cov6[k, 4], cov6[k, 5]
        det = det6(a, b, c, d, e, f)
        finite = True
        for m in range(6):
            if not math.isfinite(cov6[k, m]):
                finite = False
        for m in range(3):
            if not math.isfinite(xyz[k, m]):
                finite = False
        # Sylvester's criterion on the leading minors
        if not finite or a <= 0 or a * d - b * b <= 0 or det <= 0:
            bad[k] = True
            logdet[k] = 0.0
            row_sum[k] = 0.0
            continue
        logdet[k] = math.log(det)
        row_sum[k] = max(abs(a) + abs(b) + abs(c), abs(b) + abs(d) + abs(e),
                         abs(c) + abs(e) + abs(f))


#: candidates per grid column the automatic cell aims at.  Measured on the 24 M-point
#: tile of benchmarks/bench_link.py (24 points/m², Table I scatterers): 0.5 m columns
#: (6 points each) searched 16 % faster than 1 m ones and 30 % faster than 0.25 m ones
#: — wider columns hold more points outside the gate, narrower ones cost more columns
POINTS_PER_COLUMN = 6.0


def grid_cell_m(candidates: Candidates) -> float:
    """The automatic column size of the candidate grid, metres.

    About :data:`POINTS_PER_COLUMN` candidates per column over their horizontal
    bounding box, on a 1/8 m step, in [0.25, 8] m.  Speed only: links do not depend on it.

    >>> import numpy as np
    >>> from pcassoc.types import Candidates
    >>> xyz = np.random.default_rng(0).uniform(0, 10, (2400, 3))  # 24 points/m²
    >>> grid_cell_m(Candidates(xyz, np.tile([1e-2, 0, 0, 1e-2, 0, 1e-2], (2400, 1)),
    ...             np.zeros(2400, int), np.zeros(2400, int), np.zeros(2400, np.uint8),
    ...             np.arange(2400)))
    0.5
    """
    if len(candidates) == 0:
        return 1.0
    extent = column_max(candidates.xyz[:, :2]) - column_min(candidates.xyz[:, :2])
    area_m2 = max(float(extent[0]) * float(extent[1]), 1e-6)
    cell = math.sqrt(POINTS_PER_COLUMN * area_m2 / len(candidates))
    return min(max(round(cell * 8.0) / 8.0, 0.25), 8.0)


#: Side of the square blocks the scatterers are visited by, metres: a few gates across, so
#: that the scatterers one thread takes in turn share most of their candidates in cache.
VISIT_BLOCK_M = 16.0


def visit_order(xyz: np.ndarray, grid: CandidateGrid) -> np.ndarray:
    """Order (N,) in which to search scatterers (N, 3): block by block of
    :data:`VISIT_BLOCK_M` (rows of blocks), by grid column inside a block.

    Any order gives the same links (each scatterer is searched alone); this one keeps
    the candidates of consecutive scatterers in cache.  Visiting whole rows of 0.5 m
    columns instead (a 1 km sweep between neighbours) took 1.06x (100 k scatterers) and
    1.02x (1 M) as long on the bench tile.
    """
    local = xyz[:, :2] - grid.origin[:2]
    # blocks from -1 (all that lies before the grid) to one past its end, shifted by one
    n_blocks = np.array([grid.nx, grid.ny]) * grid.cell_m // VISIT_BLOCK_M + 3
    block = np.clip(np.floor(local / VISIT_BLOCK_M), -1, n_blocks - 2) + 1
    n_blocks_x = int(n_blocks[0])
    with np.errstate(over="ignore"):  # far outside, or a tiny cell: clipped below
        inside = np.floor((local - (block - 1) * VISIT_BLOCK_M) / grid.cell_m)
    # columns per block side (capped: a user's tiny cell_m only loses locality)
    per_block = math.ceil(min(VISIT_BLOCK_M / grid.cell_m, 2.0**20)) + 1
    inside = np.clip(inside, 0, per_block - 1)
    key = ((block[:, 1] * n_blocks_x + block[:, 0]) * per_block + inside[:, 1]) * per_block \
        + inside[:, 0]
    return np.argsort(key, kind="stable")


def in_grid_order(candidates: Candidates, grid: CandidateGrid, name: str, column
                  ) -> np.ndarray:
    """A per-candidate column (``column()``: (P,)) in the grid's slot order, contiguous;
    made once per candidate set and grid and kept with the grid."""
    key = (name, grid.cell_m)
    found = candidates.index.get(key)
    if found is None:
        found = candidates.index[key] = np.ascontiguousarray(column()[grid.order])
    return found
