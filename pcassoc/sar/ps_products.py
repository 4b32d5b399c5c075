"""Readers of the PS products users already have: DePSI exports, EGMS L2a / L2b CSVs, and
any CSV / Parquet table through a column mapping.

Each reader gives :class:`~pcassoc.types.Scatterers` in the target CRS (the LiDAR's),
with the product's displacement epochs as ``series`` (metres along the line of sight,
positive towards the sensor) and four extra columns that say where the ellipsoids come
from (they are carried into ``links.csv``):

==================  =============================================================
``sigma_r_m``       1-σ slant range, m
``sigma_a_m``       1-σ azimuth, m
``sigma_c_m``       1-σ cross range, m
``sigma_source``    ``measured`` (the table's sigma columns), or
                    ``modelled:<quality>`` (:mod:`pcassoc.sar.precision` from the
                    amplitude dispersion, the coherence or the SCR), with
                    ``;sigma_c:height_sigma`` when cross range comes from a measured
                    height precision and ``;scr_floor`` where the SCR was floored
==================  =============================================================

The covariance is ``Q = J diag(σ_r², σ_a², σ_c²) Jᵀ`` in local east, north, up with J
from :func:`~pcassoc.sar.covariance.jacobian_from_angles`, then moved to the target CRS
as :func:`~pcassoc.sar.ps_table.read_ps_table` does (accurate transformations only); the
steps every reader shares are in :mod:`pcassoc.sar.ps_ellipsoids`.  The readers are on
the radar side, not in :mod:`pcassoc.io`: each models its rows' precision and covariance
between the format's own checks, whose order decides which error a file with several
faults gets; the parsing they share is in :mod:`pcassoc.io` (:mod:`~pcassoc.io.table_files`,
:mod:`~pcassoc.io.series_columns`, :mod:`~pcassoc.io.ps_frames`).

DePSI (TU Delft) CSV export, as read by stmtools
    ``pnt_id`` (``L{line:08d}P{pixel:08d}``, checked against ``pnt_line``,
    ``pnt_pixel``), ``pnt_lat``, ``pnt_lon`` (degrees), ``pnt_height`` (ellipsoidal, m:
    ≈ 48 m in Amsterdam where NAP heights are 0–5 m), ``pnt_enscoh`` (ensemble
    coherence), ``d_YYYYMMDD`` displacements, ``a_YYYYMMDD`` amplitudes, ``h2ph_*``.
    Displacements are metres: the example export has |d| ≤ 0.016 over four months with
    the first epoch 0 (in millimetres they would be micrometres, far below PSI noise),
    and DePSI works in metres (``m2ph = −4π / λ``).  The export has no line-of-sight
    angles: ``incidence_deg`` and ``heading_deg`` must be given.  Quality: the ensemble
    coherence (default) or the amplitude dispersion σ_A / μ_A of the ``a_*`` columns.
    ``pnt_ampconsist`` is carried along, not used (its definition is not documented).
    The ``a_*`` and ``h2ph_*`` columns and the unnamed index column are not carried.

EGMS Basic (L2a) / Calibrated (L2b) CSV (EGMS Product Description and Format
Specification, Table 5)
    ``pid``, ``mp_type`` (0 = PS, else the DS's effective area in m²), ``latitude``,
    ``longitude`` (deg), ``easting``, ``northing`` (EPSG:3035), ``height`` (orthometric,
    EGM2008), ``height_wgs84`` (ellipsoidal), ``line``, ``pixel``, ``rmse`` (mm),
    ``temporal_coherence``, ``amplitude_dispersion``, ``incidence_angle``,
    ``track_angle`` (deg), ``los_east``, ``los_north``, ``los_up`` (direction cosines of
    the line of sight, pointing to the sensor: ``los_up`` > 0), ``mean_velocity`` …
    ``seasonality_std``, then one ``YYYYMMDD`` column per epoch (mm).  Positions use
    ``height_wgs84`` in EPSG:4979 (exact offline); ``height="height"`` uses the EGM2008
    heights in WGS 84 + EGM2008 height, which needs PROJ's EGM2008 grid.  The incidence
    is ``incidence_angle``; the heading comes from the LOS vector of a right-looking
    sensor, ``α_h = atan2(los_north, −los_east)``, because the product description
    gives no convention for ``track_angle`` (carried along).  A LOS that is not a unit
    vector, points down, or disagrees with ``incidence_angle`` by more than 1° is
    refused.  DS rows (``mp_type`` > 0) are distributed scatterers, for which the
    point-target precision model does not hold: they are left out unless ``keep_ds``.

Mapped tables (:func:`read_mapped_table`)
    A mapping from pcassoc's names to the table's columns; see :data:`MAPPING_KEYS`.

Errors: a missing column, a bad value (unparsable, NaN, out of range), a series column
whose date is not a valid ``YYYYMMDD``, a DePSI id that disagrees with its line / pixel, is
one :class:`~pcassoc.errors.InputError` naming the file, row and column.
"""

