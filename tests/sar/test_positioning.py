"""The correction chain against references pcassoc did not compute.

Expected values come from the closed-form circular orbit of ``reference_geometry`` (zero
Doppler, line of sight, footprint speed), pyproj, pysolid, and published rules written out
here: SNAP's ENVISAT/ERS bistatic convention, the Marinkovic & Larsen LO-drift polynomial
and MintPy's sign for it, the paper's bistatic figures and its Table I.
"""

from __future__ import annotations

import dataclasses
import logging

import numpy as np
import pytest

from conftest import shared_file
from pcassoc.errors import InputError
from pcassoc.sar.corrections import same_pass_epochs
from pcassoc.sar.covariance import jacobian_from_geometry
from pcassoc.sar.positioning import Corrections, ground_speed_m_s, radar_to_ecef
from pcassoc.sar.products import read_sentinel1
from pcassoc.sar.sensors import sensor_profile
from reference_geometry import (
    SPEED_OF_LIGHT_M_S,
    CircularOrbit,
    annotated_range_m,
    asar_like_product,
    at_epoch,
    enu_rows,
    geodetic,
    pysolid_tide_enu_m,
)

# the tide checks project pysolid's displacement (the reference here): the chain uses it too
NONE = Corrections(lo_drift=False, bistatic=False, doppler_range=False, fm_rate_mismatch=False,
                   troposphere=False, ionosphere=False,
                   solid_earth_tide=False, calibration=False, tide_model="pysolid")
S1_ANNOTATION = "sar/s1_sarsen/s1a-iw1-slc-vv-20220104t170558-20220104t170623-041314-04e951-004.xml"
ORBIT = CircularOrbit()
# ENVISAT flies ≈ 782 km up: its footprint speed, ≈ 6.6 km/s, is the paper's v_fp
ENVISAT_ORBIT = CircularOrbit(altitude_m=782e3)


def _annotated_time_s(product, line):
    """Annotated azimuth time of lines, seconds in the orbit's time: t0 + line · Δt."""
    t0 = (product.first_line_time - product.orbit.reference_time) / np.timedelta64(1, "s")
    return t0 + np.asarray(line) * product.line_interval_s


def _marinkovic_larsen_ppm(epoch):
    """ASAR LO drift δ (ppm), Marinkovic & Larsen 2015: 0.7037 + 0.3266 Δy − 0.01481 Δy²
    + 0.00348 Δy³, Δy in years of 365.25 days since 2008-01-01."""
    dy = (np.datetime64(epoch, "s") - np.datetime64("2008-01-01T00:00:00", "s")) / (
        np.timedelta64(86400, "s") * 365.25)
    return 0.7037 + 0.3266 * dy - 0.01481 * dy**2 + 0.00348 * dy**3


def _enu(vectors, xyz):
    """(N, 3) ECEF vectors in the local east, north, up frame of each point."""
    lon, lat, _ = geodetic(xyz)
    return np.einsum("nij,nj->ni", enu_rows(lon, lat), vectors)


def test_no_correction_is_plain_geocoding():
    """With every correction off the point lies where the annotation puts it: its
    closed-form zero-Doppler time and range are the annotated ones."""
    product = asar_like_product()
    line, pixel = np.array([100.0, 2000.0]), np.array([50.0, 3000.0])
    plain = radar_to_ecef(product, line, pixel, np.zeros(2), 0.0, NONE)
    t, r = ORBIT.zero_doppler(plain.xyz_ecef)
    np.testing.assert_allclose(t, _annotated_time_s(product, line), rtol=0, atol=1e-8)
    np.testing.assert_allclose(r, annotated_range_m(product, pixel), rtol=0, atol=1e-4)
    np.testing.assert_allclose(geodetic(plain.xyz_ecef)[2], 0.0, atol=1e-4)
    assert plain.range_shift_m == {} and plain.azimuth_shift_m == {}


def test_each_correction_moves_by_its_amount():
    product = asar_like_product()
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
    product = asar_like_product()
    profile = sensor_profile("SENTINEL-1")
    result = radar_to_ecef(product, np.array([10.0]), np.array([10.0]), np.zeros(1), 0.0,
                           Corrections(solid_earth_tide=False), profile)
    assert -3.5 < result.range_shift_m["troposphere"][0] < -2.0
    assert -0.3 < result.range_shift_m["ionosphere"][0] < 0.0
    assert "bistatic" not in result.azimuth_shift_m


