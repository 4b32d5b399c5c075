"""The visibility rule's parameters, their checks, and where a candidate's ray starts.

The rule itself is told in :mod:`.visibility`: backface, mesh occlusion and height raster.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..types import Facets

__all__ = ["BACKFACE_COS", "DSM_MARGIN_M", "DSM_MIN_DISTANCE_M", "MIN_HIT_M", "ORIGIN_OFFSET_M",
           "check_rule", "ray_starts"]


#: A facet faces the sensor when n · u exceeds this (cos 87°): grazing facets reflect
#: little towards the sensor, and a facet's normal is known to a degree or two.
BACKFACE_COS = 0.05
#: Ray origins sit this far in front of their facet plane, metres (above the float32
#: resolution of the local frame and the rounding of outline corners, below any gap
#: between real surfaces).
ORIGIN_OFFSET_M = 0.05
#: Hits closer than this along the ray are ignored, metres.
MIN_HIT_M = 0.02
#: Height-raster rule for candidates on no facet: occluded only where the ray passes more
#: than this below a cell, metres …
DSM_MARGIN_M = 2.0
#: … at least this far along the ray from the candidate, metres.
DSM_MIN_DISTANCE_M = 3.0


def check_rule(backface_cos: float, origin_offset_m: float, min_hit_m: float,
               dsm_margin_m: float, dsm_min_distance_m: float) -> None:
    """Refuse a backface cosine outside [-1, 1) or a distance (metres) that is negative or
    not finite, naming the first."""
    if not (np.isfinite(backface_cos) and -1.0 <= backface_cos < 1.0):
        raise InputError(f"backface_cos: expected a cosine in [-1, 1), got {backface_cos}")
    for name, value in (("origin_offset_m", origin_offset_m), ("min_hit_m", min_hit_m),
                        ("dsm_margin_m", dsm_margin_m),
                        ("dsm_min_distance_m", dsm_min_distance_m)):
        if not (np.isfinite(value) and value >= 0):
            raise InputError(f"{name}: expected a distance ≥ 0 m, got {value}")


def ray_starts(xyz: np.ndarray, rows: np.ndarray, facets: Facets,
               offset_m: float) -> np.ndarray:
    """(N, 3) points ``xyz`` projected on the planes of facet ``rows`` and moved
    ``offset_m`` along their normals (relative to the centroids: no cancellation)."""
    normal = facets.normal[rows]
    across = np.einsum("ij,ij->i", xyz - facets.centroid[rows], normal)
    return xyz + (offset_m - across)[:, None] * normal
