"""Whole columns of numbers and strings as text, the bytes Python's formatting gives.

A column of N cells is an (N, W) ``uint8`` matrix of UTF-8 bytes (:data:`Cells`) in
which :data:`SKIP` (0xFF, a byte UTF-8 never uses) fills what a cell does not need.  A
table is written by putting its columns and separators side by side and dropping the
SKIP bytes (:func:`joined`): the text of every row, in order, with NumPy alone, never a
Python string per cell.  The texts are those of Python's own formatting, byte for byte:

- :func:`fixed_cells`: ``f"{np.round(v, d):.{d}f}"``, or with ``exact`` ``f"{v:.{d}f}"``;
- :func:`general_cells`: ``f"{v:.{p}g}"``;
- :func:`json_fixed_cells` / :func:`json_general_cells`: ``repr`` of those rounded
  values, i.e. the number :func:`json.dumps` writes (``exact``: of Python's ``round``);
- :func:`int_cells`: ``str`` of integers;
- :func:`csv_string_cells` / :func:`json_string_cells`: a string as :mod:`csv` (minimal
  quoting) or :func:`json.dumps` (ASCII, escaped) writes it.

A cell without a value (``empty``, or a non-finite number) is ``null`` (default ``b""``).
The digits come from integer arithmetic on the rounded values; a value whose digits that
arithmetic cannot vouch for (beyond 2^52 after scaling, or next to a rounding tie for
``%g`` and for ``exact`` decimals) and a string that needs quoting or escaping are
formatted by Python instead.  :func:`csv_rows` makes CSV lines of cell matrices,
:func:`interleaved` puts rows of several matrices in any order (ragged text such as
rings of positions), :func:`strings` turns cells back into Python strings.
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Callable, Sequence

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

__all__ = ["JOIN_ROWS", "MAX_SIGNIFICANT", "SKIP", "csv_rows", "csv_string_cells",
           "fixed_cells", "general_cells", "int_cells", "interleaved", "joined",
           "json_fixed_cells", "json_general_cells", "json_string_cells", "literal_cells",
           "strings", "text_cells"]

#: the filler byte of a cell matrix (never part of UTF-8 text)
SKIP = 0xFF
#: rows of a cell table :func:`joined` puts side by side at a time
JOIN_ROWS = 8192
#: the most significant digits the %g fast path handles
MAX_SIGNIFICANT = 12
_POWERS = 10 ** np.arange(19, dtype=np.int64)
#: 10.0**k for k in [-_FLOAT_RANGE, _FLOAT_RANGE], looked up rather than raised per value
_FLOAT_RANGE = 305
_FLOAT_POWERS = 10.0 ** np.arange(-_FLOAT_RANGE, _FLOAT_RANGE + 1)
_ZERO, _MINUS, _POINT = ord("0"), ord("-"), ord(".")
#: characters that make the csv module quote a cell (and "\r", which some Pythons quote:
#: such cells go through the csv module itself)
_CSV_SPECIAL = '[,"\\n\\r]'
#: characters json.dumps (ensure_ascii) escapes: all but printable ASCII, and " and \
_JSON_SPECIAL = '[^ -~]|["\\\\]'
#: half-width of the band around a %g rounding tie left to Python, beyond the scaled
#: value's own rounding error (a few units in 2^-52 of it)
_TIE_MARGIN = 1e-4


# --------------------------------------------------------------------------- matrices


def literal_cells(text: str, n: int) -> np.ndarray:
    """(n, len) cells all holding ``text``.

    Examples
    --------
    >>> bytes(joined([literal_cells("ab", 2)]))
    b'abab'
    """
    row = np.frombuffer(text.encode(), dtype=np.uint8)
    return np.broadcast_to(row, (n, len(row)))


def joined(columns: Sequence[np.ndarray]) -> bytes:
    """The bytes of every row of the cell matrices side by side, rows one after another,
    without the :data:`SKIP` filler (put side by side :data:`JOIN_ROWS` rows at a time, so
    no copy of the whole table is made).

    Examples
    --------
    >>> bytes(joined([int_cells(np.array([1, -20])), literal_cells(";", 2)]))
    b'1;-20;'
    """
    columns = [np.asarray(c, dtype=np.uint8) for c in columns]
    n = len(columns[0]) if columns else 0
    parts = []
    for start in range(0, n, JOIN_ROWS):
        table = np.hstack([c[start:start + JOIN_ROWS] for c in columns])
        parts.append(table[table != SKIP])
    return b"".join(parts)


def csv_rows(columns: Sequence[np.ndarray]) -> bytes:
    """CSV lines of the cell matrices (cells as the csv module writes them, e.g.
    :func:`csv_string_cells`): each row's cells separated by commas, ending in ``\\n``.

    Examples
    --------
    >>> csv_rows([int_cells(np.array([1, 2])), csv_string_cells(["a,b", "c"])])
    b'1,"a,b"\\n2,c\\n'
    """
    n = len(columns[0])
    comma, newline = literal_cells(",", n), literal_cells("\n", n)
    parts = [part for column in columns for part in (column, comma)]
    parts[-1] = newline
    return joined(parts)


def _row_bytes(cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(bytes, starts): the text of every row of ``cells`` one after another, and the
    (N + 1,) offsets where each row's text starts (the last: the end)."""
    kept = np.count_nonzero(cells != SKIP, axis=1)
    starts = np.zeros(len(cells) + 1, dtype=np.int64)
    np.cumsum(kept, out=starts[1:])
    return np.frombuffer(joined([cells]), dtype=np.uint8), starts


