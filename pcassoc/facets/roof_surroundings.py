"""What lies around a roof edge: the lookups of roofs, buildings and ground, and the
median heights found in them.

Walls (under roof outlines and on footprints) are footed on what they find outside their
building: another roof, another building's raw points, or the ground.  The roofs and
buildings are plan-view trees of those points (metres, the points' projected CRS): a
vectorised ball query gives, for many probes at once, the points near each, whose medians
are the heights.  The ground, the bulk of a tile, is a plan-view grid whose compiled ball
query takes the medians itself (:mod:`~pcassoc.facets.plan_grid`).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..constants import KDTREE_OPTIONS
from ..errors import InputError
from .options import WallParams
from .plan_grid import PlanGrid, ball_medians, plan_grid

__all__ = ["Surroundings", "flat_hits", "ground_heights", "medians", "surroundings"]

#: Plan-view cell of the ground lookup, metres: half the default ground radius, so a
#: ball reads 5 x 5 cells.
GROUND_CELL_M = 2.0


@dataclass(frozen=True)
class Surroundings:
    """What may lie outside a roof edge: other roofs, other buildings, the ground."""

    roof_tree: cKDTree
    roof_of_point: np.ndarray  # (R,) roof number of each roof point
    roof_object: np.ndarray  # (R,) object of each roof point
    roof_z: np.ndarray
    building_tree: cKDTree | None  # raw points of all buildings (None: roofs of any object)
    building_object: np.ndarray
    building_z: np.ndarray
    ground: PlanGrid  # the ground points, for the median heights near a probe


def flat_hits(hits) -> tuple[np.ndarray, np.ndarray]:
    """The lists of a vectorised ``query_ball_point`` as (found indices, probe of each)."""
    counts = np.fromiter(map(len, hits), dtype=np.int64, count=len(hits))
    found = np.fromiter(itertools.chain.from_iterable(hits), dtype=np.int64,
                        count=int(counts.sum()))
    return found, np.repeat(np.arange(len(hits)), counts)


def medians(owner: np.ndarray, values: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Median (n,) of the ``values`` of each owner 0 … n-1 (NaN: none), and their counts.

    The same numbers as ``np.median`` of each owner's values: the middle value, or the
    mean of the two middle ones.
    """
    counts = np.bincount(owner, minlength=n)
    ordered = values[np.lexsort((values, owner))]
    starts = np.cumsum(counts) - counts
    median = np.full(n, np.nan)
    some = counts > 0
    low = starts[some] + (counts[some] - 1) // 2
    high = starts[some] + counts[some] // 2
    median[some] = (ordered[low] + ordered[high]) / 2
    return median, counts


def ground_heights(around: Surroundings, xy: np.ndarray, params: WallParams) -> np.ndarray:
    """Median ground height (S,) near each of ``xy`` (S, 2); the radius doubles up to
    its maximum where no ground point is found (NaN where there is none even then: the
    foot of a wall is unknown)."""
    height = np.full(len(xy), np.nan)
    radius = params.ground_radius_m
    open_ = np.arange(len(xy))
    while len(open_):
        median, counts = ball_medians(around.ground, xy[open_], radius)
        height[open_] = median
        if radius >= params.ground_max_radius_m:
            break
        open_ = open_[counts == 0]
        radius = min(2.0 * radius, params.ground_max_radius_m)
    return height


def surroundings(roofs: list, ground_xyz: np.ndarray,
                 building_xyz: np.ndarray | None, building_object: np.ndarray | None,
                 building_tree: cKDTree | None = None) -> Surroundings:
    """The lookups of what lies outside roof edges: ``roofs``' points (each with ``xyz`` (K, 3) and ``object_id``), the raw building
    points (B, 3), their objects (B,) (or None) and plan-view tree (None: built here),
    the ground points (G, 3), metres."""
    if (building_xyz is None) != (building_object is None) or (
            building_xyz is not None and len(building_xyz) != len(building_object)):
        raise InputError("building_xyz and building_object: expected both (of one length) "
                         "or neither")
    roof_xyz = np.concatenate([r.xyz for r in roofs]) if roofs else np.zeros((0, 3))
    sizes = [len(r.xyz) for r in roofs]
    return Surroundings(
        roof_tree=cKDTree(roof_xyz[:, :2], **KDTREE_OPTIONS),
        roof_of_point=np.repeat(np.arange(len(roofs)), sizes),
        roof_object=np.repeat(np.array([r.object_id for r in roofs], dtype=np.int64), sizes),
        roof_z=roof_xyz[:, 2],
        building_tree=(building_tree if building_xyz is None or building_tree is not None
                       else cKDTree(building_xyz[:, :2], **KDTREE_OPTIONS)),
        building_object=(np.asarray(building_object, dtype=np.int64)
                         if building_object is not None else np.zeros(0, np.int64)),
        building_z=building_xyz[:, 2] if building_xyz is not None else np.zeros(0),
        ground=plan_grid(ground_xyz, GROUND_CELL_M),
    )
