"""Write :class:`~pcassoc.types.Links` as CSV, RFC 7946 GeoJSON, GeoParquet, GeoPackage
and binary PLY.

Up to six files (:data:`LINK_FORMATS`; :data:`DEFAULT_LINK_FORMATS` unless the caller
chooses), each written atomically (see :mod:`pcassoc.export.atomic`):

``links.csv``
    One row per scatterer, in input order, with the columns of :data:`LINKS_CSV_COLUMNS`
    followed by the scatterer's extra input columns (an extra column named like a
    standard one is written as ``input_<name>``; see :func:`write_links_csv`).  The
    linked point ``x y z`` and the scatterer ``ps_x ps_y ps_z`` are in the LiDAR CRS
    (``links.crs``), metres, with 6 decimals (lossless for any LAS scale down to 1e-6);
    ``ps_cxx ps_cxy ps_cxz ps_cyy ps_cyz ps_czz`` are the six distinct terms of the
    scatterer's covariance Q (m², in the axes of ``links.crs``; the order of
    :data:`~pcassoc.types.COV6_TERMS`) with 10 significant digits (``%.10g``: a relative
    error below 1e-10, whatever the size of the variance), so the error ellipsoid can be
    rebuilt from the table alone;
    ``bhattacharyya``, ``mahalanobis2``, ``runner_up_bhattacharyya`` and ``margin``
    (dimensionless) carry 6 decimals.  The object decision's evidence
    (:class:`~pcassoc.types.ObjectEvidence`, Mahalanobis-gated methods):
    ``object_probability`` of the linked object over every candidate in the gate, the
    ``competing_object_id`` (the most probable other object; -1 the street) and its
    ``competing_object_probability``, and ``object_ambiguous`` (1 when the competing
    object is at least half as probable).  Cells with no value (every link column of an
    unlinked scatterer, a missing runner-up) are empty, never ``nan``.  ``facet_id`` /
    ``object_id`` are ``-1`` for a linked point on no facet / building, as in
    ``facets.csv``.
``links.geojson``
    An RFC 7946 FeatureCollection, one Point Feature per scatterer; see
    :func:`write_links_geojson`.  Both text files are made from whole columns
    (:mod:`~pcassoc.export.links_columns`), with the bytes of formatting cell by cell.
``links.parquet``, ``links.gpkg``
    The columns of ``links.csv``, typed, with the scatterer's position as a 3-D point
    geometry: GeoParquet 1.1 and a GeoPackage layer ``links``; see
    :mod:`~pcassoc.export.links_tables`.
``links.ply``
    The scatterers and their linked points as one coloured point cloud with an ``edge``
    element joining each pair; see :func:`write_links_ply`.
``ellipsoids.ply``
    The k-sigma error ellipsoids of the first ``ellipsoid_limit`` scatterers (default
    10 000; 0: all) as one triangle mesh; see
    :func:`~pcassoc.export.ellipsoids.write_ellipsoids_ply`.

Both PLY files are written with NumPy, not trimesh: trimesh's PLY exporter stores
vertices as float32, whose spacing is 3 cm at RD New's y ≈ 450 km and 0.5 m at UTM
northings of 5 700 km.  Here every coordinate is a little-endian double.  Colours (both
PLY files) come from :func:`~pcassoc.export.palette.link_colours`.

The ellipsoid writer and the palette live in :mod:`~pcassoc.export.ellipsoids` and
:mod:`~pcassoc.export.palette`; their public names are re-exported here.
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from ..constants import DEFAULT_LINK_FORMATS, LINK_FORMATS, Surface
from ..errors import CrsError, InputError
from ..formats.geojson import feature_collection_text, json_number, rounded_positions
from ..formats.ply import PlyElement, write_ply
from ..types import Links
from .atomic import atomic_path
from .ellipsoids import (
    DEFAULT_ELLIPSOID_LIMIT,
    ELLIPSOID_FACE_DTYPE,
    ELLIPSOID_VERTEX_DTYPE,
    check_ellipsoids,
    ellipsoid_mesh,
    note_ellipsoid_limit,
    stream_ellipsoids_ply,
    write_ellipsoids_ply,
)
from .formats import height_members, wgs84_positions, write_text_chunks
from .link_checks import check_int32_ids, check_links, links_crs, require_crs
from .links_columns import (
    EXTRA_COLUMN_PREFIX,
    LINKS_CSV_COLUMNS,
    PS_COV_COLUMNS,
    GeoPositions,
    csv_chunks,
    extra_column_names,
    feature_chunks,
    number_kinds,
)
from .links_tables import write_links_gpkg_file, write_links_parquet_file
from .palette import (
    GROUND_COLOUR,
    OBJECT_PALETTE,
    OTHER_COLOUR,
    UNLINKED_COLOUR,
    link_colours,
    palette_comment,
)

__all__ = [
    "DEFAULT_ELLIPSOID_LIMIT",
    "DEFAULT_LINK_FORMATS",
    "ELLIPSOIDS_PLY",
    "ELLIPSOID_FACE_DTYPE",
    "ELLIPSOID_VERTEX_DTYPE",
    "EXTRA_COLUMN_PREFIX",
    "GROUND_COLOUR",
    "LINKS_CSV",
    "LINKS_CSV_COLUMNS",
    "LINKS_GEOJSON",
    "LINKS_GPKG",
    "LINKS_PARQUET",
    "LINKS_PLY",
    "LINK_FORMATS",
    "LINKS_PLY_EDGE_DTYPE",
    "LINKS_PLY_VERTEX_DTYPE",
    "OBJECT_PALETTE",
    "OTHER_COLOUR",
    "PS_COV_COLUMNS",
    "UNLINKED_COLOUR",
    "ellipsoid_mesh",
    "extra_column_names",
    "link_colours",
    "write_ellipsoids_ply",
    "write_links",
    "write_links_csv",
    "write_links_geojson",
    "write_links_ply",
]

logger = logging.getLogger(__name__)

#: File names written by :func:`write_links`.
LINKS_CSV = "links.csv"
LINKS_GEOJSON = "links.geojson"
LINKS_PARQUET = "links.parquet"
LINKS_GPKG = "links.gpkg"
LINKS_PLY = "links.ply"
ELLIPSOIDS_PLY = "ellipsoids.ply"
_FILE_NAMES = {"csv": LINKS_CSV, "geojson": LINKS_GEOJSON, "parquet": LINKS_PARQUET,
               "gpkg": LINKS_GPKG, "ply": LINKS_PLY, "ellipsoids": ELLIPSOIDS_PLY}

#: One ``links.ply`` vertex (packed little-endian, in the order of the header).
LINKS_PLY_VERTEX_DTYPE = np.dtype([
    ("x", "<f8"), ("y", "<f8"), ("z", "<f8"),
    ("kind", "u1"), ("ps_index", "<i4"), ("status", "u1"),
    ("facet_id", "<i4"), ("object_id", "<i4"), ("surface", "u1"),
    ("bhattacharyya", "<f8"),
    ("red", "u1"), ("green", "u1"), ("blue", "u1"),
])
#: One ``links.ply`` edge: vertex rows of a scatterer and of its linked point.
LINKS_PLY_EDGE_DTYPE = np.dtype([("vertex1", "<i4"), ("vertex2", "<i4")])
#: Kind codes of ``links.ply`` vertices.
_KIND_SCATTERER, _KIND_LINKED_POINT = 0, 1


# --------------------------------------------------------------------------- tables


def _geo_positions(links: Links, linked: np.ndarray) -> GeoPositions:
    crs = require_crs(links)
    n = len(linked)
    positions = np.concatenate([links.scatterers.xyz, links.xyz[linked]]).astype(np.float64)
    lonlat, height, bad = wgs84_positions(positions, crs)
    if bad.any():
        position = int(np.flatnonzero(bad)[0])
        row = position if position < n else int(np.flatnonzero(linked)[position - n])
        raise CrsError(
            f"scatterer {links.scatterers.ids[row]!r}: position {positions[position].tolist()} "
            f"could not be transformed from {crs.name!r} to WGS84 (outside the CRS's area "
            "of use, or a wrong CRS?)"
        )
    coordinates = rounded_positions(lonlat, height)
    geometry = coordinates[:n].copy()
    geometry[linked] = coordinates[n:]
    ps_h = np.asarray(height[:n], dtype=np.float64) if height is not None else np.full(n, np.nan)
    return GeoPositions(geometry, coordinates[:n, :2], ps_h, height is not None)


def _geojson_chunks(links: Links, linked: np.ndarray, geo: GeoPositions,
                    numbers: dict[str, str] | None = None) -> Iterator[str | bytes]:
    """links.geojson as text: the collection's members, then the Features
    ``ROWS_PER_CHUNK`` at a time, then the closing brackets (the same bytes as one
    ``json.dumps`` of the whole collection)."""
    n = len(linked)
    members: dict[str, object] = {}
    if n:
        low, high = geo.geometry.min(axis=0), geo.geometry.max(axis=0)
        members["bbox"] = [json_number(v) for v in np.concatenate([low, high])]
    height_info = height_members(require_crs(links), geo.height)
    members.update(height_info)
    if not geo.height:
        logger.info("GeoJSON without heights: no accurate offline route from %s to WGS84 "
                    "ellipsoidal heights; z and ps_z keep the source datum",
                    height_info["height_datum"])
    yield from feature_collection_text(members, feature_chunks(links, linked, geo, numbers))


# --------------------------------------------------------------------------- PLY


def _write_links_ply_file(links: Links, path: Path) -> None:
    linked = check_links(links)
    check_int32_ids(links, linked)
    n, rows = len(linked), np.flatnonzero(linked)
    vertices = np.zeros(n + len(rows), dtype=LINKS_PLY_VERTEX_DTYPE)
    scatterer, point = vertices[:n], vertices[n:]
    colours = link_colours(np.where(linked, links.object_id, -1), links.surface, linked)
    scatterer["kind"], point["kind"] = _KIND_SCATTERER, _KIND_LINKED_POINT
    scatterer["ps_index"], point["ps_index"] = np.arange(n), rows
    for records, take, xyz in ((scatterer, slice(None), links.scatterers.xyz),
                               (point, rows, links.xyz[rows])):
        records["x"], records["y"], records["z"] = np.asarray(xyz, dtype=np.float64).T
        records["status"] = linked[take]
        records["facet_id"] = np.where(linked, links.facet_id, -1)[take]
        records["object_id"] = np.where(linked, links.object_id, -1)[take]
        records["surface"] = np.where(linked, links.surface, 0)[take]
        records["bhattacharyya"] = np.where(linked, links.bhattacharyya, np.nan)[take]
        records["red"], records["green"], records["blue"] = colours[take].T
    edges = np.empty(len(rows), dtype=LINKS_PLY_EDGE_DTYPE)
    edges["vertex1"], edges["vertex2"] = rows, n + np.arange(len(rows))
    write_ply(
        path,
        ["pcassoc links: scatterers and their linked LiDAR points",
         f"kind: {_KIND_SCATTERER}=scatterer {_KIND_LINKED_POINT}=linked point",
         "status: 1=linked 0=unlinked; ps_index = row in links.csv",
         "surface codes: " + " ".join(f"{int(s)}={s.label}" for s in Surface),
         "edge: scatterer vertex to its linked point",
         palette_comment()],
        [PlyElement.of("vertex", vertices), PlyElement.of("edge", edges)],
        links_crs(links),
    )


def _check_target(path: Path) -> None:
    # os.replace cannot put a file over a folder; found here, before any file is renamed
    if path.is_dir():
        raise InputError(f"cannot write {path}: a folder of that name is in the way")


# --------------------------------------------------------------------------- public


def write_links_csv(links: Links, path: str | os.PathLike[str]) -> Path:
    """Write the link table of N links to ``path`` (whose folder must exist) atomically.

    The file has a header and N rows: :data:`LINKS_CSV_COLUMNS`, then the scatterers'
    extra columns, carried along as text (see the module docstring for units and empty
    cells).  An extra column named like a standard column (``status``, ``x``, …, or the
    GeoJSON's ``ps_lon ps_lat ps_h``) is written as ``input_<name>``, prefixed again
    while that name is taken too (:func:`extra_column_names`); an INFO line is logged.
    ``links.crs`` may be ``None`` here.  Returns ``path`` as a :class:`~pathlib.Path`.

    Raises
    ------
    InputError
        When a status is neither 'linked' nor 'unlinked', a linked point or a scatterer
        has a non-finite coordinate, or a surface code is unknown.
    """
    linked = check_links(links)
    final = Path(path)
    with atomic_path(final) as tmp:
        write_text_chunks(csv_chunks(links, linked), tmp)
    return final


def write_links_geojson(links: Links, path: str | os.PathLike[str]) -> Path:
    """Write the links as an RFC 7946 GeoJSON FeatureCollection, atomically.

    One Feature per scatterer, in input order, ``id`` = scatterer id.  The geometry is a
    Point at the linked LiDAR point, or at the scatterer itself when it is unlinked
    (``status`` tells which), so the layer opens in QGIS as one point layer.  Properties
    are the CSV columns (source CRS ``x y z`` / ``ps_x ps_y ps_z`` included, empty cells
    as ``null``), the extra columns (strings, named as in the CSV) and
    ``ps_lon ps_lat ps_h``: the scatterer's own WGS84 position.

    Positions are ``[lon, lat, h]`` with ``h`` the WGS84 ellipsoidal height (m) when
    :func:`~pcassoc.geodesy.crs.to_wgs84` has an accurate offline route (RD New + NAP
    does, through the shipped NSGI grids; so does a 3-D UTM), otherwise ``[lon, lat]``
    and ``ps_h`` null — never a height tens of metres off.  Lon/lat rounded to 1e-8
    degree, heights to 1e-4 m, as in ``facets.geojson``.  The collection has a ``bbox``
    of the geometries and the foreign members ``coordinate_height`` and
    ``height_datum``; no ``crs`` member (RFC 7946 fixes WGS84).  No NaN is written.

    Raises
    ------
    CrsError
        When the links have no CRS, or a position cannot be transformed to WGS84.
    InputError
        As :func:`write_links_csv`.
    """
    linked = check_links(links)
    geo = _geo_positions(links, linked)
    final = Path(path)
    with atomic_path(final) as tmp:
        write_text_chunks(_geojson_chunks(links, linked, geo), tmp)
    return final


def write_links_ply(links: Links, path: str | os.PathLike[str]) -> Path:
    """Write scatterers and linked points as a binary little-endian PLY, atomically.

    ``element vertex``: N scatterer vertices (row ``i`` is scatterer ``i``) followed by
    one vertex per linked point, in scatterer order; properties as
    :data:`LINKS_PLY_VERTEX_DTYPE`: ``x y z`` (double, metres in ``links.crs``),
    ``kind`` (uchar: 0 scatterer, 1 linked point), ``ps_index`` (int, row in links.csv),
    ``status`` (uchar: 1 linked), ``facet_id object_id`` (int, -1 when none),
    ``surface`` (uchar :class:`~pcassoc.constants.Surface` code), ``bhattacharyya``
    (double, NaN when unlinked) and ``red green blue`` (uchar, :func:`link_colours`, on
    both ends of a link).  ``element edge``: ``vertex1 vertex2`` (int), a scatterer and
    its linked point.  The header comments give the CRS and the codes.

    open3d's ``read_point_cloud`` reads the coordinates and colours, trimesh's ``load``
    gives a Path3D (one line per link, because of the edge element), CloudCompare shows the colours and offers the other properties as
    scalar fields; ``np.frombuffer`` with the two dtypes after the header reads it all.

    Raises
    ------
    InputError
        As :func:`write_links_csv`, or when a facet / object id does not fit 32 bits.
    """
    final = Path(path)
    with atomic_path(final) as tmp:
        _write_links_ply_file(links, tmp)
    return final


def _chosen_formats(formats: Iterable[str] | None, ellipsoids: bool) -> tuple[str, ...]:
    """The formats to write, in :data:`LINK_FORMATS` order, each once."""
    chosen = DEFAULT_LINK_FORMATS if formats is None else tuple(formats)
    for name in chosen:
        if name not in LINK_FORMATS:
            raise InputError(f"formats: expected one of {', '.join(LINK_FORMATS)}, got {name!r}")
    return tuple(name for name in LINK_FORMATS
                 if name in chosen and (ellipsoids or name != "ellipsoids"))


#: Formats :func:`write_links` writes on a thread of their own (not the GeoPackage: its
#: writer sets the process's warning filters, which are not thread-safe)
_BINARY_FORMATS = ("parquet", "ply", "ellipsoids")


def _write_side_by_side(writers: dict, paths: dict[str, Path]) -> None:
    """Run ``writers[name](temporary path)`` for each of ``paths`` (name → final path),
    each into a temporary file renamed into place only when all of them are complete.

    The binary formats of :data:`_BINARY_FORMATS` (NumPy, pyarrow: mostly without the
    GIL) are written on a second thread while this one writes the others; each file's
    bytes are its own.
    """
    beside = [name for name in paths if name in _BINARY_FORMATS]
    here = [name for name in paths if name not in _BINARY_FORMATS]
    with contextlib.ExitStack() as stack:
        # each context renames its file on exit; an error in any writer removes every
        # temporary file and renames none
        tmp = {key: stack.enter_context(atomic_path(path)) for key, path in paths.items()}
        with ThreadPoolExecutor(1) as pool:
            binary = pool.submit(lambda: [writers[name](tmp[name]) for name in beside])
            try:
                for name in here:
                    writers[name](tmp[name])
            finally:
                error = binary.exception()  # waits for it, whatever happened here
        if error is not None:
            raise error


def write_links(
    links: Links, out_dir: str | os.PathLike[str], *, ellipsoid_sigma: float = 2.0,
    ellipsoid_subdivisions: int = 2, ellipsoids: bool = True,
    formats: Iterable[str] | None = None, ellipsoid_limit: int | None = DEFAULT_ELLIPSOID_LIMIT,
) -> dict[str, Path]:
    """Write the links in the chosen ``formats``: ``links.csv``, ``links.geojson``,
    ``links.parquet``, ``links.gpkg``, ``links.ply`` and ``ellipsoids.ply``.

    Everything is checked (and every position transformed to WGS84) before any file is
    created; the files are then written into temporary files (the text ones streamed, a
    chunk of links at a time: memory does not grow with the text of millions of links),
    and all renamed into place only when every one is complete.  A failure (a
    :class:`~pcassoc.errors.CrsError`, a bad covariance, a full disk, a folder in the way)
    leaves ``out_dir`` without new, partial or temporary files.  The renames are not one
    transaction: a crash between them can leave a new file beside older ones, never a
    partial file.

    Parameters
    ----------
    links : Links
        N links with their scatterers, in ``links.crs`` (required, for the GeoJSON,
        GeoParquet and GeoPackage).
    out_dir : path-like
        Output folder, created when missing.
    ellipsoid_sigma : float
        The k of the k-sigma ellipsoids in ``ellipsoids.ply``.
    ellipsoid_subdivisions : int
        Icosphere subdivisions of each ellipsoid (2: 162 vertices, 320 faces; about 10 KB
        per scatterer).
    ellipsoids : bool
        False: no ``ellipsoids.ply``, whatever ``formats`` says; one left in ``out_dir``
        by an earlier run is reported in a warning, not removed.
    formats : iterable of str, optional
        Among :data:`LINK_FORMATS` (``csv geojson parquet gpkg ply ellipsoids``); None:
        :data:`DEFAULT_LINK_FORMATS`.
    ellipsoid_limit : int or None
        Only the first this many scatterers get an ellipsoid (a WARNING line says so when
        there are more); 0 or None: all.

    Returns
    -------
    dict
        ``{format: path}`` of the files written (``"csv"``, ``"geojson"``, …).

    Examples
    --------
    >>> import tempfile
    >>> import pyproj
    >>> from pcassoc.types import Scatterers
    >>> ps = Scatterers(("a",), np.array([[85000.0, 446000.0, 5.0]]), np.eye(3)[None],
    ...                 crs=pyproj.CRS("EPSG:7415"))
    >>> i = np.array([-1])
    >>> nan = np.array([np.nan])
    >>> links = Links(ps, "bhattacharyya", 0.99, np.array(["unlinked"]),
    ...               np.array(["no_candidate_in_gate"]), i, i, np.full((1, 3), np.nan),
    ...               i, i, np.zeros(1, np.uint8), nan, nan, nan, np.zeros(1, np.int64),
    ...               pyproj.CRS("EPSG:7415"))
    >>> paths = write_links(links, tempfile.mkdtemp())
    >>> sorted(paths)
    ['csv', 'ellipsoids', 'geojson', 'parquet', 'ply']
    >>> paths["csv"].read_text().splitlines()[1]
    'a,unlinked,no_candidate_in_gate,,,,,,,,,0,,,,,,,85000.000000,446000.000000,5.000000,1,0,0,1,0,1'
    """
    folder = Path(out_dir)
    chosen = _chosen_formats(formats, ellipsoids)
    linked = check_links(links)
    geo = _geo_positions(links, linked) if "geojson" in chosen else None  # CrsError first
    if {"parquet", "gpkg"} & set(chosen):
        require_crs(links)
    if "ply" in chosen:
        check_int32_ids(links, linked)
    if "ellipsoids" in chosen:
        check_ellipsoids(links, ellipsoid_sigma, ellipsoid_limit)
    folder.mkdir(parents=True, exist_ok=True)
    paths = {name: folder / _FILE_NAMES[name] for name in chosen}
    if "ellipsoids" not in chosen and (folder / ELLIPSOIDS_PLY).exists():
        logger.warning("%s is from an earlier run (no ellipsoids were written this time)",
                       folder / ELLIPSOIDS_PLY)
    for path in paths.values():
        _check_target(path)
    typed = {"geojson", "parquet", "gpkg"} & set(chosen)  # their carried numbers, found once
    numbers = number_kinds(links.scatterers.extra) if typed else None
    writers = {
        "csv": lambda tmp: write_text_chunks(csv_chunks(links, linked), tmp),
        "geojson": lambda tmp: write_text_chunks(_geojson_chunks(links, linked, geo, numbers), tmp),
        "parquet": lambda tmp: write_links_parquet_file(links, tmp, numbers),
        "gpkg": lambda tmp: write_links_gpkg_file(links, tmp, numbers),
        "ply": lambda tmp: _write_links_ply_file(links, tmp),
        "ellipsoids": lambda tmp: stream_ellipsoids_ply(
            links, tmp, ellipsoid_sigma, ellipsoid_subdivisions, ellipsoid_limit,
            note_limit=False),
    }
    if "ellipsoids" in chosen:  # said here, before the writers run side by side
        note_ellipsoid_limit(links, ellipsoid_limit)
    _write_side_by_side(writers, paths)
    logger.info("wrote %d links (%d linked) to %s", len(links),
                int(np.count_nonzero(np.asarray(links.status) == "linked")), folder)
    return paths
