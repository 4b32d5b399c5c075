"""``pcassoc link`` as a user runs it: a real process on the Delft sample tile.

Outputs validated (links.csv columns and rows, RFC 7946 links.geojson, links.ply in open3d
and trimesh, ellipsoids.ply in trimesh), a scatterer outside the tile left unlinked, a
lon/lat/h table linked like its RD twin, ``pcassoc position`` output linked unchanged, and
every bad input one line on stderr, exit 1, nothing written.
"""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pyproj
import pytest
import trimesh

from conftest import REPO, assert_one_line_error
from pcassoc._open3d import open3d
from pcassoc.geodesy import transformer

PCASSOC = [sys.executable, "-m", "pcassoc"]
SAMPLE = REPO / "samples" / "delft" / "delft_lidar.laz"
TRUTH = REPO / "samples" / "delft" / "truth.json"
ASAR = REPO / "samples" / "asar_delft"

#: links.csv columns before the carried extras (the documented format, spelled out)
LINKS_COLUMNS = ("ps_id,status,reason,x,y,z,facet_id,object_id,surface,bhattacharyya,"
                 "mahalanobis2,n_candidates,runner_up_bhattacharyya,margin,"
                 "object_probability,competing_object_id,competing_object_probability,"
                 "object_ambiguous,ps_x,ps_y,ps_z,"
                 "ps_cxx,ps_cxy,ps_cxz,ps_cyy,ps_cyz,ps_czz").split(",")
#: columns that are empty for an unlinked scatterer
LINK_ONLY = ("x", "y", "z", "facet_id", "object_id", "surface", "bhattacharyya",
             "mahalanobis2", "runner_up_bhattacharyya", "margin")
OUTPUT_FILES = {"links.csv", "links.geojson", "links.parquet", "links.ply", "ellipsoids.ply"}
#: chi-squared (3 dof) quantile of the default gate 0.999
GATE_D2 = 16.2662
#: (id, x, y, z, surface, building) a few decimetres off facets of samples/delft/truth.json,
#: in RD New + NAP; ids deliberately not sorted
NEAR = [
    ("r7", 84456.3, 447444.2, 19.2, "roof", "church"),     # nave roof, south plane
    ("t12", 84438.5, 447445.3, 44.2, "roof", "church"),    # tower pyramid roof
    ("b56", 84520.0, 447475.0, 12.75, "roof", "block"),    # flat roof
    ("b55", 84504.8, 447475.0, 6.7, "facade", "block"),    # west wall, 0.2 m in front
    ("h20", 84420.2, 447385.0, 8.45, "roof", "house"),     # house 1, east roof plane
    ("g0", 84480.0, 447420.0, 0.6, "ground", None),        # street
    ("h19", 84418.5, 447379.8, 4.8, "facade", "house"),    # house 1, south wall
]
#: 10 km east of the nave roof: far outside the tile
FAR = ("far", 94456.3, 447444.2, 19.2, "roof", None)
COV6 = ("cxx", "cxy", "cxz", "cyy", "cyz", "czz")
#: an anisotropic covariance (m², RD axes), about 0.5 m 1-sigma
COV_VALUES = (0.30, 0.05, 0.02, 0.20, 0.01, 0.25)
SIGMAS = {"sigma_r": 0.4, "sigma_a": 0.25, "sigma_c": 1.4, "incidence_deg": 24.2,
          "heading_deg": 196.2}


def _run(*args, timeout=300) -> subprocess.CompletedProcess:
    return subprocess.run([*PCASSOC, *map(str, args)], capture_output=True, text=True,
                          timeout=timeout)


def _write_csv(path: Path, header, rows) -> Path:
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        writer.writerows(rows)
    return path


def _cov_table(path: Path, scatterers=NEAR, extras=True) -> Path:
    """cxx..czz form; extras: a free-text note (comma and quotes) and the intended surface."""
    header = ["id", "x", "y", "z", *COV6] + (["note", "truth_surface"] if extras else [])
    rows = [[i, x, y, z, *COV_VALUES] + ([f'{i}, "near" {s}', s] if extras else [])
            for i, x, y, z, s, _ in scatterers]
    return _write_csv(path, header, rows)


