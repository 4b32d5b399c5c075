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
import math
import time
from dataclasses import dataclass, field

import numpy as np

from .._numba import numba
from .._open3d import open3d
from ..facets.triangulation import outline_triangles
from ..constants import Surface
from ..errors import CrsError, InputError
from ..extent import column_max, column_min
from ..parallel import on_one_core
from ..sar.covariance import jacobian_from_angles
from ..types import Candidates, Facets, Points, Scatterers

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
#: Rays per call of the raycaster or the raster march: bounds the float32 (N, 6) buffer.
_CHUNK = 1 << 20
#: The local frame's origin (float32 mesh, height raster) is a corner of this grid in CRS
#: coordinates, metres: a tile read with its halo then gets the same float32 vertices and
#: raster cells as the merged scene, hence the same rays (float32 resolves 0.1 mm at 1 km)
ORIGIN_GRID_M = 1024.0


# --------------------------------------------------------------------------- line of sight


def line_of_sight(scatterers: Scatterers, incidence_deg: float | np.ndarray | None = None,
                  heading_deg: float | np.ndarray | None = None,
                  look_side: str = "right") -> np.ndarray:
    """(N, 3) unit vectors sensor → target in the local (east, north, up) axes of the CRS.

    ``Scatterers.look`` when the table has it (readers fill it from the product or the
    incidence/heading columns, with the row's look side); otherwise the range column of
    :func:`~pcassoc.sar.covariance.jacobian_from_angles` of the given angles (one value for
    the whole table, or one per scatterer).

    Parameters
    ----------
    scatterers : Scatterers
    incidence_deg, heading_deg : float or (N,) array, optional
        Local incidence and heading (clockwise from north), degrees; used only when
        ``scatterers.look`` is None.
    look_side : {"right", "left"}

    Examples
    --------
    >>> s = Scatterers(("a",), np.zeros((1, 3)), np.eye(3)[None])
    >>> line_of_sight(s, 24.2, 196.2).round(3).tolist()
    [[-0.394, 0.114, -0.912]]
    """
    n = len(scatterers)
    if scatterers.look is not None:
        look = np.asarray(scatterers.look, dtype=np.float64)
        norm = np.linalg.norm(look, axis=1)
        bad = ~(np.isfinite(norm) & (np.abs(norm - 1.0) < 1e-6))
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            raise InputError(f"{scatterers.source}: scatterer {scatterers.ids[row]!r} has a "
                             f"line of sight that is not a finite unit vector ({look[row]})")
        return look / norm[:, None]
    if incidence_deg is None or heading_deg is None:
        raise InputError(f"{scatterers.source}: visibility needs the line of sight: a "
                         "product with look vectors or incidence_deg/heading_deg columns, "
                         "or one incidence_deg and heading_deg for the table")
    incidence = np.broadcast_to(np.asarray(incidence_deg, dtype=np.float64), (n,))
    heading = np.broadcast_to(np.asarray(heading_deg, dtype=np.float64), (n,))
    bad = ~(np.isfinite(incidence) & (incidence > 0) & (incidence < 90) & np.isfinite(heading))
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise InputError(f"{scatterers.source}: scatterer {scatterers.ids[row]!r}: expected "
                         f"an incidence in (0°, 90°) and a finite heading, got "
                         f"{incidence[row]}° and {heading[row]}°")
    if n == 0:
        return np.zeros((0, 3))
    return jacobian_from_angles(heading, incidence, look_side)[:, :, 0].copy()