from __future__ import annotations

import csv
import inspect
import logging
import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pa_parquet

from ..constants import PS_FORMATS, WGS84_3D_CRS
from ..errors import InputError
from ..io.series_columns import SeriesColumns, series_columns, series_from_columns
from ..io.table_files import Table, read_table, scatterer_ids
from ..types import Scatterers
from .precision import scr_from_amplitude_dispersion
from .ps_ellipsoids import (
    SIGMA_COLUMNS,
    Geometry,
    assemble_scatterers,
    column_geometry,
    los_geometry,
    measured_sigmas,
    quality_sigmas,
    scr_from_quality,
    user_geometry,
)
from .ps_table import read_ps_table

__all__ = [
    "FORMATS",
    "MAPPING_KEYS",
    "SeriesColumns",
    "detect_format",
    "read_depsi",
    "read_egms",
    "read_mapped_table",
    "read_ps_product",
]

# the input readers' name (pcassoc.io.*): the name users see and filter on
log = logging.getLogger("pcassoc.io.ps_products")

FORMATS = PS_FORMATS

#: keys of a column mapping (:func:`read_mapped_table`) and what they name
MAPPING_KEYS = {
    "id": "scatterer id",
    "x": "x (m, in crs)", "y": "y (m, in crs)", "z": "z (m, in crs)",
    "lon": "longitude (deg)", "lat": "latitude (deg)", "h": "ellipsoidal height (m)",
    "incidence_deg": "incidence (deg)", "heading_deg": "heading (deg, from north)",
    "los_east": "LOS east (to the sensor)", "los_north": "LOS north", "los_up": "LOS up",
    "sigma_r": "measured σ range (m)", "sigma_a": "measured σ azimuth (m)",
    "sigma_c": "measured σ cross range (m)",
    "amplitude_dispersion": "amplitude dispersion", "coherence": "temporal coherence",
    "scr": "SCR (linear)", "scr_db": "SCR (dB)",
    "height_sigma": "measured height precision (m)",
}
_QUALITIES = ("amplitude_dispersion", "coherence", "scr", "scr_db")


# ------------------------------------------------------------------ shared pieces
def _require(table: Table, names: Sequence[str], what: str) -> None:
    missing = [name for name in names if name not in table.names]
    if missing:
        raise InputError(f"{table.path}: missing column(s) {', '.join(missing)} ({what}); "
                         f"header is {', '.join(table.names) or '(empty)'}")


