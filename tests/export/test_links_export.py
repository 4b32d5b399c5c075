"""Link exports: CSV columns and empty cells, RFC 7946 GeoJSON, PLY read back by NumPy,
open3d and trimesh, k-sigma ellipsoid surfaces, and all-or-nothing writes."""

from __future__ import annotations

import csv
import json

import numpy as np
import pyproj
import pytest

from pcassoc.constants import Surface
from pcassoc.errors import CrsError, InputError
from pcassoc.export import ellipsoids as ellipsoids_module
from pcassoc.export import links as links_module
from pcassoc.export import links_columns
from pcassoc.export.links import (
    ELLIPSOID_FACE_DTYPE,
    ELLIPSOID_VERTEX_DTYPE,
    GROUND_COLOUR,
    LINKS_CSV_COLUMNS,
    LINKS_PLY_EDGE_DTYPE,
    LINKS_PLY_VERTEX_DTYPE,
    OBJECT_PALETTE,
    OTHER_COLOUR,
    PS_COV_COLUMNS,
    UNLINKED_COLOUR,
    ellipsoid_mesh,
    extra_column_names,
    link_colours,
    write_ellipsoids_ply,
    write_links,
    write_links_csv,
    write_links_geojson,
    write_links_ply,
)
from pcassoc.types import Links, Scatterers, matrix_from_cov6

# (crs, origin x, origin y, heights expected in the GeoJSON)
CASES = {
    # RD New + NAP: the shipped NSGI grids give an accurate route to ellipsoidal heights.
    "rd_nap": ("EPSG:7415", 85000.0, 446000.0, True),
    # 3-D UTM: ellipsoidal heights pass through; northings of 5.7e6 m test float64 PLYs.
    "utm31_3d": (pyproj.CRS("EPSG:32631").to_3d(), 500000.0, 5700000.0, True),
    # 2-D UTM: no vertical axis, so lon/lat only and ps_h null.
    "utm31": ("EPSG:32631", 500000.0, 5700000.0, False),
}
N_VERTEX, N_FACE = 162, 320  # icosphere, subdivisions 2

STATUS = ["linked", "linked", "linked", "unlinked", "linked", "unlinked"]
LINKED = np.array([s == "linked" for s in STATUS])


def _rotation(angle_z: float, angle_x: float) -> np.ndarray:
    cz, sz, cx, sx = np.cos(angle_z), np.sin(angle_z), np.cos(angle_x), np.sin(angle_x)
    return (np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1.0]])
            @ np.array([[1.0, 0, 0], [0, cx, -sx], [0, sx, cx]]))


def make_links(crs, x0: float, y0: float, *, with_crs: bool = True) -> Links:
    """Six scatterers: a roof, a facade, a ground and a tree link, two unlinked."""
    crs = pyproj.CRS.from_user_input(crs) if with_crs else None
    ps_xyz = np.array([x0, y0, 0.0]) + np.array([
        [0.0, 0.0, 20.3], [10.2, 5.0, 8.0], [-15.0, 3.0, 1.0], [40.0, 40.0, 12.0],
        [25.0, -4.0, 6.0], [300.0, 200.0, 2.0]])
    # cigars along different look directions, one of them flat (rank 2)
    cov = np.empty((6, 3, 3))
    for i, (sx, sy, sz) in enumerate([(0.5, 0.2, 2.0), (0.3, 0.3, 1.5), (1.0, 0.5, 0.25),
                                      (0.4, 0.1, 3.0), (0.2, 0.2, 0.2), (0.6, 0.3, 0.0)]):
        r = _rotation(0.3 * i, 0.2 + 0.1 * i)
        cov[i] = r @ np.diag([sx, sy, sz]) ** 2 @ r.T
    ids = tuple(f"PS{i:03d}" for i in range(6))
    extra = {"velocity_mm_yr": np.array(["-1.5", "0.2", "3", "", "-0.7", "12.25"]),
             "note": np.array(["a, b", "", "x", "y", 'say "z"', "w"])}
    scatterers = Scatterers(ids, ps_xyz, cov, extra=extra, crs=crs, source="ps.csv")
    linked_xyz = ps_xyz + np.array([[0.1, -0.2, -0.3], [0.4, 0.0, 0.5], [0.0, 0.2, -0.6],
                                    [0, 0, 0], [0.05, 0.1, 0.2], [0, 0, 0]])
    linked_xyz[~LINKED] = np.nan
    nan = np.nan
    return Links(
        scatterers=scatterers, method="bhattacharyya", gate_probability=0.99,
        status=np.array(STATUS),
        reason=np.array(["", "", "", "no_candidate_in_gate", "", "outside_candidate_extent"]),
        candidate=np.array([10, 11, 12, -1, 13, -1]),
        runner_up=np.array([20, -1, 22, -1, -1, -1]),
        xyz=linked_xyz,
        facet_id=np.array([101, 102, 900, -1, -1, -1]),
        object_id=np.array([5, 5, -1, -1, -1, -1]),
        surface=np.array([Surface.ROOF, Surface.FACADE, Surface.GROUND, Surface.OTHER,
                          Surface.OTHER, Surface.OTHER], dtype=np.uint8),
        bhattacharyya=np.array([0.125, 0.5, 0.0312345678, nan, 1.75, nan]),
        mahalanobis2=np.array([1.0, 4.0, 0.25, nan, 9.5, nan]),
        runner_up_bhattacharyya=np.array([0.375, nan, 2.0, nan, nan, nan]),
        n_candidates=np.array([4, 1, 7, 0, 1, 0]),
        crs=crs,
    )


