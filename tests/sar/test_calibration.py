"""Calibration: planted offsets recovered from peaks made by an independent forward model,
and the real ALOS-1 PALSAR corner reflector against isce3's radar-coding of it."""

from __future__ import annotations

import csv
import json

import numpy as np
import pyproj
import pytest

from conftest import shared_file
from pcassoc.errors import InputError
from pcassoc.geodesy.plate import epoch_year
from pcassoc.io.corner_reflectors import read_cr_peaks, read_reflectors
from pcassoc.sar.calibration import (
    CORRECTION_CHAIN,
    NOTHING_LEFT_OUT,
    correction_epoch_table,
    estimate_calibration,
    surveyed_to_orbit_frame,
)
from pcassoc.sar.orbit import Orbit
from pcassoc.sar.peak import subpixel_peak
from pcassoc.sar.positioning import Corrections
from pcassoc.sar.product import SarProduct
from pcassoc.sar.products import open_product
from reference_geometry import (
    SPEED_OF_LIGHT_M_S,
    CircularOrbit,
    asar_like_product,
    at_epoch,
    enu_rows,
    geodetic,
    pysolid_tide_enu_m,
)
from test_positioning import _marinkovic_larsen_ppm

A_CAL_M, R_CAL_M = 1.58, 2.84
ORBIT = CircularOrbit()
# PROJ's time-dependent Helmert, called directly: ETRF2000 → ITRF2014 (geocentric), and
# WGS84 geodetic ↔ geocentric (the ellipsoid pcassoc puts surveyed heights on)
ETRF2000_TO_ITRF2014 = pyproj.Transformer.from_crs("EPSG:7930", "EPSG:7789", always_xy=True)
TO_GEOCENTRIC = pyproj.Transformer.from_crs("EPSG:4979", "EPSG:4978", always_xy=True)


def _decimal_year(epoch) -> float:
    """Year + the fraction of it elapsed at ``epoch`` (UTC)."""
    t = np.datetime64(epoch, "s")
    year = t.astype("datetime64[Y]")
    start, end = year.astype("datetime64[s]"), (year + 1).astype("datetime64[s]")
    return float(year.astype(int) + 1970 + (t - start) / (end - start))


def _surveyed_in_itrf(lon, lat, h, epoch) -> np.ndarray:
    """(N, 3) ECEF in ITRF2014 at ``epoch`` of points surveyed in ETRF2000, by pyproj."""
    x, y, z = TO_GEOCENTRIC.transform(lon, lat, h)
    year = np.full(np.shape(x), _decimal_year(epoch))
    x, y, z, _ = ETRF2000_TO_ITRF2014.transform(x, y, z, year)
    return np.column_stack([x, y, z])


def _planted_peaks(products, reflectors, rng, noise_px):
    """(product index, CR, line, pixel) of peaks that the ASAR chain (LO drift, bistatic,
    the tide's deviation from the stack mean; calibration off) brings to the true position
    minus the calibration offsets.  Made forwards, without pcassoc: the CR moved to ITRF
    at the epoch by pyproj, radar-coded on the closed-form orbit, displaced by pysolid's
    tide along the line of sight and the velocity, then the annotation's timing built
    back: the chain's t = t0 + line Δt (1 + δ) − r / c and r = c/2 (τ0 + pixel / f_s)
    (1 + δ), δ the Marinkovic & Larsen polynomial, solved for line and pixel."""
    ids = list(reflectors)
    lon, lat, h = (np.array([reflectors[i][k] for i in ids]) for k in range(3))
    epochs = [p.first_line_time for p in products]
    positions = [_surveyed_in_itrf(lon, lat, h, e) for e in epochs]
    tides = np.array([pysolid_tide_enu_m(*geodetic(x)[:2], e)
                      for x, e in zip(positions, epochs)])
    stack_mean = tides.mean(axis=0)  # estimate_calibration's stack: these epochs
    peaks = []
    for index, (product, xyz, tide) in enumerate(zip(products, positions, tides)):
        t_true, r_true = ORBIT.zero_doppler(xyz)
        speed = ORBIT.footprint_speed(xyz)
        los, along, _ = ORBIT.directions(xyz, t_true)
        rows = enu_rows(*geodetic(xyz)[:2])
        deviation = tide - stack_mean
        seen_r = r_true - R_CAL_M + np.sum(deviation * np.einsum("nij,nj->ni", rows, los), 1)
        seen_t = t_true - (A_CAL_M - np.sum(
            deviation * np.einsum("nij,nj->ni", rows, along), 1)) / speed
        scale = 1 + _marinkovic_larsen_ppm(product.first_line_time) * 1e-6
        t0 = (product.first_line_time - product.orbit.reference_time) / np.timedelta64(1, "s")
        line = (seen_t + seen_r / SPEED_OF_LIGHT_M_S - t0) / (product.line_interval_s * scale)
        pixel = (2 * seen_r / (SPEED_OF_LIGHT_M_S * scale) - product.near_range_time_s
                 ) * product.range_sampling_rate_hz
        for k, cr in enumerate(ids):
            peaks.append((index, cr, float(line[k] + rng.normal(0, noise_px)),
                          float(pixel[k] + rng.normal(0, noise_px))))
    return peaks