def _sigma_table(path: Path, scatterers=NEAR) -> Path:
    header = ["id", "x", "y", "z", *SIGMAS]
    rows = [[i, x, y, z, *SIGMAS.values()] for i, x, y, z, _, _ in scatterers]
    return _write_csv(path, header, rows)


def _read_links(out: Path) -> tuple[list[str], list[dict[str, str]]]:
    with open(out / "links.csv", newline="") as handle:
        reader = csv.reader(handle)
        header = next(reader)
        rows = [dict(zip(header, row, strict=True)) for row in reader]
    return header, rows


def _strict_json(text: str):
    def refuse(constant):
        raise AssertionError(f"non-finite number {constant} in the GeoJSON")

    return json.loads(text, parse_constant=refuse)


def _assert_outputs_complete(out: Path) -> None:
    names = {p.name for p in out.iterdir()}
    assert names == OUTPUT_FILES, f"unexpected files: {sorted(names ^ OUTPUT_FILES)}"


# --------------------------------------------------------------------------- one full run


@pytest.fixture(scope="module")
def main_run(tmp_path_factory):
    """Seven scatterers on roofs, walls and ground plus one 10 km away, cxx..czz form,
    with facets: (CompletedProcess, table, out folder, input rows in order)."""
    folder = tmp_path_factory.mktemp("link_main")
    scatterers = [*NEAR[:3], FAR, *NEAR[3:]]  # the far one in the middle: order is kept
    table = _cov_table(folder / "ps.csv", scatterers)
    out = folder / "out"
    result = _run("link", "--lidar", SAMPLE, "--ps", table, "--out", out)
    assert result.returncode == 0, result.stderr
    with open(table, newline="") as handle:
        inputs = list(csv.DictReader(handle))
    return result, table, out, inputs


def test_report_names_every_output(main_run):
    result, _, out, inputs = main_run
    assert "Traceback" not in result.stderr
    assert f"{len(inputs) - 1} of {len(inputs)} scatterers linked" in result.stdout
    assert "outside candidate extent: 1" in result.stdout
    for name in OUTPUT_FILES:
        assert f"wrote {out / name}" in result.stdout
    _assert_outputs_complete(out)  # no temporary files left


def test_links_csv_columns_rows_and_extras(main_run):
    _, _, out, inputs = main_run
    header, rows = _read_links(out)
    assert header == [*LINKS_COLUMNS, "note", "truth_surface"]
    assert [r["ps_id"] for r in rows] == [r["id"] for r in inputs]  # one row each, in order
    assert "nan" not in (out / "links.csv").read_text().lower()
    for row, given in zip(rows, inputs):
        assert row["note"] == given["note"] and row["truth_surface"] == given["truth_surface"]
        for axis in "xyz":  # same CRS as the LiDAR: positions pass through
            assert float(row[f"ps_{axis}"]) == pytest.approx(float(given[axis]), abs=1e-6)


def test_links_land_on_the_right_surfaces_and_buildings(main_run):
    _, _, out, _ = main_run
    _, rows = _read_links(out)
    by_id = {r["ps_id"]: r for r in rows}
    building = {}
    for ps_id, x, y, z, surface, name in NEAR:
        row = by_id[ps_id]
        assert row["status"] == "linked" and row["reason"] == "", row
        assert row["surface"] == surface, row
        assert 0 <= float(row["bhattacharyya"]) and 0 <= float(row["mahalanobis2"]) <= GATE_D2
        assert int(row["n_candidates"]) >= 1
        linked = np.array([float(row[a]) for a in "xyz"])
        assert np.linalg.norm(linked - [x, y, z]) < 2.0, row  # a LiDAR point nearby
        if row["runner_up_bhattacharyya"]:
            margin = float(row["runner_up_bhattacharyya"]) - float(row["bhattacharyya"])
            assert float(row["margin"]) == pytest.approx(margin, abs=2e-6)
        else:
            assert row["margin"] == ""
        if name is None:
            assert int(row["object_id"]) == -1
        else:
            assert int(row["object_id"]) >= 0
            building.setdefault(name, set()).add(int(row["object_id"]))
    # the two scatterers on each building share its id; the three buildings differ
    assert all(len(ids) == 1 for ids in building.values()), building
    assert len(set.union(*building.values())) == 3, building