def interleaved(tables: Sequence[np.ndarray], sources: np.ndarray, rows: np.ndarray) -> bytes:
    """The text of row ``rows[k]`` of the cell matrix ``tables[sources[k]]`` for every k,
    one after another: rows of tables of different widths and counts put in any order
    (e.g. each Feature's head, then its many vertices, then its tail).

    Examples
    --------
    >>> heads, items = text_cells(["A:", "B:"]), text_cells(["1", "22", "333"])
    >>> interleaved([heads, items], np.array([0, 1, 1, 0, 1]), np.array([0, 0, 1, 1, 2]))
    b'A:122B:333'
    """
    texts, starts = zip(*(_row_bytes(np.asarray(t, dtype=np.uint8)) for t in tables))
    base = np.cumsum([0, *(len(t) for t in texts)])[:-1]
    sources, rows = np.asarray(sources, dtype=np.intp), np.asarray(rows, dtype=np.intp)
    begin, end = np.zeros(len(rows), dtype=np.int64), np.zeros(len(rows), dtype=np.int64)
    for number, offsets in enumerate(starts):
        mine = sources == number
        begin[mine] = offsets[rows[mine]] + base[number]
        end[mine] = offsets[rows[mine] + 1] + base[number]
    lengths = end - begin
    # the index of each output byte: a run of consecutive indices a piece
    shift = np.repeat(begin - (np.cumsum(lengths) - lengths), lengths)
    return np.concatenate(texts)[shift + np.arange(len(shift))].tobytes()


def strings(cells: np.ndarray) -> np.ndarray:
    """(N,) object array of the text of each row of ``cells`` (Python str).

    Examples
    --------
    >>> strings(fixed_cells(np.array([1.0, np.nan]), 2)).tolist()
    ['1.00', '']
    """
    data, starts = _row_bytes(np.asarray(cells, dtype=np.uint8))
    text = pa.Array.from_buffers(pa.large_string(), len(cells),
                                 [None, pa.py_buffer(starts), pa.py_buffer(data)])
    return text.to_numpy(zero_copy_only=False)


def text_cells(texts: Sequence[str]) -> np.ndarray:
    """Cells holding each of ``texts`` as it is.

    Examples
    --------
    >>> bytes(joined([text_cells(["a", "bc"]), literal_cells(",", 2)]))
    b'a,bc,'
    """
    return _texts([t.encode() for t in texts])


def _texts(texts: Sequence[bytes]) -> np.ndarray:
    """(N, W) cells holding each of ``texts`` (bytes)."""
    n = len(texts)
    lengths = np.fromiter((len(t) for t in texts), dtype=np.int64, count=n)
    width = int(lengths.max(initial=0))
    out = np.full((n, width), SKIP, dtype=np.uint8)
    out[np.arange(width) < lengths[:, None]] = np.frombuffer(b"".join(texts), dtype=np.uint8)
    return out


