"""read_footprints: generated footprints written by GDAL (pyogrio) in every format and as
CSV read back to the same outlines and ids; reprojection; the real Amsterdam BAG/BGT demo
files; and the inputs that must be refused with a one-line error."""

from __future__ import annotations

import csv
import json
import logging
import warnings

import numpy as np
import pyogrio
import pyogrio.raw
import pyproj
import pytest
import shapely

import pcassoc.io.footprints as footprints_module
from conftest import one_line, shared_file
from pcassoc.errors import CrsError, InputError
from pcassoc.io.footprints import Footprints, read_footprints

RD = pyproj.CRS("EPSG:28992")
#: Planted truth, RD New (metres): a rectangle, an L with a hole, a two-part building.
#: BAG-like 16-digit ids, leading zero kept (they must stay strings).
SHAPES = {
    "0363100012345678": shapely.box(85_000.125, 446_000.250, 85_012.625, 446_008.500),
    "0363100012345679": shapely.Polygon(
        [(85_020.1, 446_000.2), (85_035.3, 446_000.2), (85_035.3, 446_006.4),
         (85_026.7, 446_006.4), (85_026.7, 446_015.9), (85_020.1, 446_015.9)],
        holes=[[(85_021.0, 446_001.0), (85_024.5, 446_001.0), (85_024.5, 446_004.5),
                (85_021.0, 446_004.5)]],
    ),
    "0363100012345680": shapely.MultiPolygon([
        shapely.box(85_040.0, 446_000.0, 85_048.0, 446_006.0),
        shapely.box(85_050.5, 446_001.5, 85_055.0, 446_009.0),
    ]),
}
IDS = list(SHAPES)
VECTOR_FORMATS = [
    ("footprints.gpkg", "GPKG"),
    ("footprints.geojson", "GeoJSON"),
    ("footprints.shp", "ESRI Shapefile"),
    ("footprints.fgb", "FlatGeobuf"),
]


def write_vector(path, geometries, ids, *, driver, crs="EPSG:28992", layer=None,
                 field="identificatie", append=False):
    """Write shapely geometries with one string id field through GDAL (pyogrio)."""
    wkb = np.array([shapely.to_wkb(g) for g in geometries], dtype=object)
    kinds = {g.geom_type for g in geometries}
    geometry_type = kinds.pop() if len(kinds) == 1 else "Unknown"
    if driver in ("ESRI Shapefile", "FlatGeobuf") and geometry_type == "Unknown":
        geometry_type = "MultiPolygon"  # these drivers need one type per layer
    with warnings.catch_warnings():
        # the Shapefile driver cuts field names to 10 characters; crs=None is meant
        warnings.simplefilter("ignore")
        pyogrio.raw.write(str(path), geometry=wkb, field_data=[np.array(ids, dtype=object)],
                          fields=[field], crs=crs, geometry_type=geometry_type,
                          driver=driver, layer=layer, append=append)
    return path


def write_csv(path, rows, header=("identificatie", "wkt")):
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        writer.writerows(rows)
    return path


def assert_same_outlines(footprints, expected, tolerance_m=1e-9):
    """The expected ids, and each outline equal to the expected one: same boundary (holes
    included) within ``tolerance_m``, no area of difference.  Matched by id: FlatGeobuf's
    spatial index stores the features in Hilbert order, not in the order written."""
    assert all(isinstance(i, str) for i in footprints.footprint_id)
    assert sorted(footprints.footprint_id.tolist()) == sorted(expected)
    for footprint_id, got in zip(footprints.footprint_id, footprints.geometry):
        want = expected[footprint_id]
        assert got.geom_type in ("Polygon", "MultiPolygon")
        assert shapely.get_coordinate_dimension(got) == 2
        assert got.is_valid
        assert len(shapely.get_parts(got)) == len(shapely.get_parts(want))
        assert shapely.hausdorff_distance(got.boundary, want.boundary) <= tolerance_m
        assert got.symmetric_difference(want).area <= tolerance_m * want.length
        assert abs(got.area - want.area) <= tolerance_m * want.length


# --------------------------------------------------------------------------- round trips