# ------------------------------------------------------------------ mapped tables
def read_mapped_table(path: str | os.PathLike[str], columns: Mapping[str, str], *,
                      series: SeriesColumns | None = None, crs: object = None,
                      target_crs: object = None, incidence_deg: float | None = None,
                      heading_deg: float | None = None, look_side: str = "right",
                      sensor: str | None = None, n_interferograms: int | None = None,
                      baseline_spread_m: float | None = None,
                      reference_height_sigma_m: float = 0.0) -> Scatterers:
    """Read any CSV / Parquet table of PS through a column mapping.

    Parameters
    ----------
    path : path-like
        ``.csv`` / ``.txt`` or ``.parquet`` / ``.pq``.
    columns : mapping
        pcassoc name → the table's column, keys from :data:`MAPPING_KEYS`: ``id``; the
        position ``lon, lat, h`` (default CRS EPSG:4979) or ``x, y, z``; the geometry
        ``incidence_deg, heading_deg`` or ``los_east, los_north, los_up`` (to the sensor;
        else the ``incidence_deg`` / ``heading_deg`` arguments); the precision
        ``sigma_r, sigma_a, sigma_c`` (measured, m) or one quality (``amplitude_dispersion``,
        ``coherence``, ``scr``, ``scr_db``) for the model, optionally ``height_sigma``.
    series : SeriesColumns, optional
        The displacement columns and their unit.
    crs, target_crs : CRS-like, optional
        As for :func:`~pcassoc.sar.ps_table.read_ps_table`.
    incidence_deg, heading_deg : float, optional
        The track's angles when the table has none.
    look_side : {"right", "left"}
    sensor : str, optional
        For the precision model (``sentinel-1``, ``envisat``, ``ers``).
    n_interferograms : int, optional
        For the cross-range model; default: the series' epochs − 1.
    baseline_spread_m, reference_height_sigma_m : float, optional
        See :func:`pcassoc.sar.precision.modelled_sigmas`.

    Examples
    --------
    >>> import tempfile
    >>> table = Path(tempfile.mkdtemp()) / "ps.csv"
    >>> _ = table.write_text("PS_ID,E,N,H,DA,d_20200101,d_20200113\\n"
    ...                      "A,84400,447400,10,0.1,0,-2.5\\n")
    >>> ps = read_mapped_table(table, {"id": "PS_ID", "x": "E", "y": "N", "z": "H",
    ...                                "amplitude_dispersion": "DA"},
    ...                        series=SeriesColumns(r"d_(\\d{8})", "mm"), crs="EPSG:7415",
    ...                        incidence_deg=39, heading_deg=345, sensor="sentinel-1",
    ...                        baseline_spread_m=60.0)
    >>> ps.extra["sigma_source"][0], ps.extra["sigma_r_m"][0], ps.series.displacement_m[0]
    ('modelled:amplitude_dispersion', '0.171055', array([ 0.    , -0.0025]))
    """
    path = Path(path)
    form = _mapping_form(columns)
    table = read_table(path)
    _require(table, [columns[key] for key in columns], "named by the column mapping")
    if len(table) == 0:
        raise InputError(f"{path}: the table has no rows")
    ids = scatterer_ids(table, columns["id"])
    geometry = _mapped_geometry(table, columns, incidence_deg, heading_deg, look_side)
    epochs = series_columns(table, series) if series is not None else []
    if series is not None and not epochs:
        raise InputError(f"{path}: no column matches the series pattern {series.pattern!r}")
    used = {columns[key] for key in columns}
    if form.measured:
        sigmas = measured_sigmas(table, [columns[k] for k in ("sigma_r", "sigma_a",
                                                              "sigma_c")])
    else:
        quality = form.qualities[0]
        values = table.numbers(columns[quality])
        scr = scr_from_quality(table, quality, values, columns[quality])
        height_sigma = (table.numbers(columns["height_sigma"]) if "height_sigma" in columns
                        else None)
        if n_interferograms is None and epochs:
            n_interferograms = len(epochs) - 1
        sigmas = quality_sigmas(table, quality, scr, geometry, sensor, n_interferograms,
                                height_sigma, {"baseline_spread_m": baseline_spread_m,
                                               "reference_height_sigma_m":
                                                   reference_height_sigma_m})
    rows = np.arange(len(table))
    return assemble_scatterers(
        table, rows, ids, [columns[k] for k in form.position_keys], form.geographic, crs,
        target_crs, geometry, sigmas,
        series_from_columns(table, epochs, series.unit, rows) if epochs else None,
        used | {name for name, _ in epochs}, lambda name: True)


class _MappingForm(NamedTuple):
    """What a column mapping names, checked before its table is read."""

    #: the position is ``lon, lat, h`` (degrees, degrees, m), else ``x, y, z`` in the crs
    geographic: bool
    position_keys: tuple[str, str, str]
    #: the keys of the measured sigmas (all three), or none for a modelled precision
    measured: list[str]
    #: the quality keys mapped, in :data:`_QUALITIES` order (exactly one if not measured)
    qualities: list[str]


