import numpy as np
import pytest

from pcassoc.facets.facades import RoofFacet, ScannedFacade, reconstruct_facades
from pcassoc.facets.options import WallParams
from pcassoc.facets.facades import _fit_edge_line, _Piece


def test_edge_line_estimator_is_unbiased_through_noise():
    # roof points uniform up to the true edge y = 8; horizontal noise 5 cm
    rng = np.random.default_rng(0)
    errors = []
    for _ in range(100):
        xy = rng.random((960, 2)) * [10, 8] + rng.normal(0, 0.05, (960, 2))
        roof = RoofFacet(0, np.array([0, 0, 1.0]), 0.0, np.column_stack([xy, np.zeros(960)]))
        piece = _Piece(roof, np.array([10, 7.8]), np.array([0, 7.8]), 0.0)
        e0, k, sigma = _fit_edge_line([piece], np.array([5, 7.8]), np.array([-1.0, 0]), 0.5)
        errors.append(e0 - 0.2)
    errors = np.array(errors)
    assert abs(errors.mean()) < 0.015
    assert errors.std() < 0.06
    assert sigma == pytest.approx(errors.std(), rel=0.4)


def test_flat_box_walls_reconstructed_outward_on_true_planes():
    rng = np.random.default_rng(1)
    xy = rng.random((30 * 15 * 15, 2)) * [30, 15] + [1000.0, 2000.0]
    roof = RoofFacet(3, np.array([0, 0, 1.0]), -12.0, np.column_stack([xy, np.full(len(xy), 12.0)]))
    g = rng.random((20000, 2)) * [60, 45] + [985.0, 1985.0]
    g = g[~((g[:, 0] > 1000) & (g[:, 0] < 1030) & (g[:, 1] > 2000) & (g[:, 1] < 2015))]
    ground = np.column_stack([g, np.full(len(g), 0.5)])
    walls = reconstruct_facades([roof], ground, [], WallParams())
    assert len(walls) == 4
    truth = {(1, 0): 1030.0, (-1, 0): 1000.0, (0, 1): 2015.0, (0, -1): 2000.0}
    for wall in walls:
        key = tuple(int(round(c)) for c in wall.normal[:2])
        assert key in truth
        centre = wall.polygon.mean(axis=0)
        coordinate = centre[0] if key[1] == 0 else centre[1]
        assert coordinate == pytest.approx(truth.pop(key), abs=0.1)
        assert wall.polygon[:, 2].min() == pytest.approx(0.5, abs=0.01)
        assert wall.polygon[:, 2].max() == pytest.approx(12.0, abs=0.01)
        assert len(wall.sample_xyz) > 100
        # samples on the wall plane, covariance symmetric positive definite
        assert np.abs(wall.sample_xyz @ wall.normal + wall.offset_m).max() < 1e-6
        assert np.all(np.linalg.eigvalsh(wall.sample_cov[0]) > 0)
    assert not truth


def test_scanned_facade_suppresses_reconstruction():
    rng = np.random.default_rng(2)
    xy = rng.random((4000, 2)) * [20, 15]
    roof = RoofFacet(0, np.array([0, 0, 1.0]), -10.0, np.column_stack([xy, np.full(4000, 10.0)]))
    # the wall y = 0, seen by the scan over its whole length
    seen = np.array([[0.0, 0, 0], [20, 0, 0], [20, 0, 10], [0, 0, 10]])
    scanned = [ScannedFacade(0, np.array([0, -1.0, 0]), 0.0, seen)]
    ground = np.column_stack([rng.random((5000, 2)) * [40, 35] - [10, 10], np.zeros(5000)])
    ground = ground[~((ground[:, 0] > 0) & (ground[:, 0] < 20) & (ground[:, 1] > 0)
                      & (ground[:, 1] < 15))]
    walls = reconstruct_facades([roof], ground, scanned)
    assert len(walls) == 3
    assert not any(w.normal[1] < -0.9 for w in walls)
    # a patch covering a quarter of that wall does not replace the reconstruction
    patch = [ScannedFacade(0, np.array([0, -1.0, 0]), 0.0, seen * [0.25, 1, 1])]
    walls = reconstruct_facades([roof], ground, patch)
    assert len(walls) == 4


def _flat_roof(rng, x0, y0, x1, y1, z, object_id=0, density=15.0):
    n = int((x1 - x0) * (y1 - y0) * density)
    xyz = np.column_stack([rng.uniform(x0, x1, n), rng.uniform(y0, y1, n), np.full(n, z)])
    return RoofFacet(object_id, np.array([0, 0, 1.0]), -z, xyz)


def _ground(rng, x0, y0, x1, y1, z, density=5.0):
    n = int((x1 - x0) * (y1 - y0) * density)
    return np.column_stack([rng.uniform(x0, x1, n), rng.uniform(y0, y1, n), np.full(n, z)])


