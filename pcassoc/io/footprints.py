"""Building footprints (BAG, BGT, OpenStreetMap …) as 2-D polygons, so walls can be put
on their edges.

What is read:

- any vector format GDAL reads, through pyogrio (GeoPackage, GeoJSON, Shapefile,
  FlatGeobuf, …); ``layer`` picks a layer, by default the first one with geometries;
- delimited text (``.csv``, ``.tsv``, ``.txt``) with the stdlib :mod:`csv` module, not
  GDAL: the geometry column is the first named ``wkt``, ``geometry``, ``geom``,
  ``the_geom`` or ``polygon`` (any case), holding WKT or a JSON array of ``[x, y]`` pairs
  forming one exterior ring (the layout of the Amsterdam BAG/BGT demo files);
- Polygon and MultiPolygon features (z dropped, holes kept).  A missing or empty
  geometry, a point or line, a ring of fewer than 3 distinct points or a non-finite
  coordinate is refused; an invalid polygon (self-intersection, bow-tie) is repaired
  with :func:`shapely.make_valid`, keeping its polygonal parts;
- ids from ``id_column``, else from the first of :data:`ID_COLUMNS` present, else the
  stored feature id of the format (the ``fid`` of a GeoPackage), else the feature number
  (``"0"``, ``"1"``, …); ids are strings and must be unique (they become the object ids
  users see).  "Feature k" in messages is the 0-based position in the file;
- the CRS: the user's ``crs`` overrides the file's; a file without one (CSV, a Shapefile
  without ``.prj``) needs it.  A GeoJSON without a ``"crs"`` member is WGS84 (RFC 7946),
  so projected coordinates in such a file are refused until the real CRS is given.

Which outline: a BGT "pand" is the building where it stands on the ground, a BAG "pand"
is its outline seen from above (overhangs, balconies and eaves included).  For the foot
of a wall BGT is the closer one.
"""

from __future__ import annotations

import json
import logging
import os
from dataclasses import dataclass

import numpy as np
import pyproj
import shapely

from ..errors import CrsError, InputError
from ..formats.csv_table import read_delimited_rows
from ..geodesy import crs_from_user_input, horizontal_crs, transformer
from ..types import Footprints

_POLYGON, _MULTIPOLYGON = 3, 6  # shapely geometry type ids

__all__ = ["GEOMETRY_COLUMNS", "ID_COLUMNS", "Footprints", "read_footprints"]

log = logging.getLogger(__name__)

#: Geometry column names of delimited text files, lower case, the first present is used.
GEOMETRY_COLUMNS = ("wkt", "geometry", "geom", "the_geom", "polygon")
#: Id column names tried in order, lower case ("identifica" is BAG's "identificatie" cut
#: to the 10 characters a Shapefile field name may have).
ID_COLUMNS = ("identificatie", "identifica", "id", "fid", "gml_id", "lokaalid", "osm_id", "@id",
              "object_id")
#: Suffixes read as delimited text by the csv module instead of GDAL.
_TEXT_SUFFIXES = (".csv", ".tsv", ".txt")
#: Delimiters a text file's header line is checked for (the most frequent wins).
_DELIMITERS = (",", ";", "\t", "|")
#: Field size allowed while reading text files (the csv default, 128 KiB, is a few
#: thousand vertices of one footprint).
_CSV_FIELD_LIMIT = 1 << 30
#: pyogrio raises RuntimeError subclasses (DataSourceError, DataLayerError, …); a driver
#: may also raise OSError, or ValueError for an encoding it cannot decode.
_GDAL_ERRORS = (RuntimeError, OSError, ValueError)
#: Ids named in the warning about repaired footprints.
_FEW = 5


