"""Candidates from points and facets: the area each point on no facet stands for."""

import numpy as np

from pcassoc.association import candidates as candidates_module
from pcassoc.association import candidates_from
from pcassoc.types import Points


def counted_area(all_xy, free_xy):
    """9 m² over the LiDAR's points in the 3 × 3 one-metre cells around each free point,
    counted point by point."""
    cells = np.floor(all_xy).astype(int)
    out = []
    for x, y in np.floor(free_xy).astype(int):
        near = (np.abs(cells[:, 0] - x) <= 1) & (np.abs(cells[:, 1] - y) <= 1)
        out.append(9.0 / max(int(near.sum()), 1))
    return np.array(out)


def test_free_points_stand_for_the_cells_around_them_over_their_count():
    # the same areas as counted point by point
    rng = np.random.default_rng(3)
    xyz = np.column_stack([rng.uniform(85000, 85012, (400, 2)), rng.uniform(0, 3, 400)])
    xyz[:150, :2] = rng.uniform(85003, 85005, (150, 2))  # a dense clump
    xyz[-3:, :2] = [[85030.5, 85001.5], [85040.5, 85020.5], [85041.2, 85020.9]]  # lone ones
    classes = np.where(rng.random(400) < 0.5, 2, 1).astype(np.uint8)
    points = Points(xyz, classes, np.full(400, 0.1), np.zeros(400, np.int32))
    candidates = candidates_from(points)
    assert np.array_equal(candidates.area_m2, counted_area(xyz[:, :2], xyz[:, :2]))
    assert candidates.area_m2.min() < 0.5 < 4.0 < candidates.area_m2.max()


def test_free_point_areas_leave_out_other_rows_and_take_one_metre_for_a_nan():
    xyz = np.array([[0.5, 0.5, 0.0], [0.7, 0.2, 0.0], [1.5, 0.5, 0.0], [1.6, 0.5, 0.0]])
    own = np.array([True, True, False, True])  # row 2 sampled on a wall: not counted
    area = candidates_module._free_point_area_m2(xyz, own, xyz[[0, 3], :2])
    assert area.tolist() == [3.0, 3.0]
    xyz[1, 0] = np.nan
    area = candidates_module._free_point_area_m2(xyz, own, np.array([[0.5, 0.5], [np.nan, 0]]))
    assert area.tolist() == [4.5, 1.0]


def test_free_point_areas_over_a_regional_extent_from_the_occupied_cells():
    # two clumps 12 km apart in both axes: a dense grid of 1 m cells would be 1.4e8 cells
    rng = np.random.default_rng(4)
    xyz = np.column_stack([rng.uniform(0, 6, (300, 2)), np.zeros(300)])
    xyz[150:, :2] += 12_000.0
    own = np.ones(300, dtype=bool)
    area = candidates_module._free_point_area_m2(xyz, own, xyz[::10, :2])
    np.testing.assert_array_equal(area, counted_area(xyz[:, :2], xyz[::10, :2]))
