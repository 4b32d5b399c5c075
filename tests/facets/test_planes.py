import numpy as np
import pytest

from pcassoc.facets.planes import fit_plane, plane_basis, segment_planes


def test_fit_plane_recovers_plane_and_sign_convention():
    rng = np.random.default_rng(1)
    uv = rng.random((500, 2)) * 10
    normal = np.array([0.3, -0.2, 0.9])
    normal /= np.linalg.norm(normal)
    basis = plane_basis(normal)
    xyz = uv @ basis + 5 * normal + [84000, 447000, 0]
    fit = fit_plane(xyz)
    assert fit.normal[2] > 0
    np.testing.assert_allclose(fit.normal, normal, atol=1e-9)
    assert fit.normal @ xyz[0] + fit.offset_m == pytest.approx(0, abs=1e-6)
    assert fit.rmse_m < 1e-6


def test_plane_basis_is_orthonormal_and_horizontal_for_walls():
    for normal in ([0, 0, 1.0], [1.0, 0, 0], [0.6, 0.8, 0]):
        n = np.array(normal)
        b = np.vstack([plane_basis(n), n])
        np.testing.assert_allclose(b @ b.T, np.eye(3), atol=1e-12)
    assert plane_basis(np.array([0.6, 0.8, 0]))[0, 2] == pytest.approx(0)


def _gable(seed):
    rng = np.random.default_rng(seed)
    x, y = rng.random(3000) * 8, rng.random(3000) * 10
    z = 10 - np.abs(x - 4) + rng.normal(0, 0.05, 3000)
    return np.column_stack([x, y, z])


def test_segment_planes_splits_a_gable_roof_deterministically():
    xyz = _gable(2)
    first = segment_planes(xyz, distance_m=0.2, min_points=30, seed=7)
    again = segment_planes(xyz, distance_m=0.2, min_points=30, seed=7)
    assert len(first) == 2
    for (m1, f1), (m2, f2) in zip(first, again):
        np.testing.assert_array_equal(m1, m2)
        np.testing.assert_array_equal(f1.normal, f2.normal)
    normals = sorted(tuple(np.round(f.normal, 2)) for _, f in first)
    s = np.sqrt(0.5)
    np.testing.assert_allclose(normals, [(-s, 0, s), (s, 0, s)], atol=0.02)
    # each side keeps almost all of its points
    assert sum(len(m) for m, _ in first) > 0.97 * len(xyz)


def test_coplanar_but_disjoint_roofs_are_separate_segments():
    rng = np.random.default_rng(3)
    a = np.column_stack([rng.random((800, 2)) * 8, np.full(800, 12.0)])
    b = a + [20.0, 0, 0]
    segments = segment_planes(np.vstack([a, b]), distance_m=0.2, min_points=30)
    assert len(segments) == 2
