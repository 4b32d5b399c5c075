"""ENVISAT / ERS reader: a real header-only ASAR IMS product (pyroSAR tests), bad inputs."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import one_line, shared_file
from pcassoc.constants import SPEED_OF_LIGHT_M_S
from pcassoc.errors import InputError, ProductError
from pcassoc.geodesy.ecef import geodetic_to_ecef
from pcassoc.sar.products.envisat import read_envisat

ASAR = ("sar/envisat_pyrosar/ASA_IMS_1PNESA20040703_205338_000000182028_00172_12250_"
        "00001672562030318361237.N1")

pytestmark = pytest.mark.shared_data


@pytest.fixture(scope="module")
def asar_path():
    return shared_file(ASAR)


@pytest.fixture(scope="module")
def product(asar_path):
    return read_envisat(asar_path)


# ------------------------------------------------------------------------- header values

def test_header_values(product):
    meta = product.metadata
    assert meta["PRODUCT"] == "ASA_IMS_1PNESA20040703_205338_000000182028_00172_12250_0000.N1"
    assert product.sensor == "ENVISAT-ASAR"
    assert meta["absolute_orbit"] == 12250
    assert meta["relative_orbit"] == 172
    assert meta["pass"] == "ASCENDING"
    assert meta["swath"] == "IS2"
    assert meta["polarisation"] == "V/V"
    assert meta["SPH_SIZE"] == 6099 and meta["units"]["SPH_SIZE"] == "bytes"
    assert meta["FIRST_NEAR_LAT"] == 41453451 and meta["units"]["FIRST_NEAR_LAT"] == "10-6degN"
    assert meta["DSD"]["GEOLOCATION GRID ADS"]["NUM_DSR"] == 13
    assert product.look_side == "right"
    assert (product.n_lines, product.n_pixels) == (30308, 5177)
    assert product.source.endswith(".N1")


def test_timing_and_sampling(product):
    assert product.first_line_time == np.datetime64("2004-07-03T20:53:38.232230", "ns")
    assert product.metadata["last_line_time"] == np.datetime64("2004-07-03T20:53:56.573257", "ns")
    # the SPH's ASCII value, consistent with first/last line times and 1/PRF
    assert product.line_interval_s == pytest.approx(6.05174631e-4, rel=1e-9)
    span_s = (product.metadata["last_line_time"] - product.first_line_time) / np.timedelta64(1, "s")
    assert span_s / (product.n_lines - 1) == pytest.approx(product.line_interval_s, rel=1e-7)
    assert 1.0 / product.metadata["prf_hz"] == pytest.approx(product.line_interval_s, rel=1e-6)
    assert product.range_sampling_rate_hz == pytest.approx(19.20768e6)
    assert product.near_range_time_s == pytest.approx(5_525_977.5e-9, abs=1e-12)


def test_wavelength_and_terrain_height(product):
    assert product.wavelength_m == pytest.approx(0.0562, abs=1e-4)
    assert product.wavelength_m == pytest.approx(SPEED_OF_LIGHT_M_S / 5.331004416e9)
    assert product.metadata["terrain_height_m"] == pytest.approx(276.73, abs=0.01)
    np.testing.assert_array_equal(product.geolocation.height, product.metadata["terrain_height_m"])


def test_five_plausible_state_vectors_around_the_scene(product):
    orbit = product.orbit
    assert len(orbit.time_s) == 5
    radius = np.linalg.norm(orbit.position_m, axis=1)
    speed = np.linalg.norm(orbit.velocity_m_s, axis=1)
    np.testing.assert_allclose(radius, 7.15e6, rtol=0.01)
    np.testing.assert_allclose(speed, 7.5e3, rtol=0.02)
    times = orbit.datetimes(orbit.time_s)
    assert np.all(np.abs(times - product.first_line_time) < np.timedelta64(5, "m"))
    # the vectors span exactly the scene: first and last zero-Doppler times
    assert times[0] == product.first_line_time
    assert times[-1] == product.metadata["last_line_time"]
    # velocities are consistent with the positions (finite differences of the positions)
    mean_velocity = np.diff(orbit.position_m, axis=0) / np.diff(orbit.time_s)[:, None]
    mid_velocity = 0.5 * (orbit.velocity_m_s[1:] + orbit.velocity_m_s[:-1])
    np.testing.assert_allclose(mean_velocity, mid_velocity, atol=0.5)


def test_heading_of_an_ascending_pass(product):
    # ascending, right-looking: slightly west of north; the nadir track (annotated
    # sub-satellite heading, about -14.3 deg) turns towards north at the scene centre
    assert -20.0 < product.heading_deg < -5.0
    sub_sat = product.metadata["SUB_SAT_TRACK_DEG"]
    assert len(sub_sat) == 13 and np.all((-15 < sub_sat) & (sub_sat < -14))
    assert product.heading_deg == pytest.approx(-12.06, abs=0.05)


# ------------------------------------------------------------------------ geolocation grid

def test_grid_size(product):
    grid = product.geolocation_grid()
    # 13 granules, their first and last lines, 11 tie points each
    assert len(grid) == 13 * 2 * 11
    lines = np.unique(grid.line)
    assert len(lines) == 26 and lines[0] == 0 and lines[-1] == product.n_lines - 1
    np.testing.assert_array_equal(np.unique(grid.pixel), [0, 518, 1036, 1554, 2072, 2588,
                                                          3108, 3626, 4144, 4662, 5176])
    for column in ("azimuth_time", "slant_range", "lat", "lon", "height", "line", "pixel"):
        assert grid[column].shape == (len(grid),)


def test_example_tie_point(product):
    grid = product.geolocation
    k = 0  # the first tie point: first line, near range
    assert grid.azimuth_time[k] == np.datetime64("2004-07-03T20:53:38.232230", "ns")
    assert abs(grid.azimuth_time[k] - np.datetime64("2004-07-03T20:53:38.232230", "ns")) \
        < np.timedelta64(1, "us")
    assert grid.slant_range[k] == pytest.approx(0.5 * SPEED_OF_LIGHT_M_S * 5_525_977.5e-9, abs=1e-6)
    assert grid.lat[k] == pytest.approx(41.453451, abs=1e-6)
    assert grid.lon[k] == pytest.approx(11.945478, abs=1e-6)
    assert (grid.line[k], grid.pixel[k]) == (0.0, 0.0)
    assert product.metadata["FIRST_NEAR_LAT"] * 1e-6 == pytest.approx(grid.lat[k], abs=1e-9)


def test_tie_points_match_image_coordinates(product):
    grid = product.geolocation
    np.testing.assert_allclose(product.range_to_pixel(grid.slant_range), grid.pixel, atol=0.01)
    np.testing.assert_allclose(product.time_to_line(grid.azimuth_time), grid.line, atol=0.01)


def test_tie_points_agree_with_the_orbit_at_the_terrain_height(product):
    """Range and zero-Doppler of every tie point against the annotated orbit."""
    grid = product.geolocation
    target = geodetic_to_ecef(grid.lon, grid.lat, grid.height)
    position, velocity = product.orbit.interpolate(product.orbit.seconds(grid.azimuth_time))
    los = target - position
    range_error = np.linalg.norm(los, axis=1) - grid.slant_range
    along_track = np.sum(los * velocity, axis=1) / np.linalg.norm(velocity, axis=1)
    assert np.abs(range_error).max() < 0.2  # metres; lat/lon are rounded to 1e-6 deg
    assert np.abs(along_track).max() < 0.5  # metres
    # right-looking: the target lies to the right of the velocity (down is -position)
    right = np.cross(velocity, position)
    assert np.all(np.sum(los * right, axis=1) > 0)


# -------------------------------------------------------------------------- ERS naming

def test_ers_products_are_named_from_the_product_name(asar_path, tmp_path):
    data = bytearray(asar_path.read_bytes())
    old = b'PRODUCT="ASA_IMS_1PNESA20040703_205338_000000182028_00172_12250_0000.N1"'
    new = b'PRODUCT="SAR_IMS_1PNESA20040703_205338_000000182028_00172_12250_0000.E2"'
    assert data.startswith(old)
    data[:len(new)] = new
    path = tmp_path / "ers.E2"
    path.write_bytes(bytes(data))
    ers = read_envisat(path)
    assert ers.sensor == "ERS-2"
    assert ers.orbit.velocities == "hermite"  # ERS: the cubic Hermite fits its grids best


# -------------------------------------------------------------------------- bad inputs

def _write(tmp_path, data: bytes, name="bad.N1"):
    path = tmp_path / name
    path.write_bytes(data)
    return path


def test_missing_file(tmp_path):
    path = tmp_path / "absent.N1"
    with pytest.raises(InputError, match="file not found") as err:
        read_envisat(path)
    assert str(path) in one_line(err)


def test_a_folder(tmp_path):
    with pytest.raises(ProductError, match="is a folder"):
        read_envisat(tmp_path)


def test_not_an_envisat_file(tmp_path):
    path = _write(tmp_path, b"<?xml version='1.0'?>\n<product/>\n" * 100)
    with pytest.raises(InputError, match="PRODUCT=") as err:
        read_envisat(path)
    assert str(path) in one_line(err)


def test_empty_file(tmp_path):
    with pytest.raises(InputError, match="not an Envisat product"):
        read_envisat(_write(tmp_path, b""))


def test_not_a_sar_product(asar_path, tmp_path):
    data = bytearray(asar_path.read_bytes())
    data[9:13] = b"MER_"
    with pytest.raises(InputError, match="ASA_"):
        read_envisat(_write(tmp_path, bytes(data)))


@pytest.mark.parametrize("size, expected", [
    (600, "truncated main product header"),
    (3000, "truncated specific product header"),
    (10_000, "truncated 'MAIN PROCESSING PARAMS ADS'"),
    (19_123 + 5 * 521, "truncated 'GEOLOCATION GRID ADS'"),
])
def test_truncated_file(asar_path, tmp_path, size, expected):
    path = _write(tmp_path, asar_path.read_bytes()[:size])
    with pytest.raises(InputError, match=expected) as err:
        read_envisat(path)
    assert str(path) in one_line(err)


def test_missing_dsd(asar_path, tmp_path):
    data = asar_path.read_bytes()
    renamed = data.replace(b'DS_NAME="GEOLOCATION GRID ADS', b'DS_NAME="XXXXXXXXXXX GRID ADS')
    assert renamed != data
    path = _write(tmp_path, renamed)
    with pytest.raises(InputError, match="no 'GEOLOCATION GRID ADS' data set descriptor") as err:
        read_envisat(path)
    assert str(path) in one_line(err)


def _patch_dsd(data: bytes, dataset: bytes, old: bytes, new: bytes) -> bytes:
    """Replace one field of a data set descriptor (the first after its DS_NAME)."""
    at = data.index(old, data.index(b'DS_NAME="' + dataset))
    return data[:at] + new + data[at + len(old):]


@pytest.mark.parametrize("dataset, old, new, message", [
    (b"MAIN PROCESSING PARAMS ADS", b"NUM_DSR=+0000000001", b"NUM_DSR=+0000000000",
     "empty or not in the file"),
    (b"GEOLOCATION GRID ADS", b"DSR_SIZE=+0000000521", b"DSR_SIZE=+0000000500",
     "at least 521 bytes"),
])
def test_bad_dataset_descriptors(asar_path, tmp_path, dataset, old, new, message):
    data = _patch_dsd(asar_path.read_bytes(), dataset, old, new)
    with pytest.raises(InputError, match=message):
        read_envisat(_write(tmp_path, data))


def test_the_image_data_may_be_absent(asar_path, product):
    # the DSD announces 628 MB of MDS; the file ends after the annotation
    mds = product.metadata["DSD"]["MDS1"]
    assert asar_path.stat().st_size == mds["DS_OFFSET"] < mds["DS_OFFSET"] + mds["DS_SIZE"]


def _zero_doppler_offsets_us(orbit, grid) -> np.ndarray:
    """Azimuth offset (µs) of each tie point from zero Doppler on ``orbit``."""
    target = geodetic_to_ecef(grid.lon, grid.lat, grid.height)
    position, velocity = orbit.interpolate(orbit.seconds(grid.azimuth_time))
    speed = np.linalg.norm(velocity, axis=1)
    return np.sum((target - position) * velocity, axis=1) / speed**2 * 1e6


def test_asar_velocities_interpolated_on_their_own_fit_the_header_grid_better(product):
    """The header's 5 vectors (positions rounded to 1 cm): velocities on their own put the
    tie points within −13…+4 µs of zero Doppler, tied to the positions within −22…+34 µs
    (measured 2026-12-17)."""
    from pcassoc.sar.orbit import Orbit

    assert product.orbit.velocities == "separate"
    grid = product.geolocation
    separate = _zero_doppler_offsets_us(product.orbit, grid)
    o = product.orbit
    hermite = _zero_doppler_offsets_us(
        Orbit(o.reference_time, o.time_s, o.position_m, o.velocity_m_s, o.source), grid)
    assert -15.0 < separate.min() and separate.max() < 6.0
    assert np.abs(hermite).max() > 2 * np.abs(separate).max()