def _overwrite(cells: np.ndarray, rows: np.ndarray, texts: Sequence[bytes]) -> np.ndarray:
    """``cells`` with ``rows`` holding ``texts`` instead (widened when they need it)."""
    if not len(rows):
        return cells
    other = _texts(texts)
    width = max(cells.shape[1], other.shape[1])
    out = np.full((len(cells), width), SKIP, dtype=np.uint8)
    out[:, :cells.shape[1]] = cells
    out[rows] = SKIP
    out[rows, :other.shape[1]] = other
    return out


def _digit_field(values: np.ndarray, shown: np.ndarray) -> np.ndarray:
    """(N, W) the last ``shown`` digits of each int64 ``values`` >= 0, zeros in front."""
    width = int(shown.max(initial=0))
    digits = np.empty((width, len(values)), dtype=np.uint8)
    rest = values.copy()
    for j in range(width - 1, -1, -1):  # a division by one scalar: NumPy's fast path
        rest, digits[j] = np.divmod(rest, 10)
    digits += _ZERO
    shown_here = np.arange(width)[None, :] >= width - shown[:, None]
    return np.where(shown_here, digits.T, np.uint8(SKIP))


def _n_digits(values: np.ndarray) -> np.ndarray:
    """Decimal digits of int64 values (1 for 0)."""
    return np.maximum(np.searchsorted(_POWERS, values, side="right"), 1)


def _number(negative: np.ndarray, integer: np.ndarray, fraction: np.ndarray,
            fraction_digits: np.ndarray, point: np.ndarray,
            lead: np.ndarray | None = None) -> np.ndarray:
    """Cells ``[-]integer[.fraction][e±XX]``: ``fraction`` shown with exactly
    ``fraction_digits`` digits, the point where ``point``, the exponent ``lead`` (at
    least two digits) where it is given and not None-masked (``lead`` rows < -999 have
    none)."""
    n = len(integer)
    parts = [np.where(negative, _MINUS, SKIP).astype(np.uint8)[:, None],
             _digit_field(integer, _n_digits(integer)),
             np.where(point, _POINT, SKIP).astype(np.uint8)[:, None],
             _digit_field(fraction, fraction_digits)]
    if lead is not None and (lead > -1000).any():
        has = lead > -1000
        size = np.abs(np.where(has, lead, 0))
        marks = np.full((n, 2), SKIP, dtype=np.uint8)
        marks[has, 0] = ord("e")
        marks[has, 1] = np.where(lead[has] < 0, _MINUS, ord("+"))
        parts += [marks, _digit_field(size, np.where(has, np.maximum(_n_digits(size), 2), 0))]
    return np.hstack(parts)


def _finish(cells: np.ndarray, values: np.ndarray, empty: np.ndarray, python: np.ndarray,
            python_text: Callable[[float], str], null: bytes) -> np.ndarray:
    """Rows ``python`` formatted by ``python_text`` and rows ``empty`` as ``null``."""
    rows = np.flatnonzero(empty | python)
    texts = [python_text(v).encode() if slow else null
             for v, slow in zip(values[rows].tolist(), python[rows].tolist())]
    return _overwrite(cells, rows, texts)


# --------------------------------------------------------------------------- numbers


def _rounded(values: np.ndarray, decimals: int, exact: bool = False,
             infinity: bool = False):
    """(shown, empty, python, units): the values Python formats (``np.round(values,
    decimals)``, or with ``exact`` the values themselves), the rows without a value
    (non-finite, or with ``infinity`` NaN only), the rows Python formats (a double too
    coarse for exact digits, an infinity; with ``exact`` also a value next to a rounding
    tie, where NumPy's scaled rounding and the correctly rounded decimals may differ) and
    |rounded|·10^decimals as int64 (0 in the other rows)."""
    values = np.asarray(values, dtype=np.float64)
    with np.errstate(over="ignore", invalid="ignore"):
        rounded = np.round(values, decimals)
        shown = values if exact else rounded
        empty = np.isnan(shown) if infinity else ~np.isfinite(shown)
        # the double nearest to k·10^-d prints as k·10^-d while its spacing is below 10^-d
        python = ~empty & ~(np.abs(np.spacing(rounded)) < 10.0 ** -decimals)
        if exact:
            # |values|·10^d is off the exact product by half its spacing at most
            scaled = np.abs(values) * 10.0 ** decimals
            tie = np.abs(scaled - np.floor(scaled) - 0.5) <= _TIE_MARGIN + np.spacing(scaled)
            python |= ~empty & tie
    exact_rows = ~empty & ~python
    units = np.zeros(len(rounded), dtype=np.int64)
    units[exact_rows] = np.rint(np.abs(rounded[exact_rows]) * 10.0 ** decimals).astype(np.int64)
    return shown, empty, python, units


