"""Which way a scanned facade faces: towards the lower side of the wall.

A plane fit leaves the sign of a facade's normal to chance; the facets promise normals
that point out of the building.  The roof heights one metre to each side of the wall
decide, looked up only near the facade, never in the rest of the cloud.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..constants import KDTREE_OPTIONS
from .objects import Buildings
from .options import FACADE_SIDE_OFFSET_M, FACADE_SIDE_RADIUS_M

__all__ = ["orient_facade"]


def orient_facade(normal: np.ndarray, offset: float, centroid: np.ndarray, object_id: int,
                  own_roofs: np.ndarray, buildings: Buildings) -> tuple[np.ndarray, float]:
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
