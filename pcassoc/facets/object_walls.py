"""The reconstructed walls of the building objects, as facet rows.

Objects without a footprint get walls under their roof edges
(:func:`~pcassoc.facets.facades.reconstruct_facades`), snapped to the building's axis;
objects with one get walls on the footprint's edges
(:func:`~pcassoc.facets.footprint_walls.footprint_walls`).  Either looks beyond its own
building only through the raw building and ground points.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..constants import Surface
from ..types import Points
from .covariance import isotropic_covariance
from .facades import RoofFacet, ScannedFacade, WallFacet, reconstruct_facades
from .facet_rows import FacetRow
from .footprint_walls import footprint_walls
from .groups import KIND_WALL
from .options import FacetParams
from .roof_surroundings import surroundings
from .planes import horizontal_azimuth

__all__ = ["building_axes", "object_walls", "wall_rows"]


def building_axes(rows: list[FacetRow]) -> dict[int, float]:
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


def object_walls(points: Points, building_rows: list[FacetRow], ground: np.ndarray,
                 building: np.ndarray, labels: np.ndarray, params: FacetParams,
                 footprint_of: dict, building_tree: cKDTree | None = None
                 ) -> list[WallFacet]:
    """Facades under the roof edges of ``building_rows`` (none when
    ``params.reconstruct_facades`` is off), on the footprints' edges for the objects in
    ``footprint_of`` (object id → footprint geometry); ``ground`` and ``building``: the
    rows of those classes in ``points``, ``labels`` the building points' object ids,
    ``building_tree`` their plan-view tree if built already."""
    if not params.reconstruct_facades:
        return []
    scanned = [ScannedFacade(r.object_id, r.normal, r.offset_m, r.outline)
               for r in building_rows if r.surface == Surface.FACADE]
    roofs = [RoofFacet(r.object_id, r.normal, r.offset_m, r.xyz(points),
                       points.sigma_m[r.member_source], r.outline)
             for r in building_rows if r.surface == Surface.ROOF]
    walls = reconstruct_facades(
        [r for r in roofs if r.object_id not in footprint_of],
        points.xyz[ground],
        scanned,
        params.walls,
        building_axes(building_rows),
        building_xyz=points.xyz[building],
        building_object=labels,
        building_tree=building_tree,
    )
    if footprint_of:
        around = surroundings([], points.xyz[ground], points.xyz[building], labels,
                              building_tree)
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


def wall_rows(walls: list[WallFacet], object_cell: np.ndarray, params: FacetParams
              ) -> list[FacetRow]:
    """Facet rows of the reconstructed ``walls``, numbered object by object under the
    canonical cell ``object_cell`` (K, 2) of their object; their members are the sampled
    points (source -1), isotropic at the wall's across-plane sigma if so asked."""
    rows = []
    walls_of: dict[int, int] = {}
    for wall in walls:
        cell = object_cell[wall.object_id]
        number = walls_of.get(wall.object_id, 0)
        walls_of[wall.object_id] = number + 1
        cov = wall.sample_cov
        if params.covariance == "isotropic":
            cov = isotropic_covariance(np.full(len(wall.sample_xyz), wall.sigma_across_m))
        rows.append(
            FacetRow(wall.object_id, Surface.FACADE, wall.normal, wall.offset_m, wall.polygon,
                     wall.centroid, wall.area_m2, wall.sigma_across_m, True, wall.sample_xyz,
                     cov, np.full(len(wall.sample_xyz), -1, dtype=np.int64),
                     (KIND_WALL, int(cell[0]), int(cell[1]), number))
        )
    return rows