def test_scatterer_outside_the_tile_is_unlinked_with_its_reason(main_run):
    _, _, out, _ = main_run
    _, rows = _read_links(out)
    far = next(r for r in rows if r["ps_id"] == "far")
    assert far["status"] == "unlinked" and far["reason"] == "outside_candidate_extent"
    assert far["n_candidates"] == "0"
    assert all(far[name] == "" for name in LINK_ONLY), far
    assert float(far["ps_x"]) == pytest.approx(FAR[1], abs=1e-6)
    assert sum(r["status"] == "linked" for r in rows) == len(NEAR)


def test_links_geojson_is_rfc7946(main_run):
    _, _, out, inputs = main_run
    _, rows = _read_links(out)
    collection = _strict_json((out / "links.geojson").read_text())
    assert collection["type"] == "FeatureCollection" and "crs" not in collection
    features = collection["features"]
    assert [f["id"] for f in features] == [r["id"] for r in inputs]
    positions = []
    for feature, row in zip(features, rows):
        assert feature["type"] == "Feature"
        assert feature["geometry"]["type"] == "Point"
        lon, lat, h = feature["geometry"]["coordinates"]  # RD + NAP: heights are known
        assert 4.2 < lon < 4.6 and 51.9 < lat < 52.1, (lon, lat)  # Delft, 4.36°E 52.01°N
        properties = feature["properties"]
        assert set(properties) == {*LINKS_COLUMNS, "note", "truth_surface",
                                   "ps_lon", "ps_lat", "ps_h"}
        assert properties["ps_id"] == row["ps_id"] and properties["note"] == row["note"]
        assert 4.2 < properties["ps_lon"] < 4.6 and 51.9 < properties["ps_lat"] < 52.1
        # WGS84 ellipsoidal height = NAP height + the geoid (about 43 m at Delft)
        assert 40.0 < properties["ps_h"] - float(row["ps_z"]) < 46.0
        if row["status"] == "linked":
            assert 40.0 < h - float(row["z"]) < 46.0
            assert properties["bhattacharyya"] == pytest.approx(float(row["bhattacharyya"]))
        else:  # the unlinked scatterer stays where it is, its link properties null
            assert [lon, lat] == [properties["ps_lon"], properties["ps_lat"]]
            assert all(properties[name] is None for name in LINK_ONLY)
        positions.append((lon, lat, h))
    positions = np.array(positions)
    assert collection["bbox"] == pytest.approx([*positions.min(axis=0),
                                                *positions.max(axis=0)])
    near = positions[[r["ps_id"] != "far" for r in rows]]
    assert (np.abs(near[:, 0] - 4.36) < 0.02).all() and (np.abs(near[:, 1] - 52.01) < 0.02).all()


def test_links_ply_reads_in_open3d_and_trimesh(main_run):
    _, _, out, _ = main_run
    _, rows = _read_links(out)
    linked = [r for r in rows if r["status"] == "linked"]
    n_vertices = len(rows) + len(linked)
    scatterers = np.array([[float(r[f"ps_{a}"]) for a in "xyz"] for r in rows])
    points = np.array([[float(r[a]) for a in "xyz"] for r in linked])

    cloud = open3d().io.read_point_cloud(str(out / "links.ply"))
    xyz = np.asarray(cloud.points)
    assert len(xyz) == n_vertices and cloud.has_colors()
    np.testing.assert_allclose(xyz[:len(rows)], scatterers, atol=1e-6)  # doubles, not floats
    np.testing.assert_allclose(xyz[len(rows):], points, atol=1e-6)

    loaded = trimesh.load(out / "links.ply")
    assert len(loaded.vertices) == n_vertices
    np.testing.assert_allclose(loaded.vertices, xyz)
    # the edge element joins each linked scatterer to its point (trimesh: a Path3D)
    assert len(loaded.entities) == len(linked)


