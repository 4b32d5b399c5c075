"""CSV and Parquet tables read into Arrow columns, converted with errors that name the
file, row and column.

CSV (``.csv``, ``.txt``; comma-separated, a header row) is read as text and converted
column by column when asked (:meth:`Table.numbers`, :meth:`Table.texts`); Parquet keeps
its column types.  Rows are numbered as in a text editor for CSV (the header is row 1,
the first data row 2; blank lines are skipped) and from 1 for Parquet.  The readers of
scatterer tables (:mod:`pcassoc.sar.ps_table`) and of PS products
(:mod:`pcassoc.sar.ps_products`) share them, and the check of their id columns
(:func:`scatterer_ids`).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pa_parquet

from ..errors import InputError
from ..formats.csv_table import read_csv_columns

__all__ = ["EXPECTED_COLUMNS", "Table", "first_failing", "read_table",
           "scatterer_ids"]

_CSV_SUFFIXES = (".csv", ".txt")
_PARQUET_SUFFIXES = (".parquet", ".pq")
#: the columns of a pcassoc scatterer table, as a message names them
EXPECTED_COLUMNS = ("id, x, y, z (or lon, lat, h), and cxx, cxy, cxz, cyy, cyz, czz or "
                    "sigma_r, sigma_a, sigma_c with incidence_deg, heading_deg")


def first_failing(n: int, fails: Callable[[int, int], bool]) -> int:
    """Smallest row in 0 … n-1 that fails, for a per-row test ``fails(start, stop)`` of a
    block known to fail as a whole (bisection: about 2n rows tested in all)."""
    lo, hi = 0, n
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if fails(lo, mid):
            hi = mid
        else:
            lo = mid
    return lo


class Table:
    """Columns of one Arrow table, converted with errors that name file, row and column."""

    def __init__(self, table: pa.Table, path: Path, first_row: int) -> None:
        self.table = table
        self.path = path
        self.first_row = first_row  # number of the table's row 0 in messages
        self.names = list(table.column_names)

    def __len__(self) -> int:
        return self.table.num_rows

    def where(self, row: int, column: str) -> str:
        return f"{self.path}: row {row + self.first_row}, column {column}"

    def numbers(self, name: str, *, missing_ok: bool = False) -> np.ndarray:
        """(N,) float64 of a numeric column; every value finite (``missing_ok``: empty
        cells and NaN give NaN, infinities are still refused)."""
        column = self.table.column(name)
        if missing_ok and (pa.types.is_string(column.type)
                           or pa.types.is_large_string(column.type)):
            blank = pc.equal(pc.utf8_trim_whitespace(column), "")
            column = pc.if_else(blank, pa.scalar(None, column.type), column)
        if pa.types.is_string(column.type) or pa.types.is_large_string(column.type):
            try:
                values = pc.cast(column, pa.float64())
            except pa.ArrowInvalid:
                column = pc.utf8_trim_whitespace(column)
            try:
                values = pc.cast(column, pa.float64())
            except pa.ArrowInvalid:
                def fails(start: int, stop: int) -> bool:
                    try:
                        pc.cast(column.slice(start, stop - start), pa.float64())
                    except pa.ArrowInvalid:
                        return True
                    return False

                row = first_failing(len(column), fails)
                raise InputError(f"{self.where(row, name)}: expected a number, got "
                                 f"{column[row].as_py()!r}") from None
        elif pa.types.is_integer(column.type) or pa.types.is_floating(column.type) \
                or pa.types.is_decimal(column.type):
            values = pc.cast(column, pa.float64())
        else:
            raise InputError(f"{self.path}: column {name}: expected numbers, got values of "
                             f"type {column.type}")
        if values.null_count and missing_ok:
            values = pc.fill_null(values, np.nan)
        if values.null_count:
            row = int(np.flatnonzero(values.is_null().to_numpy(zero_copy_only=False))[0])
            raise InputError(f"{self.where(row, name)}: missing value, expected a number")
        array = np.asarray(values.to_numpy(), dtype=np.float64)
        bad = np.isinf(array) if missing_ok else ~np.isfinite(array)
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            raise InputError(f"{self.where(row, name)}: expected a finite number, got "
                             f"{array[row]}")
        return array

    def text_column(self, name: str) -> pa.ChunkedArray:
        """A column as Arrow strings (missing values as '')."""
        column = self.table.column(name)
        if not (pa.types.is_string(column.type) or pa.types.is_large_string(column.type)):
            try:
                column = pc.cast(column, pa.string())
            except (pa.ArrowInvalid, pa.ArrowNotImplementedError):
                column = pa.chunked_array(
                    [pa.array(["" if v is None else str(v) for v in column.to_pylist()])])
        return pc.fill_null(column, "")

    def texts(self, name: str) -> np.ndarray:
        """(N,) str of any column (missing values as '')."""
        return np.asarray(self.text_column(name).to_numpy(zero_copy_only=False)).astype(str)


def _read_csv(path: Path) -> Table:
    return Table(read_csv_columns(path, EXPECTED_COLUMNS), path, first_row=2)


def _read_parquet(path: Path) -> Table:
    if not path.exists():
        raise InputError(f"{path}: no such file")
    try:
        table = pa_parquet.read_table(path)
    except (pa.ArrowException, OSError) as error:
        raise InputError(f"{path}: not a readable Parquet table "
                         f"({str(error).splitlines()[0]})") from None
    return Table(table, path, first_row=1)


def read_table(path: Path) -> Table:
    """The table at ``path``: CSV (``.csv``, ``.txt``) or Parquet (``.parquet``, ``.pq``),
    by its extension."""
    suffix = path.suffix.lower()
    if suffix in _CSV_SUFFIXES:
        return _read_csv(path)
    if suffix in _PARQUET_SUFFIXES:
        return _read_parquet(path)
    raise InputError(f"{path}: unknown table format {suffix or '(no extension)'!r}; expected "
                     f"CSV ({', '.join(_CSV_SUFFIXES)}) or Parquet "
                     f"({', '.join(_PARQUET_SUFFIXES)})")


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
