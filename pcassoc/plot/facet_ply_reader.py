"""Reader of the two PLY files of a run's output folder that a scene draws: the facet
outlines of ``facets.ply`` (:func:`pcassoc.export.facets.write_facets_ply`) and the member
points of ``facet_points.ply`` (:func:`pcassoc.export.facets.write_facet_points_ply`).

Only the binary little-endian layout pcassoc writes is accepted (read with
:func:`pcassoc.formats.ply.read_ply`); anything else is an
:class:`~pcassoc.errors.InputError` naming the file and what was expected.  Coordinates
are those of the file (the run's projected CRS, metres), its CRS the ``comment crs``
line of the header.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pyproj

from ..errors import InputError
from ..formats.ply import header_comment, read_ply
from .point_labels import SURFACE_LABELS

__all__ = ["ply_header_crs", "read_facet_points_ply", "read_facets_ply"]


def _ply_crs(header: list[str]) -> pyproj.CRS | None:
    """The CRS of the header's ``comment crs`` line; None when absent or not a CRS."""
    text = header_comment(header, "crs")
    if text is None:
        return None
    try:
        return pyproj.CRS.from_user_input(text)
    except pyproj.exceptions.CRSError:
        return None


def ply_header_crs(path: str | os.PathLike[str]) -> pyproj.CRS | None:
    """The ``comment crs`` of any PLY file pcassoc wrote (``links.ply`` too), from its
    header alone; None when the file has none or it is no CRS."""
    with open(path, "rb") as handle:
        head = handle.read(65536)
    end = head.find(b"end_header")
    if end < 0:
        return None
    return _ply_crs(head[:end].decode("ascii", "replace").splitlines())


def _read_records(path: Path, expected: list[tuple[str, np.dtype]]
                  ) -> tuple[dict[str, np.ndarray], pyproj.CRS | None]:
    """The elements of a pcassoc PLY, checked against their (name, dtype), and its CRS."""
    header, records = read_ply(path, expected)
    return records, _ply_crs(header)


def _surface_labels(codes: np.ndarray, path: Path) -> np.ndarray:
    """(K,) str surface labels of (K,) :class:`~pcassoc.constants.Surface` codes."""
    codes = np.asarray(codes)
    if len(codes) and codes.max() >= len(SURFACE_LABELS):
        row = int(np.flatnonzero(codes >= len(SURFACE_LABELS))[0])
        raise InputError(f"{path}: record {row}: unknown surface code {int(codes[row])}")
    return SURFACE_LABELS[codes.astype(np.intp)].astype(str)


def read_facets_ply(path: str | os.PathLike[str]) -> dict:
    """Read the outline rings of a ``facets.ply``
    (:func:`pcassoc.export.facets.write_facets_ply`).

    Returns
    -------
    dict
        ``rings`` (tuple of M (K_i, 3) float64, in file order), ``facet_id``,
        ``object_id`` ((M,) int64), ``surface`` ((M,) str labels), ``crs``
        (pyproj.CRS or None), ``triangles`` ((F, 3) int64 vertex rows) and
        ``vertices`` ((V, 3) float64).

    Raises
    ------
    InputError
        When the file is missing, not a PLY or not laid out as pcassoc writes it.
    """
    from ..export.facets import FACETS_PLY_FACE_DTYPE, FACETS_PLY_VERTEX_DTYPE

    path = Path(path)
    records, crs = _read_records(path, [("vertex", FACETS_PLY_VERTEX_DTYPE),
                                        ("face", FACETS_PLY_FACE_DTYPE)])
    vertices, faces = records["vertex"], records["face"]
    if len(faces) and not (faces["n"] == 3).all():
        row = int(np.flatnonzero(faces["n"] != 3)[0])
        raise InputError(f"{path}: face {row} has {int(faces['n'][row])} corners; expected 3")
    triangles = faces["vertex_indices"].astype(np.int64)
    if len(triangles) and (triangles.min() < 0 or triangles.max() >= len(vertices)):
        raise InputError(f"{path}: a face refers to a vertex beyond the {len(vertices)} "
                         "vertices")
    row = vertices["facet_row"].astype(np.int64)
    if len(row) and (np.diff(row) < 0).any():
        raise InputError(f"{path}: vertex {int(np.flatnonzero(np.diff(row) < 0)[0]) + 1}: "
                         "facet_row goes back; expected each ring's corners together")
    xyz = np.column_stack([vertices[c] for c in "xyz"]).astype(np.float64)
    starts = np.flatnonzero(np.r_[True, np.diff(row) != 0]) if len(row) else np.zeros(0, int)
    rings = tuple(np.split(xyz, starts[1:])) if len(row) else ()
    return {"rings": rings, "facet_id": vertices["facet_id"][starts].astype(np.int64),
            "object_id": vertices["object_id"][starts].astype(np.int64),
            "surface": _surface_labels(vertices["surface"][starts], path),
            "crs": crs, "triangles": triangles, "vertices": xyz}


def read_facet_points_ply(path: str | os.PathLike[str]) -> dict:
    """Read a ``facet_points.ply`` (:func:`pcassoc.export.facets.write_facet_points_ply`).

    Returns
    -------
    dict
        ``xyz`` ((P, 3) float64), ``facet_id`` ((P,) int64), ``surface`` ((P,) str
        labels), ``reconstructed`` ((P,) bool), ``crs``.
    """
    from ..export.facets import PLY_VERTEX_DTYPE

    path = Path(path)
    records, crs = _read_records(path, [("vertex", PLY_VERTEX_DTYPE)])
    vertices = records["vertex"]
    return {"xyz": np.column_stack([vertices[c] for c in "xyz"]).astype(np.float64),
            "facet_id": vertices["facet_id"].astype(np.int64),
            "surface": _surface_labels(vertices["surface"], path),
            "reconstructed": vertices["reconstructed"].astype(bool), "crs": crs}

