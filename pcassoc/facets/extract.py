"""From a classified LiDAR cloud to planar facets: roofs, facades, ground.

Steps: building points (class 6) are clustered into objects in plan view; each object is
segmented into planes (RANSAC + least squares, connected parts); planes are labelled roof
/ facade / other from their normal; ground points (class 2) are segmented per square
cell; walls the scan hardly saw are reconstructed under roof edges; every member point
gets a covariance.

Locality (for tiled processing).  Rasters are anchored at the CRS origin, each building's
and ground cell's RANSAC seed comes from the seed and the group's canonical raster cell,
and whatever a building's facets take from the rest of the cloud (facade orientation, the
surfaces under its roof edges) is looked up in the raw input points within
:attr:`FacetParams.context_radius_m` of it.  So the facets of a building that lies, with
that margin, inside a crop of the cloud are the same in the crop as in the whole cloud,
and so are those of a ground cell that lies wholly inside; ``Facets.order_key`` matches
them up.
"""

from __future__ import annotations

import logging

import numpy as np
from threadpoolctl import threadpool_limits
from tqdm import tqdm

from ..constants import LAS_CLASS_BUILDING, LAS_CLASS_GROUND, Surface
from ..errors import InputError
from ..geodesy.crs import require_metric
from .._open3d import open3d
from ..parallel import SharedWork, batches, resolve_processes, warm_up
from ..types import Facets, Footprints, Points
from .facade_orientation import orient_facade
from .facet_rows import FacetRow, assemble, rows_of, sorted_rows
from .footprint_roofs import clip_to_footprint, flat_roof
from .groups import KIND_BUILDING, KIND_GROUND, KIND_WALL, building_groups, ground_groups
from .object_walls import object_walls, wall_rows
from .objects import BuildingObjects, objects_of
from .options import FacetParams
from .segments import GroupTasks, Segment, segment_batch

__all__ = ["extract_facets", "start_processes"]

log = logging.getLogger(__name__)

#: Points of the groups in one pool task: large enough that pickling and the round trip
#: (~ms) stay small against the segmentation (~10 µs a point), small enough to balance.
POINTS_PER_TASK = 50_000
#: Below this many building and ground points segmentation stays in the calling process:
#: starting a spawned pool (imports in each child) costs about a second.
PARALLEL_MIN_POINTS = 500_000


def _load_open3d() -> None:
    """Warm-up task of a child process: open3d's import (~1 s)."""
    open3d()


def start_processes(n_points: int, processes: int | None = None) -> None:
    """Start the facet step's child processes now, for a cloud of about ``n_points``.

    Call it before other long work (reading the LiDAR): the children's start-up (~3 s of
    imports) then overlaps it instead of delaying the first buildings.  Nothing happens
    for clouds too small for the pool (:data:`PARALLEL_MIN_POINTS`) or one process.
    """
    if n_points >= PARALLEL_MIN_POINTS:
        warm_up(processes, _load_open3d)


def _segment_work(xyz: np.ndarray, groups: list[tuple[np.ndarray, int]], ground: bool,
                  params: FacetParams, processes: int, on_result) -> SharedWork:
    """Start the segmentation of every group (indices into ``xyz``, seed), all buildings
    or all ``ground`` cells; the work's results are lists of groups' segments in group
    order.  Work started later is taken up by the children after this one."""
    target = POINTS_PER_TASK if processes > 1 else 1
    spans = batches([len(index) for index, _ in groups], target)
    tasks = GroupTasks(xyz, groups, spans, params, processes > 1, 0 if ground else len(groups))
    return SharedWork(segment_batch, tasks, processes, on_result)


def _processes(processes: int | None, n_points: int) -> int:
    """The processes segmenting ``n_points`` building and ground points: one below
    :data:`PARALLEL_MIN_POINTS`."""
    resolved = resolve_processes(processes)  # checked whatever the size
    return resolved if n_points >= PARALLEL_MIN_POINTS else 1


