"""GeoPackage layers, written through pyogrio (GDAL's GPKG driver).

:func:`write_geopackage` writes an Arrow table whose geometry column holds WKB (3-D
points, :func:`~pcassoc.formats.geoparquet.point_wkb`, or polygons) as one layer of a new
GeoPackage: the other columns keep their Arrow types (int64 as Integer64, float64 as
Real, strings as String, booleans as Integer(Boolean), nulls as NULL), the CRS is written
to ``gpkg_spatial_ref_sys`` (an EPSG code when GDAL finds one, e.g. 7415 for RD New + NAP),
and GDAL adds the R-tree spatial index.  QGIS, GeoPandas and pyogrio open it directly.
The table may come as consecutive tables of its rows: GDAL reads them one at a time
from one Arrow stream, so the layer is never held whole in memory.
GDAL stamps the file with the time it was written (``gpkg_contents.last_change``), so
two writes of the same table are not byte-identical.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Iterable, Iterator
from pathlib import Path

import pyarrow as pa

__all__ = ["write_geopackage"]


def _record_batches(held: list[pa.Table], tables: Iterator[pa.Table]
                    ) -> Iterator[pa.RecordBatch]:
    """The record batches of the table in ``held`` (taken out of it), then of each of
    ``tables``: each table let go of before the next one is made."""
    table = held.pop()
    while table is not None:
        batches, table = table.to_batches(), None
        while batches:
            yield batches.pop(0)
        table = next(tables, None)


def write_geopackage(tables: pa.Table | Iterable[pa.Table], path: str | os.PathLike[str],
                     layer: str, column: str, crs, geometry_type: str = "Point Z") -> Path:
    """Write ``tables`` as the layer ``layer`` of a new GeoPackage at ``path``
    (``column``: its WKB geometry, of ``geometry_type``, e.g. ``"MultiPolygon"``; ``crs``:
    a :class:`pyproj.CRS`, written as WKT); returns ``path``.  ``tables``: one table, or
    its rows in order as tables of one schema (the first one's), the same layer either
    way.

    Examples
    --------
    >>> import tempfile, numpy as np, pyproj, pyogrio
    >>> from pcassoc.formats.geoparquet import point_wkb
    >>> table = pa.table({"id": ["a"], "geometry": point_wkb(np.array([[1.0, 2.0, 3.0]]))})
    >>> path = write_geopackage(table, Path(tempfile.mkdtemp()) / "p.gpkg", "points",
    ...                         "geometry", pyproj.CRS("EPSG:7415"))
    >>> info = pyogrio.read_info(path, layer="points")
    >>> info["geometry_type"], info["crs"], info["features"]
    ('Point Z', 'EPSG:7415', 1)
    """
    import pyogrio  # imported here: GDAL loads in ~0.2 s, only for GeoPackage output

    tables = iter([tables] if isinstance(tables, pa.Table) else tables)
    first = next(tables, None)
    if first is None:
        raise ValueError("tables: expected at least one table (its schema is the layer's)")
    stream = pa.RecordBatchReader.from_batches(first.schema, _record_batches([first], tables))
    del first
    with warnings.catch_warnings():
        # a temporary file's name (renamed to *.gpkg once complete) does not end in .gpkg
        warnings.filterwarnings("ignore", message="The filename extension should be")
        pyogrio.write_arrow(stream, str(path), layer=layer, driver="GPKG",
                            geometry_name=column, geometry_type=geometry_type,
                            crs=crs.to_wkt())
    return Path(path)