def empty_links(crs="EPSG:7415") -> Links:
    crs = pyproj.CRS(crs)
    scatterers = Scatterers((), np.zeros((0, 3)), np.zeros((0, 3, 3)), crs=crs)
    i, e = np.zeros(0, dtype=np.int64), np.zeros(0)
    return Links(scatterers, "bhattacharyya", 0.99, np.zeros(0, str), np.zeros(0, str), i, i,
                 np.zeros((0, 3)), i, i, np.zeros(0, np.uint8), e, e, e, i, crs)


def replace(links: Links, **changes) -> Links:
    fields = {name: getattr(links, name) for name in links.__dataclass_fields__}
    return Links(**{**fields, **changes})


def read_ply(path) -> tuple[list[str], dict[str, np.ndarray]]:
    """Header lines and every element's records, parsed with NumPy only."""
    raw = path.read_bytes()
    end = raw.index(b"end_header\n") + len(b"end_header\n")
    header = raw[:end].decode("ascii").splitlines()
    assert header[:2] == ["ply", "format binary_little_endian 1.0"]
    dtypes = {"vertex": LINKS_PLY_VERTEX_DTYPE, "edge": LINKS_PLY_EDGE_DTYPE}
    if any(line.startswith("element face") for line in header):
        dtypes = {"vertex": ELLIPSOID_VERTEX_DTYPE, "face": ELLIPSOID_FACE_DTYPE}
    elements, offset = {}, end
    for line in header:
        if line.startswith("element "):
            _, name, count = line.split()
            dtype = dtypes[name]
            elements[name] = np.frombuffer(raw, dtype=dtype, count=int(count), offset=offset)
            offset += int(count) * dtype.itemsize
    assert offset == len(raw)  # nothing left over: the header describes the whole body
    return header, elements


def strict_json(text: str):
    def refuse(constant):
        raise AssertionError(f"non-RFC 8259 number {constant} in the GeoJSON")
    return json.loads(text, parse_constant=refuse)


@pytest.fixture(params=sorted(CASES))
def case(request):
    crs, x0, y0, heights = CASES[request.param]
    return make_links(crs, x0, y0), heights


@pytest.fixture
def rd_links() -> Links:
    crs, x0, y0, _ = CASES["rd_nap"]
    return make_links(crs, x0, y0)


# --------------------------------------------------------------------------- CSV


def test_csv_columns_order_and_empty_cells(tmp_path, rd_links):
    path = write_links_csv(rd_links, tmp_path / "links.csv")
    text = path.read_text()
    assert "nan" not in text.lower()
    with open(path, newline="") as handle:
        rows = list(csv.reader(handle))
    header, body = rows[0], rows[1:]
    assert header == [*LINKS_CSV_COLUMNS, "velocity_mm_yr", "note"]
    assert [r[0] for r in body] == list(rd_links.scatterers.ids)  # input order
    records = [dict(zip(header, r)) for r in body]
    for row, record in enumerate(records):
        assert record["status"] == STATUS[row]
        ps = rd_links.scatterers.xyz[row]
        assert [float(record[c]) for c in ("ps_x", "ps_y", "ps_z")] == pytest.approx(ps, abs=1e-6)
        assert record["note"] == rd_links.scatterers.extra["note"][row]  # quoting round trip
        assert int(record["n_candidates"]) == rd_links.n_candidates[row]
        if LINKED[row]:
            xyz = [float(record[c]) for c in "xyz"]
            assert xyz == pytest.approx(rd_links.xyz[row], abs=1e-6)
            assert record["reason"] == ""
        else:
            empty = ["x", "y", "z", "facet_id", "object_id", "surface", "bhattacharyya",
                     "mahalanobis2", "runner_up_bhattacharyya", "margin"]
            assert all(record[c] == "" for c in empty), record
            assert record["reason"] == rd_links.reason[row]
    assert [r["surface"] for r in records] == ["roof", "facade", "ground", "", "other", ""]
    assert [r["facet_id"] for r in records] == ["101", "102", "900", "", "-1", ""]
    assert [r["object_id"] for r in records] == ["5", "5", "-1", "", "-1", ""]
    assert [r["runner_up_bhattacharyya"] for r in records] == ["0.375000", "", "2.000000",
                                                               "", "", ""]
    assert [r["margin"] for r in records] == ["0.250000", "", "1.968765", "", "", ""]
    assert records[2]["bhattacharyya"] == "0.031235"