def test_walls_depend_only_on_ground_within_the_context_radius():
    # ground only in a strip 6 m to 10 m south of the box: the south, east and west walls
    # are footed there (the search radius widens from 4 m up to 16 m); north of the box
    # there is no ground within 16 m, so no wall
    rng = np.random.default_rng(3)
    roof = _flat_roof(rng, 0, 0, 20, 10, 10.0)
    strip = _ground(rng, -30, -10, 50, -6, 1.0)
    walls = reconstruct_facades([roof], strip, [])
    assert len(walls) == 3 and not any(w.normal[1] > 0.9 for w in walls)
    assert all(w.polygon[:, 2].min() == pytest.approx(1.0) for w in walls)
    # ground beyond the context radius changes nothing (it once set the scene-wide
    # fallback height of every edge without ground nearby)
    assert WallParams().context_radius_m == pytest.approx(16.75)
    far = np.vstack([strip, _ground(rng, 0, 40, 20, 60, 5.0)])
    again = reconstruct_facades([roof], far, [])
    assert len(again) == len(walls)
    for a, b in zip(again, walls):
        np.testing.assert_array_equal(a.polygon, b.polygon)
        np.testing.assert_array_equal(a.sample_cov, b.sample_cov)


def test_other_buildings_count_through_their_raw_points():
    # a 20 m high block beside a 10 m high one, 0.3 m apart (two objects); only the high
    # block's roof is passed: the low one is seen through the building points
    rng = np.random.default_rng(4)
    high = _flat_roof(rng, 0, 0, 10, 10, 20.0, object_id=0)
    low = _flat_roof(rng, 10.3, 0, 20.3, 10, 10.0, object_id=1)
    ground = _ground(rng, -20, -20, 40, 30, 0.0)
    ground = ground[~((ground[:, 0] > -0.5) & (ground[:, 0] < 21.5) & (ground[:, 1] > -0.5)
                      & (ground[:, 1] < 10.5))]
    building_xyz = np.vstack([high.xyz, low.xyz])
    building_object = np.repeat([0, 1], [len(high.xyz), len(low.xyz)])
    walls = reconstruct_facades([high], ground, [], building_xyz=building_xyz,
                                building_object=building_object)
    east = [w for w in walls if w.normal[0] > 0.9]
    assert len(walls) == 4 and len(east) == 1
    assert east[0].polygon[:, 2].min() == pytest.approx(10.0)  # down to the low roof
    others = [w for w in walls if w.normal[0] <= 0.9]
    assert all(w.polygon[:, 2].min() == pytest.approx(0.0) for w in others)
    # the high block's own points are not a lower surface for itself
    walls = reconstruct_facades([high], ground, [], building_xyz=high.xyz,
                                building_object=np.zeros(len(high.xyz), np.int64))
    assert all(w.polygon[:, 2].min() == pytest.approx(0.0) for w in walls)


def test_grouped_medians_are_numpys_medians():
    from pcassoc.facets.roof_surroundings import medians as _medians

    rng = np.random.default_rng(3)
    owner = rng.integers(0, 60, 500)
    values = np.round(rng.normal(size=500), 1)  # ties, odd and even counts
    median, counts = _medians(owner, values, 64)  # owners 60..63: none
    np.testing.assert_array_equal(counts, np.bincount(owner, minlength=64))
    expected = [np.median(values[owner == k]) if (owner == k).any() else np.nan
                for k in range(64)]
    np.testing.assert_array_equal(median, expected)


def test_ground_height_widens_its_radius_only_where_nothing_is_found():
    """Each probe: the median ground height within 4 m, else 8 m, else 16 m, else NaN."""
    from scipy.spatial import cKDTree

    from pcassoc.facets.plan_grid import plan_grid
    from pcassoc.facets.roof_surroundings import Surroundings as _Surroundings
    from pcassoc.facets.roof_surroundings import ground_heights as _ground_heights

    rng = np.random.default_rng(8)
    ground = np.column_stack([rng.random((300, 2)) * 10, rng.normal(0.0, 0.2, 300)])
    probes = np.array([[5.0, 5.0], [16.0, 5.0], [22.0, 5.0], [60.0, 60.0], [-3.0, 12.0]])
    tree = cKDTree(ground[:, :2])
    around = _Surroundings(tree, np.zeros(0, int), np.zeros(0, int), np.zeros(0), None,
                           np.zeros(0, int), np.zeros(0), plan_grid(ground, 2.0))
    params = WallParams()
    expected = []
    for probe in probes:
        found = [tree.query_ball_point(probe, r) for r in (4.0, 8.0, 16.0)]
        hits = next((h for h in found if h), [])
        expected.append(np.median(ground[hits, 2]) if hits else np.nan)
    heights = _ground_heights(around, probes, params)
    np.testing.assert_array_equal(heights, expected)
    assert np.isnan(heights[3]) and np.isfinite(heights[:3]).all()
