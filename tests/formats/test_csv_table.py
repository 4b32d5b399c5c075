"""pcassoc.formats.csv_table: CSV read into named columns and rows, errors that name the
file, row and column, and CSV text written from rows."""

from __future__ import annotations

import pytest

from pcassoc.errors import InputError
from pcassoc.formats.csv_table import (
    csv_text,
    finite_cell,
    read_csv_columns,
    read_csv_dicts,
    read_csv_records,
    read_delimited_rows,
)


def _file(tmp_path, text: str | bytes, name: str = "t.csv"):
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return path


# --------------------------------------------------------------------------- columns


def test_columns_are_named_by_the_header_and_kept_as_text(tmp_path):
    path = _file(tmp_path, "\ufeff id ,x,note\na,1.5,\n\nb,2,\"x, y\"\n")
    table = read_csv_columns(path, "id, x")
    assert table.column_names == ["id", "x", "note"]
    assert table.to_pydict() == {"id": ["a", "b"], "x": ["1.5", "2"], "note": ["", "x, y"]}


@pytest.mark.parametrize(("text", "message"), [
    ("", "t.csv: the file is empty; expected a header row with id, x"),
    ("id,x,id\n1,2,3\n", "t.csv: row 1: column(s) id appear more than once"),
    ("id,x\na,1\nb,2,3\n", "t.csv: row 3: expected 2 fields (as in the header), got 3"),
    (b"id,x\na,\xe9\n", "t.csv: not a readable CSV table ('utf-8' codec can't decode"),
])
def test_column_errors_name_file_and_row(tmp_path, text, message):
    with pytest.raises(InputError) as caught:
        read_csv_columns(_file(tmp_path, text), "id, x")
    assert message in str(caught.value)
    assert "\n" not in str(caught.value)


def test_column_reader_missing_file_and_folder(tmp_path):
    with pytest.raises(InputError, match=r"nothing\.csv: no such file"):
        read_csv_columns(tmp_path / "nothing.csv", "id")
    with pytest.raises(InputError, match="not a readable CSV table"):
        read_csv_columns(tmp_path, "id")


# --------------------------------------------------------------------------- records


def test_records_keep_blank_lines_and_quoted_newlines(tmp_path):
    path = _file(tmp_path, 'a,b\n\n1,"x\ny"\n')
    assert read_csv_records(path) == [["a", "b"], [], ["1", "x\ny"]]


def test_record_errors_say_what_the_caller_asks(tmp_path):
    with pytest.raises(InputError, match=r"nothing\.csv: no such temperature file$"):
        read_csv_records(tmp_path / "nothing.csv", not_found="no such temperature file")
    with pytest.raises(InputError, match="not a readable CSV table"):
        read_csv_records(tmp_path, also_unreadable=(IsADirectoryError,))
    with pytest.raises(IsADirectoryError):  # not among the unreadable ones: left alone
        read_csv_records(tmp_path)
    with pytest.raises(InputError, match=r"t\.csv: not a readable CSV table \(field larger"):
        read_csv_records(_file(tmp_path, "a\n" + "x" * 200_000 + "\n"))


def test_dict_rows_as_the_csv_module_gives_them(tmp_path):
    header, rows = read_csv_dicts(_file(tmp_path, "a,b\n1\n\n2,3,4\n"))
    assert header == ["a", "b"]
    assert rows == [{"a": "1", "b": None}, {"a": "2", "b": "3", None: ["4"]}]
    assert read_csv_dicts(_file(tmp_path, "", "empty.csv")) == ([], [])


@pytest.mark.parametrize(("text", "message"), [
    ("x", "t.csv: row 4, column height_m: expected a number, got 'x'"),
    (None, "t.csv: row 4, column height_m: expected a number, got None"),
    ("nan", "t.csv: row 4, column height_m: NaN or infinite"),
    ("-inf", "t.csv: row 4, column height_m: NaN or infinite"),
])
def test_cell_errors_name_file_row_and_column(text, message):
    with pytest.raises(InputError) as caught:
        finite_cell("t.csv", 4, "height_m", text)
    assert str(caught.value) == message


def test_finite_cells():
    assert finite_cell("t.csv", 2, "x", " 2.5 ") == 2.5
    assert finite_cell("t.csv", 2, "x", "1e3") == 1000.0


# --------------------------------------------------------------------------- delimited


def test_delimited_rows_find_the_delimiter_and_the_lines(tmp_path):
    path = _file(tmp_path, 'id;wkt\n1;"POLYGON ((0 0,\n1 0, 1 1, 0 0))"\n\n ; \n2\n')
    rows = read_delimited_rows(str(path), delimiters=(",", ";"), field_limit=1 << 20,
                               what="footprints")
    assert rows.header == ["id", "wkt"]
    assert rows.rows == [["1", "POLYGON ((0 0,\n1 0, 1 1, 0 0))"], ["2", ""]]
    assert rows.lines == [3, 6]


@pytest.mark.parametrize(("text", "message"), [
    ("\n", "t.csv: empty; expected a header line naming the columns"),
    (b"id,wkt\n1,\xff\n", "t.csv: not UTF-8 text (invalid start byte at byte 9); expected a "
                          "UTF-8 CSV of footprints"),
    ("id,wkt\n1,a\n2," + "x" * 200_000 + "\n",
     "t.csv: line 3: not valid CSV (field larger than field limit (131072))"),
])
def test_delimited_errors_name_file_and_line(tmp_path, text, message):
    with pytest.raises(InputError) as caught:
        read_delimited_rows(str(_file(tmp_path, text)), delimiters=(",",), field_limit=1000,
                            what="footprints")
    assert str(caught.value).endswith(message)


def test_the_field_limit_is_restored(tmp_path):
    import csv

    before = csv.field_size_limit()
    path = _file(tmp_path, "id,wkt\n1," + "x" * 200_000 + "\n")
    rows = read_delimited_rows(str(path), delimiters=(",",), field_limit=1 << 20, what="x")
    assert len(rows.rows[0][1]) == 200_000
    assert csv.field_size_limit() == before


# --------------------------------------------------------------------------- writing


def test_written_text_reads_back(tmp_path):
    rows = [["a", "1.5", ""], ["b, c", 'say "hi"', "line\nbreak"]]
    text = csv_text(rows, header=["id", "x", "note"])
    assert text.startswith("id,x,note\na,1.5,\n")
    path = _file(tmp_path, text)
    assert read_csv_records(path) == [["id", "x", "note"], *rows]
    assert read_csv_columns(path, "id").to_pydict()["x"] == ["1.5", 'say "hi"']
    assert csv_text([]) == ""