@pytest.fixture(scope="module")
def planted_stack():
    """18 ASAR epochs 2004-2008 (deviation mode) and five CRs surveyed in ETRF2000."""
    dates = [f"{y}-{m:02d}-15T21:20:00" for y in range(2004, 2009) for m in (1, 4, 7, 10)][:18]
    products = [at_epoch(asar_like_product(), d) for d in dates]
    reflectors = {f"CR{i}": (3.6 + 0.01 * i, 4.27 - 0.005 * i, 5.0 + i) for i in range(5)}
    return products, reflectors


@pytest.mark.parametrize("noise_px", [0.0, 0.02])
def test_planted_offsets_are_recovered(planted_stack, noise_px):
    products, reflectors = planted_stack
    rng = np.random.default_rng(7)
    peaks = _planted_peaks(products, reflectors, rng, noise_px)
    # the peaks carry pysolid's tide (the forward model's reference): so does the chain
    result = estimate_calibration(products, reflectors, peaks, Corrections(tide_model="pysolid"))
    # 3 sigma of a mean of N peaks with the planted pixel noise (plus 2 mm of modelling)
    n = len(peaks)
    base = products[0]
    range_pixel_m = SPEED_OF_LIGHT_M_S / (2 * base.range_sampling_rate_hz)
    azimuth_pixel_m = 7000.0 * base.line_interval_s
    assert result.azimuth_offset_m == pytest.approx(
        A_CAL_M, abs=0.002 + 3 * noise_px * azimuth_pixel_m / np.sqrt(n))
    assert result.range_offset_m == pytest.approx(
        R_CAL_M, abs=0.002 + 3 * noise_px * range_pixel_m / np.sqrt(n))
    assert len(result.table["cr_id"]) == len(peaks)
    if noise_px == 0.0:
        # every peak on its own, not only the mean: the forward model and the chain agree
        # to micrometres (measured 7 µm azimuth, 1 µm range)
        np.testing.assert_allclose(result.table["azimuth_difference_m"], A_CAL_M, atol=1e-4)
        np.testing.assert_allclose(result.table["range_difference_m"], R_CAL_M, atol=1e-4)
    assert "a_cal" in result.summary()


def test_bad_peaks_are_named():
    product = asar_like_product()
    with pytest.raises(InputError, match="unknown corner reflector 'CRX'"):
        estimate_calibration([product], {"CR1": (4.0, 52.0, 0.0)},
                             [(0, "CRX", 1.0, 1.0), (0, "CR1", 1.0, 1.0)])
    with pytest.raises(InputError, match="at least 2"):
        estimate_calibration([product], {"CR1": (4.0, 52.0, 0.0)}, [(0, "CR1", 1.0, 1.0)])


def test_surveyed_heights_go_to_the_orbit_frame():
    """radar_to_ecef takes reference heights in ITRF at the epoch: ETRF2000 ones are ≈ 7 mm
    lower at Delft in 2003-2008 (PROJ's ETRF2000 → ITRF2014 Helmert, called directly),
    which would move the point ≈ 1.7 cm along its range circle."""
    lon, lat, h = np.array([4.36, 4.37]), np.array([52.01, 52.0]), np.array([45.0, 0.5])
    epoch = np.datetime64("2007-02-21T10:00")
    xyz, h_itrf = surveyed_to_orbit_frame(lon, lat, h, epoch)
    expected = _surveyed_in_itrf(lon, lat, h, epoch)
    np.testing.assert_allclose(xyz, expected, rtol=0, atol=1e-6)
    expected_h = geodetic(expected)[2]
    np.testing.assert_allclose(h_itrf, expected_h, rtol=0, atol=1e-6)
    assert np.all((0.006 < expected_h - h) & (expected_h - h < 0.009))
    early = surveyed_to_orbit_frame(lon, lat, h, np.datetime64("2003-11-19"))[1]
    assert np.all(early < h_itrf)  # the gap grows with time


