"""Generate the embedded Delft-like sample scene, and large synthetic city tiles.

The scene is an airborne LiDAR point cloud (AHN-like) of a small city block in RD New +
NAP (EPSG:7415) with a planted truth: every building surface ("facet") is a known plane
and polygon, and every LiDAR point carries the id of the facet it was sampled on.

Run as a script to write the sample::

    python samples/make_delft.py samples/delft          # delft_lidar.laz, truth.json

Import it (``samples/`` is on ``sys.path`` in the tests) for :func:`build_scene`,
:func:`urban_tile` and :func:`write_scene`.  Importing has no side effects; laspy and
pyproj are imported only when a file is written or read.

Geometry model
--------------
A building is one or more convex *parts* (gabled house, flat block, pyramid-roof tower),
each the intersection of the half-spaces of its faces and of the ground.  A face that
runs into another part of the same building keeps only its exterior piece (computed by
clipping), and only that piece is sampled.  Roofs and ground are sampled on a
horizontal jittered grid whose spacing is chosen so that the density *per m² of
surface* is the facet's design density; facades get uniform random points.  Each point
gets Gaussian noise truncated at 4 sigma along the facet normal and 0.3 sigma in-plane.
Points are finally ordered along east-west scan lines (0.5 m apart, boustrophedon).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
from dataclasses import dataclass, field
from datetime import date
from pathlib import Path
from typing import Any, Iterator, Sequence

import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.geometry.polygon import orient

from pcassoc.constants import LAS_CLASS_BUILDING, LAS_CLASS_GROUND, RD_NAP_CRS

logger = logging.getLogger(__name__)

#: ASPRS classes used here besides those named in :mod:`pcassoc.constants`.
LAS_CLASS_UNCLASSIFIED = 1
LAS_CLASS_HIGH_VEGETATION = 5
#: Seed of the committed sample (the date of the AHN-3 Delft flight is a fine number).
DEFAULT_SEED = 20180611
#: ``truth_facet`` value of points on no facet (trees, clutter).
NO_FACET = -1
#: Name of the LAS extra-bytes dimension that stores the truth facet id.
TRUTH_DIMENSION = "truth_facet"
#: Design densities a facade may get, points per m² of wall.
FACADE_DENSITIES_PER_M2 = (0.0, 0.5, 2.0, 6.0)
#: Range of design densities of roofs and ground, points per m² of surface.
ROOF_DENSITY_RANGE_PER_M2 = (11.0, 19.0)
#: Range of per-facet 1-sigma noise along the normal, metres.
NOISE_SIGMA_RANGE_M = (0.05, 0.10)
#: In-plane noise sigma as a fraction of the normal sigma.
IN_PLANE_NOISE_FRACTION = 0.3
#: Noise is Gaussian truncated at this many sigmas.
NOISE_TRUNCATION = 4.0
SCAN_LINE_SPACING_M = 0.5
#: Scene extent of the Delft sample in RD New, metres: (x_min, y_min, x_max, y_max).
DELFT_BOUNDS_M = (84400.0, 447350.0, 84560.0, 447510.0)


# --------------------------------------------------------------------------- planes


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of two 3-vectors (np.cross is slow for single vectors)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


@dataclass(frozen=True, eq=False)
class PlaneFrame:
    """A plane ``normal · x + offset_m = 0`` with an in-plane basis, ``u × v = normal``.

    Attributes
    ----------
    origin : (3,) float64
        A point of the plane, metres.
    u, v, normal : (3,) float64
        Orthonormal basis; ``u`` is horizontal unless the plane is horizontal.
    offset_m : float
        Plane offset, metres.
    """

    origin: np.ndarray
    u: np.ndarray
    v: np.ndarray
    normal: np.ndarray
    offset_m: float

    @classmethod
    def from_normal(cls, normal: np.ndarray, point: np.ndarray) -> PlaneFrame:
        """Frame of the plane through ``point`` (3,) m with ``normal`` (3,), normalised."""
        n = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
        u = np.array([-n[1], n[0], 0.0])  # z x n
        u = np.array([1.0, 0.0, 0.0]) if np.linalg.norm(u) < 1e-12 else u / np.linalg.norm(u)
        origin = np.asarray(point, dtype=float)
        return cls(origin, u, _cross(n, u), n, float(-n @ origin))

    @classmethod
    def from_ring(cls, vertices: np.ndarray) -> PlaneFrame:
        """Frame of a planar ring (K, 3) m; the normal follows the right-hand rule."""
        c = vertices - vertices.mean(axis=0)
        nxt = np.roll(c, -1, axis=0)
        normal = np.array(
            [
                np.sum((c[:, 1] - nxt[:, 1]) * (c[:, 2] + nxt[:, 2])),
                np.sum((c[:, 2] - nxt[:, 2]) * (c[:, 0] + nxt[:, 0])),
                np.sum((c[:, 0] - nxt[:, 0]) * (c[:, 1] + nxt[:, 1])),
            ]
        )
        normal /= np.linalg.norm(normal)
        normal[np.abs(normal) < 1e-12] = 0.0  # walls exactly horizontal-normal
        return cls.from_normal(normal, vertices[0])

    def to_2d(self, xyz: np.ndarray) -> np.ndarray:
        """In-plane coordinates (..., 2) m of points ``xyz`` (..., 3) m."""
        d = np.asarray(xyz) - self.origin
        return np.stack([d @ self.u, d @ self.v], axis=-1)

    def to_3d(self, uv: np.ndarray) -> np.ndarray:
        """Points (..., 3) m of the plane at in-plane coordinates ``uv`` (..., 2) m."""
        uv = np.asarray(uv, dtype=float)
        return self.origin + uv[..., :1] * self.u + uv[..., 1:2] * self.v


@dataclass(frozen=True)
class GroundPlane:
    """Terrain ``z = z0_m + slope_x * (x - x0) + slope_y * (y - y0)`` (NAP metres)."""

    origin_xy: tuple[float, float]
    z0_m: float
    slope_x: float
    slope_y: float

    def z(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """Ground height (same shape as ``x``, ``y``), metres."""
        return self.z0_m + self.slope_x * (np.asarray(x) - self.origin_xy[0]) + self.slope_y * (
            np.asarray(y) - self.origin_xy[1]
        )

    def at(self, xy: np.ndarray) -> np.ndarray:
        """Points (K, 3) m on the ground below ``xy`` (K, 2) m."""
        xy = np.asarray(xy, dtype=float)
        return np.column_stack([xy, self.z(xy[:, 0], xy[:, 1])])

    def frame(self) -> PlaneFrame:
        """The ground as a :class:`PlaneFrame` (normal pointing up)."""
        x0, y0 = self.origin_xy
        return PlaneFrame.from_normal(np.array([-self.slope_x, -self.slope_y, 1.0]),
                                      np.array([x0, y0, self.z0_m]))


# --------------------------------------------------------------------------- primitives


@dataclass(frozen=True, eq=False)
class Face:
    """One planar face of a convex part, before clipping by the other parts.

    Attributes
    ----------
    surface : str
        ``"roof"`` or ``"facade"``.
    vertices : (K, 3) float64
        Convex ring, metres, counter-clockwise seen from outside.
    frame : PlaneFrame
        Its plane; ``frame.normal`` points outward.
    """

    surface: str
    vertices: np.ndarray
    frame: PlaneFrame


@dataclass(frozen=True, eq=False)
class Part:
    """A convex building part: its faces, footprint and bounding half-spaces.

    Attributes
    ----------
    name : str
        Part name, e.g. ``"nave"``.
    faces : tuple of Face
    footprint : (4, 2) float64
        Counter-clockwise footprint corners, metres.
    halfspaces : (M, 4) float64
        Rows ``[n, d]``; the inside is where ``n · x + d < 0`` for every row.
    """

    name: str
    faces: tuple[Face, ...]
    footprint: np.ndarray
    halfspaces: np.ndarray

    def contains(self, xyz: np.ndarray, margin_m: float = 1e-9) -> np.ndarray:
        """Whether points ``xyz`` (N, 3) m lie more than ``margin_m`` inside; (N,) bool."""
        depth = np.asarray(xyz) @ self.halfspaces[:, :3].T + self.halfspaces[:, 3]
        return np.all(depth < -margin_m, axis=-1)


def _rectangle(centre_xy: Sequence[float], length_m: float, width_m: float,
               azimuth_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """CCW corners (4, 2) m of a rectangle whose length runs along ``azimuth_rad``
    (counter-clockwise from +x), and the unit length axis (2,)."""
    a = np.array([math.cos(azimuth_rad), math.sin(azimuth_rad)])
    b = np.array([-a[1], a[0]])
    c = np.asarray(centre_xy, dtype=float)
    hl, hw = length_m / 2, width_m / 2
    corners = np.array([c - hl * a - hw * b, c + hl * a - hw * b,
                        c + hl * a + hw * b, c - hl * a + hw * b])
    return corners, a


def _part(name: str, footprint: np.ndarray, top_z: np.ndarray,
          roofs: list[np.ndarray], apexes: dict[int, np.ndarray], ground: GroundPlane) -> Part:
    """Assemble a convex prism-like part: one wall per footprint edge (from the ground up
    to ``top_z`` (4,) m at the corners, through ``apexes[edge]`` for gables) plus roofs."""
    bottom = ground.at(footprint)
    top = np.column_stack([footprint, top_z])
    faces = []
    for i in range(4):
        j = (i + 1) % 4
        ring = [bottom[i], bottom[j], top[j]] + ([apexes[i]] if i in apexes else []) + [top[i]]
        ring = np.array(ring)
        faces.append(Face("facade", ring, PlaneFrame.from_ring(ring)))
    faces += [Face("roof", r, PlaneFrame.from_ring(r)) for r in roofs]
    g = ground.frame()
    halfspaces = np.array([[*f.frame.normal, f.frame.offset_m] for f in faces]
                          + [[*(-g.normal), -g.offset_m]])
    return Part(name, tuple(faces), footprint, halfspaces)


def gabled_house(name: str, centre_xy: Sequence[float], length_m: float, width_m: float,
                 eaves_m: float, ridge_m: float, azimuth_rad: float, base_z_m: float,
                 ground: GroundPlane) -> Part:
    """A gabled house part: ridge along the length axis, gable walls at both ends.

    Parameters
    ----------
    centre_xy : (2,) float
        Footprint centre, metres (RD New).
    length_m, width_m : float
        Footprint size along and across the ridge, metres.
    eaves_m, ridge_m : float
        Eaves and ridge heights above ``base_z_m``, metres.
    azimuth_rad : float
        Direction of the ridge, counter-clockwise from east, radians.
    base_z_m : float
        NAP height the heights refer to, metres; walls reach down to ``ground``.
    """
    fp, a = _rectangle(centre_xy, length_m, width_m, azimuth_rad)
    c = np.asarray(centre_xy, dtype=float)
    eaves = base_z_m + eaves_m
    r0 = np.array([*(c - a * length_m / 2), base_z_m + ridge_m])
    r1 = np.array([*(c + a * length_m / 2), base_z_m + ridge_m])
    e = np.column_stack([fp, np.full(4, eaves)])
    roofs = [np.array([e[0], e[1], r1, r0]), np.array([r0, r1, e[2], e[3]])]
    return _part(name, fp, np.full(4, eaves), roofs, {1: r1, 3: r0}, ground)


def flat_block(name: str, centre_xy: Sequence[float], length_m: float, width_m: float,
               height_m: float, azimuth_rad: float, base_z_m: float,
               ground: GroundPlane) -> Part:
    """A flat-roofed block: one horizontal roof at ``base_z_m + height_m``, four walls.

    Parameters as in :func:`gabled_house`; ``height_m`` is the roof height above
    ``base_z_m``, metres.
    """
    fp, _ = _rectangle(centre_xy, length_m, width_m, azimuth_rad)
    top = np.full(4, base_z_m + height_m)
    return _part(name, fp, top, [np.column_stack([fp, top])], {}, ground)


def pyramid_tower(name: str, centre_xy: Sequence[float], side_m: float, wall_m: float,
                  apex_m: float, azimuth_rad: float, base_z_m: float,
                  ground: GroundPlane) -> Part:
    """A square tower: walls up to ``wall_m``, a pyramid roof (4 triangles) to ``apex_m``.

    Heights are above ``base_z_m``, metres; other parameters as in :func:`gabled_house`.
    """
    fp, _ = _rectangle(centre_xy, side_m, side_m, azimuth_rad)
    top = np.column_stack([fp, np.full(4, base_z_m + wall_m)])
    apex = np.array([*centre_xy, base_z_m + apex_m], dtype=float)
    roofs = [np.array([top[i], top[(i + 1) % 4], apex]) for i in range(4)]
    return _part(name, fp, top[:, 2], roofs, {}, ground)


@dataclass(frozen=True, eq=False)
class Building:
    """A building object made of one or more convex parts.

    Attributes
    ----------
    object_id : int
    name : str
    kind : str
        ``"church"``, ``"house"`` or ``"block"``.
    parts : tuple of Part
    """

    object_id: int
    name: str
    kind: str
    parts: tuple[Part, ...]

    def footprint(self) -> Polygon:
        """Union of the part footprints (counter-clockwise), metres."""
        return orient(shapely.union_all([Polygon(p.footprint) for p in self.parts]), 1.0)

    def exterior_faces(self) -> Iterator[tuple[Part, Face, Polygon]]:
        """Each exterior piece of each face, as a polygon in the face's frame.

        A face that enters another part keeps only what lies outside it; a face split in
        two by another part gives two pieces.
        """
        for part in self.parts:
            for face in part.faces:
                poly = Polygon(face.frame.to_2d(face.vertices))
                for other in self.parts:
                    if other is part:
                        continue
                    inside = _clip_convex(face.vertices, other.halfspaces)
                    if len(inside) >= 3:
                        poly = shapely.difference(poly, Polygon(face.frame.to_2d(inside)),
                                                  grid_size=1e-6)
                for piece in getattr(poly, "geoms", [poly]):
                    if isinstance(piece, Polygon) and piece.area > 1e-6:
                        yield part, face, orient(piece.simplify(1e-7), 1.0)


def _clip_convex(ring: np.ndarray, halfspaces: np.ndarray) -> np.ndarray:
    """Sutherland-Hodgman: the part (L, 3) of ring (K, 3) where all ``n·x + d <= 0``."""
    poly = ring
    for h in halfspaces:
        if len(poly) == 0:
            break
        s = poly @ h[:3] + h[3]
        out = []
        for i in range(len(poly)):
            j = (i + 1) % len(poly)
            if s[i] <= 1e-9:
                out.append(poly[i])
            if (s[i] < -1e-9 < 1e-9 < s[j]) or (s[j] < -1e-9 < 1e-9 < s[i]):
                out.append(poly[i] + s[i] / (s[i] - s[j]) * (poly[j] - poly[i]))
        poly = np.array(out).reshape(-1, 3)
    return poly


def church(object_id: int, name: str, nave_centre_xy: Sequence[float], azimuth_rad: float,
           ground: GroundPlane, nave_length_m: float = 45.0, nave_width_m: float = 18.0,
           eaves_m: float = 14.0, ridge_m: float = 24.0, tower_side_m: float = 11.0,
           tower_wall_m: float = 38.0, tower_apex_m: float = 55.0,
           tower_overlap_m: float = 4.0) -> Building:
    """A church: a gabled nave and a pyramid-roof tower that overlaps its west end.

    The tower stands on the nave axis at the end opposite ``azimuth_rad`` and reaches
    ``tower_overlap_m`` into the nave, so the nave's end gable is split in two and the
    tower walls show above the nave roof.  Heights are above the ground at the nave
    centre, metres.
    """
    base = float(ground.z(*nave_centre_xy))
    a = np.array([math.cos(azimuth_rad), math.sin(azimuth_rad)])
    tower_xy = np.asarray(nave_centre_xy) - a * (nave_length_m / 2 + tower_side_m / 2
                                                 - tower_overlap_m)
    nave = gabled_house("nave", nave_centre_xy, nave_length_m, nave_width_m, eaves_m,
                        ridge_m, azimuth_rad, base, ground)
    tower = pyramid_tower("tower", tower_xy, tower_side_m, tower_wall_m, tower_apex_m,
                          azimuth_rad, base, ground)
    return Building(object_id, name, "church", (nave, tower))


# --------------------------------------------------------------------------- sampling


def _truncated_normal(rng: np.random.Generator, size: int) -> np.ndarray:
    """Standard normal draws (size,) truncated at :data:`NOISE_TRUNCATION` by redrawing."""
    z = rng.standard_normal(size)
    bad = np.abs(z) > NOISE_TRUNCATION
    while bad.any():
        z[bad] = rng.standard_normal(int(bad.sum()))
        bad = np.abs(z) > NOISE_TRUNCATION
    return z


def _jittered_grid_xy(rng: np.random.Generator, poly_xy: Polygon,
                      density_per_m2: float) -> np.ndarray:
    """Horizontal jittered-grid points (M, 2) m inside ``poly_xy`` (holes excluded).

    One point per square cell of area ``1 / density_per_m2``, uniform within the cell.
    Holes are tested in windows of the grid only, so a polygon with thousands of holes
    (the ground of a city tile) stays cheap.
    """
    s = 1.0 / math.sqrt(density_per_m2)
    xmin, ymin, xmax, ymax = poly_xy.bounds
    j0, i0 = math.floor(xmin / s), math.floor(ymin / s)
    nx, ny = math.ceil(xmax / s) - j0, math.ceil(ymax / s) - i0
    jitter = rng.random((2, ny, nx))
    x = (j0 + np.arange(nx)[None, :] + jitter[0]) * s
    y = (i0 + np.arange(ny)[:, None] + jitter[1]) * s
    del jitter
    outer = Polygon(poly_xy.exterior)
    keep = (x >= xmin) & (x <= xmax) & (y >= ymin) & (y <= ymax)
    if not math.isclose(outer.area, outer.envelope.area, rel_tol=1e-12):
        keep &= shapely.contains_xy(outer, x, y)
    for ring in poly_xy.interiors:
        hole = Polygon(ring)
        hx0, hy0, hx1, hy1 = hole.bounds
        win = (slice(max(math.floor(hy0 / s) - i0, 0), max(math.ceil(hy1 / s) - i0 + 1, 0)),
               slice(max(math.floor(hx0 / s) - j0, 0), max(math.ceil(hx1 / s) - j0 + 1, 0)))
        keep[win] &= ~shapely.contains_xy(hole, x[win], y[win])
    return np.column_stack([x[keep], y[keep]])


def sample_planar_polygon(rng: np.random.Generator, polygon_uv: Polygon, frame: PlaneFrame,
                          density_per_m2: float, sigma_m: float,
                          pattern: str = "horizontal") -> np.ndarray:
    """Noisy scan points on a planar polygon (with holes), the one sampler of the scene.

    Parameters
    ----------
    rng : numpy.random.Generator
    polygon_uv : shapely.Polygon
        The polygon in ``frame``'s in-plane coordinates, metres.
    frame : PlaneFrame
    density_per_m2 : float
        Expected points per m² of the (tilted) surface.
    sigma_m : float
        1-sigma noise along the normal, metres; in-plane noise is
        :data:`IN_PLANE_NOISE_FRACTION` of it; both truncated at 4 sigma.
    pattern : {"horizontal", "uniform"}
        ``"horizontal"``: airborne jittered grid in x, y, lifted onto the plane (roofs,
        ground; needs a non-vertical plane).  ``"uniform"``: uniform random points in the
        plane, Poisson count (facades).

    Returns
    -------
    (M, 3) float64
        Points, metres, in the frame's CRS.

    Examples
    --------
    >>> frame = PlaneFrame.from_normal(np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 12.0]))
    >>> square = Polygon([(0, 0), (10, 0), (10, 10), (0, 10)])
    >>> pts = sample_planar_polygon(np.random.default_rng(0), square, frame, 16.0, 0.05)
    >>> len(pts), bool(np.abs(pts[:, 2] - 12.0).max() <= 0.2)
    (1600, True)
    """
    if density_per_m2 <= 0 or polygon_uv.is_empty:
        return np.empty((0, 3))
    if pattern == "horizontal":
        nz = abs(frame.normal[2])
        if nz < 0.05:
            raise ValueError(f"horizontal sampling needs a non-vertical plane, got nz={nz:.3f}")
        poly_xy = shapely.transform(polygon_uv, lambda uv: frame.to_3d(uv)[:, :2])
        xy = _jittered_grid_xy(rng, poly_xy, density_per_m2 / nz)
        n = frame.normal
        z = -(n[0] * xy[:, 0] + n[1] * xy[:, 1] + frame.offset_m) / n[2]
        xyz = np.column_stack([xy, z])
    elif pattern == "uniform":
        u0, v0, u1, v1 = polygon_uv.bounds
        count = rng.poisson(density_per_m2 * (u1 - u0) * (v1 - v0))
        uv = rng.random((count, 2)) * [u1 - u0, v1 - v0] + [u0, v0]
        xyz = frame.to_3d(uv[shapely.contains_xy(polygon_uv, uv[:, 0], uv[:, 1])])
    else:
        raise ValueError(f"pattern must be 'horizontal' or 'uniform', got {pattern!r}")
    m = len(xyz)
    scale = sigma_m * np.array([1.0, IN_PLANE_NOISE_FRACTION, IN_PLANE_NOISE_FRACTION])
    noise = _truncated_normal(rng, 3 * m).reshape(m, 3) * scale
    return xyz + noise @ np.stack([frame.normal, frame.u, frame.v])


def _trees(rng: np.random.Generator, centres_xy: np.ndarray, radii_m: np.ndarray,
           tops_m: np.ndarray, ground: GroundPlane, density_per_m2: float) -> np.ndarray:
    """Points (M, 3) m of tree crowns (ellipsoid blobs seen mostly from above) and trunks."""
    out = []
    for (cx, cy), r, top in zip(centres_xy, radii_m, tops_m):
        gz = float(ground.z(cx, cy))
        rz = 0.35 * top
        n = rng.poisson(1.3 * density_per_m2 * math.pi * r * r)
        d = rng.standard_normal((n, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        d *= rng.random((n, 1)) ** (1 / 4)  # concentrated towards the crown surface
        d = d[(d[:, 2] > -0.2) | (rng.random(n) < 0.25)]  # lower crown is shadowed
        out.append(np.column_stack([cx + r * d[:, 0], cy + r * d[:, 1],
                                    gz + top - rz + rz * d[:, 2]]))
        k = rng.integers(3, 10)
        out.append(np.column_stack([[cx, cy] + 0.1 * rng.standard_normal((k, 2)),
                                    gz + rng.random(k) * (top - 2 * rz)]))
    return np.concatenate(out) if out else np.empty((0, 3))


def _clutter(rng: np.random.Generator, bounds: Sequence[float], blocked: Any, n_cars: int,
             n_scatter: int, ground: GroundPlane) -> np.ndarray:
    """Unclassified points (M, 3) m near the ground: car roofs and scattered low returns,
    kept ``blocked``-free (a shapely geometry, e.g. buffered footprints)."""
    x0, y0, x1, y1 = bounds
    out = []
    near = None if blocked is None else blocked.buffer(3.0)
    while n_cars > 0:
        c = rng.random(2) * [x1 - x0 - 10, y1 - y0 - 10] + [x0 + 5, y0 + 5]
        if near is not None and shapely.intersects_xy(near, *c):
            continue
        n_cars -= 1
        along = rng.integers(0, 2) * math.pi / 2
        k = rng.poisson(15 * 4.4 * 1.8)
        loc = (rng.random((k, 2)) - 0.5) * [4.4, 1.8]
        rot = np.array([[math.cos(along), -math.sin(along)], [math.sin(along), math.cos(along)]])
        xy = c + loc @ rot.T
        height = 1.0 + 0.45 * (1 - (2 * loc[:, 0] / 4.4) ** 4)  # rounded roof line
        out.append(ground.at(xy) + np.outer(height, [0, 0, 1]) + 0.03 * rng.standard_normal((k, 3)))
    xy = rng.random((4 * n_scatter, 2)) * [x1 - x0, y1 - y0] + [x0, y0]
    if blocked is not None:
        xy = xy[~shapely.contains_xy(blocked, xy[:, 0], xy[:, 1])]
    xy = xy[:n_scatter]
    out.append(ground.at(xy) + np.outer(0.05 + 2.4 * rng.random(len(xy)) ** 2, [0, 0, 1]))
    return np.concatenate(out)


# --------------------------------------------------------------------------- scenes


@dataclass(frozen=True, eq=False)
class Scene:
    """A synthetic LiDAR scene and its planted truth.

    Attributes
    ----------
    xyz : (N, 3) float64
        Point coordinates in EPSG:7415 (RD New easting, northing; NAP height), metres.
    classification : (N,) uint8
        ASPRS classes: 1 clutter, 2 ground, 5 trees, 6 building (roofs and facades).
    truth_facet : (N,) int32
        ``facet_id`` in ``truth["facets"]`` of the facet each point was sampled on,
        :data:`NO_FACET` (-1) for trees and clutter.
    truth : dict
        JSON-ready truth (see samples/README.md): crs, seed, objects, facets.
    buildings : tuple of Building
        The generating geometry (not written to files).
    """

    xyz: np.ndarray
    classification: np.ndarray
    truth_facet: np.ndarray
    truth: dict[str, Any]
    buildings: tuple[Building, ...] = field(default=(), repr=False)

    def __post_init__(self) -> None:
        n = len(self.xyz)
        if self.xyz.shape != (n, 3) or self.classification.shape != (n,) \
                or self.truth_facet.shape != (n,):
            raise ValueError(f"Scene: expected xyz (N, 3), classification (N,), truth_facet "
                             f"(N,); got {self.xyz.shape}, {self.classification.shape}, "
                             f"{self.truth_facet.shape}")


def _ring(xyz: np.ndarray) -> list[list[float]]:
    return [[round(float(c), 6) for c in p] for p in xyz]


def _assemble(buildings: list[Building], ground: GroundPlane, bounds: Sequence[float],
              seed: int, density_range: tuple[float, float], trees: tuple[np.ndarray, ...],
              n_cars: int, n_scatter: int, rng_design: np.random.Generator) -> Scene:
    """Sample every exterior facet, the ground, trees and clutter; build the truth."""
    rng = np.random.default_rng([seed, 1])  # point stream, apart from the design stream
    x0, y0, x1, y1 = bounds
    footprints = [b.footprint() for b in buildings]
    blocked = shapely.union_all(footprints) if footprints else None
    gframe = ground.frame()
    to_uv = lambda p: gframe.to_2d(ground.at(p))  # noqa: E731  (ground xy -> ground uv)
    ground_uv = Polygon(to_uv(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])),
                        [to_uv(np.asarray(f.exterior.coords)[:-1]) for f in footprints])
    # (object_id, part name, surface, frame, polygon_uv, pattern)
    specs = [(-1, "ground", "ground", gframe, ground_uv, "horizontal")]
    for b in buildings:
        for part, face, poly in b.exterior_faces():
            specs.append((b.object_id, part.name, face.surface, face.frame, poly,
                          "uniform" if face.surface == "facade" else "horizontal"))
    facade = np.array([s[2] == "facade" for s in specs])
    density = rng_design.uniform(*density_range, len(specs))
    density[facade] = rng_design.choice(FACADE_DENSITIES_PER_M2, int(facade.sum()))
    idx = np.flatnonzero(facade)
    if len(idx) >= 2 and not (density[idx] <= 0.5).any():
        density[idx[0]] = 0.5
    if len(idx) >= 2 and not (density[idx] >= 2.0).any():
        density[idx[-1]] = 2.0
    sigma = rng_design.uniform(*NOISE_SIGMA_RANGE_M, len(specs))

    chunks, ids, classes, facets = [], [], [], []
    for fid, (oid, part, surface, frame, poly, pattern) in enumerate(specs):
        pts = sample_planar_polygon(rng, poly, frame, float(density[fid]), float(sigma[fid]),
                                    pattern)
        if surface == "ground" and blocked is not None:  # in-plane noise must not enter
            pts = pts[~shapely.contains_xy(blocked, pts[:, 0], pts[:, 1])]
        chunks.append(pts)
        ids.append(np.full(len(pts), fid, np.int32))
        cls = LAS_CLASS_GROUND if surface == "ground" else LAS_CLASS_BUILDING
        classes.append(np.full(len(pts), cls, np.uint8))
        facets.append({
            "facet_id": fid, "object_id": oid, "part": part, "surface": surface,
            "normal": [float(c) for c in frame.normal], "offset_m": float(frame.offset_m),
            "polygon": _ring(frame.to_3d(np.asarray(poly.exterior.coords)[:-1])),
            "holes": [_ring(frame.to_3d(np.asarray(r.coords)[:-1])) for r in poly.interiors],
            "area_m2": round(float(poly.area), 4), "n_points": len(pts),
            "point_density_per_m2": float(density[fid]), "noise_sigma_m": float(sigma[fid]),
        })
    extra = [(_trees(rng, *trees, ground, 15.0), LAS_CLASS_HIGH_VEGETATION),
             (_clutter(rng, bounds, blocked, n_cars, n_scatter, ground), LAS_CLASS_UNCLASSIFIED)]
    for pts, cls in extra:
        chunks.append(pts)
        ids.append(np.full(len(pts), NO_FACET, np.int32))
        classes.append(np.full(len(pts), cls, np.uint8))
    xyz, tid, cls = np.concatenate(chunks), np.concatenate(ids), np.concatenate(classes)
    del chunks
    # Scan-line order: rows 0.5 m apart, alternating direction, ties kept stable.
    row = np.floor((xyz[:, 1] - y0) / SCAN_LINE_SPACING_M).astype(np.int64)
    order = np.lexsort((np.where(row % 2 == 0, xyz[:, 0], -xyz[:, 0]), row))
    objects = [{
        "object_id": b.object_id, "name": b.name, "kind": b.kind,
        "footprint": _ring(np.asarray(f.exterior.coords)[:-1]),
        "parts": [{"name": p.name, "footprint": _ring(p.footprint)} for p in b.parts],
    } for b, f in zip(buildings, footprints)]
    truth = {
        "crs": RD_NAP_CRS, "seed": int(seed), "bounds_m": [float(v) for v in bounds],
        "las_truth_dimension": TRUTH_DIMENSION,
        "classes": {"1": "clutter (unclassified)", "2": "ground", "5": "tree", "6": "building"},
        "noise": "per facet: Gaussian, sigma noise_sigma_m along the normal and 0.3 sigma "
                 "in-plane, truncated at 4 sigma",
        "objects": objects, "facets": facets,
    }
    return Scene(xyz[order], cls[order], tid[order], truth, tuple(buildings))


def _place_trees(rng: np.random.Generator, bounds: Sequence[float], blocked: Any,
                 count: int, max_tries: int = 2000) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tree centres (T, 2) m, crown radii (T,) m and top heights (T,) m, clear of
    ``blocked`` and of each other."""
    x0, y0, x1, y1 = bounds
    centres, radii = [], []
    for _ in range(max_tries):
        if len(centres) == count:
            break
        c = rng.random(2) * [x1 - x0 - 8, y1 - y0 - 8] + [x0 + 4, y0 + 4]
        r = rng.uniform(1.8, 3.2)
        if blocked is not None and shapely.distance(blocked, shapely.Point(c)) < r + 1.0:
            continue
        if any(np.hypot(*(c - q)) < r + s + 1.0 for q, s in zip(centres, radii)):
            continue
        centres.append(c)
        radii.append(r)
    tops = rng.uniform(4.0, 8.0, len(centres))
    return np.array(centres).reshape(-1, 2), np.array(radii), tops