def fixed_cells(values: np.ndarray, decimals: int, null: bytes = b"", *, exact: bool = False,
                infinity: bool = False) -> np.ndarray:
    """``f"{np.round(v, decimals):.{decimals}f}"`` of each of (N,) values; with ``exact``
    ``f"{v:.{decimals}f}"``, the correctly rounded decimals of the double itself.

    A non-finite value is ``null``; with ``infinity`` only NaN is, an infinity is written
    as Python writes it (``inf``, ``-inf``).

    Examples
    --------
    >>> cells = fixed_cells(np.array([1.5, -0.0000001, np.nan, 2.0000005]), 6)
    >>> bytes(joined([cells, literal_cells(" ", 4)]))
    b'1.500000 -0.000000  2.000000 '
    >>> cells = fixed_cells(np.array([2.0000005, np.nan, -np.inf]), 6, b"nan", exact=True,
    ...                     infinity=True)
    >>> bytes(joined([cells, literal_cells(" ", 3)]))
    b'2.000001 nan -inf '
    """
    shown, empty, python, units = _rounded(values, decimals, exact, infinity)
    scale = _POWERS[decimals]
    cells = _number(np.signbit(shown), units // scale, units % scale,
                    np.full(len(units), decimals), np.full(len(units), decimals > 0))
    return _finish(cells, shown, empty, python, lambda v: f"{v:.{decimals}f}", null)