def test_ellipsoids_ply_reads_in_trimesh(main_run):
    _, _, out, inputs = main_run
    mesh = trimesh.load(out / "ellipsoids.ply", process=False)
    assert isinstance(mesh, trimesh.Trimesh)
    n_vertex, n_face = 162, 320  # icosphere, 2 subdivisions, per scatterer
    assert mesh.vertices.shape == (len(inputs) * n_vertex, 3)
    assert mesh.faces.shape == (len(inputs) * n_face, 3)
    cov = np.array(COV_VALUES)[[0, 1, 2, 1, 3, 4, 2, 4, 5]].reshape(3, 3)
    inverse = np.linalg.inv(cov)
    for k, given in enumerate(inputs):
        centre = np.array([float(given[a]) for a in "xyz"])
        own = mesh.vertices[k * n_vertex:(k + 1) * n_vertex] - centre
        np.testing.assert_allclose(own.mean(axis=0), 0.0, atol=1e-6)
        # on the 2-sigma surface (default --ellipsoid-sigma 2) of the input covariance
        np.testing.assert_allclose(np.einsum("ni,ij,nj->n", own, inverse, own), 4.0,
                                   rtol=1e-6)
    assert mesh.is_watertight


# --------------------------------------------------------------------------- CRS forms


def test_no_ellipsoids_writes_the_other_outputs_unchanged(main_run, tmp_path):
    _, table, out, _ = main_run
    result = _run("link", "--lidar", SAMPLE, "--ps", table, "--out", tmp_path,
                  "--no-ellipsoids")
    assert result.returncode == 0, result.stderr
    assert {p.name for p in tmp_path.iterdir()} == OUTPUT_FILES - {"ellipsoids.ply"}
    for name in OUTPUT_FILES - {"ellipsoids.ply"}:
        assert (tmp_path / name).read_bytes() == (out / name).read_bytes(), name


def test_lon_lat_h_table_links_like_its_rd_twin(tmp_path):
    rd = _sigma_table(tmp_path / "rd.csv")
    to_wgs84 = transformer(pyproj.CRS("EPSG:7415"), pyproj.CRS("EPSG:4979"))
    xyz = np.array([s[1:4] for s in NEAR])
    lon, lat, h = to_wgs84.transform(xyz[:, 0], xyz[:, 1], xyz[:, 2])
    assert (np.abs(np.asarray(h) - xyz[:, 2] - 43) < 3).all()  # ellipsoidal, not NAP
    geographic = _write_csv(
        tmp_path / "geo.csv", ["id", "lon", "lat", "h", *SIGMAS],
        [[s[0], f"{lo:.10f}", f"{la:.10f}", f"{hh:.4f}", *SIGMAS.values()]
         for s, lo, la, hh in zip(NEAR, lon, lat, h)])
    results = {}
    for name, table in (("rd", rd), ("geo", geographic)):
        out = tmp_path / name
        result = _run("-q", "link", "--lidar", SAMPLE, "--ps", table, "--out", out,
                      "--no-facets")
        assert result.returncode == 0, result.stderr
        results[name] = _read_links(out)
    (rd_header, rd_rows), (geo_header, geo_rows) = results["rd"], results["geo"]
    assert rd_header == geo_header == LINKS_COLUMNS
    assert [r["ps_id"] for r in geo_rows] == [s[0] for s in NEAR]
    for a, b in zip(rd_rows, geo_rows):
        assert a["status"] == b["status"] == "linked"
        # the same LiDAR point, the same candidates
        assert [a[k] for k in ("x", "y", "z", "n_candidates")] == \
            [b[k] for k in ("x", "y", "z", "n_candidates")], (a, b)
        for k in ("ps_x", "ps_y", "ps_z"):  # the round trip RD → WGS84 → RD
            assert float(b[k]) == pytest.approx(float(a[k]), abs=1e-3)
        for k in ("bhattacharyya", "mahalanobis2"):
            assert float(b[k]) == pytest.approx(float(a[k]), rel=1e-3, abs=1e-4)


