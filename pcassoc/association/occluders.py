"""The scene's occluding surfaces from the sensor: a triangle mesh and a height raster.

Candidates on a facet are tested by a ray against the mesh of the occluding facets (open3d's
Embree raycaster), the others by a march of their ray over the height raster; the rules and
the local frame both work in are told in :mod:`.visibility`.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np

from .._numba import numba
from .._open3d import open3d
from ..facets.triangulation import outline_triangles
from ..constants import Surface
from ..errors import CrsError, InputError
from ..extent import column_max, column_min
from ..parallel import on_one_core
from ..types import Facets, Points
from .sensor_direction import to_sensor
from .visibility_rule import DSM_MARGIN_M, DSM_MIN_DISTANCE_M, MIN_HIT_M

__all__ = ["ORIGIN_GRID_M", "Occluders", "RAYS_PER_CALL", "dsm_march", "dsm_max", "facet_rows"]

# the mesh and raster are built and tested as part of the visibility stage: its log lines
# keep that stage's name
log = logging.getLogger("pcassoc.association.visibility")

#: Rays per call of the raycaster or the raster march: bounds the float32 (N, 6) buffer.
RAYS_PER_CALL = 1 << 20
#: The local frame's origin (float32 mesh, height raster) is a corner of this grid in CRS
#: coordinates, metres: a tile read with its halo then gets the same float32 vertices and
#: raster cells as the merged scene, hence the same rays (float32 resolves 0.1 mm at 1 km)
ORIGIN_GRID_M = 1024.0


@numba.njit(cache=True)
def dsm_max(ix, iy, z, out):
    """Highest z (P,) per cell (``iy``, ``ix`` (P,) int64) of the raster ``out`` (ny, nx),
    in place; cells without a point stay NaN (serial: max is order-free)."""
    ny, nx = out.shape
    for k in range(len(z)):
        i, j = iy[k], ix[k]
        if 0 <= i < ny and 0 <= j < nx:
            if not (out[i, j] >= z[k]):  # NaN-aware: an empty cell takes the first point
                out[i, j] = z[k]


@numba.njit(cache=True, parallel=True)
def dsm_march(origin, u, dsm, cell_m, t0, margin, z_top, out):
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
                dsm_max(np.floor(local[:, 0] / raster_cell_m).astype(np.int64),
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
        u = to_sensor(u_to_sensor)
        n = len(start_xyz)
        out = np.zeros(n, dtype=bool)
        if n == 0 or self.n_triangles == 0:
            return out
        o3d = open3d()
        if threads == 0 and on_one_core():  # a Dask worker's tile job: its own core only
            threads = 1
        rays = np.empty((min(n, RAYS_PER_CALL), 6), dtype=np.float32)
        for start in range(0, n, RAYS_PER_CALL):
            stop = min(start + RAYS_PER_CALL, n)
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
        u = to_sensor(u_to_sensor)
        out = np.zeros(len(xyz), dtype=bool)
        if not len(xyz) or not np.isfinite(self.dsm).any():
            return out
        z_top = float(np.nanmax(self.dsm))
        for start in range(0, len(xyz), RAYS_PER_CALL):
            local = np.ascontiguousarray(xyz[start:start + RAYS_PER_CALL] - self.origin)
            dsm_march(local, u, self.dsm, self.raster_cell_m, float(min_distance_m),
                      float(margin_m), z_top, out[start:start + RAYS_PER_CALL])
        return out



def facet_rows(facet_id: np.ndarray, facets: Facets | None, occluders: Occluders,
               what: str) -> np.ndarray:
    """(N,) bool: ``facet_id`` (N,) on a facet (≥ 0); refuses an id beyond ``facets`` and
    occluders made of other facets (``what`` names the rows in the message)."""
    on = facet_id >= 0
    m = 0 if facets is None else len(facets)
    if on.any() and (facets is None or int(facet_id[on].max()) >= m):
        raise InputError(f"{what}: facet {int(facet_id[on].max())} is not among the "
                         f"{m} facets given; use the facets the candidates were made from")
    if facets is not None and occluders.n_facets != m:
        raise InputError(f"occluders: made from {occluders.n_facets} facets, not from these "
                         f"{m}; build them with Occluders.from_facets(facets, points)")
    return on