# --------------------------------------------------------- the real ALOS corner reflector

ALOS_CR = "corner_reflectors/isce3/calib_RSLC_ALPSRP025826990_RIO_BRANCO_CR.h5"
ALOS_CR_CSV = "corner_reflectors/isce3/Corner_Reflector_Rio_Branco_ALPSRP025826990.csv"
RSLC = "/science/LSAR/RSLC"
# the data's own references (shared/data/README.md): isce3's radar-coding of the surveyed
# CR, and the HH amplitude peak by FFT oversampling; both to 0.01 pixel
ISCE3_LINE, ISCE3_COLUMN = 50.11, 25.21
AMPLITUDE_PEAK = (50.07, 25.14)


@pytest.fixture(scope="module")
def alos_rslc():
    """The NISAR-layout RSLC chip read here (h5py): product geometry, HH chip, the CR, and
    the pixel spacing in metres from the product's own annotation (isce3's ground-track
    velocity at the CR's height times the line spacing; the slant-range spacing)."""
    h5py = pytest.importorskip("h5py")
    with h5py.File(shared_file(ALOS_CR), "r") as f:
        g = f[RSLC]
        epoch = np.datetime64(g["swaths/zeroDopplerTime"].attrs["units"].decode()
                              .removeprefix("seconds since ").replace(" ", "T"), "ns")
        orbit = Orbit(epoch, g["metadata/orbit/time"][()], g["metadata/orbit/position"][()],
                      g["metadata/orbit/velocity"][()], ALOS_CR)
        first_s = float(g["swaths/zeroDopplerTime"][0])
        line_s = float(g["swaths/zeroDopplerTimeSpacing"][()])
        near_m = float(g["swaths/frequencyA/slantRange"][0])
        spacing_m = float(g["swaths/frequencyA/slantRangeSpacing"][()])
        frequency = float(g["swaths/frequencyA/processedCenterFrequency"][()])
        heights = g["metadata/geolocationGrid/heightAboveEllipsoid"][()]
        velocity = g["metadata/geolocationGrid/groundTrackVelocity"][()][:, 0, 0]
        raw = g["swaths/frequencyA/HH"][()]
        look = g["/science/LSAR/identification/lookDirection"][()].decode().lower()
    product = SarProduct(
        sensor="GENERIC", orbit=orbit,
        first_line_time=epoch + np.timedelta64(round(first_s * 1e9), "ns"),
        line_interval_s=line_s, near_range_time_s=2 * near_m / SPEED_OF_LIGHT_M_S,
        range_sampling_rate_hz=SPEED_OF_LIGHT_M_S / (2 * spacing_m),
        wavelength_m=SPEED_OF_LIGHT_M_S / frequency, look_side=look, source=ALOS_CR)
    with open(shared_file(ALOS_CR_CSV), newline="") as f:
        row = next(csv.DictReader(f))
    cr = (float(row["Longitude (deg)"]), float(row["Latitude (deg)"]),
          float(row["Height above ellipsoid (m)"]))
    azimuth_m = float(np.interp(cr[2], heights, velocity)) * line_s
    chip = raw["r"].astype(np.float64) + 1j * raw["i"].astype(np.float64)
    return product, chip, cr, azimuth_m, spacing_m


