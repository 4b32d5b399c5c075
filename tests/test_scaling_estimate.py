"""The scaling model of benchmarks/scaling_estimate.py against hand-computed figures.

The script's measurements are benchmarks (not run here); its model is plain arithmetic,
so each expected value below is worked out by hand in the comment beside it.
"""

from __future__ import annotations

import sys
from dataclasses import fields

import pytest

from conftest import REPO

sys.path.insert(0, str(REPO / "benchmarks"))

import scaling_estimate as se  # noqa: E402  (a script folder, imported by path)


def _costs(**given) -> se.Costs:
    """Costs of zero but for ``given``."""
    return se.Costs(**{**{f.name: 0.0 for f in fields(se.Costs)}, **given})


def test_fit_line_recovers_a_line_and_a_constant():
    assert se.fit_line([1.0, 2.0, 3.0], [3.0, 5.0, 7.0]) == pytest.approx((2.0, 1.0))
    # (0, 1), (2, 1), (1, 4): mean x 1, mean y 2, slope 0, intercept 2
    assert se.fit_line([0.0, 2.0, 1.0], [1.0, 1.0, 4.0]) == pytest.approx((0.0, 2.0))
    assert se.fit_line([5.0], [4.0]) == (0.0, 4.0)


def test_fit_line_keeps_the_fixed_part_non_negative():
    # (1, 1), (2, 3), (3, 4): least squares 1.5 x - 1/3; through 0: Σxy / Σx² = 19 / 14
    assert se.fit_line([1.0, 2.0, 3.0], [1.0, 3.0, 4.0]) == pytest.approx((19 / 14, 0.0))


def test_fit_terms_recovers_costs_of_any_scale():
    # y = 1e-5 t + 5e-9 t²: at t = 400, 1600, 6400 that is 0.0048, 0.0288, 0.2688
    tiles = [400.0, 1600.0, 6400.0]
    assert se.fit_terms([tiles, [t * t for t in tiles]], [0.0048, 0.0288, 0.2688]) == (
        pytest.approx([1e-5, 5e-9], rel=1e-9))
    # y = 1 + 3 t at t = 1, 2, 3
    assert se.fit_terms([[1.0] * 3, [1.0, 2.0, 3.0]], [4.0, 7.0, 10.0]) == pytest.approx(
        [1.0, 3.0])


def test_fit_terms_keeps_every_cost_non_negative():
    # (1, 3), (2, 2), (3, 1): unconstrained 4 - t; with the slope held at 0 the best
    # constant is the mean, 2
    assert se.fit_terms([[1.0] * 3, [1.0, 2.0, 3.0]], [3.0, 2.0, 1.0]) == pytest.approx(
        [2.0, 0.0])


def test_makespan_is_largest_first_greedy_not_the_optimum():
    # 5 → A, 4 → B, 3 → B (7), 3 → A (8), 3 → B (10); the optimum 5+4 | 3+3+3 is 9
    assert se.makespan([3.0, 5.0, 3.0, 4.0, 3.0], 2) == 10.0
    # each worker starts busy 1 s: A 6, B 5, B 8, A 9, B 11
    assert se.makespan([3.0, 5.0, 3.0, 4.0, 3.0], 2, start=1.0) == 11.0
    assert se.makespan([2.0, 2.0], 4) == 2.0


def test_files_per_job_counts_the_rings_the_halo_reaches():
    assert se.files_per_job(1000.0, 67.0) == 9   # one ring: 3 × 3
    assert se.files_per_job(100.0, 150.0) == 25  # two rings: 5 × 5
    assert se.files_per_job(100.0, 100.0) == 9


def test_estimate_by_hand():
    c = _costs(read_fixed_s=1.0, read_point_s=1e-7, work_fixed_s=1.0, work_point_s=1e-6,
               rss_fixed_b=1e9, rss_point_b=100.0, worker_first_s=2.0, task_s=0.01,
               job_task_s=0.02, index_tile_task_s=0.001, owner_s=1e-6, plan_tile_s=0.25,
               plan_s=0.5, merge_link_s=1e-3, write_link_s=2e-3, start_s=3.0, args_b=1000.0,
               index_tile_b=100.0)
    e = se.estimate(c, area_km2=4.0, tile_m=1000.0, halo_m=100.0, points_m2=10.0, cores=3,
                    scatterers_km2=1000.0, storage_mb_s=100.0, laz_bytes_per_point=2.0)
    assert e["tiles"] == 4 and e["files_per_job"] == 9
    assert e["points_halo"] == pytest.approx(14.4e6)    # 10 × 1200²
    assert e["points_files"] == pytest.approx(90e6)     # 9 × 10 × 1000²
    assert e["overlap"] == pytest.approx(1.44)
    assert e["job_s"] == pytest.approx(25.4)            # 1 + 9 + 1 + 14.4
    assert e["core_s"] == pytest.approx(101.6)
    assert e["parallel"]["cores"] == pytest.approx(52.8)     # 2 rounds × 25.4 + 2
    assert e["parallel"]["storage"] == pytest.approx(7.2)    # 4 × 90e6 × 2 B / 100 MB/s
    assert e["parallel"]["tasks"] == pytest.approx(0.096)    # 4 × (0.02 + 4 × 0.001)
    assert e["tasks_b"] == pytest.approx(5600.0)             # 4 × (1000 + 4 × 100)
    # plan: owners 1e-6 × 4000 scatterers + 0.25 × 4 tiles + 0.5 × 4² tiles²
    assert e["serial"]["plan"] == pytest.approx(9.004)
    # start 3, plan 9.004, merge 4000 × 1e-3, write 4000 × 2e-3
    assert sum(e["serial"].values()) == pytest.approx(24.004)
    assert e["bound"] == "cores" and e["wall_s"] == pytest.approx(76.804)
    assert e["worker_rss_b"] == pytest.approx(2.44e9)        # 1e9 + 100 × 14.4e6
    assert e["storage_bound_mb_s"] == pytest.approx(720 / 52.8)
    slow = se.estimate(c, area_km2=4.0, tile_m=1000.0, halo_m=100.0, points_m2=10.0,
                       cores=3, scatterers_km2=1000.0, storage_mb_s=10.0,
                       laz_bytes_per_point=2.0)
    assert slow["bound"] == "storage" and slow["wall_s"] == pytest.approx(72.0 + 24.004)


def test_predict_run_by_hand():
    c = _costs(work_point_s=1e-6, read_point_s=1e-7, worker_first_s=0.5, merge_tile_s=0.1,
               merge_link_s=1e-4, merge_fixed_s=0.05, cluster_start_s=1.0,
               cluster_close_s=0.25)
    jobs = [(1e6, 10e6), (2e6, 10e6), (3e6, 10e6)]  # 2, 3 and 4 s
    one = se.predict_run(c, jobs, 1, 100)
    assert one["jobs_s"] == pytest.approx([2.0, 3.0, 4.0])
    assert one["parallel_s"] == pytest.approx(9.5)           # 0.5 + 2 + 3 + 4
    # cluster 1.25; merge 0.05 + 3 tiles × 0.1 + 100 links × 1e-4
    assert one["serial"]["merge"] == pytest.approx(0.36)
    assert one["wall_s"] == pytest.approx(9.5 + 1.25 + 0.36)
    two = se.predict_run(c, jobs, 2, 100)
    assert two["parallel_s"] == pytest.approx(5.5)           # 0.5 + 4 | 0.5 + 3 + 2
