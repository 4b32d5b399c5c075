"""Walls on building footprints: where the buildings meet the ground.

Airborne LiDAR hardly sees walls, and a wall reconstructed under a roof outline
(:mod:`pcassoc.facets.facades`) stands at the eaves, an overhang outside the real wall.
Cadastral footprints (the Dutch BGT's ground-level outlines, BAG, OpenStreetMap) trace the
walls themselves; the tools that build city models from AHN (3dfier, the 3D BAG) extrude
them with LiDAR heights for that reason.  Here every footprint edge becomes a wall:

* Stations every ``sample_spacing_m`` along the edge.  The top of the wall at a station is
  the roof plane of the footprint's building evaluated on the edge: the segmented roof with
  most member points within :data:`TOP_RADIUS_M` of a probe ``probe_m`` inside the edge (a
  plane extrapolated to the edge, not a median that a pitched roof would bias), its spread
  the robust spread (1.4826 MAD) of those points about the plane.  Without such a roof, the
  median of the building's own points there.
* The bottom is the surface ``probe_m`` outside the edge: another building's points when
  at least two lie within ``probe_radius_m`` (a shared wall then stands only above the
  lower roof), else the median ground height near it (:func:`facades._ground_heights`).
* Stations where the top stands at least ``min_wall_height_m`` above the bottom form
  walls, run by run along the edge.  Across the wall the points carry the footprint's
  stated accuracy (:attr:`FootprintParams.sigma_m`); up it the spread of the roof heights.

A footprint edge is not refined by the LiDAR (its plane is the edge); a scanned facade of
the same building that covers most of a footprint wall replaces it (as for roof-outline
walls).  Steps between roofs inside one footprint get no wall (a limitation: only the
footprint's edges are walls).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from scipy.spatial import cKDTree

from ..constants import KDTREE_OPTIONS
from ..types import Facets, Footprints
from .facades import RoofFacet, ScannedFacade, WallFacet, sampled_wall
from .facades import covers as _covers
from .roof_surroundings import Surroundings as _Surroundings
from .roof_surroundings import flat_hits as _flat_hits
from .roof_surroundings import ground_heights as _ground_heights
from .roof_surroundings import medians as _medians
from .options import FootprintParams, WallParams

__all__ = ["FootprintCheck", "TOP_RADIUS_M", "footprint_cell", "footprint_check",
           "footprint_owner", "footprint_walls", "polygons_of"]

#: Radius of the roof points that give a wall's top at a station, metres: at AHN densities
#: (8–20 points/m²) some 25–60 points.
TOP_RADIUS_M = 1.0
#: A plane steeper than this (|n_z| below) is not extrapolated to the edge, its points'
#: median is taken instead.
_MIN_ROOF_NZ = 0.5
#: Normal spread of a median absolute deviation.
_MAD_TO_SIGMA = 1.4826


def polygons_of(geometry) -> list[shapely.Polygon]:
    """The polygons of a Polygon or MultiPolygon, in order."""
    return list(geometry.geoms) if hasattr(geometry, "geoms") else [geometry]


def footprint_owner(xy: np.ndarray, geometry: tuple, reach_m: float) -> np.ndarray:
    """(N,) the footprint (index into ``geometry``) each plan point (N, 2) m belongs to:
    the one containing it, else the nearest within ``reach_m``; -1 for none.  Ties go to
    the lower index.

    >>> import shapely, numpy as np
    >>> squares = (shapely.box(0, 0, 10, 10), shapely.box(10.5, 0, 20, 10))
    >>> footprint_owner(np.array([[5, 5], [10.3, 5], [10.1, 5], [30, 5]]), squares, 1.0).tolist()
    [0, 1, 0, -1]
    """
    xy = np.asarray(xy, dtype=np.float64)
    owner = np.full(len(xy), -1, dtype=np.int64)
    if not len(xy) or not geometry:
        return owner
    points = shapely.points(xy)
    tree = shapely.STRtree(list(geometry))
    point, shape = tree.query(points, predicate="dwithin", distance=reach_m)
    if not len(point):
        return owner
    distance = shapely.distance(np.asarray(geometry, dtype=object)[shape], points[point])
    # per point the nearest footprint, the lower index on ties
    order = np.lexsort((shape, distance, point))
    first = np.unique(point[order], return_index=True)[1]
    owner[point[order[first]]] = shape[order[first]]
    return owner


def footprint_cell(geometry, cell_m: float) -> np.ndarray:
    """(2,) int64 canonical raster cell of a footprint: that of its lexicographically
    smallest exterior vertex (anchored at the CRS origin, so the same in every tile)."""
    xy = np.concatenate([np.asarray(p.exterior.coords)[:, :2] for p in polygons_of(geometry)])
    cells = np.floor(xy / cell_m).astype(np.int64)
    return cells[np.lexsort((cells[:, 1], cells[:, 0]))[0]]


def _stations(geometry, spacing_m: float):
    """Stations along every edge of a footprint's rings: per edge (start (2,), unit
    direction (2,), length), and per station its edge number and distance along it."""
    edges, edge_of, s_of = [], [], []
    for polygon in polygons_of(geometry):
        polygon = shapely.geometry.polygon.orient(polygon, 1.0)
        # exterior counter-clockwise, holes clockwise: the outside is on the right
        for ring in [polygon.exterior, *polygon.interiors]:
            xy = np.asarray(ring.coords)[:, :2]
            for a, b in zip(xy[:-1], xy[1:]):
                length = float(np.hypot(*(b - a)))
                if length <= 1e-6:
                    continue
                n = max(1, int(round(length / spacing_m)))
                s_of.append((np.arange(n) + 0.5) * length / n)
                edge_of.append(np.full(n, len(edges)))
                edges.append((a, (b - a) / length, length))
    if not edges:
        return edges, np.zeros(0, np.int64), np.zeros(0)
    return edges, np.concatenate(edge_of), np.concatenate(s_of)


def _tops(object_id: int, roofs: list[RoofFacet], on_edge: np.ndarray, inside: np.ndarray,
          around: _Surroundings) -> tuple[np.ndarray, np.ndarray]:
    """Roof height (S,) over each edge point ``on_edge`` (S, 2) and its 1-sigma spread,
    from the roofs of the object near the ``inside`` probes (S, 2); NaN: unknown."""
    n = len(on_edge)
    top, spread = np.full(n, np.nan), np.full(n, np.nan)
    if roofs:
        xyz = np.concatenate([r.xyz for r in roofs])
        roof_of = np.repeat(np.arange(len(roofs)), [len(r.xyz) for r in roofs])
        found, station = _flat_hits(cKDTree(xyz[:, :2], **KDTREE_OPTIONS)
                                    .query_ball_point(inside, TOP_RADIUS_M))
        # per station the roof with most points near the probe (lowest number on ties)
        key = station * len(roofs) + roof_of[found]
        counts = np.bincount(key, minlength=n * len(roofs)).reshape(n, len(roofs))
        best = counts.argmax(axis=1)
        chosen = (counts[np.arange(n), best] >= 3)
        normals = np.array([r.normal for r in roofs])
        offsets = np.array([r.offset_m for r in roofs])
        chosen &= np.abs(normals[best, 2]) >= _MIN_ROOF_NZ
        mine = chosen[station] & (roof_of[found] == best[station])
        nb = normals[best]

        def height(xy, which):
            return -(nb[which, 0] * xy[:, 0] + nb[which, 1] * xy[:, 1] + offsets[best[which]]
                     ) / nb[which, 2]

        residual = np.abs(xyz[found[mine], 2] - height(xyz[found[mine], :2], station[mine]))
        mad, _ = _medians(station[mine], residual, n)
        top[chosen] = height(on_edge[chosen], np.flatnonzero(chosen))
        spread[chosen] = _MAD_TO_SIGMA * mad[chosen]
    # no roof plane there: the median of the building's own raw points
    open_ = np.flatnonzero(~np.isfinite(top))
    if len(open_) and around.building_tree is not None:
        found, station = _flat_hits(around.building_tree.query_ball_point(inside[open_],
                                                                          TOP_RADIUS_M))
        own = around.building_object[found] == object_id
        median, counts = _medians(station[own], around.building_z[found[own]], len(open_))
        ok = counts >= 3
        mad, _ = _medians(station[own], np.abs(around.building_z[found[own]]
                                               - median[station[own]]), len(open_))
        top[open_[ok]] = median[ok]
        spread[open_[ok]] = _MAD_TO_SIGMA * mad[ok]
    return top, spread


def _bottoms(object_id: int, outside: np.ndarray, around: _Surroundings,
             params: WallParams) -> np.ndarray:
    """Height (S,) of the surface outside each probe point (S, 2): another building's
    points when at least two lie within ``probe_radius_m``, else the ground (NaN: none)."""
    bottom = np.full(len(outside), np.nan)
    on_ground = np.ones(len(outside), dtype=bool)
    if around.building_tree is not None:
        found, station = _flat_hits(around.building_tree.query_ball_point(
            outside, params.probe_radius_m))
        other = around.building_object[found] != object_id
        median, counts = _medians(station[other], around.building_z[found[other]],
                                  len(outside))
        on_ground = counts < 2
        bottom[~on_ground] = median[~on_ground]
    bottom[on_ground] = _ground_heights(around, outside[on_ground], params)
    return bottom


def _runs(ok: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of each run of True in a boolean array."""
    edges = np.diff(np.r_[0, ok.astype(np.int8), 0])
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))


