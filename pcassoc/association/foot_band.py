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
from ..facets.plan_grid import plan_grid

__all__ = ["near_segment", "pairs_in_band"]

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
    grid = plan_grid(xyz, band_m, rows)
    if not (len(grid.order) and len(segments)):
        return none
    a = np.ascontiguousarray(segments[:, 0], dtype=np.float64)
    b = np.ascontiguousarray(segments[:, 1], dtype=np.float64)
    outward = np.ascontiguousarray(outward, dtype=np.float64)
    args = (grid.xy, grid.z, grid.cell_start, grid.low, grid.cell_m, grid.columns, grid.rows,
            a, b, outward, float(band_m))
    counts = np.zeros(len(a), dtype=np.int64)
    start = np.zeros(len(a) + 1, dtype=np.int64)
    found, distance = np.zeros(0, np.int64), np.zeros(0)
    _band_pairs(*args, False, start, found, distance, counts)
    np.cumsum(counts, out=start[1:])
    found, distance = np.empty(start[-1], np.int64), np.empty(start[-1])
    _band_pairs(*args, True, start, found, distance, counts)
    point = grid.order[found]
    segment = np.repeat(np.arange(len(a), dtype=np.int64), counts)
    order = np.argsort(point * len(a) + segment)  # each pair once: the keys are unique
    return point[order], segment[order], distance[order]


@numba.njit(cache=True, parallel=True, nogil=True)
def _band_pairs(xy, z, cell_start, low, cell_m, n_columns, n_rows, a, b, outward, band_m,
                fill, start, found, distance, counts):
    """Count (``fill`` False: into ``counts``) or write (True: from ``start`` (S + 1,)
    into ``found`` (slots of the grid's points ``xy``, ``z``) and ``distance``) each
    segment's pairs."""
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
                    t = ((xy[p, 0] - ax) * abx + (xy[p, 1] - ay) * aby) / length2
                    t = min(max(t, 0.0), 1.0)
                    dx = xy[p, 0] - (ax + t * abx)
                    dy = xy[p, 1] - (ay + t * aby)
                    horizontal = math.hypot(dx, dy)
                    if (horizontal <= band_m
                            and dx * outward[s, 0] + dy * outward[s, 1] >= -0.1 * band_m
                            and abs(z[p] - (az + t * abz)) <= band_m):
                        if fill:
                            found[start[s] + n] = p
                            distance[start[s] + n] = horizontal
                        n += 1
        if not fill:
            counts[s] = n
