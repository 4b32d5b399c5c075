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

import contextlib
import logging
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np
import shapely
from scipy.spatial import cKDTree
from threadpoolctl import threadpool_limits
from tqdm import tqdm

from ..constants import KDTREE_OPTIONS, LAS_CLASS_BUILDING, LAS_CLASS_GROUND, Surface
from ..errors import InputError
from ..extent import column_min
from ..geodesy import horizontal_unit_m, vertical_unit_m
from .._open3d import open3d
from ..parallel import SharedWork, batches, one_core, resolve_processes, warm_up
from ..types import Facets, Footprints, Points
from .clustering import cluster_objects, first_cells, raster_cells
from .covariance import isotropic_covariance, scanned_member_covariance
from .facades import RoofFacet, ScannedFacade, reconstruct_facades, surroundings
from .footprint_walls import footprint_cell, footprint_owner, footprint_walls, polygons_of
from .options import FACADE_SIDE_OFFSET_M, FACADE_SIDE_RADIUS_M, FacetParams
from .outline import alpha_outline
from .planes import PlaneFit, horizontal_azimuth, plane_basis, segment_planes

__all__ = ["extract_facets", "start_processes"]

log = logging.getLogger(__name__)

#: First column of ``Facets.order_key``: segmented building facets, ground facets,
#: reconstructed facades (also the kind mixed into a group's RANSAC seed).
KIND_BUILDING, KIND_GROUND, KIND_WALL = 0, 1, 2


@dataclass
class _Row:
    object_id: int
    surface: Surface
    normal: np.ndarray
    offset_m: float
    outline: np.ndarray
    centroid: np.ndarray
    area_m2: float
    rmse_m: float
    reconstructed: bool
    member_xyz: np.ndarray
    member_cov: np.ndarray
    member_source: np.ndarray
    order_key: tuple[int, int, int, int] = (0, 0, 0, 0)


def _surface_of(normal: np.ndarray, params: FacetParams) -> Surface:
    nz = abs(float(normal[2]))
    if nz <= np.sin(np.radians(params.facade_max_tilt_deg)):
        return Surface.FACADE
    if nz >= np.cos(np.radians(params.roof_max_slope_deg)):
        return Surface.ROOF
    return Surface.OTHER


