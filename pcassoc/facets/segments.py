"""The planes of one building or ground cell with their outlines, and the pool tasks that
segment many groups.

A group's points (N, 3), metres, are split into planes by
:func:`~pcassoc.facets.planes.segment_planes`; each plane gets its outline in the plane
(an alpha shape) and its area centroid.  The pool tasks carry the coordinates of a few
groups at a time, so that only the tasks in flight are copied to the child processes.
"""

from __future__ import annotations

import contextlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import shapely

from ..parallel import one_core
from .options import FacetParams
from .outline import alpha_outline
from .planes import PlaneFit, fit_plane, plane_basis, segment_planes

__all__ = ["GroupTasks", "Segment", "facet_outline", "segment_batch", "segment_ground",
           "segment_points"]


def facet_outline(xyz: np.ndarray, normal: np.ndarray, offset_m: float,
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


@dataclass(frozen=True)
class Segment:
    """One plane of a group: members (sorted indices into the group), fit and outline."""

    members: np.ndarray
    fit: PlaneFit
    outline: np.ndarray
    centroid: np.ndarray
    area_m2: float


def _planes(xyz: np.ndarray, seed: int, params: FacetParams) -> list[tuple[np.ndarray, PlaneFit]]:
    return segment_planes(xyz, distance_m=params.distance_m,
                          min_points=params.min_facet_points,
                          normal_angle_deg=params.normal_angle_deg, seed=seed)


def segment_points(xyz: np.ndarray, seed: int, params: FacetParams) -> list[Segment]:
    """Planes of one building or ground cell (xyz (N, 3), metres), with their outlines."""
    return [Segment(members, fit, *facet_outline(xyz[members], fit.normal, fit.offset_m,
                                                 params.alpha_m))
            for members, fit in _planes(xyz, seed, params)]


def voxel_representatives(xyz: np.ndarray, edge_m: float) -> tuple[np.ndarray, np.ndarray]:
    """The first point of each voxel of ``edge_m`` metres (anchored at the CRS origin, so
    a crop of the cloud gives the same voxels) among (N, 3) points, in input order.

    Returns (R,) sorted indices of the representatives and (N,) each point's
    representative's position in them.
    """
    cells = np.floor(xyz / edge_m).astype(np.int64)
    cells -= cells.min(axis=0)
    size = cells.max(axis=0) + 1  # a ground cell's voxels: the key stays far within int64
    key = (cells[:, 0] * size[1] + cells[:, 1]) * size[2] + cells[:, 2]
    order = np.argsort(key, kind="stable")  # input order within a voxel
    starts = np.r_[True, key[order[1:]] != key[order[:-1]]]
    voxel = np.empty(len(key), dtype=np.int64)
    voxel[order] = np.cumsum(starts) - 1
    first = order[starts]  # each voxel's first point, voxels in key order
    by_input = np.argsort(first)
    rank = np.empty(len(first), dtype=np.int64)
    rank[by_input] = np.arange(len(first))
    return first[by_input], rank[voxel]


def segment_ground(xyz: np.ndarray, seed: int, params: FacetParams) -> list[Segment]:
    """Planes of one ground cell (xyz (N, 3), metres), searched on a thinned copy.

    Ground is the bulk of an airborne cloud (about 70 % of an urban tile) and, over a
    cell, a few large planes: RANSAC, the normals and the outlines need no more than one
    point per voxel of ``params.ground_voxel_m``.  The planes are found on the voxels'
    first points (:func:`segment_points`); then every point joins the plane of its
    voxel's representative when it lies within ``params.distance_m`` of it, and each
    plane is refitted by least squares on all its members (those off the refitted
    plane's band leave), which carry the candidates at full density, and its outline and
    area come from all its members, on the final plane.  ``ground_voxel_m`` = 0 segments
    every point.
    """
    if params.ground_voxel_m <= 0:
        return segment_points(xyz, seed, params)
    first, voxel_of = voxel_representatives(xyz, params.ground_voxel_m)
    found = _planes(xyz[first], seed, params)
    plane_of_voxel = np.full(len(first), -1, dtype=np.int64)
    for number, (members, _) in enumerate(found):
        plane_of_voxel[members] = number
    plane_of_point = plane_of_voxel[voxel_of]
    segments = []
    for number, (_, plane) in enumerate(found):
        candidates = np.flatnonzero(plane_of_point == number)
        near = np.abs(xyz[candidates] @ plane.normal + plane.offset_m)
        members = candidates[near <= params.distance_m]
        if len(members) < max(params.min_facet_points, 3):
            continue
        fit = fit_plane(xyz[members])
        # as for every facet, members lie within the band of the final plane (the plane
        # stays the fit of this superset)
        members = members[np.abs(xyz[members] @ fit.normal + fit.offset_m) <= params.distance_m]
        if len(members) < max(params.min_facet_points, 3):
            continue
        segments.append(Segment(members, fit, *facet_outline(
            xyz[members], fit.normal, fit.offset_m, params.alpha_m)))
    return segments


def segment_batch(task: tuple[list[tuple[np.ndarray, int, bool]], FacetParams, bool]
                  ) -> list[list[Segment]]:
    """Pool task: the planes of several groups, given as (xyz, seed, ground) triples; on
    one thread (:func:`~pcassoc.parallel.one_core`) when processes share the cores."""
    groups, params, shared = task
    with one_core() if shared else contextlib.nullcontext():
        return [(segment_ground if ground else segment_points)(xyz, seed, params)
                for xyz, seed, ground in groups]


@dataclass(frozen=True)
class GroupTasks(Sequence):
    """The pool tasks of the facet step's segmentation, each made when it is taken: only
    the coordinates of the tasks in flight are copied, not those of the whole cloud.

    ``xyz`` (N, 3) is the whole cloud, metres; ``groups`` the (indices into ``xyz``,
    seed) of every group, the first ``n_buildings`` buildings and the rest ground cells;
    ``spans`` the groups of each task.
    """

    xyz: np.ndarray
    groups: list[tuple[np.ndarray, int]]
    spans: list[slice]
    params: FacetParams
    shared: bool  # more than one process: each on one thread
    n_buildings: int

    def __len__(self) -> int:
        return len(self.spans)

    def __getitem__(self, k):
        if not 0 <= k < len(self.spans):
            raise IndexError(k)
        span = self.spans[k]
        return [(self.xyz[index], seed, span.start + j >= self.n_buildings)
                for j, (index, seed) in enumerate(self.groups[span])], self.params, self.shared
