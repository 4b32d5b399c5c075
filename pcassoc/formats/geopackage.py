"""GeoPackage layers of 3-D points, written through pyogrio (GDAL's GPKG driver).

:func:`write_geopackage` writes an Arrow table whose geometry column holds WKB
``Point Z`` (:func:`~pcassoc.formats.geoparquet.point_wkb`) as one layer of a new
GeoPackage: the other columns keep their Arrow types (int64 as Integer64, float64 as
Real, strings as String, booleans as Integer(Boolean), nulls as NULL), the CRS is written
to ``gpkg_spatial_ref_sys`` (an EPSG code when GDAL finds one, e.g. 7415 for RD New + NAP),
and GDAL adds the R-tree spatial index.  QGIS, GeoPandas and pyogrio open it directly.
GDAL stamps the file with the time it was written (``gpkg_contents.last_change``), so
two writes of the same table are not byte-identical.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import pyarrow as pa

__all__ = ["write_geopackage"]


def write_geopackage(table: pa.Table, path: str | os.PathLike[str], layer: str,
                     column: str, crs) -> Path:
    """Write ``table`` as the point layer ``layer`` of a new GeoPackage at ``path``
    (``column``: its WKB Point Z geometry; ``crs``: a :class:`pyproj.CRS`, written as
    WKT); returns ``path``.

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

    with warnings.catch_warnings():
        # a temporary file's name (renamed to *.gpkg once complete) does not end in .gpkg
        warnings.filterwarnings("ignore", message="The filename extension should be")
        pyogrio.write_arrow(table, str(path), layer=layer, driver="GPKG",
                            geometry_name=column, geometry_type="Point Z", crs=crs.to_wkt())
    return Path(path)
