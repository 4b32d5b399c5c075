"""The columns of the link table, and ``links.csv`` / ``links.geojson`` text made from them.

:func:`link_columns` gives every column of :data:`LINKS_CSV_COLUMNS` (and the extra
input columns) for a slice of links as typed NumPy arrays with the mask of their empty
cells; the CSV and GeoJSON writers turn whole columns into text at once
(:mod:`pcassoc.formats.text_columns`), :mod:`~pcassoc.export.links_tables` into Arrow
columns for GeoParquet and GeoPackage.  The bytes are those of formatting cell by cell
in Python: numbers with 6 decimals (``%.6f``; in GeoJSON the ``repr`` of the value
rounded to 6 decimals), covariances with 10 significant digits (``%.10g``; in GeoJSON
the ``repr`` of that rounded value).
"""

from __future__ import annotations

import json
import logging
import re
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from ..constants import Surface
from ..formats import text_columns as tc
from ..formats.csv_table import csv_text
from ..formats.geojson import HEIGHT_DECIMALS, LONLAT_DECIMALS
from ..types import COV6_COLUMNS, COV6_TERMS, Links

__all__ = ["EXTRA_COLUMN_PREFIX", "LINKS_CSV_COLUMNS", "PS_COV_COLUMNS", "Column",
           "GeoPositions", "csv_chunks", "extra_column_names", "feature_chunks",
           "link_columns", "number_kinds", "row_chunks"]

logger = logging.getLogger(__name__)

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
GEOJSON_POSITION_COLUMNS = ("ps_lon", "ps_lat", "ps_h")
#: Put before the name of an extra input column that is named like a standard column.
EXTRA_COLUMN_PREFIX = "input_"
#: Decimals of the float columns: coordinates to 1e-6 m, B and d² to 1e-6.
DECIMALS = 6
#: Significant digits of the covariance columns (their size varies over decades).
SIGNIFICANT = 10
#: Columns that are empty for an unlinked scatterer.
_LINK_ONLY = ("x", "y", "z", "facet_id", "object_id", "surface", "bhattacharyya",
              "mahalanobis2", "runner_up_bhattacharyya", "margin")
#: Rows formatted at a time by the CSV and GeoJSON writers: the text of millions of
#: links is streamed to the file, never held whole.
ROWS_PER_CHUNK = 50_000


@dataclass(frozen=True)
class Column:
    """One column for a slice of links: ``kind`` ``"str"``, ``"int"``, ``"float"``
    (written with :data:`DECIMALS` decimals) or ``"cov"`` (:data:`SIGNIFICANT` digits);
    ``values`` (K,); ``empty`` (K,) bool, the cells without a value (non-finite floats
    are empty too)."""

    kind: str
    values: np.ndarray
    empty: np.ndarray
    #: For an extra input column of number texts (:func:`number_kinds`): ``"int"`` or
    #: ``"float"``, the type GeoJSON, GeoParquet and GeoPackage give it; ``empty`` then
    #: also marks its missing values.  The CSV keeps the texts as they came.
    number: str | None = None


@dataclass(frozen=True)
class GeoPositions:
    """WGS84 positions of the GeoJSON, all transformed (and checked) before any text."""

    geometry: np.ndarray   # (N, 2 or 3) rounded [lon, lat(, h)] of each Feature's Point
    ps_lonlat: np.ndarray  # (N, 2) the scatterers' own rounded lon, lat
    ps_h: np.ndarray       # (N,) their ellipsoidal heights, NaN without an accurate route
    height: bool           # whether positions carry heights


def extra_column_names(names) -> dict[str, str]:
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
    standard = set(LINKS_CSV_COLUMNS) | set(GEOJSON_POSITION_COLUMNS)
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


def row_chunks(n: int) -> list[slice]:
    """Slices of :data:`ROWS_PER_CHUNK` rows covering ``n`` rows (one empty slice for 0)."""
    return [slice(start, min(start + ROWS_PER_CHUNK, n))
            for start in range(0, n, ROWS_PER_CHUNK)] or [slice(0, 0)]


def _evidence(links: Links, rows: slice, n: int) -> dict[str, np.ndarray]:
    """The object decision's evidence for ``rows``: NaN / -2 where there is none."""
    evidence = links.objects
    if evidence is None:
        return {"object_probability": np.full(n, np.nan),
                "competing_object_id": np.full(n, -2, dtype=np.int64),
                "competing_object_probability": np.full(n, np.nan),
                "object_ambiguous": np.full(n, -2, dtype=np.int64)}
    known = np.isfinite(evidence.probability[rows])
    return {"object_probability": np.asarray(evidence.probability[rows], np.float64),
            "competing_object_id": np.asarray(evidence.competing_object_id[rows], np.int64),
            "competing_object_probability": np.asarray(evidence.competing_probability[rows],
                                                       np.float64),
            "object_ambiguous": np.where(known, evidence.ambiguous[rows].astype(np.int64), -2)}


