"""Planar surfaces of a city model or a mesh as facets, with member points sampled on them.

A city model (CityJSON) or a mesh gives polygons, not points.  Each planar polygon becomes
one facet row, so that :func:`pcassoc.association.candidates_from` and
:func:`pcassoc.link` treat it like a LiDAR facet:

- plane: the Newell normal of the exterior ring (area weighted, robust for concave rings;
  it points outwards when the ring runs counter-clockwise seen from outside, as CityJSON
  requires) through the ring's vertex mean; roofs and ground are then turned to point up
  (a CityJSON GroundSurface points down, out of the solid), facades and other surfaces
  keep the outward normal;
- outline: the exterior ring projected on that plane; holes are not stored but are cut
  from the area and from the sampling;
- member points: a square grid of ``spacing_m`` in the plane's (u, v) axes, anchored at the
  polygon's lower-left bound plus half a spacing (deterministic), kept inside the polygon;
  a polygon too small for any grid point gets one point on its surface;
- member covariance (:func:`~pcassoc.facets.covariance.plane_covariance`, as for LiDAR
  members): across the plane the facet's ``rmse_m``, in the plane
  ``sqrt(spacing² / 12 + sigma²)`` (the patch a sample stands for, plus the model error);
- ``rmse_m``: the model's stated 1-sigma accuracy ``sigma_m``, combined in quadrature with
  the RMS distance of the polygon's vertices from its plane (zero for a planar polygon;
  a warped LOD2 roof polygon is thus known less well);
- ``reconstructed`` is False: the flag means "facade built by pcassoc under a roof edge"
  (reports and exports say so); model surfaces are neither that nor scanned, which
  ``point_source == -1`` and ``params["origin"]`` ("citymodel" or "mesh") tell.

Surface kinds come from the model's semantics when it has them; otherwise
(:data:`None`, e.g. LOD1 solids without semantics, meshes) from the normal: within
:data:`FACADE_MAX_TILT_DEG` of vertical a facade, otherwise facing up a roof, facing down
the ground when the polygon lies at the bottom of its object (within
:data:`BOTTOM_TOLERANCE_M` of the object's lowest vertex: the footprint) and other where
it does not (the underside of an overhang or a passage).

Accuracy.  The 3DBAG quality notes give an RMSE between LOD2 models and the AHN points of
about 0.25 m for flat roofs and 0.5–1 m for the worst-fitting parts of non-flat roofs, so
:data:`DEFAULT_MODEL_SIGMA_M` is 0.3 m; give a larger ``sigma_m`` for LOD1 block models
(roof heights off by metres on pitched roofs) or older models.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import pyproj
import shapely

from ..constants import DEFAULT_MODEL_SIGMA_M, DEFAULT_MODEL_SPACING_M, Surface
from ..errors import InputError
from ..types import Facets
from .covariance import plane_covariance
from .groups import KIND_MODEL

__all__ = [
    "BOTTOM_TOLERANCE_M",
    "DEFAULT_MODEL_SIGMA_M",
    "DEFAULT_SPACING_M",
    "FACADE_MAX_TILT_DEG",
    "ModelSurface",
    "ModelTargets",
    "facets_from_surfaces",
    "surface_from_normal",
]

log = logging.getLogger(__name__)

#: Default grid spacing of the member points sampled on model surfaces, metres (and the
#: model's 1-sigma accuracy, see the module doc): declared with the run options
DEFAULT_SPACING_M = DEFAULT_MODEL_SPACING_M
#: A polygon without a semantic label within this angle of vertical is a facade, degrees
#: (the tolerance of LiDAR facet labelling, :class:`~pcassoc.facets.FacetParams`).
FACADE_MAX_TILT_DEG = 10.0
#: A down-facing polygon whose highest vertex lies within this height of its object's
#: lowest vertex is the object's footprint (ground), metres.
BOTTOM_TOLERANCE_M = 0.5
#: Polygons with less area than this are dropped (slivers of rounding), m².
MIN_AREA_M2 = 1e-6


@dataclass(frozen=True)
class ModelSurface:
    """One planar polygon of a model, in a projected CRS, metres.

    Attributes
    ----------
    exterior : (K, 3) float64
        Exterior ring, K >= 3, counter-clockwise seen from outside the object (its
        right-hand normal points outwards); a repeated closing vertex is allowed.
    holes : tuple of (H_j, 3) float64
        Interior rings (openings), any orientation.
    object_id : int
        Integer id of the object (building) the polygon belongs to.
    surface : int or None
        :class:`~pcassoc.constants.Surface` code from the model's semantics; None to
        classify by the normal (see the module doc).
    name : str
        The id of the model object that holds the polygon (e.g. a CityJSON BuildingPart).
    semantic : str
        The model's semantic type ('RoofSurface', …), '' when it has none.
    """

    exterior: np.ndarray
    holes: tuple[np.ndarray, ...] = ()
    object_id: int = -1
    surface: int | None = None
    name: str = ""
    semantic: str = ""


@dataclass(frozen=True)
class ModelTargets:
    """Facets made from a model, and what ties them back to the model's objects.

    Attributes
    ----------
    facets : Facets
        Pass to :func:`pcassoc.association.candidates_from` (``facets=``).
    object_names : dict of int to str
        Model id of each integer ``object_id`` (a CityJSON root object, e.g. a Building,
        or a mesh's geometry name / component), for the outputs.
    facet_object : tuple of M str
        Id of the model object each facet comes from (e.g. the BuildingPart).
    facet_semantic : tuple of M str
        The model's semantic type of each facet ('' where the kind came from the normal).
    source : str
        The file the model was read from.
    """

    facets: Facets
    object_names: dict[int, str]
    facet_object: tuple[str, ...]
    facet_semantic: tuple[str, ...]
    source: str = "model"
    skipped: dict[str, int] = field(default_factory=dict, compare=False)

    def meeting(self, xmin: float, ymin: float, xmax: float, ymax: float) -> "ModelTargets":
        """The objects (whole: every facet of an object one of whose facets' outlines
        meets the box, plan view, CRS units) and the object-less facets that meet the box;
        facets renumbered in order (:meth:`Facets.select`), their order keys kept."""
        facets = self.facets
        low = np.array([ring[:, :2].min(axis=0) for ring in facets.outline]).reshape(-1, 2)
        high = np.array([ring[:, :2].max(axis=0) for ring in facets.outline]).reshape(-1, 2)
        meets = ((low[:, 0] <= xmax) & (high[:, 0] >= xmin) & (low[:, 1] <= ymax)
                 & (high[:, 1] >= ymin))
        objects = np.unique(facets.object_id[meets & (facets.object_id >= 0)])
        keep = np.where(facets.object_id >= 0, np.isin(facets.object_id, objects), meets)
        kept = set(objects.tolist())
        return dataclasses.replace(
            self, facets=facets.select(keep),
            object_names={k: v for k, v in self.object_names.items() if k in kept},
            facet_object=tuple(np.asarray(self.facet_object, dtype=object)[keep]),
            facet_semantic=tuple(np.asarray(self.facet_semantic, dtype=object)[keep]))


def surface_from_normal(normal: np.ndarray, at_bottom: np.ndarray) -> np.ndarray:
    """(M,) uint8 :class:`~pcassoc.constants.Surface` codes of polygons from their normals.

    Parameters
    ----------
    normal : (M, 3) float64
        Outward unit normals.
    at_bottom : (M,) bool
        Whether each polygon lies at the bottom of its object (see the module doc).

    Examples
    --------
    >>> surface_from_normal(np.array([[0, 0, 1.0], [1.0, 0, 0], [0, 0, -1.0], [0, 0, -1.0]]),
    ...                     np.array([False, False, True, False])).tolist()
    [2, 3, 1, 0]
    """
    nz = np.asarray(normal, dtype=np.float64)[:, 2]
    out = np.where(nz > 0, Surface.ROOF, np.where(at_bottom, Surface.GROUND, Surface.OTHER))
    out = np.where(np.abs(nz) <= np.sin(np.radians(FACADE_MAX_TILT_DEG)), Surface.FACADE, out)
    return out.astype(np.uint8)


def _newell_normal(ring: np.ndarray) -> np.ndarray:
    """Area vector (3,) of a closed ring (K, 3): twice the area times the right-hand normal.

    The sum of the edges' cross products, written per component (``np.cross`` costs ten
    times more on one ring of a few vertices).
    """
    x, y, z = ring.T
    xn, yn, zn = np.roll(ring, -1, axis=0).T
    return np.array([(y * zn - z * yn).sum(), (z * xn - x * zn).sum(), (x * yn - y * xn).sum()])


def _plane_bases(normal: np.ndarray) -> np.ndarray:
    """(M, 3, 3) rows u, v, n for (M, 3) unit normals: the axes of
    :func:`~pcassoc.facets.planes.plane_basis`, for many normals at once."""
    reference = np.zeros_like(normal)
    steep = np.abs(normal[:, 2]) < 0.9
    reference[steep, 2] = 1.0
    reference[~steep, 0] = 1.0
    u = np.cross(reference, normal)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return np.stack([u, np.cross(normal, u), normal], axis=1)


def _open_ring(ring: object, where: str) -> np.ndarray:
    ring = np.asarray(ring, dtype=np.float64)
    if ring.ndim != 2 or ring.shape[1] != 3:
        raise InputError(f"{where}: expected a ring of (K, 3) coordinates, got shape {ring.shape}")
    if len(ring) > 1 and np.array_equal(ring[0], ring[-1]):
        ring = ring[:-1]
    return ring


@dataclass(frozen=True)
class _Plane:
    normal: np.ndarray  # (3,) outward unit normal
    centre: np.ndarray  # (3,) on the plane, the exterior's vertex mean
    warp_m: float  # RMS distance of the ring vertices from the plane
    exterior: np.ndarray
    holes: tuple[np.ndarray, ...]


def _plane_of(surface: ModelSurface, where: str) -> _Plane | None:
    exterior = _open_ring(surface.exterior, where)
    holes = tuple(_open_ring(h, where) for h in surface.holes)
    holes = tuple(h for h in holes if len(h) >= 3)
    if len(exterior) < 3 or not np.isfinite(exterior).all():
        return None
    centre = exterior.mean(axis=0)
    # centred first: the cross products of national-grid coordinates would lose the area
    area_vector = _newell_normal(exterior - centre)
    length = float(np.linalg.norm(area_vector))
    if length >= 2 * MIN_AREA_M2:
        normal = area_vector / length
    else:
        # no net area: collinear or coincident vertices (dropped), or a ring crossing itself
        # into lobes of opposite turn (a bow tie), whose plane the vertices still span
        _, spread, axes = np.linalg.svd(exterior - centre)
        if len(spread) < 3 or spread[1] < 1e-6:
            return None
        normal = axes[2] if axes[2][2] >= 0 else -axes[2]
    distance = np.concatenate([(ring - centre) @ normal for ring in (exterior, *holes)])
    return _Plane(normal, centre, float(np.sqrt(np.mean(distance**2))), exterior, holes)


def _polygon_uv(plane: _Plane, basis: np.ndarray) -> shapely.Polygon | shapely.MultiPolygon | None:
    """The polygon in the plane's (u, v) axes (counter-clockwise seen from the normal)."""
    polygon = shapely.Polygon((plane.exterior - plane.centre) @ basis.T,
                              [(h - plane.centre) @ basis.T for h in plane.holes])
    if not polygon.is_valid:
        # self-touching rings and holes crossing the exterior: keep the polygonal parts
        repaired = shapely.make_valid(polygon)
        parts = [g for g in shapely.get_parts(repaired)
                 if isinstance(g, (shapely.Polygon, shapely.MultiPolygon))]
        polygon = shapely.union_all(parts) if parts else None
    if polygon is None or polygon.is_empty or polygon.area < MIN_AREA_M2:
        return None
    return shapely.geometry.polygon.orient(polygon, 1.0) if isinstance(
        polygon, shapely.Polygon) else shapely.MultiPolygon(
        [shapely.geometry.polygon.orient(p, 1.0) for p in polygon.geoms])