def test_csv_covariance_columns_rebuild_the_scatterer_covariance(tmp_path, rd_links):
    path = write_links_csv(rd_links, tmp_path / "links.csv")
    with open(path, newline="") as handle:
        records = list(csv.DictReader(handle))
    names = list(records[0])
    assert names[names.index("ps_z") + 1:names.index("ps_z") + 7] == list(PS_COV_COLUMNS)
    assert PS_COV_COLUMNS == ("ps_cxx", "ps_cxy", "ps_cxz", "ps_cyy", "ps_cyz", "ps_czz")
    cov6 = np.array([[float(r[c]) for c in PS_COV_COLUMNS] for r in records])
    cov = matrix_from_cov6(cov6)
    # written on every row, linked or not, to 10 significant digits
    np.testing.assert_allclose(cov, rd_links.scatterers.cov, rtol=1e-9, atol=1e-15)
    # millimetre-level variances keep their 10 digits too (significant, not decimals)
    tiny = replace(rd_links, scatterers=Scatterers(
        rd_links.scatterers.ids, rd_links.scatterers.xyz, rd_links.scatterers.cov * 1e-6,
        crs=rd_links.crs))
    with open(write_links_csv(tiny, tmp_path / "tiny.csv"), newline="") as handle:
        cov6 = np.array([[float(r[c]) for c in PS_COV_COLUMNS] for r in csv.DictReader(handle)])
    np.testing.assert_allclose(matrix_from_cov6(cov6), tiny.scatterers.cov, rtol=1e-9,
                               atol=1e-21)


def test_csv_and_geojson_in_chunks_are_the_same_bytes(tmp_path, rd_links, monkeypatch):
    whole = write_links(rd_links, tmp_path / "whole", ellipsoids=False)
    monkeypatch.setattr(links_columns, "ROWS_PER_CHUNK", 4)  # 6 links: 2 chunks
    chunked = write_links(rd_links, tmp_path / "chunked", ellipsoids=False)
    for key in ("csv", "geojson"):
        assert chunked[key].read_bytes() == whole[key].read_bytes()
    properties = strict_json(whole["geojson"].read_text())["features"][0]["properties"]
    assert properties["ps_cxx"] == pytest.approx(rd_links.scatterers.cov[0, 0, 0], rel=1e-9)


@pytest.mark.parametrize("names, expected", [
    ([], []),
    (["velocity_mm_yr", "note"], ["velocity_mm_yr", "note"]),
    (["status"], ["input_status"]),
    (["x", "ps_lon", "ps_h"], ["input_x", "input_ps_lon", "input_ps_h"]),
    # the prefixed name is taken by another extra column: prefix again
    (["status", "input_status"], ["input_input_status", "input_status"]),
    (["input_x", "x", "input_input_x"], ["input_x", "input_input_input_x", "input_input_x"]),
    # an extra column that merely starts with the prefix keeps its name
    (["input_status"], ["input_status"]),
])
def test_extra_column_names(names, expected):
    renamed = extra_column_names(names)
    assert list(renamed) == names and list(renamed.values()) == expected
    assert len(set(renamed.values())) == len(names)  # no two columns share a name


