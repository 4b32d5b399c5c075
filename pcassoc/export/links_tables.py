"""``links.parquet`` (GeoParquet 1.1) and ``links.gpkg`` (GeoPackage): the link table, typed.

Both hold one row per scatterer, in input order, with the columns of ``links.csv``
(:data:`~pcassoc.export.links_columns.LINKS_CSV_COLUMNS`, then the extra input columns
under the same names) and a ``geometry`` column: the scatterer's own position
``ps_x ps_y ps_z`` as a 3-D point, in ``links.crs`` — every row has one, linked or not;
the linked point stays in the columns ``x y z``.  Types: ids, status, reason, surface and
the extra columns are strings; ``facet_id object_id n_candidates competing_object_id``
int64; ``object_ambiguous`` boolean; the other numbers float64 at full precision (the
CSV rounds them to 6 decimals or 10 significant digits).  A cell empty in the CSV is null
(an empty extra-column string stays ``""``).

Both are written :data:`ROWS_PER_BATCH` links at a time (:func:`links_arrow_batches`):
a row group of the Parquet file, a batch handed to GDAL for the GeoPackage.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pyarrow as pa

from ..formats.geopackage import write_geopackage
from ..formats.geoparquet import point_wkb, write_geoparquet
from ..types import Links
from .link_checks import check_links, require_crs
from .links_columns import link_columns, number_kinds

__all__ = ["GEOMETRY_COLUMN", "LINKS_LAYER", "ROWS_PER_BATCH", "links_arrow_batches",
           "links_arrow_table", "write_links_gpkg_file", "write_links_parquet_file"]

#: The geometry column of links.parquet and links.gpkg, and the GeoPackage's layer.
GEOMETRY_COLUMN = "geometry"
LINKS_LAYER = "links"
#: Links turned into Arrow columns at a time: large row groups compress well, and the
#: columns of a million links are never held at once.
ROWS_PER_BATCH = 131_072


def _arrow_table(links: Links, linked: np.ndarray, rows: slice,
                 numbers: dict[str, str]) -> pa.Table:
    """Links ``rows`` as an Arrow table (``linked``: the (N,) linked flags of all;
    ``numbers``: :func:`~pcassoc.export.links_columns.number_kinds` of the extra columns)."""
    columns = link_columns(links, linked, rows, numbers)
    arrays = {}
    for name in list(columns):
        column = columns.pop(name)  # each NumPy column let go of once it is in Arrow
        mask = column.empty if column.empty.any() else None
        if column.number:
            kind = pa.int64() if column.number == "int" else pa.float64()
            texts = np.where(column.empty, "0", column.values.astype(str))
            arrays[name] = pa.array(texts.astype(kind.to_pandas_dtype()), type=kind, mask=mask)
        elif column.kind == "str":
            values = column.values.tolist()
            arrays[name] = pa.array(values, type=pa.string(), mask=mask)
        elif name == "object_ambiguous":
            arrays[name] = pa.array(column.values == 1, type=pa.bool_(), mask=mask)
        elif column.kind == "int":
            arrays[name] = pa.array(column.values, type=pa.int64(), mask=mask)
        else:
            arrays[name] = pa.array(column.values, type=pa.float64(), mask=mask)
    arrays[GEOMETRY_COLUMN] = point_wkb(links.scatterers.xyz[rows])
    return pa.table(arrays)


def links_arrow_table(links: Links, linked: np.ndarray | None = None) -> pa.Table:
    """The N links as an Arrow table: the typed columns of links.csv and ``geometry``
    (WKB Point Z of each scatterer, metres in ``links.crs``)."""
    linked = check_links(links) if linked is None else linked
    return _arrow_table(links, linked, slice(0, len(linked)),
                        number_kinds(links.scatterers.extra))


def links_arrow_batches(links: Links, linked: np.ndarray | None = None,
                        numbers: dict[str, str] | None = None) -> Iterator[pa.Table]:
    """:func:`links_arrow_table`'s rows, :data:`ROWS_PER_BATCH` at a time, in order (one
    empty table for no links): tables of one schema, each made when it is asked for.
    ``numbers``: :func:`~pcassoc.export.links_columns.number_kinds` of the extra columns,
    when the caller has them already (None: found here)."""
    linked = check_links(links) if linked is None else linked
    n = len(linked)
    numbers = number_kinds(links.scatterers.extra) if numbers is None else numbers
    for start in range(0, max(n, 1), ROWS_PER_BATCH):
        yield _arrow_table(links, linked, slice(start, min(start + ROWS_PER_BATCH, n)),
                           numbers)


def write_links_parquet_file(links: Links, path: str | os.PathLike[str],
                             numbers: dict[str, str] | None = None) -> Path:
    """Write ``links.parquet`` to ``path`` (not atomically: the caller renames it)."""
    return write_geoparquet(links_arrow_batches(links, numbers=numbers), path, GEOMETRY_COLUMN,
                            links.scatterers.xyz, require_crs(links))


def write_links_gpkg_file(links: Links, path: str | os.PathLike[str],
                          numbers: dict[str, str] | None = None) -> Path:
    """Write ``links.gpkg`` (layer ``links``) to ``path`` (not atomically)."""
    return write_geopackage(links_arrow_batches(links, numbers=numbers), path, LINKS_LAYER,
                            GEOMETRY_COLUMN,
                            require_crs(links))
