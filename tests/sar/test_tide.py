"""Solid-earth tide: plausible magnitudes, grid route = point route, radar projection."""

from __future__ import annotations

import datetime as dt

import numpy as np
import pytest

from pcassoc.errors import InputError
from pcassoc.sar.corrections.tide import (
    mean_solid_earth_tide_enu_m,
    same_pass_epochs,
    solid_earth_tide_enu_m,
    solid_earth_tide_series_enu_m,
    tide_radar_shift_m,
)
from pcassoc.sar.covariance import jacobian_from_angles

DELFT_LON, DELFT_LAT = 4.36, 52.01
DAY = np.datetime64("2007-02-21T00:00:00", "ns") + np.arange(25) * np.timedelta64(1, "h")


@pytest.fixture(scope="module")
def delft_day() -> np.ndarray:
    """(25, 3) hourly east/north/up tide at Delft over the paper's master date."""
    return solid_earth_tide_series_enu_m(DELFT_LON, DELFT_LAT, DAY)[:, 0]


def test_magnitudes_are_plausible_at_delft(delft_day):
    assert np.abs(delft_day[:, 2]).max() < 0.4
    assert np.abs(delft_day[:, :2]).max() < 0.15
    assert np.abs(delft_day).max() > 0.01  # not a silent zero


def test_up_component_has_the_daily_signature(delft_day):
    up = delft_day[:, 2]
    assert up.max() - up.min() > 0.1
    # diurnal / semi-diurnal: the sign of the slope changes at least twice in a day
    turns = np.count_nonzero(np.diff(np.sign(np.diff(up))) != 0)
    assert turns >= 2


def test_matches_pysolid_time_series_route():
    # pysolid's other entry point (a day at 60 s steps, own time stepping) at 10:17 UTC
    from pysolid.solid import solid_point

    secs, e, n, u = solid_point(DELFT_LAT, DELFT_LON, 2007, 2, 21, 60)
    k = int(np.flatnonzero(secs == 10 * 3600 + 17 * 60)[0])
    ours = solid_earth_tide_enu_m(DELFT_LON, DELFT_LAT, np.datetime64("2007-02-21T10:17:00"),
                                  model="pysolid")
    np.testing.assert_allclose(ours[0], [e[k], n[k], u[k]], atol=1e-6)


@pytest.mark.parametrize("lon, lat, day", [(DELFT_LON, DELFT_LAT, (2007, 2, 21)),
                                           (14.36, 49.55, (2020, 6, 1)),
                                           (-70.6, -33.4, (2021, 3, 15))])
def test_pytmd_agrees_with_pysolid_to_two_millimetres(lon, lat, day):
    """Two implementations of the IERS 2010 model: pyTMD's (the default, its own
    ephemerides) against pysolid's day series (its own time stepping), every 10 minutes."""
    from pysolid.solid import solid_point

    secs, e, n, u = solid_point(lat, lon, *day, 60)
    every = np.flatnonzero(secs % 600 == 0)
    start = np.datetime64(f"{day[0]:04d}-{day[1]:02d}-{day[2]:02d}T00:00:00", "ns")
    ours = solid_earth_tide_series_enu_m(
        lon, lat, start + secs[every].astype(np.int64) * np.timedelta64(1, "s"))[:, 0]
    theirs = np.column_stack([e[every], n[every], u[every]])
    # measured 2026-12-17: 1.4 mm at Delft, 1.8 mm at Santiago
    assert np.abs(ours - theirs).max() < 2e-3
    assert np.ptp(theirs[:, 1]) > 0.01  # north really varies: its sign is tested


def test_an_unknown_tide_model_is_refused():
    with pytest.raises(InputError, match="tide model: expected one of pytmd, pysolid"):
        solid_earth_tide_enu_m(DELFT_LON, DELFT_LAT, "2007-02-21T10:00:00", model="iers")


def test_datetime_inputs_agree():
    t64 = np.datetime64("2007-02-21T10:17:00")
    naive = dt.datetime(2007, 2, 21, 10, 17)
    aware = dt.datetime(2007, 2, 21, 11, 17, tzinfo=dt.timezone(dt.timedelta(hours=1)))
    ref = solid_earth_tide_enu_m(DELFT_LON, DELFT_LAT, t64)
    for epoch in (naive, aware, "2007-02-21T10:17:00.2"):
        np.testing.assert_allclose(solid_earth_tide_enu_m(DELFT_LON, DELFT_LAT, epoch), ref,
                                   atol=1e-5)


def test_grid_route_equals_point_route_in_the_netherlands():
    rng = np.random.default_rng(7)
    lon = rng.uniform(3.3, 7.2, 200)
    lat = rng.uniform(50.75, 53.6, 200)
    epoch = np.datetime64("2007-02-21T10:00:00")
    points = solid_earth_tide_enu_m(lon, lat, epoch, method="points")
    grid = solid_earth_tide_enu_m(lon, lat, epoch, method="grid")
    auto = solid_earth_tide_enu_m(lon, lat, epoch)  # 200 > 100: the grid route
    np.testing.assert_allclose(grid, points, atol=1e-3)
    assert np.abs(grid - points).max() < 1e-5  # in fact micrometres at 0.1°
    np.testing.assert_array_equal(auto, grid)
    # the tide really varies across the country, so the comparison is not trivial
    assert np.ptp(points[:, 2]) > 1e-3


