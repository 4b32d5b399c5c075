"""pcassoc.association.curbs: steps found in a generated ground, their foot on the low side."""

from __future__ import annotations

import numpy as np

from pcassoc.association.curbs import DEFAULT_CURB_BAND_M, ground_steps, mark_curbs
from pcassoc.constants import Surface
from pcassoc.types import Candidates


def street_ground(seed=7, step_m=0.12, density=20.0, noise_m=0.03, bump=True):
    """A 30 m × 16 m ground: road (y < 8) and a sidewalk step_m higher (y ≥ 8), the road
    rising 3 % along x (a gentle slope, not a step), a 1 m × 1 m bump of 0.15 m on the
    road, points at ``density`` per m² with Gaussian height noise."""
    rng = np.random.default_rng(seed)
    n = int(30 * 16 * density)
    xy = rng.uniform([0.0, 0.0], [30.0, 16.0], size=(n, 2))
    z = 0.03 * xy[:, 0] + np.where(xy[:, 1] >= 8.0, step_m, 0.0)
    if bump:
        z += np.where((np.abs(xy[:, 0] - 10.0) < 0.5) & (np.abs(xy[:, 1] - 4.0) < 0.5),
                      0.15, 0.0)
    z += rng.normal(0.0, noise_m, n)
    return np.column_stack([xy, z])


def candidates(xyz):
    n = len(xyz)
    cov6 = np.tile([0.01, 0, 0, 0.01, 0, 0.01], (n, 1)).astype(float)
    return Candidates(xyz, cov6, np.zeros(n, np.int64), np.full(n, -1, np.int64),
                      np.full(n, Surface.GROUND, np.uint8), np.arange(n), area_m2=np.full(n, 0.1))


def test_the_curb_is_found_along_its_line_and_nothing_else():
    steps = ground_steps(street_ground())
    assert len(steps) >= 5  # 30 m in pieces of 3 m
    # on the step line y = 8, along x, the low side toward the road (−y)
    np.testing.assert_allclose(steps.centre[:, 1], 8.0, atol=0.15)
    assert np.all(np.abs(steps.along[:, 0]) > 0.99)
    assert np.all(steps.low[:, 1] < -0.99)
    assert steps.half_length_m.sum() * 2 > 24.0


def test_the_low_side_follows_the_ground_whichever_way_the_step_faces():
    xyz = street_ground()
    xyz[:, 1] = 16.0 - xyz[:, 1]  # the sidewalk now at y ≤ 8, the road above
    steps = ground_steps(xyz)
    assert len(steps) >= 5 and np.all(steps.low[:, 1] > 0.99)


def test_flat_ground_a_gentle_slope_and_a_bump_have_no_step():
    assert len(ground_steps(street_ground(step_m=0.0))) == 0


def test_the_road_at_the_curb_s_foot_becomes_curb_and_stays_the_street_s():
    xyz = street_ground()
    marked = mark_curbs(candidates(xyz))
    curb = marked.surface == Surface.CURB
    y = xyz[:, 1]
    foot = (y < 8.0) & (y > 8.0 - DEFAULT_CURB_BAND_M)
    away = (y < 7.0) | (y > 8.3)
    assert curb[foot].mean() > 0.8      # most of the strip (the step's ends aside)
    assert not curb[away].any()         # not the sidewalk, not the rest of the road
    assert np.all(marked.object_id[curb] == -1)
    # the candidates are the same rows, only relabelled
    np.testing.assert_array_equal(marked.xyz, xyz)


def test_the_planes_do_not_depend_on_the_squares_they_are_fitted_in(monkeypatch):
    """Squares of 7 m instead of 100 m (a halo of one plane radius): the same gradients."""
    import pcassoc.association.curbs as curbs

    xyz = street_ground()
    whole = curbs._local_slopes(xyz)
    monkeypatch.setattr(curbs, "_CHUNK_M", 7.0)
    np.testing.assert_allclose(curbs._local_slopes(xyz), whole, rtol=1e-9, atol=1e-12)