def _grid_samples(polygon: shapely.Geometry, spacing_m: float) -> np.ndarray:
    """(S, 2) grid points inside ``polygon`` (S >= 1), plane coordinates, metres."""
    u0, v0, u1, v1 = polygon.bounds
    gu, gv = np.meshgrid(np.arange(u0 + spacing_m / 2, u1, spacing_m),
                         np.arange(v0 + spacing_m / 2, v1, spacing_m))
    gu, gv = gu.ravel(), gv.ravel()
    inside = shapely.contains_xy(polygon, gu, gv)
    if inside.any():
        return np.column_stack([gu[inside], gv[inside]])
    point = polygon.point_on_surface()
    return np.array([[point.x, point.y]])


def _check_positive(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
            np.isfinite(value) and value > 0):
        raise InputError(f"{name}: expected a length > 0 m, got {value!r}")
    return float(value)


def _classify(planes: list[_Plane], surfaces: list[ModelSurface]) -> np.ndarray:
    """Surface code of each polygon: its semantic one, else from its normal."""
    lowest: dict[int, float] = {}
    for plane, surface in zip(planes, surfaces):
        z = float(plane.exterior[:, 2].min())
        lowest[surface.object_id] = min(z, lowest.get(surface.object_id, np.inf))
    normal = np.array([p.normal for p in planes]).reshape(-1, 3)
    at_bottom = np.array([float(p.exterior[:, 2].max()) <= lowest[s.object_id] + BOTTOM_TOLERANCE_M
                          for p, s in zip(planes, surfaces)], dtype=bool)
    by_normal = surface_from_normal(normal, at_bottom)
    given = np.array([-1 if s.surface is None else int(s.surface) for s in surfaces])
    return np.where(given >= 0, given, by_normal).astype(np.uint8)