@pytest.mark.parametrize("name, driver", VECTOR_FORMATS)
def test_every_vector_format_reads_back_the_planted_footprints(tmp_path, name, driver):
    path = write_vector(tmp_path / name, list(SHAPES.values()), IDS, driver=driver)
    footprints = read_footprints(path)
    assert_same_outlines(footprints, SHAPES)
    assert footprints.crs.equals(RD)
    assert footprints.source == str(path)
    assert len(footprints) == 3
    expected = [SHAPES[i] for i in footprints.footprint_id]
    assert np.allclose(footprints.bounds(), shapely.bounds(expected), rtol=0, atol=1e-9)


def test_csv_with_wkt_reads_back_the_planted_footprints(tmp_path):
    path = write_csv(tmp_path / "footprints.csv",
                     [(i, shapely.to_wkt(g, rounding_precision=-1)) for i, g in SHAPES.items()])
    footprints = read_footprints(path, crs="EPSG:28992")
    assert_same_outlines(footprints, SHAPES)
    assert footprints.crs.equals(RD)


def test_csv_with_json_rings_and_semicolons_and_3d_wkt(tmp_path):
    ring = [[0.5, 0.0], [4.0, 0.0], [4.0, 3.0], [0.5, 3.0]]  # not closed: closed on reading
    path = tmp_path / "rings.csv"
    path.write_text('gebouw;Polygon\n'
                    f'a;"{json.dumps(ring)}"\n'
                    'b;POLYGON Z ((10 0 5, 12 0 5, 12 2 7, 10 2 7, 10 0 5))\n')
    footprints = read_footprints(path, crs="EPSG:7415")
    # no id column: feature numbers; z dropped; the horizontal part of RD New + NAP
    assert footprints.footprint_id.tolist() == ["0", "1"]
    assert footprints.geometry[0].equals(shapely.Polygon(ring))
    assert footprints.geometry[1].equals(shapely.box(10, 0, 12, 2))
    assert all(shapely.get_coordinate_dimension(g) == 2 for g in footprints.geometry)
    assert footprints.crs.equals(RD)


def test_lon_lat_geojson_without_crs_member_is_wgs84_and_reprojects(tmp_path):
    to_wgs84 = pyproj.Transformer.from_crs(RD, "EPSG:4326", always_xy=True)
    lonlat = [shapely.transform(g, lambda xy: np.column_stack(to_wgs84.transform(*xy.T)))
              for g in SHAPES.values()]
    path = write_vector(tmp_path / "wgs84.geojson", lonlat, IDS, driver="GeoJSON", crs=None)
    assert '"crs"' not in path.read_text()
    in_degrees = read_footprints(path)
    assert in_degrees.crs.is_geographic and in_degrees.crs.to_epsg() == 4326
    assert_same_outlines(in_degrees, dict(zip(IDS, lonlat)), tolerance_m=1e-12)
    in_rd = read_footprints(path, target_crs="EPSG:28992")
    assert in_rd.crs.equals(RD)
    assert_same_outlines(in_rd, SHAPES, tolerance_m=1e-3)


def test_gpkg_without_id_field_uses_its_fid_and_a_shapefile_its_feature_number(tmp_path):
    geometries = list(SHAPES.values())
    gpkg = write_vector(tmp_path / "plain.gpkg", geometries, ["x", "y", "z"], driver="GPKG",
                        field="naam")
    assert read_footprints(gpkg).footprint_id.tolist() == ["1", "2", "3"]  # GPKG fid
    assert read_footprints(gpkg, id_column="naam").footprint_id.tolist() == ["x", "y", "z"]
    shp = write_vector(tmp_path / "plain.shp", geometries, ["x", "y", "z"],
                       driver="ESRI Shapefile", field="naam")
    assert read_footprints(shp).footprint_id.tolist() == ["0", "1", "2"]


def test_several_layers_the_first_is_read_and_logged_or_the_one_asked(tmp_path, caplog):
    path = write_vector(tmp_path / "two.gpkg", list(SHAPES.values()), IDS, driver="GPKG",
                        layer="bag_pand")
    write_vector(path, [shapely.box(0, 0, 1, 1)], ["other"], driver="GPKG", layer="bgt_pand",
                 append=True)
    with caplog.at_level(logging.INFO, logger="pcassoc.io.footprints"):
        first = read_footprints(path)
    assert first.footprint_id.tolist() == IDS
    assert "'bag_pand'" in caplog.text and "'bgt_pand'" in caplog.text
    assert read_footprints(path, layer="bgt_pand").footprint_id.tolist() == ["other"]


