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
from .planes import PlaneFit, plane_basis, segment_planes

__all__ = ["GroupTasks", "Segment", "facet_outline", "segment_batch", "segment_points"]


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


def segment_points(xyz: np.ndarray, seed: int, params: FacetParams) -> list[Segment]:
    """Planes of one building or ground cell (xyz (N, 3), metres), with their outlines."""
    segments = segment_planes(
        xyz,
        distance_m=params.distance_m,
        min_points=params.min_facet_points,
        normal_angle_deg=params.normal_angle_deg,
        seed=seed,
    )
    return [Segment(members, fit, *facet_outline(xyz[members], fit.normal, fit.offset_m,
                                                 params.alpha_m))
            for members, fit in segments]


def segment_batch(task: tuple[list[tuple[np.ndarray, int]], FacetParams, bool]
                  ) -> list[list[Segment]]:
    """Pool task: the planes of several groups, given as (xyz, seed) pairs; on one thread
    (:func:`~pcassoc.parallel.one_core`) when processes share the cores."""
    groups, params, shared = task
    with one_core() if shared else contextlib.nullcontext():
        return [segment_points(xyz, seed, params) for xyz, seed in groups]


@dataclass(frozen=True)
class GroupTasks(Sequence):
    """The pool tasks of the facet step's segmentation, each made when it is taken: only
    the coordinates of the tasks in flight are copied, not those of the whole cloud.

    ``xyz`` (N, 3) is the whole cloud, metres; ``groups`` the (indices into ``xyz``,
    seed) of every group; ``spans`` the groups of each task.
    """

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
