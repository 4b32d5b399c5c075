"""Write :class:`~pcassoc.types.Facets` as CSV, RFC 7946 GeoJSON and binary PLY.

Four files, each written atomically (see :mod:`pcassoc.export.atomic`):

``facets.csv``
    One row per facet, in order, with header
    ``facet_id,object_id,surface,nx,ny,nz,d,cx,cy,cz,area_m2,n_points,rmse_m,reconstructed``.
    ``surface`` is the label (``roof``, ``facade``, ``ground``, ``other``); ``d`` is the
    plane offset (``n · x + d = 0`` in the source CRS, metres); ``reconstructed`` is
    ``0`` or ``1`` (an integer, so every CSV reader, NumPy and spreadsheet parses it the
    same way).  Normals carry 12 decimals and ``d``, the centroid, area and RMSE 6: the
    plane offset is measured from the CRS origin, often millions of metres away, so a
    normal rounded to 1e-8 would already move the plane by centimetres at the facet.
``facets.geojson``
    An RFC 7946 FeatureCollection (WGS84 lon/lat, no ``crs`` member), one Feature per
    facet whose geometry is the facet outline; see :func:`write_facets_geojson` for how
    vertical facades and heights are written.
``facet_points.ply``
    Binary little-endian PLY of the member points with per-vertex facet id, object id,
    surface code, reconstructed flag and the six distinct covariance entries.
``facets.ply``
    Binary little-endian PLY of the facet outlines in the source CRS (double
    coordinates): each facet's outline ring as consecutive vertices, in ring order, and
    its polygon triangulated into faces carrying the facet id, object id and surface
    code; see :func:`write_facets_ply`.  Opens as a triangle mesh in CloudCompare,
    MeshLab, open3d and trimesh; the rings are what :mod:`pcassoc.plot.scene` reads back.
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyproj

from ..constants import Surface
from ..errors import CrsError, InputError
from ..facets.triangulation import outline_triangles
from ..formats.geojson import feature_collection_text, rounded_positions
from ..formats.ply import PlyElement, write_ply
from ..types import Facets
from .atomic import atomic_path
from .facets_columns import (
    LINESTRING,
    NO_GEOMETRY,
    POINT,
    POLYGON,
    FacetGeometry,
    csv_chunks,
    feature_chunks,
)
from .formats import height_members, vertical_datum_name, wgs84_positions, write_text_chunks

__all__ = [
    "CSV_COLUMNS",
    "FACETS_CSV",
    "FACETS_GEOJSON",
    "FACETS_PLY",
    "FACETS_PLY_FACE_DTYPE",
    "FACETS_PLY_VERTEX_DTYPE",
    "FACET_POINTS_PLY",
    "PLY_VERTEX_DTYPE",
    "vertical_datum_name",
    "write_facets",
    "write_facets_csv",
    "write_facets_geojson",
    "write_facets_ply",
    "write_facet_points_ply",
]

logger = logging.getLogger(__name__)

#: File names written by :func:`write_facets`.
FACETS_CSV = "facets.csv"
FACETS_GEOJSON = "facets.geojson"
FACET_POINTS_PLY = "facet_points.ply"
FACETS_PLY = "facets.ply"

#: Columns of ``facets.csv`` (also the first properties of each GeoJSON Feature).
CSV_COLUMNS = (
    "facet_id", "object_id", "surface", "nx", "ny", "nz", "d", "cx", "cy", "cz",
    "area_m2", "n_points", "rmse_m", "reconstructed",
)

#: Decimals per CSV/GeoJSON property: normals to 1e-12 (see the module docstring),
#: metric values to 1e-6 m (finer than any LiDAR point; coordinates need 1e-4 m).
_DECIMALS = {"nx": 12, "ny": 12, "nz": 12, "d": 6, "cx": 6, "cy": 6, "cz": 6,
             "area_m2": 6, "rmse_m": 6, "z_min_m": 6, "z_max_m": 6}
#: A 2-D ring whose mean width (area / extent) is below this is a line, not a polygon:
#: a vertical facade seen from above.  1 cm is ten times the 1e-8 degree rounding, so a
#: ring kept as a Polygon cannot turn self-intersecting by rounding.
_MIN_POLYGON_WIDTH_M = 0.01

#: One PLY vertex: packed little-endian, in the order of the PLY header.
PLY_VERTEX_DTYPE = np.dtype([
    ("x", "<f8"), ("y", "<f8"), ("z", "<f8"),
    ("facet_id", "<i4"), ("object_id", "<i4"),
    ("surface", "u1"), ("reconstructed", "u1"),
    ("cxx", "<f8"), ("cxy", "<f8"), ("cxz", "<f8"),
    ("cyy", "<f8"), ("cyz", "<f8"), ("czz", "<f8"),
])
#: One ``facets.ply`` vertex: an outline corner, the row of its facet and the facet's ids
#: (so a facet whose outline is too short for a face keeps them).
FACETS_PLY_VERTEX_DTYPE = np.dtype([("x", "<f8"), ("y", "<f8"), ("z", "<f8"),
                                    ("facet_row", "<i4"), ("facet_id", "<i4"),
                                    ("object_id", "<i4"), ("surface", "u1")])
#: One ``facets.ply`` face: a triangle of a facet's polygon, with the facet's ids.
FACETS_PLY_FACE_DTYPE = np.dtype([
    ("n", "u1"), ("vertex_indices", "<i4", (3,)),
    ("facet_id", "<i4"), ("object_id", "<i4"), ("surface", "u1"),
])


# --------------------------------------------------------------------------- helpers


def _columns(facets: Facets) -> dict[str, np.ndarray]:
    """The CSV columns as arrays (before formatting)."""
    return {
        "facet_id": facets.facet_id.astype(np.int64),
        "object_id": facets.object_id.astype(np.int64),
        "surface": facets.surface_labels(),
        "nx": facets.normal[:, 0],
        "ny": facets.normal[:, 1],
        "nz": facets.normal[:, 2],
        "d": facets.offset_m,
        "cx": facets.centroid[:, 0],
        "cy": facets.centroid[:, 1],
        "cz": facets.centroid[:, 2],
        "area_m2": facets.area_m2,
        "n_points": facets.n_points.astype(np.int64),
        "rmse_m": facets.rmse_m,
        "reconstructed": facets.reconstructed.astype(bool).astype(np.int64),
    }


def _check_surface_codes(facets: Facets) -> None:
    known = {int(s) for s in Surface}
    bad = sorted(set(np.unique(facets.surface).tolist()) - known)
    if bad:
        raise InputError(
            f"Facets.surface: unknown surface code(s) {bad}; expected one of "
            + ", ".join(f"{int(s)} ({s.label})" for s in Surface)
        )


def _require_crs(facets: Facets) -> pyproj.CRS:
    if facets.crs is None:
        raise CrsError(
            "Facets.crs is None: GeoJSON (RFC 7946) needs a CRS to express the facet "
            "outlines in WGS84 lon/lat — give the facets the CRS of the LiDAR tiles "
            "(e.g. EPSG:7415 for AHN)"
        )
    return facets.crs


def _closed(ring: np.ndarray) -> np.ndarray:
    """``ring`` with its first vertex repeated at the end (unless already closed)."""
    if len(ring) and not np.array_equal(ring[0], ring[-1]):
        return np.concatenate([ring, ring[:1]])
    return ring


def _signed_area(ring_xy: np.ndarray) -> float:
    """Shoelace signed area of a closed 2-D ring; > 0 when counter-clockwise."""
    x, y = ring_xy[:, 0], ring_xy[:, 1]
    # Relative to the first vertex: avoids cancellation with large projected coordinates.
    x = x - x[0]
    y = y - y[0]
    return 0.5 * float(np.sum(x[:-1] * y[1:] - x[1:] * y[:-1]))


def _is_degenerate(outline_xy: np.ndarray) -> bool:
    """True when the outline, seen from above, is too thin to be a polygon: fewer than
    three distinct corners, or a mean width (area / extent) below 1 cm."""
    if len(outline_xy) < 3:
        return True
    # two distinct corners (or one) span no area: the shoelace sum is exactly 0 then
    extent = float(np.linalg.norm(outline_xy.max(axis=0) - outline_xy.min(axis=0)))
    if extent == 0.0:
        return True
    return abs(_signed_area(_closed(outline_xy))) / extent < _MIN_POLYGON_WIDTH_M


# --------------------------------------------------------------------------- content


def _csv_chunks(facets: Facets) -> Iterator[bytes]:
    _check_surface_codes(facets)
    return csv_chunks(_columns(facets), _DECIMALS)


@dataclass(frozen=True)
class _GeoJSONInput:
    """What facets.geojson needs, transformed and checked before any text is written."""

    members: dict[str, str | None]  # the collection's foreign members (height_members)
    geometry: FacetGeometry
    z_range: np.ndarray             # (M, 2) outline (or member point) heights, source datum


def _geometry_plan(outlines: list[np.ndarray], positions: np.ndarray) -> FacetGeometry:
    """Each outline's GeoJSON geometry: a Point for one corner; else its ring closed on
    the source vertices (in 2-D a facade's first and last corners coincide), a LineString
    when the ring is a sliver seen from above (a vertical facade: a zero-area Polygon is
    invalid for OGC/GEOS, and QGIS processing stops on invalid geometries by default), a
    Polygon counter-clockwise in lon/lat otherwise (RFC 7946 §3.1.6)."""
    kind = np.full(len(outlines), NO_GEOMETRY, dtype=np.intp)
    rings, start = [], 0
    for row, outline in enumerate(outlines):
        n = len(outline)
        ring = np.arange(start, start + n)
        if n == 1:
            kind[row] = POINT
        elif n > 1:
            if not np.array_equal(outline[0], outline[-1]):
                ring = np.append(ring, start)
            if _is_degenerate(outline[:, :2]):
                kind[row] = LINESTRING
            else:
                kind[row] = POLYGON
                if _signed_area(positions[ring, :2]) < 0:
                    ring = ring[::-1]
        rings.append(ring)
        start += n
    counts = np.array([len(r) for r in rings], dtype=np.int64)
    vertices = np.concatenate(rings) if counts.sum() else np.zeros(0, dtype=np.intp)
    return FacetGeometry(kind, vertices, counts, positions)


def _z_ranges(facets: Facets, counts: np.ndarray, z: np.ndarray) -> np.ndarray:
    """(M, 2) min and max height of each facet's outline (``counts`` corners each, their
    heights ``z`` facet by facet), or of its member points when it has no outline (NaN
    when it has neither); metres in the source datum."""
    out = np.full((len(counts), 2), np.nan)
    members = np.bincount(facets.point_facet, minlength=len(counts))
    order = np.argsort(facets.point_facet, kind="stable")
    for rows, sizes, values in ((counts > 0, counts, z),
                                ((counts == 0) & (members > 0), members,
                                 facets.point_xyz[order, 2])):
        rows = np.flatnonzero(rows)
        if not len(rows):
            continue
        starts = np.cumsum(sizes) - sizes
        # reduceat over [start, end) pairs (every other result), a sentinel past the end
        bounds = np.column_stack([starts[rows], starts[rows] + sizes[rows]]).ravel()
        padded = np.append(values, 0.0)
        out[rows, 0] = np.minimum.reduceat(padded, bounds)[::2]
        out[rows, 1] = np.maximum.reduceat(padded, bounds)[::2]
    return out


def _geojson_input(facets: Facets) -> _GeoJSONInput:
    """The positions, geometries and heights of facets.geojson (CrsError and InputError
    raised here, before any file is written)."""
    crs = _require_crs(facets)
    _check_surface_codes(facets)
    outlines = [np.asarray(o, dtype=np.float64).reshape(-1, 3) for o in facets.outline]
    counts = np.array([len(o) for o in outlines], dtype=np.int64)
    vertices = np.concatenate(outlines) if counts.sum() else np.zeros((0, 3))
    lonlat, height, bad = wgs84_positions(vertices, crs)
    if bad.any():
        row = int(np.searchsorted(np.cumsum(counts), np.flatnonzero(bad)[0], side="right"))
        raise CrsError(
            f"facet {int(facets.facet_id[row])}: outline vertex {vertices[bad][0].tolist()} "
            f"could not be transformed from {crs.name!r} to WGS84 (outside the CRS's "
            "area of use, or a wrong CRS?)"
        )
    members = height_members(crs, height is not None)
    if height is None:
        logger.info(
            "GeoJSON without heights: no accurate offline route from %s to WGS84 ellipsoidal "
            "heights; z_min_m/z_max_m keep the source datum", members["height_datum"],
        )
    geometry = _geometry_plan(outlines, rounded_positions(lonlat, height))
    return _GeoJSONInput(members, geometry, _z_ranges(facets, counts, vertices[:, 2]))


def _geojson_chunks(facets: Facets, prepared: _GeoJSONInput) -> Iterator[str | bytes]:
    """facets.geojson: the collection's members, the Features
    :data:`~pcassoc.export.facets_columns.ROWS_PER_CHUNK` at a time, the closing brackets
    (the same bytes as one ``json.dumps`` of the whole collection)."""
    features = feature_chunks(_columns(facets), _DECIMALS, prepared.z_range,
                              str(prepared.members["height_datum"]), prepared.geometry)
    return feature_collection_text(prepared.members, features)


def _check_int32_ids(facets: Facets) -> None:
    _check_surface_codes(facets)
    for name in ("facet_id", "object_id"):
        values = getattr(facets, name)
        if len(values) and (values.min() < np.iinfo(np.int32).min
                            or values.max() > np.iinfo(np.int32).max):
            raise InputError(
                f"Facets.{name}: values must fit a 32-bit PLY 'int', got the range "
                f"{values.min()} … {values.max()}"
            )


def _ply_vertices(facets: Facets) -> np.ndarray:
    _check_int32_ids(facets)
    rows = facets.point_facet
    cov = facets.point_cov
    vertices = np.empty(len(facets.point_xyz), dtype=PLY_VERTEX_DTYPE)
    vertices["x"], vertices["y"], vertices["z"] = facets.point_xyz.T
    vertices["facet_id"] = facets.facet_id[rows]
    vertices["object_id"] = facets.object_id[rows]
    vertices["surface"] = facets.surface[rows]
    vertices["reconstructed"] = facets.reconstructed[rows].astype(bool)
    for name, (i, j) in {"cxx": (0, 0), "cxy": (0, 1), "cxz": (0, 2),
                         "cyy": (1, 1), "cyz": (1, 2), "czz": (2, 2)}.items():
        vertices[name] = cov[:, i, j]
    return vertices


def _outline_mesh(facets: Facets) -> tuple[np.ndarray, np.ndarray]:
    """``facets.ply`` vertex and face records (the triangulation of
    :func:`pcassoc.facets.triangulation.outline_triangles`)."""
    _check_int32_ids(facets)
    mesh = outline_triangles(facets)
    if len(mesh.vertices) > np.iinfo(np.int32).max:
        raise InputError(f"{len(mesh.vertices)} outline corners exceed the 32-bit vertex "
                         "indices of facets.ply")
    vertices = np.empty(len(mesh.vertices), dtype=FACETS_PLY_VERTEX_DTYPE)
    vertices["x"], vertices["y"], vertices["z"] = mesh.vertices.T
    vertices["facet_row"] = mesh.vertex_facet
    for name in ("facet_id", "object_id", "surface"):
        vertices[name] = getattr(facets, name)[mesh.vertex_facet]
    faces = np.empty(len(mesh.triangles), dtype=FACETS_PLY_FACE_DTYPE)
    faces["n"] = 3
    faces["vertex_indices"] = mesh.triangles
    for name in ("facet_id", "object_id", "surface"):
        faces[name] = getattr(facets, name)[mesh.triangle_facet]
    return vertices, faces


def _write_outline_ply(facets: Facets, mesh: tuple[np.ndarray, np.ndarray], path: Path) -> None:
    vertices, faces = mesh
    write_ply(
        path,
        ["pcassoc facet outlines: each facet's ring as consecutive vertices (facet_row = "
         "its row in facets.csv, ring order counter-clockwise seen from the normal side, "
         "first corner not repeated) and its polygon as triangles",
         "surface codes: " + " ".join(f"{int(s)}={s.label}" for s in Surface)],
        [PlyElement.of("vertex", vertices), PlyElement.of("face", faces)],
        facets.crs,
    )


def _write_ply(facets: Facets, path: Path) -> None:
    # Written with NumPy rather than open3d: open3d's PLY writer only knows x/y/z, normals
    # and colours and cannot store custom per-vertex properties (ids, covariances).
    vertices = _ply_vertices(facets)
    write_ply(
        path,
        ["pcassoc facet member points",
         "surface codes: " + " ".join(f"{int(s)}={s.label}" for s in Surface),
         "reconstructed: 1 = facade built from roof outlines, 0 = scanned"],
        [PlyElement.of("vertex", vertices)],
        facets.crs,
    )


# --------------------------------------------------------------------------- public


def write_facets_csv(facets: Facets, path: str | os.PathLike[str]) -> Path:
    """Write the facet table as CSV, atomically.

    Parameters
    ----------
    facets : Facets
        M facets; coordinates in ``facets.crs`` (may be ``None`` for the CSV).
    path : path-like
        Target file; its folder must exist.

    Returns
    -------
    pathlib.Path
        ``path``.  One header line plus M rows (header only when M = 0); columns as in
        :data:`CSV_COLUMNS`, ``reconstructed`` as 0/1, ``surface`` as its label.
    """
    final = Path(path)
    with atomic_path(final) as tmp:
        write_text_chunks(_csv_chunks(facets), tmp)
    return final


def write_facets_geojson(facets: Facets, path: str | os.PathLike[str]) -> Path:
    """Write the facet outlines as an RFC 7946 GeoJSON FeatureCollection, atomically.

    Each Feature has ``id`` = facet id, the CSV columns plus ``z_min_m`` / ``z_max_m``
    (outline height range in the source CRS's vertical datum) and ``height_datum`` (the
    name of that datum) as properties.  Non-finite numbers become ``null``.

    Geometry
        The outline as a Polygon, exterior ring closed and counter-clockwise in lon/lat
        (RFC 7946 right-hand rule).  An outline that is a sliver thinner than 1 cm when
        seen from above — a vertical facade — is written as a closed LineString of the
        same positions instead: a zero-area Polygon is invalid (OGC/GEOS) and makes QGIS
        processing tools stop, whereas the LineString draws as the facade's trace on the
        map.  QGIS lists such a file as two sub-layers (polygons and lines).
    Positions
        ``[lon, lat, h]`` with ``h`` the WGS84 ellipsoidal height (m) when
        :func:`~pcassoc.geodesy.crs.to_wgs84` can transform heights accurately offline,
        otherwise ``[lon, lat]`` only (e.g. NAP without the geoid grid, or a 2-D CRS)
        — never a height silently tens of metres off.  Lon/lat rounded to 1e-8 degree,
        heights to 1e-4 m.  The foreign members ``coordinate_height`` (what the third
        coordinate is, or ``null``) and ``height_datum`` say which case applies.  There is
        no ``crs`` member: RFC 7946 fixes WGS84.

    Raises
    ------
    CrsError
        When ``facets.crs`` is None, or an outline cannot be transformed to WGS84.
    """
    prepared = _geojson_input(facets)
    final = Path(path)
    with atomic_path(final) as tmp:
        write_text_chunks(_geojson_chunks(facets, prepared), tmp)
    return final


def write_facet_points_ply(facets: Facets, path: str | os.PathLike[str]) -> Path:
    """Write the member points as a binary little-endian PLY, atomically.

    One vertex per member point with properties (in this order) ``x y z`` (double,
    ``facets.crs`` metres), ``facet_id object_id`` (int), ``surface`` (uchar,
    :class:`~pcassoc.constants.Surface` code), ``reconstructed`` (uchar 0/1) and the
    covariance ``cxx cxy cxz cyy cyz czz`` (double, m²).  The header carries the CRS as a
    comment.  open3d's ``read_point_cloud`` reads the coordinates, trimesh's ``load``
    gives a PointCloud; ``np.fromfile`` with :data:`PLY_VERTEX_DTYPE` after the header
    reads everything.

    Raises
    ------
    InputError
        When a facet or object id does not fit a 32-bit integer.
    """
    final = Path(path)
    with atomic_path(final) as tmp:
        _write_ply(facets, tmp)
    return final


def write_facets_ply(facets: Facets, path: str | os.PathLike[str]) -> Path:
    """Write the facet outlines as a binary little-endian PLY mesh, atomically.

    ``element vertex``: the corners of every facet's outline ring, facet after facet and
    in ring order (counter-clockwise seen from the normal side, first corner not
    repeated), with ``x y z`` (double, metres in ``facets.crs``), ``facet_row`` (int,
    the facet's row in ``facets.csv``) and the facet's ``facet_id object_id`` (int) and
    ``surface`` (uchar).  ``element face``: the triangles covering each
    outline polygon (``vertex_indices``, a list of 3 ints, counter-clockwise seen from
    the normal side), each with its facet's ``facet_id object_id`` (int) and ``surface``
    (uchar :class:`~pcassoc.constants.Surface` code).  The header comments give the CRS
    and the codes.

    Triangles rather than polygon faces: readers differ on polygons (trimesh and open3d
    triangulate them each their own way, some viewers drop them), while every PLY reader
    reads triangles.  The rings stay exact: facet ``r``'s vertices are the rows whose
    ``facet_row`` is ``r``, in order.  A facet whose outline has fewer than 3 corners has
    vertices but no face.  open3d's ``read_triangle_mesh`` and trimesh's ``load`` read
    it as a mesh with double coordinates; ``np.frombuffer`` with
    :data:`FACETS_PLY_VERTEX_DTYPE` and :data:`FACETS_PLY_FACE_DTYPE` reads it all.

    Raises
    ------
    InputError
        When a facet or object id does not fit 32 bits, or a surface code is unknown.
    """
    mesh = _outline_mesh(facets)
    final = Path(path)
    with atomic_path(final) as tmp:
        _write_outline_ply(facets, mesh, tmp)
    return final


def write_facets(facets: Facets, out_dir: str | os.PathLike[str]) -> dict[str, Path]:
    """Write ``facets.csv``, ``facets.geojson``, ``facet_points.ply`` and ``facets.ply``
    into ``out_dir``.

    All content is produced before anything is renamed into place, so a failure (e.g. a
    :class:`~pcassoc.errors.CrsError` because ``facets.crs`` is None, or a full disk)
    leaves ``out_dir`` as it was: no new, partial or temporary files.  Each file is
    replaced atomically; the four renames are not one transaction, so a crash between
    them can leave a new file beside older ones (never a partial file).

    Parameters
    ----------
    facets : Facets
    out_dir : path-like
        Output folder, created when missing.

    Returns
    -------
    dict
        ``{"csv": path, "geojson": path, "ply": path, "outlines": path}`` (``ply`` the
        member points, ``outlines`` the outline mesh ``facets.ply``).

    Examples
    --------
    >>> import tempfile
    >>> e, i = np.zeros(0), np.zeros(0, dtype=np.int64)
    >>> empty = Facets(i, i, np.zeros(0, np.uint8), np.zeros((0, 3)), e, np.zeros((0, 3)),
    ...                e, i, e, np.zeros(0, bool), (), np.zeros((0, 3)), i,
    ...                np.zeros((0, 3, 3)), i, pyproj.CRS("EPSG:7415"))
    >>> paths = write_facets(empty, tempfile.mkdtemp())
    >>> sorted(paths)
    ['csv', 'geojson', 'outlines', 'ply']
    >>> paths["csv"].read_text().split(",")[:3]
    ['facet_id', 'object_id', 'surface']
    """
    folder = Path(out_dir)
    _check_surface_codes(facets)
    prepared = _geojson_input(facets)  # raises CrsError before any file exists
    mesh = _outline_mesh(facets)
    folder.mkdir(parents=True, exist_ok=True)
    paths = {"csv": folder / FACETS_CSV, "geojson": folder / FACETS_GEOJSON,
             "ply": folder / FACET_POINTS_PLY, "outlines": folder / FACETS_PLY}
    with contextlib.ExitStack() as stack:
        # Each context renames its file on exit; an error in any writer removes every
        # temporary file and renames none.
        tmp = {key: stack.enter_context(atomic_path(path)) for key, path in paths.items()}
        write_text_chunks(_csv_chunks(facets), tmp["csv"])
        write_text_chunks(_geojson_chunks(facets, prepared), tmp["geojson"])
        _write_ply(facets, tmp["ply"])
        _write_outline_ply(facets, mesh, tmp["outlines"])
    logger.info("wrote %d facets and %d member points to %s", len(facets),
                len(facets.point_xyz), folder)
    return paths