def footprint_walls(geometry, object_id: int, roofs: list[RoofFacet],
                    scanned: list[ScannedFacade], around: _Surroundings,
                    params: WallParams, footprint: FootprintParams) -> list[WallFacet]:
    """The walls on the edges of one footprint (see the module doc).

    Parameters
    ----------
    geometry : shapely Polygon or MultiPolygon
        The footprint, in the points' CRS (metres).
    object_id : int
        The footprint's building object; its ``roofs`` give the wall tops.
    scanned : list of ScannedFacade
        The building's scanned facades: one covering most of a wall replaces it.
    around : the lookups of :func:`~pcassoc.facets.roof_surroundings.surroundings` (raw
        building points with their objects, ground points).

    Returns
    -------
    list of WallFacet, edge by edge along the rings (deterministic).
    """
    if footprint.simplify_m > 0:
        simpler = geometry.simplify(footprint.simplify_m, preserve_topology=True)
        # a footprint smaller than the tolerance keeps its own outline
        geometry = simpler if simpler.is_valid and simpler.area > 0 else geometry
    h = params.sample_spacing_m
    edges, edge_of, s = _stations(geometry, h)
    if not edges:
        return []
    start = np.array([e[0] for e in edges])[edge_of]
    t = np.array([e[1] for e in edges])[edge_of]
    outward = np.column_stack([t[:, 1], -t[:, 0]])
    on_edge = start + s[:, None] * t
    top, spread = _tops(object_id, roofs, on_edge, on_edge - params.probe_m * outward, around)
    bottom = _bottoms(object_id, on_edge + params.probe_m * outward, around, params)
    ok = np.isfinite(top) & np.isfinite(bottom) & (top - bottom >= params.min_wall_height_m)
    cos_match = np.cos(np.radians(params.scanned_match_angle_deg))
    walls = []
    for k, (a, direction, length) in enumerate(edges):
        stations = np.flatnonzero(edge_of == k)
        step = length / len(stations)
        for lo, hi in _runs(ok[stations]):
            run = stations[lo:hi]
            u = s[run]
            u0, u1 = max(u[0] - step / 2, 0.0), min(u[-1] + step / 2, length)
            lower = [(u0, bottom[run[0]]), *zip(u, bottom[run]), (u1, bottom[run[-1]])]
            upper = [(u1, top[run[-1]]), *zip(u[::-1], top[run][::-1]), (u0, top[run[0]])]
            uz = shapely.Polygon(lower + upper).simplify(0.05)
            if not isinstance(uz, shapely.Polygon) or uz.is_empty or not uz.is_valid \
                    or uz.area < 0.5:
                continue
            up = float(np.hypot(h / np.sqrt(12.0), np.nanmedian(spread[run])))
            along = float(np.hypot(h / np.sqrt(12.0), params.lidar_sigma_m))
            wall = sampled_wall(object_id, a, direction, uz, h, along, up, footprint.sigma_m)
            if not len(wall.sample_xyz):
                continue
            if not any(_covers(facade, wall, params, cos_match) for facade in scanned):
                walls.append(wall)
    return walls