@pytest.mark.shared_data
def test_alos_reflector_calibration_against_isce3(alos_rslc):
    """a_T − a_E and r_T − r_E of the real CR, every correction off (isce3's radar-coding
    has none): the surveyed CR must radar-code where isce3 put it, so the differences are
    (50.11 − line) and (25.21 − column) pixels of the annotation's spacing.  Peaks: the
    data README's HH amplitude peak (published) and pcassoc's complex HH peak (an input:
    its expectation still comes from isce3's numbers).  The README's amplitude peak and
    isce3 agree to better than 0.1 pixel, and so must the offsets."""
    product, chip, cr, azimuth_m, range_m = alos_rslc
    complex_peak = subpixel_peak(chip)
    measured = [AMPLITUDE_PEAK, (complex_peak.line, complex_peak.pixel)]
    peaks = [(0, "CR1", line, column) for line, column in measured]
    off = Corrections(lo_drift=False, bistatic=False, doppler_range=False,
                      fm_rate_mismatch=False, troposphere=False, ionosphere=False,
                      solid_earth_tide=False, calibration=False)
    result = estimate_calibration([product], {"CR1": cr}, peaks, off, frame="ITRF2014")
    lines, columns = np.array(measured).T
    # the references are rounded to 0.01 pixel: each difference holds to 0.01 pixel
    np.testing.assert_allclose(result.table["azimuth_difference_m"],
                               (ISCE3_LINE - lines) * azimuth_m, rtol=0, atol=0.01 * azimuth_m)
    np.testing.assert_allclose(result.table["range_difference_m"],
                               (ISCE3_COLUMN - columns) * range_m, rtol=0, atol=0.01 * range_m)
    # the published pair alone: 0.04 line (≈ 14 cm) and 0.07 column (≈ 62 cm) apart
    assert result.table["azimuth_difference_m"][0] == pytest.approx(0.04 * azimuth_m,
                                                                     abs=0.01 * azimuth_m)
    assert result.table["range_difference_m"][0] == pytest.approx(0.07 * range_m,
                                                                   abs=0.01 * range_m)
    assert abs(result.azimuth_offset_m) < 0.1 * azimuth_m
    assert abs(result.range_offset_m) < 0.1 * range_m


# --------------------------------------------------------------- the simulated experiment
# Round trips.  samples/make_asar_experiment.py made these peaks with pcassoc's own tide,
# plate motion, footprint speed and the same bistatic and LO-drift rules, so the tests
# below check the epoch table's wiring and bookkeeping (each correction's shift, what
# leaving it out does), not the models' values: those are checked above and in
# test_positioning.py against references pcassoc did not compute.


@pytest.fixture(scope="module")
def asar_delft():
    """samples/asar_delft: products, reflectors, numbered peaks, calibration, epoch table."""
    from conftest import REPO

    folder = REPO / "samples" / "asar_delft"
    reflectors = read_reflectors(folder / "corner_reflectors.csv")
    measured = read_cr_peaks(folder / "cr_peaks.csv")
    paths = sorted({p for p, _, _, _ in measured})
    products = [open_product(p) for p in paths]
    index = {p: i for i, p in enumerate(paths)}
    peaks = [(index[p], cr, line, pixel) for p, cr, line, pixel in measured]
    result = estimate_calibration(products, reflectors, peaks)
    table = correction_epoch_table(products, reflectors, peaks, calibration=result)
    truth = json.loads((folder / "truth.json").read_text())
    return products, result, table, truth


def _rows(table, left_out):
    c = table.columns
    keep = np.asarray(c["left_out"]) == left_out
    return {k: np.asarray(v)[keep] for k, v in c.items()}


def test_epoch_table_layout_and_summary(asar_delft):
    """Round trip (wiring): one row per epoch and left-out correction."""
    products, result, table, _ = asar_delft
    c = table.columns
    assert len(c["epoch"]) == len(products) * (1 + len(CORRECTION_CHAIN))
    assert set(c["left_out"]) == {NOTHING_LEFT_OUT, *CORRECTION_CHAIN}
    assert np.all(np.asarray(c["n_cr"]) == 5)
    assert list(c["correction_mode"][:8]) == ["full"] * 8  # 2003-11-19, before 2003-12-12
    text = table.summary()
    assert "44 epochs, 220 peaks" in text
    for name in CORRECTION_CHAIN:
        assert name in text


def test_leaving_a_correction_out_adds_its_shift(asar_delft):
    """Round trip (wiring): residual without a correction = residual with the whole chain
    + its shift."""
    _, _, table, _ = asar_delft
    none = _rows(table, NOTHING_LEFT_OUT)
    for name in CORRECTION_CHAIN:
        rows = _rows(table, name)
        for axis in ("azimuth", "range"):
            np.testing.assert_allclose(
                rows[f"{axis}_mean_m"] - none[f"{axis}_mean_m"], rows[f"{axis}_shift_m"],
                atol=1e-3, err_msg=f"{name} {axis}")


