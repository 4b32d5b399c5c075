"""Atomic writes: a file appears complete at its final path, or not at all."""

from __future__ import annotations

import os

import pytest

from pcassoc.export.atomic import atomic_path, atomic_write_text, temp_path_for


def _names(folder):
    return sorted(p.name for p in folder.iterdir())


def test_success_moves_temp_to_final(tmp_path):
    final = tmp_path / "out.txt"
    with atomic_path(final) as tmp:
        assert tmp.parent == tmp_path
        assert tmp.name.startswith(f".out.txt.tmp-{os.getpid()}")
        assert not final.exists()  # nothing visible while writing
        tmp.write_text("done")
    assert final.read_text() == "done"
    assert _names(tmp_path) == ["out.txt"]


def test_exception_leaves_no_final_and_no_temp(tmp_path):
    final = tmp_path / "out.txt"
    with pytest.raises(RuntimeError, match="boom"):
        with atomic_path(final) as tmp:
            tmp.write_text("half")
            raise RuntimeError("boom")
    assert _names(tmp_path) == []


def test_exception_keeps_previous_content(tmp_path):
    final = tmp_path / "out.txt"
    final.write_text("old")
    with pytest.raises(KeyError):
        with atomic_path(final) as tmp:
            tmp.write_text("new, but broken")
            raise KeyError("x")
    assert final.read_text() == "old"
    assert _names(tmp_path) == ["out.txt"]


def test_overwrites_existing_file(tmp_path):
    final = tmp_path / "out.txt"
    final.write_text("old")
    atomic_write_text(final, "new")
    assert final.read_text() == "new"
    assert _names(tmp_path) == ["out.txt"]


def test_block_that_writes_nothing_is_an_error(tmp_path):
    final = tmp_path / "out.txt"
    with pytest.raises(FileNotFoundError, match="did not create"):
        with atomic_path(final):
            pass
    assert _names(tmp_path) == []


def test_missing_folder_is_reported(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        with atomic_path(tmp_path / "nope" / "out.txt"):
            pass  # pragma: no cover


def test_temp_paths_are_distinct_and_hidden(tmp_path):
    a, b = temp_path_for(tmp_path / "f.csv"), temp_path_for(tmp_path / "f.csv")
    assert a != b
    assert a.parent == tmp_path and a.name.startswith(".f.csv.tmp-")


@pytest.mark.parametrize("text", ["", "a\nb\n", "windows\r\nlines\r\n", "unicode µ m²\n"])
def test_atomic_write_text_is_verbatim(tmp_path, text):
    path = atomic_write_text(tmp_path / "t.txt", text, durable=False)
    assert path.read_bytes() == text.encode("utf-8")