def _classified(points: Points) -> tuple[np.ndarray, np.ndarray]:
    """Rows of the building (class 6) and ground (class 2) points of ``points``.

    Raises :class:`~pcassoc.errors.InputError` when there are neither.
    """
    building = np.flatnonzero(points.classification == LAS_CLASS_BUILDING)
    ground = np.flatnonzero(points.classification == LAS_CLASS_GROUND)
    if len(building) == 0 and len(ground) == 0:
        raise InputError(
            "the point cloud has no building (class 6) or ground (class 2) points; "
            "facets need a classified cloud"
        )
    return building, ground


def _object_rows(points: Points, params: FacetParams, objects: BuildingObjects,
                 object_id: int, index: np.ndarray, segments: list[Segment]) -> list[FacetRow]:
    """Facet rows of one building object from its segments (``index``: its points in
    ``points``): a flat roof where a footprint got no roof plane, roofs clipped to the
    footprint, facades facing outwards; numbered under the object's canonical cell."""
    cell = objects.cell[object_id]
    footprint = objects.footprint_of.get(object_id)
    found = rows_of(points, index, object_id, segments, params, ground=False)
    if footprint is not None and not any(r.surface == Surface.ROOF for r in found):
        flat = flat_roof(points, index, found, object_id, footprint, params)
        found += [flat] if flat is not None else []
    # facades point outwards, to the lower side of the wall
    own_roofs = [r.xyz(points) for r in found if r.surface == Surface.ROOF]
    own_roofs = np.concatenate(own_roofs) if own_roofs else np.zeros((0, 3))
    for number, row in enumerate(found):
        row.order_key = (KIND_BUILDING, int(cell[0]), int(cell[1]), number)
        if row.surface == Surface.ROOF and footprint is not None:
            clip_to_footprint(row, footprint)
        if row.surface == Surface.FACADE:
            row.normal, row.offset_m = orient_facade(
                row.normal, row.offset_m, row.centroid, object_id, own_roofs,
                objects.buildings)
    return found


def _ground_rows(points: Points, groups: list[tuple[np.ndarray, int]],
                 ground_cells: np.ndarray, segmented: list[list[Segment]],
                 params: FacetParams) -> list[FacetRow]:
    """Facet rows of the ground cells (``groups`` and their segments, ``ground_cells``
    (C, 2) their raster cells), numbered cell by cell."""
    rows = []
    for k, cell in enumerate(ground_cells):
        found = rows_of(points, groups[k][0], -1, segmented[k], params, ground=True)
        for number, row in enumerate(found):
            row.order_key = (KIND_GROUND, int(cell[0]), int(cell[1]), number)
        rows.extend(found)
    return rows


