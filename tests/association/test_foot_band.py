"""The pairs of points and wall-foot segments within a band, against every point tested
against every segment."""

import numpy as np
import pytest

from pcassoc.association import foot_band
from pcassoc.facets import plan_grid


def pairs_by_brute_force(xyz, segments, outward, band_m):
    """Every (point, segment) within the band (horizontally within ``band_m`` of the
    segment, on its outward side with 0.1 band of slack, within ``band_m`` of its height
    there), every point against every segment, sorted by point then segment."""
    found = []
    for s, (a, b) in enumerate(segments):
        ab = b[:2] - a[:2]
        t = np.clip((xyz[:, :2] - a[:2]) @ ab / (ab @ ab), 0.0, 1.0)
        on = a + t[:, None] * (b - a)
        offset = xyz[:, :2] - on[:, :2]
        near = ((np.hypot(offset[:, 0], offset[:, 1]) <= band_m)
                & (offset @ outward[s] >= -0.1 * band_m) & (np.abs(xyz[:, 2] - on[:, 2]) <= band_m))
        found += [(int(k), s) for k in np.flatnonzero(near)]
    return sorted(found)


@pytest.mark.parametrize("max_cells", [1 << 24, 64, 4])
def test_the_pairs_near_the_feet_are_every_pair_within_the_band(monkeypatch, max_cells):
    # a few walls' feet over points scattered around them (most far from every foot), on
    # a grid of band-wide cells, of coarser ones, and of a few; sloping feet
    monkeypatch.setattr(plan_grid, "MAX_CELLS", max_cells)
    rng = np.random.default_rng(7)
    start = rng.uniform(0, 60, (12, 2))
    end = start + rng.uniform(-8, 8, (12, 2))
    height = rng.uniform(0, 0.3, (12, 1))
    segments = np.stack([np.hstack([start, height]),
                         np.hstack([end, height + rng.uniform(-0.3, 0.3, (12, 1))])], axis=1)
    along = (end - start) / np.hypot(*(end - start).T)[:, None]
    outward = np.stack([along[:, 1], -along[:, 0]], axis=1)
    xyz = np.column_stack([rng.uniform(-5, 70, (40000, 2)), rng.uniform(-0.5, 1.0, 40000)])
    rows = np.flatnonzero(rng.random(40000) < 0.8)  # the search looks at these rows only
    band = 0.8
    candidate, segment, distance = foot_band.pairs_in_band(xyz, rows, segments, outward,
                                                           band)
    expected = pairs_by_brute_force(xyz[rows], segments, outward, band)
    assert len(expected) > 200
    assert list(zip(candidate.tolist(), segment.tolist())) == [(int(rows[k]), s)
                                                              for k, s in expected]
    a, b = segments[segment, 0, :2], segments[segment, 1, :2]
    t = np.clip(np.einsum("ki,ki->k", xyz[candidate, :2] - a, b - a)
                / np.einsum("ki,ki->k", b - a, b - a), 0, 1)
    assert np.allclose(distance, np.hypot(*(xyz[candidate, :2] - a - t[:, None] * (b - a)).T))


def test_the_distances_are_the_definitions_and_bad_rows_have_no_pair():
    rng = np.random.default_rng(8)
    segments = np.array([[[0.0, 0.0, 0.0], [10.0, 0.0, 0.2]], [[3.0, 3.0, 0.0], [3.0, 3.0, 1.0]],
                         [[0.0, 5.0, np.nan], [4.0, 5.0, 0.0]]])  # sloping, vertical, NaN
    outward = np.array([[0.0, -1.0], [1.0, 0.0], [0.0, -1.0]])
    xyz = np.column_stack([rng.uniform(-1, 11, (5000, 2)), rng.uniform(-0.5, 0.7, 5000)])
    xyz[:5000:7, 1] = -rng.uniform(0, 1, 715)  # many in front of the first
    xyz[3] = [3.0, 3.0, 0.5]
    xyz[4, 0] = np.nan
    candidate, segment, distance = foot_band.pairs_in_band(xyz, np.arange(5000), segments,
                                                           outward, 0.6)
    assert set(segment.tolist()) == {0}  # none at a foot of no length or of a NaN height
    assert 4 not in candidate
    everyone = np.arange(5000)
    near, horizontal = foot_band.near_segment(xyz, *np.repeat(segments[:1], 5000, axis=0)
                                              .transpose(1, 0, 2), np.repeat(outward[:1], 5000, 0),
                                              0.6)
    assert candidate.tolist() == everyone[near].tolist()
    assert distance.tobytes() == horizontal[near].tobytes()  # bit for bit
