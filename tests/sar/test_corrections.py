"""Timing and path-delay corrections against the figures of docs/method.md and the paper."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from pcassoc.errors import InputError
from pcassoc.sar.corrections import (
    bistatic_azimuth_shift_s,
    ionospheric_slant_delay_m,
    lo_drift_ppm,
    lo_drift_scale,
    s1_bistatic_azimuth_shift_s,
    s1_bistatic_parameters,
    s1_bistatic_unavailable,
    saastamoinen_zenith_delay_m,
    standard_atmosphere,
    tropospheric_slant_delay_m,
)
from conftest import shared_file

GROUND_SPEED_M_S = 6600.0  # ASAR IS2 beam footprint velocity
S1_ANNOTATION = "sar/s1_sarsen/s1a-iw1-slc-vv-20220104t170558-20220104t170623-041314-04e951-004.xml"


def test_bistatic_shift_across_is2_swath():
    near, far = bistatic_azimuth_shift_s([830e3, 875e3]) * GROUND_SPEED_M_S
    assert near == pytest.approx(18.3, abs=0.15)
    assert far == pytest.approx(19.3, abs=0.15)
    assert far > near  # grows with range


def _s1_annotation_values() -> dict:
    """The timing values of the real IW1 annotation, read here without pcassoc's reader."""
    root = ET.parse(shared_file(S1_ANNOTATION)).getroot()
    number = lambda path: float(root.find(path).text)  # noqa: E731
    downlink = "generalAnnotation/downlinkInformationList/downlinkInformation/"
    return {
        "near": number("imageAnnotation/imageInformation/slantRangeTime"),
        "samples": int(number("imageAnnotation/imageInformation/numberOfSamples")),
        "rate": number("generalAnnotation/productInformation/rangeSamplingRate"),
        "rank": int(number(downlink + "downlinkValues/rank")),
        "pri": number(downlink + "downlinkValues/pri"),
        "swst": number(downlink + "downlinkValues/swstList/swst/value"),
    }


@pytest.mark.shared_data
def test_s1_bistatic_shift_across_the_real_iw1_swath():
    """Gisinger et al. 2021 eq. 21 / s1-reader ``bistatic_delay`` on the annotation's values.

    The IPF's reference is the middle of IW2, whose annotation is not in ../shared; IW1's
    own mid-swath stands in for it here.  The real IW1 correction adds half the difference
    of the two mid-swath range times (≈ +0.16 ms, ≈ 1.1 m, if mid-IW2 lies near the
    875.6 km of s1-reader's test product)."""
    a = _s1_annotation_values()
    assert (a["rank"], a["samples"]) == (9, 22694)
    span_s = (a["samples"] - 1) / a["rate"]  # range-time extent of the swath, ≈ 0.35 ms
    tau_mid = a["near"] + 0.5 * a["samples"] / a["rate"]
    tau = np.array([a["near"], tau_mid, a["near"] + span_s])  # first, middle, last sample
    shift = s1_bistatic_azimuth_shift_s(tau, tau_mid, a["rank"], a["pri"])
    # the annotation's timing makes sense: the echo window opens a little after rank whole
    # PRIs (the sampling-window start time SWST ≈ 0.10 ms, minus internal delays)
    echo_window_s = a["near"] - a["rank"] * a["pri"]
    assert 0.5 * a["swst"] < echo_window_s < 1.5 * a["swst"]
    # across the swath Δt grows by half the swath's range-time span (≈ 0.176 ms, ≈ 1.2 m
    # along track at 7 km/s): half of each target's own two-way delay, not the r / c of ASAR
    assert shift[2] - shift[0] == pytest.approx(0.5 * span_s, rel=1e-12)
    assert 0.5 * span_s == pytest.approx(0.176e-3, abs=0.001e-3)
    # at the reference range only the constant part τ_mid − rank · PRI is left: the delay
    # beyond whole PRIs, a few tenths of a millisecond
    assert shift[1] == pytest.approx(tau_mid - a["rank"] * a["pri"], abs=1e-9)
    assert shift[0] == pytest.approx(echo_window_s + 0.25 * a["samples"] / a["rate"], rel=1e-6)
    np.testing.assert_allclose(shift * 1e3, [0.183, 0.271, 0.359], atol=0.001)
    # sign: Δt is *added* to the annotated time ("needs to be added to the SLC tagged
    # azimuth time", s1-reader Sentinel1BurstSlc.bistatic_delay; COMPASS geocodes with the
    # look-up table −Δt): positive, growing with range
    assert np.all(shift > 0) and np.all(np.diff(shift) > 0)
    # 1.3 … 2.5 m along track at S1's ≈ 7 km/s footprint speed
    np.testing.assert_allclose(shift * 7000.0, [1.28, 1.90, 2.51], atol=0.01)


@pytest.mark.parametrize(("args", "message"), [
    ((0.0, 5.8e-3, 9, 5.8e-4), "range times > 0"),
    ((5.5e-3, np.nan, 9, 5.8e-4), "mid_swath_range_time_s"),
    ((5.5e-3, 5.8e-3, 9, -1.0), "pri_s"),
    ((5.5e-3, 5.8e-3, 8.5, 5.8e-4), "rank"),
    ((5.5e-3, 5.8e-3, -1, 5.8e-4), "rank"),
])
def test_s1_bistatic_shift_bad_inputs(args, message):
    with pytest.raises(InputError, match=message):
        s1_bistatic_azimuth_shift_s(*args)


def test_s1_bistatic_parameters_only_when_the_annotation_allows():
    full = {"bistaticDelayCorrectionApplied": True, "rank": 9, "pri": 5.8e-4,
            "mid_swath_range_time_s": 5.84e-3}
    assert s1_bistatic_parameters(full) == (5.84e-3, 9, 5.8e-4)
    assert s1_bistatic_unavailable(full) is None
    off = {**full, "bistaticDelayCorrectionApplied": False}
    assert s1_bistatic_parameters(off, "p.xml") is None
    assert "bistaticDelayCorrectionApplied=False" in s1_bistatic_unavailable(off)
    without = {k: v for k, v in full.items() if k != "mid_swath_range_time_s"}
    assert s1_bistatic_parameters(without, "q.xml") is None
    assert s1_bistatic_unavailable(without) == ("mid_swath_range_time_s not in the product "
                                                "metadata")
    assert s1_bistatic_parameters({}, "r.xml") is None
    # (the positioning chain warns and records what it could not apply:
    # tests/sar/test_positioning.py)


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
