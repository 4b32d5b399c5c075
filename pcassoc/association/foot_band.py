"""The points within a band in front of wall-foot segments, from a plan-view grid.

The wall–ground junctions (:mod:`pcassoc.association.wall_base`) need every pair of a
candidate and a foot segment where the candidate stands within the band of the segment:
on a 1 km² tile, ~10⁵ segments over ~10⁷ ground candidates.  A k-d tree of the candidates
queried at samples along each segment returns each sample's hits as a Python list, most
of them again at the neighbouring samples (a second pass removes the repeats).  The
compiled loop here reads, for each segment, the grid cells its band's box covers and
tests each point there once, with the same arithmetic as :func:`near_segment` (so the
same pairs and the same distances, bit for bit); a first pass counts each segment's
pairs, so the second writes them in place, in the same order on any number of threads.
"""

from __future__ import annotations

import math

import numpy as np

from .._numba import numba

__all__ = ["near_segment", "pairs_in_band"]

#: Most cells of the grid (its cells grow beyond: a regional extent, not a tile)
_MAX_CELLS = 1 << 24


def near_segment(xyz: np.ndarray, a: np.ndarray, b: np.ndarray, outward: np.ndarray,
                 band_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(K,) bool per pair: point xyz[k] (K, 3) within ``band_m`` horizontally of segment
    a[k]–b[k] (K, 3), on its ``outward[k]`` side (a horizontal unit normal (K, 2); 0.1
    band of slack behind it), and within ``band_m`` of the segment's height there; and
    (K,) the horizontal distance, metres.  The definition the compiled search follows."""
    ab = b[:, :2] - a[:, :2]
    t = np.clip(np.einsum("ki,ki->k", xyz[:, :2] - a[:, :2], ab)
                / np.einsum("ki,ki->k", ab, ab), 0.0, 1.0)
    on = a + t[:, None] * (b - a)
    offset = xyz[:, :2] - on[:, :2]
    horizontal = np.hypot(offset[:, 0], offset[:, 1])
    ahead = np.einsum("ki,ki->k", offset, outward)
    near = ((horizontal <= band_m) & (ahead >= -0.1 * band_m)
            & (np.abs(xyz[:, 2] - on[:, 2]) <= band_m))
    return near, horizontal


def pairs_in_band(xyz: np.ndarray, rows: np.ndarray, segments: np.ndarray,
                  outward: np.ndarray, band_m: float
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every (row, segment, horizontal distance m) of the ``rows`` of points ``xyz``
    (P, 3) m and the ``segments`` (S, 2, 3) m (``outward`` (S, 2) their horizontal unit
    normals) for which :func:`near_segment` holds, ordered by row, then segment.

    A point with a NaN or infinite coordinate is near no segment, and a segment with one,
    or of no horizontal length, has no point near it (the definition gives False there).
    """
    none = (np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0))
    rows = np.asarray(rows, dtype=np.int64)
    if not (len(rows) and len(segments)):
        return none
    low, high = _plan_extent(xyz, rows)
    if not np.isfinite([*low, *high]).all():
        return none  # no finite point
    cell = float(band_m)
    while ((high[0] - low[0]) / cell + 1) * ((high[1] - low[1]) / cell + 1) > _MAX_CELLS:
        cell *= 2.0
    shape = (int((high[0] - low[0]) // cell) + 1, int((high[1] - low[1]) // cell) + 1)
    order, cell_start = _bucket(xyz, rows, low, cell, *shape)
    sorted_xyz = xyz[rows[order]]
    a = np.ascontiguousarray(segments[:, 0], dtype=np.float64)
    b = np.ascontiguousarray(segments[:, 1], dtype=np.float64)
    outward = np.ascontiguousarray(outward, dtype=np.float64)
    args = (sorted_xyz, cell_start, low, cell, *shape, a, b, outward, float(band_m))
    counts = np.zeros(len(a), dtype=np.int64)
    start = np.zeros(len(a) + 1, dtype=np.int64)
    found, distance = np.zeros(0, np.int64), np.zeros(0)
    _band_pairs(*args, False, start, found, distance, counts)
    np.cumsum(counts, out=start[1:])
    found, distance = np.empty(start[-1], np.int64), np.empty(start[-1])
    _band_pairs(*args, True, start, found, distance, counts)
    point = order[found]
    segment = np.repeat(np.arange(len(a), dtype=np.int64), counts)
    order = np.argsort(point * len(a) + segment)  # each pair once: the keys are unique
    return rows[point[order]], segment[order], distance[order]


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


@numba.njit(cache=True, nogil=True)
def _bucket(xyz, rows, low, cell_m, n_columns, n_rows):
    """The positions in ``rows`` of their finite points sorted by cell (row-major over
    ``n_rows`` × ``n_columns`` cells of ``cell_m`` from ``low``), ascending in each cell,
    and (C + 1,) the start of each cell in them: a counting sort."""
    key = np.empty(len(rows), dtype=np.int64)
    count = np.zeros(n_columns * n_rows + 1, dtype=np.int64)
    for k in range(len(rows)):
        x, y, z = xyz[rows[k], 0], xyz[rows[k], 1], xyz[rows[k], 2]
        if math.isfinite(x) and math.isfinite(y) and math.isfinite(z):
            column = min(int(math.floor((x - low[0]) / cell_m)), n_columns - 1)
            row = min(int(math.floor((y - low[1]) / cell_m)), n_rows - 1)
            key[k] = row * n_columns + column
            count[key[k] + 1] += 1
        else:
            key[k] = -1
    for c in range(len(count) - 1):
        count[c + 1] += count[c]
    cell_start = count.copy()
    order = np.empty(count[-1], dtype=np.int64)
    for k in range(len(rows)):
        if key[k] >= 0:
            order[count[key[k]]] = k
            count[key[k]] += 1
    return order, cell_start


@numba.njit(cache=True, parallel=True, nogil=True)
def _band_pairs(xyz, cell_start, low, cell_m, n_columns, n_rows, a, b, outward, band_m,
                fill, start, found, distance, counts):
    """Count (``fill`` False: into ``counts``) or write (True: from ``start`` (S + 1,)
    into ``found`` (rows of the cell-sorted ``xyz``) and ``distance``) each segment's
    pairs."""
    for s in numba.prange(len(a)):
        ax, ay, az = a[s, 0], a[s, 1], a[s, 2]
        abx, aby, abz = b[s, 0] - ax, b[s, 1] - ay, b[s, 2] - az
        length2 = abx * abx + aby * aby
        n = 0
        if length2 > 0.0 and math.isfinite(length2) and math.isfinite(az + abz):
            column0 = max(int(math.floor((min(ax, b[s, 0]) - band_m - low[0]) / cell_m)), 0)
            column1 = min(int(math.floor((max(ax, b[s, 0]) + band_m - low[0]) / cell_m)),
                          n_columns - 1)
            row0 = max(int(math.floor((min(ay, b[s, 1]) - band_m - low[1]) / cell_m)), 0)
            row1 = min(int(math.floor((max(ay, b[s, 1]) + band_m - low[1]) / cell_m)),
                       n_rows - 1)
            for row in range(row0, row1 + 1):
                if column0 > column1:
                    break
                for p in range(cell_start[row * n_columns + column0],
                               cell_start[row * n_columns + column1 + 1]):
                    t = ((xyz[p, 0] - ax) * abx + (xyz[p, 1] - ay) * aby) / length2
                    t = min(max(t, 0.0), 1.0)
                    dx = xyz[p, 0] - (ax + t * abx)
                    dy = xyz[p, 1] - (ay + t * aby)
                    horizontal = math.hypot(dx, dy)
                    if (horizontal <= band_m
                            and dx * outward[s, 0] + dy * outward[s, 1] >= -0.1 * band_m
                            and abs(xyz[p, 2] - (az + t * abz)) <= band_m):
                        if fill:
                            found[start[s] + n] = p
                            distance[start[s] + n] = horizontal
                        n += 1
        if not fill:
            counts[s] = n
