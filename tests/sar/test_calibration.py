"""Calibration recovers planted offsets: peaks made by inverting the correction chain."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pcassoc.errors import InputError
from pcassoc.geodesy.ecef import ecef_to_geodetic, geodetic_to_ecef
from pcassoc.geodesy.plate import epoch_year, itrf_to_etrf
from pcassoc.sar.calibration import estimate_calibration
from pcassoc.sar.geocoding import geo2rdr, rdr2geo
from pcassoc.sar.positioning import Corrections, ground_speed_m_s, radar_to_ecef
from test_positioning import _asar_like

A_CAL_M, R_CAL_M = 1.58, 2.84


def _epoch_product(product, date):
    orbit = dataclasses.replace(product.orbit, reference_time=np.datetime64(date, "ns"))
    return dataclasses.replace(product, orbit=orbit, first_line_time=orbit.datetimes(60.0))


def _peak(product, itrf_xyz, height, rng, noise_px):
    """(line, pixel) whose corrected (t, r), calibration off, sit at the true position
    minus the calibration offsets: found by iterating radar_to_ecef itself."""
    t_true, r_true = geo2rdr(product.orbit, itrf_xyz)
    speed = ground_speed_m_s(product, t_true, itrf_xyz)
    t_goal, r_goal = t_true - A_CAL_M / speed, r_true - R_CAL_M
    line = product.time_to_line(product.orbit.datetimes(t_goal))
    pixel = product.range_to_pixel(r_goal)
    off = Corrections(calibration=False)
    metres_per_pixel = 299_792_458.0 / (2 * product.range_sampling_rate_hz)
    for _ in range(6):
        got = radar_to_ecef(product, line, pixel, np.zeros(1), height, off)
        line = line + (t_goal - got.azimuth_time_s) / product.line_interval_s
        pixel = pixel + (r_goal - got.slant_range_m) / metres_per_pixel
    return line + rng.normal(0, noise_px), pixel + rng.normal(0, noise_px)


@pytest.mark.parametrize("noise_px", [0.0, 0.02])
def test_planted_offsets_are_recovered(noise_px):
    rng = np.random.default_rng(7)
    base = _asar_like()
    dates = [f"{y}-{m:02d}-15T21:20:00" for y in range(2004, 2009) for m in (1, 4, 7, 10)][:18]
    products = [_epoch_product(base, d) for d in dates]
    # five reflectors around one ground spot, surveyed in ETRF2000
    centre = rdr2geo(products[0].orbit, np.array([120.0]), np.array([850e3]), 10.0)
    lon0, lat0, _ = ecef_to_geodetic(centre)
    reflectors = {f"CR{i}": (lon0[0] + 0.01 * i, lat0[0] - 0.005 * i, 5.0 + i) for i in range(5)}
    peaks = []
    for index, product in enumerate(products):
        year = float(epoch_year(product.first_line_time))
        for cr, (lon, lat, h) in reflectors.items():
            itrf = itrf_to_etrf(geodetic_to_ecef(lon, lat, h), year, source="ETRF2000",
                                target="ITRF2014")
            line, pixel = _peak(product, itrf, h, rng, noise_px)
            peaks.append((index, cr, float(line[0]), float(pixel[0])))
    result = estimate_calibration(products, reflectors, peaks, Corrections())
    # 3 sigma of a mean of N peaks with the planted pixel noise (plus 2 mm of modelling)
    n = len(peaks)
    range_pixel_m = 299_792_458.0 / (2 * base.range_sampling_rate_hz)
    azimuth_pixel_m = 7000.0 * base.line_interval_s
    assert result.azimuth_offset_m == pytest.approx(
        A_CAL_M, abs=0.002 + 3 * noise_px * azimuth_pixel_m / np.sqrt(n))
    assert result.range_offset_m == pytest.approx(
        R_CAL_M, abs=0.002 + 3 * noise_px * range_pixel_m / np.sqrt(n))
    assert len(result.table["cr_id"]) == len(peaks)
    if noise_px == 0.0:
        assert result.range_sigma_m < 1e-3
    assert "a_cal" in result.summary()


def test_bad_peaks_are_named():
    product = _asar_like()
    with pytest.raises(InputError, match="unknown corner reflector 'CRX'"):
        estimate_calibration([product], {"CR1": (4.0, 52.0, 0.0)},
                             [(0, "CRX", 1.0, 1.0), (0, "CR1", 1.0, 1.0)])
    with pytest.raises(InputError, match="at least 2"):
        estimate_calibration([product], {"CR1": (4.0, 52.0, 0.0)}, [(0, "CR1", 1.0, 1.0)])