def test_measured_atmosphere_replaces_the_models_and_is_named():
    """A zenith delay and a TEC for the epoch's date replace the standard atmosphere and
    the 10 TECU; TEC maps replace both TECs; the positions say which model was used.
    Expected values: ZTD / cos θ, and the ionosphere's own thin-shell formula at the TEC
    given (the model itself is tested in test_corrections.py)."""
    from pcassoc.sar.corrections import ionospheric_slant_delay_m
    from pcassoc.sar.corrections.tec_maps import TecMaps
    from pcassoc.sar.covariance import look_angles

    product = asar_like_product()
    profile = sensor_profile("SENTINEL-1")  # "full" mode, no other timing term
    day = str(product.first_line_time)[:10]
    line, pixel = np.array([10.0]), np.array([10.0])
    plain = radar_to_ecef(product, line, pixel, np.zeros(1), 0.0,
                          Corrections(solid_earth_tide=False), profile)
    assert plain.models == {"troposphere": "Saastamoinen, standard atmosphere",
                            "ionosphere": "10 TECU (default)"}
    given = radar_to_ecef(product, line, pixel, np.zeros(1), 0.0, Corrections(
        solid_earth_tide=False, zenith_delay_m={day: 2.31}, tec_tecu={day: 23.0}), profile)
    _, incidence = look_angles(product.orbit, plain.azimuth_time_s, plain.xyz_ecef)
    cos = np.cos(np.radians(incidence[0]))
    assert given.range_shift_m["troposphere"][0] == pytest.approx(-2.31 / cos, abs=2e-4)
    frequency = 299792458.0 / product.wavelength_m
    assert given.range_shift_m["ionosphere"][0] == pytest.approx(
        -float(ionospheric_slant_delay_m(incidence[0], frequency, 23.0)), abs=2e-4)
    assert given.models["troposphere"].startswith("measured zenith delay 2.3100 m")
    assert given.models["ionosphere"] == "23 TECU (epoch table)"
    other_day = radar_to_ecef(product, line, pixel, np.zeros(1), 0.0, Corrections(
        solid_earth_tide=False, tec_tecu={"1999-01-01": 23.0}), profile)
    assert "not in the TEC table" in other_day.models["ionosphere"]
    epochs = product.first_line_time + np.array([-3600, 3600], dtype="timedelta64[s]")
    flat = TecMaps(epochs.astype("datetime64[ns]"), np.array([-90.0, 90.0]),
                   np.array([-180.0, 180.0]), np.full((2, 2, 2), 31.0), 450e3, 6371e3,
                   "flat.inx")
    mapped = radar_to_ecef(product, line, pixel, np.zeros(1), 0.0, Corrections(
        solid_earth_tide=False, tec_tecu={day: 23.0}, tec_maps=flat), profile)
    assert mapped.range_shift_m["ionosphere"][0] == pytest.approx(
        -float(ionospheric_slant_delay_m(incidence[0], frequency, 31.0)), abs=2e-4)
    assert mapped.models["ionosphere"].startswith("TEC maps flat.inx: 31.0 TECU")


def test_bad_rows_are_named():
    product = asar_like_product()
    with pytest.raises(InputError, match="row 1"):
        radar_to_ecef(product, np.array([1.0, np.nan]), np.array([1.0, 2.0]), np.zeros(2), 0.0)


@pytest.mark.parametrize("sensor", ["ENVISAT-ASAR", "ERS-2"])
def test_bistatic_follows_snaps_envisat_and_ers_convention(sensor):
    """SNAP's range-Doppler geocoding (ENVISAT and ERS, every mission but Sentinel-1,
    TerraSAR-X, COSMO-SkyMed and RADARSAT-2) puts a point of zero-Doppler time t_zd on the
    line of time t_zd + r / c: zero-Doppler time = annotated time − r / c."""
    product = asar_like_product(sensor=sensor)
    line, pixel = np.array([500.0, 1500.0, 2500.0]), np.array([0.0, 2900.0, 5760.0])
    only = dataclasses.replace(NONE, bistatic=True)
    got = radar_to_ecef(product, line, pixel, np.zeros(3), 0.0, only)
    r = annotated_range_m(product, pixel)
    expected_s = _annotated_time_s(product, line) - r / SPEED_OF_LIGHT_M_S
    np.testing.assert_allclose(got.azimuth_time_s, expected_s, rtol=0, atol=1e-9)
    np.testing.assert_allclose(got.slant_range_m, r, rtol=0, atol=1e-6)
    # the geocoded point agrees: its closed-form zero-Doppler time is the corrected one
    np.testing.assert_allclose(ORBIT.zero_doppler(got.xyz_ecef)[0], expected_s, atol=1e-8)
    # and the shift reported in metres is r / c times the footprint speed, backwards
    speed = ORBIT.footprint_speed(got.xyz_ecef)
    np.testing.assert_allclose(got.azimuth_shift_m["bistatic"],
                               -r / SPEED_OF_LIGHT_M_S * speed, rtol=1e-5)


