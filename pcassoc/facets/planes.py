"""Plane fitting and RANSAC plane segmentation of one object's points.

RANSAC with one-point hypotheses: each hypothesis is the tangent plane of a sampled point
(its normal from open3d's k-nearest-neighbour PCA), scored by the points within the
inlier distance *whose own normal agrees* — so a plane slicing through a ridge or an eave
scores poorly.  All hypotheses are scored at once on a random subset (one matrix
product).  open3d's ``segment_plane`` was tried first: it is deterministic with
``open3d.utility.random.seed``, but took ~60 ms per plane on a real AHN building (this
does it in a few ms) and ignores normals.  Each winning hypothesis is refined by least
squares (PCA) and split into spatially connected parts, so one infinite plane never
merges two roofs that happen to be coplanar.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass

import numpy as np

from .._numba import numba
from .._open3d import one_open3d_thread, open3d
from ..parallel import on_one_core
from .clustering import connected_parts

__all__ = ["PlaneFit", "fit_plane", "estimate_normals", "segment_planes"]


@dataclass(frozen=True)
class PlaneFit:
    """A least-squares plane ``normal · x + offset_m = 0`` (unit normal)."""

    normal: np.ndarray
    offset_m: float
    centroid: np.ndarray
    rmse_m: float


def fit_plane(xyz: np.ndarray) -> PlaneFit:
    """Total-least-squares plane through (N, 3) points (N >= 3), metres.

    The normal is the eigenvector of the smallest eigenvalue of the scatter matrix; its
    sign is chosen with non-negative z (ties: non-negative x, then y), so that repeated
    fits of the same points give the same normal.
    """
    centroid = xyz.mean(axis=0)
    centred = xyz - centroid
    _, vectors = np.linalg.eigh(centred.T @ centred)
    normal = vectors[:, 0]
    for axis in (2, 0, 1):
        if abs(normal[axis]) > 1e-12:
            if normal[axis] < 0:
                normal = -normal
            break
    distance = centred @ normal
    return PlaneFit(normal, float(-normal @ centroid), centroid, float(np.sqrt(np.mean(distance**2))))


def estimate_normals(xyz: np.ndarray, k: int = 16) -> np.ndarray:
    """Unit normals (N, 3) from PCA of the ``k`` nearest neighbours (sign arbitrary).

    Uses open3d's ``estimate_normals`` (parallel C++; per-point results do not depend on
    thread count; one thread inside :func:`pcassoc.parallel.one_core`).  Coordinates are
    centred first: open3d works in float64, but centring keeps the covariance well
    conditioned at national-grid coordinates.
    """
    if len(xyz) < 3:
        return np.tile([0.0, 0.0, 1.0], (len(xyz), 1))
    o3d = open3d()
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(xyz - xyz.mean(axis=0)))
    with one_open3d_thread() if on_one_core() else contextlib.nullcontext():
        cloud.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(min(k, len(xyz))))
    return np.asarray(cloud.normals)


def plane_basis(normal: np.ndarray) -> np.ndarray:
    """(2, 3) orthonormal in-plane axes (u, v); for vertical planes u is horizontal."""
    # the cross products written out: np.cross costs ~60 µs a call on 3-vectors, and the
    # facet step asks for ~10⁵ bases; the same products and differences, so the same bits
    n0, n1, n2 = np.asarray(normal, dtype=np.float64).tolist()
    r0, r1, r2 = (0.0, 0.0, 1.0) if abs(n2) < 0.9 else (1.0, 0.0, 0.0)
    u = np.array([r1 * n2 - r2 * n1, r2 * n0 - r0 * n2, r0 * n1 - r1 * n0])
    u /= np.linalg.norm(u)
    u0, u1, u2 = u.tolist()
    return np.array([[u0, u1, u2], [n1 * u2 - n2 * u1, n2 * u0 - n0 * u2, n0 * u1 - n1 * u0]])


def horizontal_azimuth(normal: np.ndarray, min_tilt_deg: float = 5.0) -> float | None:
    """Azimuth (rad, from +x towards +y) of a normal's horizontal part.

    None when the normal is within ``min_tilt_deg`` of vertical (a flat roof has no
    direction).  For a pitched roof this is its slope direction, for a wall its facing.
    """
    horizontal = normal[:2]
    if np.linalg.norm(horizontal) < np.sin(np.radians(min_tilt_deg)):
        return None
    return float(np.arctan2(horizontal[1], horizontal[0]))


def _narrow_width(xyz: np.ndarray, normal: np.ndarray) -> float:
    """Width (m) of a uniform strip with the same smaller in-plane spread as ``xyz``."""
    uv = (xyz - xyz.mean(axis=0)) @ plane_basis(normal).T
    smallest = np.linalg.eigvalsh(uv.T @ uv / len(uv))[0]
    return float(np.sqrt(12.0 * max(smallest, 0.0)))


@numba.njit(cache=True, nogil=True)
def _hypothesis_support(points: np.ndarray, normals: np.ndarray, plane_normals: np.ndarray,
                        offsets: np.ndarray, distance_m: float, cos_normal: float) -> np.ndarray:
    """Per hypothesis, how many of the points lie within ``distance_m`` with agreeing normal.

    (S, 3) points and normals, (H, 3) plane normals, (H,) offsets; (H,) int64 counts.
    Compiled: one pass without the two (S, H) temporaries NumPy needs (3.7 ms → ~1 ms for
    S = 4096, H = 256).
    """
    # the hypotheses as separate contiguous components, and a branch-free count: the
    # inner loop vectorises
    a, b, c = plane_normals[:, 0].copy(), plane_normals[:, 1].copy(), plane_normals[:, 2].copy()
    support = np.zeros(len(offsets), dtype=np.int64)
    for s in range(len(points)):
        x, y, z = points[s, 0], points[s, 1], points[s, 2]
        nx, ny, nz = normals[s, 0], normals[s, 1], normals[s, 2]
        for h in range(len(offsets)):
            near = abs(x * a[h] + y * b[h] + z * c[h] + offsets[h]) <= distance_m
            agree = abs(nx * a[h] + ny * b[h] + nz * c[h]) >= cos_normal
            support[h] += near & agree
    return support


def _best_hypothesis(
    local: np.ndarray,
    normals: np.ndarray,
    remaining: np.ndarray,
    rng: np.random.Generator,
    distance_m: float,
    cos_normal: float,
    hypotheses: int,
    subset: int = 4096,
) -> tuple[np.ndarray, float]:
    """The tangent plane, among ``hypotheses`` sampled points, with most agreeing inliers."""
    scored = remaining if len(remaining) <= subset else np.sort(
        rng.choice(remaining, subset, replace=False))
    seeds = rng.choice(remaining, min(hypotheses, len(remaining)), replace=False)
    plane_normals = np.ascontiguousarray(normals[seeds])  # (H, 3)
    offsets = -np.einsum("ij,ij->i", plane_normals, local[seeds])
    support = _hypothesis_support(np.ascontiguousarray(local[scored]),
                                  np.ascontiguousarray(normals[scored]), plane_normals,
                                  offsets, distance_m, cos_normal)
    best = int(np.argmax(support))
    return plane_normals[best], float(offsets[best])


def _refined_part(local: np.ndarray, members: np.ndarray, distance_m: float,
                  min_points: int, min_width_m: float) -> tuple[np.ndarray, PlaneFit] | None:
    """One connected part of a plane refitted: its members (sorted indices into
    ``local`` (N, 3), centred metres) within ``distance_m`` of its own least-squares
    plane, and that plane (centred frame); None when fewer than ``min_points`` remain or
    the part is a strip narrower than ``min_width_m``."""
    if len(members) < min_points:
        return None
    part_fit = fit_plane(local[members])
    # members outside the final band (rare) go back to the pool
    band = np.abs(local[members] @ part_fit.normal + part_fit.offset_m) <= distance_m
    members = np.sort(members[band])
    if len(members) < min_points:
        return None
    part_fit = fit_plane(local[members])
    # the refit moves the plane a little: keep only members within the band of
    # the final plane (the plane stays the fit of this superset)
    band = np.abs(local[members] @ part_fit.normal + part_fit.offset_m) <= distance_m
    members = members[band]
    if len(members) < min_points:
        return None
    if _narrow_width(local[members], part_fit.normal) < min_width_m:
        return None  # a strip along a ridge or an eave, not a facet
    return members, part_fit


def segment_planes(
    xyz: np.ndarray,
    *,
    distance_m: float,
    min_points: int,
    normal_angle_deg: float = 25.0,
    connect_cell_m: float = 1.0,
    hypotheses: int = 256,
    min_width_m: float = 1.0,
    max_planes: int = 100,
    max_failures: int = 3,
    seed: int = 0,
) -> list[tuple[np.ndarray, PlaneFit]]:
    """Split (N, 3) points into planar segments.

    Parameters
    ----------
    xyz : (N, 3) float64
        Points of one object (or one ground cell), metres.
    distance_m : float
        RANSAC inlier distance to the plane.
    min_points : int
        Smallest segment kept.
    normal_angle_deg : float
        A point joins a plane only if its local normal is within this angle of the
        plane's normal (keeps ridge and eave points of crossing planes apart).
    connect_cell_m : float
        Raster cell size in the plane used to split a plane into connected parts.
    min_width_m : float
        Segments narrower than this (uniform-width equivalent of their smaller in-plane
        spread) are strips of mixed-normal points along ridges and eaves, and are dropped.
    hypotheses, max_planes, max_failures, seed
        Tangent-plane hypotheses scored per plane found; stop after ``max_planes``
        segments or ``max_failures`` consecutive draws that gave no segment.  ``seed``
        seeds the hypothesis sampling: the same input and seed give the same segments.

    Returns
    -------
    list of (indices, PlaneFit)
        Indices into ``xyz`` of each segment's members (sorted) with its plane, in
        discovery order.
    """
    n = len(xyz)
    if n < max(min_points, 3):
        return []
    rng = np.random.default_rng(seed)
    origin = xyz.mean(axis=0)
    local = xyz - origin
    normals = estimate_normals(xyz)
    cos_normal = np.cos(np.radians(normal_angle_deg))
    available = np.ones(n, dtype=bool)
    remaining = np.arange(n)
    segments: list[tuple[np.ndarray, PlaneFit]] = []
    failures = 0
    while len(remaining) >= min_points and len(segments) < max_planes and failures < max_failures:
        normal, offset = _best_hypothesis(local, normals, remaining, rng, distance_m,
                                          cos_normal, hypotheses)
        distance = np.abs(local[remaining] @ normal + offset)
        agree = np.abs(normals[remaining] @ normal) >= cos_normal
        inliers = np.flatnonzero((distance <= distance_m) & agree)
        if len(inliers) < min_points:
            failures += 1  # an unlucky draw (e.g. mostly clutter): draw again
            continue
        candidate = remaining[inliers]
        n_before = len(segments)
        # refine: least squares on the inliers, then re-select by distance and normal
        fit = fit_plane(local[candidate])
        distance = np.abs(local[remaining] @ fit.normal + fit.offset_m)
        agree = np.abs(normals[remaining] @ fit.normal) >= cos_normal
        selected = remaining[(distance <= distance_m) & agree]
        taken_any = False
        if len(selected) >= min_points:
            uv = local[selected] @ plane_basis(fit.normal).T
            parts = connected_parts(uv, connect_cell_m)
            for part in range(int(parts.max()) + 1):
                refined = _refined_part(local, selected[parts == part], distance_m,
                                        min_points, min_width_m)
                if refined is None:
                    continue
                members, part_fit = refined
                global_fit = PlaneFit(
                    part_fit.normal,
                    part_fit.offset_m - float(part_fit.normal @ origin),
                    part_fit.centroid + origin,
                    part_fit.rmse_m,
                )
                segments.append((members, global_fit))
                taken_any = True
        if taken_any:
            failures = 0
            for members, _ in segments[n_before:]:
                available[members] = False
        else:
            failures += 1
            # drop this hypothesis' inliers from the pool for the next draw, so RANSAC
            # does not return the same unusable plane again
            available[candidate] = False
        remaining = np.flatnonzero(available)
    return segments