def test_extra_column_named_like_a_standard_one_is_prefixed(tmp_path, rd_links):
    ps = rd_links.scatterers
    extra = {"status": np.array([f"s{i}" for i in range(6)]),
             "input_status": np.array([f"t{i}" for i in range(6)]),
             "x": np.array([f"x{i}" for i in range(6)]),
             "ps_lat": np.array([f"lat{i}" for i in range(6)]),
             "note": ps.extra["note"]}
    clashing = Scatterers(ps.ids, ps.xyz, ps.cov, extra=extra, crs=ps.crs, source="ps.csv")
    links = replace(rd_links, scatterers=clashing)
    paths = write_links(links, tmp_path / "out")  # no InputError after association
    with open(paths["csv"], newline="") as handle:
        rows = list(csv.reader(handle))
    header = rows[0]
    extras = ["input_input_status", "input_status", "input_x", "input_ps_lat", "note"]
    assert header == [*LINKS_CSV_COLUMNS, *extras]
    records = [dict(zip(header, r)) for r in rows[1:]]
    assert [r["status"] for r in records] == STATUS  # the link status, not the input's
    assert [r["input_input_status"] for r in records] == list(extra["status"])
    assert [r["input_status"] for r in records] == list(extra["input_status"])
    assert [r["input_x"] for r in records] == list(extra["x"])
    assert records[0]["x"] == f"{rd_links.xyz[0, 0]:.6f}"
    features = strict_json(paths["geojson"].read_text())["features"]
    for row, feature in enumerate(features):
        properties = feature["properties"]
        assert list(properties)[len(LINKS_CSV_COLUMNS):] == [
            *extras, "ps_lon", "ps_lat", "ps_h"]
        assert properties["status"] == STATUS[row]
        assert properties["input_ps_lat"] == extra["ps_lat"][row]
        assert isinstance(properties["ps_lat"], float)  # the scatterer's own latitude
    assert write_links_csv(links, tmp_path / "alone.csv").read_text() == (
        paths["csv"].read_text())


@pytest.mark.parametrize("changes, message", [
    ({"status": np.array(["linked"] * 5 + ["maybe"])}, "expected 'linked' or 'unlinked'"),
    ({"xyz": np.full((6, 3), np.nan)}, "Links.xyz: scatterer 'PS000' has a NaN"),
    ({"surface": np.full(6, 9, np.uint8)}, "unknown code 9 for scatterer 'PS000'"),
    ({"n_candidates": np.zeros(5, np.int64)}, "Links.n_candidates: expected 6 values"),
])
def test_bad_links_are_refused(tmp_path, rd_links, changes, message):
    with pytest.raises(InputError, match=message):
        write_links(replace(rd_links, **changes), tmp_path / "out")
    assert not (tmp_path / "out").exists()


# --------------------------------------------------------------------------- GeoJSON


def test_geojson_is_rfc7946(tmp_path, case):
    links, heights = case
    collection = strict_json(write_links_geojson(links, tmp_path / "l.geojson").read_text())
    assert collection["type"] == "FeatureCollection"
    assert "crs" not in collection
    features = collection["features"]
    assert len(features) == len(links)
    dimension = 3 if heights else 2
    for feature, ps_id in zip(features, links.scatterers.ids):
        assert feature["type"] == "Feature" and feature["id"] == ps_id
        assert feature["geometry"]["type"] == "Point"
        lon, lat, *h = feature["geometry"]["coordinates"]
        assert len(h) == dimension - 2
        assert -180 <= lon <= 180 and -90 <= lat <= 90
        # the test scenes are near Delft and at UTM 31N 3° E, 51.4° N
        assert 2.9 < lon < 4.5 and 51.3 < lat < 52.1
    assert len(collection["bbox"]) == 2 * dimension
    coordinates = np.array([f["geometry"]["coordinates"] for f in features])
    assert collection["bbox"] == pytest.approx(
        [*coordinates.min(axis=0), *coordinates.max(axis=0)])
    assert collection["coordinate_height"] == (
        "ellipsoidal height, metres (EPSG:4979)" if heights else None)


def test_geojson_positions_match_pyproj(tmp_path, case):
    """Expected positions from pyproj itself (``Transformer.from_crs``, ``always_xy``), not
    through pcassoc's transformer cache.  (For RD New + NAP, PROJ finds the NSGI grids
    that importing pcassoc put on its search path.)"""
    links, heights = case
    collection = strict_json(write_links_geojson(links, tmp_path / "l.geojson").read_text())
    target = "EPSG:4979" if heights else "EPSG:4326"
    source = links.crs if heights else (
        links.crs.sub_crs_list[0] if links.crs.is_compound else links.crs)
    t = pyproj.Transformer.from_crs(source, target, always_xy=True)
    for row, feature in enumerate(collection["features"]):
        properties = feature["properties"]
        ps = t.transform(*links.scatterers.xyz[row])
        at = links.xyz[row] if LINKED[row] else links.scatterers.xyz[row]
        expected = t.transform(*at)
        got = feature["geometry"]["coordinates"]
        assert got[:2] == pytest.approx(expected[:2], abs=1.5e-8)
        assert [properties["ps_lon"], properties["ps_lat"]] == pytest.approx(ps[:2], abs=1.5e-8)
        if heights:
            assert got[2] == pytest.approx(expected[2], abs=1e-4)
            assert properties["ps_h"] == pytest.approx(ps[2], abs=1e-4)
        else:
            assert properties["ps_h"] is None