def test_bistatic_shift_is_the_papers_18_to_19_m():
    """ASAR IS2, r ≈ 830–875 km, v_fp ≈ 6.6 km/s: ≈ 18.4–19.3 m along track (the paper:
    ≈ 18.5 m near range, ≈ 19.5 m far range), against the flight direction."""
    product = asar_like_product(ENVISAT_ORBIT)
    pixel = np.array([0.0, 45e3 / (SPEED_OF_LIGHT_M_S / 2 / product.range_sampling_rate_hz)])
    line = np.array([1000.0, 1000.0])
    plain = radar_to_ecef(product, line, pixel, np.zeros(2), 0.0, NONE)
    moved = radar_to_ecef(product, line, pixel, np.zeros(2), 0.0,
                          dataclasses.replace(NONE, bistatic=True))
    np.testing.assert_allclose(plain.slant_range_m, [830e3, 875e3], atol=1.0)
    shift = moved.azimuth_shift_m["bistatic"]
    assert -18.7 < shift[0] < -18.3 and -19.6 < shift[1] < -19.2
    # the point itself moves by that much, backwards along the orbit velocity
    _, velocity = ENVISAT_ORBIT.state(ENVISAT_ORBIT.zero_doppler(plain.xyz_ecef)[0])
    step = moved.xyz_ecef - plain.xyz_ecef
    along = np.sum(step * velocity, axis=1) / np.linalg.norm(velocity, axis=1)
    np.testing.assert_allclose(along, shift, rtol=2e-3)


@pytest.mark.parametrize("epoch", ["2003-11-19T21:20:00", "2007-02-21T21:20:00",
                                   "2010-06-30T21:20:00"])
def test_lo_drift_is_the_marinkovic_larsen_polynomial(epoch):
    """Every instrument timing scaled by 1 + δ: range by r δ, the line interval too."""
    product = at_epoch(asar_like_product(), epoch)
    line, pixel = np.array([1000.0, 3000.0]), np.array([2500.0, 100.0])
    only = dataclasses.replace(NONE, lo_drift=True)
    got = radar_to_ecef(product, line, pixel, np.zeros(2), 0.0, only)
    delta = _marinkovic_larsen_ppm(product.first_line_time) * 1e-6  # line 0, 60 s in
    r = annotated_range_m(product, pixel)
    np.testing.assert_allclose(got.slant_range_m, r * (1 + delta), rtol=0, atol=1e-6)
    np.testing.assert_allclose(got.range_shift_m["lo_drift"], r * delta, rtol=1e-9)
    t0 = _annotated_time_s(product, 0.0)
    np.testing.assert_allclose(got.azimuth_time_s,
                               t0 + line * product.line_interval_s * (1 + delta),
                               rtol=0, atol=1e-10)
    speed = ORBIT.footprint_speed(got.xyz_ecef)
    np.testing.assert_allclose(got.azimuth_shift_m["lo_drift"],
                               line * product.line_interval_s * delta * speed, rtol=1e-5)


