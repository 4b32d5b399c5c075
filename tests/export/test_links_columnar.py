"""The columnar link writers: links.csv and links.geojson byte for byte as the cell-by-cell
writer (row_reference) made them; links.parquet and links.gpkg read back by pyarrow and
pyogrio and checked against links.csv row by row; the formats option and the ellipsoid
limit."""

from __future__ import annotations

import csv
import json
import logging
import math

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pyogrio
import pyogrio.raw
import pyproj
import pytest
import shapely
from row_reference import json_numbers, csv_text, features_text, geojson_features
from test_links_export import CASES, make_links, replace

from pcassoc.export import links as links_module
from pcassoc.export import links_columns
from pcassoc.export.links import LINKS_CSV_COLUMNS, PS_COV_COLUMNS, write_links
from pcassoc.export.link_checks import check_links
from pcassoc.formats import text_columns
from pcassoc.formats.geojson import geojson_text
from pcassoc.pipeline import run_option_values
from pcassoc.run_options import AssociationOptions
from pcassoc.types import ObjectEvidence, Scatterers

INT_COLUMNS = ("facet_id", "object_id", "n_candidates", "competing_object_id")
STR_COLUMNS = ("ps_id", "status", "reason", "surface")


def _random_links(n: int = 3000, seed: int = 5):
    """Many links of six kinds, with object evidence, odd ids and extra cells, numbers
    over many decades (tiny and large, negative zero), empty and missing values."""
    base = make_links("EPSG:7415", 85000.0, 446000.0)
    rng = np.random.default_rng(seed)
    rows = rng.integers(0, len(base), n)
    cov = base.scatterers.cov[rows] * rng.uniform(1e-7, 30.0, n)[:, None, None]
    cov[::97] *= np.eye(3)  # exact zeros off the diagonal
    xyz = base.scatterers.xyz[rows] + rng.normal(0.0, 40.0, (n, 3))
    ids = tuple(f"PS{i}" if i % 50 else f"ü,\"{i}\"" for i in range(n))
    extra = {"v": np.array([f"{v:.4f}" for v in rng.normal(size=n)]),
             "x": np.array(["a,b", 'q"', "é", "", "line\nbreak", "plain"] * (n // 6 + 1))[:n]}
    scatterers = Scatterers(ids, xyz, cov, extra=extra, crs=base.scatterers.crs,
                            source="random")
    columns = {name: getattr(base, name)[rows] for name in (
        "status", "reason", "candidate", "runner_up", "facet_id", "object_id", "surface",
        "mahalanobis2", "runner_up_bhattacharyya", "n_candidates")}
    linked = columns["status"] == "linked"
    columns["xyz"] = np.where(linked[:, None], xyz + rng.normal(0.0, 0.5, (n, 3)), np.nan)
    b = rng.exponential(1.0, n) * 10.0 ** rng.integers(-8, 4, n)
    b[::31] = -0.0
    columns["bhattacharyya"] = np.where(linked, b, np.nan)
    probability = np.where(rng.random(n) < 0.3, np.nan, rng.random(n))
    competing = np.where(rng.random(n) < 0.2, np.nan, probability * rng.random(n))
    evidence = ObjectEvidence(columns["object_id"], probability,
                              np.where(np.isnan(competing), -2, rng.integers(-1, 40, n)),
                              competing, columns["candidate"])
    return replace(base, scatterers=scatterers, objects=evidence, **columns)


def _all_cases():
    cases = {name: make_links(crs, x0, y0) for name, (crs, x0, y0, _) in CASES.items()}
    cases["random"] = _random_links()
    return cases


@pytest.fixture(scope="module")
def cases():
    return _all_cases()


# rows formatted at a time, rows joined into text at a time (None: the writers' own)
PIECES = [(None, None), (700, 97)]


def _pieces(monkeypatch, rows_per_chunk, join_rows):
    if rows_per_chunk is not None:
        monkeypatch.setattr(links_columns, "ROWS_PER_CHUNK", rows_per_chunk)
        monkeypatch.setattr(text_columns, "JOIN_ROWS", join_rows)


@pytest.mark.parametrize("pieces", PIECES)
@pytest.mark.parametrize("name", [*sorted(CASES), "random"])
def test_the_csv_is_the_cell_by_cell_writers_bytes(cases, name, pieces, tmp_path,
                                                   monkeypatch):
    links = cases[name]
    _pieces(monkeypatch, *pieces)
    paths = write_links(links, tmp_path, formats=["csv"])
    assert paths["csv"].read_text(encoding="utf-8") == csv_text(links)


@pytest.mark.parametrize("pieces", [(700, 8192), (700, 97)])
@pytest.mark.parametrize("name", [*sorted(CASES), "random"])
def test_the_geojson_is_the_json_modules_bytes(cases, name, pieces, tmp_path, monkeypatch):
    links = cases[name]
    _pieces(monkeypatch, *pieces)
    text = write_links(links, tmp_path, formats=["geojson"])["geojson"].read_text()
    geo = links_module._geo_positions(links, check_links(links))
    members = {k: v for k, v in json.loads(text).items() if k not in ("type", "features")}
    features = geojson_features(links, geo.geometry, geo.ps_lonlat, geo.ps_h)
    expected = geojson_text({"type": "FeatureCollection", **members, "features": []})
    assert text == expected[:-2] + features_text(features) + "]}\n"


def _csv_rows(path):
    with open(path, newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def _check_row_by_row(table: pa.Table, rows: list[dict[str, str]]) -> None:
    """Every cell of the typed table against the text of links.csv, parsed here."""
    assert table.num_rows == len(rows)
    for name in rows[0] if rows else ():
        values = table.column(name).to_pylist()
        if name not in LINKS_CSV_COLUMNS:  # carried along: numbers where all are numbers
            assert values == json_numbers([row[name] for row in rows]), name
            continue
        for row, cell in zip(rows, values):
            text = row[name]
            if name in STR_COLUMNS and text == "" and name != "ps_id":
                assert cell is None, name
            elif name in STR_COLUMNS:
                assert cell == text, name
            elif text == "":
                assert cell is None, name
            elif name == "object_ambiguous":
                assert cell is (text == "1"), name
            elif name in INT_COLUMNS:
                assert cell == int(text), name
            elif name in PS_COV_COLUMNS:
                assert math.isclose(cell, float(text), rel_tol=1e-9, abs_tol=1e-300), name
            else:
                assert abs(cell - float(text)) <= 5.01e-7 * max(1.0, abs(cell) * 1e-9), name


def _ply_crs(path) -> pyproj.CRS:
    header = path.read_bytes().split(b"end_header")[0].decode("ascii")
    (line,) = [line for line in header.splitlines() if line.startswith("comment crs ")]
    return pyproj.CRS(line[len("comment crs "):])


def _check_points(wkb: list[bytes], rows: list[dict[str, str]]) -> None:
    points = shapely.from_wkb(wkb)
    assert shapely.has_z(points).all()
    coords = shapely.get_coordinates(points, include_z=True)
    expected = np.array([[float(r["ps_x"]), float(r["ps_y"]), float(r["ps_z"])] for r in rows])
    np.testing.assert_allclose(coords, expected.reshape(-1, 3), rtol=0, atol=5.01e-7)


@pytest.mark.parametrize("name", ["rd_nap", "utm31_3d", "random"])
def test_the_geoparquet_reads_back_as_links_csv(cases, name, tmp_path):
    links = cases[name]
    paths = write_links(links, tmp_path, formats=["csv", "parquet", "ply"])
    rows = _csv_rows(paths["csv"])
    table = pq.read_table(paths["parquet"])
    geo = json.loads(pq.read_schema(paths["parquet"]).metadata[b"geo"])
    column = geo["columns"][geo["primary_column"]]
    assert (geo["version"], column["encoding"], column["geometry_types"]) == (
        "1.1.0", "WKB", ["Point Z"])
    crs = pyproj.CRS.from_json_dict(column["crs"])
    assert crs == links.crs
    assert crs.to_2d() == _ply_crs(paths["ply"]).to_2d()  # the PLY comment names a code
    assert table.schema.field("facet_id").type == pa.int64()
    assert table.schema.field("bhattacharyya").type == pa.float64()
    assert table.schema.field("object_ambiguous").type == pa.bool_()
    assert table.schema.field("ps_id").type == pa.string()
    assert table.column_names == [*rows[0], geo["primary_column"]]
    _check_row_by_row(table, rows)
    wkb = table.column(geo["primary_column"]).to_pylist()
    _check_points(wkb, rows)
    coords = shapely.get_coordinates(shapely.from_wkb(wkb), include_z=True)
    assert column["bbox"] == [*coords.min(axis=0), *coords.max(axis=0)]


@pytest.mark.parametrize("name", ["rd_nap", "utm31_3d", "random"])
def test_the_geopackage_reads_back_as_links_csv(cases, name, tmp_path):
    links = cases[name]
    paths = write_links(links, tmp_path, formats=["csv", "gpkg", "ply"])
    rows = _csv_rows(paths["csv"])
    assert pyogrio.list_layers(paths["gpkg"]).tolist() == [["links", "Point Z"]]
    info = pyogrio.read_info(paths["gpkg"], layer="links")
    crs = pyproj.CRS(info["crs"])
    assert crs.to_2d() == links.crs.to_2d() == _ply_crs(paths["ply"]).to_2d()
    assert len(crs.axis_info) == len(links.crs.axis_info) or name == "utm31_3d"
    types = dict(zip(info["fields"], info["dtypes"]))
    assert (types["facet_id"], types["bhattacharyya"], types["ps_id"]) == (
        "int64", "float64", "object")
    meta, table = pyogrio.raw.read_arrow(paths["gpkg"], layer="links")
    _check_row_by_row(table, rows)
    _check_points(table.column(meta["geometry_name"] or "wkb_geometry").to_pylist(), rows)


def test_the_formats_option_chooses_the_files(cases, tmp_path):
    links = cases["rd_nap"]
    paths = write_links(links, tmp_path / "a", formats=["gpkg", "csv", "csv"])
    assert sorted(paths) == ["csv", "gpkg"]
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == ["links.csv", "links.gpkg"]
    default = write_links(links, tmp_path / "b")
    assert sorted(default) == ["csv", "ellipsoids", "geojson", "parquet", "ply"]
    # --no-ellipsoids drops them whatever the formats say
    assert "ellipsoids" not in write_links(links, tmp_path / "c", ellipsoids=False,
                                           formats=["csv", "ellipsoids"])
    with pytest.raises(Exception, match="formats: expected one of csv, geojson"):
        write_links(links, tmp_path / "d", formats=["shp"])


def test_the_formats_come_from_the_command_line_and_pipelines():
    from typer.main import get_command

    from pcassoc.cli import app

    command = get_command(app).commands["link"]
    context = command.make_context("link", ["--ps", "ps.csv", "--out", "out",
                                            "--formats", "csv", "--formats", "gpkg"])
    assert [getattr(f, "value", f) for f in context.params["formats"]] == ["csv", "gpkg"]
    nothing = command.make_context("link", ["--ps", "p", "--out", "o"]).params["formats"]
    assert AssociationOptions(formats=nothing).formats == AssociationOptions().formats
    assert AssociationOptions(formats=None).formats == AssociationOptions().formats
    options = AssociationOptions(**run_option_values({"output": {"formats": ["gpkg"]}}))
    assert options.formats == ("gpkg",)
    assert AssociationOptions(**run_option_values(
        {"link": {"ellipsoid_limit": 0}})).ellipsoid_limit == 0


def _ply_counts(path) -> dict[str, int]:
    header = path.read_bytes().split(b"end_header")[0].decode("ascii")
    return {line.split()[1]: int(line.split()[2]) for line in header.splitlines()
            if line.startswith("element ")}


def test_only_the_first_scatterers_get_ellipsoids_unless_asked(cases, tmp_path, caplog):
    links = cases["random"]
    n = len(links)
    with caplog.at_level(logging.WARNING):
        path = write_links(links, tmp_path / "a", formats=["ellipsoids"],
                           ellipsoid_limit=1000)["ellipsoids"]
    assert _ply_counts(path) == {"vertex": 1000 * 162, "face": 1000 * 320}
    said = [r.getMessage() for r in caplog.records if "ellipsoids.ply" in r.getMessage()]
    assert len(said) == 1 and f"first 1000 of {n} scatterers" in said[0]
    assert "--ellipsoid-limit 0" in said[0]
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        path = write_links(links, tmp_path / "b", formats=["ellipsoids"],
                           ellipsoid_limit=0)["ellipsoids"]
    assert _ply_counts(path) == {"vertex": n * 162, "face": n * 320}
    assert not [r for r in caplog.records if "ellipsoids.ply" in r.getMessage()]
    # the default: 10 000, more than these
    path = write_links(links, tmp_path / "c", formats=["ellipsoids"])["ellipsoids"]
    assert _ply_counts(path)["vertex"] == n * 162
    with pytest.raises(Exception, match="ellipsoid-limit: expected a count >= 0"):
        write_links(links, tmp_path / "d", formats=["ellipsoids"], ellipsoid_limit=-1)


def test_the_limited_mesh_is_the_first_scatterers_of_the_whole_mesh(cases, tmp_path):
    links = cases["random"]
    some = write_links(links, tmp_path / "a", formats=["ellipsoids"], ellipsoid_limit=7)
    whole = write_links(links, tmp_path / "b", formats=["ellipsoids"], ellipsoid_limit=0)
    a, b = some["ellipsoids"].read_bytes(), whole["ellipsoids"].read_bytes()
    start_a, start_b = a.index(b"end_header\n") + 11, b.index(b"end_header\n") + 11
    vertex = 162 * 31  # bytes of one ellipsoid's vertices (8·3 + 3 + 4 a vertex)
    assert a[start_a:start_a + 7 * vertex] == b[start_b:start_b + 7 * vertex]
