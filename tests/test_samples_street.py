"""Tests of the dense-street generator samples/make_street.py (planted truth).

The checks use the written files (truth.json, ps_street.csv, footprints.geojson, the
LAZ) and their own geometry, not the generator's helpers, except for the solid parts that
radar_shadow's oracle needs (the files do not hold them).
"""

from __future__ import annotations

import csv
import json
from collections import Counter
from pathlib import Path

import laspy
import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon

import make_street
import radar_shadow

SAMPLE_DIR = Path(__file__).resolve().parents[1] / "samples" / "street"
FILES = ("street_lidar.laz", "truth.json", "ps_street.csv", "footprints.geojson")


@pytest.fixture(scope="module")
def written(tmp_path_factory) -> tuple[Path, make_street.Street]:
    """The default scene, built and written afresh."""
    out = tmp_path_factory.mktemp("street")
    street = make_street.build_street()
    make_street.write_street(street, make_street.plant_scatterers(street), out)
    return out, street


@pytest.fixture(scope="module")
def truth(written) -> dict:
    return json.loads((written[0] / "truth.json").read_text())


@pytest.fixture(scope="module")
def ps(written) -> list[dict]:
    with open(written[0] / "ps_street.csv", newline="") as handle:
        return list(csv.DictReader(handle))


def _xyz(rows: list[dict], prefix: str = "") -> np.ndarray:
    return np.array([[float(r[f"{prefix}{c}"]) for c in "xyz"] for r in rows])


def _in_plane_basis(normal: np.ndarray) -> np.ndarray:
    """(2, 3) orthonormal in-plane axes, computed here independently of the generator."""
    u = np.cross([0.0, 0.0, 1.0], normal)
    u = np.array([1.0, 0.0, 0.0]) if np.linalg.norm(u) < 1e-9 else u / np.linalg.norm(u)
    return np.stack([u, np.cross(normal, u)])


def _distance_to_facet(facet: dict, xyz: np.ndarray) -> np.ndarray:
    """(N,) 3-D distance of points to a truth facet polygon."""
    normal = np.asarray(facet["normal"])
    basis = _in_plane_basis(normal)
    ring = np.asarray(facet["polygon"])
    poly = Polygon(ring @ basis.T, [np.asarray(h) @ basis.T for h in facet["holes"]])
    off_plane = xyz @ normal + facet["offset_m"]
    return np.hypot(shapely.distance(poly, shapely.points(xyz @ basis.T)), off_plane)


def _plan(facet: dict) -> Polygon:
    return Polygon(np.asarray(facet["polygon"])[:, :2])


def test_same_seed_gives_the_same_bytes(written, tmp_path):
    again = make_street.build_street(make_street.DEFAULT_SEED)
    make_street.write_street(again, make_street.plant_scatterers(again), tmp_path)
    for name in FILES:
        assert (tmp_path / name).read_bytes() == (written[0] / name).read_bytes(), name
        # the committed sample is what the generator writes (regenerate it otherwise)
        assert (SAMPLE_DIR / name).read_bytes() == (written[0] / name).read_bytes(), name
    assert sum((SAMPLE_DIR / name).stat().st_size for name in FILES) < 3e6


def test_other_seed_gives_other_scene():
    other = make_street.build_street(seed=7)
    default = make_street.build_street()
    assert other.scene.truth["seed"] == 7
    assert other.scene.truth["objects"] != default.scene.truth["objects"]


def test_each_kind_of_ps_is_planted(ps):
    assert list(ps[0]) == list(make_street.PS_COLUMNS)
    counts = Counter(r["truth_kind"] for r in ps)
    assert set(counts) == {"dihedral", "facade", "eave", "roof", "ground", "curb", "furniture"}
    assert min(counts.values()) >= 40, counts
    assert 300 <= len(ps) <= 500
    assert len({r["id"] for r in ps}) == len(ps)


def test_pcassoc_reads_the_ps_table(written):
    from pcassoc.sar.ps_table import read_ps_table

    table = read_ps_table(written[0] / "ps_street.csv", target_crs="EPSG:7415")
    assert len(table) >= 300
    assert {"truth_object", "truth_facet", "truth_kind"} <= set(table.extra)