def test_lo_drift_sign_agrees_with_mintpy():
    """MintPy's ``correct_local_oscilator_drift`` (after Marinkovic & Larsen 2013) removes
    from a time series (positive: towards the satellite) a ramp of +3.87e-7 · Δr per year,
    Δr the range distance from the reference pixel: a fixed target's annotated range
    shortens with time, the more the farther it is.  Plant two fixed targets 45 km apart
    that way over 2006-02 → 2007-02 and correct them: their range difference stays put to
    within the two models' rates (the cubic's slope here is 0.396 ppm/yr, 2 % above
    MintPy's); the opposite sign would double the 1.7 cm drift instead."""
    mintpy_per_year = 3.87e-7
    near, far = np.array([0.0]), np.array([45e3 / (SPEED_OF_LIGHT_M_S / 2 / 19.20768e6)])
    only = dataclasses.replace(NONE, lo_drift=True)
    ranges = []
    for epoch, years in (("2006-02-21T21:20:00", 0.0), ("2007-02-21T21:20:00", 1.0)):
        product = at_epoch(asar_like_product(), epoch)
        spacing_m = SPEED_OF_LIGHT_M_S / 2 / product.range_sampling_rate_hz
        separation = annotated_range_m(product, far) - annotated_range_m(product, near)
        apparent_m = mintpy_per_year * separation * years  # towards the satellite
        pixel = np.concatenate([near, far - apparent_m / spacing_m])
        got = radar_to_ecef(product, np.array([1000.0, 1000.0]), pixel, np.zeros(2), 0.0, only)
        ranges.append(got.slant_range_m[1] - got.slant_range_m[0])
    drift = mintpy_per_year * 45e3
    assert abs(ranges[1] - ranges[0]) < 0.1 * drift


def _line_of_sight_enu(positions):
    """(N, 3) ENU unit vectors of range (sensor to target) and azimuth (orbit velocity)
    at the positions, from the closed-form orbit."""
    t, _ = ORBIT.zero_doppler(positions.xyz_ecef)
    los, along, _ = ORBIT.directions(positions.xyz_ecef, t)
    return _enu(los, positions.xyz_ecef), _enu(along, positions.xyz_ecef)


def test_tide_in_full_mode_is_pysolids_displacement_on_the_line_of_sight():
    """The tide moves the target by d (ENU, pysolid); the measured range is longer by
    d · r̂ and the azimuth later by d · â, which the chain removes."""
    product = asar_like_product()
    line, pixel = np.array([1000.0, 2000.0]), np.array([2500.0, 100.0])
    tide_only = dataclasses.replace(NONE, solid_earth_tide=True)
    full = radar_to_ecef(product, line, pixel, np.zeros(2), 0.0, tide_only,
                         sensor_profile("SENTINEL-1"))
    lon, lat, _ = geodetic(full.xyz_ecef)
    d = pysolid_tide_enu_m(lon, lat, "2007-02-21T21:21:00")  # the first line, 60 s in
    los, along = _line_of_sight_enu(full)
    np.testing.assert_allclose(full.range_shift_m["solid_earth_tide"],
                               -np.sum(d * los, axis=1), rtol=0, atol=2e-5)
    np.testing.assert_allclose(full.azimuth_shift_m["solid_earth_tide"],
                               -np.sum(d * along, axis=1), rtol=0, atol=2e-5)
    assert np.abs(d).max() > 0.05  # decimetres of tide: the check has something to see


def test_deviation_mode_removes_only_the_tide_deviation():
    """ASAR after 2003-12-12: tide(epoch) − mean tide over the stack, both from pysolid.
    A stack of the epoch alone leaves nothing."""
    product = asar_like_product()
    line, pixel = np.array([1000.0, 2000.0]), np.array([2500.0, 100.0])
    tide_only = dataclasses.replace(NONE, solid_earth_tide=True)
    epoch = product.first_line_time
    alone = radar_to_ecef(product, line, pixel, np.zeros(2), 0.0,
                          dataclasses.replace(tide_only, tide_mean_epochs=(epoch,)))
    np.testing.assert_allclose(alone.range_shift_m["solid_earth_tide"], 0.0, atol=1e-12)
    np.testing.assert_allclose(alone.azimuth_shift_m["solid_earth_tide"], 0.0, atol=1e-12)
    stack = [f"2007-{month:02d}-{day:02d}T21:21:00" for month in (1, 2, 3, 4)
             for day in (3, 14, 25)]
    got = radar_to_ecef(product, line, pixel, np.zeros(2), 0.0,
                        dataclasses.replace(tide_only, tide_mean_epochs=tuple(
                            np.datetime64(s, "ns") for s in stack)))
    lon, lat, _ = geodetic(got.xyz_ecef)
    mean = np.mean([pysolid_tide_enu_m(lon, lat, s) for s in stack], axis=0)
    deviation = pysolid_tide_enu_m(lon, lat, "2007-02-21T21:21:00") - mean
    los, along = _line_of_sight_enu(got)
    np.testing.assert_allclose(got.range_shift_m["solid_earth_tide"],
                               -np.sum(deviation * los, axis=1), rtol=0, atol=2e-5)
    np.testing.assert_allclose(got.azimuth_shift_m["solid_earth_tide"],
                               -np.sum(deviation * along, axis=1), rtol=0, atol=2e-5)
    assert np.abs(np.sum(mean * los, axis=1)).max() > 0.01  # the mean matters: centimetres