def test_geojson_position_of_the_rd_origin_is_the_published_one(tmp_path):
    """The RD origin (x 155 000 m, y 463 000 m, Amersfoort) is at 52.15517440° N,
    5.38720621° E in ETRS89 / WGS84: the reference point of the published approximation
    formulas for RD ↔ WGS84 (Schreutelkamp & Strang van Hees, good to about a metre)."""
    links = make_links("EPSG:7415", 155000.0, 463000.0)  # scatterer 0 at the origin
    collection = strict_json(write_links_geojson(links, tmp_path / "l.geojson").read_text())
    properties = collection["features"][0]["properties"]
    assert properties["ps_lon"] == pytest.approx(5.38720621, abs=1e-5)
    assert properties["ps_lat"] == pytest.approx(52.15517440, abs=1e-5)


def test_geojson_properties(tmp_path, rd_links):
    collection = strict_json(write_links_geojson(rd_links, tmp_path / "l.geojson").read_text())
    assert collection["height_datum"] == "NAP height (EPSG:5709)"
    properties = [f["properties"] for f in collection["features"]]
    assert list(properties[0]) == [*LINKS_CSV_COLUMNS, "velocity_mm_yr", "note",
                                   "ps_lon", "ps_lat", "ps_h"]
    unlinked = properties[3]
    assert unlinked["status"] == "unlinked" and unlinked["reason"] == "no_candidate_in_gate"
    for name in ("x", "y", "z", "facet_id", "object_id", "surface", "bhattacharyya",
                 "mahalanobis2", "runner_up_bhattacharyya", "margin"):
        assert unlinked[name] is None
    assert unlinked["n_candidates"] == 0 and unlinked["ps_z"] == 12.0
    roof = properties[0]
    assert roof["reason"] is None and roof["surface"] == "roof" and roof["object_id"] == 5
    assert roof["margin"] == 0.25 and roof["z"] == pytest.approx(20.0)
    assert properties[1]["runner_up_bhattacharyya"] is None and properties[1]["margin"] is None
    assert properties[4]["note"] == 'say "z"' and properties[1]["note"] == ""
    # a carried-along column of numbers stays numbers (an empty cell: null); "3" among
    # decimals is the number 3.0
    assert [p["velocity_mm_yr"] for p in properties] == [-1.5, 0.2, 3.0, None, -0.7, 12.25]
    assert all(type(p["velocity_mm_yr"]) in (float, type(None)) for p in properties)


def test_geojson_without_crs_is_a_crs_error(tmp_path):
    links = make_links("EPSG:7415", 85000.0, 446000.0, with_crs=False)
    with pytest.raises(CrsError, match="Links.crs is None"):
        write_links_geojson(links, tmp_path / "l.geojson")
    write_links_csv(links, tmp_path / "l.csv")  # the CSV needs no CRS
    write_links_ply(links, tmp_path / "l.ply")  # nor does the PLY (no crs comment)
    assert not any(line.startswith("comment crs") for line in read_ply(tmp_path / "l.ply")[0])


def test_links_and_scatterers_in_different_crs_are_refused(tmp_path, rd_links):
    ps = rd_links.scatterers
    elsewhere = Scatterers(ps.ids, ps.xyz, ps.cov, crs=pyproj.CRS("EPSG:32631"))
    with pytest.raises(CrsError, match="reprojected to the LiDAR CRS"):
        write_links_geojson(replace(rd_links, scatterers=elsewhere), tmp_path / "l.geojson")


# --------------------------------------------------------------------------- links.ply


def test_links_ply_reads_back_in_numpy(tmp_path, case):
    links, _ = case
    header, elements = read_ply(write_links_ply(links, tmp_path / "links.ply"))
    n, rows = len(links), np.flatnonzero(LINKED)
    vertices, edges = elements["vertex"], elements["edge"]
    assert f"element vertex {n + len(rows)}" in header
    assert f"element edge {len(rows)}" in header
    assert "comment surface codes: 0=other 1=ground 2=roof 3=facade 4=dihedral 5=curb" in header
    assert any(line.startswith("comment crs ") for line in header)
    assert vertices["kind"].tolist() == [0] * n + [1] * len(rows)
    assert vertices["ps_index"].tolist() == list(range(n)) + rows.tolist()
    xyz = np.column_stack([vertices["x"], vertices["y"], vertices["z"]])
    np.testing.assert_array_equal(xyz[:n], links.scatterers.xyz)  # float64: bit-exact
    np.testing.assert_array_equal(xyz[n:], links.xyz[rows])
    assert vertices["status"].tolist() == LINKED.astype(int).tolist() + [1] * len(rows)
    assert vertices["facet_id"][:n].tolist() == [101, 102, 900, -1, -1, -1]
    assert vertices["object_id"][n:].tolist() == [5, 5, -1, -1]
    assert vertices["surface"][n:].tolist() == [2, 3, 1, 0]
    np.testing.assert_array_equal(vertices["bhattacharyya"][n:], links.bhattacharyya[rows])
    assert np.isnan(vertices["bhattacharyya"][3])
    # each edge joins a scatterer to its own linked point
    assert edges["vertex1"].tolist() == rows.tolist()
    np.testing.assert_array_equal(xyz[edges["vertex2"]], links.xyz[rows])
    rgb = np.column_stack([vertices["red"], vertices["green"], vertices["blue"]])
    expected = link_colours(links.object_id, links.surface, LINKED)
    np.testing.assert_array_equal(rgb[:n], expected)
    np.testing.assert_array_equal(rgb[n:], expected[rows])


