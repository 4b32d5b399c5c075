"""East and up from several tracks: the planted motion recovered, the standard errors the
spread over noise realisations, too-alike lines of sight refused, north's effect stated."""

from __future__ import annotations

import numpy as np
import pytest

from pcassoc.errors import InputError
from pcassoc.deformation.decomposition import decompose_velocity


def _to_sensor(incidence_deg: float, heading_deg: float) -> np.ndarray:
    """Target → sensor (east, north, up) of a right-looking SAR, from the geometry: the
    sensor looks 90° clockwise of its heading, so from the target it lies 90° counter-
    clockwise of it, at the incidence angle from the vertical."""
    theta, alpha = np.radians(incidence_deg), np.radians(heading_deg)
    return np.array([-np.sin(theta) * np.cos(alpha), np.sin(theta) * np.sin(alpha),
                     np.cos(theta)])


ASCENDING = _to_sensor(39.0, 348.0)
DESCENDING = _to_sensor(41.0, 192.0)


def test_the_sensor_directions_written_here_are_those_of_a_right_looking_sar():
    # descending (flying south, looking west) sees from the east; ascending from the west
    assert DESCENDING[0] > 0.6 and ASCENDING[0] < -0.6
    # and they are the opposite of pcassoc's lines of sight (sensor -> target)
    from pcassoc.association.sensor_direction import line_of_sight
    from pcassoc.types import Scatterers

    one = Scatterers(("a",), np.zeros((1, 3)), np.eye(3)[None])
    np.testing.assert_allclose(-line_of_sight(one, 41.0, 192.0)[0], DESCENDING, atol=1e-9)


def test_planted_motion_and_standard_errors_over_noise_realisations():
    rng = np.random.default_rng(11)
    truth = np.array([0.0012, 0.0, -0.0031])  # east, north, up (m/yr)
    a = np.array([ASCENDING, DESCENDING, _to_sensor(33.0, 350.0)])
    se = np.array([0.0004, 0.0006, 0.0005])
    exact = a @ truth
    estimates, reported = [], []
    for _ in range(4000):
        d = decompose_velocity(a, exact + rng.normal(0.0, se), se)
        estimates.append([d.east_m_per_yr, d.up_m_per_yr])
        reported.append([d.east_se_m_per_yr, d.up_se_m_per_yr])
    estimates, reported = np.array(estimates), np.array(reported)
    spread = estimates.std(axis=0, ddof=1)
    # unbiased, and the reported errors are the spread (4000 draws: ±2.2 % at 2 sigma)
    np.testing.assert_allclose(estimates.mean(axis=0), truth[[0, 2]],
                               atol=3 * (spread / np.sqrt(len(estimates))).max())
    np.testing.assert_allclose(reported.mean(axis=0), spread, rtol=0.04)
    # the residuals' chi-square has its degrees of freedom as mean (3 tracks, 2 unknowns)
    chi2 = [decompose_velocity(a, exact + rng.normal(0.0, se), se).chi2 for _ in range(2000)]
    assert np.mean(chi2) == pytest.approx(1.0, rel=0.1)


def test_north_is_left_out_and_its_effect_stated():
    a = np.array([ASCENDING, DESCENDING])
    se = np.array([0.0005, 0.0005])
    north = 0.002
    shifted = decompose_velocity(a, a @ np.array([0.0, north, 0.0]), se)
    # what a north velocity does to the estimate is what the sensitivity says
    np.testing.assert_allclose([shifted.east_m_per_yr, shifted.up_m_per_yr],
                               north * shifted.north_sensitivity, atol=1e-12)
    assert np.abs(shifted.north_sensitivity).max() < 0.3  # nearly unobservable, small leak
    loose = decompose_velocity(a, a @ np.zeros(3), se, north_sigma_m_per_yr=north)
    tight = decompose_velocity(a, a @ np.zeros(3), se)
    np.testing.assert_allclose(loose.cov - tight.cov,
                               north ** 2 * np.outer(loose.north_sensitivity,
                                                     loose.north_sensitivity))


def test_one_track_and_alike_lines_of_sight_are_refused():
    with pytest.raises(InputError, match="at least two tracks"):
        decompose_velocity(ASCENDING[None], np.array([0.001]), np.array([0.0005]))
    twin = _to_sensor(40.0, 349.0)
    with pytest.raises(InputError, match=r"condition number \d+"):
        decompose_velocity(np.array([ASCENDING, twin]), np.zeros(2), np.full(2, 0.0005))
    d = decompose_velocity(np.array([ASCENDING, DESCENDING]), np.zeros(2), np.full(2, 0.0005))
    assert d.condition < 2.0 and np.isnan(d.chi2) and d.dof == 0


def test_unequal_precisions_are_weights_not_a_bad_geometry():
    # ascending and descending: well apart whatever their errors; one track ten times as
    # precise as the other is weighed so, not refused (the geometry alone decides)
    a = np.array([ASCENDING, DESCENDING])
    d = decompose_velocity(a, np.array([0.001, -0.002]), np.array([0.0001, 0.001]))
    singular = np.linalg.svd(a[:, [0, 2]], compute_uv=False)
    assert d.condition == pytest.approx(singular[0] / singular[-1], rel=1e-9)
    assert d.condition < 2.0


def test_groups_with_no_or_one_track_beside_others_are_left_empty():
    from pcassoc.deformation.decomposition import decompose_groups

    a = np.array([ASCENDING, DESCENDING, ASCENDING, ASCENDING, DESCENDING])
    truth = np.array([0.001, 0.0, -0.002])
    v, se = a @ truth, np.full(5, 0.0005)
    # groups: [] (none), [0, 1], [2] (one), [3, 4]
    batch = decompose_groups(a, v, se, np.array([0, 0, 2, 3, 5]))
    assert np.isnan(batch.up_m_per_yr[[0, 2]]).all() and np.isinf(batch.condition[[0, 2]]).all()
    for k, rows in ((1, [0, 1]), (3, [3, 4])):
        single = decompose_velocity(a[rows], v[rows], se[rows])
        assert batch.up_m_per_yr[k] == pytest.approx(single.up_m_per_yr, abs=1e-15)
        assert batch.east_m_per_yr[k] == pytest.approx(truth[0], abs=1e-12)
        np.testing.assert_allclose(batch.cov[k], single.cov, rtol=1e-12)