def test_position_output_links_unchanged(tmp_path):
    folder = tmp_path / "tmp"
    folder.mkdir()
    table = folder / "ps.csv"
    positioned = _run("position", "--product", ASAR / "products" / "asar_20070221.toml",
                      "--ps", ASAR / "ps_master_radar.csv", "--out", table)
    assert positioned.returncode == 0, positioned.stderr
    out = folder / "links"
    result = _run("link", "--lidar", SAMPLE, "--ps", table, "--out", out)
    assert result.returncode == 0, result.stderr
    assert "6 of 6 scatterers linked" in result.stdout
    # the sample PS carry displacement series (d_YYYYMMDD): the deformation tables follow,
    # and the objects' layer
    names = {p.name for p in out.iterdir()}
    assert names == OUTPUT_FILES | {"objects.csv", "timeseries.csv",
                                    "scatterers_deformation.csv", "objects.gpkg"}, sorted(names)
    assert "deformation: 6 series of 44 epochs" in result.stdout
    with open(table, newline="") as handle:
        given = list(csv.DictReader(handle))
    header, rows = _read_links(out)
    assert header[:len(LINKS_COLUMNS)] == LINKS_COLUMNS
    assert "truth_facet" in header[len(LINKS_COLUMNS):] and "scr_db" in header
    assert [r["ps_id"] for r in rows] == [r["id"] for r in given] == [f"PS{k}" for k in
                                                                      range(1, 7)]
    truth = {f["facet_id"]: f for f in json.loads(TRUTH.read_text())["facets"]}
    for row, ps in zip(rows, given):
        assert row["truth_facet"] == ps["truth_facet"]
        assert float(row["ps_x"]) == pytest.approx(float(ps["x"]), abs=1e-6)
        assert row["status"] == "linked" and int(row["object_id"]) >= 0, row
        facet = truth[int(row["truth_facet"])]
        assert facet["object_id"] == 0  # the church, in the truth
        assert row["surface"] == facet["surface"], (row, facet)
    assert len({r["object_id"] for r in rows}) == 1  # one building: the church


# --------------------------------------------------------------------------- bad inputs


def _bad_table(tmp_path: Path, form: str = "cov", row: int | None = None,
               column: str | None = None, value: str | None = None,
               drop: str | None = None) -> Path:
    """A valid table (cov or sigma form) with one cell replaced or one column dropped."""
    source = tmp_path / "valid.csv"
    if form == "cov":
        _cov_table(source, extras=False)
    else:
        _sigma_table(source)
    with open(source, newline="") as handle:
        header, *rows = list(csv.reader(handle))
    if row is not None:
        rows[row][header.index(column)] = value
    if drop is not None:
        k = header.index(drop)
        header = header[:k] + header[k + 1:]
        rows = [r[:k] + r[k + 1:] for r in rows]
    return _write_csv(tmp_path / "ps.csv", header, rows)


# each case: tmp_path -> (PS table, LiDAR tile, extra options, words the error must name);
# rows are numbered as in an editor (header = row 1)
def _non_spd(tmp_path):  # |cxy| > sqrt(cxx cyy) on the fourth scatterer
    table = _bad_table(tmp_path, "cov", 3, "cxy", "0.5")
    return table, SAMPLE, [], [str(table), "row 5", "cxy", "not positive definite"]


def _nan(tmp_path):
    table = _bad_table(tmp_path, "cov", 2, "z", "nan")
    return table, SAMPLE, [], [str(table), "row 4", "column z", "finite"]


def _zero_variance(tmp_path):
    table = _bad_table(tmp_path, "cov", 1, "cyy", "0")
    return table, SAMPLE, [], [str(table), "row 3", "cyy", "not positive definite"]


def _zero_sigma(tmp_path):
    table = _bad_table(tmp_path, "sigma", 1, "sigma_a", "0")
    return table, SAMPLE, [], [str(table), "row 3", "column sigma_a"]


def _missing_column(tmp_path):
    table = _bad_table(tmp_path, "sigma", drop="sigma_c")
    return table, SAMPLE, [], [str(table), "missing column", "sigma_c"]


def _header_only(tmp_path):
    table = _write_csv(tmp_path / "ps.csv", ["id", "x", "y", "z", *COV6], [])
    return table, SAMPLE, [], [str(table), "no rows"]


def _rd_as_wgs84(tmp_path):
    table = _bad_table(tmp_path)
    return table, SAMPLE, ["--ps-crs", "EPSG:4326"], [str(table), "row 2", "column y",
                                                      "latitude"]