def test_ps_sit_where_their_kind_says(truth, ps):
    facets = {f["facet_id"]: f for f in truth["facets"]}
    footprints = {f["object_id"]: Polygon(f["polygon"]) for f in truth["footprints"]}
    walls = shapely.union_all(list(footprints.values()))
    road = next(f for f in truth["facets"] if f["part"] == "road")
    for row in ps:
        facet = facets[int(row["truth_facet"])]
        p = _xyz([row], "true_")
        assert int(row["truth_object"]) == facet["object_id"], row["id"]
        assert _distance_to_facet(facet, p)[0] < 1e-3, row["id"]
        kind, xy = row["truth_kind"], shapely.Point(p[0, :2])
        ground_z = float(-(np.asarray(road["normal"][:2]) @ p[0, :2] + road["offset_m"])
                         / road["normal"][2])
        if kind == "dihedral":  # on the true wall, a few cm above the sidewalk or yard
            assert facet["surface"] == "facade" and facet["object_id"] >= 0
            assert shapely.distance(footprints[facet["object_id"]].boundary, xy) < 1e-3
            assert 0.0 < p[0, 2] - (ground_z + make_street.CURB_HEIGHT_M) < 0.1
        elif kind == "eave":  # at the roof edge, the overhang beyond the wall
            assert facet["surface"] == "roof"
            assert abs(shapely.distance(footprints[facet["object_id"]], xy) - 0.4) < 1e-3
        elif kind == "ground":
            assert facet["part"] == "road" and shapely.distance(walls, xy) > 3.0
        elif kind == "curb":
            assert facet["role"] == "curb" and 0.0 < p[0, 2] - ground_z < 0.1
        elif kind == "furniture":
            assert facet["object_id"] == -1 and facet["role"] == "furniture side"
        elif kind == "facade":
            assert facet["surface"] == "facade" and p[0, 2] - ground_z >= 1.0


def test_observed_positions_scatter_with_the_radar_covariance(truth, ps):
    from pcassoc.association.visibility import line_of_sight
    from pcassoc.types import Scatterers

    records = {r["id"]: r for r in truth["ps"]["scatterers"]}
    d = _xyz(ps) - _xyz(ps, "true_")
    cov = np.array([[[float(r[f"c{a}{b}" if f"c{a}{b}" in r else f"c{b}{a}"]) for b in "xyz"]
                     for a in "xyz"] for r in ps])
    sigmas = np.array([[records[r["id"]][f"sigma_{k}_m"] for k in "rac"] for r in ps])
    np.testing.assert_allclose(np.sqrt(np.linalg.eigvalsh(cov)), np.sort(sigmas, axis=1),
                               rtol=1e-3)
    look = line_of_sight(Scatterers(("a",), np.zeros((1, 3)), np.eye(3)[None]), 23.0, 193.0)[0]
    np.testing.assert_allclose(make_street.toward_sensor(), -look, atol=1e-9)
    range_sigma = np.sqrt(np.einsum("i,nij,j->n", look, cov, look))
    np.testing.assert_allclose(range_sigma, sigmas[:, 0], rtol=1e-3)
    # squared Mahalanobis distances of the noise: chi-squared with 3 degrees of freedom
    m2 = np.einsum("ni,nij,nj->n", d, np.linalg.inv(cov), d)
    assert 2.6 < m2.mean() < 3.4
    assert np.median(sigmas[:, 2]) > np.median(sigmas[:, 0]) > np.median(sigmas[:, 1])


def test_planted_ps_are_visible_to_the_oracle(written, truth, ps):
    street = written[1]
    facets = {f["facet_id"]: f for f in truth["facets"]}
    u = np.asarray(truth["ps"]["geometry"]["toward_sensor_rd_unit"])
    normals = np.array([facets[int(r["truth_facet"])]["normal"] for r in ps])
    probe = _xyz(ps, "true_") + 0.02 * normals  # the feet: just in front of their face
    assert radar_shadow.facing(normals, u).all()
    assert not radar_shadow.shadowed(street.parts, probe, u).any()
    # the oracle has work to do here: the east row shades its sidewalk
    sidewalk = next(f for f in truth["facets"] if f["part"] == "sidewalk east")
    ring = np.asarray(sidewalk["polygon"])
    samples = ring.mean(axis=0) + (ring - ring.mean(axis=0)) * 0.9
    assert radar_shadow.shadowed(street.parts, samples + [0, 0, 0.05], u).any()