def _outline(xyz: np.ndarray, normal: np.ndarray, offset_m: float,
             alpha_m: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Outline (K, 3) in the plane, centroid (3,) on the plane and area of a facet."""
    basis = plane_basis(normal)
    centre = xyz.mean(axis=0)
    centre = centre - (normal @ centre + offset_m) * normal  # onto the final plane
    uv = (xyz - centre) @ basis.T
    polygon = alpha_outline(uv, alpha_m, simplify_m=0.1)
    # alpha at least three typical spacings, so sparse facets keep one outline
    spacing = np.sqrt(polygon.area / len(uv)) if polygon is not None and polygon.area > 0 else None
    if spacing is None or 3.0 * spacing > alpha_m:
        hull = shapely.MultiPoint(uv).convex_hull
        spacing = np.sqrt(hull.area / len(uv)) if hull.area > 0 else alpha_m
        polygon = alpha_outline(uv, max(alpha_m, 3.0 * float(spacing)), simplify_m=0.1)
    if polygon is None:
        hull = shapely.MultiPoint(uv).convex_hull
        if not isinstance(hull, shapely.Polygon):
            return np.repeat(centre[None], 3, axis=0), centre, 0.0
        polygon = hull
    polygon = shapely.geometry.polygon.orient(polygon, 1.0)
    ring = np.asarray(polygon.exterior.coords)[:-1]
    # the outline and the area centroid, exactly on the plane
    outline = centre + ring @ basis
    centroid = centre + np.array([polygon.centroid.x, polygon.centroid.y]) @ basis
    return outline, centroid, float(polygon.area)


def _group_seed(seed: int, kind: int, cell: np.ndarray) -> int:
    """RANSAC seed of one building or ground cell from its canonical raster cell.

    It does not depend on how the rest of the cloud is numbered, so a tile and the whole
    scene draw the same hypotheses for the same group.

    >>> _group_seed(0, KIND_GROUND, np.array([-3, 17894])) == _group_seed(0, 1, [-3, 17894])
    True
    """
    # negative cells as their two's-complement bits: SeedSequence takes integers >= 0
    words = [int(seed), int(kind)] + [int(c) & 0xFFFF_FFFF_FFFF_FFFF for c in cell]
    return int(np.random.SeedSequence(words).generate_state(1, dtype=np.uint64)[0])


@dataclass(frozen=True)
class _Buildings:
    """All building points (plan view tree), their heights and object ids (-1: none)."""

    tree: cKDTree | None
    z: np.ndarray
    object_id: np.ndarray


def _orient_facade(normal: np.ndarray, offset: float, centroid: np.ndarray, object_id: int,
                   own_roofs: np.ndarray, buildings: _Buildings) -> tuple[np.ndarray, float]:
    """Flip a facade normal to point outwards: towards the lower side of the wall.

    One metre to each side of the wall, the median height of roof points is compared: the
    roofs of the facade's own building (``own_roofs`` (R, 3), its roof members) and the
    raw points of any other building; a side with none is open ground, the lowest of all.
    A wall between a tower and a nave thus faces the nave.  With no roof on either side,
    the normal points away from the nearest points of its own roofs; with no own roofs it
    is left as fitted.  Only points within ``FACADE_SIDE_OFFSET_M + FACADE_SIDE_RADIUS_M``
    (1.75 m) of the centroid count, never the rest of the cloud.
    """
    own_tree = cKDTree(own_roofs[:, :2], **KDTREE_OPTIONS) if len(own_roofs) else None
    horizontal = normal[:2] / max(np.linalg.norm(normal[:2]), 1e-12)

    def side_height(sign: float) -> float:
        at = centroid[:2] + sign * FACADE_SIDE_OFFSET_M * horizontal
        heights = []
        if own_tree is not None:
            heights.append(own_roofs[own_tree.query_ball_point(at, FACADE_SIDE_RADIUS_M), 2])
        if buildings.tree is not None:
            hits = np.asarray(buildings.tree.query_ball_point(at, FACADE_SIDE_RADIUS_M),
                              dtype=np.int64)
            heights.append(buildings.z[hits[buildings.object_id[hits] != object_id]])
        z = np.concatenate(heights) if heights else np.zeros(0)
        return float(np.median(z)) if len(z) >= 2 else -np.inf

    ahead, behind = side_height(1.0), side_height(-1.0)
    if ahead == behind:  # both open (or equal): away from the closest own roof points
        if own_tree is None:
            return normal, offset
        _, nearest = own_tree.query(centroid[:2], k=min(20, len(own_roofs)))
        away = centroid[:2] - own_roofs[np.atleast_1d(nearest), :2].mean(axis=0)
        flip = float(away @ horizontal) < 0
    else:
        flip = ahead > behind
    return (-normal, -offset) if flip else (normal, offset)


def _member_cov(points: Points, members: np.ndarray, normal: np.ndarray, rmse: float,
                area: float, params: FacetParams) -> np.ndarray:
    if params.covariance == "isotropic":
        return isotropic_covariance(points.sigma_m[members])
    basis = np.vstack([plane_basis(normal), normal])
    spacing = np.sqrt(area / len(members)) if area > 0 else 0.0
    return scanned_member_covariance(basis, rmse, spacing, points.sigma_m[members])


@dataclass(frozen=True)
class _Segment:
    """One plane of a group: members (sorted indices into the group), fit and outline."""

    members: np.ndarray
    fit: PlaneFit
    outline: np.ndarray
    centroid: np.ndarray
    area_m2: float


def _segment_points(xyz: np.ndarray, seed: int, params: FacetParams) -> list[_Segment]:
    """Planes of one building or ground cell (xyz (N, 3), metres), with their outlines."""
    segments = segment_planes(
        xyz,
        distance_m=params.distance_m,
        min_points=params.min_facet_points,
        normal_angle_deg=params.normal_angle_deg,
        seed=seed,
    )
    return [_Segment(members, fit, *_outline(xyz[members], fit.normal, fit.offset_m,
                                              params.alpha_m))
            for members, fit in segments]


def _segment_batch(task: tuple[list[tuple[np.ndarray, int]], FacetParams, bool]
                   ) -> list[list[_Segment]]:
    """Pool task: the planes of several groups, given as (xyz, seed) pairs; on one thread
    (:func:`~pcassoc.parallel.one_core`) when processes share the cores."""
    groups, params, shared = task
    with one_core() if shared else contextlib.nullcontext():
        return [_segment_points(xyz, seed, params) for xyz, seed in groups]


@dataclass(frozen=True)
class _GroupTasks(Sequence):
    """The pool tasks of :func:`_segment_groups`, each made when it is taken: only the
    coordinates of the tasks in flight are copied, not those of the whole cloud."""

    xyz: np.ndarray
    groups: list[tuple[np.ndarray, int]]
    spans: list[slice]
    params: FacetParams
    shared: bool  # more than one process: each on one thread

    def __len__(self) -> int:
        return len(self.spans)

    def __getitem__(self, k):
        if not 0 <= k < len(self.spans):
            raise IndexError(k)
        return [(self.xyz[index], seed) for index, seed in self.groups[self.spans[k]]], \
            self.params, self.shared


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


def _segment_work(xyz: np.ndarray, groups: list[tuple[np.ndarray, int]], n_first: int,
                  params: FacetParams, processes: int, on_result) -> tuple[SharedWork, int]:
    """Start the segmentation of every group (indices into ``xyz``, seed).

    Returns the work, whose results are lists of groups' segments in group order, and
    the number of its tasks that hold the first ``n_first`` groups (the buildings: their
    results are needed first, and no task mixes them with the rest).
    """
    if sum(len(index) for index, _ in groups) < PARALLEL_MIN_POINTS:
        processes = 1
    target = POINTS_PER_TASK if processes > 1 else 1
    sizes = [len(index) for index, _ in groups]
    first = batches(sizes[:n_first], target)
    rest = [slice(span.start + n_first, span.stop + n_first)
            for span in batches(sizes[n_first:], target)]
    tasks = _GroupTasks(xyz, groups, first + rest, params, processes > 1)
    return SharedWork(_segment_batch, tasks, processes, on_result), len(first)


def _rows_of(points: Points, index: np.ndarray, object_id: int, segments: list[_Segment],
             params: FacetParams, ground: bool) -> list[_Row]:
    """Facet rows of one group's segments (``index``: the group's points in ``points``)."""
    rows = []
    for segment in segments:
        members = index[segment.members]
        fit = segment.fit
        surface = _surface_of(fit.normal, params)
        if ground:
            surface = Surface.GROUND if surface == Surface.ROOF else Surface.OTHER
        rows.append(
            _Row(
                object_id if not ground else -1,
                surface,
                fit.normal,
                fit.offset_m,
                segment.outline,
                segment.centroid,
                segment.area_m2,
                fit.rmse_m,
                False,
                points.xyz[members],
                _member_cov(points, members, fit.normal, fit.rmse_m, segment.area_m2, params),
                members,
            )
        )
    return rows


def _building_axes(rows: list[_Row]) -> dict[int, float]:
    """Dominant axis (rad, mod 90°) of each building from its pitched roofs and facades.

    Slope directions of pitched roofs and normals of scanned facades, weighted by area,
    averaged as angles mod 90° (the mean of 4θ on the circle).  Objects without such
    evidence (a flat roof only) get no axis.
    """
    sums: dict[int, complex] = {}
    for row in rows:
        if row.object_id < 0 or row.surface not in (Surface.ROOF, Surface.FACADE):
            continue
        theta = horizontal_azimuth(row.normal)
        if theta is None:
            continue
        sums[row.object_id] = sums.get(row.object_id, 0j) + row.area_m2 * np.exp(4j * theta)
    return {k: float(np.angle(v) / 4.0) for k, v in sums.items() if abs(v) > 0}


def _walls(points: Points, building_rows: list[_Row], ground: np.ndarray, building: np.ndarray,
           labels: np.ndarray, params: FacetParams, footprint_of: dict) -> list:
    """Facades under the roof edges of ``building_rows`` (none when
    ``params.reconstruct_facades`` is off), on the footprints' edges for the objects in
    ``footprint_of`` (object id → footprint geometry); ``ground`` and ``building``: the
    rows of those classes in ``points``, ``labels`` the building points' object ids."""
    if not params.reconstruct_facades:
        return []
    scanned = [ScannedFacade(r.object_id, r.normal, r.offset_m, r.outline)
               for r in building_rows if r.surface == Surface.FACADE]
    roofs = [RoofFacet(r.object_id, r.normal, r.offset_m, r.member_xyz,
                       points.sigma_m[r.member_source])
             for r in building_rows if r.surface == Surface.ROOF]
    walls = reconstruct_facades(
        [r for r in roofs if r.object_id not in footprint_of],
        points.xyz[ground],
        scanned,
        params.walls,
        _building_axes(building_rows),
        building_xyz=points.xyz[building],
        building_object=labels,
    )
    if footprint_of:
        around = surroundings([], points.xyz[ground], points.xyz[building], labels)
        roofs_of: dict[int, list] = {}
        scanned_of: dict[int, list] = {}
        for roof in roofs:
            roofs_of.setdefault(roof.object_id, []).append(roof)
        for facade in scanned:
            scanned_of.setdefault(facade.object_id, []).append(facade)
        for object_id, geometry in sorted(footprint_of.items()):
            walls += footprint_walls(geometry, object_id, roofs_of.get(object_id, []),
                                     scanned_of.get(object_id, []), around, params.walls,
                                     params.footprints)
    return walls