_INT_TEXT = re.compile(r"-?(?:0|[1-9][0-9]*)")
_FLOAT_TEXT = re.compile(r"-?(?:0|[1-9][0-9]*)(?:\.[0-9]+)?(?:[eE][+-]?[0-9]+)?")
#: Texts of a number column that stand for no value.
_MISSING_TEXT = frozenset({"", "nan", "-nan", "NaN", "inf", "-inf", "Infinity", "-Infinity"})


def _text(values: np.ndarray) -> np.ndarray:
    return values if values.dtype.kind == "U" else np.array([str(v) for v in values],
                                                            dtype=object)


def number_kinds(extra: dict[str, np.ndarray]) -> dict[str, str]:
    """``{name: "int" | "float"}`` of the extra input columns whose every value, as text,
    is a JSON number or missing (:data:`_MISSING_TEXT`), with at least one number.

    Read from a CSV, every carried-along column is text; these are numbers to a reader
    (``scr_db``, ``pnt_enscoh``, ``sigma_r_m``, ``visibility_decided``), so GeoJSON,
    GeoParquet and GeoPackage store them as numbers.  Texts such as ``007`` or ``+1``
    are no JSON numbers: identifiers with leading zeros stay text.

    >>> number_kinds({"a": np.array(["1", "-2"]), "b": np.array(["0.5", "nan"]),
    ...               "c": np.array(["007", "8"]), "d": np.array(["", ""])})
    {'a': 'int', 'b': 'float'}
    """
    kinds = {}
    for name, values in extra.items():
        texts = {str(v) for v in np.unique(_text(np.asarray(values)).astype(str))}
        numbers = texts - _MISSING_TEXT
        if numbers and all(_FLOAT_TEXT.fullmatch(t) for t in numbers):
            # int64 holds 18 digits whatever they are
            integers = all(_INT_TEXT.fullmatch(t) and len(t.lstrip("-")) <= 18 for t in numbers)
            kinds[name] = "int" if integers else "float"
    return kinds


def link_columns(links: Links, linked: np.ndarray, rows: slice,
                 numbers: dict[str, str] | None = None) -> dict[str, Column]:
    """Every column of :data:`LINKS_CSV_COLUMNS`, then the extra input columns (under
    their output names, :func:`extra_column_names`), for links ``rows`` (``linked``: the
    (N,) linked flags of all links).  ``numbers``: :func:`number_kinds` of all the links'
    extra columns (decided on every row, so that each chunk gives a column one type);
    None: every extra column is text."""
    linked = linked[rows]
    n = len(linked)
    unlinked, never = ~linked, np.zeros(n, dtype=bool)
    labels = np.array([s.label for s in Surface])
    xyz = np.asarray(links.xyz[rows], dtype=np.float64)
    ps_xyz = np.asarray(links.scatterers.xyz[rows], dtype=np.float64)
    reason = np.asarray(links.reason[rows]).astype(str)
    raw = {
        "ps_id": np.array(links.scatterers.ids[rows], dtype=str),
        "status": np.asarray(links.status[rows]).astype(str),
        "reason": reason,
        "x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2],
        "facet_id": np.asarray(links.facet_id[rows], dtype=np.int64),
        "object_id": np.asarray(links.object_id[rows], dtype=np.int64),
        "surface": labels[np.where(linked, links.surface[rows], 0).astype(np.intp)],
        "bhattacharyya": links.bhattacharyya[rows],
        "mahalanobis2": links.mahalanobis2[rows],
        "n_candidates": np.asarray(links.n_candidates[rows], dtype=np.int64),
        "runner_up_bhattacharyya": links.runner_up_bhattacharyya[rows],
        "margin": links.margin[rows],
        **_evidence(links, rows, n),
        "ps_x": ps_xyz[:, 0], "ps_y": ps_xyz[:, 1], "ps_z": ps_xyz[:, 2],
    }
    cov = np.asarray(links.scatterers.cov[rows], dtype=np.float64)
    for name, (i, j) in zip(PS_COV_COLUMNS, COV6_TERMS):
        raw[name] = cov[:, i, j]
    columns = {}
    for name in LINKS_CSV_COLUMNS:
        values = raw[name]
        empty = unlinked if name in _LINK_ONLY else never
        if name == "reason":
            empty = reason == ""
        if name in ("competing_object_id", "object_ambiguous"):
            empty = values < -1
        kind = ("cov" if name in PS_COV_COLUMNS else "str" if values.dtype.kind == "U"
                else "int" if values.dtype.kind in "iu" else "float")
        if kind in ("float", "cov"):
            values = np.asarray(values, dtype=np.float64)
            with np.errstate(over="ignore", invalid="ignore"):
                finite = np.isfinite(np.round(values, DECIMALS) if kind == "float" else values)
            empty = empty | ~finite
        columns[name] = Column(kind, values, empty)
    renamed = extra_column_names(links.scatterers.extra)
    for name, values in links.scatterers.extra.items():
        if renamed[name] != name and rows.start == 0:
            logger.info("%s: extra column %r is written as %r (%r is a links column)",
                        links.scatterers.source, name, renamed[name], name)
        text = _text(np.asarray(values)[rows])
        number = (numbers or {}).get(name)
        empty = (np.isin(text.astype(str), list(_MISSING_TEXT)) if number
                 else np.zeros(n, dtype=bool))
        columns[renamed[name]] = Column("str", text, empty, number)
    return columns


