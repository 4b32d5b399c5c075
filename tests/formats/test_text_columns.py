"""Whole columns as text: the bytes of Python's own formatting of each value, over values
of every size, sign and rounding case."""

from __future__ import annotations

import csv
import io
import json

import numpy as np
import pytest

from pcassoc.formats import text_columns as tc

_EDGES = [0.0, -0.0, np.nan, np.inf, -np.inf, 1e-310, 5e-324, 0.5e-6, 2.5e-6, -2.5e-7, 1e15,
          1e16, 9.9999999995e5, 0.1, 1e22, 2.0**53, 123456.0000005, 0.00015, 1e-4, 99999.95]


def _values(n=20_000, seed=2):
    rng = np.random.default_rng(seed)
    k = rng.integers(0, 9, n)
    return np.concatenate([rng.normal(0, 1, n) * 10.0 ** rng.integers(-12, 17, n),
                           rng.uniform(-1e7, 1e7, n),
                           np.rint(rng.uniform(0, 1e6, n) * 10.0 ** k) / 10.0 ** k,
                           rng.integers(-1000, 1000, n) / 8.0, _EDGES])


def _lines(cells):
    return bytes(tc.joined([cells, tc.literal_cells("\n", len(cells))])).decode().split("\n")[:-1]


@pytest.mark.parametrize("decimals", [0, 4, 6, 8])
def test_fixed_decimals_are_pythons(decimals):
    values = _values()
    rounded = np.round(values, decimals).tolist()
    assert _lines(tc.fixed_cells(values, decimals)) == [
        f"{v:.{decimals}f}" if np.isfinite(v) else "" for v in rounded]
    assert _lines(tc.json_fixed_cells(values, decimals)) == [
        repr(v) if np.isfinite(v) else "null" for v in rounded]


@pytest.mark.parametrize("significant", [1, 6, 10, 12])
def test_significant_digits_are_pythons(significant):
    values = _values()[:-len(_EDGES)] if significant == 1 else _values()
    texts = [f"{v:.{significant}g}" for v in values.tolist()]
    assert _lines(tc.general_cells(values, significant)) == [
        t if np.isfinite(v) else "" for t, v in zip(texts, values.tolist())]
    assert _lines(tc.json_general_cells(values, significant)) == [
        repr(float(t)) if np.isfinite(v) else "null" for t, v in zip(texts, values.tolist())]


def test_integers_and_strings_are_pythons():
    ints = np.array([0, -1, 7, 10**17, -(10**18), 2**62, -(2**63) + 1])
    assert _lines(tc.int_cells(ints)) == [str(v) for v in ints.tolist()]
    strings = ["a", "", "b,c", 'x"y', "é", "line\nbreak", "cr\rx", "tab\t", "\x00nul",
               "\u2028", "😀", "back\\slash", " sp "]

    def csv_cell(s):
        buffer = io.StringIO()
        csv.writer(buffer, lineterminator="\n").writerow([s, "z"])
        return buffer.getvalue()[:-3]

    join = lambda cells: bytes(tc.joined([cells, tc.literal_cells("|", len(strings))]))  # noqa
    assert join(tc.csv_string_cells(strings)).decode() == "".join(
        csv_cell(s) + "|" for s in strings)
    assert join(tc.json_string_cells(strings)).decode() == "".join(
        json.dumps(s) + "|" for s in strings)


def _near_ties(decimals, n=20_000, seed=3):
    """Values a few units in the last place from (k + 1/2)·10^-decimals, at every size."""
    rng = np.random.default_rng(seed)
    k = rng.integers(0, 10 ** rng.integers(1, 10, n))
    ties = (k + 0.5) / 10.0 ** decimals * np.where(rng.random(n) < 0.5, -1, 1)
    return ties + rng.integers(-2, 3, n) * np.spacing(ties)


@pytest.mark.parametrize("decimals", [0, 3, 6, 12])
def test_exact_decimals_are_those_of_pythons_formatting_and_round(decimals):
    values = np.concatenate([_values(), _near_ties(decimals), [1e300, -1e305, 2.0**60]])
    texts = [f"{v:.{decimals}f}" for v in values.tolist()]
    assert _lines(tc.fixed_cells(values, decimals, b"nan", exact=True, infinity=True)) == texts
    assert _lines(tc.fixed_cells(values, decimals, exact=True)) == [
        t if np.isfinite(v) else "" for t, v in zip(texts, values.tolist())]
    assert _lines(tc.json_fixed_cells(values, decimals, exact=True)) == [
        repr(round(v, decimals)) if np.isfinite(v) else "null" for v in values.tolist()]
    # the NumPy rounding the default mode copies picks other digits next to some ties
    numpy_mode = _lines(tc.fixed_cells(values, decimals, b"nan", infinity=True))
    assert (numpy_mode != texts) is (decimals > 0)


def test_infinities_written_as_python_writes_them():
    values = np.array([np.inf, -np.inf, np.nan, 1e307, -0.0])
    with np.errstate(over="ignore"):
        huge = f"{np.round(1e307, 2):.2f}"  # NumPy's rounding overflows: inf
    assert _lines(tc.fixed_cells(values, 2, b"NA", infinity=True)) == [
        "inf", "-inf", "NA", huge, "-0.00"]
    assert _lines(tc.fixed_cells(values, 2, b"NA", exact=True, infinity=True)) == [
        "inf", "-inf", "NA", f"{1e307:.2f}", "-0.00"]


def test_csv_rows_interleaved_rows_and_strings():
    names = ["a,b", "é", 'q"']
    ints = tc.int_cells(np.array([1, -2, 30]))
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerows(zip([1, -2, 30], names))
    assert tc.csv_rows([ints, tc.csv_string_cells(names)]).decode() == buffer.getvalue()
    assert tc.csv_rows([tc.int_cells(np.zeros(0, np.int64))]) == b""
    heads, items = tc.text_cells(["{", "é{", ""]), tc.fixed_cells(np.arange(5.0) / 3, 2)
    sources = np.array([0, 1, 1, 0, 0, 1, 1, 1])
    rows = np.array([0, 4, 0, 2, 1, 1, 2, 3])
    assert tc.interleaved([heads, items], sources, rows).decode() == "{1.330.00é{0.330.671.00"
    assert tc.interleaved([heads, items], np.zeros(0, int), np.zeros(0, int)) == b""
    assert tc.strings(tc.csv_string_cells(names)).tolist() == ['"a,b"', "é", '"q"""']
    assert tc.strings(tc.int_cells(np.zeros(0, np.int64))).tolist() == []


def test_joined_tables_longer_than_a_block(monkeypatch):
    monkeypatch.setattr(tc, "JOIN_ROWS", 7)
    values = _values(n=50)
    assert _lines(tc.fixed_cells(values, 3)) == [
        f"{v:.3f}" if np.isfinite(v) else "" for v in np.round(values, 3).tolist()]