def test_links_ply_reads_in_open3d_and_trimesh(tmp_path, rd_links):
    path = write_links_ply(rd_links, tmp_path / "links.ply")
    n_vertices = len(rd_links) + int(LINKED.sum())
    from pcassoc._open3d import open3d

    cloud = open3d().io.read_point_cloud(str(path))
    assert len(cloud.points) == n_vertices
    np.testing.assert_allclose(np.asarray(cloud.points)[:6], rd_links.scatterers.xyz)
    colours = link_colours(rd_links.object_id, rd_links.surface, LINKED)
    np.testing.assert_allclose(np.asarray(cloud.colors)[:6], colours / 255.0)

    import trimesh

    loaded = trimesh.load(path)
    # with an edge element trimesh makes a Path3D: one Line per scatterer–point link
    assert isinstance(loaded, trimesh.path.Path3D)
    assert len(loaded.vertices) == n_vertices
    assert sorted(tuple(e.points) for e in loaded.entities) == [
        (0, 6), (1, 7), (2, 8), (4, 9)]


def test_ply_ids_must_fit_int32(tmp_path, rd_links):
    big = replace(rd_links, facet_id=np.array([2**40, 1, 2, -1, -1, -1]))
    with pytest.raises(InputError, match="32-bit"):
        write_links_ply(big, tmp_path / "links.ply")


# --------------------------------------------------------------------------- ellipsoids


def mahalanobis2(vertices: np.ndarray, centre: np.ndarray, cov: np.ndarray) -> np.ndarray:
    d = vertices - centre
    return np.einsum("vi,ij,vj->v", d, np.linalg.inv(cov), d)