def _shortest(negative: np.ndarray, digits: np.ndarray, exponent: np.ndarray,
              positional_below: int, point_zero: bool) -> np.ndarray:
    """Cells of ±digits·10^exponent with the trailing zeros of ``digits`` dropped:
    positional when the leading digit's exponent is in [-4, positional_below), else
    d.ddde±XX; ``point_zero`` writes an integer as ``5.0`` (repr), not ``5`` (%g)."""
    digits, exponent = digits.copy(), exponent.copy()
    rows = np.flatnonzero((digits % 10 == 0) & (digits != 0))
    while len(rows):
        digits[rows] //= 10
        exponent[rows] += 1
        rows = rows[digits[rows] % 10 == 0]
    zero = digits == 0
    exponent[zero] = 0
    count = _n_digits(digits)
    lead = exponent + count - 1
    positional = (lead >= -4) & (lead < positional_below)
    whole = positional & (exponent >= 0)
    shift = np.where(positional & ~whole, -exponent, np.where(positional, 0, count - 1))
    shift = np.clip(shift, 0, 18)
    integer = np.where(whole, digits * _POWERS[np.where(whole, exponent, 0)],
                       digits // _POWERS[shift])
    fraction = np.where(whole, 0, digits % _POWERS[shift])
    shown = np.where(whole, int(point_zero), shift)
    return _number(negative, integer, fraction, shown, shown > 0,
                   np.where(positional, -1000, lead))


def json_fixed_cells(values: np.ndarray, decimals: int, null: bytes = b"null", *,
                     exact: bool = False) -> np.ndarray:
    """``repr(np.round(v, decimals))`` of each value: its JSON number; with ``exact``
    ``repr(round(v, decimals))``, Python's correctly rounded ``round``.

    Examples
    --------
    >>> cells = json_fixed_cells(np.array([85000.0, 0.0000123, -1.25, -0.0, np.inf]), 6)
    >>> bytes(joined([cells, literal_cells(" ", 5)]))
    b'85000.0 1.2e-05 -1.25 -0.0 null '
    >>> values = np.array([2.0000005, -1e-9])
    >>> [bytes(joined([json_fixed_cells(values, 6, exact=e), literal_cells(" ", 2)]))
    ...  for e in (False, True)]
    [b'2.0 -0.0 ', b'2.000001 -0.0 ']
    """
    shown, empty, python, units = _rounded(values, decimals, exact)
    cells = _shortest(np.signbit(shown), units, np.full(len(units), -decimals), 16, True)
    python_text = (lambda v: repr(round(v, decimals))) if exact else repr
    return _finish(cells, shown, empty, python, python_text, null)


def _power(exponent: np.ndarray) -> np.ndarray:
    """10.0**exponent, from the table (exponents beyond it clipped)."""
    return _FLOAT_POWERS[np.clip(exponent + _FLOAT_RANGE, 0, 2 * _FLOAT_RANGE)]


def _significant(values: np.ndarray, significant: int):
    """(empty, python, digits, exponent): the ``significant``-digit mantissa of each
    finite value and the exponent of its last digit (value ≈ ±digits·10^exponent);
    ``python`` marks values next to a rounding tie or out of the safe range."""
    if not 1 <= significant <= MAX_SIGNIFICANT:
        raise ValueError(f"significant: expected 1 to {MAX_SIGNIFICANT} digits, "
                         f"got {significant}")
    empty = ~np.isfinite(values)
    size = np.abs(np.where(empty, 1.0, values))
    nonzero = size > 0
    low, high = 10.0 ** (significant - 1), 10.0 ** significant
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        lead = np.floor(np.log10(np.where(nonzero, size, 1.0))).astype(np.int64)
        lead = np.clip(lead, -300, 300)  # beyond: not a safe value, formatted by Python
        scaled = size * _power(significant - 1 - lead)
        for step in (-1, 1):  # log10 may be one off next to a power of ten
            fix = (scaled < low) if step < 0 else (scaled >= high)
            lead[fix] += step
            scaled[fix] = size[fix] * _power(significant - 1 - lead[fix])
        finite = np.isfinite(scaled) & (scaled < 2.0 ** 52) & (np.abs(lead) < 290)
        safe = np.where(finite, scaled, 0.0)
        margin = _TIE_MARGIN + 8 * 2.0 ** -52 * high
        tie = np.abs(safe - np.floor(safe) - 0.5) < margin
    python = ~empty & nonzero & (~finite | tie)
    digits = np.rint(safe).astype(np.int64)
    carry = digits == _POWERS[significant]
    digits[carry] = _POWERS[significant - 1]
    lead[carry] += 1
    digits[~nonzero | python] = 0
    return empty, python, digits, lead - (significant - 1)


def general_cells(values: np.ndarray, significant: int, null: bytes = b"") -> np.ndarray:
    """``f"{v:.{significant}g}"`` of each value.

    Examples
    --------
    >>> cells = general_cells(np.array([1.4741451e-5, -0.42983376, 0.0, 1.5e11]), 10)
    >>> bytes(joined([cells, literal_cells(" ", 4)]))
    b'1.4741451e-05 -0.42983376 0 1.5e+11 '
    """
    values = np.asarray(values, dtype=np.float64)
    empty, python, digits, exponent = _significant(values, significant)
    cells = _shortest(np.signbit(values), digits, exponent, significant, False)
    return _finish(cells, values, empty, python, lambda v: f"{v:.{significant}g}", null)


def json_general_cells(values: np.ndarray, significant: int, null: bytes = b"null"
                       ) -> np.ndarray:
    """``repr(float(f"{v:.{significant}g}"))`` of each value: its JSON number.

    Examples
    --------
    >>> cells = json_general_cells(np.array([1.4741451e-5, 2.0, 123456789012.0]), 10)
    >>> bytes(joined([cells, literal_cells(" ", 3)]))
    b'1.4741451e-05 2.0 123456789000.0 '
    """
    values = np.asarray(values, dtype=np.float64)
    empty, python, digits, exponent = _significant(values, significant)
    cells = _shortest(np.signbit(values), digits, exponent, 16, True)
    return _finish(cells, values, empty, python,
                   lambda v: repr(float(f"{v:.{significant}g}")), null)


def int_cells(values: np.ndarray, empty: np.ndarray | None = None, null: bytes = b""
              ) -> np.ndarray:
    """``str`` of each of (N,) integers; ``null`` where ``empty``.

    Examples
    --------
    >>> bytes(joined([int_cells(np.array([7, -1, 3]), np.array([0, 0, 1], bool)),
    ...               literal_cells(",", 3)]))
    b'7,-1,,'
    """
    values = np.asarray(values, dtype=np.int64)
    big = (values >= _POWERS[18]) | (values <= -_POWERS[18])
    size = np.where(big, 0, np.abs(values))
    cells = _number(values < 0, size, np.zeros_like(size), np.zeros_like(size),
                    np.zeros(len(size), bool))
    empty = np.zeros(len(values), bool) if empty is None else np.asarray(empty, bool)
    rows = np.flatnonzero(empty | big)
    return _overwrite(cells, rows, [null if empty[row] else str(values[row]).encode()
                                    for row in rows.tolist()])


# --------------------------------------------------------------------------- strings


def _string_cells(values: Sequence[str] | np.ndarray, special: str,
                  wrap: tuple[bytes, bytes], python_text: Callable[[str], str],
                  empty: np.ndarray | None, null: bytes) -> np.ndarray:
    # a list, not NumPy's fixed-width strings, whose conversion stops at a NUL
    text = values if isinstance(values, pa.Array) else pa.array(
        values.tolist() if isinstance(values, np.ndarray) else list(values), type=pa.string())
    n = len(text)
    _, offsets, data = text.buffers()
    bounds = np.frombuffer(offsets, dtype=np.int32)[text.offset:text.offset + n + 1]
    lengths = np.diff(bounds)
    head, tail = wrap
    width = int(lengths.max(initial=0))
    out = np.full((n, len(head) + width + len(tail)), SKIP, dtype=np.uint8)
    inside = np.arange(width) < lengths[:, None]
    raw = np.frombuffer(data, dtype=np.uint8) if data is not None else np.zeros(0, np.uint8)
    out[:, len(head):len(head) + width][inside] = raw[bounds[0]:bounds[-1]]
    if head:  # ends of the wrapping, right after each string
        out[:, :len(head)] = np.frombuffer(head, dtype=np.uint8)
        columns = len(head) + lengths[:, None] + np.arange(len(tail))
        out[np.arange(n)[:, None], columns] = np.frombuffer(tail, dtype=np.uint8)
    odd = pc.match_substring_regex(text, special).to_numpy(zero_copy_only=False)
    rows = np.flatnonzero(odd | (empty if empty is not None else False))
    texts = [null if empty is not None and empty[row] else
             python_text(text[int(row)].as_py()).encode() for row in rows]
    return _overwrite(out, rows, texts)


def _csv_cell(value: str) -> str:
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerow([value, ""])
    return buffer.getvalue()[:-2]


def csv_string_cells(values: Sequence[str] | np.ndarray, empty: np.ndarray | None = None,
                     null: bytes = b"") -> np.ndarray:
    """Each string as the csv module writes it in a row (quoted when it holds a comma,
    a quote or a line break); ``null`` where ``empty``.

    Examples
    --------
    >>> cells = csv_string_cells(["a", "b,c", 'x"y', ""])
    >>> bytes(joined([cells, literal_cells(";", 4)]))
    b'a;"b,c";"x""y";;'
    """
    return _string_cells(values, _CSV_SPECIAL, (b"", b""), _csv_cell, empty, null)


def json_string_cells(values: Sequence[str] | np.ndarray, empty: np.ndarray | None = None,
                      null: bytes = b"null") -> np.ndarray:
    """Each string as :func:`json.dumps` writes it (quoted, non-ASCII escaped); ``null``
    where ``empty``.

    Examples
    --------
    >>> cells = json_string_cells(["a", "é", 'q"'], np.array([0, 0, 1], bool))
    >>> bytes(joined([cells, literal_cells(",", 3)]))
    b'"a","\\\\u00e9",null,'
    """
    return _string_cells(values, _JSON_SPECIAL, (b'"', b'"'), json.dumps, empty, null)