def los_groups(los: np.ndarray, tolerance_deg: float = 0.5
               ) -> list[tuple[np.ndarray, np.ndarray]]:
    """Scatterers grouped by nearly equal line of sight (one track → one group).

    Greedy and deterministic: the first scatterer (in input order) not yet grouped leads a
    group of every ungrouped scatterer within ``tolerance_deg`` of it, so a group spans at
    most twice the tolerance.

    Parameters
    ----------
    los : (N, 3) float64
        Unit lines of sight (:func:`line_of_sight`).
    tolerance_deg : float
        Largest angle between a member and its group's first member, degrees.

    Returns
    -------
    list of (rows, unit)
        ``rows`` (K,) int64 indices in increasing order; ``unit`` (3,) the normalised mean
        line of sight of the group (sensor → target).  Groups in order of their first row.

    Examples
    --------
    >>> los = np.array([[0, 0.4, -0.9165], [0, 0.6, -0.8], [0, 0.4001, -0.9165]])
    >>> [rows.tolist() for rows, _ in los_groups(los)]
    [[0, 2], [1]]
    """
    los = np.asarray(los, dtype=np.float64)
    if los.ndim != 2 or los.shape[1] != 3:
        raise InputError(f"los: expected an (N, 3) array of unit vectors, got shape {los.shape}")
    if not (np.isfinite(tolerance_deg) and 0 <= tolerance_deg < 90):
        raise InputError(f"tolerance_deg: expected an angle in [0°, 90°), got {tolerance_deg}")
    # unique directions first: a table with one geometry is one vector, whatever its size
    unique, inverse = np.unique(los, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    first_row = np.full(len(unique), len(los), dtype=np.int64)
    np.minimum.at(first_row, inverse, np.arange(len(los)))
    order = np.argsort(first_row, kind="stable")  # leaders in input order
    cos_tol = math.cos(math.radians(tolerance_deg))
    group_of = np.full(len(unique), -1, dtype=np.int64)
    leaders = []
    for u in order:
        if group_of[u] >= 0:
            continue
        free = group_of < 0
        near = free & (unique @ unique[u] >= cos_tol - 1e-15)
        group_of[near] = len(leaders)
        leaders.append(u)
    row_group = group_of[inverse]
    groups = []
    for g in range(len(leaders)):
        rows = np.flatnonzero(row_group == g)
        mean = los[rows].sum(axis=0)
        groups.append((rows, mean / np.linalg.norm(mean)))
    return groups


def _to_sensor(u_to_sensor: np.ndarray) -> np.ndarray:
    u = np.asarray(u_to_sensor, dtype=np.float64).reshape(-1)
    if u.shape != (3,) or not np.isfinite(u).all() or np.linalg.norm(u) == 0:
        raise InputError(f"u_to_sensor: expected one finite (3,) direction target → sensor, "
                         f"got {np.asarray(u_to_sensor).tolist()}")
    u = u / np.linalg.norm(u)
    if u[2] <= 0:
        raise InputError(f"u_to_sensor: the sensor must be above the horizon (an upward "
                         f"direction, target → sensor; minus the line of sight), got "
                         f"{u.round(6).tolist()}")
    return u


# --------------------------------------------------------------------------- occluders


@numba.njit(cache=True)
def _dsm_max(ix, iy, z, out):
    """Highest z per cell; cells without a point stay NaN (serial: max is order-free)."""
    ny, nx = out.shape
    for k in range(len(z)):
        i, j = iy[k], ix[k]
        if 0 <= i < ny and 0 <= j < nx:
            if not (out[i, j] >= z[k]):  # NaN-aware: an empty cell takes the first point
                out[i, j] = z[k]


@numba.njit(cache=True, parallel=True)
def _dsm_march(origin, u, dsm, cell_m, t0, margin, z_top, out):
    """``out[k]`` True where the ray ``origin[k] + t u`` (t ≥ t0) passes more than
    ``margin`` below a DSM cell before rising above ``z_top``; each ray on its own."""
    ny, nx = dsm.shape
    horizontal = math.sqrt(u[0] * u[0] + u[1] * u[1])
    for k in numba.prange(origin.shape[0]):
        t_end = (z_top - margin - origin[k, 2]) / u[2]
        hidden = False
        if t_end >= t0:
            step = 0.5 * cell_m / horizontal if horizontal > 1e-9 else t_end - t0 + 1.0
            t = t0
            while True:
                x = origin[k, 0] + t * u[0]
                y = origin[k, 1] + t * u[1]
                j = int(math.floor(x / cell_m))
                i = int(math.floor(y / cell_m))
                if i < 0 or j < 0 or i >= ny or j >= nx:
                    break  # a straight ray that left the raster does not come back
                top = dsm[i, j]
                if top - (origin[k, 2] + t * u[2]) > margin:  # False for an empty (NaN) cell
                    hidden = True
                    break
                if t >= t_end:
                    break
                t = min(t + step, t_end)
        out[k] = hidden


@dataclass(frozen=True)
class Occluders:
    """The scene's occluding surfaces in a local frame: a triangle mesh and a height raster.

    Build with :meth:`from_facets`.

    Attributes
    ----------
    origin : (3,) float64
        Local origin, metres in the CRS (the corner of the :data:`ORIGIN_GRID_M` grid at
        or below every vertex and point); mesh and raster coordinates are relative to it.
    scene : open3d.t.geometry.RaycastingScene
        The occluding facets' triangles (float32, local frame).
    triangle_facet : (T,) int64
        Facet row of each triangle.
    occluding : (M,) bool
        Facets in the mesh.
    dsm : (ny, nx) float32
        Highest point per cell, metres above ``origin[2]``; NaN for an empty cell.  Cell
        (i, j) covers x ∈ [j, j+1)·cell, y ∈ [i, i+1)·cell in the local frame.
    raster_cell_m : float
    n_facets : int
        Rows of the facets the mesh was made of (checked against candidates).
    """

    origin: np.ndarray
    scene: object = field(repr=False, compare=False)
    triangle_facet: np.ndarray = field(repr=False)
    occluding: np.ndarray = field(repr=False)
    dsm: np.ndarray = field(repr=False)
    raster_cell_m: float = 1.0
    n_facets: int = 0

    @property
    def n_triangles(self) -> int:
        return len(self.triangle_facet)

    @classmethod
    def from_facets(cls, facets: Facets | None, points: Points | None = None, *,
                    raster_cell_m: float = 1.0, ground_occludes: bool = False) -> "Occluders":
        """Occluders from facets (mesh) and LiDAR points (height raster).

        Parameters
        ----------
        facets : Facets or None
            Every facet but ground ones (unless ``ground_occludes``) occludes; outlines
            are triangulated as for ``facets.ply``.  Holes are not stored in
            :class:`~pcassoc.types.Facets`, so a roof around a courtyard also covers the
            courtyard.
        points : Points, optional
            LiDAR points for the height raster (pass the ones given to
            :func:`~pcassoc.association.candidates_from`); the facets' member points are
            added to it.
        raster_cell_m : float
            Cell of the height raster, metres.
        ground_occludes : bool
            Put ground facets in the mesh too (hilly terrain).

        Examples
        --------
        >>> from pcassoc.facets.surfaces import ModelSurface, facets_from_surfaces
        >>> wall = ModelSurface(np.array([[0, 0, 0], [10, 0, 0], [10, 0, 4], [0, 0, 4.0]]))
        >>> occ = Occluders.from_facets(facets_from_surfaces([wall]).facets)
        >>> occ.n_triangles, occ.origin.tolist(), occ.dsm.shape
        (2, [0.0, 0.0, 0.0], (1, 11))
        """
        if not (np.isfinite(raster_cell_m) and raster_cell_m > 0):
            raise InputError(f"raster_cell_m: expected a cell > 0 m, got {raster_cell_m}")
        if facets is None and points is None:
            raise InputError("occluders: give facets, LiDAR points or both")
        if facets is not None and points is not None and facets.crs is not None \
                and points.crs is not None and not facets.crs.equals(points.crs):
            raise CrsError(f"occluders: facets are in {facets.crs.name} but points in "
                             f"{points.crs.name}")
        o3d = open3d()
        if facets is not None and len(facets):
            # the facets.ply triangulation (shapely's constrained Delaunay per outline)
            mesh = outline_triangles(facets)
            vertices, triangles, triangle_facet = (mesh.vertices, mesh.triangles,
                                                   mesh.triangle_facet)
            occluding = np.ones(len(facets), dtype=bool)
            if not ground_occludes:
                occluding &= facets.surface != Surface.GROUND
            keep = occluding[triangle_facet]
            triangles, triangle_facet = triangles[keep], triangle_facet[keep]
            parts = [vertices, facets.point_xyz]
        else:
            vertices, triangles = np.zeros((0, 3)), np.zeros((0, 3), np.int64)
            triangle_facet = np.zeros(0, np.int64)
            occluding = np.zeros(0 if facets is None else len(facets), dtype=bool)
            parts = [vertices] + ([facets.point_xyz] if facets is not None else [])
        if points is not None:
            parts.append(points.xyz)
        everything = np.concatenate([p for p in parts if len(p)]) if any(
            len(p) for p in parts) else np.zeros((1, 3))
        if not np.isfinite(everything).all():
            raise InputError("occluders: a facet outline or point has a NaN or infinite "
                             "coordinate")
        origin = np.floor(column_min(everything) / ORIGIN_GRID_M) * ORIGIN_GRID_M
        scene = o3d.t.geometry.RaycastingScene()
        if len(triangles):
            scene.add_triangles(
                o3d.core.Tensor(np.ascontiguousarray(vertices - origin, dtype=np.float32)),
                o3d.core.Tensor(np.ascontiguousarray(triangles, dtype=np.uint32)))
        extent = column_max(everything) - origin
        nx = int(extent[0] // raster_cell_m) + 1
        ny = int(extent[1] // raster_cell_m) + 1
        dsm = np.full((ny, nx), np.nan, dtype=np.float32)
        for part in parts[1:]:
            if len(part):
                local = part - origin
                _dsm_max(np.floor(local[:, 0] / raster_cell_m).astype(np.int64),
                         np.floor(local[:, 1] / raster_cell_m).astype(np.int64),
                         local[:, 2].astype(np.float32), dsm)
        log.info("occluders: %d triangles of %d facets, height raster %d × %d cells of %g m",
                 len(triangles), int(occluding.sum()), ny, nx, raster_cell_m)
        return cls(origin, scene, triangle_facet, occluding, dsm, float(raster_cell_m),
                   0 if facets is None else len(facets))

    # ------------------------------------------------------------------ tests

    def mesh_occluded(self, start_xyz: np.ndarray, u_to_sensor: np.ndarray, *,
                      min_hit_m: float = MIN_HIT_M, threads: int = 0) -> np.ndarray:
        """(N,) bool: does the ray from each of ``start_xyz`` (N, 3) (metres in the CRS)
        along ``u_to_sensor`` hit the mesh beyond ``min_hit_m``?"""
        u = _to_sensor(u_to_sensor)
        n = len(start_xyz)
        out = np.zeros(n, dtype=bool)
        if n == 0 or self.n_triangles == 0:
            return out
        o3d = open3d()
        if threads == 0 and on_one_core():  # a Dask worker's tile job: its own core only
            threads = 1
        rays = np.empty((min(n, _CHUNK), 6), dtype=np.float32)
        for start in range(0, n, _CHUNK):
            stop = min(start + _CHUNK, n)
            buffer = rays[:stop - start]
            buffer[:, :3] = start_xyz[start:stop] - self.origin
            buffer[:, 3:] = u
            hit = self.scene.test_occlusions(o3d.core.Tensor(buffer), tnear=float(min_hit_m),
                                             nthreads=int(threads))
            out[start:stop] = hit.numpy().astype(bool)
        return out

    def raster_occluded(self, xyz: np.ndarray, u_to_sensor: np.ndarray, *,
                        margin_m: float = DSM_MARGIN_M,
                        min_distance_m: float = DSM_MIN_DISTANCE_M) -> np.ndarray:
        """(N,) bool: the height-raster rule of the module doc for points ``xyz`` (N, 3),
        metres in the CRS."""
        u = _to_sensor(u_to_sensor)
        out = np.zeros(len(xyz), dtype=bool)
        if not len(xyz) or not np.isfinite(self.dsm).any():
            return out
        z_top = float(np.nanmax(self.dsm))
        for start in range(0, len(xyz), _CHUNK):
            local = np.ascontiguousarray(xyz[start:start + _CHUNK] - self.origin)
            _dsm_march(local, u, self.dsm, self.raster_cell_m, float(min_distance_m),
                       float(margin_m), z_top, out[start:start + _CHUNK])
        return out


# --------------------------------------------------------------------------- candidates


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


def _check_rule(backface_cos: float, origin_offset_m: float, min_hit_m: float,
                dsm_margin_m: float, dsm_min_distance_m: float) -> None:
    if not (np.isfinite(backface_cos) and -1.0 <= backface_cos < 1.0):
        raise InputError(f"backface_cos: expected a cosine in [-1, 1), got {backface_cos}")
    for name, value in (("origin_offset_m", origin_offset_m), ("min_hit_m", min_hit_m),
                        ("dsm_margin_m", dsm_margin_m),
                        ("dsm_min_distance_m", dsm_min_distance_m)):
        if not (np.isfinite(value) and value >= 0):
            raise InputError(f"{name}: expected a distance ≥ 0 m, got {value}")


def _ray_starts(xyz: np.ndarray, rows: np.ndarray, facets: Facets,
                offset_m: float) -> np.ndarray:
    """(N, 3) points ``xyz`` projected on the planes of facet ``rows`` and moved
    ``offset_m`` along their normals (relative to the centroids: no cancellation)."""
    normal = facets.normal[rows]
    across = np.einsum("ij,ij->i", xyz - facets.centroid[rows], normal)
    return xyz + (offset_m - across)[:, None] * normal


def _facet_rows(facet_id: np.ndarray, facets: Facets | None, occluders: Occluders,
                what: str) -> np.ndarray:
    on = facet_id >= 0
    m = 0 if facets is None else len(facets)
    if on.any() and (facets is None or int(facet_id[on].max()) >= m):
        raise InputError(f"{what}: facet {int(facet_id[on].max())} is not among the "
                         f"{m} facets given; use the facets the candidates were made from")
    if facets is not None and occluders.n_facets != m:
        raise InputError(f"occluders: made from {occluders.n_facets} facets, not from these "
                         f"{m}; build them with Occluders.from_facets(facets, points)")
    return on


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
    _check_rule(backface_cos, origin_offset_m, min_hit_m, dsm_margin_m, dsm_min_distance_m)
    u = _to_sensor(u_to_sensor)
    began = time.perf_counter()
    on_facet = _facet_rows(candidates.facet_id, facets, occluders, "candidates")
    p = len(candidates)
    backfacing = np.zeros(p, dtype=bool)
    occluded = np.zeros(p, dtype=bool)
    rays = 0
    if on_facet.any():
        rows = np.flatnonzero(on_facet)
        facet_rows = candidates.facet_id[rows]
        facing = facets.normal @ u > backface_cos
        backfacing[rows] = ~facing[facet_rows]
        test = rows[facing[facet_rows]]
        starts = _ray_starts(candidates.xyz[test], candidates.facet_id[test], facets,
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


# --------------------------------------------------------------------------- facets


@dataclass(frozen=True)
class FacetVisibility:
    """What one track observes of each facet (for planning which facades to monitor).

    Attributes
    ----------
    facing : (M,) bool
        The facet's normal faces the sensor (n · u > ``backface_cos``).
    n_points : (M,) int64
        Member points.
    n_visible : (M,) int64
        Members facing the sensor and not occluded.
    observable_share : (M,) float64
        ``n_visible / n_points``: 0 for a facet in radar shadow (facing away, or hidden by
        others); NaN for a facet without members.
    in_shadow : (M,) bool
        Facets with members of which none is visible.
    n_layover : (M,) int64
        Visible members whose (range, azimuth) resolution cell holds visible members of
        another facet at a different position along cross range (the two returns add up
        in one pixel).
    layover_share : (M,) float64
        ``n_layover / n_visible``; NaN where no member is visible.
    """

    facing: np.ndarray
    n_points: np.ndarray
    n_visible: np.ndarray
    observable_share: np.ndarray
    in_shadow: np.ndarray
    n_layover: np.ndarray
    layover_share: np.ndarray


def _radar_axes(u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit slant range (away from the sensor), azimuth (horizontal, ⟂ range) and cross
    range (⟂ both, upwards) axes for the direction ``u`` target → sensor."""
    los = -u
    azimuth = np.cross(los, [0.0, 0.0, 1.0])
    if np.linalg.norm(azimuth) < 1e-9:  # looking straight down: any horizontal axis
        azimuth = np.array([1.0, 0.0, 0.0])
    azimuth /= np.linalg.norm(azimuth)
    cross = np.cross(los, azimuth)
    cross *= np.sign(cross[2]) if cross[2] != 0 else 1.0
    return los, azimuth, cross


def _layover(local: np.ndarray, facet_row: np.ndarray, facets: Facets, origin: np.ndarray,
             u: np.ndarray, range_cell_m: float, azimuth_cell_m: float,
             min_separation_m: float) -> np.ndarray:
    """(V,) bool for visible member points ``local`` (V, 3) (local frame) of facet rows
    ``facet_row``: another facet with visible members in the same resolution cell has,
    along this point's cross-range line, its plane more than ``min_separation_m`` away.

    The other facet's plane, not its points: coplanar neighbours (a roof cut in two)
    are then one surface, whereas points of one plane spread over ~cell / tan θ along
    cross range within a cell.
    """
    los, azimuth, cross = _radar_axes(u)
    r, a, c = local @ los, local @ azimuth, local @ cross
    key_r = np.floor(r / range_cell_m).astype(np.int64)
    key_a = np.floor(a / azimuth_cell_m).astype(np.int64)
    _, cell = np.unique(np.column_stack([key_r, key_a]), axis=0, return_inverse=True)
    cell = cell.reshape(-1)
    # the distinct (cell, facet) pairs, sorted by cell
    pairs = np.unique(np.column_stack([cell, facet_row]), axis=0)
    first = np.searchsorted(pairs[:, 0], cell, side="left")
    last = np.searchsorted(pairs[:, 0], cell, side="right")
    per_point = last - first
    point = np.repeat(np.arange(len(local)), per_point)
    # pair rows first … last-1 of each point, flattened
    within = np.arange(len(point)) - np.repeat(np.cumsum(per_point) - per_point, per_point)
    other = pairs[np.repeat(first, per_point) + within, 1]
    keep = other != facet_row[point]
    point, other = point[keep], other[keep]
    # the other plane n·x + d = 0 in local coordinates, met along x = r los + a az + c' cr
    normal = facets.normal[other]
    offset = facets.offset_m[other] + normal @ origin
    along = normal @ cross
    base = r[point, None] * los + a[point, None] * azimuth
    with np.errstate(divide="ignore", invalid="ignore"):
        c_other = -(offset + np.einsum("ij,ij->i", normal, base)) / along
    apart = (np.abs(along) > 1e-6) & (np.abs(c_other - c[point]) > min_separation_m)
    out = np.zeros(len(local), dtype=bool)
    out[point[apart]] = True
    return out


def facet_visibility(facets: Facets, u_to_sensor: np.ndarray, occluders: Occluders, *,
                     range_cell_m: float, azimuth_cell_m: float,
                     min_separation_m: float = 2.0, backface_cos: float = BACKFACE_COS,
                     origin_offset_m: float = ORIGIN_OFFSET_M, min_hit_m: float = MIN_HIT_M,
                     threads: int = 0) -> FacetVisibility:
    """Observable share, shadow and layover of each facet for one track.

    Members are tested as candidates are (:func:`visible_candidates`): the facet's normal,
    then a ray per member.  Layover: visible members are binned into slant range × azimuth
    cells of the given size (range along the line of sight ``-u_to_sensor``, azimuth the
    horizontal axis across it, both anchored at the occluders' origin); a member is in
    layover when its cell also holds visible members of another facet whose plane, met
    along this member's cross-range line, lies more than ``min_separation_m`` away.

    Parameters
    ----------
    facets : Facets
    u_to_sensor : (3,) float64
        Unit direction target → sensor, local ENU.
    occluders : Occluders
        Of these facets.
    range_cell_m, azimuth_cell_m : float
        Resolution cell, metres: slant range and azimuth (e.g. the sensor profile's
        ``range_pixel_m`` and ``azimuth_pixel_m``: 7.8 and 4.0 for ENVISAT ASAR).
    min_separation_m : float
        Cross-range distance between surfaces that counts as layover, metres.
    backface_cos, origin_offset_m, min_hit_m, threads
        As for :func:`visible_candidates`.

    Returns
    -------
    FacetVisibility
    """
    _check_rule(backface_cos, origin_offset_m, min_hit_m, 0.0, 0.0)
    for name, value in (("range_cell_m", range_cell_m), ("azimuth_cell_m", azimuth_cell_m)):
        if not (np.isfinite(value) and value > 0):
            raise InputError(f"{name}: expected a resolution cell > 0 m, got {value}")
    if not (np.isfinite(min_separation_m) and min_separation_m >= 0):
        raise InputError(f"min_separation_m: expected a distance ≥ 0 m, got {min_separation_m}")
    u = _to_sensor(u_to_sensor)
    _facet_rows(facets.point_facet, facets, occluders, "facets")
    m = len(facets)
    facing = facets.normal @ u > backface_cos
    rows = facets.point_facet
    test = np.flatnonzero(facing[rows])
    starts = _ray_starts(facets.point_xyz[test], rows[test], facets, origin_offset_m)
    hidden = occluders.mesh_occluded(starts, u, min_hit_m=min_hit_m, threads=threads)
    visible = test[~hidden]
    n_points = np.bincount(rows, minlength=m).astype(np.int64)
    n_visible = np.bincount(rows[visible], minlength=m).astype(np.int64)
    layover = _layover(facets.point_xyz[visible] - occluders.origin, rows[visible], facets,
                       occluders.origin, u, range_cell_m, azimuth_cell_m, min_separation_m)
    n_layover = np.bincount(rows[visible][layover], minlength=m).astype(np.int64)
    with np.errstate(divide="ignore", invalid="ignore"):
        observable = np.where(n_points > 0, n_visible / n_points, np.nan)
        layover_share = np.where(n_visible > 0, n_layover / n_visible, np.nan)
    return FacetVisibility(facing, n_points, n_visible, observable,
                           (n_points > 0) & (n_visible == 0), n_layover, layover_share)