# --------------------------------------------------------------------------- CSV


def _csv_cells(column: Column) -> np.ndarray:
    if column.kind == "str":
        # a number column's missing values keep their text ("nan") in the CSV
        return tc.csv_string_cells(column.values,
                                   None if column.number else column.empty)
    if column.kind == "int":
        return tc.int_cells(column.values, column.empty)
    if column.kind == "float":
        return tc.fixed_cells(np.where(column.empty, np.nan, column.values), DECIMALS)
    return tc.general_cells(np.where(column.empty, np.nan, column.values), SIGNIFICANT)


def _row_slices(cells: list[np.ndarray]) -> Iterator[list[np.ndarray]]:
    """The cell matrices :data:`~pcassoc.formats.text_columns.JOIN_ROWS` rows at a time
    (views): each slice's text is made and written before the next, never a chunk's."""
    for start in range(0, len(cells[0]), tc.JOIN_ROWS):
        yield [column[start:start + tc.JOIN_ROWS] for column in cells]


def csv_chunks(links: Links, linked: np.ndarray) -> Iterator[str | bytes]:
    """links.csv: the header, then the bytes of its rows (formatted
    :data:`ROWS_PER_CHUNK` at a time, given a few thousand at a time)."""
    for number, rows in enumerate(row_chunks(len(linked))):
        columns = link_columns(links, linked, rows)
        if number == 0:
            yield csv_text([], header=list(columns))
        if rows.stop > rows.start:
            cells = [_csv_cells(column) for column in columns.values()]
            yield from (tc.csv_rows(part) for part in _row_slices(cells))


# --------------------------------------------------------------------------- GeoJSON


def _json_cells(column: Column) -> np.ndarray:
    if column.number:
        # integers as they are written; other numbers as the json module writes a float
        texts = column.values.astype(str).tolist()
        return tc.text_cells([
            "null" if missing else text if column.number == "int" else repr(float(text))
            for text, missing in zip(texts, column.empty.tolist())])
    if column.kind == "str":
        return tc.json_string_cells(column.values, column.empty)
    if column.kind == "int":
        return tc.int_cells(column.values, column.empty, b"null")
    if column.kind == "float":
        return tc.json_fixed_cells(np.where(column.empty, np.nan, column.values), DECIMALS)
    return tc.json_general_cells(np.where(column.empty, np.nan, column.values), SIGNIFICANT)


def _ids(ids: tuple, rows: slice) -> np.ndarray:
    """The Features' ``id`` members: each scatterer id as JSON."""
    chosen = ids[rows]
    if all(type(i) is str for i in chosen):
        return tc.json_string_cells(list(chosen))
    return tc.text_cells([json.dumps(i) for i in chosen])


def feature_chunks(links: Links, linked: np.ndarray, geo: GeoPositions,
                   numbers: dict[str, str] | None = None) -> Iterator[bytes]:
    """The Point Features of links.geojson, formatted :data:`ROWS_PER_CHUNK` at a time and
    given a few thousand at a time, each item the bytes of its Features joined by commas
    (the text ``json.dumps`` writes).  ``numbers``: :func:`number_kinds` of the extra
    columns, when the caller has them already (None: found here)."""
    numbers = number_kinds(links.scatterers.extra) if numbers is None else numbers
    for rows in row_chunks(len(linked)):
        k = rows.stop - rows.start
        if not k:
            continue
        lit = lambda text: tc.literal_cells(text, k)  # noqa: E731
        columns = link_columns(links, linked, rows, numbers)
        position = geo.geometry[rows]
        cells = [lit('{"type":"Feature","id":'), _ids(links.scatterers.ids, rows),
                 lit(',"geometry":{"type":"Point","coordinates":['),
                 tc.json_fixed_cells(position[:, 0], LONLAT_DECIMALS), lit(","),
                 tc.json_fixed_cells(position[:, 1], LONLAT_DECIMALS)]
        if position.shape[1] == 3:
            cells += [lit(","), tc.json_fixed_cells(position[:, 2], HEIGHT_DECIMALS)]
        cells.append(lit(']},"properties":{'))
        for number, (name, column) in enumerate(columns.items()):
            cells += [lit(("," if number else "") + json.dumps(name) + ":"), _json_cells(column)]
        cells += [lit(',"ps_lon":'), tc.json_fixed_cells(geo.ps_lonlat[rows, 0], LONLAT_DECIMALS),
                  lit(',"ps_lat":'), tc.json_fixed_cells(geo.ps_lonlat[rows, 1], LONLAT_DECIMALS),
                  lit(',"ps_h":'), tc.json_fixed_cells(geo.ps_h[rows], HEIGHT_DECIMALS), lit("}}")]
        for part in _row_slices(cells):
            between = np.full((len(part[0]), 1), ord(","), dtype=np.uint8)
            between[0] = tc.SKIP  # commas between the Features, none before the first
            yield tc.joined([between, *part])
