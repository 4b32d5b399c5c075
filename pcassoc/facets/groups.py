"""The groups segmented independently: building objects, then ground cells.

Each group is segmented on its own, with a RANSAC seed drawn from the run's seed, the
group's kind and its canonical raster cell, so that a group's planes do not depend on how
the rest of the cloud is numbered (a tile and the whole scene draw the same hypotheses).
A group is a pair (indices of its points in the cloud, seed).
"""

from __future__ import annotations

import numpy as np

from ..extent import column_min
from ..sorting import run_starts, stable_order
from .clustering import raster_cells

__all__ = ["KIND_BUILDING", "KIND_GROUND", "KIND_MODEL", "KIND_WALL", "building_groups", "ground_groups",
           "group_seed"]

#: First column of ``Facets.order_key``: segmented building facets, ground facets,
#: reconstructed facades (also the kind mixed into a group's RANSAC seed), and a city
#: model's surfaces (after every LiDAR facet, as a run numbers them).
KIND_BUILDING, KIND_GROUND, KIND_WALL, KIND_MODEL = 0, 1, 2, 3


def group_seed(seed: int, kind: int, cell: np.ndarray) -> int:
    """RANSAC seed of one building or ground cell from its canonical raster cell.

    It does not depend on how the rest of the cloud is numbered, so a tile and the whole
    scene draw the same hypotheses for the same group.

    >>> group_seed(0, KIND_GROUND, np.array([-3, 17894])) == group_seed(0, 1, [-3, 17894])
    True
    """
    # negative cells as their two's-complement bits: SeedSequence takes integers >= 0
    words = [int(seed), int(kind)] + [int(c) & 0xFFFF_FFFF_FFFF_FFFF for c in cell]
    return int(np.random.SeedSequence(words).generate_state(1, dtype=np.uint64)[0])


def building_groups(building: np.ndarray, labels: np.ndarray, object_cell: np.ndarray,
                    seed: int) -> list[tuple[np.ndarray, int]]:
    """One group per building object, in object order.

    ``building`` (B,) are the rows of the building points in the cloud, ``labels`` (B,)
    their object ids (-1: none), ``object_cell`` (K, 2) each object's canonical raster
    cell.  A group's points keep their input order.
    """
    n_objects = len(object_cell)
    order, sorted_labels = stable_order(labels)
    bounds = np.searchsorted(sorted_labels, np.arange(n_objects + 1))
    return [(building[order[bounds[k]:bounds[k + 1]]],
             group_seed(seed, KIND_BUILDING, object_cell[k])) for k in range(n_objects)]


def ground_groups(xyz: np.ndarray, ground: np.ndarray, cell_m: float, seed: int
                  ) -> tuple[list[tuple[np.ndarray, int]], np.ndarray]:
    """The ground points cut into square cells of ``cell_m`` metres (ground is planar only
    locally): one group per cell, in raster order, and the (C, 2) int64 cells.

    ``xyz`` (N, 3) is the whole cloud (projected CRS, metres), ``ground`` the rows of its
    ground points.  A cell's points keep their input order.
    """
    ground_cells = np.zeros((0, 2), dtype=np.int64)
    if not len(ground):
        return [], ground_cells
    cells = raster_cells(xyz[ground, :2], cell_m)
    shifted = cells - column_min(cells)
    key = shifted[:, 0] * (shifted[:, 1].max() + 1) + shifted[:, 1]
    g_order, sorted_key = stable_order(key)  # input order within a cell
    bounds = run_starts(sorted_key)
    ground_cells = cells[g_order[bounds[:-1]]]
    groups = [(ground[g_order[lo:hi]], group_seed(seed, KIND_GROUND, cell))
              for lo, hi, cell in zip(bounds[:-1], bounds[1:], ground_cells)]
    return groups, ground_cells
