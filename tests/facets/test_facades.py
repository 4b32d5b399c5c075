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
