"""Read corner-reflector tables: surveyed positions and measured peaks (CSV).

Parsing only: :func:`pcassoc.sar.corner_reflector_stack.load_cr_stack` makes of them the
stack calibration takes, with every product the peaks name opened."""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import InputError
from ..formats.csv_table import finite_cell, read_csv_dicts

__all__ = ["read_cr_peaks", "read_reflectors"]


def _rows(path: Path, needed: tuple[str, ...]) -> list[dict[str, str]]:
    # DictReader rows, as the radar PS tables: a short row's missing cells are reported
    # by column
    header, rows = read_csv_dicts(path)
    missing = [n for n in needed if n not in header]
    if missing:
        raise InputError(f"{path}: missing column(s) {', '.join(missing)}")
    if not rows:
        raise InputError(f"{path}: the table has no rows")
    return rows


def read_reflectors(path: str | os.PathLike[str]) -> dict[str, tuple[float, float, float]]:
    """Surveyed CRs: columns ``cr_id, lon, lat, h`` (degrees, ellipsoidal metres)."""
    path = Path(path)
    out = {}
    for number, row in enumerate(_rows(path, ("cr_id", "lon", "lat", "h")), start=2):
        out[row["cr_id"]] = tuple(finite_cell(path, number, c, row[c])
                                  for c in ("lon", "lat", "h"))
    return out


def read_cr_peaks(path: str | os.PathLike[str]) -> list[tuple[Path, str, float, float]]:
    """Measured CR peaks: columns ``product, cr_id, line, pixel``; product paths are
    relative to the table's folder."""
    path = Path(path)
    out = []
    for number, row in enumerate(_rows(path, ("product", "cr_id", "line", "pixel")), start=2):
        product = (path.parent / row["product"]).resolve()
        out.append((product, row["cr_id"], finite_cell(path, number, "line", row["line"]),
                    finite_cell(path, number, "pixel", row["pixel"])))
    return out