def build_scene(seed: int = DEFAULT_SEED) -> Scene:
    """The Delft-like sample block (about 160 m x 160 m in EPSG:7415).

    A church (nave 45 m x 18 m, eaves 14 m, ridge 24 m; tower 11 m x 11 m, walls 38 m,
    pyramid to 55 m), a row of four detached gabled houses, two houses rotated 30°, a
    flat-roofed block 30 m x 15 m x 12 m, nine trees and street clutter on a gently
    sloping ground (NAP 0.3 m to 0.8 m).

    Parameters
    ----------
    seed : int
        Seed of every random choice (densities, noise, tree placement, points).

    Returns
    -------
    Scene

    Examples
    --------
    >>> scene = build_scene()
    >>> sorted({o["kind"] for o in scene.truth["objects"]})
    ['block', 'church', 'house']
    """
    ground = GroundPlane((DELFT_BOUNDS_M[0], DELFT_BOUNDS_M[1]), 0.30, 0.0020, 0.0011)
    base = lambda x, y: float(ground.z(x, y))  # noqa: E731
    buildings = [church(0, "Oude Kerk-like church", (84462.5, 447449.0), 0.0, ground)]
    row_heights = [(6.0, 10.0), (6.4, 10.6), (5.7, 9.5), (6.2, 10.3)]
    for k, (eaves, ridge) in enumerate(row_heights):
        c = (84418.5 + 9.0 * k, 447385.0)
        buildings.append(Building(len(buildings), f"row house {k + 1}", "house", (
            gabled_house("house", c, 10.0, 7.0, eaves, ridge, math.pi / 2, base(*c), ground),)))
    for k, (c, size, h, az) in enumerate([((84518.0, 447388.0), (10.0, 7.0), (6.0, 10.0), 30.0),
                                          ((84538.0, 447408.0), (11.0, 8.0), (6.5, 11.0), 120.0)]):
        buildings.append(Building(len(buildings), f"rotated house {k + 1}", "house", (
            gabled_house("house", c, *size, *h, math.radians(az), base(*c), ground),)))
    c = (84520.0, 447475.0)
    buildings.append(Building(len(buildings), "flat block", "block", (
        flat_block("block", c, 30.0, 15.0, 12.0, 0.0, base(*c), ground),)))
    rng_design = np.random.default_rng([seed, 0])
    blocked = shapely.union_all([b.footprint() for b in buildings])
    trees = _place_trees(rng_design, DELFT_BOUNDS_M, blocked, 9)
    return _assemble(buildings, ground, DELFT_BOUNDS_M, seed, ROOF_DENSITY_RANGE_PER_M2,
                     trees, 12, 300, rng_design)