def test_full_chain_leaves_noise_level_residuals(asar_delft):
    """Round trip: 0.02 px of peak noise (≈ 8 cm azimuth, 16 cm range) and the 2 cm zenith
    delay deviations the chain does not know: nothing systematic left, per epoch or
    overall (the sample was made with the chain's own models)."""
    _, result, table, truth = asar_delft
    none = _rows(table, NOTHING_LEFT_OUT)
    geometry = truth["geometry"]
    sigma_a = 0.02 * geometry["azimuth_pixel_m"]
    sigma_r = np.hypot(0.02 * geometry["range_pixel_m"], 0.02 / np.cos(np.radians(24.2)))
    rms_a = np.sqrt(np.mean(none["azimuth_rms_m"] ** 2))
    rms_r = np.sqrt(np.mean(none["range_rms_m"] ** 2))
    assert 0.8 < rms_a / sigma_a < 1.25 and 0.8 < rms_r / sigma_r < 1.25
    # an epoch mean of 5 CRs scatters by sigma / sqrt(5): none beyond 4 of those
    assert np.abs(none["azimuth_mean_m"]).max() < 4 * sigma_a / np.sqrt(5)
    assert np.abs(none["range_mean_m"]).max() < 4 * sigma_r / np.sqrt(5)
    # and the offsets come back (planted: the paper's 1.58 m, 2.84 m)
    assert abs(result.azimuth_offset_m - 1.58) < 0.02
    assert abs(result.range_offset_m - 2.84) < 0.02
    calibration = _rows(table, "calibration")
    np.testing.assert_allclose(calibration["azimuth_shift_m"], result.azimuth_offset_m)
    np.testing.assert_allclose(calibration["range_shift_m"], result.range_offset_m)


def test_without_bistatic_azimuth_is_off_by_18_to_19_m(asar_delft):
    """Round trip (the sample shares the chain's bistatic rule): the table shows the
    paper's 18-19 m when the term is left out."""
    _, _, table, truth = asar_delft
    rows = _rows(table, "bistatic")
    # r / c · v_ground: ≈ 860 km / c · 6.7 km/s here; the paper: 18.5 m near, 19.5 m far
    expected = (truth["geometry"]["scene_centre_slant_range_m"] / 299_792_458.0
                * truth["geometry"]["ground_speed_m_s"])
    np.testing.assert_allclose(rows["azimuth_shift_m"], -expected, atol=0.05)
    assert np.all((18.0 < -rows["azimuth_mean_m"]) & (-rows["azimuth_mean_m"] < 19.6))
    assert np.all(rows["azimuth_rms_m"] > 18.0)
    np.testing.assert_allclose(rows["range_shift_m"], 0.0)


def test_without_lo_drift_range_follows_the_ppm_polynomial(asar_delft):
    """Round trip (the sample shares the chain's LO-drift rule); the polynomial itself is
    written out here, Marinkovic & Larsen 2015."""
    products, _, table, truth = asar_delft
    rows, none = _rows(table, "lo_drift"), _rows(table, NOTHING_LEFT_OUT)
    delta = np.array([_marinkovic_larsen_ppm(p.first_line_time) for p in products]) * 1e-6
    r = truth["geometry"]["scene_centre_slant_range_m"]
    # the CRs lie within ±1 km of the scene centre's range: δ r to a few millimetres
    np.testing.assert_allclose(rows["range_shift_m"], delta * r, atol=3e-3)
    np.testing.assert_allclose(rows["range_mean_m"] - none["range_mean_m"], delta * r,
                               atol=4e-3)
    # −1.1 ppm in 2003-11 to +0.86 ppm in 2008-06: ≈ −0.98 m to +0.74 m of range
    assert rows["range_shift_m"][0] < -0.9 and rows["range_shift_m"][-1] > 0.7
    assert np.all(np.diff(rows["range_shift_m"]) > 0)  # the drift only grows here
    assert np.sqrt(np.mean(rows["range_rms_m"] ** 2)) > 3 * np.sqrt(
        np.mean(none["range_rms_m"] ** 2))
    # the line interval scales too: line Δt δ of azimuth time, centimetres
    assert 0.03 < np.abs(rows["azimuth_shift_m"]).max() < 0.1