#: Status of a row of :class:`FootprintCheck`.
WALLS, NO_LIDAR, NO_FOOTPRINT = "walls", "no_lidar_points", "lidar_building_without_footprint"


@dataclass(frozen=True)
class FootprintCheck:
    """How the footprints and the LiDAR buildings matched, a row each: every footprint
    (``footprint_id``, its ``object_id`` or -1) with ``status`` ``"walls"`` (it is a
    building object, with walls on its edges) or ``"no_lidar_points"`` (demolished, or the
    scan is older), then every LiDAR building outside all footprints (``footprint_id``
    ``""``, status ``"lidar_building_without_footprint"``: new, or not in the register).
    Arrays (R,); ``source`` the footprints' file."""

    footprint_id: np.ndarray
    object_id: np.ndarray
    status: np.ndarray
    source: str

    def of(self, status: str) -> np.ndarray:
        """(R,) bool: the rows of one status."""
        return self.status == status


def footprint_check(facets: Facets, footprints: Footprints) -> FootprintCheck:
    """Match ``footprints`` with the objects of ``facets`` (made with them)."""
    by_name = {name: k for k, name in facets.object_names.items()}
    ids = [str(i) for i in footprints.footprint_id]
    objects = [by_name.get(i, -1) for i in ids]
    outside = [k for k in np.unique(facets.object_id[facets.object_id >= 0]).tolist()
               if k not in facets.object_names]
    return FootprintCheck(
        np.array(ids + [""] * len(outside), dtype=object),
        np.array(objects + outside, dtype=np.int64),
        np.array([WALLS if k >= 0 else NO_LIDAR for k in objects] + [NO_FOOTPRINT] * len(outside),
                 dtype=object),
        footprints.source)

