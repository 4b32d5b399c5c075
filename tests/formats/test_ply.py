"""pcassoc.formats.ply: binary little-endian PLY written and read back, and read by
independent readers (trimesh, open3d) with the same vertices."""

from __future__ import annotations

import numpy as np
import pytest

from pcassoc.errors import InputError
from pcassoc.formats.ply import (
    PlyElement,
    header_comment,
    ply_header,
    ply_properties,
    read_ply,
    write_ply,
)

VERTEX = np.dtype([("x", "<f8"), ("y", "<f8"), ("z", "<f8"), ("object_id", "<i4"),
                   ("red", "u1"), ("green", "u1"), ("blue", "u1")])
FACE = np.dtype([("n", "u1"), ("vertex_indices", "<i4", (3,)), ("object_id", "<i4")])


class _Crs:
    """The two methods of a pyproj.CRS that the crs comment reads."""

    name = "Amersfoort / RD New + NAP height"

    def to_epsg(self):
        return 7415

    def to_string(self):
        return "EPSG:7415"


def _tetrahedron() -> tuple[np.ndarray, np.ndarray]:
    """Four vertices at RD New coordinates (where float32 would lose centimetres) and
    the four outward triangles of their tetrahedron."""
    xyz = np.array([[85000.123456, 446000.654321, 1.5], [85001.123456, 446000.654321, 1.5],
                    [85000.123456, 446001.654321, 1.5], [85000.123456, 446000.654321, 2.5]])
    vertices = np.zeros(4, dtype=VERTEX)
    vertices["x"], vertices["y"], vertices["z"] = xyz.T
    vertices["object_id"] = [7, 7, 8, -1]
    vertices["red"], vertices["green"], vertices["blue"] = 10, 200, 30
    faces = np.zeros(4, dtype=FACE)
    faces["n"] = 3
    faces["vertex_indices"] = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]
    faces["object_id"] = [7, 7, 8, 9]
    return vertices, faces


@pytest.fixture
def mesh_file(tmp_path):
    vertices, faces = _tetrahedron()
    path = tmp_path / "mesh.ply"
    write_ply(path, ["a tetrahedron", "object_id: -1 none"],
              [PlyElement.of("vertex", vertices), PlyElement.of("face", faces)], _Crs())
    return path, vertices, faces


def test_properties_of_scalars_and_of_a_list():
    assert ply_properties(FACE) == ["property list uchar int vertex_indices",
                                    "property int object_id"]
    assert ply_properties(VERTEX)[:4] == ["property double x", "property double y",
                                          "property double z", "property int object_id"]


def test_written_file_is_header_then_records(mesh_file):
    path, vertices, faces = mesh_file
    raw = path.read_bytes()
    header = ply_header(["a tetrahedron", "object_id: -1 none"],
                        [("vertex", 4, ply_properties(VERTEX)), ("face", 4, ply_properties(FACE))],
                        _Crs())
    assert raw == header + vertices.tobytes() + faces.tobytes()
    assert b"comment crs EPSG:7415\n" in header


def test_read_back_equal(mesh_file):
    path, vertices, faces = mesh_file
    header, records = read_ply(path, [("vertex", VERTEX), ("face", FACE)])
    np.testing.assert_array_equal(records["vertex"], vertices)
    np.testing.assert_array_equal(records["face"], faces)
    assert header_comment(header, "crs") == "EPSG:7415"
    assert [line for line in header if line.startswith("comment")][:2] == [
        "comment a tetrahedron", "comment object_id: -1 none"]


def test_chunks_make_the_same_file_as_one_block(tmp_path, mesh_file):
    path, vertices, faces = mesh_file
    chunked = tmp_path / "chunked.ply"
    write_ply(chunked, ["a tetrahedron", "object_id: -1 none"],
              [PlyElement("vertex", 4, VERTEX, iter([vertices[:1], vertices[1:]])),
               PlyElement("face", 4, FACE, (faces[k:k + 1] for k in range(4)))], _Crs())
    assert chunked.read_bytes() == path.read_bytes()


