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
is J's range column.  The positions, that covariance (or the table's own, in the axes
of its CRS) and the line of sight then move to the target CRS as
:mod:`pcassoc.io.ps_frames` describes (accurate transformations only; Jacobians once per
100 m cube).

Rows are numbered as in a text editor for CSV (the header is row 1, the first
scatterer row 2; blank lines are skipped) and from 1 for Parquet.  A missing column, an
unparsable, missing, NaN or infinite value, a duplicate id, an empty table, a covariance
that is not positive definite, a sigma ≤ 0, an incidence outside (0°, 90°), a look other
than right/left, or a coordinate its CRS cannot hold is one
:class:`~pcassoc.errors.InputError` (:class:`~pcassoc.errors.CrsError` for CRS problems)
naming the file, row and column.

Why on the radar side: the sigma form's covariance is the radar's model
(:mod:`pcassoc.sar.covariance`), made between the checks of the file, whose order decides
which error a table with several faults gets.  The parsing the reader shares with the
product readers (:mod:`pcassoc.sar.ps_products`) is in :mod:`pcassoc.io`: the table
(:func:`~pcassoc.io.table_files.read_table`), its ids
(:func:`~pcassoc.io.table_files.scatterer_ids`), the displacement columns
(:mod:`pcassoc.io.series_columns`) and the frames (:mod:`pcassoc.io.ps_frames`).
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io.ps_frames import check_geographic, delivery_frames, to_target
from ..io.series_columns import SeriesColumns, series_columns, series_from_columns
from ..io.table_files import EXPECTED_COLUMNS, Table, read_table, scatterer_ids
from ..types import COV6_COLUMNS, Scatterers, matrix_from_cov6
from .covariance import jacobian_from_angles, radar_covariance

__all__ = ["read_ps_table"]

# the input readers' name (pcassoc.io.*): the name users see and filter on
log = logging.getLogger("pcassoc.io.ps_table")

_XYZ = ("x", "y", "z")
_LON_LAT_H = ("lon", "lat", "h")
_SIGMAS = ("sigma_r", "sigma_a", "sigma_c")
_ANGLES = ("incidence_deg", "heading_deg")
_LOOK = "look"
#: displacement epochs of a pcassoc table: ``d_YYYYMMDD``, metres
TABLE_SERIES = SeriesColumns(r"d_(\d{8})", "m")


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