def facets_from_surfaces(
    surfaces: list[ModelSurface],
    *,
    spacing_m: float = DEFAULT_SPACING_M,
    sigma_m: float = DEFAULT_MODEL_SIGMA_M,
    crs: pyproj.CRS | None = None,
    object_names: dict[int, str] | None = None,
    source: str = "model",
    params: dict | None = None,
) -> ModelTargets:
    """Facets with sampled member points from planar model polygons (see the module doc).

    Parameters
    ----------
    surfaces : list of ModelSurface
        Polygons in ``crs``, metres.  Degenerate ones (fewer than 3 distinct vertices, no
        area) are dropped, counted in ``ModelTargets.skipped["degenerate"]``.
    spacing_m : float
        Grid spacing of the member points, metres.
    sigma_m : float
        1-sigma accuracy of the model surfaces, metres.
    crs : pyproj.CRS, optional
    object_names : dict of int to str, optional
        Model id of each object id (kept in the result).
    source : str
        The model's file, for messages and ``params``.
    params : dict, optional
        Further options to record in ``Facets.params`` (e.g. the LOD).

    Returns
    -------
    ModelTargets
        Facets in input order (dropped polygons left out), ``facet_id`` their row.

    Examples
    --------
    A 10 m × 4 m wall facing south, sampled every metre:

    >>> wall = ModelSurface(np.array([[0, 0, 0], [10, 0, 0], [10, 0, 4], [0, 0, 4.0]]),
    ...                     object_id=7, surface=int(Surface.FACADE))
    >>> f = facets_from_surfaces([wall], spacing_m=1.0).facets
    >>> f.normal[0].round(6).tolist(), float(f.area_m2[0]), int(f.n_points[0])
    ([0.0, -1.0, 0.0], 40.0, 40)
    """
    spacing_m = _check_positive("spacing_m", spacing_m)
    sigma_m = _check_positive("sigma_m", sigma_m)
    planes, kept = [], []
    for number, surface in enumerate(surfaces):
        plane = _plane_of(surface, f"{source}: polygon {number} of {surface.name or 'the model'}")
        if plane is not None:
            planes.append(plane)
            kept.append(surface)
    codes = _classify(planes, kept) if planes else np.zeros(0, np.uint8)
    in_plane_sigma = float(np.sqrt(spacing_m**2 / 12.0 + sigma_m**2))
    normal_of = np.array([p.normal for p in planes]).reshape(-1, 3)
    # the convention of Facets: roofs and ground point up
    flip = np.isin(codes, (Surface.ROOF, Surface.GROUND)) & (normal_of[:, 2] < 0)
    normal_of[flip] *= -1.0
    bases = _plane_bases(normal_of)
    made, made_of, codes_kept = [], [], []
    for plane, surface, code, normal, axes in zip(planes, kept, codes, normal_of, bases):
        facet = _sampled_facet(plane, normal, axes, spacing_m, sigma_m, in_plane_sigma)
        if facet is not None:
            made.append(facet)
            made_of.append(surface)
            codes_kept.append(code)
    skipped = len(surfaces) - len(made)
    if skipped:
        log.info("%s: %d degenerate polygon(s) (no area) dropped", source, skipped)
    record = {"origin": "model", "source": source, "spacing_m": spacing_m, "sigma_m": sigma_m,
              **(params or {})}
    facets = _model_facets(made, [s.object_id for s in made_of], codes_kept, crs, record)
    return ModelTargets(facets, dict(object_names or {}), tuple(s.name for s in made_of),
                        tuple(s.semantic for s in made_of), source,
                        {"degenerate": skipped} if skipped else {})