def _lon_lat_as_rd(tmp_path):
    table = _write_csv(tmp_path / "ps.csv", ["id", "lon", "lat", "h", *SIGMAS],
                       [["a", 4.36, 52.01, 60.0, *SIGMAS.values()]])
    return table, SAMPLE, ["--ps-crs", "EPSG:7415"], [str(table), "lon, lat, h",
                                                      "geographic CRS"]


def _missing_ps_file(tmp_path):
    table = tmp_path / "no_such_table.csv"
    return table, SAMPLE, [], [str(table), "no such file"]


def _truncated_laz(tmp_path):
    data = SAMPLE.read_bytes()
    tile = tmp_path / "half.laz"
    tile.write_bytes(data[:len(data) // 2])
    return _bad_table(tmp_path), tile, [], [str(tile), "truncated"]


def _not_las(tmp_path):
    tile = tmp_path / "tile.laz"
    tile.write_text("x,y,z\n84400,447350,0\n")
    return _bad_table(tmp_path), tile, [], [str(tile), "not a LAS/LAZ file"]


def _gate(value):
    def case(tmp_path):
        return _bad_table(tmp_path), SAMPLE, ["--gate", value], ["gate", value]
    return case


CASES = {
    "non_spd_covariance": _non_spd,
    "nan_value": _nan,
    "zero_variance": _zero_variance,
    "zero_sigma": _zero_sigma,
    "missing_column": _missing_column,
    "header_only": _header_only,
    "rd_coordinates_as_epsg4326": _rd_as_wgs84,
    "lon_lat_columns_as_rd": _lon_lat_as_rd,
    "missing_ps_file": _missing_ps_file,
    "truncated_laz": _truncated_laz,
    "not_a_las_file": _not_las,
    "gate_above_1": _gate("1.5"),
    "gate_nan": _gate("nan"),
}


@pytest.fixture(scope="module")
def bad_runs(tmp_path_factory):
    """Every case of CASES run at once (a few processes in parallel: each is mostly
    interpreter start-up): {case: (CompletedProcess, words, out folder)}."""
    jobs = {}
    for name, make in CASES.items():
        folder = tmp_path_factory.mktemp(name)
        table, tile, options, words = make(folder)
        out = folder / "out"
        jobs[name] = (["-q", "link", "--lidar", tile, "--ps", table, "--out", out, *options,
                       "--no-facets"], words, out)
    with ThreadPoolExecutor(max_workers=4) as pool:
        results = dict(zip(jobs, pool.map(lambda job: _run(*job[0]), jobs.values())))
    return {name: (results[name], words, out) for name, (_, words, out) in jobs.items()}


@pytest.mark.parametrize("case", list(CASES))
def test_bad_input_is_one_line_exit_1_and_writes_nothing(bad_runs, case):
    result, words, out = bad_runs[case]
    assert_one_line_error(result, *words)
    assert not out.exists()


def test_unknown_method_is_a_usage_error(tmp_path):
    out = tmp_path / "out"
    result = _run("link", "--lidar", SAMPLE, "--ps", _bad_table(tmp_path), "--out",
                  out, "--method", "closest")
    assert result.returncode == 2, (result.stdout, result.stderr)
    assert "Traceback" not in result.stderr
    assert "--method" in result.stderr and "closest" in result.stderr
    assert not out.exists()


def test_bad_ps_table_fails_before_the_lidar_is_read(tmp_path):
    out = tmp_path / "out"
    result = _run("link", "--lidar", SAMPLE, "--ps", tmp_path / "no_such_table.csv",
                  "--out", out, "--no-facets")
    assert_one_line_error(result, "no_such_table.csv", "no such file")
    assert not out.exists()


def test_out_that_is_a_file_is_refused_up_front(tmp_path):
    existing = tmp_path / "afile"
    existing.write_text("keep me")
    table = tmp_path / "ps.csv"
    table.write_text("id,x,y,z,cxx,cxy,cxz,cyy,cyz,czz\nP1,84450,447400,1.0,1,0,0,1,0,1\n")
    result = _run("link", "--lidar", SAMPLE, "--ps", table, "--out", existing, "--no-facets")
    assert_one_line_error(result, "afile", "not a folder")
    assert existing.read_text() == "keep me"
