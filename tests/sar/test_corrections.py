"""Timing and path-delay corrections against the figures of method.md and the paper."""

from __future__ import annotations

import numpy as np
import pytest

from pcassoc.errors import InputError
from pcassoc.sar.corrections import (
    bistatic_azimuth_shift_s,
    ionospheric_slant_delay_m,
    lo_drift_ppm,
    lo_drift_scale,
    saastamoinen_zenith_delay_m,
    standard_atmosphere,
    tropospheric_slant_delay_m,
)

GROUND_SPEED_M_S = 6600.0  # ASAR IS2 beam footprint velocity


def test_bistatic_shift_across_is2_swath():
    near, far = bistatic_azimuth_shift_s([830e3, 875e3]) * GROUND_SPEED_M_S
    assert near == pytest.approx(18.3, abs=0.15)
    assert far == pytest.approx(19.3, abs=0.15)
    assert far > near  # grows with range


def test_lo_drift_polynomial_and_its_effect_on_range():
    assert float(lo_drift_ppm(np.datetime64("2008-01-01"))) == pytest.approx(0.7037)
    one_year_later = float(lo_drift_ppm(np.datetime64("2009-01-01")))
    assert one_year_later == pytest.approx(0.7037 + 0.3266 - 0.01481 + 0.00348, abs=2e-3)
    # ≈ 0.3 m of range per year at 850 km, ≈ 3 m over the paper's 2003-11 … 2008-06
    per_year = (lo_drift_scale(np.datetime64("2009-01-01"))
                - lo_drift_scale(np.datetime64("2008-01-01"))) * 850e3
    assert per_year == pytest.approx(0.3, abs=0.05)
    span = (lo_drift_scale(np.datetime64("2008-06-15"))
            - lo_drift_scale(np.datetime64("2003-11-15"))) * 850e3
    assert 1.5 < span < 3.5
    epochs = np.array(["2004-01-01", "2006-01-01"], dtype="datetime64[ns]")
    assert lo_drift_ppm(epochs).shape == (2,)
    with pytest.raises(InputError, match="outside ENVISAT's mission"):
        lo_drift_ppm(np.datetime64("2020-01-01"))


def test_troposphere_standard_values():
    pressure, temperature, vapour = standard_atmosphere(0.0)
    assert pressure == pytest.approx(1013.25) and temperature == pytest.approx(288.15)
    zhd, zwd = saastamoinen_zenith_delay_m(1013.25, 288.15, vapour, 52.0, 0.0)
    assert zhd == pytest.approx(2.31, abs=0.01)  # the classic ~2.3 m at sea level
    assert 0.03 < zwd < 0.2
    slant = tropospheric_slant_delay_m(24.2, 52.0, 0.0)
    assert slant == pytest.approx((zhd + zwd) / np.cos(np.radians(24.2)), rel=1e-9)
    # less air above a high site
    assert tropospheric_slant_delay_m(24.2, 52.0, 2000.0) < 0.8 * slant


def test_ionosphere_14_mm_per_tecu_at_c_band():
    assert ionospheric_slant_delay_m(0.0, 5.331e9, 1.0) == pytest.approx(0.0142, abs=3e-4)
    assert ionospheric_slant_delay_m(40.0, 5.331e9, 10.0) > ionospheric_slant_delay_m(
        0.0, 5.331e9, 10.0)