def test_trimesh_reads_the_same_vertices_and_faces(mesh_file):
    trimesh = pytest.importorskip("trimesh")
    path, vertices, faces = mesh_file
    mesh = trimesh.load(path, process=False)
    xyz = np.column_stack([vertices[c] for c in "xyz"])
    assert np.asarray(mesh.vertices).dtype == np.float64
    np.testing.assert_array_equal(np.asarray(mesh.vertices), xyz)
    np.testing.assert_array_equal(np.asarray(mesh.faces), faces["vertex_indices"])


def test_open3d_reads_the_same_vertices(mesh_file):
    from pcassoc._open3d import open3d

    try:
        o3d = open3d()
    except ImportError as error:
        pytest.skip(str(error))
    path, vertices, faces = mesh_file
    mesh = o3d.io.read_triangle_mesh(str(path))
    xyz = np.column_stack([vertices[c] for c in "xyz"])
    np.testing.assert_array_equal(np.asarray(mesh.vertices), xyz)
    np.testing.assert_array_equal(np.asarray(mesh.triangles), faces["vertex_indices"])


def _edited(path, old: bytes, new: bytes):
    raw = path.read_bytes()
    assert old in raw
    path.write_bytes(raw.replace(old, new, 1))
    return path


@pytest.mark.parametrize(("edit", "message"), [
    (lambda p: p.write_bytes(b"solid stl\n"), "not a PLY file"),
    (lambda p: _edited(p, b"binary_little_endian", b"ascii"),
     "expected a binary little-endian PLY file"),
    (lambda p: _edited(p, b"ply\n", b"ply\n\xff\n"), "the PLY header is not ASCII text"),
    (lambda p: p.write_bytes(p.read_bytes()[:-1]),
     "truncated: the header announces 4 face records"),
    (lambda p: p.write_bytes(p.read_bytes() + b"\0\0"), "2 bytes after the last element"),
    (lambda p: _edited(p, b"element face", b"element side"),
     "PLY elements ['vertex', 'side']; expected ['vertex', 'face']"),
    (lambda p: _edited(p, b"property int object_id\nproperty uchar red",
                       b"property int facet_id\nproperty uchar red"),
     "element vertex has properties x, y, z, facet_id, red, green, blue; expected "
     "x, y, z, object_id, red, green, blue"),
])
def test_other_layouts_are_refused_naming_the_file(mesh_file, edit, message):
    path, _, _ = mesh_file
    edit(path)
    with pytest.raises(InputError, match="mesh.ply: ") as caught:
        read_ply(path, [("vertex", VERTEX), ("face", FACE)])
    assert message in str(caught.value)
    assert "\n" not in str(caught.value)


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match=r"nothing\.ply: cannot read \(No such file"):
        read_ply(tmp_path / "nothing.ply", [("vertex", VERTEX)])


def test_records_are_written_in_blocks_with_the_bytes_of_tobytes(tmp_path, monkeypatch):
    from pcassoc.formats import ply

    monkeypatch.setattr(ply, "_WRITE_ROWS", 3)
    rng = np.random.default_rng(1)
    vertex = np.zeros((4, 5), dtype=VERTEX)  # (K, V) blocks, as the ellipsoid writer's
    vertex["x"], vertex["object_id"] = rng.normal(size=(4, 5)), rng.integers(-9, 9, (4, 5))
    strided = np.zeros(14, dtype=FACE)[::2]  # not contiguous
    strided["vertex_indices"] = rng.integers(0, 20, (7, 3))
    path = tmp_path / "blocks.ply"
    write_ply(path, ["blocks"], [PlyElement("vertex", 20, VERTEX, [vertex[:1], vertex[1:]]),
                                 PlyElement.of("face", strided)])
    raw = path.read_bytes()
    body = raw[raw.index(b"end_header\n") + len(b"end_header\n"):]
    assert body == vertex.tobytes() + strided.tobytes()
