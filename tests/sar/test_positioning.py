"""The correction chain: each step moves scatterers by its documented amount."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pcassoc.errors import InputError
from pcassoc.sar.positioning import Corrections, radar_to_ecef
from pcassoc.sar.product import SarProduct
from pcassoc.sar.sensors import sensor_profile
from test_geocoding import _circular_orbit

NONE = Corrections(lo_drift=False, bistatic=False, troposphere=False, ionosphere=False,
                   solid_earth_tide=False, calibration=False)


def _asar_like():
    # the paper's master epoch, inside ENVISAT's mission (the LO-drift model's span)
    orbit = dataclasses.replace(_circular_orbit(n=40),
                                reference_time=np.datetime64("2007-02-21T21:20:00", "ns"))
    return SarProduct(
        sensor="ENVISAT-ASAR", orbit=orbit,
        first_line_time=orbit.datetimes(60.0),
        line_interval_s=6.05e-4, near_range_time_s=2 * 830e3 / 299_792_458.0,
        range_sampling_rate_hz=19.20768e6, wavelength_m=0.056236, source="synthetic",
    )


def test_no_correction_is_plain_geocoding():
    product = _asar_like()
    line, pixel = np.array([100.0, 2000.0]), np.array([50.0, 3000.0])
    plain = radar_to_ecef(product, line, pixel, np.zeros(2), 0.0, NONE)
    expected = product.rdr2geo(product.line_to_time(line), product.pixel_to_range(pixel), 0.0)
    np.testing.assert_allclose(plain.xyz_ecef, expected, atol=1e-3)
    assert plain.range_shift_m == {} and plain.azimuth_shift_m == {}


def test_each_correction_moves_by_its_amount():
    product = _asar_like()
    line, pixel = np.array([1000.0]), np.array([2500.0])
    base = radar_to_ecef(product, line, pixel, np.zeros(1), 0.0, NONE)
    full = radar_to_ecef(product, line, pixel, np.zeros(1), 0.0, Corrections())
    # the profile's ASAR calibration offsets, the paper's values
    assert full.range_shift_m["calibration"][0] == pytest.approx(2.84)
    assert full.azimuth_shift_m["calibration"][0] == pytest.approx(1.58)
    # bistatic ≈ 18-19 m along track at ~850 km
    assert -20.0 < full.azimuth_shift_m["bistatic"][0] < -17.0
    # 2007-02: δ ≈ 0.35 ppm, a few decimetres of range at 850 km
    assert 0.1 < full.range_shift_m["lo_drift"][0] < 0.6
    # deviation mode (ASAR after 2003-12-12): no full path delay
    assert "troposphere" not in full.range_shift_m
    assert abs(full.range_shift_m["solid_earth_tide"][0]) < 0.4
    moved = np.linalg.norm(full.xyz_ecef - base.xyz_ecef)
    assert 15.0 < moved < 30.0


def test_full_mode_applies_the_path_delay():
    product = _asar_like()
    profile = sensor_profile("SENTINEL-1")
    result = radar_to_ecef(product, np.array([10.0]), np.array([10.0]), np.zeros(1), 0.0,
                           Corrections(solid_earth_tide=False), profile)
    assert -3.5 < result.range_shift_m["troposphere"][0] < -2.0
    assert -0.3 < result.range_shift_m["ionosphere"][0] < 0.0
    assert "bistatic" not in result.azimuth_shift_m


def test_bad_rows_are_named():
    product = _asar_like()
    with pytest.raises(InputError, match="row 1"):
        radar_to_ecef(product, np.array([1.0, np.nan]), np.array([1.0, 2.0]), np.zeros(2), 0.0)
