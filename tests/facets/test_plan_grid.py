"""Ball medians from the plan-view grid against scipy's k-d tree and np.median."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from pcassoc.facets import plan_grid as plan_grid_module
from pcassoc.facets.plan_grid import ball_medians, plan_grid


def _reference(xyz, probes, radius):
    tree = cKDTree(xyz[:, :2])
    hits = tree.query_ball_point(probes, radius)
    median = np.array([np.median(xyz[h, 2]) if h else np.nan for h in hits])
    return median, np.array([len(h) for h in hits])


@pytest.mark.parametrize("cell_m, max_cells", [(0.7, 1 << 24), (2.0, 1 << 24), (50.0, 1 << 24),
                                              (0.7, 40)])
def test_ball_medians_are_the_trees_and_numpys(cell_m, max_cells, monkeypatch):
    # on grids of several cell sizes, and on one whose cells had to grow
    rng = np.random.default_rng(5)
    xyz = np.column_stack([rng.random((20_000, 2)) * [60, 40] + [84_000, 447_000],
                           rng.normal(0.5, 0.2, 20_000)])
    # points on a lattice too: many exactly on cell borders and at equal distances
    lattice = np.stack(np.meshgrid(np.arange(0, 60, 0.5), np.arange(0, 40, 0.5)), -1)
    lattice = lattice.reshape(-1, 2) + [84_000, 447_000]
    xyz = np.vstack([xyz, np.column_stack([lattice, rng.normal(0, 1, len(lattice))])])
    probes = np.vstack([rng.random((3000, 2)) * [80, 60] + [83_990, 446_990],
                        lattice[::37],  # on points and cell borders
                        [[83_000.0, 446_000.0]]])  # far outside: none
    monkeypatch.setattr(plan_grid_module, "MAX_CELLS", max_cells)
    grid = plan_grid(xyz, cell_m)
    assert grid.rows * grid.columns <= max_cells
    for radius in (0.5, 4.0, 16.0):
        median, counts = ball_medians(grid, probes, radius)
        expected_median, expected_counts = _reference(xyz, probes, radius)
        np.testing.assert_array_equal(counts, expected_counts)
        np.testing.assert_array_equal(median, expected_median)  # bit for bit, NaN too


def test_no_points_give_nan_and_zero_counts():
    median, counts = ball_medians(plan_grid(np.zeros((0, 3)), 2.0), np.ones((3, 2)), 4.0)
    assert np.isnan(median).all() and (counts == 0).all()


def test_the_grid_holds_the_finite_points_of_the_rows_asked_for_in_cell_order():
    rng = np.random.default_rng(9)
    xyz = rng.random((500, 3)) * [30, 20, 5] + [84_000, 447_000, 0]
    xyz[[3, 40]] = np.nan
    xyz[41, 2] = np.inf
    rows = np.flatnonzero(rng.random(500) < 0.7)
    grid = plan_grid(xyz, 4.0, rows)
    kept = [r for r in rows.tolist() if r not in (3, 40, 41)]
    cells = np.floor((xyz[kept, :2] - xyz[kept, :2].min(axis=0)) / 4.0).astype(int)
    key = cells[:, 1] * grid.columns + cells[:, 0]
    expected = np.array(kept)[np.lexsort((kept, key))]  # by cell, then by row
    np.testing.assert_array_equal(grid.order, expected)
    np.testing.assert_array_equal(grid.xy, xyz[expected, :2])
    np.testing.assert_array_equal(np.diff(grid.cell_start), np.bincount(
        key, minlength=grid.rows * grid.columns))