def _mapping_form(columns: Mapping[str, str]) -> _MappingForm:
    """The position and precision a column mapping's keys name; an :class:`InputError`
    for unknown keys, no id or position, both positions, or no single precision."""
    unknown = sorted(set(columns) - set(MAPPING_KEYS))
    if unknown:
        raise InputError(f"column mapping: unknown key(s) {', '.join(unknown)}; expected "
                         f"some of {', '.join(MAPPING_KEYS)}")
    keys = set(columns)
    geographic = bool(keys & {"lon", "lat", "h"})
    position_keys = ("lon", "lat", "h") if geographic else ("x", "y", "z")
    needed = ["id", *position_keys]
    missing = [key for key in needed if key not in keys]
    if missing:
        raise InputError(f"column mapping: missing key(s) {', '.join(missing)}; expected id "
                         "and lon, lat, h or x, y, z")
    if geographic and keys & {"x", "y", "z"}:
        raise InputError("column mapping: both lon, lat, h and x, y, z; keep one position")
    qualities = [key for key in _QUALITIES if key in keys]
    measured = [key for key in ("sigma_r", "sigma_a", "sigma_c") if key in keys]
    if measured and len(measured) != 3:
        raise InputError("column mapping: give all of sigma_r, sigma_a, sigma_c or none")
    if not measured and len(qualities) != 1:
        raise InputError("column mapping: give the measured sigmas (sigma_r, sigma_a, "
                         f"sigma_c) or exactly one quality ({', '.join(_QUALITIES)}), got "
                         f"{', '.join(qualities) or 'none'}")
    return _MappingForm(geographic, position_keys, measured, qualities)


def _mapped_geometry(table: Table, columns: Mapping[str, str], incidence_deg: object,
                     heading_deg: object, look_side: str) -> Geometry:
    """The line of sight from the mapped LOS columns, else the mapped angle columns, else
    the track's ``incidence_deg``, ``heading_deg`` (degrees) for every row."""
    keys = set(columns)
    if {"los_east", "los_north", "los_up"} <= keys:
        return los_geometry(table, [columns[k] for k in ("los_east", "los_north", "los_up")],
                            columns.get("incidence_deg"), look_side)
    if {"incidence_deg", "heading_deg"} <= keys:
        return column_geometry(table, columns["incidence_deg"], columns["heading_deg"],
                               look_side)
    return user_geometry(table, incidence_deg, heading_deg, look_side, len(table))


# ------------------------------------------------------------------ DePSI
_DEPSI_SERIES = SeriesColumns(r"d_(\d{8})", "m")
_DEPSI_AMPLITUDE = re.compile(r"a_\d{8}")
_DEPSI_DROPPED = re.compile(r"(a|h2ph)_\d{8}|")  # the amplitudes, h2ph and the index column


def _check_depsi_ids(table: Table) -> None:
    parts = pc.extract_regex(table.text_column("pnt_id"), r"^L(?P<line>\d+)P(?P<pixel>\d+)$")
    unmatched = parts.is_null().to_numpy(zero_copy_only=False)
    if unmatched.any():
        row = int(np.flatnonzero(unmatched)[0])
        raise InputError(f"{table.where(row, 'pnt_id')}: expected an id L<line>P<pixel> "
                         f"(e.g. L00003234P00006283), got {str(table.texts('pnt_id')[row])!r}")
    for name in ("line", "pixel"):
        from_id = pc.cast(pc.struct_field(parts, name), pa.int64()).to_numpy(
            zero_copy_only=False)
        given = table.numbers(f"pnt_{name}")
        bad = from_id != given
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            raise InputError(f"{table.where(row, f'pnt_id, pnt_{name}')}: id "
                             f"{str(table.texts('pnt_id')[row])!r} says {name} {from_id[row]}, "
                             f"but pnt_{name} is {given[row]:g}")


