"""CSV tables: read into named columns or rows of cell texts, and written from rows.

Every reader raises one-line :class:`~pcassoc.errors.InputError` messages that name the
file and, where there is one, the row and column.  Rows are numbered as in a text
editor: the header is row 1, the first data row 2.

- :func:`read_csv_columns`: comma-separated, a header row, every column as Arrow
  strings (pyarrow.csv; blank lines skipped, quoted fields may span lines);
- :func:`read_csv_records` and :func:`read_csv_dicts`: every record as the stdlib
  :mod:`csv` module parses it (blank lines kept as empty records, or skipped by the
  dict rows), for the readers whose accepted input is the csv module's;
- :func:`read_delimited_rows`: delimited text whose delimiter is found from the header
  line, with the physical line of each row;
- :func:`csv_text`: rows written as CSV text (``\\n`` line ends, minimal quoting).
"""

from __future__ import annotations

import contextlib
import csv
import io
import itertools
import math
import os
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import NamedTuple

import pyarrow as pa
import pyarrow.csv as pa_csv

from ..errors import InputError

__all__ = [
    "DelimitedRows",
    "csv_text",
    "finite_cell",
    "read_csv_columns",
    "read_csv_dicts",
    "read_csv_records",
    "read_delimited_rows",
]

#: What the csv module raises on text it cannot decode or parse.
_UNREADABLE = (UnicodeDecodeError, csv.Error)


@contextlib.contextmanager
def _reading(path: str | os.PathLike[str], not_found: str,
             also_unreadable: tuple[type[OSError], ...]) -> Iterator[None]:
    """Turn what reading the CSV file ``path`` raises into one-line InputErrors: a missing
    file is ``"<path>: <not_found>"``; undecodable or unparsable text, and the OS errors
    of ``also_unreadable``, ``"<path>: not a readable CSV table (<why>)"``."""
    try:
        yield
    except FileNotFoundError:
        raise InputError(f"{path}: {not_found}") from None
    except (*also_unreadable, *_UNREADABLE) as error:
        raise InputError(f"{path}: not a readable CSV table ({error})") from None


# --------------------------------------------------------------------------- writing


def csv_text(rows: Iterable[Sequence[object]], header: Sequence[str] | None = None) -> str:
    """CSV text of ``rows`` (each a sequence of cells, written with ``str``), after a
    ``header`` row when given; lines end in ``\\n``, cells are quoted only when needed.

    Examples
    --------
    >>> csv_text([(1, "a,b"), (2, "")], header=["id", "name"])
    'id,name\\n1,"a,b"\\n2,\\n'
    """
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    if header is not None:
        writer.writerow(header)
    writer.writerows(rows)
    return buffer.getvalue()


# --------------------------------------------------------------------------- columns


def read_csv_columns(path: Path, expected: str) -> pa.Table:
    """Every column of the CSV table ``path`` as Arrow strings, named by its header row.

    Header names are stripped of spaces; cells are kept as written (an empty cell is
    ``""``, never null).  ``expected`` says in the message for an empty file which
    columns the header should name.

    Raises
    ------
    InputError
        When the file is missing, not UTF-8 CSV, empty, names a column twice (row 1) or
        has a row with another number of fields than the header (that row named).

    Examples
    --------
    >>> import tempfile
    >>> path = Path(tempfile.mkdtemp()) / "t.csv"
    >>> _ = path.write_text("id , x\\na,1\\n")
    >>> read_csv_columns(path, "id, x").to_pydict()
    {'id': ['a'], 'x': ['1']}
    """
    with _reading(path, "no such file", (IsADirectoryError,)), \
            open(path, newline="", encoding="utf-8-sig") as handle:
        header = next(csv.reader(handle), None)
    names = [name.strip() for name in header or []]
    if not any(names):
        raise InputError(f"{path}: the file is empty; expected a header row with {expected}")
    doubled = sorted({name for name in names if names.count(name) > 1})
    if doubled:
        raise InputError(f"{path}: row 1: column(s) {', '.join(doubled)} appear more than once")
    try:
        return pa_csv.read_csv(
            path,
            read_options=pa_csv.ReadOptions(column_names=names, skip_rows=1),
            convert_options=pa_csv.ConvertOptions(
                column_types={name: pa.string() for name in names},
                strings_can_be_null=False, quoted_strings_can_be_null=False),
        )
    except pa.ArrowInvalid as error:
        raise InputError(_csv_problem(path, len(names), error)) from None


def _csv_problem(path: Path, n_columns: int, error: Exception) -> str:
    """One-line message for a CSV that pyarrow cannot parse, naming the first bad row."""
    try:
        with open(path, newline="", encoding="utf-8-sig") as handle:
            for number, fields in enumerate(csv.reader(handle), start=1):
                if fields and len(fields) != n_columns:
                    return (f"{path}: row {number}: expected {n_columns} fields (as in the "
                            f"header), got {len(fields)}")
    except _UNREADABLE as problem:
        return f"{path}: not a readable CSV table ({problem})"
    return f"{path}: not a readable CSV table ({str(error).splitlines()[0]})"


# --------------------------------------------------------------------------- records


