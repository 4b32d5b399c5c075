"""From a classified LiDAR cloud to planar facets: roofs, facades, ground.

Steps: building points (class 6) are clustered into objects in plan view; each object is
segmented into planes (RANSAC + least squares, connected parts); planes are labelled roof
/ facade / other from their normal; ground points (class 2) are segmented per square
cell; walls the scan hardly saw are reconstructed under roof edges; every member point
gets a covariance.
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass, replace

import numpy as np
import shapely
from scipy.spatial import cKDTree
from tqdm import tqdm

from ..constants import DEFAULT_LIDAR_SIGMA_M, LAS_CLASS_BUILDING, LAS_CLASS_GROUND, Surface
from ..errors import InputError
from ..geodesy import horizontal_unit_m, vertical_unit_m
from ..types import Facets, Points
from .clustering import cluster_objects
from .covariance import isotropic_covariance, plane_covariance, scanned_member_covariance
from .facades import RoofFacet, ScannedFacade, reconstruct_facades
from .options import FacetParams
from .outline import alpha_outline
from .planes import horizontal_azimuth, plane_basis, segment_planes

__all__ = ["extract_facets"]

log = logging.getLogger(__name__)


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


def _orient_facade(normal: np.ndarray, offset: float, centroid: np.ndarray,
                   roof_tree: cKDTree | None, roof_xyz: np.ndarray) -> tuple[np.ndarray, float]:
    """Flip a facade normal to point outwards: towards the lower side of the wall.

    One metre to each side of the wall, the median height of roof points (any building)
    is compared; a side with no roof is open ground, the lowest of all.  A wall between
    a tower and a nave thus faces the nave.  With no roof on either side, the normal
    points away from the nearest roof points; with no roofs at all it is left as fitted.
    """
    if roof_tree is None:
        return normal, offset
    horizontal = normal[:2] / max(np.linalg.norm(normal[:2]), 1e-12)

    def side_height(sign: float) -> float:
        hits = roof_tree.query_ball_point(centroid[:2] + sign * horizontal, 0.75)
        return float(np.median(roof_xyz[hits, 2])) if len(hits) >= 2 else -np.inf

    ahead, behind = side_height(1.0), side_height(-1.0)
    if ahead == behind:  # both open (or equal): away from the closest roof points
        _, nearest = roof_tree.query(centroid[:2], k=min(20, len(roof_xyz)))
        away = centroid[:2] - roof_xyz[np.atleast_1d(nearest), :2].mean(axis=0)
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


def _segment_group(points: Points, index: np.ndarray, object_id: int, seed: int,
                   params: FacetParams, ground: bool) -> list[_Row]:
    rows = []
    segments = segment_planes(
        points.xyz[index],
        distance_m=params.distance_m,
        min_points=params.min_facet_points,
        normal_angle_deg=params.normal_angle_deg,
        seed=seed,
    )
    for members_local, fit in segments:
        members = index[members_local]
        surface = _surface_of(fit.normal, params)
        if ground:
            surface = Surface.GROUND if surface == Surface.ROOF else Surface.OTHER
        outline, centroid, area = _outline(points.xyz[members], fit.normal, fit.offset_m,
                                           params.alpha_m)
        rows.append(
            _Row(
                object_id if not ground else -1,
                surface,
                fit.normal,
                fit.offset_m,
                outline,
                centroid,
                area,
                fit.rmse_m,
                False,
                points.xyz[members],
                _member_cov(points, members, fit.normal, fit.rmse_m, area, params),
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
    points: Points, params: FacetParams = FacetParams(), *, progress: bool = False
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
        Show a progress bar over buildings (stderr).

    Returns
    -------
    Facets
        Building facets object by object (roofs, scanned facades, others, in discovery
        order), then ground facets, then reconstructed facades; ``facet_id`` is the row
        number.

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
    labels = cluster_objects(points.xyz[building, :2], params.cluster_cell_m,
                             params.min_object_points)
    n_objects = int(labels.max()) + 1 if len(labels) else 0
    order = np.argsort(labels, kind="stable")
    bounds = np.searchsorted(labels[order], np.arange(n_objects + 1))
    rows: list[_Row] = []
    for object_id in tqdm(range(n_objects), desc="buildings", unit="bldg", disable=not progress):
        index = building[order[bounds[object_id]:bounds[object_id + 1]]]
        rows.extend(_segment_group(points, index, object_id, params.seed + object_id, params,
                                   ground=False))

    # facades point outwards, to the lower side of the wall
    roof_rows = [r for r in rows if r.surface == Surface.ROOF]
    roof_xyz = np.concatenate([r.member_xyz for r in roof_rows]) if roof_rows else np.zeros((0, 3))
    roof_tree = cKDTree(roof_xyz[:, :2]) if len(roof_xyz) else None
    for row in rows:
        if row.surface == Surface.FACADE:
            row.normal, row.offset_m = _orient_facade(row.normal, row.offset_m, row.centroid,
                                                      roof_tree, roof_xyz)

    # ground, cell by cell (ground is planar only locally)
    if len(ground):
        cell = np.floor((points.xyz[ground, :2] - points.xyz[ground, :2].min(axis=0))
                        / params.ground_cell_m).astype(np.int64)
        key = cell[:, 0] * (cell[:, 1].max() + 1) + cell[:, 1]
        g_order = np.argsort(key, kind="stable")
        _, starts = np.unique(key[g_order], return_index=True)
        for number, (lo, hi) in enumerate(zip(starts, list(starts[1:]) + [len(ground)])):
            index = ground[g_order[lo:hi]]
            rows.extend(_segment_group(points, index, -1, params.seed + 1_000_000 + number,
                                       params, ground=True))

    if params.reconstruct_facades:
        walls_params = replace(params.walls, lidar_sigma_m=float(np.median(points.sigma_m))
                               if len(points) else DEFAULT_LIDAR_SIGMA_M)
        scanned = [ScannedFacade(r.object_id, r.normal, r.offset_m, r.outline)
                   for r in rows if r.surface == Surface.FACADE]
        walls = reconstruct_facades(
            [RoofFacet(r.object_id, r.normal, r.offset_m, r.member_xyz) for r in roof_rows],
            points.xyz[ground],
            scanned,
            walls_params,
            _building_axes(rows),
        )
        for wall in walls:
            cov = wall.sample_cov
            if params.covariance == "isotropic":
                cov = isotropic_covariance(np.full(len(wall.sample_xyz), wall.sigma_across_m))
            rows.append(
                _Row(wall.object_id, Surface.FACADE, wall.normal, wall.offset_m, wall.polygon,
                     wall.centroid, wall.area_m2, wall.sigma_across_m, True, wall.sample_xyz, cov,
                     np.full(len(wall.sample_xyz), -1, dtype=np.int64))
            )
    log.info("%d facets from %d objects", len(rows), n_objects)
    return _assemble(rows, points, params)


def _assemble(rows: list[_Row], points: Points, params: FacetParams) -> Facets:
    m = len(rows)
    n_members = np.array([len(r.member_xyz) for r in rows], dtype=np.int64)
    def stack(values, shape):  # noqa: E306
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
        point_xyz=np.concatenate([r.member_xyz for r in rows]) if m else np.zeros((0, 3)),
        point_facet=np.repeat(np.arange(m, dtype=np.int64), n_members),
        point_cov=np.concatenate([r.member_cov for r in rows]) if m else np.zeros((0, 3, 3)),
        point_source=np.concatenate([r.member_source for r in rows]).astype(np.int64)
        if m else np.zeros(0, np.int64),
        crs=points.crs,
        params=asdict(params),
    )
