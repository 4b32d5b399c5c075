"""Write :class:`~pcassoc.types.Links` as CSV, RFC 7946 GeoJSON and binary PLY.

Four files, each written atomically (see :mod:`pcassoc.export.atomic`):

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
    :func:`write_links_geojson`.
``links.ply``
    The scatterers and their linked points as one coloured point cloud with an ``edge``
    element joining each pair; see :func:`write_links_ply`.
``ellipsoids.ply``
    The k-sigma error ellipsoid of every scatterer as one triangle mesh; see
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
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..constants import Surface
from ..errors import CrsError, InputError
from ..formats.csv_table import csv_text
from ..formats.geojson import (
    HEIGHT_DECIMALS,
    feature,
    feature_collection_chunks,
    json_number,
    rounded_positions,
)
from ..formats.ply import PlyElement, write_ply
from ..types import COV6_COLUMNS, COV6_TERMS, Links
from .atomic import atomic_path
from .ellipsoids import (
    ELLIPSOID_FACE_DTYPE,
    ELLIPSOID_VERTEX_DTYPE,
    check_ellipsoids,
    ellipsoid_mesh,
    stream_ellipsoids_ply,
    write_ellipsoids_ply,
)
from .formats import height_members, wgs84_positions, write_text_chunks
from .link_checks import check_int32_ids, check_links, links_crs, require_crs
from .palette import (
    GROUND_COLOUR,
    OBJECT_PALETTE,
    OTHER_COLOUR,
    UNLINKED_COLOUR,
    link_colours,
    palette_comment,
)

__all__ = [
    "ELLIPSOIDS_PLY",
    "ELLIPSOID_FACE_DTYPE",
    "ELLIPSOID_VERTEX_DTYPE",
    "EXTRA_COLUMN_PREFIX",
    "GROUND_COLOUR",
    "LINKS_CSV",
    "LINKS_CSV_COLUMNS",
    "LINKS_GEOJSON",
    "LINKS_PLY",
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
LINKS_PLY = "links.ply"
ELLIPSOIDS_PLY = "ellipsoids.ply"

#: Columns of ``links.csv`` before the scatterer's extra columns (also the first
#: properties of each GeoJSON Feature, which adds ``ps_lon ps_lat ps_h``).
LINKS_CSV_COLUMNS = (
    "ps_id", "status", "reason", "x", "y", "z", "facet_id", "object_id", "surface",
    "bhattacharyya", "mahalanobis2", "n_candidates", "runner_up_bhattacharyya", "margin",
    "object_probability", "competing_object_id", "competing_object_probability",
    "object_ambiguous",
    "ps_x", "ps_y", "ps_z", *(f"ps_{name}" for name in COV6_COLUMNS),
)
#: The scatterer covariance columns of ``links.csv`` (m², CRS axes), in
#: :data:`~pcassoc.types.COV6_TERMS` order.
PS_COV_COLUMNS = LINKS_CSV_COLUMNS[-len(COV6_COLUMNS):]
_GEOJSON_POSITION_COLUMNS = ("ps_lon", "ps_lat", "ps_h")
#: Put before the name of an extra input column that is named like a standard column.
EXTRA_COLUMN_PREFIX = "input_"
#: Decimals of the float columns: coordinates to 1e-6 m, B and d² to 1e-6.
_DECIMALS = dict.fromkeys(
    ("x", "y", "z", "ps_x", "ps_y", "ps_z", "bhattacharyya", "mahalanobis2",
     "runner_up_bhattacharyya", "margin", "object_probability",
     "competing_object_probability"), 6)
#: Significant digits of the covariance columns (their size varies over decades).
_SIGNIFICANT = dict.fromkeys(PS_COV_COLUMNS, 10)
#: Columns that are empty for an unlinked scatterer.
_LINK_ONLY = ("x", "y", "z", "facet_id", "object_id", "surface", "bhattacharyya",
              "mahalanobis2", "runner_up_bhattacharyya", "margin")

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


def extra_column_names(names: Iterable[str]) -> dict[str, str]:
    """The output name of each extra input column: its own, unless a standard one has it.

    A name among :data:`LINKS_CSV_COLUMNS` or the GeoJSON's ``ps_lon ps_lat ps_h`` gets
    :data:`EXTRA_COLUMN_PREFIX` in front, again and again until it is free (not a
    standard column, not another extra column, not an earlier renamed one).

    Parameters
    ----------
    names : iterable of str
        The extra column names, in order (the keys of ``Scatterers.extra``).

    Returns
    -------
    dict
        ``{input name: output name}``, in the input order.

    Examples
    --------
    >>> list(extra_column_names(["v", "x", "status", "input_status"]).values())
    ['v', 'input_x', 'input_input_status', 'input_status']
    """
    names = list(names)
    standard = set(LINKS_CSV_COLUMNS) | set(_GEOJSON_POSITION_COLUMNS)
    taken = standard | set(names)
    out = {}
    for name in names:
        new = name
        if name in standard:
            new = EXTRA_COLUMN_PREFIX + name
            while new in taken:
                new = EXTRA_COLUMN_PREFIX + new
            taken.add(new)
        out[name] = new
    return out


def _object_evidence(links: Links, rows: slice) -> dict[str, np.ndarray]:
    """The object decision's evidence columns for ``rows``: NaN / -2 where there is none
    (written empty)."""
    n = len(links.status[rows])
    evidence = links.objects
    if evidence is None:
        return {"object_probability": np.full(n, np.nan),
                "competing_object_id": np.full(n, -2, dtype=np.int64),
                "competing_object_probability": np.full(n, np.nan),
                "object_ambiguous": np.full(n, -2, dtype=np.int64)}
    known = np.isfinite(evidence.probability[rows])
    return {"object_probability": evidence.probability[rows],
            "competing_object_id": np.asarray(evidence.competing_object_id[rows], np.int64),
            "competing_object_probability": evidence.competing_probability[rows],
            "object_ambiguous": np.where(known, evidence.ambiguous[rows].astype(np.int64), -2)}


def _cells(values, empty: np.ndarray, decimals: int | None = None,
           significant: int | None = None) -> list:
    """(N,) values as Python objects, ``None`` where ``empty`` or not finite; rounded to
    ``decimals`` decimals or to ``significant`` significant digits."""
    values = np.asarray(values)
    if decimals is not None:
        values = np.round(values.astype(np.float64), decimals)
        empty = empty | ~np.isfinite(values)
    out = values.tolist()
    if significant is not None:
        empty = empty | ~np.isfinite(values.astype(np.float64))
        out = [float(f"{v:.{significant}g}") for v in out]
    for row in np.flatnonzero(empty):
        out[row] = None
    return out


#: Rows formatted at a time by the CSV and GeoJSON writers: the text of millions of
#: links is streamed to the file, never held whole.
_ROWS_PER_CHUNK = 50_000


def _chunks(n: int) -> list[slice]:
    return [slice(start, min(start + _ROWS_PER_CHUNK, n))
            for start in range(0, n, _ROWS_PER_CHUNK)]


def _table(links: Links, linked: np.ndarray, rows: slice) -> dict[str, list]:
    """Every column of :data:`LINKS_CSV_COLUMNS` and the extras for ``rows``: lists,
    ``None`` empty (``linked``: the (N,) linked flags of all links)."""
    linked = linked[rows]
    unlinked = ~linked
    never = np.zeros(len(linked), dtype=bool)
    labels = np.array([s.label for s in Surface])
    xyz, ps_xyz = links.xyz[rows], links.scatterers.xyz[rows]
    raw = {
        "ps_id": np.array(links.scatterers.ids[rows], dtype=str),
        "status": np.asarray(links.status[rows]).astype(str),
        "reason": np.asarray(links.reason[rows]).astype(str),
        "x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2],
        "facet_id": np.asarray(links.facet_id[rows], dtype=np.int64),
        "object_id": np.asarray(links.object_id[rows], dtype=np.int64),
        "surface": labels[np.where(linked, links.surface[rows], 0).astype(np.intp)],
        "bhattacharyya": links.bhattacharyya[rows],
        "mahalanobis2": links.mahalanobis2[rows],
        "n_candidates": np.asarray(links.n_candidates[rows], dtype=np.int64),
        "runner_up_bhattacharyya": links.runner_up_bhattacharyya[rows],
        "margin": links.margin[rows],
        **_object_evidence(links, rows),
        "ps_x": ps_xyz[:, 0],
        "ps_y": ps_xyz[:, 1],
        "ps_z": ps_xyz[:, 2],
    }
    cov = links.scatterers.cov[rows]
    for name, (i, j) in zip(PS_COV_COLUMNS, COV6_TERMS):
        raw[name] = cov[:, i, j]
    table = {}
    for name in LINKS_CSV_COLUMNS:
        empty = unlinked if name in _LINK_ONLY else never
        if name == "reason":
            empty = raw[name] == ""
        if name in ("competing_object_id", "object_ambiguous"):
            empty = raw[name] < -1
        table[name] = _cells(raw[name], empty, _DECIMALS.get(name), _SIGNIFICANT.get(name))
    renamed = extra_column_names(links.scatterers.extra)
    for name, values in links.scatterers.extra.items():
        if renamed[name] != name and rows.start == 0:
            logger.info("%s: extra column %r is written as %r (%r is a links column)",
                        links.scatterers.source, name, renamed[name], name)
        table[renamed[name]] = [str(v) for v in values[rows]]
    return table


def _csv_chunks(links: Links, linked: np.ndarray) -> Iterator[str]:
    """links.csv as text, the header and then ``_ROWS_PER_CHUNK`` rows at a time."""
    formats = {name: f"{{:.{_DECIMALS[name]}f}}" for name in _DECIMALS}
    formats.update({name: f"{{:.{_SIGNIFICANT[name]}g}}" for name in _SIGNIFICANT})
    for number, rows in enumerate(_chunks(len(linked)) or [slice(0, 0)]):
        table = _table(links, linked, rows)
        columns = [
            ["" if v is None else formats[name].format(v) if name in formats else str(v)
             for v in values]
            for name, values in table.items()
        ]
        yield csv_text(zip(*columns), header=list(table) if number == 0 else None)


@dataclass(frozen=True)
class _GeoPositions:
    """WGS84 positions of the GeoJSON, all transformed (and checked) before any text."""

    geometry: np.ndarray   # (N, 2 or 3) rounded [lon, lat(, h)] of each Feature's Point
    ps_lonlat: np.ndarray  # (N, 2) the scatterers' own lon, lat
    ps_h: list             # (N,) their ellipsoidal heights, None without an accurate route
    height: bool           # whether positions carry heights


def _geo_positions(links: Links, linked: np.ndarray) -> _GeoPositions:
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
    ps_h = (_cells(height[:n], np.zeros(n, bool), HEIGHT_DECIMALS) if height is not None
            else [None] * n)
    return _GeoPositions(geometry, coordinates[:n, :2], ps_h, height is not None)


def _geojson_chunks(links: Links, linked: np.ndarray, geo: _GeoPositions) -> Iterator[str]:
    """links.geojson as text: the collection's members, then the Features
    ``_ROWS_PER_CHUNK`` at a time, then the closing brackets (the same bytes as one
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
    # one encoder call per chunk, not per feature (~1 s per 100 k features)
    yield from feature_collection_chunks(
        members, (_features(links, linked, geo, rows) for rows in _chunks(n)))


def _features(links: Links, linked: np.ndarray, geo: _GeoPositions, rows: slice
              ) -> list[dict]:
    """The Point Features of links ``rows``, at their :class:`_GeoPositions`."""
    table = _table(links, linked, rows)
    features = []
    for k, position in enumerate(geo.geometry[rows].tolist()):
        row = rows.start + k
        properties = {name: values[k] for name, values in table.items()}
        properties["ps_lon"], properties["ps_lat"] = geo.ps_lonlat[row].tolist()
        properties["ps_h"] = geo.ps_h[row]
        features.append(feature(links.scatterers.ids[row],
                                {"type": "Point", "coordinates": position}, properties))
    return features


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
        write_text_chunks(_csv_chunks(links, linked), tmp)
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


def write_links(
    links: Links, out_dir: str | os.PathLike[str], *, ellipsoid_sigma: float = 2.0,
    ellipsoid_subdivisions: int = 2, ellipsoids: bool = True,
) -> dict[str, Path]:
    """Write ``links.csv``, ``links.geojson``, ``links.ply`` and ``ellipsoids.ply``.

    Everything is checked (and every position transformed to WGS84) before any file is
    created; the four files are then streamed into temporary files, a chunk of links at
    a time (memory does not grow with the text of millions of links), and all four
    renamed into place only when every one is complete.  A failure (a :class:`~pcassoc.errors.CrsError`, a bad
    covariance, a full disk, a folder in the way) leaves ``out_dir`` without new, partial
    or temporary files.  The four renames are not one transaction: a crash between them
    can leave a new file beside older ones, never a partial file.

    Parameters
    ----------
    links : Links
        N links with their scatterers, in ``links.crs`` (required, for the GeoJSON).
    out_dir : path-like
        Output folder, created when missing.
    ellipsoid_sigma : float
        The k of the k-sigma ellipsoids in ``ellipsoids.ply``.
    ellipsoid_subdivisions : int
        Icosphere subdivisions of each ellipsoid (2: 162 vertices, 320 faces; about 10 KB
        per scatterer).
    ellipsoids : bool
        False: no ``ellipsoids.ply`` (for tables of millions of scatterers); one left in
        ``out_dir`` by an earlier run is reported in a warning, not removed.

    Returns
    -------
    dict
        ``{"csv": path, "geojson": path, "ply": path, "ellipsoids": path}``.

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
    ['csv', 'ellipsoids', 'geojson', 'ply']
    >>> paths["csv"].read_text().splitlines()[1]
    'a,unlinked,no_candidate_in_gate,,,,,,,,,0,,,,,,,85000.000000,446000.000000,5.000000,1,0,0,1,0,1'
    """
    folder = Path(out_dir)
    linked = check_links(links)
    geo = _geo_positions(links, linked)  # raises CrsError before any file exists
    check_int32_ids(links, linked)
    if ellipsoids:
        check_ellipsoids(links, ellipsoid_sigma)
    folder.mkdir(parents=True, exist_ok=True)
    paths = {"csv": folder / LINKS_CSV, "geojson": folder / LINKS_GEOJSON,
             "ply": folder / LINKS_PLY}
    if ellipsoids:
        paths["ellipsoids"] = folder / ELLIPSOIDS_PLY
    elif (folder / ELLIPSOIDS_PLY).exists():
        logger.warning("%s is from an earlier run (no ellipsoids were written this time)",
                       folder / ELLIPSOIDS_PLY)
    for path in paths.values():
        _check_target(path)
    with contextlib.ExitStack() as stack:
        # each context renames its file on exit; an error in any writer removes every
        # temporary file and renames none
        tmp = {key: stack.enter_context(atomic_path(path)) for key, path in paths.items()}
        write_text_chunks(_csv_chunks(links, linked), tmp["csv"])
        write_text_chunks(_geojson_chunks(links, linked, geo), tmp["geojson"])
        _write_links_ply_file(links, tmp["ply"])
        if ellipsoids:
            stream_ellipsoids_ply(links, tmp["ellipsoids"], ellipsoid_sigma,
                                  ellipsoid_subdivisions)
    logger.info("wrote %d links (%d linked) to %s", len(links),
                int(np.count_nonzero(np.asarray(links.status) == "linked")), folder)
    return paths
