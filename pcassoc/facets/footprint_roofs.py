"""Roofs of footprint buildings: clipped to the footprint, or a flat block when the
building points gave no roof plane.

A footprint traces the walls, so a roof's outline stops at it (its overhang's points stay
members: they are scanned roof); a footprint whose points are too few or too rough for a
plane gets the 3D BAG's LoD 1 answer, a flat roof at the median height of its points.
Outlines are in the points' projected CRS, metres.
"""

from __future__ import annotations

import numpy as np
import shapely

from ..constants import Surface
from ..types import Points
from .facet_rows import FacetRow, member_covariance
from .footprint_walls import polygons_of
from .options import FacetParams

__all__ = ["clip_to_footprint", "flat_roof"]


def flat_roof(points: Points, index: np.ndarray, found: list[FacetRow], object_id: int,
              geometry, params: FacetParams) -> FacetRow | None:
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
    return FacetRow(object_id, Surface.ROOF, normal, -height,
                    np.column_stack([xy, np.full(len(xy), height)]),
                    np.array([part.centroid.x, part.centroid.y, height]), float(part.area),
                    rmse, False, None,
                    member_covariance(len(members), normal, rmse, float(part.area), params),
                    members)


def clip_to_footprint(row: FacetRow, geometry) -> None:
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
