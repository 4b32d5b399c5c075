"""Binary little-endian PLY: headers, elements of packed records, and a reader of them.

An element is a NumPy structured dtype of packed little-endian fields, in the order of
the header's ``property`` lines (:func:`ply_properties`): a scalar field is
``property <type> <name>``; a count field followed by a fixed-size subarray field (the
``("n", "u1"), ("vertex_indices", "<i4", (3,))`` of a triangle) is one
``property list <count type> <item type> <name>``.  :func:`write_ply` writes the header
(:func:`ply_header`) and the records' bytes, :func:`read_ply` reads a file back into
records of the dtypes the caller expects, refusing any other layout with an
:class:`~pcassoc.errors.InputError` that names the file and what was expected.
Coordinates and their CRS are the caller's: the CRS travels as the header's
``comment crs …`` line (:func:`crs_comment`, :func:`header_comment`).
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ..errors import InputError

if TYPE_CHECKING:
    import pyproj

__all__ = [
    "PLY_TYPE_NAMES",
    "PlyElement",
    "PlyRecords",
    "crs_comment",
    "header_comment",
    "ply_header",
    "ply_properties",
    "read_ply",
    "write_ply",
]

#: PLY property type of each NumPy dtype string (packed little-endian records).
PLY_TYPE_NAMES = {"<f8": "double", "<i4": "int", "|u1": "uchar"}

_END_HEADER = b"end_header\n"


# --------------------------------------------------------------------------- header


def crs_comment(crs: pyproj.CRS) -> str:
    """The ``crs`` comment of a PLY header: ``EPSG:code``, or the CRS name, on one line.

    Examples
    --------
    >>> import pyproj
    >>> crs_comment(pyproj.CRS("EPSG:7415"))
    'crs EPSG:7415'
    """
    crs_text = crs.to_string() if crs.to_epsg() else crs.name
    return "crs " + " ".join(crs_text.split())


def ply_properties(dtype: np.dtype) -> list[str]:
    """``property …`` header lines of a packed record dtype, in its order.

    A scalar field is ``property <type> <name>``; a scalar count field followed by a
    subarray field is one ``property list <count type> <item type> <name>``.

    Examples
    --------
    >>> ply_properties(np.dtype([("x", "<f8"), ("id", "<i4")]))
    ['property double x', 'property int id']
    >>> ply_properties(np.dtype([("n", "u1"), ("vertex_indices", "<i4", (3,))]))
    ['property list uchar int vertex_indices']
    """
    names = dtype.names
    lines = []
    k = 0
    while k < len(names):
        field = dtype[names[k]]
        following = dtype[names[k + 1]] if k + 1 < len(names) else None
        if field.shape == () and following is not None and following.shape != ():
            lines.append(f"property list {PLY_TYPE_NAMES[field.str]} "
                         f"{PLY_TYPE_NAMES[following.base.str]} {names[k + 1]}")
            k += 2
        else:
            lines.append(f"property {PLY_TYPE_NAMES[field.str]} {names[k]}")
            k += 1
    return lines


def ply_header(comments: list[str], elements: list[tuple[str, int, list[str]]],
               crs: pyproj.CRS | None = None) -> bytes:
    """A binary little-endian PLY header.

    Parameters
    ----------
    comments : list of str
        Comment lines, without the ``comment`` keyword.
    elements : list of (name, count, property lines)
        The elements in file order (see :func:`ply_properties`).
    crs : pyproj.CRS, optional
        When given, a last comment names it (:func:`crs_comment`).

    Examples
    --------
    >>> header = ply_header(["hi"], [("vertex", 2, ["property double x"])])
    >>> header.decode("ascii").splitlines()[2:]
    ['comment hi', 'element vertex 2', 'property double x', 'end_header']
    """
    lines = ["ply", "format binary_little_endian 1.0", *("comment " + c for c in comments)]
    if crs is not None:
        lines.append("comment " + crs_comment(crs))
    for name, count, properties in elements:
        lines += [f"element {name} {count}", *properties]
    lines.append("end_header")
    return ("\n".join(lines) + "\n").encode("ascii")


def header_comment(header: list[str], keyword: str) -> str | None:
    """The text after ``comment <keyword> `` on the first header line that has it.

    Examples
    --------
    >>> header_comment(["ply", "comment crs EPSG:7415", "end_header"], "crs")
    'EPSG:7415'
    >>> header_comment(["ply"], "crs") is None
    True
    """
    start = f"comment {keyword} "
    return next((line[len(start):] for line in header if line.startswith(start)), None)


# --------------------------------------------------------------------------- writing


class PlyElement(NamedTuple):
    """One element of a PLY file: ``count`` records of ``dtype``, given in chunks.

    ``records`` yields (K_i,) arrays of ``dtype`` whose lengths add up to ``count``; they
    are written one after another, so an element can be built and written a chunk at a
    time.
    """

    name: str
    count: int
    dtype: np.dtype
    records: Iterable[np.ndarray]

    @classmethod
    def of(cls, name: str, records: np.ndarray) -> PlyElement:
        """The element ``name`` holding all of ``records`` ((K,) structured array)."""
        return cls(name, len(records), records.dtype, (records,))


def write_ply(path: str | os.PathLike[str], comments: list[str],
              elements: Sequence[PlyElement], crs: pyproj.CRS | None = None) -> None:
    """Write a binary little-endian PLY file straight to ``path`` (not atomically).

    Parameters
    ----------
    path : path-like
        Target file.
    comments : list of str
        Header comments, without the ``comment`` keyword (see :func:`ply_header`).
    elements : sequence of PlyElement
        The elements in file order; properties from their dtypes (:func:`ply_properties`).
    crs : pyproj.CRS, optional
        Named in a last comment (:func:`crs_comment`).

    Examples
    --------
    >>> import tempfile
    >>> vertex = np.zeros(2, dtype=[("x", "<f8"), ("id", "<i4")])
    >>> path = Path(tempfile.mkdtemp()) / "v.ply"
    >>> write_ply(path, ["two points"], [PlyElement.of("vertex", vertex)])
    >>> read_ply(path, [("vertex", vertex.dtype)]).records["vertex"].tolist()
    [(0.0, 0), (0.0, 0)]
    """
    header = ply_header(comments, [(element.name, element.count,
                                    ply_properties(element.dtype)) for element in elements],
                        crs)
    with open(path, "wb") as handle:
        handle.write(header)
        for element in elements:
            for records in element.records:
                _write_records(handle, records)


#: records written to the file at a time (a contiguous block is written without a copy)
_WRITE_ROWS = 1 << 16


def _write_records(handle, records: np.ndarray) -> None:
    """The bytes of ``records`` (any shape, C order), never copied whole."""
    flat = records.reshape(-1)
    for start in range(0, len(flat), _WRITE_ROWS):
        handle.write(np.ascontiguousarray(flat[start:start + _WRITE_ROWS]).view(np.uint8))


# --------------------------------------------------------------------------- reading


class PlyRecords(NamedTuple):
    """A PLY file as read: its header lines and each element's (K,) records."""

    header: list[str]
    records: dict[str, np.ndarray]