def read_footprints(
    path: str | os.PathLike,
    *,
    layer: str | None = None,
    crs: object | None = None,
    id_column: str | None = None,
    target_crs: object | None = None,
) -> Footprints:
    """Read building footprints from a vector file or a delimited text file.

    Parameters
    ----------
    path : str or path-like
        A file GDAL reads (``.gpkg``, ``.geojson``, ``.shp``, ``.fgb``, …) or a ``.csv``
        / ``.tsv`` / ``.txt`` table with a WKT or JSON-ring geometry column.
    layer : str, optional
        The layer to read; by default the first layer with geometries (logged when the
        file has several).
    crs : optional
        The footprints' CRS (anything :func:`~pcassoc.geodesy.crs_from_user_input`
        takes, e.g. ``"EPSG:28992"``); overrides the file's, needed when it has none.
    id_column : str, optional
        The column holding the ids; by default the first of :data:`ID_COLUMNS`.
    target_crs : optional
        Transform the outlines to this CRS's horizontal part (no-op when it equals the
        footprints' CRS, e.g. EPSG:7415 for RD New footprints).

    Returns
    -------
    Footprints
        In the horizontal part of ``target_crs``, or else of the footprints' CRS.

    Raises
    ------
    InputError
        A missing or unreadable file, an unknown layer or column, a missing or duplicate
        id, a geometry that is not a usable polygon, or no features.
    CrsError
        No CRS recorded and none given, or a geographic CRS with coordinates that are not
        degrees.

    Examples
    --------
    >>> import tempfile
    >>> folder = tempfile.mkdtemp()
    >>> name = os.path.join(folder, "pand.csv")
    >>> with open(name, "w") as handle:
    ...     _ = handle.write('id,wkt\\n"p1","POLYGON ((0 0, 4 0, 4 3, 0 3, 0 0))"\\n')
    >>> fp = read_footprints(name, crs="EPSG:28992")
    >>> fp.footprint_id.tolist(), fp.geometry[0].area, fp.crs.to_epsg()
    (['p1'], 12.0, 28992)
    """
    source = os.fsdecode(path)
    if not _is_virtual(source) and not os.path.exists(source):
        raise InputError(f"{source}: no such file (expected building footprints)")
    if source.lower().endswith(_TEXT_SUFFIXES):
        table = _read_text(source, layer)
    else:
        table = _read_vector(source, layer)
    footprint_crs = _resolve_crs(source, table.crs, crs)
    if not len(table.geometry):
        raise InputError(f"{source}{table.layer_note}: no features (expected building footprints)")
    ids = _footprint_ids(source, table, id_column)
    labels = _Labels(source, ids, table.lines)
    parse = _parse_wkb if table.lines is None else _parse_text_geometry
    geometry = _checked_polygons(parse(table.geometry, labels), labels)
    _check_degrees(source, geometry, footprint_crs, given=crs is not None)
    if target_crs is not None:
        target = horizontal_crs(crs_from_user_input(target_crs, where=f"{source}: target_crs"))
        if not footprint_crs.equals(target, ignore_axis_order=True):
            geometry = _transformed(geometry, footprint_crs, target, labels)
        footprint_crs = target
    return Footprints(ids, tuple(geometry), footprint_crs, source)


# --------------------------------------------------------------------------- reading


@dataclass(frozen=True, eq=False)
class _Table:
    """What a file holds before any checking: geometry as WKB (vector files) or text
    (delimited text files), the attribute columns and the CRS the file records."""

    geometry: np.ndarray
    fields: dict[str, np.ndarray]
    crs: str | None
    #: the stored feature ids and their column (GeoPackage ``fid``), or None
    fids: np.ndarray | None = None
    fid_column: str = ""
    #: (F,) line numbers of the features in a text file, or None
    lines: np.ndarray | None = None
    layer_note: str = ""


def _is_virtual(source: str) -> bool:
    """GDAL virtual file systems and URLs, which exist without a local path."""
    return source.startswith("/vsi") or "://" in source


def _gdal_message(error: Exception) -> str:
    return " ".join(str(error).split()) or type(error).__name__


def _read_vector(source: str, layer: str | None) -> _Table:
    # imported here: pyogrio brings pandas and GDAL (~0.35 s), which a run without
    # footprints does not need
    import pyogrio
    import pyogrio.raw

    try:
        layers = pyogrio.list_layers(source)
    except _GDAL_ERRORS as error:
        raise InputError(f"{source}: not a vector file GDAL can open ({_gdal_message(error)}); "
                         "expected building footprints (GeoPackage, GeoJSON, Shapefile, "
                         "FlatGeobuf, CSV …)") from None
    names = [str(name) for name, _ in layers]
    spatial = [str(name) for name, kind in layers if kind is not None]
    if layer is not None:
        if layer not in names:
            raise InputError(f"{source}: no layer {layer!r}; the layers there are: "
                             f"{', '.join(map(repr, names)) or 'none'}")
        if layer not in spatial:
            raise InputError(f"{source}: layer {layer!r} has no geometry column; layers "
                             f"with geometries: {', '.join(map(repr, spatial)) or 'none'}")
        chosen = layer
    else:
        if not spatial:
            raise InputError(f"{source}: no layer with geometries (layers: "
                             f"{', '.join(map(repr, names)) or 'none'}); expected footprints")
        chosen = spatial[0]
        if len(names) > 1:
            log.info("%s: %d layers, reading %r (the first with geometries; others: %s); "
                     "pass layer= to choose", source, len(names), chosen,
                     ", ".join(repr(name) for name in names if name != chosen))
    note = f" (layer {chosen!r})" if len(names) > 1 else ""
    try:
        info = pyogrio.read_info(source, layer=chosen)
        meta, fids, wkb, columns = pyogrio.raw.read(
            source, layer=chosen, force_2d=True, return_fids=True
        )
    except _GDAL_ERRORS as error:
        raise InputError(f"{source}{note}: GDAL cannot read it ({_gdal_message(error)})") from None
    fields = {str(name): np.asarray(values) for name, values in zip(meta["fields"], columns)}
    fid_column = str(info.get("fid_column") or "")
    if wkb is None:
        wkb = np.full(len(fids) if fids is not None else 0, None, dtype=object)
    return _Table(geometry=np.asarray(wkb, dtype=object), fields=fields, crs=meta.get("crs"),
                  fids=fids if fid_column else None, fid_column=fid_column, layer_note=note)