def extract_facets(
    points: Points, params: FacetParams = FacetParams(), *, progress: bool = False,
    processes: int | None = None, footprints: Footprints | None = None,
) -> Facets:
    """Planar facets of buildings and ground, with per-point covariances.

    Parameters
    ----------
    points : Points
        Classified cloud in a projected CRS (metres); class 6 is building, class 2 ground,
        other classes are ignored.
    params : FacetParams
        Segmentation options; ``params.seed`` makes the result reproducible.
    progress : bool
        Show a progress bar over buildings and ground cells (stderr).
    processes : int or None
        Local processes segmenting buildings and ground cells side by side; None: every
        available core.  Clouds of fewer than :data:`PARALLEL_MIN_POINTS` building and
        ground points, and calls inside a daemonic process (a Dask worker), use this
        process alone.  The facets do not depend on it.
    footprints : Footprints, optional
        Building footprints in the points' horizontal CRS.  Each with building points in
        or near it (``params.footprints.overhang_m``) is an object: its walls stand on
        its edges (:mod:`pcassoc.facets.footprint_walls`), its roofs' outlines are clipped
        to it, and ``Facets.object_names`` gives its footprint id.  Building points
        outside every footprint form objects of their own, with walls under their roof
        outlines.

    Returns
    -------
    Facets
        Sorted by ``order_key``: building facets object by object (roofs, scanned
        facades, others, in discovery order), then ground facets cell by cell, then
        reconstructed facades object by object; objects and cells in raster order of
        their canonical cell, object ids 0 … K-1 in that order; ``facet_id`` is the row
        number.  See :class:`FacetParams` for what a building's facets depend on.

    Raises
    ------
    InputError
        When the cloud has neither building nor ground points.

    Examples
    --------
    A flat-roofed 20 m × 10 m box, 9 m high, standing on flat ground:

    >>> import numpy as np, pyproj
    >>> rng = np.random.default_rng(0)
    >>> roof = np.column_stack([rng.random((3000, 2)) * [20, 10], np.full(3000, 9.0)])
    >>> g = rng.random((12000, 2)) * [50, 40] - [15, 15]
    >>> g = g[~((g[:, 0] > 0) & (g[:, 0] < 20) & (g[:, 1] > 0) & (g[:, 1] < 10))]
    >>> xyz = np.vstack([roof, np.column_stack([g, np.zeros(len(g))])]) + [84000, 447000, 0]
    >>> classes = np.r_[np.full(3000, 6), np.full(len(g), 2)].astype(np.uint8)
    >>> points = Points(xyz, classes, np.full(len(xyz), 0.1), np.zeros(len(xyz), np.int32),
    ...                 crs=pyproj.CRS("EPSG:7415"))
    >>> facets = extract_facets(points)
    >>> sorted(facets.surface_labels()[facets.object_id == 0].tolist())
    ['facade', 'facade', 'facade', 'facade', 'roof']
    >>> bool(facets.reconstructed[facets.surface == 3].all())
    True
    """
    require_metric(points.crs, "the points")
    building, ground = _classified(points)
    # canonical key of each building: its first raster cell, or its footprint's (objects
    # are numbered in that order, so building facets come out sorted by it)
    objects = objects_of(points, building, footprints, params)
    n_objects = len(objects.cell)
    # the groups segmented independently: buildings (their points in input order), then
    # ground cells in raster order
    groups = building_groups(building, objects.labels, objects.cell, params.seed)
    processes = _processes(processes, sum(len(index) for index, _ in groups) + len(ground))
    rows: list[FacetRow] = []
    with tqdm(total=len(groups), desc="buildings and ground cells", unit="group",
              disable=not progress) as bar, threadpool_limits(1, user_api="blas"):
        def done(result):
            bar.update(len(result))
        # the buildings first: the walls need their roofs and facades, and are built here
        # while the other processes go on with the ground cells, which (ground is planar
        # only locally) are cut in raster order while the children start on the buildings
        buildings = _segment_work(points.xyz, groups, False, params, processes, done)
        ground_part, ground_cells = ground_groups(points.xyz, ground, params.ground_cell_m,
                                                  params.seed)
        bar.total = len(groups) + len(ground_part)
        bar.refresh()
        ground_work = _segment_work(points.xyz, ground_part, True, params, processes, done)
        segmented = [segments for batch in buildings.results() for segments in batch]
        for object_id in range(n_objects):
            rows.extend(_object_rows(points, params, objects, object_id,
                                     groups[object_id][0], segmented[object_id]))
        walls = object_walls(points, rows, ground, building, objects.labels, params,
                             objects.footprint_of, objects.buildings.tree)
        segmented = [segments for batch in ground_work.results() for segments in batch]
    rows.extend(_ground_rows(points, ground_part, ground_cells, segmented, params))
    rows.extend(wall_rows(walls, objects.cell, params))
    # already in this order by construction (objects and cells are numbered in raster
    # order); sorting keeps the promise explicit
    rows = sorted_rows(rows)
    log.info("%d facets from %d objects", len(rows), n_objects)
    names = {k: str(footprints.footprint_id[f]) for k, f in objects.footprint_index.items()}
    return assemble(rows, points, params, names)