def test_deviation_mode_default_stack_wiring():
    """Wiring: without ``tide_mean_epochs`` the mean is taken over ``same_pass_epochs``."""
    product = asar_like_product()
    line, pixel = np.array([1000.0]), np.array([2500.0])
    tide_only = dataclasses.replace(NONE, solid_earth_tide=True)
    default = radar_to_ecef(product, line, pixel, np.zeros(1), 0.0, tide_only)
    given = radar_to_ecef(product, line, pixel, np.zeros(1), 0.0, dataclasses.replace(
        tide_only, tide_mean_epochs=tuple(same_pass_epochs(product.first_line_time))))
    np.testing.assert_array_equal(default.range_shift_m["solid_earth_tide"],
                                  given.range_shift_m["solid_earth_tide"])


def test_jacobian_is_table_one_of_the_paper():
    """Table I (docs/method.md §3), right-looking, with heading and incidence measured on the
    closed-form geometry: ∂(e, n, h)/∂r = (cos α sin θ, −sin α sin θ, −cos θ),
    ∂/∂a = (sin α, cos α, 0), ∂/∂c = (cos α cos θ, −sin α cos θ, sin θ).  Its signs are
    the paper's look direction; the columns are also checked against the geometry
    itself (range away from the sensor, azimuth along the velocity, cross range up).
    Table I takes the velocity as horizontal: it holds to the velocity's vertical
    component τ at the target."""
    product = asar_like_product()
    line, pixel = np.array([0.0, 10000.0, 20000.0]), np.array([0.0, 2900.0, 5760.0])
    positions = radar_to_ecef(product, line, pixel, np.zeros(3), 30.0, NONE)
    xyz, t = positions.xyz_ecef, positions.azimuth_time_s
    got = jacobian_from_geometry(product.orbit, t, xyz)
    los, along, up = ORBIT.directions(xyz, ORBIT.zero_doppler(xyz)[0])
    cross = np.cross(los, along)
    cross *= np.sign(np.sum(cross * up, axis=1))[:, None]
    geometry = np.stack([_enu(los, xyz), _enu(along, xyz), _enu(cross, xyz)], axis=-1)
    np.testing.assert_allclose(got, geometry, atol=1e-8)
    v = _enu(along, xyz)
    alpha = np.arctan2(v[:, 0], v[:, 1])  # heading, clockwise from north
    theta = np.arccos(np.sum(-los * up, axis=1))  # incidence
    ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
    table = np.stack([np.stack([ca * st, -sa * st, -ct], axis=-1),
                      np.stack([sa, ca, 0 * ca], axis=-1),
                      np.stack([ca * ct, -sa * ct, st], axis=-1)], axis=-1)
    tau = np.abs(v[:, 2])
    np.testing.assert_array_less(np.abs(got - table).max(axis=(1, 2)), tau + 1e-6)


def test_measured_delay_deviation_is_removed_in_deviation_mode():
    product = asar_like_product()
    line, pixel = np.array([1000.0]), np.array([2500.0])
    date = str(product.first_line_time.astype("datetime64[D]"))
    tropo = dataclasses.replace(NONE, troposphere=True)
    plain = radar_to_ecef(product, line, pixel, np.zeros(1), 0.0, tropo)
    assert "troposphere" not in plain.range_shift_m  # deviation mode, nothing known
    for deviation in (0.03, {date: 0.03, "2001-01-01": 1.0}):
        got = radar_to_ecef(product, line, pixel, np.zeros(1), 0.0,
                            dataclasses.replace(tropo, zenith_delay_deviation_m=deviation))
        # the incidence from the closed-form geometry: 1 / cos θ maps zenith to slant
        los, _, up = ORBIT.directions(got.xyz_ecef, ORBIT.zero_doppler(got.xyz_ecef)[0])
        cos_incidence = np.sum(-los * up, axis=1)
        assert got.range_shift_m["troposphere"][0] == pytest.approx(
            -0.03 / cos_incidence[0], rel=1e-6)
        assert got.slant_range_m[0] == pytest.approx(
            plain.slant_range_m[0] + got.range_shift_m["troposphere"][0], abs=1e-9)
    other_day = dataclasses.replace(tropo, zenith_delay_deviation_m={"2001-01-01": 1.0})
    assert "troposphere" not in radar_to_ecef(product, line, pixel, np.zeros(1), 0.0,
                                              other_day).range_shift_m


