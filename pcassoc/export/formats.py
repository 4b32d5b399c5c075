"""Pieces of the output formats shared by every writer of :mod:`pcassoc.export`.

What GeoJSON positions need of the CRS (:func:`wgs84_positions`, :func:`height_members`,
:func:`vertical_datum_name`) and plain text files (:func:`write_text`).  The encodings
themselves are in :mod:`pcassoc.formats`: GeoJSON numbers and positions
(:func:`json_number`, :func:`rounded_positions`) in :mod:`~pcassoc.formats.geojson`, the
binary little-endian PLY header (:func:`ply_header`, :func:`ply_properties`,
:func:`crs_comment`) in :mod:`~pcassoc.formats.ply`; their names are re-exported here.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pyproj

from ..constants import WGS84_3D_CRS
from ..formats.geojson import HEIGHT_DECIMALS, LONLAT_DECIMALS, json_number, rounded_positions
from ..formats.ply import PLY_TYPE_NAMES, crs_comment, ply_header, ply_properties
from ..geodesy.crs import to_wgs84

__all__ = [
    "HEIGHT_DECIMALS",
    "LONLAT_DECIMALS",
    "PLY_TYPE_NAMES",
    "crs_comment",
    "height_members",
    "json_number",
    "ply_header",
    "ply_properties",
    "rounded_positions",
    "vertical_datum_name",
    "wgs84_positions",
    "write_text",
]


# --------------------------------------------------------------------------- text


def write_text(text: str, path: Path) -> None:
    """Write ``text`` to ``path`` as UTF-8, verbatim (no newline translation)."""
    write_text_chunks([text], path)


def write_text_chunks(chunks: Iterable[str | bytes], path: Path) -> None:
    """Write text chunks (str, written as UTF-8, or bytes already encoded) to ``path``,
    verbatim, one after another (the text of a large output need never be held whole)."""
    with open(path, "wb") as handle:
        for chunk in chunks:
            handle.write(chunk.encode("utf-8") if isinstance(chunk, str) else chunk)


# --------------------------------------------------------------------------- GeoJSON


def vertical_datum_name(crs: pyproj.CRS) -> str:
    """Name of the vertical datum of the z coordinate in ``crs``.

    Examples
    --------
    >>> vertical_datum_name(pyproj.CRS("EPSG:7415"))
    'NAP height (EPSG:5709)'
    >>> vertical_datum_name(pyproj.CRS("EPSG:28992"))
    "unspecified ('Amersfoort / RD New' has no vertical axis)"
    """
    if crs.is_compound and len(crs.sub_crs_list) > 1:
        vertical = crs.sub_crs_list[1]
        code = vertical.to_epsg()
        return f"{vertical.name} (EPSG:{code})" if code else vertical.name
    if len(crs.axis_info) == 3:
        geodetic = crs.geodetic_crs
        name = geodetic.name if geodetic is not None else crs.name
        return f"{name} ellipsoidal height"
    return f"unspecified ({crs.name!r} has no vertical axis)"


def wgs84_positions(
    xyz: np.ndarray, crs: pyproj.CRS,
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """WGS84 lon/lat and, where accurate, ellipsoidal heights of N positions.

    Parameters
    ----------
    xyz : (N, 3) float64
        Positions in ``crs``, metres.
    crs : pyproj.CRS
        Their CRS.

    Returns
    -------
    lonlat : (N, 2) float64
        Degrees.
    height : (N,) float64 or None
        WGS84 ellipsoidal height (m), or ``None`` when
        :func:`~pcassoc.geodesy.crs.to_wgs84` has no accurate offline route to it.  For
        N = 0 the decision is the one a non-empty export would take, so the metadata of an
        empty file is the same.
    bad : (N,) bool
        Positions that did not transform (non-finite lon, lat or height).
    """
    if len(xyz):
        lonlat, height = to_wgs84(xyz, crs)
    else:
        lonlat = np.zeros((0, 2))
        height = None if to_wgs84(np.zeros((1, 3)), crs)[1] is None else np.zeros(0)
    bad = ~np.isfinite(lonlat).all(axis=1)
    if height is not None:
        bad |= ~np.isfinite(height)
    return lonlat, height, bad


def height_members(crs: pyproj.CRS, has_height: bool) -> dict[str, str | None]:
    """The foreign members (RFC 7946 §6.1) that say what the third coordinate is.

    ``coordinate_height`` (``None`` when the positions have no height) and
    ``height_datum`` (:func:`vertical_datum_name` of ``crs``).

    Examples
    --------
    >>> height_members(pyproj.CRS("EPSG:7415"), False)
    {'coordinate_height': None, 'height_datum': 'NAP height (EPSG:5709)'}
    """
    return {
        "coordinate_height": (
            f"ellipsoidal height, metres ({WGS84_3D_CRS})" if has_height else None
        ),
        "height_datum": vertical_datum_name(crs),
    }
