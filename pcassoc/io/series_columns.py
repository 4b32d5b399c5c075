"""Displacement epochs held in columns of a table: one column per epoch, its date in
the column's name (``d_20160327``, ``20160327``), one unit for all.

Used by the PS table reader (:mod:`pcassoc.sar.ps_table`: ``d_YYYYMMDD`` in metres) and
the product readers (:mod:`pcassoc.sar.ps_products`: DePSI ``d_*`` in metres, EGMS
``YYYYMMDD`` in millimetres, mapped tables by pattern).
"""

from __future__ import annotations

import datetime as dt
import re
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError
from ..types import DisplacementSeries

if TYPE_CHECKING:
    from .table_files import Table

__all__ = ["SeriesColumns", "series_columns", "series_from_columns"]

#: metres per unit of a series
_UNITS_M = {"m": 1.0, "mm": 1e-3}


@dataclass(frozen=True)
class SeriesColumns:
    """Which columns hold displacement epochs: a regular expression whose group
    ``date`` (or first group, or whole match) is a ``YYYYMMDD`` date, and their unit."""

    pattern: str
    unit: str = "mm"

    def __post_init__(self) -> None:
        if self.unit not in _UNITS_M:
            raise InputError(f"series unit: expected one of {', '.join(_UNITS_M)}, got "
                             f"{self.unit!r}")
        try:
            re.compile(self.pattern)
        except re.error as error:
            raise InputError(f"series pattern {self.pattern!r}: not a regular expression "
                             f"({error})") from None


def _date_of(table: "Table", column: str, text: str) -> np.datetime64:
    try:
        day = dt.datetime.strptime(text, "%Y%m%d").date()
    except ValueError:
        raise InputError(f"{table.path}: column {column!r}: expected a YYYYMMDD date in "
                         f"its name, got {text!r}") from None
    return np.datetime64(day.isoformat(), "D")


def series_columns(table: "Table", series: SeriesColumns) -> list[tuple[str, np.datetime64]]:
    """(column, date) of every column of ``table`` whose whole name matches ``series``;
    a matching name that is not a valid date is refused (file and column named)."""
    found = []
    expression = re.compile(series.pattern)
    for name in table.names:
        match = expression.fullmatch(name)
        if match is None:
            continue
        text = (match.group("date") if "date" in expression.groupindex
                else match.group(1) if expression.groups else match.group(0))
        found.append((name, _date_of(table, name, text)))
    return found


def series_from_columns(table: "Table", columns: list[tuple[str, np.datetime64]], unit: str,
                        rows: np.ndarray) -> DisplacementSeries | None:
    """The series of ``columns`` (sorted by date; a repeated date is refused), m."""
    if not columns:
        return None
    columns = sorted(columns, key=lambda item: item[1])
    for (first, day), (second, again) in zip(columns, columns[1:]):
        if day == again:
            raise InputError(f"{table.path}: columns {first!r} and {second!r} are the same "
                             f"epoch {day}")
    values = np.column_stack([table.numbers(name, missing_ok=True) for name, _ in columns])
    names = [name for name, _ in columns]
    return DisplacementSeries(np.array([day for _, day in columns]),
                              values[rows] * _UNITS_M[unit],
                              f"{table.path}: {names[0]} … {names[-1]} ({unit})")
