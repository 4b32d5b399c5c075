"""Read a table of positioned scatterers (the input of ``pcassoc link``).

CSV with a header row (``.csv``, ``.txt``; comma-separated) or Parquet (``.parquet``,
``.pq``), chosen by the file's extension.  One row per scatterer; columns (units in the
names, frames after the table):

===================================  =====================================================
``id``                               scatterer id (text, unique, not empty)
``x, y, z``                          position in the table's CRS (metres; a geographic
                                     CRS takes x = longitude, y = latitude in degrees and
                                     z = ellipsoidal height)
*or* ``lon, lat, h``                 longitude, latitude (degrees) and ellipsoidal height
                                     (m); the CRS defaults to EPSG:4979 (WGS84 3-D)
``cxx, cxy, cxz, cyy, cyz, czz``     covariance, m², in the axes of the position CRS
                                     (local east, north, up metres for geographic
                                     positions); symmetric positive definite
*or* ``sigma_r, sigma_a, sigma_c``   1-sigma radar precision in range, azimuth and cross
(also ``sigma_r_m`` …)               range, m (> 0); needs the two angles below
``incidence_deg, heading_deg``       local incidence θ in (0°, 90°) and heading α_h of
                                     the track (clockwise from true north): give the
                                     line of sight, and the covariance of the sigma form
                                     (paper Table I)
``look``                             optional, with the angles: ``right`` (default) or
                                     ``left``-looking sensor, per row
``d_YYYYMMDD``                       optional: the line-of-sight displacement at that
                                     date, metres, positive towards the sensor (as
                                     DePSI writes it); empty cells are missing epochs.
                                     They become :attr:`Scatterers.series`
===================================  =====================================================

Every other column is carried along as text in :attr:`Scatterers.extra` (so the table
``pcassoc position`` writes, with its radar columns, reads unchanged).  When both
covariance forms are present the explicit ``cxx`` … ``czz`` win and the sigmas are carried
along.

Frames.  The sigma form gives ``Q = J diag(σ_r², σ_a², σ_c²) Jᵀ`` with J from
:func:`~pcassoc.sar.covariance.jacobian_from_angles`: a covariance in local east, north,
up (ENU) metres at the scatterer, and the line of sight (from the sensor to the target)
is J's range column.  Positions move from the table's CRS to the target CRS with pyproj
(cached, accurate transformers only: a ballpark route is refused).  A covariance in the
source CRS's axes moves with the Jacobian of that transformation (central differences of
±1 m); an ENU covariance and the line of sight move with the Jacobian of ENU → the target
CRS's axes at the scatterer, which is where the degrees of a geographic table are
handled: 1 m east/north is converted to degrees with the ellipsoid's radii of curvature
and projected, so meridian convergence and the projection's scale are included.  Up maps
to z with slope one; the ≈ 1e-5 tilt between ellipsoid and geoid normals is neglected.
Both Jacobians are evaluated once per 100 m cube, at its first scatterer (they change by
≈ 1e-5 over that distance), so a dense city table costs one transformation of its
positions.  Against the exact ENU → ECEF → RD New + NAP linearisation the covariances
agree to ≈ 1e-5 (relative).

Rows are numbered as in a text editor for CSV (the header is row 1, the first
scatterer row 2; blank lines are skipped) and from 1 for Parquet.  A missing column, an
unparsable, missing, NaN or infinite value, a duplicate id, an empty table, a covariance
that is not positive definite, a sigma ≤ 0, an incidence outside (0°, 90°), a look other
than right/left, or a coordinate its CRS cannot hold is one
:class:`~pcassoc.errors.InputError` (:class:`~pcassoc.errors.CrsError` for CRS problems)
naming the file, row and column.

The table reading (:func:`read_table`, :class:`Table`, from
:mod:`pcassoc.io.table_files`), the delivery frames
(:func:`delivery_frames`), the ids (:func:`scatterer_ids`) and the move to the target CRS
(:func:`to_target`) are shared with the readers of PSI products
(:mod:`pcassoc.io.ps_products`).
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pyarrow.compute as pc
import pyproj

from ..constants import WGS84_3D_CRS
from ..errors import CrsError, InputError
from ..geodesy.crs import (
    crs_from_user_input,
    horizontal_crs,
    horizontal_unit_m,
    transformer,
    vertical_unit_m,
)
from ..geodesy.reproject import reproject_points
from ..sar.covariance import jacobian_from_angles, radar_covariance
from ..types import COV6_COLUMNS, Points, Scatterers, matrix_from_cov6
from .series_columns import SeriesColumns, series_columns, series_from_columns
from .table_files import EXPECTED_COLUMNS, Table, first_failing, read_table

__all__ = ["Table", "check_geographic", "delivery_frames", "read_ps_table", "read_table",
           "scatterer_ids", "to_target"]

log = logging.getLogger(__name__)

_XYZ = ("x", "y", "z")
_LON_LAT_H = ("lon", "lat", "h")
_SIGMAS = ("sigma_r", "sigma_a", "sigma_c")
_ANGLES = ("incidence_deg", "heading_deg")
_LOOK = "look"
#: displacement epochs of a pcassoc table: ``d_YYYYMMDD``, metres
TABLE_SERIES = SeriesColumns(r"d_(\d{8})", "m")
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


def _check_positive_definite(table: Table, cov6: np.ndarray) -> None:
    a, b, c, d, e, f = cov6.T
    # Sylvester's criterion on the leading minors: zero variance is not positive definite
    minor2 = a * d - b * b
    det = a * (d * f - e * e) - b * (b * f - c * e) + c * (b * e - c * d)
    bad = ~((a > 0) & (minor2 > 0) & (det > 0))
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        smallest = np.linalg.eigvalsh(matrix_from_cov6(cov6[row:row + 1]))[0, 0]
        raise InputError(f"{table.where(row, ', '.join(COV6_COLUMNS))}: the covariance is not "
                         f"positive definite (smallest eigenvalue {smallest:.3g} m²)")


def scatterer_ids(table: Table, name: str = "id") -> tuple[str, ...]:
    """The ids of column ``name``: not empty, unique (else an error naming the row)."""
    column = table.text_column(name)
    empty = pc.equal(pc.utf8_length(column), 0).to_numpy(zero_copy_only=False)
    if empty.any():
        raise InputError(f"{table.where(int(np.flatnonzero(empty)[0]), name)}: empty id")
    if pc.count_distinct(column).as_py() < len(column):
        ids = table.texts(name)
        order = np.argsort(ids, kind="stable")
        ordered = ids[order]
        row = int(order[1:][ordered[1:] == ordered[:-1]].min())
        first = int(np.flatnonzero(ids == ids[row])[0])
        raise InputError(f"{table.where(row, name)}: duplicate id {str(ids[row])!r} (first "
                         f"at row {first + table.first_row})")
    return tuple(column.to_pylist())


def _sigma_columns(table: Table) -> list[str] | None:
    """The three sigma column names present (plain or ``_m``), or None when none is."""
    names = set(table.names)
    found = []
    for plain in _SIGMAS:
        given = [name for name in (plain, f"{plain}_m") if name in names]
        if len(given) == 2:
            raise InputError(f"{table.path}: both {plain} and {plain}_m columns; keep one")
        found.append(given[0] if given else None)
    if all(name is None for name in found):
        return None
    missing = [plain for plain, name in zip(_SIGMAS, found) if name is None]
    if missing:
        raise InputError(f"{table.path}: missing column(s) {', '.join(missing)} (or "
                         f"{', '.join(m + '_m' for m in missing)}); expected "
                         f"{EXPECTED_COLUMNS}")
    return found


def _radar_jacobian(table: Table) -> np.ndarray:
    """(N, 3, 3) Table I Jacobian ∂(e, n, u)/∂(r, a, c) of the angle (and look) columns."""
    incidence_deg = table.numbers("incidence_deg")
    heading_deg = table.numbers("heading_deg")
    bad = ~((incidence_deg > 0) & (incidence_deg < 90))
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise InputError(f"{table.where(row, 'incidence_deg')}: expected an incidence in "
                         f"(0, 90) degrees, got {incidence_deg[row]:g}")
    jacobian = jacobian_from_angles(heading_deg, incidence_deg, "right")
    if _LOOK in table.names:
        side = np.char.lower(np.char.strip(table.texts(_LOOK)))
        bad = ~np.isin(side, ("right", "left"))
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            raise InputError(f"{table.where(row, _LOOK)}: expected right or left, got "
                             f"{side[row]!r}")
        left = side == "left"
        if left.any():
            jacobian[left] = jacobian_from_angles(heading_deg[left], incidence_deg[left],
                                                  "left")
    return jacobian


def _input_covariance(table: Table, has_cov6: bool, sigmas: list[str] | None,
                      radar_jacobian: np.ndarray | None, geographic: bool
                      ) -> tuple[np.ndarray, bool, set[str]]:
    """(N, 3, 3) covariance as the table gives it (m²), whether it is in local ENU (else
    in the position CRS's axes), and the columns used."""
    if has_cov6:
        cov6 = np.column_stack([table.numbers(name) for name in COV6_COLUMNS])
        _check_positive_definite(table, cov6)
        if sigmas is not None:
            log.info("%s: using the cxx … czz covariance; the sigma columns are carried along",
                     table.path)
        return matrix_from_cov6(cov6), geographic, set(COV6_COLUMNS)
    values = [table.numbers(name) for name in sigmas]
    for name, sigma in zip(sigmas, values):
        if (sigma <= 0).any():
            row = int(np.flatnonzero(sigma <= 0)[0])
            raise InputError(f"{table.where(row, name)}: expected a precision > 0 m, got "
                             f"{sigma[row]:g}")
    return radar_covariance(*values, radar_jacobian), True, set(sigmas)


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


def read_ps_table(path: str | os.PathLike[str], *, crs: object = None,
                  target_crs: object = None) -> Scatterers:
    """Read a table of positioned scatterers (format in the module doc).

    Parameters
    ----------
    path : path-like
        ``.csv`` / ``.txt`` (header row) or ``.parquet`` / ``.pq``.
    crs : CRS-like, optional
        CRS of the table's coordinates (anything pyproj accepts).  Default: EPSG:4979 for
        ``lon, lat, h`` columns, else ``target_crs``.
    target_crs : CRS-like, optional
        CRS to deliver the scatterers in (the LiDAR's), projected in metres.  Default: the
        table's CRS.  Without either CRS the table is read as it is (``crs`` None), its
        x, y, z taken as local east, north, up for the angle columns.

    Returns
    -------
    Scatterers
        ``xyz`` (N, 3) m and ``cov`` (N, 3, 3) m² in ``target_crs``; ``look`` (N, 3) unit
        vectors from the sensor to each scatterer in the target's axes when the table
        has the angle columns, else None; ``extra`` the other columns as (N,) str arrays.

    Raises
    ------
    InputError
        For a bad file or value, naming the file, row and column.
    CrsError
        For an unusable CRS (a geographic target, no accurate route offline) or
        coordinates the CRS cannot hold.

    Examples
    --------
    >>> import tempfile
    >>> table = Path(tempfile.mkdtemp()) / "ps.csv"
    >>> _ = table.write_text("id,x,y,z,sigma_r,sigma_a,sigma_c,incidence_deg,heading_deg\\n"
    ...                      "PS1,84400,447400,10,0.15,0.12,1.8,24.2,196.2\\n")
    >>> ps = read_ps_table(table)  # no CRS: x, y, z are local east, north, up
    >>> np.sqrt(np.diag(ps.cov[0])).round(3).tolist()  # σ east, north, up (m)
    [1.578, 0.473, 0.75]
    >>> ps.look[0].round(3).tolist()
    [-0.394, 0.114, -0.912]
    """
    path = Path(path)
    table = read_table(path)
    names = set(table.names)
    has_xyz, has_geo = names & set(_XYZ), names & set(_LON_LAT_H)
    if has_xyz and has_geo:
        raise InputError(f"{path}: both x, y, z and lon, lat, h columns; keep one position")
    position = _LON_LAT_H if has_geo else _XYZ
    has_cov6 = names & set(COV6_COLUMNS)
    sigmas = _sigma_columns(table)
    needed = ["id", *position, *(COV6_COLUMNS if has_cov6 or sigmas is None else ())]
    if (sigmas is not None and not has_cov6) or names & set(_ANGLES):
        needed += _ANGLES
    missing = [name for name in needed if name not in names]
    if missing:
        raise InputError(f"{path}: missing column(s) {', '.join(missing)}; expected "
                         f"{EXPECTED_COLUMNS}; header is "
                         f"{', '.join(table.names) or '(empty)'}")
    if len(table) == 0:
        raise InputError(f"{path}: the table has no rows")

    source, target = delivery_frames(crs, target_crs, bool(has_geo), path)
    ids = scatterer_ids(table)
    xyz_in = np.column_stack([table.numbers(name) for name in position])
    if source is not None and source.is_geographic:
        check_geographic(table, xyz_in[:, 0], xyz_in[:, 1], position, source)
    radar_jacobian = _radar_jacobian(table) if _ANGLES[0] in names else None
    cov_in, cov_is_enu, used = _input_covariance(table, bool(has_cov6), sigmas, radar_jacobian,
                                                 source is not None and source.is_geographic)
    used |= {"id", *position}
    if radar_jacobian is not None:
        used |= {*_ANGLES, _LOOK}
    look_enu = None if radar_jacobian is None else radar_jacobian[:, :, 0].copy()
    if target is None:  # no CRS at all: the table's axes are taken as east, north, up
        xyz, cov, look = xyz_in, cov_in, look_enu
    else:
        xyz, cov, look = to_target(table, position, xyz_in, cov_in, cov_is_enu, look_enu,
                                    source, target)
    epochs = series_columns(table, TABLE_SERIES)
    used |= {name for name, _ in epochs}
    series = series_from_columns(table, epochs, TABLE_SERIES.unit, np.arange(len(table)))
    extra = {name: table.texts(name) for name in table.names if name not in used}
    log.info("%s: %d scatterers%s%s", path, len(ids),
             f" in {target.name}" if target is not None else "",
             f", series of {len(epochs)} epochs" if epochs else "")
    return Scatterers(ids=ids, xyz=xyz, cov=cov, look=look, extra=extra,
                      crs=target, source=str(path), series=series)
