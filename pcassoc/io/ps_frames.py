"""The frames a table of scatterers is delivered in, and the move into them.

The CRS of the table's positions and the target CRS (the LiDAR's, projected in metres)
are checked (:func:`delivery_frames`, :func:`check_geographic`); :func:`to_target` moves
the positions, covariances and lines of sight from the one to the other.

Positions move from the table's CRS to the target CRS with pyproj (cached, accurate
transformers only: a ballpark route is refused).  A covariance in the source CRS's axes
moves with the Jacobian of that transformation (central differences of ±1 m); an ENU
covariance and the line of sight move with the Jacobian of ENU → the target CRS's axes at
the scatterer, which is where the degrees of a geographic table are handled: 1 m
east/north is converted to degrees with the ellipsoid's radii of curvature and projected,
so meridian convergence and the projection's scale are included.  Up maps to z with slope
one; the ≈ 1e-5 tilt between ellipsoid and geoid normals is neglected.  Both Jacobians are
evaluated once per 100 m cube, at its first scatterer (they change by ≈ 1e-5 over that
distance), so a dense city table costs one transformation of its positions.  Against the
exact ENU → ECEF → RD New + NAP linearisation the covariances agree to ≈ 1e-5 (relative).

The readers of scatterer tables and PS products (:mod:`pcassoc.sar.ps_table`,
:mod:`pcassoc.sar.ps_products`) share these steps: they are geodesy on a parsed table
(errors name its file, row and column), with no model of the radar in them.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pyproj

from ..constants import WGS84_3D_CRS
from ..errors import CrsError
from ..geodesy.crs import (
    crs_from_user_input,
    horizontal_crs,
    horizontal_unit_m,
    transformer,
    vertical_unit_m,
)
from ..geodesy.reproject import reproject_points
from ..types import Points
from .table_files import Table, first_failing

__all__ = ["check_geographic", "delivery_frames", "to_target"]

#: step of the central differences of a transformation's Jacobian, metres
_STEP_M = 1.0
#: Jacobians are evaluated once per cell of this size (at its first scatterer), metres:
#: the maps' derivatives change by ≈ 1e-5 over it (Earth radius 6.4e6 m)
_CELL_M = 100.0


def delivery_frames(crs: object, target_crs: object, geographic_columns: bool, path: Path
            ) -> tuple[pyproj.CRS | None, pyproj.CRS | None]:
    """(source, target) CRSs; both None for a table without any CRS."""
    source = crs_from_user_input(crs, f"{path}: crs") if crs is not None else None
    target = (crs_from_user_input(target_crs, f"{path}: target CRS")
              if target_crs is not None else None)
    if source is None:
        source = pyproj.CRS(WGS84_3D_CRS) if geographic_columns else target
    if geographic_columns and source is not None and not source.is_geographic:
        raise CrsError(f"{path}: lon, lat, h columns need a geographic CRS, but the table's "
                       f"CRS is {source.name!r}; name the columns x, y, z")
    if source is not None and source.is_geographic and len(source.axis_info) == 2:
        source = source.to_3d()  # h is the ellipsoidal height
    if target is None:
        target = source
    if target is None:
        return None, None
    horizontal = horizontal_crs(target)
    if not horizontal.is_projected or horizontal_unit_m(target) != 1.0 \
            or vertical_unit_m(target) not in (None, 1.0):
        kind = "geographic (degrees)" if horizontal.is_geographic else "not projected in metres"
        raise CrsError(f"{path}: scatterers are delivered in a projected CRS in metres, but "
                       f"{target.name!r} is {kind}; give target_crs, the LiDAR's CRS (e.g. "
                       "EPSG:7415)")
    if not source.is_geographic and (horizontal_unit_m(source) != 1.0
                                     or vertical_unit_m(source) not in (None, 1.0)):
        raise CrsError(f"{path}: the table's CRS {source.name!r} is not in metres; give "
                       "positions in a metric CRS")
    return source, target


def check_geographic(table: Table, lon_deg: np.ndarray, lat_deg: np.ndarray,
                      names: Sequence[str], source: pyproj.CRS) -> None:
    for values, name, limit, low in ((lat_deg, names[1], 90.0, -90.0),
                                     (lon_deg, names[0], 360.0, -180.0)):
        bad = (values < low) | (values > limit)
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            raise CrsError(
                f"{table.where(row, name)}: {float(values[row])} is not a "
                f"{'latitude' if name == names[1] else 'longitude'} in degrees "
                f"({low:g} … {limit:g}), though the table's CRS {source.name!r} is "
                "geographic; are the coordinates projected (e.g. RD New, crs='EPSG:7415')?"
            )


def _reproject(xyz: np.ndarray, source: pyproj.CRS, target: pyproj.CRS, table: Table,
               columns: Sequence[str], rows: np.ndarray | None = None) -> np.ndarray:
    """(N, 3) positions moved from ``source`` to ``target`` by
    :func:`~pcassoc.geodesy.reproject.reproject_points` (its height rules); ``rows``: the
    table row of each position, for messages (default 0 … N-1)."""
    if source.equals(target):
        return xyz

    def move(part: np.ndarray) -> np.ndarray:
        n = len(part)
        points = Points(part, np.zeros(n, np.uint8), np.ones(n), np.zeros(n, np.int32), (),
                        source)
        return reproject_points(points, target).xyz

    try:
        move(xyz[:0])  # whole-table refusals: ballpark routes, unknown height datum
    except CrsError as error:
        raise CrsError(f"{table.path}: {error}") from None
    try:
        return move(xyz)
    except CrsError:
        def fails(start: int, stop: int) -> bool:
            try:
                move(xyz[start:stop])
            except CrsError:
                return True
            return False

        row = first_failing(len(xyz), fails)
        raise CrsError(
            f"{table.where(row if rows is None else int(rows[row]), ', '.join(columns))}: "
            f"{tuple(xyz[row].round(6).tolist())} "
            f"cannot be transformed from {source.name!r} to {target.name!r} (outside the "
            "area the transformation covers); is the table's CRS right?"
        ) from None


def _per_cell(xyz: np.ndarray, evaluate: Callable[[np.ndarray, np.ndarray], np.ndarray]
              ) -> np.ndarray:
    """(N, 3, 3) Jacobians of positions ``xyz`` (N, 3) m, from ``evaluate(xyz_m, rows)`` at
    the first scatterer of each :data:`_CELL_M` cube (``rows``: their table rows)."""
    keys = np.floor(xyz / _CELL_M).astype(np.int64)
    keys -= keys.min(axis=0)
    span = keys.max(axis=0) + 1
    flat = (keys[:, 0] * span[1] + keys[:, 1]) * span[2] + keys[:, 2]
    _, first, inverse = np.unique(flat, return_index=True, return_inverse=True)
    return evaluate(xyz[first], first)[inverse]


def _crs_jacobian(xyz: np.ndarray, rows: np.ndarray, source: pyproj.CRS, target: pyproj.CRS,
                  table: Table, columns: Sequence[str]) -> np.ndarray:
    """(M, 3, 3) ∂(target x, y, z)/∂(source x, y, z) at ``xyz`` (M, 3), central differences."""
    jacobian = np.empty((len(xyz), 3, 3))
    for axis in range(3):
        step = np.zeros(3)
        step[axis] = _STEP_M
        jacobian[:, :, axis] = (_reproject(xyz + step, source, target, table, columns, rows)
                                - _reproject(xyz - step, source, target, table, columns, rows)
                                ) / (2 * _STEP_M)
    return jacobian


def _enu_jacobian(xyz: np.ndarray, crs: pyproj.CRS) -> np.ndarray:
    """(M, 3, 3) ∂(x, y, z)/∂(east, north, up) of a projected metric CRS at ``xyz`` (M, 3).

    The horizontal block by central differences: ±1 m east and north on the CRS's own
    ellipsoid (radii of curvature at the point's latitude, z taken as the height), then
    projected.  z changes one-to-one with up and not with east or north (the geoid's
    tilt, ≈ 1e-5, is neglected); x, y do not change with up.
    """
    horizontal = horizontal_crs(crs)
    geographic = horizontal.geodetic_crs
    lon, lat = transformer(horizontal, geographic).transform(xyz[:, 0], xyz[:, 1])
    ellipsoid = geographic.ellipsoid
    a = ellipsoid.semi_major_metre
    e2 = 1.0 - (ellipsoid.semi_minor_metre / a) ** 2
    phi = np.radians(lat)
    w = np.sqrt(1.0 - e2 * np.sin(phi) ** 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        dlat_deg = np.degrees(_STEP_M / (a * (1.0 - e2) / w**3 + xyz[:, 2]))
        dlon_deg = np.degrees(_STEP_M / ((a / w + xyz[:, 2]) * np.cos(phi)))
    x, y = transformer(geographic, horizontal).transform(
        np.concatenate([lon + dlon_deg, lon - dlon_deg, lon, lon]),
        np.concatenate([lat, lat, lat + dlat_deg, lat - dlat_deg]))
    x, y = np.asarray(x).reshape(4, -1), np.asarray(y).reshape(4, -1)
    jacobian = np.zeros((len(xyz), 3, 3))
    jacobian[:, 0, 0], jacobian[:, 1, 0] = (x[0] - x[1]) / 2, (y[0] - y[1]) / 2
    jacobian[:, 0, 1], jacobian[:, 1, 1] = (x[2] - x[3]) / 2, (y[2] - y[3]) / 2
    jacobian[:, 2, 2] = 1.0
    return jacobian


def to_target(table: Table, position: Sequence[str], xyz_in: np.ndarray,
               cov_in: np.ndarray, cov_is_enu: bool, look_enu: np.ndarray | None,
               source: pyproj.CRS, target: pyproj.CRS
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Positions (N, 3) m, covariances (N, 3, 3) m² and unit lines of sight (N, 3) or None
    in ``target`` (see the module doc's Frames)."""
    xyz = _reproject(xyz_in, source, target, table, position)
    enu = None
    if cov_is_enu or look_enu is not None:
        enu = _per_cell(xyz, lambda at, rows: _enu_jacobian(at, target))
    if cov_is_enu:
        jacobian = enu
    elif not source.equals(target):
        jacobian = _per_cell(xyz_in, lambda at, rows: _crs_jacobian(
            at, rows, source, target, table, position))
    else:
        jacobian = None
    cov = cov_in if jacobian is None else jacobian @ cov_in @ np.swapaxes(jacobian, 1, 2)
    cov = 0.5 * (cov + np.swapaxes(cov, 1, 2))
    finite = np.isfinite(cov).all(axis=(1, 2))
    look = None
    if look_enu is not None:
        look = np.einsum("nij,nj->ni", enu, look_enu)
        with np.errstate(invalid="ignore", divide="ignore"):
            look /= np.linalg.norm(look, axis=1)[:, None]
        finite &= np.isfinite(look).all(axis=1)
    if not finite.all():
        row = int(np.flatnonzero(~finite)[0])
        raise CrsError(f"{table.where(row, ', '.join(position))}: the covariance cannot be "
                       f"transformed to {target.name!r} there (e.g. at a pole)")
    return xyz, cov, look