def _objects(building_xy: np.ndarray, footprints: Footprints | None, params: FacetParams
             ) -> tuple[np.ndarray, np.ndarray, dict[int, int]]:
    """Building objects: (B,) object id of each building point (-1: none), (K, 2) the
    canonical raster cell of each object, and object id → footprint index.

    Without footprints the objects are the plan-view clusters.  With them, points in (or
    within ``overhang_m`` of) a footprint are its building, when it has at least
    ``min_object_points``; the rest are clustered.  Objects are numbered in raster order
    of their canonical cell (a footprint's: of its smallest vertex), footprints first on
    a tie, so the numbering does not depend on the extent of the cloud.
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


def _flat_roof(points: Points, index: np.ndarray, found: list[_Row], object_id: int,
               geometry, params: FacetParams) -> _Row | None:
    """A flat roof over a footprint whose building points gave no roof plane (too few,
    or too rough): its outline the footprint's (largest part), at the median height of
    the points no other facet took, which are its members; their robust spread is its
    RMSE (the 3D BAG's LoD 1 answer: a block at a height of the points)."""
    taken = np.concatenate([r.member_source for r in found]) if found else np.zeros(0, int)
    members = np.setdiff1d(index, taken)
    if len(members) < 3:
        return None
    z = points.xyz[members, 2]
    height = float(np.median(z))
    rmse = max(float(1.4826 * np.median(np.abs(z - height))), float(np.median(
        points.sigma_m[members])))
    part = shapely.geometry.polygon.orient(max(polygons_of(geometry), key=lambda p: p.area), 1.0)
    xy = np.asarray(part.exterior.coords)[:-1]
    normal = np.array([0.0, 0.0, 1.0])
    return _Row(object_id, Surface.ROOF, normal, -height,
                np.column_stack([xy, np.full(len(xy), height)]),
                np.array([part.centroid.x, part.centroid.y, height]), float(part.area), rmse,
                False, points.xyz[members],
                _member_cov(points, members, normal, rmse, float(part.area), params), members)


def _clipped(row: _Row, geometry) -> None:
    """Clip a roof row's outline to its footprint (plan view); its members stay (the
    overhang's points are scanned roof)."""
    n = row.normal
    if abs(n[2]) < 1e-6 or row.area_m2 <= 0:
        return
    plan = shapely.Polygon(row.outline[:, :2])
    if not plan.is_valid:
        plan = shapely.make_valid(plan)
    clipped = plan.intersection(geometry)
    parts = [p for p in polygons_of(clipped) if isinstance(p, shapely.Polygon) and p.area > 0]
    if not parts:
        return
    part = shapely.geometry.polygon.orient(max(parts, key=lambda p: p.area), 1.0)
    xy = np.asarray(part.exterior.coords)[:-1]

    def on_plane(xy: np.ndarray) -> np.ndarray:
        z = -(n[0] * xy[:, 0] + n[1] * xy[:, 1] + row.offset_m) / n[2]
        return np.column_stack([xy, z])

    outline = on_plane(xy)
    if n[2] < 0:  # counter-clockwise seen from the normal side
        outline = outline[::-1]
    row.outline = outline
    row.centroid = on_plane(np.array([[part.centroid.x, part.centroid.y]]))[0]
    row.area_m2 = float(part.area / abs(n[2]))


def _require_metric(points: Points) -> None:
    if points.crs is None:
        return
    vertical = vertical_unit_m(points.crs)
    if horizontal_unit_m(points.crs) != 1.0 or (vertical is not None and vertical != 1.0):
        raise InputError(
            f"the points are in {points.crs.name!r}, whose units are not metres; facets "
            "need metres: reproject first (pcassoc.geodesy.reproject_points)"
        )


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
    _require_metric(points)
    building = np.flatnonzero(points.classification == LAS_CLASS_BUILDING)
    ground = np.flatnonzero(points.classification == LAS_CLASS_GROUND)
    if len(building) == 0 and len(ground) == 0:
        raise InputError(
            "the point cloud has no building (class 6) or ground (class 2) points; "
            "facets need a classified cloud"
        )
    building_xy = points.xyz[building, :2]
    # canonical key of each building: its first raster cell, or its footprint's (objects
    # are numbered in that order, so building facets come out sorted by it)
    labels, object_cell, footprint_index = _objects(building_xy, footprints, params)
    n_objects = len(object_cell)
    footprint_of = {k: footprints.geometry[f] for k, f in footprint_index.items()}
    buildings = _Buildings(cKDTree(building_xy, **KDTREE_OPTIONS) if len(building) else None,
                           points.xyz[building, 2], labels)
    order = np.argsort(labels, kind="stable")
    bounds = np.searchsorted(labels[order], np.arange(n_objects + 1))
    # the groups segmented independently: buildings (their points in input order), then
    # ground cells (ground is planar only locally) in raster order
    groups = [(building[order[bounds[k]:bounds[k + 1]]],
               _group_seed(params.seed, KIND_BUILDING, object_cell[k])) for k in range(n_objects)]
    ground_cells = np.zeros((0, 2), dtype=np.int64)
    if len(ground):
        cells = raster_cells(points.xyz[ground, :2], params.ground_cell_m)
        shifted = cells - column_min(cells)
        key = shifted[:, 0] * (shifted[:, 1].max() + 1) + shifted[:, 1]
        g_order = np.argsort(key, kind="stable")  # input order within a cell
        _, starts = np.unique(key[g_order], return_index=True)
        ground_cells = cells[g_order[starts]]
        groups += [(ground[g_order[lo:hi]], _group_seed(params.seed, KIND_GROUND, cell))
                   for lo, hi, cell in zip(starts, list(starts[1:]) + [len(ground)],
                                           ground_cells)]
    rows: list[_Row] = []
    with tqdm(total=len(groups), desc="buildings and ground cells", unit="group",
              disable=not progress) as bar, threadpool_limits(1, user_api="blas"):
        work, n_building_tasks = _segment_work(
            points.xyz, groups, n_objects, params, resolve_processes(processes),
            on_result=lambda result: bar.update(len(result)))
        # the buildings first: the walls need their roofs and facades, and are built here
        # while the other processes go on with the ground cells
        segmented = [segments for batch in work.wait_for(range(n_building_tasks))
                     for segments in batch]
        for object_id in range(n_objects):
            cell = object_cell[object_id]
            found = _rows_of(points, groups[object_id][0], object_id, segmented[object_id],
                             params, ground=False)
            if object_id in footprint_of and not any(r.surface == Surface.ROOF for r in found):
                flat = _flat_roof(points, groups[object_id][0], found, object_id,
                                  footprint_of[object_id], params)
                found += [flat] if flat is not None else []
            # facades point outwards, to the lower side of the wall
            own_roofs = [r.member_xyz for r in found if r.surface == Surface.ROOF]
            own_roofs = np.concatenate(own_roofs) if own_roofs else np.zeros((0, 3))
            for number, row in enumerate(found):
                row.order_key = (KIND_BUILDING, int(cell[0]), int(cell[1]), number)
                if row.surface == Surface.ROOF and object_id in footprint_of:
                    _clipped(row, footprint_of[object_id])
                if row.surface == Surface.FACADE:
                    row.normal, row.offset_m = _orient_facade(
                        row.normal, row.offset_m, row.centroid, object_id, own_roofs,
                        buildings)
            rows.extend(found)
        walls = _walls(points, rows, ground, building, labels, params, footprint_of)
        segmented = [segments for batch in work.results()[n_building_tasks:]
                     for segments in batch]
    for k, cell in enumerate(ground_cells):
        found = _rows_of(points, groups[n_objects + k][0], -1, segmented[k], params,
                         ground=True)
        for number, row in enumerate(found):
            row.order_key = (KIND_GROUND, int(cell[0]), int(cell[1]), number)
        rows.extend(found)
    walls_of: dict[int, int] = {}
    for wall in walls:
        cell = object_cell[wall.object_id]
        number = walls_of.get(wall.object_id, 0)
        walls_of[wall.object_id] = number + 1
        cov = wall.sample_cov
        if params.covariance == "isotropic":
            cov = isotropic_covariance(np.full(len(wall.sample_xyz), wall.sigma_across_m))
        rows.append(
            _Row(wall.object_id, Surface.FACADE, wall.normal, wall.offset_m, wall.polygon,
                 wall.centroid, wall.area_m2, wall.sigma_across_m, True, wall.sample_xyz, cov,
                 np.full(len(wall.sample_xyz), -1, dtype=np.int64),
                 (KIND_WALL, int(cell[0]), int(cell[1]), number))
        )
    # already in this order by construction (objects and cells are numbered in raster
    # order); sorting keeps the promise explicit
    keys = np.array([r.order_key for r in rows], dtype=np.int64).reshape(-1, 4)
    rows = [rows[i] for i in np.lexsort(keys.T[::-1])]
    log.info("%d facets from %d objects", len(rows), n_objects)
    names = {k: str(footprints.footprint_id[f]) for k, f in footprint_index.items()}
    return _assemble(rows, points, params, names)


def _assemble(rows: list[_Row], points: Points, params: FacetParams,
              object_names: dict[int, str]) -> Facets:
    m = len(rows)
    n_members = np.array([len(r.member_xyz) for r in rows], dtype=np.int64)
    ends = np.cumsum(n_members)
    point_xyz = np.empty((int(ends[-1]) if m else 0, 3))
    point_cov = np.empty((len(point_xyz), 3, 3))
    point_source = np.empty(len(point_xyz), dtype=np.int64)
    for row, end, n in zip(rows, ends, n_members):
        point_xyz[end - n:end] = row.member_xyz
        point_cov[end - n:end] = row.member_cov
        point_source[end - n:end] = row.member_source
        # each row's copies go as soon as they are in the arrays: the members are not
        # held twice (at 20 M points that is a gigabyte of covariances)
        row.member_xyz = row.member_cov = row.member_source = None

    def stack(values, shape):
        return np.array(values, dtype=np.float64).reshape(shape)

    return Facets(
        facet_id=np.arange(m, dtype=np.int64),
        object_id=np.array([r.object_id for r in rows], dtype=np.int64),
        surface=np.array([int(r.surface) for r in rows], dtype=np.uint8),
        normal=stack([r.normal for r in rows], (m, 3)),
        offset_m=stack([r.offset_m for r in rows], (m,)),
        centroid=stack([r.centroid for r in rows], (m, 3)),
        area_m2=stack([r.area_m2 for r in rows], (m,)),
        n_points=n_members,
        rmse_m=stack([r.rmse_m for r in rows], (m,)),
        reconstructed=np.array([r.reconstructed for r in rows], dtype=bool),
        outline=tuple(r.outline for r in rows),
        point_xyz=point_xyz,
        point_facet=np.repeat(np.arange(m, dtype=np.int64), n_members),
        point_cov=point_cov,
        point_source=point_source,
        crs=points.crs,
        params=asdict(params),
        order_key=np.array([r.order_key for r in rows], dtype=np.int64).reshape(m, 4),
        object_names=object_names,
    )