def _body(path: Path) -> tuple[list[str], bytes, int]:
    """Header lines, the raw bytes and the offset of the body of a binary PLY file."""
    try:
        raw = path.read_bytes()
    except OSError as error:
        raise InputError(f"{path}: cannot read ({error.strerror})") from None
    end = raw.find(_END_HEADER)
    if not raw.startswith(b"ply\n") or end < 0:
        raise InputError(f"{path}: not a PLY file (no 'ply' … 'end_header' header)")
    try:
        header = raw[:end].decode("ascii").splitlines()
    except UnicodeDecodeError:
        raise InputError(f"{path}: the PLY header is not ASCII text") from None
    if "format binary_little_endian 1.0" not in header:
        raise InputError(f"{path}: expected a binary little-endian PLY file")
    return header, raw, end + len(_END_HEADER)


def _elements(header: list[str]) -> dict[str, tuple[int, list[str]]]:
    """Element name → (record count, its ``property …`` lines), in header order."""
    elements: dict[str, tuple[int, list[str]]] = {}
    name = None
    for line in header:
        words = line.split()
        if words[:1] == ["element"] and len(words) == 3 and words[2].isdigit():
            name = words[1]
            elements[name] = (int(words[2]), [])
        elif words[:1] == ["property"] and name is not None:
            elements[name][1].append(" ".join(words))
    return elements


def read_ply(path: str | os.PathLike[str],
             expected: Sequence[tuple[str, np.dtype]]) -> PlyRecords:
    """Read a binary little-endian PLY whose elements are ``expected``.

    Parameters
    ----------
    path : path-like
        The file.
    expected : sequence of (name, dtype)
        The elements the file must hold, in file order, each with the packed record
        dtype its properties must match (:func:`ply_properties`).

    Returns
    -------
    PlyRecords
        The header lines and, per element, its (K,) records (read-only, in file order).

    Raises
    ------
    InputError
        When the file cannot be read, is not a binary little-endian PLY, has other
        elements or properties, is truncated or has bytes after the last element.
    """
    path = Path(path)
    header, raw, offset = _body(path)
    elements = _elements(header)
    names = [name for name, _ in expected]
    if list(elements) != names:
        raise InputError(f"{path}: PLY elements {list(elements)}; expected {names} "
                         "(not written by pcassoc?)")
    out = {}
    for name, dtype in expected:
        count, found = elements[name]
        properties = ply_properties(dtype)
        if found != properties:
            raise InputError(f"{path}: element {name} has properties "
                             f"{', '.join(p.split()[-1] for p in found)}; expected "
                             f"{', '.join(p.split()[-1] for p in properties)}")
        if offset + count * dtype.itemsize > len(raw):
            raise InputError(f"{path}: truncated: the header announces {count} {name} "
                             f"records, the file ends before them")
        out[name] = np.frombuffer(raw, dtype=dtype, count=count, offset=offset)
        offset += count * dtype.itemsize
    if offset != len(raw):
        raise InputError(f"{path}: {len(raw) - offset} bytes after the last element")
    return PlyRecords(header, out)
