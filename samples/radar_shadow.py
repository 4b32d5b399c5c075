"""The sample generators' own visibility model: where a radar can see the planted truth.

Planted truth must not be decided by the code it is meant to judge.  pcassoc's visibility
filter (``pcassoc.association.visibility``) works on what a user has: facets extracted
from LiDAR, meshed outlines, a height raster, a backface threshold of its own.  This
model works on what only a generator has: the exact convex building parts of the scene
(``make_delft.Part``, bounded by the half-spaces of their walls and roofs), with the
purely geometric conditions of optics:

- a surface point can be seen only when its surface faces the sensor at all
  (n · u > 0: :data:`FACING_COS`; no margin for grazing incidence), and
- its ray towards the sensor passes through the inside of no building part
  (an exact ray / convex-polytope intersection, the slab method).

So a filter that is stricter than geometry (a backface margin, a coarse raster, a
reconstructed wall at the eaves) can remove a true answer, and a benchmark or test that
plants its truth here sees it happen.

>>> import numpy as np
>>> import make_delft
>>> ground = make_delft.GroundPlane((0.0, 0.0), 0.0, 0.0, 0.0)
>>> box = make_delft.flat_block("b", (10.0, 0.0), 4.0, 4.0, 10.0, 0.0, 0.0, ground)
>>> up_and_east = np.array([0.6, 0.0, 0.8])
>>> shadowed([box], np.array([[5.0, 0.0, 0.0], [15.0, 0.0, 0.0]]), up_and_east)
array([ True, False])
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

__all__ = ["FACING_COS", "facing", "shadowed"]

#: A surface faces the sensor when normal · (unit vector to the sensor) exceeds this:
#: zero, the geometric limit (grazing incidence is still incidence).
FACING_COS = 0.0
#: A ray is blocked when it runs more than this inside a part (metres): a ray that only
#: grazes a part's surface, or starts on it and leaves at once, is not blocked.
INSIDE_CHORD_M = 1e-3


def facing(normal: np.ndarray, u_to_sensor: np.ndarray) -> np.ndarray:
    """Whether surfaces with unit ``normal`` (N, 3) face the sensor in direction
    ``u_to_sensor`` (3,); (N,) bool."""
    return np.asarray(normal, dtype=float) @ np.asarray(u_to_sensor, dtype=float) > FACING_COS


def shadowed(parts: Sequence, xyz: np.ndarray, u_to_sensor: np.ndarray) -> np.ndarray:
    """Whether the ray from each point ``xyz`` (N, 3) m towards the sensor (unit
    ``u_to_sensor`` (3,), same axes, pointing up) runs through the inside of any of the
    convex ``parts`` (objects with ``halfspaces`` (M, 4): rows ``[n, d]``, inside where
    ``n · x + d < 0``); (N,) bool.

    Each part is tested exactly (slab method: the ray's parameter interval inside every
    half-space), only against the rays whose plan-view extent reaches its bounding box.
    """
    xyz = np.asarray(xyz, dtype=float).reshape(-1, 3)
    u = np.asarray(u_to_sensor, dtype=float)
    if not u[2] > 0:
        raise ValueError(f"u_to_sensor: expected a direction above the horizon, got {u}")
    blocked = np.zeros(len(xyz), dtype=bool)
    if not len(xyz) or not len(parts):
        return blocked
    corners = [_corners(part) for part in parts]
    top_m = max(float(c[:, 2].max()) for c in corners)
    # each ray's plan-view extent up to the highest roof: beyond it nothing blocks
    reach = np.maximum(top_m - xyz[:, 2], 0.0) / u[2]
    ends = xyz[:, :2] + reach[:, None] * u[:2]
    lo, hi = np.minimum(xyz[:, :2], ends), np.maximum(xyz[:, :2], ends)
    for part, c in zip(parts, corners):
        near = np.flatnonzero(~blocked & np.all(lo <= c[:, :2].max(axis=0), axis=1)
                              & np.all(hi >= c[:, :2].min(axis=0), axis=1))
        if len(near):
            blocked[near] = _through(np.asarray(part.halfspaces, float), xyz[near], u)
    return blocked


def _corners(part) -> np.ndarray:
    """(K, 3) vertices of all the part's faces."""
    return np.vstack([np.asarray(face.vertices, dtype=float) for face in part.faces])


def _through(halfspaces: np.ndarray, xyz: np.ndarray, u: np.ndarray) -> np.ndarray:
    """(N,) bool: the rays ``xyz + t u``, t > 0, run more than :data:`INSIDE_CHORD_M`
    inside the convex polytope of ``halfspaces`` (M, 4)."""
    rate = halfspaces[:, :3] @ u                          # (M,)  d(n·x + d)/dt
    start = xyz @ halfspaces[:, :3].T + halfspaces[:, 3]  # (N, M) n·x + d at t = 0
    t_enter = np.zeros(len(xyz))
    t_leave = np.full(len(xyz), np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        crossing = -start / rate                          # where n·x + d = 0
    for m in range(len(rate)):
        if rate[m] > 0:      # inside until the crossing
            t_leave = np.minimum(t_leave, crossing[:, m])
        elif rate[m] < 0:    # inside from the crossing on
            t_enter = np.maximum(t_enter, crossing[:, m])
        else:                # parallel: inside everywhere or nowhere
            t_leave = np.where(start[:, m] < 0, t_leave, -np.inf)
    return t_leave - t_enter > INSIDE_CHORD_M