def read_depsi(path: str | os.PathLike[str], *, incidence_deg: float | None = None,
               heading_deg: float | None = None, look_side: str = "right",
               sensor: str = "sentinel-1", quality: str = "coherence",
               crs: object = WGS84_3D_CRS, target_crs: object = None,
               n_interferograms: int | None = None, baseline_spread_m: float | None = None,
               reference_height_sigma_m: float = 0.0) -> Scatterers:
    """Read a DePSI CSV export (format in the module doc).

    Parameters
    ----------
    path : path-like
    incidence_deg, heading_deg : float
        The track's incidence and heading (the export has no angles); required.
    look_side : {"right", "left"}
    sensor : str
        For the precision model; default Sentinel-1.
    quality : {"coherence", "amplitude_dispersion"}
        ``pnt_enscoh``, or σ_A / μ_A of the ``a_*`` amplitudes (sample standard deviation).
    crs : CRS-like
        Of ``pnt_lon, pnt_lat, pnt_height``; default EPSG:4979 (ellipsoidal heights).
    target_crs : CRS-like, optional
        The LiDAR's CRS, e.g. EPSG:7415 (RD New + NAP: the heights become NAP heights).
    n_interferograms, baseline_spread_m, reference_height_sigma_m
        See :func:`pcassoc.sar.precision.modelled_sigmas`; the default number of
        interferograms is the epochs − 1.
    """
    path = Path(path)
    if quality not in ("coherence", "amplitude_dispersion"):
        raise InputError(f"DePSI quality: expected coherence or amplitude_dispersion, got "
                         f"{quality!r}")
    table = read_table(path)
    _require(table, ("pnt_id", "pnt_lat", "pnt_lon", "pnt_height", "pnt_line", "pnt_pixel",
                     "pnt_enscoh"), "a DePSI export")
    if len(table) == 0:
        raise InputError(f"{path}: the table has no rows")
    epochs = series_columns(table, _DEPSI_SERIES)
    stray = [name for name in table.names if name.startswith("d_")
             and name not in {n for n, _ in epochs}]
    if stray:
        raise InputError(f"{path}: column {stray[0]!r}: expected a displacement column "
                         "d_YYYYMMDD")
    ids = scatterer_ids(table, "pnt_id")
    _check_depsi_ids(table)
    geometry = user_geometry(table, incidence_deg, heading_deg, look_side, len(table))
    if quality == "coherence":
        scr = scr_from_quality(table, "coherence", table.numbers("pnt_enscoh"), "pnt_enscoh")
    else:
        amplitudes = [name for name in table.names if _DEPSI_AMPLITUDE.fullmatch(name)]
        if len(amplitudes) < 3:
            raise InputError(f"{path}: the amplitude dispersion needs at least 3 a_YYYYMMDD "
                             f"columns, found {len(amplitudes)}")
        a = np.column_stack([table.numbers(name) for name in amplitudes])
        mean = a.mean(axis=1)
        bad = ~(mean > 0)
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            raise InputError(f"{table.where(row, 'a_*')}: amplitudes must have a positive "
                             "mean")
        scr = scr_from_amplitude_dispersion(a.std(axis=1, ddof=1) / mean)
    sigmas = quality_sigmas(table, quality, scr, geometry, sensor,
                            len(epochs) - 1 if n_interferograms is None and epochs
                            else n_interferograms, None,
                            {"baseline_spread_m": baseline_spread_m,
                             "reference_height_sigma_m": reference_height_sigma_m})
    rows = np.arange(len(table))
    return assemble_scatterers(table, rows, ids, ("pnt_lon", "pnt_lat", "pnt_height"), True,
                               crs, target_crs, geometry, sigmas,
                               series_from_columns(table, epochs, _DEPSI_SERIES.unit, rows),
                               {"pnt_id"} | {name for name, _ in epochs},
                               lambda name: _DEPSI_DROPPED.fullmatch(name) is None)


# ------------------------------------------------------------------ EGMS
#: the attributes of EGMS Basic / Calibrated CSVs, in order (Product Description, Table 5)
EGMS_COLUMNS = ("pid", "mp_type", "latitude", "longitude", "easting", "northing", "height",
                "height_wgs84", "line", "pixel", "rmse", "temporal_coherence",
                "amplitude_dispersion", "incidence_angle", "track_angle", "los_east",
                "los_north", "los_up", "mean_velocity", "mean_velocity_std", "acceleration",
                "acceleration_std", "seasonality", "seasonality_std")
_EGMS_OPTIONAL = ("cluster_label",)  # Basic products only
_EGMS_SERIES = SeriesColumns(r"(\d{8})", "mm")
#: CRS of each EGMS height column
_EGMS_HEIGHT_CRS = {"height_wgs84": WGS84_3D_CRS, "height": "EPSG:4326+3855"}