def urban_tile(size_m: float = 1000.0, seed: int = DEFAULT_SEED, density_per_m2: float = 15.0,
               origin: tuple[float, float] = (84000.0, 446000.0)) -> Scene:
    """A square synthetic city tile for benchmarks: city blocks on a street grid.

    Blocks are 70 m x 70 m with 14 m streets; each holds a ring of detached gabled houses,
    two or three flat blocks, or (rarely) a church, plus courtyard trees.  About 20
    million points per km² at 15 points/m².

    Parameters
    ----------
    size_m : float
        Tile side, metres.
    seed : int
    density_per_m2 : float
        Mean roof/ground design density, points per m²; each facet gets ±15 %.
    origin : (2,) float
        South-west corner, metres (RD New).

    Returns
    -------
    Scene

    Examples
    --------
    >>> tile = urban_tile(size_m=100.0)
    >>> sorted({o["kind"] for o in tile.truth["objects"]})
    ['house']
    """
    if not size_m > 0 or not density_per_m2 > 0:
        raise ValueError(f"urban_tile: size_m and density_per_m2 must be > 0, got "
                         f"{size_m!r} and {density_per_m2!r}")
    x0, y0 = origin
    bounds = (x0, y0, x0 + size_m, y0 + size_m)
    ground = GroundPlane(origin, 0.3, 0.0003, -0.0002)
    rng_design = np.random.default_rng([seed, 0])
    block_m, street_m = 70.0, 14.0
    period = block_m + street_m
    n_blocks = max(1, int((size_m - street_m) // period))
    margin = (size_m - n_blocks * period + street_m) / 2
    buildings: list[Building] = []
    tree_parts = []

    def add(kind: str, name: str, part: Part) -> None:
        buildings.append(Building(len(buildings), name, kind, (part,)))

    for bi in range(n_blocks):
        for bj in range(n_blocks):
            bx, by = x0 + margin + bi * period, y0 + margin + bj * period
            first = len(buildings)
            kind = rng_design.choice(["houses", "flats", "church"], p=[0.6, 0.33, 0.07])
            if kind == "church":
                c = (bx + block_m / 2 + 3.0, by + block_m / 2)
                b = church(len(buildings), f"church {bi}-{bj}", c, 0.0, ground)
                buildings.append(b)
            elif kind == "flats":
                for k, side in enumerate((0, 1)):
                    w, ln, h = (rng_design.uniform(12, 16), rng_design.uniform(40, 60),
                                rng_design.uniform(9, 30))
                    cy = by + 4 + w / 2 if side == 0 else by + block_m - 4 - w / 2
                    c = (bx + block_m / 2, cy)
                    add("block", f"flats {bi}-{bj}-{k}", flat_block(
                        "block", c, ln, w, h, 0.0, float(ground.z(*c)), ground))
                if rng_design.random() < 0.5:
                    c = (bx + block_m / 2, by + block_m / 2)
                    add("block", f"flats {bi}-{bj}-2", flat_block(
                        "block", c, 20.0, 12.0, rng_design.uniform(6, 15), math.pi / 2,
                        float(ground.z(*c)), ground))
            else:
                setback, depth, width, gap = 3.0, 10.0, 7.0, 2.0
                for side in range(4):  # south, east, north, west rows (gables to the street)
                    ang = side * math.pi / 2
                    a = np.array([math.cos(ang), math.sin(ang)])  # along the street
                    inward = np.array([-a[1], a[0]])
                    start = setback + depth + gap if side % 2 == 0 else setback
                    span = block_m - 2 * start
                    n = int((span + gap) // (width + gap))
                    lead = start + (span - n * (width + gap) + gap) / 2 + width / 2
                    corner = np.array([bx, by]) + {0: [0, 0], 1: [block_m, 0],
                                                   2: [block_m, block_m], 3: [0, block_m]}[side]
                    for k in range(n):
                        c = corner + a * (lead + k * (width + gap)) + inward * (setback + depth / 2)
                        eaves = rng_design.uniform(5.5, 7.0)
                        add("house", f"house {bi}-{bj}-{side}-{k}", gabled_house(
                            "house", c, depth, width, eaves, eaves + rng_design.uniform(3.0, 5.0),
                            ang + math.pi / 2, float(ground.z(*c)), ground))
            blocked = shapely.union_all([b.footprint() for b in buildings[first:]])
            tree_parts.append(_place_trees(rng_design, (bx, by, bx + block_m, by + block_m),
                                           blocked, int(rng_design.integers(2, 6)), 200))
    trees = tuple(np.concatenate([t[i] for t in tree_parts]) for i in range(3))
    lo, hi = 0.85 * density_per_m2, 1.15 * density_per_m2
    n_cars = int(3 * n_blocks * n_blocks)
    return _assemble(buildings, ground, bounds, seed, (lo, hi), trees, n_cars,
                     int(size_m * size_m / 100), rng_design)


# --------------------------------------------------------------------------- files


@dataclass(frozen=True)
class ScenePaths:
    """Files written by :func:`write_scene`."""

    lidar: Path
    truth: Path


def write_laz(scene: Scene, path: str | Path) -> Path:
    """Write the points of ``scene`` as LAZ: LAS 1.4, point format 6, 1 mm scale, offsets
    at the floor of the minimum, an EPSG:7415 WKT CRS record and the extra-bytes dimension
    ``truth_facet`` (int32).  The bytes are deterministic for a given scene.

    Parameters
    ----------
    scene : Scene
    path : str or Path
        Output file (parent folders are created), usually ``*.laz``.

    Returns
    -------
    Path
        ``path``.
    """
    import laspy
    import pyproj

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    n = len(scene.xyz)
    header = laspy.LasHeader(point_format=6, version="1.4")
    header.scales = np.array([0.001, 0.001, 0.001])
    header.offsets = np.floor(scene.xyz.min(axis=0)) if n else np.zeros(3)
    header.add_crs(pyproj.CRS(RD_NAP_CRS))
    header.add_extra_dim(laspy.ExtraBytesParams(
        name=TRUTH_DIMENSION, type=np.int32, description="truth facet id, -1 none"))
    header.system_identifier = "pcassoc synthetic"
    header.generating_software = "pcassoc samples/make_delft.py"
    header.creation_date = date(2018, 6, 11)  # fixed, so that the bytes are reproducible
    las = laspy.LasData(header)
    las.x, las.y, las.z = scene.xyz[:, 0], scene.xyz[:, 1], scene.xyz[:, 2]
    las.classification = scene.classification
    las.return_number = np.ones(n, np.uint8)
    las.number_of_returns = np.ones(n, np.uint8)
    las.gps_time = 3.0e8 + np.arange(n) * 2e-6  # one pulse every 2 µs, in scan order
    las[TRUTH_DIMENSION] = scene.truth_facet
    las.write(path, laz_backend=laspy.LazBackend.Lazrs)
    return path


def write_scene(scene: Scene, outdir: str | Path, stem: str = "delft") -> ScenePaths:
    """Write ``<stem>_lidar.laz`` (see :func:`write_laz`) and ``truth.json`` into
    ``outdir``; both are byte-for-byte deterministic for a given scene.

    Returns
    -------
    ScenePaths
    """
    out = Path(outdir)
    lidar = write_laz(scene, out / f"{stem}_lidar.laz")
    truth = out / "truth.json"
    truth.write_text(json.dumps(scene.truth, indent=1) + "\n")
    return ScenePaths(lidar, truth)


def read_scene(lidar: str | Path, truth: str | Path) -> Scene:
    """Read a scene written by :func:`write_scene` (coordinates quantised to 1 mm)."""
    import laspy

    las = laspy.read(lidar)
    xyz = np.column_stack([las.x, las.y, las.z]).astype(np.float64)
    return Scene(xyz, np.asarray(las.classification, np.uint8),
                 np.asarray(las[TRUTH_DIMENSION], np.int32), json.loads(Path(truth).read_text()))


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``python samples/make_delft.py OUTDIR [--seed N]``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("outdir", type=Path, help="folder for delft_lidar.laz and truth.json")
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED)
    args = parser.parse_args(argv)
    scene = build_scene(args.seed)
    paths = write_scene(scene, args.outdir)
    facets = scene.truth["facets"]
    counts = {s: sum(f["surface"] == s for f in facets) for s in ("roof", "facade", "ground")}
    print(f"{len(scene.xyz)} points, {len(scene.truth['objects'])} objects, facets {counts}; "
          f"wrote {paths.lidar} ({paths.lidar.stat().st_size / 1e6:.2f} MB) and {paths.truth}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
