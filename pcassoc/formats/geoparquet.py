"""GeoParquet 1.1 files of 3-D points, and the WKB those points are stored as.

:func:`point_wkb` encodes (N, 3) positions as ISO WKB ``Point Z`` (little-endian, type
1001, three doubles: 29 bytes a point); :func:`write_geoparquet` writes an Arrow table
holding such a column as Parquet with the GeoParquet 1.1 ``geo`` metadata: the version,
the primary geometry column, its encoding (WKB), its geometry types (``["Point Z"]``),
its CRS as PROJJSON and its bounding box (``[xmin, ymin, zmin, xmax, ymax, zmax]``).
The table may come as consecutive tables of its rows, each written (and released) as
a row group of its own, so a file of millions of rows is never held whole in memory.
GeoPandas (``read_parquet``), GDAL's Parquet driver and QGIS read such files as a point
layer in that CRS; pyarrow reads the columns and the metadata.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

__all__ = ["GEOPARQUET_VERSION", "POINT_Z_WKB_TYPE", "geo_metadata", "point_wkb",
           "write_geoparquet"]

GEOPARQUET_VERSION = "1.1.0"
#: ISO WKB geometry type code of a 3-D point
POINT_Z_WKB_TYPE = 1001
#: Types written plain, without a dictionary, in a file of several row groups.  A row
#: group's dictionary holds at most 1 MiB (pyarrow's limit), 131,072 doubles: one group
#: of a million distinct doubles falls back to plain encoding after that many, but
#: groups of about that size would each keep a dictionary of all their values (a file
#: about a fifth larger, written in nearly twice the time).
_PLAIN_TYPES = (pa.float64(), pa.binary())
_POINT_Z = np.dtype([("order", "u1"), ("type", "<u4"), ("x", "<f8"), ("y", "<f8"),
                     ("z", "<f8")])


def point_wkb(xyz: np.ndarray) -> pa.Array:
    """(N,) Arrow binary array: each (N, 3) position as little-endian ISO WKB Point Z.

    Examples
    --------
    >>> wkb = point_wkb(np.array([[1.0, 2.0, 3.0]]))
    >>> len(wkb[0].as_py()), wkb[0].as_py()[:5].hex()
    (29, '01e9030000')
    """
    xyz = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
    records = np.empty(len(xyz), dtype=_POINT_Z)
    records["order"], records["type"] = 1, POINT_Z_WKB_TYPE
    records["x"], records["y"], records["z"] = xyz.T
    offsets = np.arange(len(xyz) + 1, dtype=np.int32) * _POINT_Z.itemsize
    return pa.Array.from_buffers(pa.binary(), len(xyz),
                                 [None, pa.py_buffer(offsets), pa.py_buffer(records.tobytes())])


def geo_metadata(column: str, xyz: np.ndarray, crs) -> dict:
    """The GeoParquet ``geo`` metadata of a WKB Point Z column ``column`` holding the
    (N, 3) positions ``xyz`` in ``crs`` (a :class:`pyproj.CRS`, written as PROJJSON).

    Examples
    --------
    >>> import pyproj
    >>> meta = geo_metadata("geometry", np.array([[1.0, 2, 3], [4, 5, 6]]),
    ...                     pyproj.CRS("EPSG:7415"))
    >>> meta["version"], meta["columns"]["geometry"]["bbox"]
    ('1.1.0', [1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    >>> meta["columns"]["geometry"]["crs"]["id"]
    {'authority': 'EPSG', 'code': 7415}
    """
    xyz = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
    entry: dict[str, object] = {"encoding": "WKB", "geometry_types": ["Point Z"],
                                "crs": crs.to_json_dict()}
    if len(xyz):
        entry["bbox"] = [float(v) for v in np.concatenate([xyz.min(axis=0), xyz.max(axis=0)])]
    return {"version": GEOPARQUET_VERSION, "primary_column": column,
            "columns": {column: entry}}


def write_geoparquet(tables: pa.Table | Iterable[pa.Table], path: str | os.PathLike[str],
                     column: str, xyz: np.ndarray, crs) -> Path:
    """Write ``tables`` (its ``column`` the WKB of the (N, 3) positions ``xyz``, in
    ``crs``) to ``path`` as GeoParquet 1.1 (zstd-compressed); returns ``path``.

    ``tables`` is one table, or the table's rows in order as tables of one schema (the
    first one's), each written as its own row group (split further beyond pyarrow's
    limit of rows a group); ``xyz`` holds the positions of all rows (the ``bbox``).  One
    table gives the bytes :func:`pyarrow.parquet.write_table` writes for it.  When
    ``xyz`` has more rows than the first table, the float64 and binary columns are
    written without dictionary encoding (:data:`_PLAIN_TYPES`).

    Examples
    --------
    >>> import tempfile, pyproj
    >>> xyz = np.array([[85000.0, 446000.0, 5.0], [85001.0, 446002.0, 7.0]])
    >>> parts = [pa.table({"id": [k], "geometry": point_wkb(xyz[i:i + 1])})
    ...          for i, k in enumerate("ab")]
    >>> path = write_geoparquet(parts, Path(tempfile.mkdtemp()) / "p.parquet", "geometry",
    ...                         xyz, pyproj.CRS("EPSG:7415"))
    >>> json.loads(pq.read_schema(path).metadata[b"geo"])["columns"]["geometry"]["bbox"]
    [85000.0, 446000.0, 5.0, 85001.0, 446002.0, 7.0]
    >>> pq.ParquetFile(path).metadata.num_row_groups, pq.read_table(path)["id"].to_pylist()
    (2, ['a', 'b'])
    """
    tables = iter([tables] if isinstance(tables, pa.Table) else tables)
    table = next(tables, None)
    if table is None:
        raise ValueError("tables: expected at least one table (its schema is the file's)")
    metadata = dict(table.schema.metadata or {})
    metadata[b"geo"] = json.dumps(geo_metadata(column, xyz, crs)).encode()
    dictionary: bool | list[str] = True
    if len(np.asarray(xyz).reshape(-1, 3)) > table.num_rows:
        dictionary = [f.name for f in table.schema if f.type not in _PLAIN_TYPES]
    with pq.ParquetWriter(path, table.schema.with_metadata(metadata), compression="zstd",
                          use_dictionary=dictionary) as writer:
        while table is not None:
            writer.write_table(table)
            table = None  # released before the next one is made
            table = next(tables, None)
    return Path(path)
