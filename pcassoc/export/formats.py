"""Pieces of the output formats shared by every writer of :mod:`pcassoc.export`.

GeoJSON numbers and positions (:func:`json_number`, :func:`wgs84_positions`,
:func:`rounded_positions`, :func:`height_members`), the binary little-endian PLY header
(:func:`ply_header`, :func:`ply_properties`, :func:`crs_comment`) and plain text files
(:func:`write_text`).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pyproj

from ..constants import WGS84_3D_CRS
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

#: GeoJSON positions: 1e-8 degree (about 1 mm) and 1e-4 m in height.
LONLAT_DECIMALS = 8
HEIGHT_DECIMALS = 4
#: PLY property type of each NumPy dtype string (packed little-endian records).
PLY_TYPE_NAMES = {"<f8": "double", "<i4": "int", "|u1": "uchar"}


# --------------------------------------------------------------------------- text


def json_number(value: float, decimals: int | None = None) -> float | None:
    """A JSON-safe float (``None`` for NaN/inf, which JSON cannot hold).

    Examples
    --------
    >>> json_number(1.23456789, 3), json_number(float("nan")), json_number(2)
    (1.235, None, 2.0)
    """
    value = float(value)
    if not np.isfinite(value):
        return None
    return round(value, decimals) if decimals is not None else value


def write_text(text: str, path: Path) -> None:
    """Write ``text`` to ``path`` as UTF-8, verbatim (no newline translation)."""
    write_text_chunks([text], path)


def write_text_chunks(chunks: Iterable[str], path: Path) -> None:
    """Write text chunks to ``path`` as UTF-8, verbatim, one after another (the text of
    a large output need never be held whole)."""
    with open(path, "w", encoding="utf-8", newline="") as handle:
        for chunk in chunks:
            handle.write(chunk)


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


def rounded_positions(lonlat: np.ndarray, height: np.ndarray | None) -> np.ndarray:
    """(N, 2) or (N, 3) GeoJSON positions: lon/lat to 1e-8 degree, heights to 1e-4 m.

    Examples
    --------
    >>> rounded_positions(np.array([[4.123456789, 52.0]]), np.array([43.21234])).tolist()
    [[4.12345679, 52.0, 43.2123]]
    """
    positions = np.round(lonlat, LONLAT_DECIMALS)
    if height is not None:
        positions = np.column_stack([positions, np.round(height, HEIGHT_DECIMALS)])
    return positions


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


# --------------------------------------------------------------------------- PLY


def crs_comment(crs: pyproj.CRS) -> str:
    """The ``crs`` comment of a PLY header: ``EPSG:code``, or the CRS name, on one line.

    Examples
    --------
    >>> crs_comment(pyproj.CRS("EPSG:7415"))
    'crs EPSG:7415'
    """
    crs_text = crs.to_string() if crs.to_epsg() else crs.name
    return "crs " + " ".join(crs_text.split())


def ply_properties(dtype: np.dtype) -> list[str]:
    """``property <type> <name>`` header lines of a packed record dtype, in its order.

    Examples
    --------
    >>> ply_properties(np.dtype([("x", "<f8"), ("id", "<i4")]))
    ['property double x', 'property int id']
    """
    return [f"property {PLY_TYPE_NAMES[dtype[name].str]} {name}" for name in dtype.names]


def ply_header(comments: list[str], elements: list[tuple[str, int, list[str]]],
               crs: pyproj.CRS | None = None) -> bytes:
    """A binary little-endian PLY header.

    Parameters
    ----------
    comments : list of str
        Comment lines, without the ``comment`` keyword.
    elements : list of (name, count, property lines)
        The elements in file order (see :func:`ply_properties`).
    crs : pyproj.CRS, optional
        When given, a last comment names it (:func:`crs_comment`).

    Examples
    --------
    >>> header = ply_header(["hi"], [("vertex", 2, ["property double x"])])
    >>> header.decode("ascii").splitlines()[2:]
    ['comment hi', 'element vertex 2', 'property double x', 'end_header']
    """
    lines = ["ply", "format binary_little_endian 1.0", *("comment " + c for c in comments)]
    if crs is not None:
        lines.append("comment " + crs_comment(crs))
    for name, count, properties in elements:
        lines += [f"element {name} {count}", *properties]
    lines.append("end_header")
    return ("\n".join(lines) + "\n").encode("ascii")