def read_csv_records(path: str | os.PathLike[str], *, encoding: str | None = "utf-8-sig",
                     not_found: str = "no such file",
                     also_unreadable: tuple[type[OSError], ...] = ()) -> list[list[str]]:
    """Every record of the CSV file ``path`` as the csv module reads it, header first.

    A blank line is an empty record.  ``encoding`` is that of :func:`open` (None: the
    locale's).  A missing file is ``"<path>: <not_found>"``; text that is not in
    ``encoding`` or not CSV, and the OS errors of ``also_unreadable`` (e.g.
    ``(IsADirectoryError,)``), are ``"<path>: not a readable CSV table (<why>)"``; any
    other OS error propagates.

    Examples
    --------
    >>> import tempfile
    >>> path = Path(tempfile.mkdtemp()) / "t.csv"
    >>> _ = path.write_text('a,b\\n\\n1,"x\\ny"\\n')
    >>> read_csv_records(path)
    [['a', 'b'], [], ['1', 'x\\ny']]
    """
    with _reading(path, not_found, also_unreadable), \
            open(path, newline="", encoding=encoding) as handle:
        return list(csv.reader(handle))


def read_csv_dicts(path: str | os.PathLike[str], *, encoding: str | None = None
                   ) -> tuple[list[str], list[dict[str, str | None]]]:
    """The header and the rows of the CSV file ``path`` as :class:`csv.DictReader` reads
    them: blank lines skipped, a missing cell ``None``, extra cells under the key
    ``None``.  ``encoding`` as in :func:`read_csv_records` (here None, the locale's, by
    default); a missing file is ``"<path>: no such file"``, text that cannot be decoded
    or parsed ``"<path>: not a readable CSV table (<why>)"``, OS errors propagate.

    Examples
    --------
    >>> import tempfile
    >>> path = Path(tempfile.mkdtemp(), "t.csv")
    >>> path.write_text("a,b\\n1\\n\\n2,3\\n") > 0
    True
    >>> header, rows = read_csv_dicts(path)  # the blank line is skipped
    >>> header, rows[0], rows[1]
    (['a', 'b'], {'a': '1', 'b': None}, {'a': '2', 'b': '3'})
    """
    with _reading(path, "no such file", ()), \
            open(path, newline="", encoding=encoding) as handle:
        reader = csv.DictReader(handle)
        header = reader.fieldnames or []
        rows = list(reader)
    return list(header), rows


def finite_cell(path: str | os.PathLike[str], row: int, column: str, text: str | None
                ) -> float:
    """The cell ``text`` of ``row`` (numbered as in the file) and ``column`` as a finite
    float, else an InputError naming the file, row and column.

    Examples
    --------
    >>> finite_cell("t.csv", 2, "x", " 1.5")
    1.5
    >>> finite_cell("t.csv", 3, "x", "inf")
    Traceback (most recent call last):
    ...
    pcassoc.errors.InputError: t.csv: row 3, column x: NaN or infinite
    """
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise InputError(f"{path}: row {row}, column {column}: expected a number, "
                         f"got {text!r}") from None
    if not math.isfinite(value):
        raise InputError(f"{path}: row {row}, column {column}: NaN or infinite")
    return value


# --------------------------------------------------------------------------- delimited


class DelimitedRows(NamedTuple):
    """A delimited text table: its header names (stripped), its rows of cell texts (each
    padded with "" to the header's length) and the physical line each row ends on."""

    header: list[str]
    rows: list[list[str]]
    lines: list[int]


def read_delimited_rows(source: str, *, delimiters: tuple[str, ...], field_limit: int,
                        what: str) -> DelimitedRows:
    """Read delimited text: ``\\t`` for a ``.tsv``, else the one of ``delimiters`` most
    frequent in the header line (``,`` on a tie).  Rows of blank cells are skipped.

    ``field_limit`` is the largest field allowed (characters; the csv module's limit is
    raised to it while reading); ``what`` names the content in the message for text
    that is not UTF-8 (``"expected a UTF-8 CSV of <what>"``).

    Raises
    ------
    InputError
        When the file is empty, cannot be read, is not UTF-8, or is not valid CSV (the
        line named).

    Examples
    --------
    >>> import tempfile
    >>> path = Path(tempfile.mkdtemp()) / "t.csv"
    >>> _ = path.write_text("id; wkt\\n1;POINT (0 0)\\n\\n2\\n")
    >>> read_delimited_rows(str(path), delimiters=(",", ";"), field_limit=1 << 20,
    ...                     what="points")
    DelimitedRows(header=['id', 'wkt'], rows=[['1', 'POINT (0 0)'], ['2', '']], lines=[2, 4])
    """
    previous = csv.field_size_limit()
    csv.field_size_limit(max(previous, field_limit))
    try:
        with open(source, newline="", encoding="utf-8-sig") as handle:
            first = handle.readline()
            if not first.strip():
                raise InputError(f"{source}: empty; expected a header line naming the columns")
            delimiter = "\t" if source.lower().endswith(".tsv") else max(
                delimiters, key=lambda d: (first.count(d), d == ","))
            reader = csv.reader(itertools.chain([first], handle), delimiter=delimiter)
            header = [name.strip() for name in next(reader)]
            rows, lines = [], []
            for row in reader:
                if not any(value.strip() for value in row):
                    continue
                rows.append(row + [""] * (len(header) - len(row)))
                lines.append(reader.line_num)
    except UnicodeDecodeError as error:
        raise InputError(f"{source}: not UTF-8 text ({error.reason} at byte {error.start}); "
                         f"expected a UTF-8 CSV of {what}") from None
    except csv.Error as error:
        raise InputError(f"{source}: line {reader.line_num}: not valid CSV ({error})") from None
    except OSError as error:
        raise InputError(f"{source}: cannot be read ({error.strerror or error})") from None
    finally:
        csv.field_size_limit(previous)
    return DelimitedRows(header, rows, lines)
