"""Read corner-reflector tables: surveyed positions and measured peaks (CSV).

Parsing only: :func:`pcassoc.sar.corner_reflector_stack.load_cr_stack` makes of them the
stack calibration takes, with every product the peaks name opened."""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path

from ..errors import InputError

__all__ = ["read_cr_peaks", "read_reflectors"]


def _rows(path: Path, needed: tuple[str, ...]) -> list[dict[str, str]]:
    try:
        with open(path, newline="") as handle:
            reader = csv.DictReader(handle)
            rows = list(reader)
            header = reader.fieldnames or []
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except (UnicodeDecodeError, csv.Error) as error:
        raise InputError(f"{path}: not a readable CSV table ({error})") from None
    missing = [n for n in needed if n not in header]
    if missing:
        raise InputError(f"{path}: missing column(s) {', '.join(missing)}")
    if not rows:
        raise InputError(f"{path}: the table has no rows")
    return rows


def _number(path: Path, row_number: int, row: dict[str, str], column: str) -> float:
    try:
        value = float(row[column])
    except (TypeError, ValueError):
        raise InputError(f"{path}: row {row_number}, column {column}: expected a number, "
                         f"got {row[column]!r}") from None
    if not math.isfinite(value):
        raise InputError(f"{path}: row {row_number}, column {column}: NaN or infinite")
    return value


def read_reflectors(path: str | os.PathLike[str]) -> dict[str, tuple[float, float, float]]:
    """Surveyed CRs: columns ``cr_id, lon, lat, h`` (degrees, ellipsoidal metres)."""
    path = Path(path)
    out = {}
    for number, row in enumerate(_rows(path, ("cr_id", "lon", "lat", "h")), start=2):
        out[row["cr_id"]] = tuple(_number(path, number, row, c) for c in ("lon", "lat", "h"))
    return out


def read_cr_peaks(path: str | os.PathLike[str]) -> list[tuple[Path, str, float, float]]:
    """Measured CR peaks: columns ``product, cr_id, line, pixel``; product paths are
    relative to the table's folder."""
    path = Path(path)
    out = []
    for number, row in enumerate(_rows(path, ("product", "cr_id", "line", "pixel")), start=2):
        product = (path.parent / row["product"]).resolve()
        out.append((product, row["cr_id"], _number(path, number, row, "line"),
                    _number(path, number, row, "pixel")))
    return out
