"""Dated values from a CSV table ``date,value``: a temperature record, per-epoch zenith
delays or TEC."""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..formats.csv_table import read_csv_records

__all__ = ["read_date_values"]

_DATE = re.compile(r"^(\d{4})-?(\d{2})-?(\d{2})$")


def _parse_date(text: str) -> np.datetime64 | None:
    match = _DATE.match(text.strip())
    if match is None:
        return None
    try:
        return np.datetime64("-".join(match.groups()), "D")
    except ValueError:
        return None


def read_date_values(path: str | os.PathLike[str], what: str = "dated values",
                     minimum: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Read a CSV with the header ``date,value``: (dates (K,) datetime64[D], sorted;
    values (K,) float64).

    Dates are ISO ``YYYY-MM-DD`` or ``YYYYMMDD``.  Other columns are ignored; blank lines
    are skipped, and so are rows whose value is empty or ``NaN`` (a gap in the record).
    Rows may come in any order.  Row numbers in messages count the header as row 1;
    ``what`` names the table in them.

    Raises
    ------
    InputError
        One line naming the file (and row): missing file or columns, a bad date, a value
        that is not a finite number, a date given twice, fewer than ``minimum`` values.

    Examples
    --------
    >>> import tempfile
    >>> path = Path(tempfile.mkdtemp()) / "t.csv"
    >>> _ = path.write_text("date,value\\n20200102,3.5\\n2020-01-01,2.0\\n")
    >>> dates, values = read_date_values(path)
    >>> dates.tolist(), values.tolist()
    ([datetime.date(2020, 1, 1), datetime.date(2020, 1, 2)], [2.0, 3.5])
    """
    path = Path(path)
    # the csv module's records, not pyarrow's columns: blank lines are records, so row
    # numbers are those of a text editor
    rows = read_csv_records(path, not_found=f"no such {what} file",
                            also_unreadable=(IsADirectoryError,))
    header = [name.strip().lower() for name in rows[0]] if rows else []
    if "date" not in header or "value" not in header:
        raise InputError(f"{path}: row 1: expected a header with the columns date,value, "
                         f"got {','.join(header) or 'an empty file'}")
    date_col, value_col = header.index("date"), header.index("value")
    dates, values, lines = [], [], []
    for number, fields in enumerate(rows[1:], start=2):
        if not any(field.strip() for field in fields):
            continue
        if len(fields) != len(header):
            raise InputError(f"{path}: row {number}: expected {len(header)} fields (as in "
                             f"the header), got {len(fields)}")
        date = _parse_date(fields[date_col])
        if date is None:
            raise InputError(f"{path}: row {number}: date {fields[date_col]!r} is not a "
                             "date (expected YYYY-MM-DD or YYYYMMDD)")
        text = fields[value_col].strip()
        if text == "" or text.lower() == "nan":
            continue
        try:
            value = float(text)
        except ValueError:
            value = np.nan
        if not np.isfinite(value):
            raise InputError(f"{path}: row {number}: value {text!r} is not a finite number")
        dates.append(date)
        values.append(value)
        lines.append(number)
    if len(dates) < minimum:
        raise InputError(f"{path}: {len(dates)} dated value(s); expected at least {minimum}")
    dates_array = np.array(dates, dtype="datetime64[D]")
    order = np.argsort(dates_array, kind="stable")
    dates_array = dates_array[order]
    same = np.flatnonzero(dates_array[1:] == dates_array[:-1])
    if len(same):
        a, b = sorted((lines[order[same[0]]], lines[order[same[0] + 1]]))
        raise InputError(f"{path}: rows {a} and {b}: the date {dates_array[same[0]]} is "
                         "given twice; expected one value per date")
    return dates_array, np.array(values)[order]