def _read_text(source: str, layer: str | None) -> _Table:
    if layer is not None:
        raise InputError(f"{source}: a delimited text file has one table; layer={layer!r} "
                         "applies to multi-layer files (GeoPackage, …)")
    header, rows, lines = read_delimited_rows(source, delimiters=_DELIMITERS,
                                              field_limit=_CSV_FIELD_LIMIT, what="footprints")
    lower = [name.lower() for name in header]
    column = next((header[lower.index(name)] for name in GEOMETRY_COLUMNS if name in lower),
                  None)
    if column is None:
        raise InputError(
            f"{source}: no geometry column: expected one named "
            f"{', '.join(GEOMETRY_COLUMNS)} (WKT, or a JSON array of [x, y] pairs); "
            f"the columns are: {', '.join(header)}"
        )
    fields = {}
    for j, name in enumerate(header):
        if name not in fields:
            fields[name] = np.array([row[j] for row in rows], dtype=object)
    return _Table(geometry=fields.pop(column), fields=fields, crs=None,
                  lines=np.asarray(lines, dtype=np.int64))


# --------------------------------------------------------------------------- CRS and ids


def _resolve_crs(source: str, file_crs: str | None, user_crs: object | None) -> pyproj.CRS:
    recorded = None
    if file_crs:
        recorded = crs_from_user_input(file_crs, where=f"{source}: the file's CRS")
    if user_crs is not None:
        given = crs_from_user_input(user_crs, where=f"{source}: crs")
        if recorded is not None and not recorded.equals(given, ignore_axis_order=True):
            log.info("%s: using the given CRS %r instead of the file's %r",
                     source, given.name, recorded.name)
        chosen = given
    elif recorded is not None:
        chosen = recorded
    else:
        raise CrsError(f"{source}: no CRS recorded; give the footprints' CRS (e.g. EPSG:28992)")
    return horizontal_crs(chosen)


def _id_text(value: object) -> str | None:
    """A field value as an id, or None when it is missing."""
    if value is None:
        return None
    if isinstance(value, bytes):
        value = value.decode("utf-8", "replace")
    if isinstance(value, str):
        return value.strip() or None
    if isinstance(value, (float, np.floating)):
        if not np.isfinite(value):
            return None
        return str(int(value)) if float(value).is_integer() else repr(float(value))
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return str(value)


def _footprint_ids(source: str, table: _Table, id_column: str | None) -> np.ndarray:
    n = len(table.geometry)
    names = list(table.fields) + ([table.fid_column] if table.fid_column else [])
    if id_column is not None:
        if id_column in table.fields:
            column, values = id_column, table.fields[id_column]
        elif table.fid_column and id_column == table.fid_column:
            column, values = id_column, table.fids
        else:
            raise InputError(f"{source}: no id column {id_column!r}; the columns are: "
                             f"{', '.join(names) or 'none'}")
    else:
        lower = {}
        for name in table.fields:
            lower.setdefault(name.lower(), name)
        column = next((lower[name] for name in ID_COLUMNS if name in lower), None)
        if column is not None:
            values = table.fields[column]
        elif table.fid_column:
            column, values = table.fid_column, table.fids
        else:
            return np.array([str(k) for k in range(n)], dtype=object)
    ids = np.empty(n, dtype=object)
    seen: dict[str, int] = {}
    for k, value in enumerate(values):
        text = _id_text(value)
        if text is None:
            raise InputError(f"{source}: feature {k} has no id in column {column!r}; every "
                             "footprint needs one (or pass another id_column)")
        if text in seen:
            raise InputError(f"{source}: the id {text!r} (column {column!r}) appears twice, "
                             f"features {seen[text]} and {k}; footprint ids must be unique "
                             "(they become the object ids)")
        seen[text] = k
        ids[k] = text
    return ids


