"""The text of ``facets.csv`` and ``facets.geojson``, made from whole columns.

:func:`csv_chunks` and :func:`feature_chunks` turn the facet table's columns (and, for
the GeoJSON, the outlines' rounded WGS84 positions in ring order) into text
:data:`ROWS_PER_CHUNK` facets at a time, with :mod:`pcassoc.formats.text_columns`.  The
bytes are those of formatting cell by cell in Python: in the CSV ``str.format`` of each
value (``{:.Nf}`` of the double itself, ``nan`` and ``inf`` as Python writes them); in
the GeoJSON ``json.dumps`` of each Feature, its numbers rounded by Python's ``round``
(``null`` for NaN and infinities) and its positions as rounded by
:func:`~pcassoc.formats.geojson.rounded_positions`.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from ..formats import text_columns as tc
from ..formats.geojson import HEIGHT_DECIMALS, LONLAT_DECIMALS

__all__ = ["GEOMETRY_KINDS", "LINESTRING", "NO_GEOMETRY", "POINT", "POLYGON", "ROWS_PER_CHUNK",
           "FacetGeometry", "csv_chunks", "feature_chunks"]

#: Facets formatted at a time: the text of a whole city's facets is streamed, never held
#: whole.
ROWS_PER_CHUNK = 65_536
#: The geometry a facet's Feature has (its code is the index): none (no outline), a
#: Point (one corner), a closed LineString (a facade seen from above) or a Polygon.
GEOMETRY_KINDS = ("null", "Point", "LineString", "Polygon")
NO_GEOMETRY, POINT, LINESTRING, POLYGON = range(len(GEOMETRY_KINDS))
_OPEN = ["null", '{"type":"Point","coordinates":', '{"type":"LineString","coordinates":[',
         '{"type":"Polygon","coordinates":[[']
_CLOSE = ["", "}", "]}", "]]}"]


@dataclass(frozen=True)
class FacetGeometry:
    """The GeoJSON geometries of M facets, decided (and transformed) before any text."""

    kind: np.ndarray       # (M,) index into GEOMETRY_KINDS
    vertices: np.ndarray   # (K,) rows of positions: each facet's ring in order, facet by facet
    counts: np.ndarray     # (M,) how many of ``vertices`` each facet has
    positions: np.ndarray  # (V, 2 or 3) rounded lon, lat (degrees)(, ellipsoidal height, m)


def _chunks(m: int) -> Iterator[slice]:
    for start in range(0, m, ROWS_PER_CHUNK):
        yield slice(start, min(start + ROWS_PER_CHUNK, m))


def _kind_cells(texts: list[str], kind: np.ndarray) -> np.ndarray:
    """(K, W) cells holding ``texts[kind[i]]`` in row i."""
    return tc.text_cells(texts)[kind]


# --------------------------------------------------------------------------- CSV


def _csv_cells(values: np.ndarray, decimals: int | None) -> np.ndarray:
    if decimals is not None:
        return tc.fixed_cells(values, decimals, b"nan", exact=True, infinity=True)
    if values.dtype.kind in "iu":
        return tc.int_cells(values)
    return tc.csv_string_cells(values)  # surface labels: never quoted


def csv_chunks(columns: dict[str, np.ndarray], decimals: dict[str, int]) -> Iterator[bytes]:
    """facets.csv: the header (the names of ``columns``), then the lines of
    :data:`ROWS_PER_CHUNK` facets at a time; a column named in ``decimals`` is a float
    written with that many decimals, the others integers or labels."""
    yield (",".join(columns) + "\n").encode()
    m = len(next(iter(columns.values())))
    for rows in _chunks(m):
        yield tc.csv_rows([_csv_cells(values[rows], decimals.get(name))
                           for name, values in columns.items()])


# --------------------------------------------------------------------------- GeoJSON


def _json_cells(values: np.ndarray, decimals: int | None) -> np.ndarray:
    if decimals is not None:
        return tc.json_fixed_cells(values, decimals, exact=True)
    if values.dtype.kind in "iu":
        return tc.int_cells(values)
    return tc.json_string_cells(values)


def _vertex_cells(geometry: FacetGeometry, offsets: np.ndarray, rows: slice) -> np.ndarray:
    """Each position of facets ``rows``, ``[lon,lat(,h)]``, with a comma before all but
    the first of its facet (``offsets``: where each facet's vertices start, and the end)."""
    position = geometry.positions[geometry.vertices[offsets[rows.start]:offsets[rows.stop]]]
    n = len(position)
    comma = np.full(n, ord(","), dtype=np.uint8)
    starts = offsets[rows.start:rows.stop][geometry.counts[rows] > 0]
    comma[starts - offsets[rows.start]] = tc.SKIP
    lit = lambda text: tc.literal_cells(text, n)  # noqa: E731
    cells = [comma[:, None], lit("["), tc.json_fixed_cells(position[:, 0], LONLAT_DECIMALS),
             lit(","), tc.json_fixed_cells(position[:, 1], LONLAT_DECIMALS)]
    if position.shape[1] == 3:
        cells += [lit(","), tc.json_fixed_cells(position[:, 2], HEIGHT_DECIMALS)]
    return _side_by_side([*cells, lit("]")])


def _side_by_side(cells: list[np.ndarray]) -> np.ndarray:
    return np.hstack([np.asarray(c, dtype=np.uint8) for c in cells])


def feature_chunks(columns: dict[str, np.ndarray], decimals: dict[str, int],
                   z_range: np.ndarray, datum: str, geometry: FacetGeometry
                   ) -> Iterator[bytes]:
    """The Features of facets.geojson, :data:`ROWS_PER_CHUNK` at a time, each chunk the
    bytes of its Features joined by commas (the text ``json.dumps`` writes).

    ``columns`` as for :func:`csv_chunks` (``facet_id`` is also the Feature's ``id``),
    ``z_range`` (M, 2) the properties ``z_min_m z_max_m`` (NaN: null), ``datum`` the
    ``height_datum`` of every Feature."""
    m = len(geometry.kind)
    offsets = np.concatenate([[0], np.cumsum(geometry.counts)]).astype(np.int64)
    for rows in _chunks(m):
        k = rows.stop - rows.start
        lit = lambda text: tc.literal_cells(text, k)  # noqa: E731
        kind = geometry.kind[rows]
        head = [lit('{"type":"Feature","id":'), tc.int_cells(columns["facet_id"][rows]),
                lit(',"geometry":'), _kind_cells(_OPEN, kind)]
        tail = [_kind_cells(_CLOSE, kind), lit(',"properties":{')]
        for number, (name, values) in enumerate(columns.items()):
            tail += [lit(("," if number else "") + json.dumps(name) + ":"),
                     _json_cells(values[rows], decimals.get(name))]
        for name, column in (("z_min_m", 0), ("z_max_m", 1)):
            tail += [lit(f',"{name}":'),
                     tc.json_fixed_cells(z_range[rows, column], decimals[name], exact=True)]
        tail.append(lit(',"height_datum":' + json.dumps(datum) + "}},"))
        counts = geometry.counts[rows]
        total = 2 * k + int(counts.sum())
        first = 2 * np.arange(k) + np.cumsum(counts) - counts  # each Feature's head
        sources, order = np.ones(total, dtype=np.intp), np.empty(total, dtype=np.intp)
        sources[first], sources[first + counts + 1] = 0, 2
        order[sources == 1] = np.arange(total - 2 * k)
        order[first] = order[first + counts + 1] = np.arange(k)
        text = tc.interleaved([_side_by_side(head), _vertex_cells(geometry, offsets, rows),
                               _side_by_side(tail)], sources, order)
        yield text[:-1]  # without the last Feature's comma
