"""Building objects: the building points grouped into buildings, in plan view.

Without footprints an object is a plan-view cluster of building points
(:func:`~pcassoc.facets.clustering.cluster_objects`); with footprints, the points in or
near a footprint are its building and the rest are clustered.  Every object has a
canonical raster cell, which numbers the objects independently of the cloud's extent.
"""

from __future__ import annotations

import logging
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..constants import KDTREE_OPTIONS
from ..types import Footprints, Points
from .clustering import cluster_objects, first_cells, raster_cells
from .footprint_walls import footprint_cell, footprint_owner
from .options import FacetParams

__all__ = ["BuildingObjects", "Buildings", "building_objects", "objects_of"]

# reported under the facet step's logger: the command line names the step it comes from
log = logging.getLogger("pcassoc.facets.extract")


@dataclass(frozen=True)
class Buildings:
    """All building points (plan view tree), their heights and object ids (-1: none).

    The tree is built on a thread of its own (scipy builds it without the GIL) while the
    facet step goes on: it is first needed once the buildings are segmented, and built
    in line it kept the other processes waiting at the step's start (~0.5 s on the
    4.8 M building points of a 1 km² tile).
    """

    pending_tree: Future | None
    z: np.ndarray
    object_id: np.ndarray

    @property
    def tree(self) -> cKDTree | None:
        """The plan-view tree of the building points (None: there are none)."""
        return None if self.pending_tree is None else self.pending_tree.result()


def _tree_in_background(xy: np.ndarray) -> Future:
    """A future of ``cKDTree(xy)`` (with :data:`~pcassoc.constants.KDTREE_OPTIONS`),
    built on a thread of its own."""
    pool = ThreadPoolExecutor(1, thread_name_prefix="pcassoc-building-tree")
    try:
        return pool.submit(cKDTree, xy, **KDTREE_OPTIONS)
    finally:
        pool.shutdown(wait=False)  # the thread ends with its one task


@dataclass(frozen=True)
class BuildingObjects:
    """The building objects of a cloud.

    ``labels`` (B,) is the object id of each building point (-1: none), ``cell`` (K, 2)
    the canonical raster cell of each object; ``footprint_index`` maps an object id to
    its footprint's row, ``footprint_of`` to its footprint geometry; ``buildings`` looks
    the building points up in plan view.
    """

    labels: np.ndarray
    cell: np.ndarray
    footprint_index: dict[int, int]
    footprint_of: dict[int, object]
    buildings: Buildings


def objects_of(points: Points, building: np.ndarray, footprints: Footprints | None,
               params: FacetParams) -> BuildingObjects:
    """The building objects of ``points``, whose building points are the rows
    ``building`` (B,) (see :func:`building_objects`)."""
    building_xy = points.xyz[building, :2]
    tree = _tree_in_background(building_xy) if len(building) else None  # beside the rest
    labels, object_cell, footprint_index = building_objects(building_xy, footprints, params)
    footprint_of = {k: footprints.geometry[f] for k, f in footprint_index.items()}
    buildings = Buildings(tree, points.xyz[building, 2], labels)
    return BuildingObjects(labels, object_cell, footprint_index, footprint_of, buildings)


def building_objects(building_xy: np.ndarray, footprints: Footprints | None,
                     params: FacetParams) -> tuple[np.ndarray, np.ndarray, dict[int, int]]:
    """Building objects: (B,) object id of each building point (-1: none), (K, 2) the
    canonical raster cell of each object, and object id → footprint index.

    ``building_xy`` (B, 2) are the building points in plan view, metres, in the
    footprints' horizontal CRS.  Without footprints the objects are the plan-view
    clusters.  With them, points in (or within ``overhang_m`` of) a footprint are its
    building, when it has at least ``min_object_points``; the rest are clustered.
    Objects are numbered in raster order of their canonical cell (a footprint's: of its
    smallest vertex), footprints first on a tie, so the numbering does not depend on the
    extent of the cloud.
    """
    if footprints is None or not len(footprints):
        labels = cluster_objects(building_xy, params.cluster_cell_m, params.min_object_points)
        n_objects = int(labels.max()) + 1 if len(labels) else 0
        return labels, first_cells(raster_cells(building_xy, params.cluster_cell_m), labels,
                                   n_objects), {}
    owner = footprint_owner(building_xy, footprints.geometry, params.footprints.overhang_m)
    counts = np.bincount(owner[owner >= 0], minlength=len(footprints))
    kept = np.flatnonzero(counts >= params.min_object_points)
    owner[(owner >= 0) & (counts[np.maximum(owner, 0)] < params.min_object_points)] = -1
    rest = np.flatnonzero(owner < 0)
    clusters = np.full(len(building_xy), -1, dtype=np.int64)
    clusters[rest] = cluster_objects(building_xy[rest], params.cluster_cell_m,
                                     params.min_object_points)
    n_clusters = int(clusters.max()) + 1 if len(rest) else 0
    cluster_cells = first_cells(raster_cells(building_xy, params.cluster_cell_m), clusters,
                                n_clusters)
    cells = np.vstack([np.array([footprint_cell(footprints.geometry[k], params.cluster_cell_m)
                                 for k in kept]).reshape(-1, 2), cluster_cells])
    kind = np.r_[np.zeros(len(kept), np.int64), np.ones(n_clusters, np.int64)]
    index = np.r_[kept, np.arange(n_clusters)]
    order = np.lexsort((index, kind, cells[:, 1], cells[:, 0]))
    ordered = cells[order]
    shared = np.flatnonzero((ordered[1:] == ordered[:-1]).all(axis=1))
    if len(shared):
        # tiled runs tell objects apart by this cell (pcassoc.tiling): say so
        log.warning("%d pairs of building objects share their canonical %g m cell (first: "
                    "cell %s); a tiled run counts each pair as one object",
                    len(shared), params.cluster_cell_m, ordered[shared[0]].tolist())
    new_id = np.empty(len(order), dtype=np.int64)
    new_id[order] = np.arange(len(order))
    labels = np.full(len(building_xy), -1, dtype=np.int64)
    of_footprint = np.full(len(footprints), -1, dtype=np.int64)
    of_footprint[kept] = new_id[:len(kept)]
    inside = owner >= 0
    labels[inside] = of_footprint[owner[inside]]
    clustered = clusters >= 0
    labels[clustered] = new_id[len(kept) + clusters[clustered]]
    return labels, cells[order], {int(new_id[k]): int(f) for k, f in enumerate(kept)}
