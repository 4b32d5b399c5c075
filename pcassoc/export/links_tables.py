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
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pyarrow as pa

from ..formats.geopackage import write_geopackage
from ..formats.geoparquet import point_wkb, write_geoparquet
from ..types import Links
from .link_checks import check_links, require_crs
from .links_columns import link_columns

__all__ = ["GEOMETRY_COLUMN", "LINKS_LAYER", "links_arrow_table", "write_links_gpkg_file",
           "write_links_parquet_file"]

#: The geometry column of links.parquet and links.gpkg, and the GeoPackage's layer.
GEOMETRY_COLUMN = "geometry"
LINKS_LAYER = "links"


def links_arrow_table(links: Links, linked: np.ndarray | None = None) -> pa.Table:
    """The N links as an Arrow table: the typed columns of links.csv and ``geometry``
    (WKB Point Z of each scatterer, metres in ``links.crs``)."""
    linked = check_links(links) if linked is None else linked
    columns = link_columns(links, linked, slice(0, len(linked)))
    arrays = {}
    for name, column in columns.items():
        mask = column.empty if column.empty.any() else None
        if column.kind == "str":
            values = column.values.tolist()
            arrays[name] = pa.array(values, type=pa.string(), mask=mask)
        elif name == "object_ambiguous":
            arrays[name] = pa.array(column.values == 1, type=pa.bool_(), mask=mask)
        elif column.kind == "int":
            arrays[name] = pa.array(column.values, type=pa.int64(), mask=mask)
        else:
            arrays[name] = pa.array(column.values, type=pa.float64(), mask=mask)
    arrays[GEOMETRY_COLUMN] = point_wkb(links.scatterers.xyz)
    return pa.table(arrays)


def write_links_parquet_file(links: Links, path: str | os.PathLike[str]) -> Path:
    """Write ``links.parquet`` to ``path`` (not atomically: the caller renames it)."""
    return write_geoparquet(links_arrow_table(links), path, GEOMETRY_COLUMN,
                            links.scatterers.xyz, require_crs(links))


def write_links_gpkg_file(links: Links, path: str | os.PathLike[str]) -> Path:
    """Write ``links.gpkg`` (layer ``links``) to ``path`` (not atomically)."""
    return write_geopackage(links_arrow_table(links), path, LINKS_LAYER, GEOMETRY_COLUMN,
                            require_crs(links))