class _SampledFacet(NamedTuple):
    """One model polygon as a facet, in the model's CRS, metres: plane ``normal`` (3,)
    · x + ``offset_m`` = 0, area ``centroid`` (3,), ``area_m2``, ``rmse_m``, the exterior
    ring ``outline`` (K, 3) on the plane, and the grid members ``member_xyz`` (S, 3) with
    their covariances ``member_cov`` (S, 3, 3) m²."""

    normal: np.ndarray
    offset_m: float
    centroid: np.ndarray
    area_m2: float
    rmse_m: float
    outline: np.ndarray
    member_xyz: np.ndarray
    member_cov: np.ndarray


def _sampled_facet(plane: _Plane, normal: np.ndarray, axes: np.ndarray, spacing_m: float,
                   sigma_m: float, in_plane_sigma: float) -> _SampledFacet | None:
    """The facet of one polygon: its plane with the final (upward for roofs and ground)
    ``normal`` (3,), ``axes`` (3, 3) the rows u, v, n; members on a grid of ``spacing_m``,
    with ``in_plane_sigma`` (m) in the plane and the facet's RMSE across it (from the
    model's ``sigma_m`` and the polygon's warp).  None when the polygon has no area."""
    basis = axes[:2]
    polygon = _polygon_uv(plane, basis)
    if polygon is None:
        return None
    largest = polygon if isinstance(polygon, shapely.Polygon) else max(
        polygon.geoms, key=lambda p: p.area)
    samples = _grid_samples(polygon, spacing_m)
    rmse = float(np.hypot(sigma_m, plane.warp_m))
    cov = plane_covariance(axes, in_plane_sigma, in_plane_sigma, rmse)
    ring = np.asarray(largest.exterior.coords)[:-1]
    centre = polygon.centroid
    return _SampledFacet(
        normal,
        -float(normal @ plane.centre),
        plane.centre + np.array([centre.x, centre.y]) @ basis,
        float(polygon.area),
        rmse,
        plane.centre + ring @ basis,
        plane.centre + samples @ basis,
        np.broadcast_to(cov, (len(samples), 3, 3)),
    )


