"""Tests of the synthetic scene generator samples/make_delft.py (planted truth)."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import laspy
import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon

import make_delft

SAMPLE_DIR = Path(__file__).resolve().parents[1] / "samples" / "delft"


@pytest.fixture(scope="module")
def scene() -> make_delft.Scene:
    return make_delft.build_scene()


def _in_plane_basis(normal: np.ndarray) -> np.ndarray:
    """(2, 3) orthonormal in-plane axes, computed here independently of the generator."""
    u = np.cross([0.0, 0.0, 1.0], normal)
    u = np.array([1.0, 0.0, 0.0]) if np.linalg.norm(u) < 1e-9 else u / np.linalg.norm(u)
    return np.stack([u, np.cross(normal, u)])


def _polygon_2d(facet: dict, basis: np.ndarray) -> Polygon:
    return Polygon(np.asarray(facet["polygon"]) @ basis.T,
                   [np.asarray(h) @ basis.T for h in facet["holes"]])


def _points_of(scene: make_delft.Scene, facet_id: int) -> np.ndarray:
    return scene.xyz[scene.truth_facet == facet_id]


def test_same_seed_gives_identical_scene(scene):
    again = make_delft.build_scene(make_delft.DEFAULT_SEED)
    np.testing.assert_array_equal(again.xyz, scene.xyz)
    np.testing.assert_array_equal(again.classification, scene.classification)
    np.testing.assert_array_equal(again.truth_facet, scene.truth_facet)
    assert again.truth == scene.truth


def test_other_seed_gives_other_points(scene):
    other = make_delft.build_scene(seed=1)
    assert other.truth["seed"] == 1
    assert len(other.xyz) != len(scene.xyz) or not np.array_equal(other.xyz, scene.xyz)


def test_scene_contents(scene):
    truth = scene.truth
    assert truth["crs"] == "EPSG:7415"
    assert Counter(o["kind"] for o in truth["objects"]) == {"church": 1, "house": 6, "block": 1}
    assert Counter(f["surface"] for f in truth["facets"]) == {"ground": 1, "roof": 19, "facade": 37}
    church = [f for f in truth["facets"] if f["object_id"] == 0]
    by_part = Counter((f["part"], f["surface"]) for f in church)
    # nave: 2 long walls, east gable, west gable split in two by the tower; 2 roof planes
    assert by_part == {("nave", "facade"): 5, ("nave", "roof"): 2,
                       ("tower", "facade"): 4, ("tower", "roof"): 4}
    # The tower wall facing into the nave keeps only its part above the nave roof.
    into_nave = [f for f in church if f["part"] == "tower" and f["normal"][0] > 0.99]
    assert len(into_nave) == 1
    assert min(p[2] for p in into_nave[0]["polygon"]) > 14.0
    x0, y0, x1, y1 = truth["bounds_m"]
    assert (x1 - x0, y1 - y0) == (160.0, 160.0)
    assert np.all((scene.xyz[:, 0] >= x0 - 1) & (scene.xyz[:, 0] <= x1 + 1))
    ground_z = scene.xyz[scene.classification == 2, 2]
    sigma = truth["facets"][0]["noise_sigma_m"]
    assert 0.3 - 4 * sigma <= ground_z.min() < 0.35 and 0.75 < ground_z.max() <= 0.8 + 4 * sigma
    assert set(np.unique(scene.classification)) == {1, 2, 5, 6}


def test_truth_ids_and_counts_are_consistent(scene):
    facets, objects = scene.truth["facets"], scene.truth["objects"]
    assert [f["facet_id"] for f in facets] == list(range(len(facets)))
    assert [o["object_id"] for o in objects] == list(range(len(objects)))
    assert {f["object_id"] for f in facets} == set(range(len(objects))) | {-1}
    counts = np.bincount(scene.truth_facet[scene.truth_facet >= 0], minlength=len(facets))
    assert [f["n_points"] for f in facets] == counts.tolist()
    assert scene.truth_facet.min() == -1 and scene.truth_facet.dtype == np.int32
    surface = np.array([f["surface"] for f in facets])[np.maximum(scene.truth_facet, 0)]
    on_facet = scene.truth_facet >= 0
    np.testing.assert_array_equal(scene.classification[on_facet] == 2,
                                  surface[on_facet] == "ground")
    assert set(np.unique(scene.classification[on_facet & (surface != "ground")])) == {6}
    assert set(np.unique(scene.classification[~on_facet])) == {1, 5}
    assert json.loads(json.dumps(scene.truth)) == scene.truth


def test_facet_geometry(scene):
    parts = {(o["object_id"], p["name"]): Polygon(p["footprint"])
             for o in scene.truth["objects"] for p in o["parts"]}
    for f in scene.truth["facets"]:
        n = np.asarray(f["normal"])
        assert np.linalg.norm(n) == pytest.approx(1.0, abs=1e-12)
        vertices = np.asarray(f["polygon"] + [p for h in f["holes"] for p in h])
        assert np.abs(vertices @ n + f["offset_m"]).max() < 1e-5
        assert f["area_m2"] >= 10.0
        assert _polygon_2d(f, _in_plane_basis(n)).area == pytest.approx(f["area_m2"], rel=1e-5)
        if f["surface"] == "facade":
            assert n[2] == 0.0
            centroid_xy = np.asarray(f["polygon"])[:, :2].mean(axis=0)
            footprint_centroid = np.asarray(parts[f["object_id"], f["part"]].centroid.coords[0])
            assert (centroid_xy - footprint_centroid) @ n[:2] > 0, f["facet_id"]
        else:
            assert n[2] > 0.25


def test_points_lie_on_their_facet_within_4_sigma(scene):
    for f in scene.truth["facets"]:
        pts = _points_of(scene, f["facet_id"])
        if len(pts) == 0:
            continue
        n, sigma = np.asarray(f["normal"]), f["noise_sigma_m"]
        assert 0.05 <= sigma <= 0.10
        distance = pts @ n + f["offset_m"]
        assert np.abs(distance).max() <= 4 * sigma + 1e-9, f["facet_id"]
        if len(pts) >= 300:
            assert distance.std() == pytest.approx(sigma, rel=0.15), f["facet_id"]
            assert abs(distance.mean()) < 0.3 * sigma


def test_points_lie_within_their_facet_polygon(scene):
    for f in scene.truth["facets"]:
        pts = _points_of(scene, f["facet_id"])
        if len(pts) == 0:
            continue
        basis = _in_plane_basis(np.asarray(f["normal"]))
        poly = _polygon_2d(f, basis)
        uv = pts @ basis.T
        outside = ~shapely.contains_xy(poly, uv[:, 0], uv[:, 1])
        # in-plane noise: 0.3 sigma per axis, truncated at 4 sigma
        limit = 4 * 0.3 * np.sqrt(2) * f["noise_sigma_m"] + 1e-6
        assert np.all(shapely.distance(poly, shapely.points(uv[outside])) <= limit)


def test_roof_and_ground_densities_within_10_to_20(scene):
    for f in scene.truth["facets"]:
        if f["surface"] != "facade":
            assert 10.0 <= f["n_points"] / f["area_m2"] <= 20.0, f["facet_id"]
            assert 10.0 <= f["point_density_per_m2"] <= 20.0


def test_facades_are_sparse_some_empty_some_dense(scene):
    facades = [f for f in scene.truth["facets"] if f["surface"] == "facade"]
    assert {f["point_density_per_m2"] for f in facades} <= set(make_delft.FACADE_DENSITIES_PER_M2)
    realised = np.array([f["n_points"] / f["area_m2"] for f in facades])
    assert (realised == 0).any()
    assert (realised <= 0.6).sum() >= 3
    assert (realised >= 2.0 * 0.8).sum() >= 3
    assert realised.max() < 8.0


def test_no_ground_points_under_buildings(scene):
    footprints = shapely.union_all([Polygon(o["footprint"]) for o in scene.truth["objects"]])
    for cls in (1, 2, 5):
        xy = scene.xyz[scene.classification == cls, :2]
        assert not shapely.contains_xy(footprints, xy[:, 0], xy[:, 1]).any(), cls


def test_points_only_on_exterior_surfaces(scene):
    # Nothing lies deeper inside any building part than the noise allows (4 sigma along
    # the normal plus in-plane noise): no nave roof inside the tower, no hidden walls.
    for building in scene.buildings:
        for part in building.parts:
            assert not part.contains(scene.xyz, margin_m=0.6).any(), (building.name, part.name)


def test_points_are_in_scan_line_order(scene):
    row = np.floor((scene.xyz[:, 1] - scene.truth["bounds_m"][1]) / make_delft.SCAN_LINE_SPACING_M)
    assert np.all(np.diff(row) >= 0)


def test_urban_tile_small():
    tile = make_delft.urban_tile(size_m=100.0)
    again = make_delft.urban_tile(size_m=100.0)
    np.testing.assert_array_equal(tile.xyz, again.xyz)
    assert len(tile.xyz) > 100_000
    assert {2, 6} <= set(np.unique(tile.classification))
    on_facet = tile.truth_facet[tile.truth_facet >= 0]
    counts = np.bincount(on_facet, minlength=len(tile.truth["facets"]))
    assert [f["n_points"] for f in tile.truth["facets"]] == counts.tolist()
    for f in tile.truth["facets"]:
        if f["surface"] != "facade":
            assert 0.8 * 15.0 <= f["n_points"] / f["area_m2"] <= 1.2 * 15.0, f["facet_id"]
    assert 12.0 < len(tile.xyz) / 100.0**2 < 25.0


def test_urban_tile_buildings_are_detached():
    tile = make_delft.urban_tile(size_m=200.0, seed=3)
    footprints = [Polygon(o["footprint"]) for o in tile.truth["objects"]]
    assert len(footprints) > 20
    tree = shapely.STRtree(footprints)
    pairs = tree.query(footprints, predicate="intersects")
    assert np.all(pairs[0] == pairs[1])


@pytest.mark.parametrize("kwargs", [{"size_m": 0.0}, {"size_m": -5.0}, {"density_per_m2": 0.0}])
def test_urban_tile_rejects_bad_arguments(kwargs):
    with pytest.raises(ValueError, match="must be > 0"):
        make_delft.urban_tile(**kwargs)


def test_written_files_read_back(scene, tmp_path):
    paths = make_delft.write_scene(scene, tmp_path / "a")
    las = laspy.read(paths.lidar)
    assert las.header.parse_crs().to_epsg() == 7415
    np.testing.assert_array_equal(las.header.scales, [0.001] * 3)
    xyz = np.column_stack([las.x, las.y, las.z])
    assert np.abs(xyz - scene.xyz).max() <= 0.0005 + 1e-9
    np.testing.assert_array_equal(np.asarray(las.classification), scene.classification)
    np.testing.assert_array_equal(np.asarray(las[make_delft.TRUTH_DIMENSION]), scene.truth_facet)
    assert json.loads(paths.truth.read_text()) == scene.truth
    again = make_delft.write_scene(scene, tmp_path / "b")
    assert again.lidar.read_bytes() == paths.lidar.read_bytes()
    assert paths.lidar.stat().st_size < 4e6


def test_cli_writes_the_scene(tmp_path, capsys):
    assert make_delft.main([str(tmp_path), "--seed", "7"]) == 0
    assert "points" in capsys.readouterr().out
    assert json.loads((tmp_path / "truth.json").read_text())["seed"] == 7
    assert (tmp_path / "delft_lidar.laz").is_file()


def test_committed_sample_is_up_to_date(scene):
    lidar, truth = SAMPLE_DIR / "delft_lidar.laz", SAMPLE_DIR / "truth.json"
    if not lidar.exists():
        pytest.skip(f"{lidar} not generated yet (python samples/make_delft.py samples/delft)")
    stored = make_delft.read_scene(lidar, truth)
    assert stored.truth == scene.truth
    assert np.abs(stored.xyz - scene.xyz).max() <= 0.0005 + 1e-9
    np.testing.assert_array_equal(stored.truth_facet, scene.truth_facet)


@pytest.mark.slow
def test_urban_tile_one_square_kilometre():
    tile = make_delft.urban_tile(size_m=1000.0, density_per_m2=15.0)
    assert 14e6 < len(tile.xyz) < 25e6
    assert len(tile.truth["objects"]) > 1000


def test_radar_shadow_matches_the_shadow_length_of_a_box():
    """The generators' visibility oracle against the shadow of a flat block on flat
    ground, from trigonometry: a block h high casts a shadow h / tan(elevation) long on
    the side away from the sensor, and nothing on the sensor's side."""
    import radar_shadow

    ground = make_delft.GroundPlane((0.0, 0.0), 0.0, 0.0, 0.0)
    height_m, half_m = 10.0, 5.0
    block = make_delft.flat_block("b", (0.0, 0.0), 2 * half_m, 2 * half_m, height_m, 0.0, 0.0,
                                  ground)
    elevation = np.radians(60.0)
    u = np.array([np.cos(elevation), 0.0, np.sin(elevation)])  # sensor to the east
    shadow_m = height_m / np.tan(elevation)
    behind = -half_m - np.array([0.1, shadow_m - 0.1, shadow_m + 0.1, 20.0])
    front = half_m + np.array([0.1, 5.0])
    xyz = np.column_stack([np.r_[behind, front], np.zeros(6), np.zeros(6)])
    assert radar_shadow.shadowed([block], xyz, u).tolist() == [True, True, False, False,
                                                               False, False]
    # on the block's own walls: the one facing the sensor is seen, the far one is not
    walls = np.array([[half_m, 0.0, 5.0], [-half_m, 0.0, 5.0]])
    assert radar_shadow.shadowed([block], walls, u).tolist() == [False, True]
    assert radar_shadow.facing(np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0]]),
                               u).tolist() == [True, False, False]