# --------------------------------------------------------------------------- reprojection


@pytest.fixture
def gpkg(tmp_path):
    return write_vector(tmp_path / "footprints.gpkg", list(SHAPES.values()), IDS, driver="GPKG")


def test_target_crs_with_the_same_horizontal_part_changes_nothing(gpkg, monkeypatch):
    def no_transform(*args):
        raise AssertionError("no transformation expected between equal CRSs")

    monkeypatch.setattr(footprints_module, "transformer", no_transform)
    footprints = read_footprints(gpkg, target_crs="EPSG:7415")
    assert footprints.crs.equals(RD)
    for got, want in zip(footprints.geometry, SHAPES.values()):
        assert shapely.equals_exact(shapely.normalize(got), shapely.normalize(want), 0.0)


def test_target_crs_utm_31n_moves_every_vertex_as_pyproj_does(gpkg):
    footprints = read_footprints(gpkg, target_crs="EPSG:25831")
    assert footprints.crs.to_epsg() == 25831
    to_utm = pyproj.Transformer.from_crs(RD, "EPSG:25831", always_xy=True)
    for got, want in zip(footprints.geometry, SHAPES.values()):
        in_utm = shapely.transform(want, lambda xy: np.column_stack(to_utm.transform(*xy.T)))
        got_xy = shapely.get_coordinates(shapely.normalize(got))
        assert np.abs(got_xy - shapely.get_coordinates(shapely.normalize(in_utm))).max() < 1e-6
        assert got.centroid.distance(want.centroid) > 1_000  # it did move
        assert got.area == pytest.approx(want.area, rel=1e-3)  # a conformal map, nearby


# --------------------------------------------------------------------------- real files