def test_truth_facets_footprints_and_geojson_agree(written, truth):
    objects = truth["objects"]
    assert [f["object_id"] for f in truth["footprints"]] == list(range(len(objects)))
    for row in ("west", "east"):
        assert 8 <= sum(o["row"] == row for o in objects) <= 10
    geojson = json.loads((written[0] / "footprints.geojson").read_text())
    assert "7415" in geojson["crs"]["properties"]["name"]
    assert [f["properties"]["object_id"] for f in geojson["features"]] == \
        [f["object_id"] for f in truth["footprints"]]
    for feature, footprint in zip(geojson["features"], truth["footprints"]):
        ring = feature["geometry"]["coordinates"][0]
        assert ring[0] == ring[-1] and ring[:-1] == footprint["polygon"]
    footprints = [Polygon(f["polygon"]) for f in truth["footprints"]]
    for obj, fp in zip(objects, footprints):
        assert fp.exterior.is_ccw
        assert fp.area == pytest.approx(obj["width_m"] * obj["depth_m"], abs=1e-4)
        walls = [f for f in truth["facets"] if f["object_id"] == obj["object_id"]
                 and f["role"] == "wall"]
        for wall in walls:  # every wall stands on the footprint's outline
            assert wall["surface"] == "facade" and abs(wall["normal"][2]) < 1e-9
            xy = shapely.points(np.asarray(wall["polygon"])[:, :2])
            assert shapely.distance(fp.exterior, xy).max() < 1e-6
    # terraced: neighbours touch and never overlap; the rows 15 m apart
    for row in ("west", "east"):
        ks = [o["object_id"] for o in objects if o["row"] == row]
        for a, b in zip(ks[:-1], ks[1:]):
            assert footprints[a].distance(footprints[b]) < 1e-6
            assert footprints[a].intersection(footprints[b]).area < 1e-4  # 1 µm rounding
    west = shapely.union_all([footprints[o["object_id"]] for o in objects if o["row"] == "west"])
    east = shapely.union_all([footprints[o["object_id"]] for o in objects if o["row"] == "east"])
    assert west.distance(east) == pytest.approx(15.0, abs=1e-6)


def test_the_roofs_overhang_street_and_back_walls_by_0_4_m(truth):
    for obj, footprint in zip(truth["objects"], truth["footprints"]):
        fp = Polygon(footprint["polygon"])
        roofs = [f for f in truth["facets"] if f["object_id"] == obj["object_id"]
                 and f["surface"] == "roof"]
        # the slopes meet at the ridge (to the 1 µm rounding of the file)
        outline = shapely.union_all([_plan(f).buffer(1e-5, join_style="mitre") for f in roofs]
                                    ).buffer(-1e-5, join_style="mitre").simplify(1e-5)
        assert outline.contains(fp.buffer(-1e-4))
        corners = shapely.points(np.asarray(outline.exterior.coords))
        np.testing.assert_allclose(shapely.distance(fp, corners), 0.4, atol=1e-4)
        # beyond the street and back walls only (not over the party walls)
        assert outline.area - fp.area == pytest.approx(2 * 0.4 * obj["width_m"], abs=1e-3)
        assert outline.area == pytest.approx(Polygon(obj["roof_outline"]).area, abs=1e-3)


def test_lidar_sees_roofs_and_open_ground_only(written, truth):
    las = laspy.read(written[0] / "street_lidar.laz")
    assert las.header.parse_crs().to_epsg() == 7415
    xyz = np.column_stack([las.x, las.y, las.z])
    facet_of = np.asarray(las["truth_facet"])
    facets = truth["facets"]
    surface = np.array([facets[k]["surface"] for k in facet_of])
    assert not (surface == "facade").any()
    cls = np.asarray(las.classification)
    assert set(cls[surface == "ground"]) == {2} and set(cls[surface == "roof"]) == {6}
    assert set(cls[surface == "other"]) == {1}
    roofs = shapely.union_all([Polygon(o["roof_outline"]) for o in truth["objects"]])
    ground = surface == "ground"
    assert not shapely.contains_xy(roofs, xyz[ground, 0], xyz[ground, 1]).any()
    for k in np.unique(facet_of):  # within 4 sigma (+ 1 mm quantisation) of the facet
        on = facet_of == k
        assert _distance_to_facet(facets[k], xyz[on]).max() < 0.2 + 2e-3
    area = sum(f["area_m2"] for f in facets if f["surface"] == "roof")
    assert 11.0 <= (surface == "roof").sum() / area <= 19.0


def test_without_overhang_the_roofs_end_at_the_walls_and_the_eaves_on_them(tmp_path):
    street = make_street.build_street(overhang_m=0.0)
    make_street.write_street(street, make_street.plant_scatterers(street), tmp_path)
    truth = json.loads((tmp_path / "truth.json").read_text())
    assert truth["street"]["overhang_m"] == 0.0
    footprints = {f["object_id"]: Polygon(f["polygon"]) for f in truth["footprints"]}
    for obj in truth["objects"]:
        assert Polygon(obj["roof_outline"]).area == pytest.approx(
            footprints[obj["object_id"]].area, abs=1e-3)
    with open(tmp_path / "ps_street.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    eaves = [r for r in rows if r["truth_kind"] == "eave"]
    assert len(eaves) == make_street.PS_COUNTS["eave"]
    for row in eaves:  # on the wall's top edge, along the street
        p = _xyz([row], "true_")
        fp = footprints[int(row["truth_object"])]
        assert shapely.distance(fp.exterior, shapely.Point(p[0, :2])) < 1e-3
    with pytest.raises(ValueError, match="overhang"):
        make_street.build_street(overhang_m=-0.1)
