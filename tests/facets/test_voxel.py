import numpy as np
import pytest

from pcassoc.errors import InputError
from pcassoc.facets.voxel import voxel_downsample
from pcassoc.types import Points


def _points(xyz, classes):
    n = len(xyz)
    return Points(np.asarray(xyz, float), np.asarray(classes, np.uint8), np.full(n, 0.1),
                  np.zeros(n, np.int32))


def test_voxel_means_per_cell_and_class():
    p = _points([[0.01, 0, 0], [0.03, 0, 0], [0.02, 0, 0], [5, 5, 5]], [6, 6, 2, 2])
    q = voxel_downsample(p, 0.25)
    assert len(q) == 3
    # building points merged to their mean; the ground point in the same voxel kept apart
    roof = q.xyz[q.classification == 6]
    assert roof.shape == (1, 3) and roof[0, 0] == pytest.approx(0.02)
    assert sorted(q.classification.tolist()) == [2, 2, 6]


def test_voxel_off_and_bad_size():
    p = _points([[0, 0, 0], [0.01, 0, 0]], [2, 2])
    assert voxel_downsample(p, 0.0) is p
    with pytest.raises(InputError, match="voxel size"):
        voxel_downsample(p, -1.0)


def test_voxel_deterministic_and_order_independent():
    rng = np.random.default_rng(5)
    xyz = rng.random((5000, 3)) * 10 + [84000, 447000, 0]
    cls = rng.integers(1, 7, 5000)
    a = voxel_downsample(_points(xyz, cls), 0.5)
    perm = rng.permutation(5000)
    b = voxel_downsample(_points(xyz[perm], cls[perm]), 0.5)
    np.testing.assert_allclose(a.xyz, b.xyz, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(a.classification, b.classification)


def test_voxels_are_anchored_at_the_crs_origin():
    """A crop gives bit-identical voxels to the whole cloud wherever it holds all of a
    voxel's points: the grid does not move with the cloud's extent."""
    rng = np.random.default_rng(7)
    xyz = rng.random((20000, 3)) * [40, 40, 5] + [84000.13, 447000.37, 1.1]
    cls = rng.choice([2, 6], 20000)
    whole = voxel_downsample(_points(xyz, cls), 0.5)
    # a crop on voxel boundaries, far from the whole's minimum corner
    inside = (xyz[:, 0] >= 84020.0) & (xyz[:, 1] >= 447010.5)
    crop = voxel_downsample(_points(xyz[inside], cls[inside]), 0.5)
    kept = (whole.xyz[:, 0] >= 84020.0) & (whole.xyz[:, 1] >= 447010.5)
    np.testing.assert_array_equal(crop.xyz, whole.xyz[kept])
    np.testing.assert_array_equal(crop.classification, whole.classification[kept])


def test_voxel_extent_too_large_is_a_clear_error():
    p = _points([[0, 0, 0], [70000.0, 0, 0]], [2, 2])
    with pytest.raises(InputError, match="more than 262144 voxels"):
        voxel_downsample(p, 0.25)