@pytest.mark.shared_data
@pytest.mark.parametrize("name", ["bag_buildings_demo.csv", "bgt_buildings_demo.csv"])
def test_real_amsterdam_bag_and_bgt_demo_files(name):
    path = shared_file(f"lidar/ahn_amsterdam/{name}")
    footprints = read_footprints(path, crs="EPSG:28992")
    assert len(footprints) == 31
    assert footprints.footprint_id.tolist() == [str(k) for k in range(31)]
    assert all(g.is_valid and g.area > 1.0 for g in footprints.geometry)
    bounds = footprints.bounds()
    # the two demo tiles (2386_9702, 2397_9705) and the buildings reaching out of them
    assert bounds[:, 0].min() > 119_250 and bounds[:, 2].max() < 119_950
    assert bounds[:, 1].min() > 485_050 and bounds[:, 3].max() < 485_350
    # the file's own bounding-box columns agree with the outlines read
    with open(path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    stated = np.array([[float(r[k]) for k in ("x_min", "y_min", "x_max", "y_max")]
                       for r in rows])
    assert np.allclose(bounds, stated, rtol=0, atol=1e-6)


# --------------------------------------------------------------------------- refusals


def test_csv_without_crs_is_refused(tmp_path):
    path = write_csv(tmp_path / "no_crs.csv", [("a", "POLYGON ((0 0, 1 0, 1 1, 0 0))")])
    with pytest.raises(CrsError) as err:
        read_footprints(path)
    one_line(err, str(path), "no CRS recorded", "EPSG:28992")


def test_shapefile_without_prj_is_refused(tmp_path):
    path = write_vector(tmp_path / "no_prj.shp", list(SHAPES.values()), IDS,
                        driver="ESRI Shapefile", crs=None)
    assert not path.with_suffix(".prj").exists()
    with pytest.raises(CrsError) as err:
        read_footprints(path)
    one_line(err, str(path), "no CRS recorded")
    assert len(read_footprints(path, crs="EPSG:28992")) == 3


def test_a_layer_that_does_not_exist_names_the_layers_there_are(tmp_path):
    path = write_vector(tmp_path / "two.gpkg", [shapely.box(0, 0, 1, 1)], ["a"], driver="GPKG",
                        layer="bag_pand")
    write_vector(path, [shapely.box(0, 0, 1, 1)], ["b"], driver="GPKG", layer="bgt_pand",
                 append=True)
    with pytest.raises(InputError) as err:
        read_footprints(path, layer="pand")
    one_line(err, str(path), "'pand'", "'bag_pand'", "'bgt_pand'")


def test_a_broken_wkt_names_the_feature_and_its_line(tmp_path):
    path = write_csv(tmp_path / "broken.csv", [
        ("a", "POLYGON ((0 0, 1 0, 1 1, 0 0))"),
        ("b", "POLYGON ((0 0, 1 0, 1 1"),
    ])
    with pytest.raises(InputError) as err:
        read_footprints(path, crs="EPSG:28992")
    one_line(err, str(path), "feature 1", "'b'", "line 3", "does not parse")


@pytest.mark.parametrize("value, words", [
    ("", ["no geometry"]),
    ("POLYGON EMPTY", ["empty"]),
    ("POINT (1 2)", ["Point"]),
    ("POLYGON ((0 0, 1 1, 0 0))", ["2 distinct points"]),
    ("[[0, 0], [1, 1]]", ["2 distinct points"]),
    ("[[0, 0], [1, 1], \"x\"]", ["[x, y] pairs"]),
    ("[[0, 0], [1, 1", ["not valid JSON"]),
    ("POLYGON ((0 0, 1 0, 1 NaN, 0 0))", ["NaN"]),
    # three distinct points on a line: invalid, and nothing with an area is left
    ("POLYGON ((0 0, 1 0, 2 0, 0 0))", ["nothing of area"]),
])
def test_unusable_csv_geometries_are_refused(tmp_path, value, words):
    path = write_csv(tmp_path / "bad.csv", [("a", "POLYGON ((0 0, 1 0, 1 1, 0 0))"),
                                            ("b", value)])
    with pytest.raises(InputError) as err:
        read_footprints(path, crs="EPSG:28992")
    one_line(err, str(path), "feature 1", "'b'", *words)


def test_a_line_geometry_is_refused(tmp_path):
    line = shapely.LineString([(85_000, 446_000), (85_010, 446_000)])
    path = write_vector(tmp_path / "line.gpkg", [SHAPES[IDS[0]], line], ["a", "b"],
                        driver="GPKG")
    with pytest.raises(InputError) as err:
        read_footprints(path)
    one_line(err, str(path), "feature 1", "'b'", "LineString", "Polygon or MultiPolygon")


def test_a_missing_id_column_lists_the_columns(gpkg):
    with pytest.raises(InputError) as err:
        read_footprints(gpkg, id_column="gebouw_id")
    one_line(err, str(gpkg), "'gebouw_id'", "identificatie")


def test_a_duplicate_id_is_refused(tmp_path):
    path = write_vector(tmp_path / "dup.geojson", list(SHAPES.values()),
                        ["pand-1", "pand-2", "pand-1"], driver="GeoJSON")
    with pytest.raises(InputError) as err:
        read_footprints(path)
    one_line(err, str(path), "'pand-1'", "features 0 and 2")


def test_rd_coordinates_in_a_geojson_without_crs_member_are_refused(tmp_path):
    path = write_vector(tmp_path / "rd.geojson", list(SHAPES.values()), IDS, driver="GeoJSON",
                        crs=None)
    with pytest.raises(CrsError) as err:
        read_footprints(path)
    one_line(err, str(path), "not degrees", "geographic", "give the footprints' CRS")
    assert_same_outlines(read_footprints(path, crs="EPSG:28992"), SHAPES)


def test_a_bow_tie_is_repaired_and_said(tmp_path, caplog):
    bow_tie = shapely.Polygon([(0, 0), (2, 2), (2, 0), (0, 2)])
    assert not bow_tie.is_valid
    path = write_vector(tmp_path / "bow.gpkg", [shapely.box(5, 5, 6, 6), bow_tie],
                        ["fine", "strik"], driver="GPKG")
    with caplog.at_level(logging.WARNING, logger="pcassoc.io.footprints"):
        footprints = read_footprints(path)
    repaired = footprints.geometry[1]
    assert repaired.is_valid and repaired.geom_type == "MultiPolygon"
    assert repaired.area == pytest.approx(2.0)  # the two triangles
    assert footprints.geometry[0].equals(shapely.box(5, 5, 6, 6))
    assert "1 invalid footprint(s) repaired" in caplog.text and "'strik'" in caplog.text


def test_a_hole_touching_the_outline_is_repaired_with_the_hole_cut(tmp_path):
    square = [(0, 0), (2, 0), (2, 2), (0, 2), (0, 0)]
    touching = shapely.Polygon(square, holes=[[(0, 0), (1, 1), (2, 0), (0, 0)]])
    assert not touching.is_valid
    path = write_csv(tmp_path / "hole.csv", [("a", touching.wkt)])
    repaired = read_footprints(path, crs="EPSG:28992").geometry[0]
    assert repaired.is_valid and repaired.area == pytest.approx(3.0)


def test_missing_empty_and_unreadable_files_are_refused(tmp_path):
    missing = tmp_path / "absent.gpkg"
    with pytest.raises(InputError) as err:
        read_footprints(missing)
    one_line(err, str(missing), "no such file")
    garbage = tmp_path / "garbage.gpkg"
    garbage.write_bytes(b"not a geopackage\n\x00\x01")
    with pytest.raises(InputError) as err:
        read_footprints(garbage)
    one_line(err, str(garbage), "not a vector file GDAL can open")
    header_only = write_csv(tmp_path / "empty.csv", [])
    with pytest.raises(InputError) as err:
        read_footprints(header_only, crs="EPSG:28992")
    one_line(err, str(header_only), "no features")


def test_a_csv_without_geometry_column_lists_its_columns(tmp_path):
    path = write_csv(tmp_path / "nogeom.csv", [("a", "1")], header=("identificatie", "x"))
    with pytest.raises(InputError) as err:
        read_footprints(path, crs="EPSG:28992")
    one_line(err, str(path), "no geometry column", "wkt", "polygon", "identificatie, x")


def test_a_missing_id_value_is_refused(tmp_path):
    path = write_csv(tmp_path / "noid.csv", [("a", "POLYGON ((0 0, 1 0, 1 1, 0 0))"),
                                             ("", "POLYGON ((5 0, 6 0, 6 1, 5 0))")])
    with pytest.raises(InputError) as err:
        read_footprints(path, crs="EPSG:28992")
    one_line(err, str(path), "feature 1", "no id", "'identificatie'")


# --------------------------------------------------------------------------- the dataclass


def test_footprints_subset_and_bounds():
    footprints = Footprints(np.array(IDS, dtype=object), tuple(SHAPES.values()), RD, "demo")
    assert footprints.bounds().shape == (3, 4)
    part = footprints.subset(np.array([True, False, True]))
    assert part.footprint_id.tolist() == [IDS[0], IDS[2]]
    assert part.geometry == (SHAPES[IDS[0]], SHAPES[IDS[2]])
    assert part.crs is RD and part.source == "demo"
    assert footprints.subset([2, 0]).footprint_id.tolist() == [IDS[2], IDS[0]]
    assert len(footprints.subset([])) == 0 and footprints.subset([]).bounds().shape == (0, 4)
    with pytest.raises(InputError):
        footprints.subset(np.array([True, False]))


@pytest.mark.parametrize("ids, geometry, words", [
    (["a", "a"], (shapely.box(0, 0, 1, 1),) * 2, ["'a'", "unique"]),
    (["a", 1], (shapely.box(0, 0, 1, 1),) * 2, ["footprint_id[1]", "str"]),
    (["a"], (shapely.Point(0, 0),), ["Point"]),
    (["a", "b"], (shapely.box(0, 0, 1, 1),), ["2 ids but 1 geometries"]),
])
def test_footprints_are_checked_on_construction(ids, geometry, words):
    with pytest.raises(InputError) as err:
        Footprints(np.array(ids, dtype=object), geometry, RD, "demo")
    one_line(err, "demo", *words)