# --------------------------------------------------------------------------- geometry


@dataclass(frozen=True, eq=False)
class _Labels:
    """Names features in messages: file, number, id and (text files) line."""

    source: str
    ids: np.ndarray
    lines: np.ndarray | None

    def __call__(self, k: int) -> str:
        line = f", line {int(self.lines[k])}" if self.lines is not None else ""
        return f"{self.source}: feature {k} (id {self.ids[k]!r}{line})"


def _kind(geometry: object) -> str:
    if geometry is None:
        return "no geometry"
    name = geometry.geom_type if isinstance(geometry, shapely.Geometry) else type(geometry).__name__
    return f"a {name}"


def _parse_wkb(wkb: np.ndarray, labels: _Labels) -> np.ndarray:
    present = np.array([value is not None for value in wkb], dtype=bool)
    geometry = np.full(len(wkb), None, dtype=object)
    geometry[present] = shapely.from_wkb(wkb[present], on_invalid="ignore")
    unreadable = np.flatnonzero(present & shapely.is_missing(geometry))
    if unreadable.size:
        raise InputError(f"{labels(int(unreadable[0]))}: its geometry (WKB from GDAL) "
                         "cannot be decoded; expected a Polygon or MultiPolygon")
    return geometry


def _json_ring(text: str) -> shapely.Polygon:
    """A polygon from a JSON array of [x, y] pairs (one exterior ring)."""
    expected = "expected WKT or a JSON array of [x, y] pairs"
    try:
        pairs = json.loads(text)
    except json.JSONDecodeError as error:
        raise _Unusable(f"the geometry is not valid JSON ({error.msg} at character "
                        f"{error.pos}); {expected}") from None
    if (not isinstance(pairs, list)
            or not all(isinstance(p, list) and len(p) >= 2 for p in pairs)
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                       for p in pairs for v in p[:2])):
        raise _Unusable(f"the geometry is JSON but not an array of [x, y] pairs; {expected}")
    ring = np.array([p[:2] for p in pairs], dtype=np.float64).reshape(-1, 2)
    if not np.isfinite(ring).all():
        raise _Unusable("the ring has a non-finite coordinate")
    if len(np.unique(ring, axis=0)) < 3:
        raise _Unusable(f"the ring has {len(np.unique(ring, axis=0))} distinct points; a "
                        "polygon needs at least 3")
    return shapely.Polygon(ring)  # shapely closes an open ring


class _Unusable(Exception):
    """A feature's geometry cannot be used; the caller adds the feature's name."""


def _parse_text_geometry(values: np.ndarray, labels: _Labels) -> np.ndarray:
    geometry = np.full(len(values), None, dtype=object)
    for k, value in enumerate(values):
        text = (value or "").strip()
        if not text:
            continue
        try:
            if text.startswith("["):
                geometry[k] = _json_ring(text)
            else:
                with np.errstate(invalid="ignore"):
                    geometry[k] = shapely.from_wkt(text)
        except _Unusable as problem:
            raise InputError(f"{labels(k)}: {problem}") from None
        except shapely.errors.ShapelyError as error:
            start = text if len(text) <= 40 else text[:37] + "..."
            raise InputError(f"{labels(k)}: the WKT {start!r} does not parse "
                             f"({_gdal_message(error)}); expected a POLYGON or MULTIPOLYGON "
                             "or a JSON array of [x, y] pairs") from None
    return geometry