def read_egms(path: str | os.PathLike[str], *, height: str = "height_wgs84",
              quality: str = "amplitude_dispersion", sensor: str = "sentinel-1",
              keep_ds: bool = False, crs: object = None, target_crs: object = None,
              n_interferograms: int | None = None, baseline_spread_m: float | None = None,
              reference_height_sigma_m: float = 0.0) -> Scatterers:
    """Read an EGMS Basic (L2a) or Calibrated (L2b) CSV (format in the module doc).

    Parameters
    ----------
    path : path-like
    height : {"height_wgs84", "height"}
        Which height to use: ellipsoidal (default, EPSG:4979) or orthometric EGM2008
        (WGS 84 + EGM2008 height, needs PROJ's EGM2008 grid).
    quality : {"amplitude_dispersion", "coherence"}
        ``amplitude_dispersion`` or ``temporal_coherence`` for the precision model.
    sensor : str
        Sentinel-1 (EGMS's only sensor).
    keep_ds : bool
        Keep distributed scatterers (``mp_type`` > 0), with point-target ellipsoids.
    crs : CRS-like, optional
        Override the CRS of the chosen height column.
    target_crs : CRS-like, optional
        The LiDAR's CRS.
    n_interferograms, baseline_spread_m, reference_height_sigma_m
        See :func:`pcassoc.sar.precision.modelled_sigmas`; default epochs − 1.
    """
    path = Path(path)
    if height not in _EGMS_HEIGHT_CRS:
        raise InputError(f"EGMS height: expected one of {', '.join(_EGMS_HEIGHT_CRS)}, got "
                         f"{height!r}")
    if quality not in ("amplitude_dispersion", "coherence"):
        raise InputError(f"EGMS quality: expected amplitude_dispersion or coherence, got "
                         f"{quality!r}")
    table = read_table(path)
    _require(table, EGMS_COLUMNS, "an EGMS L2a / L2b CSV")
    if len(table) == 0:
        raise InputError(f"{path}: the table has no rows")
    known = set(EGMS_COLUMNS) | set(_EGMS_OPTIONAL)
    for name in table.names:
        if name not in known and not re.fullmatch(r"\d{8}", name):
            raise InputError(f"{path}: column {name!r}: expected an EGMS attribute or an "
                             "epoch column named YYYYMMDD")
    epochs = series_columns(table, _EGMS_SERIES)
    ids = scatterer_ids(table, "pid")
    mp_type = table.numbers("mp_type")
    rows = np.arange(len(table)) if keep_ds else np.flatnonzero(mp_type == 0)
    if len(rows) < len(table):
        log.info("%s: %d distributed scatterers (mp_type > 0) left out (keep_ds to keep "
                 "them)", path, len(table) - len(rows))
    if not len(rows):
        raise InputError(f"{path}: every row is a distributed scatterer (mp_type > 0); "
                         "read them with keep_ds=True")
    geometry = los_geometry(table, ("los_east", "los_north", "los_up"), "incidence_angle",
                            "right")
    column = "amplitude_dispersion" if quality == "amplitude_dispersion" \
        else "temporal_coherence"
    scr = scr_from_quality(table, quality, table.numbers(column), column)
    sigmas = quality_sigmas(table, quality, scr, geometry, sensor,
                            len(epochs) - 1 if n_interferograms is None and epochs
                            else n_interferograms, None,
                            {"baseline_spread_m": baseline_spread_m,
                             "reference_height_sigma_m": reference_height_sigma_m})
    used = {"pid"} | {name for name, _ in epochs}  # the other height column is carried
    return assemble_scatterers(table, rows, ids, ("longitude", "latitude", height), True,
                               _EGMS_HEIGHT_CRS[height] if crs is None else crs, target_crs,
                               geometry, sigmas,
                               series_from_columns(table, epochs, _EGMS_SERIES.unit, rows),
                               used, lambda name: True)


# ------------------------------------------------------------------ any product
def _header(path: Path) -> list[str]:
    suffix = path.suffix.lower()
    try:
        if suffix in (".parquet", ".pq"):
            return list(pa_parquet.read_schema(path).names)
        with open(path, newline="", encoding="utf-8-sig") as handle:
            return [name.strip() for name in next(csv.reader(handle), [])]
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError, csv.Error, pa.ArrowException) as error:
        raise InputError(f"{path}: not a readable table ({str(error).splitlines()[0]})") \
            from None


def detect_format(path: str | os.PathLike[str]) -> str:
    """'depsi', 'egms' or 'pcassoc' from a table's header (its first row or schema)."""
    path = Path(path)
    names = set(_header(path))
    if "pnt_id" in names:
        return "depsi"
    if {"pid", "los_east", "height_wgs84"} <= names:
        return "egms"
    if "id" in names:
        return "pcassoc"
    raise InputError(f"{path}: not a known PS product (no pnt_id: DePSI; no pid, los_east, "
                     "height_wgs84: EGMS; no id: pcassoc table); give the format and a "
                     "column mapping")


#: the ``pcassoc link`` options of the reader options, named in messages beside them
_CLI_FLAGS = {"incidence_deg": "--look-incidence", "heading_deg": "--look-heading",
              "look_side": "--look-side", "sensor": "--sensor", "quality": "--ps-quality",
              "height": "--egms-height", "keep_ds": "--keep-ds"}


