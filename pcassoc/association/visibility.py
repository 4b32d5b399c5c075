"""Visibility of candidates from the sensor: backfacing and occluded surfaces are dropped.

A scatterer is a reflection the radar received, so its phase centre lies on a surface that
faces the sensor and is not hidden from it by another surface.  Cigar-shaped ellipsoids
(metres along cross range) often reach several surfaces — the back wall of a narrow house,
the neighbour's wall, a roof behind a taller roof — and the smallest Bhattacharyya distance
may then pick one the radar could never have seen.  This module tells, for one line of
sight, which candidates are *usable*:

- **backface test** (candidates on a facet): the facet's unit normal n must face the
  sensor, ``n · u > backface_cos`` (u: unit vector target → sensor);
- **occlusion test** (candidates on a facet): a ray from the candidate towards the sensor
  must not hit any occluding facet.  The facets' outline polygons, triangulated as for
  ``facets.ply`` (:mod:`pcassoc.export.facets`), go into an open3d
  ``RaycastingScene`` (Embree).  Ground facets do not occlude by default (flat terrain:
  a ray from a facade foot starts on the ground plane; a hill that hides a street is
  rare at 20–45° incidence).  The ray starts on the candidate's facet plane (the
  candidate projected onto it: scanned members scatter a few cm about the plane) moved
  ``origin_offset_m`` along the normal, and hits closer than ``min_hit_m`` are ignored,
  so a facet never occludes itself;
- **height-raster test** (candidates on no facet: vegetation, clutter, ground points
  left out of the facets): there is no surface normal to test and a ray would start
  inside unmodelled clutter, so the rule is conservative.  A DSM (the highest point per
  ``raster_cell_m`` cell of the LiDAR points and the facets' members) is marched along the
  ray from ``dsm_min_distance_m`` up to where the ray rises above the highest cell; the
  candidate is occluded only where the ray passes more than ``dsm_margin_m`` *below* a
  cell (a ground point under a tree crown, or in a building's shadow).  The start
  distance keeps a ground point beside a wall foot from being hidden by the wall's own
  edge cell (at 3 m along a ray of 24° incidence the ray is 1.2 m from its start
  horizontally); the margin keeps roof-edge cells and noisy clutter from hiding points.
  Samples are taken every half cell horizontally; an empty cell never occludes.

Frames.  Everything is computed in a local origin (a corner of the CRS's 1024 m grid below
the scene, :data:`ORIGIN_GRID_M`, so that a tile with its halo computes as the merged scene):
Embree works in float32, which at RD coordinates (x ≈ 10⁵ m) resolves only ~1 cm and at
UTM northings (≈ 5·10⁶ m) ~0.5 m; relative to the corner float32 resolves ~0.1 mm over a
few km.  Line-of-sight vectors are in the local (east, north, up) axes of the CRS, as
``Scatterers.look``; the grid convergence of a projected CRS (< 2° over the Netherlands)
is not applied to angles given as numbers.

Deterministic: each ray is tested on its own (Embree's any-hit per ray, the raster march
per ray in a compiled loop), so results do not depend on the thread count (tested).

One line of sight per call: a product holds one track, i.e. one direction up to a few
tenths of a degree across a city (:func:`los_groups` splits several).  Per facet,
:func:`facet_visibility` gives the share of a facet a track observes and its layover.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np

from ..types import Candidates, Facets
from .facet_observability import FacetVisibility, facet_visibility
from .occluders import ORIGIN_GRID_M  # noqa: F401
from .occluders import Occluders, facet_rows
from .sensor_direction import line_of_sight, los_groups, to_sensor
from .visibility_rule import (BACKFACE_COS, DSM_MARGIN_M, DSM_MIN_DISTANCE_M, MIN_HIT_M,
                              ORIGIN_OFFSET_M, check_rule, ray_starts)

__all__ = [
    "BACKFACE_COS",
    "DSM_MARGIN_M",
    "DSM_MIN_DISTANCE_M",
    "FacetVisibility",
    "Occluders",
    "Visibility",
    "facet_visibility",
    "line_of_sight",
    "los_groups",
    "visible_candidates",
]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Visibility:
    """Which candidates one line of sight can see (see the module doc).

    Attributes
    ----------
    usable : (P,) bool
        Neither backfacing nor occluded: pass to ``pcassoc.link(..., usable=)``.
    backfacing : (P,) bool
        On a facet whose normal faces away from the sensor (n · u ≤ ``backface_cos``).
    occluded : (P,) bool
        Not backfacing, but hidden: by the mesh (on a facet) or by the height raster (on
        no facet).
    on_facet : (P,) bool
        Candidates with a facet (tested by normal and mesh; the others by the raster).
    u_to_sensor : (3,) float64
        Unit direction target → sensor, local ENU.
    rays_cast : int
        Rays tested against the mesh.
    raster_rays : int
        Rays marched over the height raster.
    seconds : float
        Wall time of the tests.
    """

    usable: np.ndarray
    backfacing: np.ndarray
    occluded: np.ndarray
    on_facet: np.ndarray
    u_to_sensor: np.ndarray
    rays_cast: int = 0
    raster_rays: int = 0
    seconds: float = 0.0

    def counts(self) -> dict[str, int]:
        """Candidates per outcome: ``candidates = usable + backfacing + occluded_by_mesh
        + occluded_by_raster``."""
        return {"candidates": len(self.usable), "usable": int(self.usable.sum()),
                "backfacing": int(self.backfacing.sum()),
                "occluded_by_mesh": int((self.occluded & self.on_facet).sum()),
                "occluded_by_raster": int((self.occluded & ~self.on_facet).sum())}

def visible_candidates(candidates: Candidates, facets: Facets | None,
                       u_to_sensor: np.ndarray, occluders: Occluders, *,
                       backface_cos: float = BACKFACE_COS,
                       origin_offset_m: float = ORIGIN_OFFSET_M,
                       min_hit_m: float = MIN_HIT_M,
                       dsm_margin_m: float = DSM_MARGIN_M,
                       dsm_min_distance_m: float = DSM_MIN_DISTANCE_M,
                       threads: int = 0) -> Visibility:
    """Which candidates the sensor in direction ``u_to_sensor`` can see (module doc).

    Parameters
    ----------
    candidates : Candidates
        P candidates (:func:`~pcassoc.association.candidates_from`).
    facets : Facets or None
        The facets the candidates were made from (``candidates.facet_id`` are its rows).
    u_to_sensor : (3,) float64
        Unit direction target → sensor in local ENU: minus the line of sight
        (``-los_groups(...)[g][1]``).
    occluders : Occluders
        :meth:`Occluders.from_facets` of the same facets (and LiDAR points).
    backface_cos, origin_offset_m, min_hit_m, dsm_margin_m, dsm_min_distance_m : float
        The rules of the module doc (defaults: the module constants).
    threads : int
        Raycasting threads, 0 for all (one inside :func:`pcassoc.parallel.one_core`);
        results do not depend on it.

    Returns
    -------
    Visibility
    """
    check_rule(backface_cos, origin_offset_m, min_hit_m, dsm_margin_m, dsm_min_distance_m)
    u = to_sensor(u_to_sensor)
    began = time.perf_counter()
    on_facet = facet_rows(candidates.facet_id, facets, occluders, "candidates")
    p = len(candidates)
    backfacing = np.zeros(p, dtype=bool)
    occluded = np.zeros(p, dtype=bool)
    rays = 0
    if on_facet.any():
        rows = np.flatnonzero(on_facet)
        their_facets = candidates.facet_id[rows]
        facing = facets.normal @ u > backface_cos
        backfacing[rows] = ~facing[their_facets]
        test = rows[facing[their_facets]]
        starts = ray_starts(candidates.xyz[test], candidates.facet_id[test], facets,
                            origin_offset_m)
        occluded[test] = occluders.mesh_occluded(starts, u, min_hit_m=min_hit_m,
                                                 threads=threads)
        rays = len(test)
    free = np.flatnonzero(~on_facet)
    if len(free):
        occluded[free] = occluders.raster_occluded(candidates.xyz[free], u,
                                                   margin_m=dsm_margin_m,
                                                   min_distance_m=dsm_min_distance_m)
    seconds = time.perf_counter() - began
    result = Visibility(~backfacing & ~occluded, backfacing, occluded, on_facet, u, rays,
                        len(free), seconds)
    log.info("visibility: %s (%d rays in %.2f s)", result.counts(), rays + len(free), seconds)
    return result
