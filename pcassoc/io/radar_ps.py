"""Read a table of scatterers in radar coordinates (the input of ``pcassoc position``).

CSV with a header row.  Columns (units in the names):

=================  ==========================================================
``id``             scatterer id (text)
``line, pixel``    sub-pixel image position; or ``azimuth_time`` (ISO UTC) and
                   ``slant_range_m`` (one-way)
``cross_range_m``  cross range relative to the reference point (positive up); or
                   ``height_m``: ellipsoidal height of the scatterer
``sigma_r_m, sigma_a_m, sigma_c_m``  1-sigma precision in range, azimuth, cross range
``reference_height_m``  optional: ellipsoidal height of the cross-range reference point
                   (orbit frame), per row
=================  ==========================================================

Any other column is carried along to the output.  A missing column, an unparsable or NaN
value is one :class:`~pcassoc.errors.InputError` naming the file, row and column.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..formats.csv_table import finite_cell, read_csv_dicts

__all__ = ["RadarScatterers", "read_radar_ps"]

_SIGMAS = ("sigma_r_m", "sigma_a_m", "sigma_c_m")


@dataclass(frozen=True)
class RadarScatterers:
    """Scatterers in radar coordinates; exactly one of each alternative pair is set."""

    ids: list[str]
    line: np.ndarray | None
    pixel: np.ndarray | None
    azimuth_time: np.ndarray | None
    slant_range_m: np.ndarray | None
    cross_range_m: np.ndarray | None
    height_m: np.ndarray | None
    reference_height_m: np.ndarray | None
    sigma_r_m: np.ndarray
    sigma_a_m: np.ndarray
    sigma_c_m: np.ndarray
    extra: dict[str, list[str]]
    source: str


def _column(rows: list[dict], name: str, path: Path, numeric: bool = True) -> np.ndarray:
    values = []
    for number, row in enumerate(rows, start=2):  # row 1 is the header
        text = (row.get(name) or "").strip()
        if numeric:
            values.append(finite_cell(path, number, name, text))
        else:
            try:
                values.append(np.datetime64(text.rstrip("Z"), "ns"))
            except ValueError:
                raise InputError(f"{path}: row {number}, column {name}: expected an ISO UTC "
                                 f"time, got {text!r}") from None
    return np.array(values)


def read_radar_ps(path: str | os.PathLike[str]) -> RadarScatterers:
    """Read a radar-coordinate PS table (see the module doc).

    Examples
    --------
    The sample's PS of the Delft ASAR master scene, by line and pixel with their cross
    range and radar-frame sigmas:

    >>> from pcassoc import read_radar_ps
    >>> ps = read_radar_ps("samples/asar_delft/ps_master_radar.csv")
    >>> ps.ids[:2], [float(v[0]) for v in (ps.line, ps.pixel, ps.cross_range_m, ps.sigma_c_m)]
    (['PS1', 'PS2'], [15002.540008, 2496.610455, 106.6075, 1.372])
    >>> ps.slant_range_m is None  # given by pixel instead
    True
    """
    path = Path(path)
    # DictReader rows, not pyarrow's columns: a short row is read, its missing cells then
    # reported by column, instead of the whole row refused
    header, rows = read_csv_dicts(path)
    columns = set(header)

    def need(*names: str) -> None:
        missing = [n for n in names if n not in columns]
        if missing:
            raise InputError(f"{path}: missing column(s) {', '.join(missing)}; header is "
                             f"{', '.join(header) or '(empty)'}")

    need("id", *_SIGMAS)
    if not rows:
        raise InputError(f"{path}: the table has no rows")
    image = {"line", "pixel"} <= columns
    timing = {"azimuth_time", "slant_range_m"} <= columns
    if image == timing:
        raise InputError(f"{path}: expected either line, pixel or azimuth_time, slant_range_m "
                         "columns (one pair)")
    if ("cross_range_m" in columns) == ("height_m" in columns):
        raise InputError(f"{path}: expected either a cross_range_m or a height_m column")
    sigmas = [_column(rows, name, path) for name in _SIGMAS]
    for name, values in zip(_SIGMAS, sigmas):
        if (values <= 0).any():
            raise InputError(f"{path}: row {int(np.argmax(values <= 0)) + 2}, column {name}: "
                             "expected a precision > 0 m")
    used = {"id", *_SIGMAS, "line", "pixel", "azimuth_time", "slant_range_m", "cross_range_m",
            "height_m", "reference_height_m"}
    return RadarScatterers(
        ids=[row["id"] for row in rows],
        line=_column(rows, "line", path) if image else None,
        pixel=_column(rows, "pixel", path) if image else None,
        azimuth_time=_column(rows, "azimuth_time", path, numeric=False) if timing else None,
        slant_range_m=_column(rows, "slant_range_m", path) if timing else None,
        cross_range_m=_column(rows, "cross_range_m", path) if "cross_range_m" in columns else None,
        height_m=_column(rows, "height_m", path) if "height_m" in columns else None,
        reference_height_m=(_column(rows, "reference_height_m", path)
                            if "reference_height_m" in columns else None),
        sigma_r_m=sigmas[0], sigma_a_m=sigmas[1], sigma_c_m=sigmas[2],
        extra={name: [row[name] for row in rows] for name in header if name not in used},
        source=str(path),
    )