def test_deviation_mode_shifts_in_the_table(asar_delft):
    """Round trip (wiring): which corrections deviation mode applies, and their size."""
    products, _, table, _ = asar_delft
    tropo, tide = _rows(table, "troposphere"), _rows(table, "solid_earth_tide")
    full = tropo["correction_mode"] == "full"
    # the full standard-atmosphere delay only before 2003-12-12; after it nothing is known
    assert np.all((-2.8 < tropo["range_shift_m"][full]) & (tropo["range_shift_m"][full] < -2.4))
    np.testing.assert_array_equal(tropo["range_shift_m"][~full], 0.0)
    np.testing.assert_array_equal(_rows(table, "ionosphere")["range_shift_m"][~full], 0.0)
    # tide − stack mean: centimetres per epoch, averaging to nothing over the stack
    deviation = tide["range_shift_m"][~full]
    assert deviation.std() > 0.03 and abs(deviation.mean()) < 0.01
    # plate motion: ETRF2000 drifts from ITRF2014 by ≈ 2.4 cm/yr, mostly along track here
    plate = _rows(table, "plate_motion")
    years = np.array([epoch_year(p.first_line_time) for p in products])
    slope = np.polyfit(years, np.hypot(plate["azimuth_shift_m"], plate["range_shift_m"]), 1)[0]
    assert 0.015 < slope < 0.03


def test_a_correction_the_products_do_not_allow_is_said_in_the_summary(planted_stack):
    """Sentinel-1 products without the bistatic keys (rank, PRI, mid-swath time): the term
    is not applied, and the calibration says on how many epochs and why."""
    import dataclasses

    products, reflectors = planted_stack
    s1 = [dataclasses.replace(p, sensor="SENTINEL-1A", metadata={}) for p in products[:3]]
    peaks = [(k, cr, 1000.0 + k, 2000.0 + 3 * k) for k in range(3) for cr in reflectors]
    result = estimate_calibration(s1, reflectors, peaks, Corrections(tide_model="pysolid"))
    count, total, reason = result.skipped["bistatic"]
    assert (count, total) == (3, 3) and "bistaticDelayCorrectionApplied" in reason
    assert "NOT APPLIED: bistatic on 3 of 3 epochs" in result.summary()


def test_platforms_of_one_mission_get_their_own_offsets(planted_stack):
    """Alternate epochs from two platforms whose peaks differ by a planted 0.34 m in
    azimuth (about one line here: shifted by hand) get one offset each, and a profile made
    from the result applies each platform's own."""
    import dataclasses

    from pcassoc.sar.sensors import sensor_profile

    products, reflectors = planted_stack
    rng = np.random.default_rng(7)
    peaks = _planted_peaks(products, reflectors, rng, 0.0)
    named = [dataclasses.replace(p, sensor="ENVISAT-ASAR-B" if k % 2 else "ENVISAT-ASAR")
             for k, p in enumerate(products)]
    # platform B's peaks a line later: its azimuth offset is a line's ground distance less
    line_m = 7000.0 * products[0].line_interval_s
    shifted = [(k, cr, line + (1.0 if k % 2 else 0.0), pixel) for k, cr, line, pixel in peaks]
    result = estimate_calibration(named, reflectors, shifted, Corrections(tide_model="pysolid"))
    assert set(result.by_platform) == {"ENVISAT-ASAR", "ENVISAT-ASAR-B"}
    a_a, _, r_a, _, n_a = result.by_platform["ENVISAT-ASAR"]
    a_b, _, r_b, _, n_b = result.by_platform["ENVISAT-ASAR-B"]
    assert n_a + n_b == len(peaks)
    assert a_a == pytest.approx(A_CAL_M, abs=0.002)
    assert a_a - a_b == pytest.approx(line_m, rel=0.1)  # a line at ≈ 7 km/s footprint speed
    assert r_a == pytest.approx(r_b, abs=0.002)
    assert "ENVISAT-ASAR-B: a_cal" in result.summary()
    profile = result.profile(sensor_profile("ENVISAT-ASAR"))
    assert profile.calibration_m("envisat-asar-b") == pytest.approx((a_b, r_b))
    assert profile.calibration_m("ENVISAT-ASAR") == pytest.approx((a_a, r_a))
    assert set(result.table["sensor"]) == {"ENVISAT-ASAR", "ENVISAT-ASAR-B"}