def signed_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Volume enclosed by a closed triangle mesh; > 0 when the faces turn outwards."""
    v = vertices - vertices.mean(axis=0)
    return float(np.einsum("fi,fi->f", v[faces[:, 0]],
                           np.cross(v[faces[:, 1]], v[faces[:, 2]])).sum() / 6.0)


@pytest.mark.parametrize("sigma", [1.0, 2.0, 3.0])
def test_ellipsoid_vertices_lie_on_the_k_sigma_surface(tmp_path, case, sigma):
    links, _ = case
    path = write_ellipsoids_ply(links, tmp_path / "e.ply", sigma=sigma)
    import trimesh

    mesh = trimesh.load(path, process=False)
    assert mesh.vertices.shape == (6 * N_VERTEX, 3) and mesh.faces.shape == (6 * N_FACE, 3)
    _, elements = read_ply(path)
    vertices = np.column_stack([elements["vertex"][c] for c in "xyz"])
    np.testing.assert_array_equal(mesh.vertices, vertices)  # trimesh keeps the doubles
    for k in range(5):  # the sixth covariance is singular: Q⁻¹ does not exist
        own = vertices[k * N_VERTEX:(k + 1) * N_VERTEX]
        d2 = mahalanobis2(own, links.scatterers.xyz[k], links.scatterers.cov[k])
        # float64 spacing at y = 5.7e6 m is 1e-9 m, 1e-8 of the 0.1 m shortest axis
        # (float32 vertices would be off by 0.5 m there)
        np.testing.assert_allclose(d2, sigma**2, rtol=1e-7)
    # the flat ellipsoid: in its plane, with the in-plane 2-D Mahalanobis distance k
    eigenvalues, eigenvectors = np.linalg.eigh(links.scatterers.cov[5])
    local = (vertices[5 * N_VERTEX:] - links.scatterers.xyz[5]) @ eigenvectors
    np.testing.assert_allclose(local[:, 0], 0.0, atol=1e-7)  # k·√(1e-17 m² rounding)
    np.testing.assert_allclose((local[:, 1:] ** 2 / eigenvalues[1:]).sum(axis=1)
                               .max(), sigma**2, rtol=1e-7)


def test_ellipsoids_are_closed_outward_and_coloured(tmp_path, rd_links):
    path = write_ellipsoids_ply(rd_links, tmp_path / "e.ply")
    header, elements = read_ply(path)
    assert "property list uchar int vertex_indices" in header
    assert any(line.startswith("comment crs EPSG:7415") for line in header)
    vertices = np.column_stack([elements["vertex"][c] for c in "xyz"])
    faces = elements["face"]["vertex_indices"].astype(np.int64)
    assert (elements["face"]["n"] == 3).all()
    np.testing.assert_array_equal(elements["vertex"]["ps_index"],
                                  np.repeat(np.arange(6), N_VERTEX))
    np.testing.assert_array_equal(elements["face"]["ps_index"], np.repeat(np.arange(6), N_FACE))
    unit_vertices, unit_faces = ellipsoid_mesh(np.zeros((1, 3)), np.eye(3)[None], sigma=1.0)
    unit_volume = signed_volume(unit_vertices, unit_faces)
    assert 0.95 * 4 / 3 * np.pi < unit_volume < 4 / 3 * np.pi
    for k in range(5):
        own = faces[k * N_FACE:(k + 1) * N_FACE]
        assert own.min() == k * N_VERTEX and own.max() == (k + 1) * N_VERTEX - 1
        # a linear map scales volume by det(A) = k³ √det Q; > 0: faces still outwards
        expected = unit_volume * 2.0**3 * np.sqrt(np.linalg.det(rd_links.scatterers.cov[k]))
        assert signed_volume(vertices, own) == pytest.approx(expected, rel=1e-9)
    rgb = np.column_stack([elements["vertex"][c] for c in ("red", "green", "blue")])
    expected = link_colours(rd_links.object_id, rd_links.surface, LINKED)
    np.testing.assert_array_equal(rgb, np.repeat(expected, N_VERTEX, axis=0))

    import trimesh

    mesh = trimesh.load(path, process=False)
    np.testing.assert_array_equal(mesh.visual.vertex_colors[:, :3], rgb)
    from pcassoc._open3d import open3d

    triangles = open3d().io.read_triangle_mesh(str(path))
    assert len(triangles.vertices) == 6 * N_VERTEX and len(triangles.triangles) == 6 * N_FACE


def test_ellipsoid_mesh_in_chunks_matches_one_piece(tmp_path, rd_links, monkeypatch):
    monkeypatch.setattr(ellipsoids_module, "_ELLIPSOID_CHUNK", 4)  # 6 scatterers: 2 chunks
    _, chunked = read_ply(write_ellipsoids_ply(rd_links, tmp_path / "a.ply"))
    vertices, faces = ellipsoid_mesh(rd_links.scatterers.xyz, rd_links.scatterers.cov)
    np.testing.assert_array_equal(
        np.column_stack([chunked["vertex"][c] for c in "xyz"]), vertices)
    np.testing.assert_array_equal(chunked["face"]["vertex_indices"], faces)


@pytest.mark.parametrize("cov, sigma, message", [
    (np.diag([1.0, -0.5, 1.0]), 2.0, "not positive semi-definite"),
    (np.diag([1.0, np.nan, 1.0]), 2.0, "NaN or infinite"),
    (np.eye(3), 0.0, "expected a positive number"),
    (np.eye(3), np.inf, "expected a positive number"),
])
def test_bad_ellipsoid_inputs_are_refused(cov, sigma, message):
    with pytest.raises(InputError, match=message):
        ellipsoid_mesh(np.zeros((1, 3)), cov[None], sigma=sigma, ids=("PS1",))


# --------------------------------------------------------------------------- colours


def test_palette_is_deterministic_by_object():
    object_id = np.array([0, 1, 15, 16, 17, -1, -1, 3, 123456789])
    surface = np.array([2, 3, 2, 2, 2, 1, 0, 1, 3])
    linked = np.array([True] * 7 + [False, True])
    rgb = link_colours(object_id, surface, linked)
    np.testing.assert_array_equal(rgb[[0, 1, 2]], OBJECT_PALETTE[[0, 1, 15]])
    np.testing.assert_array_equal(rgb[3], rgb[0])  # 16 wraps round to the first colour
    np.testing.assert_array_equal(rgb[4], OBJECT_PALETTE[1])
    np.testing.assert_array_equal(rgb[5], GROUND_COLOUR)
    np.testing.assert_array_equal(rgb[6], OTHER_COLOUR)
    np.testing.assert_array_equal(rgb[7], UNLINKED_COLOUR)
    np.testing.assert_array_equal(rgb[8], OBJECT_PALETTE[123456789 % len(OBJECT_PALETTE)])
    special = {tuple(GROUND_COLOUR), tuple(OTHER_COLOUR), tuple(UNLINKED_COLOUR)}
    assert len({tuple(c) for c in OBJECT_PALETTE}) == len(OBJECT_PALETTE)
    assert not special & {tuple(c) for c in OBJECT_PALETTE}


# --------------------------------------------------------------------------- write_links


def test_write_links_writes_the_default_files(tmp_path, rd_links):
    paths = write_links(rd_links, tmp_path / "out", ellipsoid_sigma=3.0)
    assert sorted(paths) == ["csv", "ellipsoids", "geojson", "parquet", "ply"]
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [
        "ellipsoids.ply", "links.csv", "links.geojson", "links.parquet",
        "links.ply"]  # no temporary files
    _, elements = read_ply(paths["ellipsoids"])
    first = np.column_stack([elements["vertex"][c] for c in "xyz"])[:N_VERTEX]
    d2 = mahalanobis2(first, rd_links.scatterers.xyz[0], rd_links.scatterers.cov[0])
    np.testing.assert_allclose(d2, 9.0, rtol=1e-9)


def test_empty_links_give_valid_files(tmp_path):
    paths = write_links(empty_links(), tmp_path)
    assert paths["csv"].read_text().splitlines() == [",".join(LINKS_CSV_COLUMNS)]
    collection = strict_json(paths["geojson"].read_text())
    assert collection["features"] == [] and "bbox" not in collection
    assert collection["coordinate_height"] == "ellipsoidal height, metres (EPSG:4979)"
    for key in ("ply", "ellipsoids"):
        header, elements = read_ply(paths[key])
        assert all(len(records) == 0 for records in elements.values())


def test_failure_in_last_writer_leaves_no_file(tmp_path, rd_links, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    (out / "links.csv").write_text("old\n")

    def broken(links, path, sigma, subdivisions, limit, **options):
        path.write_bytes(b"ply\npartial")
        raise OSError("disk full")

    monkeypatch.setattr(links_module, "stream_ellipsoids_ply", broken)
    with pytest.raises(OSError, match="disk full"):
        write_links(rd_links, out)
    assert [p.name for p in out.iterdir()] == ["links.csv"]  # no new or temporary file
    assert (out / "links.csv").read_text() == "old\n"  # the old file is untouched


def test_failure_in_a_text_writer_while_the_binary_ones_run_leaves_no_file(
        tmp_path, rd_links, monkeypatch):
    # the GeoJSON fails on this thread while the binary formats are written on another:
    # that one is waited for, and nothing of either is left
    out = tmp_path / "out"
    out.mkdir()
    (out / "links.csv").write_text("old\n")

    def broken(*args):
        yield '{"type": "FeatureCollection", "features": ['
        raise OSError("disk full")

    monkeypatch.setattr(links_module, "_geojson_chunks", broken)
    with pytest.raises(OSError, match="disk full"):
        write_links(rd_links, out)
    assert [p.name for p in out.iterdir()] == ["links.csv"]
    assert (out / "links.csv").read_text() == "old\n"


def test_folder_in_the_way_leaves_no_file(tmp_path, rd_links):
    out = tmp_path / "out"
    (out / "ellipsoids.ply").mkdir(parents=True)
    with pytest.raises(InputError, match="a folder of that name is in the way"):
        write_links(rd_links, out)
    assert [p.name for p in out.iterdir()] == ["ellipsoids.ply"]


def test_missing_crs_is_raised_before_any_file(tmp_path):
    links = make_links("EPSG:7415", 85000.0, 446000.0, with_crs=False)
    with pytest.raises(CrsError):
        write_links(links, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_bad_covariance_is_raised_before_any_file(tmp_path, rd_links):
    ps = rd_links.scatterers
    cov = ps.cov.copy()
    cov[2] = np.diag([1.0, -1.0, 1.0])
    bad = Scatterers(ps.ids, ps.xyz, cov, extra=ps.extra, crs=ps.crs)
    with pytest.raises(InputError, match="scatterer 'PS002' is not positive semi-definite"):
        write_links(replace(rd_links, scatterers=bad), tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_geojson_numbers_are_numbers_to_gdal(tmp_path, rd_links):
    # GDAL's GeoJSON driver types each property from the JSON values it reads: strings
    # would make the carried-along velocity (and any number column) text in QGIS
    import pyogrio

    path = write_links_geojson(rd_links, tmp_path / "l.geojson")
    types = dict(zip(*(pyogrio.read_info(path)[k] for k in ("fields", "dtypes"))))
    assert types["velocity_mm_yr"] == "float64" and types["note"] == "object"
    assert types["facet_id"] == "int32" or types["facet_id"] == "int64"
    assert types["bhattacharyya"] == types["ps_cxx"] == "float64"