def test_grid_route_on_a_single_point_and_a_wide_spread():
    epoch = np.datetime64("2020-06-01T06:30:00")
    one = solid_earth_tide_enu_m([5.0], [52.0], epoch, method="grid")
    np.testing.assert_allclose(one, solid_earth_tide_enu_m(5.0, 52.0, epoch), atol=1e-6)
    lon = np.array([-179.0, 0.0, 179.0, 10.0])
    lat = np.array([-89.0, 0.0, 45.0, 89.5])
    coarse = solid_earth_tide_enu_m(lon, lat, epoch, method="grid")  # coarsened grid
    np.testing.assert_allclose(coarse, solid_earth_tide_enu_m(lon, lat, epoch), atol=1e-4)


def test_projection_on_the_table_one_jacobian():
    heading, incidence = 196.2, 24.2
    jac = jacobian_from_angles(heading, incidence)
    rng = np.random.default_rng(1)
    d = rng.normal(scale=[0.05, 0.05, 0.2], size=(10, 3))
    shift = tide_radar_shift_m(d, jac)  # one Jacobian for all
    a, t = np.radians(heading), np.radians(incidence)
    e, n, u = d.T
    expected_range = np.cos(a) * np.sin(t) * e - np.sin(a) * np.sin(t) * n - np.cos(t) * u
    expected_azimuth = np.sin(a) * e + np.cos(a) * n
    np.testing.assert_allclose(shift[:, 0], expected_range, atol=1e-12)
    np.testing.assert_allclose(shift[:, 1], expected_azimuth, atol=1e-12)
    # pure uplift brings the target closer: range shift = −cos θ · up
    up_only = tide_radar_shift_m([0.0, 0.0, 0.2], jac)
    assert up_only[0, 0] == pytest.approx(-np.cos(t) * 0.2)
    assert up_only[0, 1] == pytest.approx(0.0, abs=1e-15)
    # one Jacobian per point gives the same
    per_point = tide_radar_shift_m(d, np.repeat(jac, 10, axis=0))
    np.testing.assert_allclose(per_point, shift, atol=1e-15)


def test_tide_shift_of_a_real_epoch_is_centimetres():
    jac = jacobian_from_angles(196.2, 24.2)
    d = solid_earth_tide_enu_m(DELFT_LON, DELFT_LAT, np.datetime64("2007-02-21T21:40:00"))
    shift = tide_radar_shift_m(d, jac)
    assert shift.shape == (1, 2)
    assert np.abs(shift).max() < 0.4


def test_same_pass_epochs_keep_the_time_of_day():
    epoch = np.datetime64("2007-02-21T10:00:40.5", "ns")
    times = same_pass_epochs(epoch)
    assert len(times) == 73 and times[36] == epoch
    assert np.all(np.diff(times) == np.timedelta64(5, "D"))
    assert np.all((times - epoch) % np.timedelta64(1, "D") == np.timedelta64(0, "ns"))
    assert len(same_pass_epochs(epoch, span_days=10, step_days=1)) == 10
    with pytest.raises(InputError, match="positive days"):
        same_pass_epochs(epoch, step_days=0)


def test_mean_tide_of_a_sun_synchronous_stack_is_not_the_permanent_tide():
    """At a fixed solar time the solar tides alias to a constant: the stack mean at Delft
    (10:00 UTC) is ≈ −3.4 cm up, −3 cm north, +1 cm east, not the IERS permanent tide
    (−5.2 cm up, −2.4 cm north at 52° N), which the mean over random times approaches."""
    mean = mean_solid_earth_tide_enu_m(DELFT_LON, DELFT_LAT,
                                       same_pass_epochs(np.datetime64("2007-02-21T10:00")))
    assert mean.shape == (1, 3)
    assert mean[0] == pytest.approx([0.0095, -0.0296, -0.0337], abs=0.003)
    # daily at the same time over 11 years: the long-term same-pass mean, within 1 mm
    daily = np.datetime64("2007-02-21T10:00", "ns") + np.arange(-2000, 2000, 7).astype(
        "timedelta64[D]")
    long_term = mean_solid_earth_tide_enu_m(DELFT_LON, DELFT_LAT, daily)
    np.testing.assert_allclose(mean, long_term, atol=1.5e-3)
    # the mean over one epoch is that epoch's tide; over none is an error
    one = np.datetime64("2007-02-21T21:40:00")
    np.testing.assert_array_equal(mean_solid_earth_tide_enu_m(DELFT_LON, DELFT_LAT, [one]),
                                  solid_earth_tide_enu_m(DELFT_LON, DELFT_LAT, one))
    with pytest.raises(InputError, match="at least one"):
        mean_solid_earth_tide_enu_m(DELFT_LON, DELFT_LAT, [])


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(lon_deg=4.0, lat_deg=95.0, epoch="2007-01-01"), "lat_deg"),
        (dict(lon_deg=np.nan, lat_deg=52.0, epoch="2007-01-01"), "non-finite"),
        (dict(lon_deg=4.0, lat_deg=52.0, epoch="2150-01-01"), "1901"),
        (dict(lon_deg=4.0, lat_deg=52.0, epoch="yesterday"), "epoch"),
        (dict(lon_deg=4.0, lat_deg=52.0, epoch=DAY[:2]), "one acquisition time"),
        (dict(lon_deg=4.0, lat_deg=52.0, epoch="2007-01-01", method="spline"), "method"),
    ],
)
def test_bad_inputs_raise_clear_errors(kwargs, message):
    with pytest.raises(InputError, match=message):
        solid_earth_tide_enu_m(**kwargs)


def test_empty_input_and_bad_shapes():
    assert solid_earth_tide_enu_m([], [], "2007-01-01").shape == (0, 3)
    with pytest.raises(InputError, match="displacement_enu"):
        tide_radar_shift_m(np.zeros((4, 2)), np.eye(3))
    with pytest.raises(InputError, match="jacobian"):
        tide_radar_shift_m(np.zeros((4, 3)), np.zeros((3, 3, 3)))