def _checked_polygons(geometry: np.ndarray, labels: _Labels) -> np.ndarray:
    """2-D valid Polygons and MultiPolygons, or an :class:`InputError` naming the first
    feature that is not one."""
    expected = "expected a Polygon or MultiPolygon"
    missing = np.flatnonzero(shapely.is_missing(geometry))
    if missing.size:
        raise InputError(f"{labels(int(missing[0]))}: no geometry (null); {expected}")
    geometry = shapely.force_2d(geometry)
    kinds = shapely.get_type_id(geometry)
    wrong = np.flatnonzero((kinds != _POLYGON) & (kinds != _MULTIPOLYGON))
    if wrong.size:
        k = int(wrong[0])
        raise InputError(f"{labels(k)}: {_kind(geometry[k])}, {expected}")
    empty = np.flatnonzero(shapely.is_empty(geometry))
    if empty.size:
        raise InputError(f"{labels(int(empty[0]))}: an empty {geometry[empty[0]].geom_type}; "
                         f"{expected} with an outline")
    coordinates, owner = shapely.get_coordinates(geometry, return_index=True)
    not_finite = owner[~np.isfinite(coordinates).all(axis=1)]
    if not_finite.size:
        raise InputError(f"{labels(int(not_finite[0]))}: a NaN or infinite coordinate")
    rings, ring_owner = shapely.get_rings(geometry, return_index=True)
    distinct = _distinct_points(rings)
    few = np.flatnonzero(distinct < 3)
    if few.size:
        k = int(ring_owner[few[0]])
        raise InputError(f"{labels(k)}: a ring with {int(distinct[few[0]])} distinct points; "
                         "a polygon's rings need at least 3")
    invalid = np.flatnonzero(~shapely.is_valid(geometry))
    for k in invalid:
        geometry[k] = _repaired(geometry[k], labels(int(k)))
    if invalid.size:
        shown = ", ".join(repr(labels.ids[k]) for k in invalid[:_FEW])
        more = f" and {invalid.size - _FEW} more" if invalid.size > _FEW else ""
        log.warning("%s: %d invalid footprint(s) repaired with make_valid (ids %s%s)",
                    labels.source, invalid.size, shown, more)
    return geometry


def _distinct_points(rings: np.ndarray) -> np.ndarray:
    """(R,) int: the number of distinct points of each ring."""
    coordinates, owner = shapely.get_coordinates(rings, return_index=True)
    order = np.lexsort((coordinates[:, 1], coordinates[:, 0], owner))
    coordinates, owner = coordinates[order], owner[order]
    first = np.ones(len(owner), dtype=bool)
    first[1:] = (owner[1:] != owner[:-1]) | (coordinates[1:] != coordinates[:-1]).any(axis=1)
    return np.bincount(owner[first], minlength=len(rings))


def _repaired(polygon: shapely.Geometry, label: str) -> shapely.Geometry:
    """The polygonal part of ``make_valid(polygon)`` (holes cut, as GEOS's "structure"
    method keeps them), as a Polygon or MultiPolygon."""
    reason = shapely.is_valid_reason(polygon)
    fixed = shapely.make_valid(polygon, method="structure", keep_collapsed=False)
    parts = [part for part in shapely.get_parts(fixed)
             if shapely.get_type_id(part) in (_POLYGON, _MULTIPOLYGON)]
    fixed = shapely.union_all(parts) if parts else shapely.Polygon()
    if shapely.get_type_id(fixed) not in (_POLYGON, _MULTIPOLYGON) or not fixed.area > 0:
        raise InputError(f"{label}: an invalid polygon ({reason}) with nothing of area "
                         "left after make_valid; expected a polygon with an area")
    return fixed


def _check_degrees(source: str, geometry: np.ndarray, crs: pyproj.CRS, given: bool) -> None:
    if not crs.is_geographic:
        return
    xmin, ymin, xmax, ymax = shapely.total_bounds(geometry)
    if max(abs(xmin), abs(xmax)) <= 180 and max(abs(ymin), abs(ymax)) <= 90:
        return
    whose = "the given" if given else "the file's"
    hint = ("" if given else
            " (a GeoJSON without a \"crs\" member is WGS84 by RFC 7946)")
    raise CrsError(
        f"{source}: the coordinates (x {xmin:.6g} … {xmax:.6g}, y {ymin:.6g} … {ymax:.6g}) "
        f"are not degrees, but {whose} CRS {crs.name!r} is geographic{hint}; give the "
        "footprints' CRS (e.g. crs='EPSG:28992')"
    )


def _transformed(geometry: np.ndarray, source_crs: pyproj.CRS, target: pyproj.CRS,
                 labels: _Labels) -> np.ndarray:
    step = transformer(source_crs, target)

    def apply(xy: np.ndarray) -> np.ndarray:
        x, y = step.transform(xy[:, 0], xy[:, 1])
        return np.column_stack([x, y])

    moved = shapely.transform(geometry, apply)
    coordinates, owner = shapely.get_coordinates(moved, return_index=True)
    failed = owner[~np.isfinite(coordinates).all(axis=1)]
    if failed.size:
        raise CrsError(f"{labels(int(failed[0]))}: cannot be transformed from "
                       f"{source_crs.name!r} to {target.name!r} (outside the area where the "
                       "transformation is defined?)")
    invalid = np.flatnonzero(~shapely.is_valid(moved))
    for k in invalid:
        moved[k] = _repaired(moved[k], labels(int(k)))
    if invalid.size:
        log.warning("%s: %d footprint(s) invalid after the transformation to %r, repaired",
                    labels.source, invalid.size, target.name)
    return moved