@pytest.mark.parametrize(("kwargs", "message"), [
    (dict(zenith_delay_deviation_m="wet"), "expected metres"),
    (dict(zenith_delay_deviation_m=np.inf), "finite"),
    (dict(zenith_delay_deviation_m={"21 Feb": 0.01}), "YYYY-MM-DD"),
    (dict(tide_mean_epochs=("soon",)), "tide_mean_epochs"),
])
def test_bad_correction_inputs_are_named(kwargs, message):
    with pytest.raises(InputError, match=message):
        Corrections(**kwargs)


@pytest.mark.shared_data
def test_s1_bistatic_moves_targets_along_track_by_the_predicted_amount(caplog):
    """Real IW1 annotation; the IPF's reference (mid-IW2, not in ../shared) is stood in for
    by IW1's own mid-swath range time, put into the metadata by hand.  The time shift is
    checked against s1-reader's formula written out here; its conversion to metres uses
    pcassoc's own ``ground_speed_m_s`` and the metres listed are regression values, so
    that part is wiring."""
    alone = read_sentinel1(shared_file(S1_ANNOTATION))
    rate = alone.range_sampling_rate_hz
    tau_mid = alone.near_range_time_s + 0.5 * alone.n_pixels / rate
    product = dataclasses.replace(
        alone, metadata={**alone.metadata, "mid_swath_range_time_s": tau_mid})
    line = np.array([700.0, 700.0, 700.0])  # inside the first burst, where line_to_time holds
    pixel = np.array([0.0, alone.n_pixels / 2, alone.n_pixels - 1.0])
    zeros = np.zeros(3)
    only = dataclasses.replace(NONE, bistatic=True)
    base = radar_to_ecef(product, line, pixel, zeros, 0.0, NONE)
    moved = radar_to_ecef(product, line, pixel, zeros, 0.0, only)
    # the predicted time shift τ/2 + τ_mid/2 − rank·PRI, from the annotation's values
    tau = alone.near_range_time_s + pixel / rate
    predicted_s = 0.5 * tau + 0.5 * tau_mid - 9 * 5.823674372819869e-04
    np.testing.assert_allclose(moved.azimuth_time_s - base.azimuth_time_s, predicted_s,
                               rtol=1e-9)
    np.testing.assert_allclose(moved.slant_range_m, base.slant_range_m, rtol=0, atol=0)
    # ... becomes Δt × ground speed along track (a few metres, growing with range)
    speed = ground_speed_m_s(product, base.azimuth_time_s, base.xyz_ecef)
    assert np.all((speed > 6500) & (speed < 7300))
    step = moved.xyz_ecef - base.xyz_ecef
    distance = np.linalg.norm(step, axis=1)
    np.testing.assert_allclose(distance, predicted_s * speed, rtol=2e-3)
    # (the chain takes the speed at the shifted time: the same to 1e-8)
    np.testing.assert_allclose(moved.azimuth_shift_m["bistatic"], predicted_s * speed,
                               rtol=1e-6)
    np.testing.assert_allclose(distance, [1.25, 1.84, 2.44], atol=0.01)  # at ≈ 6.8 km/s
    # forward: along the flight direction, at the same range
    _, velocity = product.orbit.interpolate(base.azimuth_time_s)
    along = np.sum(step * velocity, axis=1) / (distance * np.linalg.norm(velocity, axis=1))
    assert np.all(along > 0.97)
    # the annotation read alone (no IW2 beside it): no correction, and it says so, as a
    # warning and in the result
    with caplog.at_level(logging.WARNING, logger="pcassoc.sar.positioning"):
        plain = radar_to_ecef(alone, line, pixel, zeros, 0.0, only)
    assert "bistatic" not in plain.azimuth_shift_m
    np.testing.assert_allclose(plain.xyz_ecef, base.xyz_ecef, atol=1e-6)
    assert plain.skipped == {"bistatic": "mid_swath_range_time_s not in the product metadata"}
    assert "the bistatic correction is not applied: mid_swath_range_time_s" in caplog.text
    assert any(r.levelno == logging.WARNING for r in caplog.records)
    assert moved.skipped == {}
    # and the switch turns it off
    assert "bistatic" not in radar_to_ecef(product, line, pixel, zeros, 0.0, NONE).azimuth_shift_m