def _model_facets(made: list[_SampledFacet], object_ids: list[int], codes: list[int],
                  crs: pyproj.CRS | None, record: dict) -> Facets:
    """The :class:`~pcassoc.types.Facets` of the sampled model facets, in their order
    (``object_ids`` and Surface ``codes`` one per facet; ``record`` their params)."""
    m = len(made)
    n_points = np.array([len(f.member_xyz) for f in made], dtype=np.int64)
    return Facets(
        facet_id=np.arange(m, dtype=np.int64),
        object_id=np.array(object_ids, dtype=np.int64),
        surface=np.array(codes, dtype=np.uint8),
        normal=np.array([f.normal for f in made], dtype=np.float64).reshape(m, 3),
        offset_m=np.array([f.offset_m for f in made], dtype=np.float64),
        centroid=np.array([f.centroid for f in made], dtype=np.float64).reshape(m, 3),
        area_m2=np.array([f.area_m2 for f in made], dtype=np.float64),
        n_points=n_points,
        rmse_m=np.array([f.rmse_m for f in made], dtype=np.float64),
        reconstructed=np.zeros(m, dtype=bool),
        outline=tuple(f.outline for f in made),
        point_xyz=np.concatenate([f.member_xyz for f in made]) if m else np.zeros((0, 3)),
        point_facet=np.repeat(np.arange(m, dtype=np.int64), n_points),
        point_cov=np.concatenate([f.member_cov for f in made]) if m else np.zeros((0, 3, 3)),
        point_source=np.full(int(n_points.sum()), -1, dtype=np.int64),
        crs=crs,
        params=record,
        # canonical: the surface's row in the model and its object (a tile's share of the
        # model keeps them, so a tiled run numbers the model's facets and objects as one)
        order_key=np.column_stack([np.full(m, KIND_MODEL), np.arange(m), object_ids,
                                   np.zeros(m)]).astype(np.int64).reshape(m, 4),
    )
