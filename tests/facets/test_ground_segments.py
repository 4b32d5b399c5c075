"""Ground planes searched on voxel representatives, members at full density."""

import dataclasses

import numpy as np

from pcassoc.facets.options import FacetParams
from pcassoc.facets.segments import segment_ground, segment_points, voxel_representatives


def test_voxel_representatives_are_numpys_first_occurrences():
    rng = np.random.default_rng(1)
    for n in (1, 7, 1000, 40_000):
        xyz = rng.random((n, 3)) * [25, 25, 3] + [84_000, 447_000, -2]
        if n > 10:
            xyz[: n // 3] = xyz[n - n // 3:]  # exact duplicates
        cells = np.floor(xyz / 0.5).astype(np.int64)
        _, first, inverse = np.unique(cells, axis=0, return_index=True, return_inverse=True)
        order = np.argsort(first)
        rank = np.empty(len(first), dtype=np.int64)
        rank[order] = np.arange(len(first))
        got_first, got_voxel = voxel_representatives(xyz, 0.5)
        np.testing.assert_array_equal(got_first, first[order])
        np.testing.assert_array_equal(got_voxel, rank[inverse.reshape(-1)])


def _street(rng):
    """A 25 m cell: a road at z = 0 and a pavement 0.15 m higher, 20 points per m²,
    3 cm noise."""
    xy = rng.random((12_500, 2)) * 25 + [84_000, 447_000]
    z = np.where(xy[:, 1] - 447_000 > 18, 0.15, 0.0) + rng.normal(0, 0.03, len(xy))
    return np.column_stack([xy, z])


def test_every_point_near_a_plane_joins_it_and_stays_in_its_band():
    xyz = _street(np.random.default_rng(3))
    params = FacetParams()
    segments = segment_ground(xyz, 11, params)
    members = np.concatenate([s.members for s in segments])
    assert len(np.unique(members)) == len(members)  # one plane each
    for s in segments:
        distance = np.abs(xyz[s.members] @ s.fit.normal + s.fit.offset_m)
        assert distance.max() <= params.distance_m
        assert np.all(np.diff(s.members) > 0)
    # the thinned search still takes (almost) every point, as on every point
    full = segment_ground(xyz, 11, dataclasses.replace(params, ground_voxel_m=0.0))
    full_members = sum(len(s.members) for s in full)
    assert len(members) >= 0.99 * len(xyz) and len(members) >= 0.99 * full_members
    # each plane's fit is the least-squares plane of all its members, not of the voxels'
    for s in segments:
        centred = xyz[s.members] - xyz[s.members].mean(axis=0)
        normal = np.linalg.eigh(centred.T @ centred)[1][:, 0]
        assert abs(abs(normal @ s.fit.normal) - 1) < 1e-9


def test_no_voxel_is_every_point():
    xyz = _street(np.random.default_rng(4))[:3000]
    params = dataclasses.replace(FacetParams(), ground_voxel_m=0.0)
    a, b = segment_ground(xyz, 2, params), segment_points(xyz, 2, params)
    assert [s.members.tolist() for s in a] == [s.members.tolist() for s in b]