def _stray_options(path, names: list[str], kind: str) -> str:
    """The message refusing reader options ``names`` that a ``kind`` does not take."""
    named = ", ".join(f"{name} ({_CLI_FLAGS[name]})" if name in _CLI_FLAGS else name
                      for name in names)
    article = "an" if kind[0] in "aeiou" else "a"
    return f"{path}: option(s) {named} do not apply to {article} {kind}"


def read_ps_product(path: str | os.PathLike[str], format: str = "auto", *,
                    crs: object = None, target_crs: object = None,
                    incidence_deg: float | None = None, heading_deg: float | None = None,
                    sensor: str | None = None, columns: Mapping[str, str] | None = None,
                    series: SeriesColumns | None = None, **options) -> Scatterers:
    """Read a PS table of any supported format into Scatterers in ``target_crs``.

    ``format``: ``auto`` (from the header, :func:`detect_format`), ``pcassoc``
    (:func:`~pcassoc.sar.ps_table.read_ps_table`), ``depsi`` (:func:`read_depsi`), ``egms``
    (:func:`read_egms`) or ``mapped`` (:func:`read_mapped_table` with ``columns`` and
    ``series``).  ``options`` go to the chosen reader (e.g. ``quality``, ``look_side``,
    ``height``, ``keep_ds``, ``n_interferograms``, ``baseline_spread_m``).  An option a
    format does not take is an :class:`InputError`.

    Examples
    --------
    A one-point DePSI export (ellipsoidal heights; no line of sight, so the track's
    angles are given), read into RD New + NAP:

    >>> import tempfile
    >>> path = Path(tempfile.mkdtemp()) / "depsi.csv"
    >>> _ = path.write_text("pnt_id,pnt_line,pnt_pixel,pnt_lat,pnt_lon,pnt_height,"
    ...                     "pnt_enscoh,d_20200101,d_20200113,d_20200125\\n"
    ...                     "L00000120P00000340,120,340,52.0107,4.36,88.0,0.85,0,-0.002,-0.003\\n")
    >>> ps = read_ps_product(path, incidence_deg=39.0, heading_deg=192.0,
    ...                      target_crs="EPSG:7415")
    >>> ps.ids, ps.xyz.round(1).tolist()  # metres, NAP heights
    (('L00000120P00000340',), [[84478.4, 447424.7, 44.5]])
    >>> ps.series.dates.astype(str).tolist(), ps.series.displacement_m.tolist()
    (['2020-01-01', '2020-01-13', '2020-01-25'], [[0.0, -0.002, -0.003]])
    >>> ps.extra["sigma_source"].tolist()  # precision modelled from the coherence
    ['modelled:coherence']
    """
    if format not in FORMATS:
        raise InputError(f"PS format: expected one of {', '.join(FORMATS)}, got {format!r}")
    if format == "auto":
        format = detect_format(path)
    given = {"incidence_deg": incidence_deg, "heading_deg": heading_deg, "sensor": sensor,
             "columns": columns, "series": series}
    takes = {"pcassoc": set(), "depsi": {"incidence_deg", "heading_deg", "sensor"},
             "egms": {"sensor"},
             "mapped": {"incidence_deg", "heading_deg", "sensor", "columns", "series"}}
    stray = [name for name, value in given.items() if value is not None
             and name not in takes[format]]
    if stray or (format == "pcassoc" and options):
        raise InputError(_stray_options(path, stray + sorted(options), f"{format} table"))
    kwargs = {name: value for name, value in given.items() if value is not None}
    if format == "pcassoc":
        return read_ps_table(path, crs=crs, target_crs=target_crs)
    if format == "mapped":
        unknown = sorted(set(options) - set(inspect.signature(read_mapped_table).parameters))
        if unknown:
            raise InputError(_stray_options(path, unknown, "mapped table"))
        if columns is None:
            raise InputError(f"{path}: a mapped table needs its column mapping (columns)")
        kwargs.pop("columns")
        return read_mapped_table(path, columns, crs=crs, target_crs=target_crs, **kwargs,
                                 **options)
    reader = read_depsi if format == "depsi" else read_egms
    if format == "depsi" and crs is None:
        crs = WGS84_3D_CRS
    accepted = set(inspect.signature(reader).parameters)
    unknown = sorted(set(options) - accepted)
    if unknown:
        raise InputError(_stray_options(path, unknown, f"{format} product"))
    return reader(path, crs=crs, target_crs=target_crs, **kwargs, **options)
