"""DORIS result file reader, on the real DePSI example (Sentinel-1B IW2, 2020-03-28)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from conftest import shared_file, one_line
from pcassoc.constants import SPEED_OF_LIGHT_M_S
from pcassoc.errors import InputError, ProductError
from pcassoc.sar.products import read_doris

pytestmark = pytest.mark.shared_data

RES = "sar/depsi_doris/example.res"


@pytest.fixture(scope="module")
def product():
    return read_doris(shared_file(RES))


def _broken(tmp_path: Path, old: str, new: str, name: str = "broken.res") -> Path:
    text = shared_file(RES).read_text()
    assert old in text
    path = tmp_path / name
    path.write_text(text.replace(old, new, 1))
    return path


# ---------------------------------------------------------------------- values

def test_timing_and_sensor(product):
    assert product.sensor == "SENTINEL-1B"
    assert product.first_line_time == np.datetime64("2020-03-28T05:49:19.933511", "ns")
    assert product.near_range_time_s == pytest.approx(5.641912410057507e-3, rel=1e-15)
    assert product.range_sampling_rate_hz == pytest.approx(64.345238126e6, rel=1e-15)
    assert product.line_interval_s == pytest.approx(2.055556299999998e-03, rel=1e-15)
    # Azimuth_time_interval and the computed PRF agree
    assert 1.0 / product.line_interval_s == pytest.approx(4.864863102995529e02, rel=1e-12)
    assert product.wavelength_m == pytest.approx(0.055465760, rel=1e-12)
    assert (product.n_lines, product.n_pixels) == (14065, 49843)
    assert product.look_side == "right"
    assert product.heading_deg == pytest.approx(-164.5706245495673)
    assert product.geolocation is None
    assert product.metadata["PASS"] == "Descending" and product.metadata["SWATH"] == "IW2"
    assert product.metadata["readfiles"]["Datafile"].startswith("s1b-iw2-slc-vv-")
    near_range_m = product.pixel_to_range(0.0)
    assert 800e3 < near_range_m < 900e3  # IW2 near range ≈ 845.7 km


def test_heading_matches_pass(product):
    heading = np.radians(product.heading_deg)
    assert np.cos(heading) < -0.9 and np.sin(heading) < 0  # descending: heads SSW


def test_sensor_constants_agree_with_the_sentinel1_annotation(product):
    """Same radar (S1 C-band, IW): the wavelength is c/f of the annotated frequency, the
    range sampling rate DORIS prints to 1 mHz is the annotation's."""
    assert product.wavelength_m == pytest.approx(SPEED_OF_LIGHT_M_S / 5.405000454334350e09,
                                                 abs=1e-9)
    assert product.range_sampling_rate_hz == pytest.approx(6.434523812571428e07, abs=1e-3)


def test_orbit(product):
    orbit = product.orbit
    assert len(orbit.time_s) == 200
    np.testing.assert_allclose(np.diff(orbit.time_s), 1.0)
    assert orbit.reference_time == np.datetime64("2020-03-28T00:00:00", "ns")
    assert orbit.time_s[0] == 20865.0 and orbit.time_s[-1] == 21064.0
    np.testing.assert_array_equal(orbit.position_m[0],
                                  [3626008.9058349766, 1060535.1214947468, 5973108.5284061])
    assert product.metadata["orbit_section"] == "precise_orbits"
    assert product.metadata["velocity"] == "cubic spline derivative"
    t0 = orbit.seconds(product.first_line_time)
    t1 = orbit.seconds(product.line_to_time(product.n_lines - 1))
    assert orbit.start_s < t0 < t1 < orbit.stop_s


def test_derived_velocities(product):
    orbit = product.orbit
    speed = np.linalg.norm(orbit.velocity_m_s, axis=1)
    assert np.all((speed > 7.4e3) & (speed < 7.7e3))  # ≈ 7.59 km/s
    # a 5-point central difference of the positions agrees to 1.1e-6 m/s (measured)
    p = orbit.position_m
    five_point = (-p[4:] + 8 * p[3:-1] - 8 * p[1:-3] + p[:-4]) / 12.0
    assert np.abs(orbit.velocity_m_s[2:-2] - five_point).max() < 1e-5
    # a circular-ish orbit: velocity ⟂ position to within a few degrees
    cos = np.einsum("ij,ij->i", p, orbit.velocity_m_s) / np.linalg.norm(p, axis=1) / speed
    assert np.abs(cos).max() < 0.01


def test_annotated_velocity_columns_are_used(tmp_path, product):
    text = shared_file(RES).read_text().splitlines()
    out = []
    for line in text:
        parts = line.split()
        if len(parts) == 4 and parts[0].isdigit():
            line += "  1.0  2.0  3.0"
        out.append(line)
    path = tmp_path / "with_velocity.res"
    path.write_text("\n".join(out) + "\n")
    read = read_doris(path)
    assert read.metadata["velocity"] == "annotated"
    np.testing.assert_array_equal(read.orbit.velocity_m_s[5], [1.0, 2.0, 3.0])


def test_leader_datapoints_when_no_precise_orbits(tmp_path, product):
    path = _broken(tmp_path, "precise_orbits:_NORMAL", "leader_datapoints:_NORMAL")
    path.write_text(path.read_text().replace("*_Start_precise_orbits:",
                                             "*_Start_leader_datapoints:"))
    read = read_doris(path)
    assert read.metadata["orbit_section"] == "leader_datapoints"
    np.testing.assert_array_equal(read.orbit.position_m, product.orbit.position_m)


def test_prf_when_no_azimuth_time_interval(tmp_path, product):
    path = _broken(tmp_path, "Azimuth_time_interval (s):", "Azimuth_time_interval_gone:")
    assert read_doris(path).line_interval_s == pytest.approx(1 / 4.864863102995529e02,
                                                             rel=1e-15)


# ---------------------------------------------------------------------- bad inputs

def test_missing_file(tmp_path):
    with pytest.raises(ProductError) as err:
        read_doris(tmp_path / "nowhere.res")
    one_line(err, "nowhere.res", "no such file")
    assert isinstance(err.value, InputError) and isinstance(err.value, ValueError)


def test_text_file_of_another_kind(tmp_path):
    path = tmp_path / "notes.res"
    path.write_text("key: value\nanother: line\n")
    with pytest.raises(ProductError) as err:
        read_doris(path)
    one_line(err, "notes.res", "no readfiles section")


def test_binary_file(tmp_path):
    path = tmp_path / "image.res"
    path.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(ProductError) as err:
        read_doris(path)
    one_line(err, "image.res", "not a text file")


def test_xml_file():
    with pytest.raises(ProductError) as err:
        read_doris(shared_file("sar/s1_sarsen/manifest.safe"))
    one_line(err, "manifest.safe", "no readfiles section")


@pytest.mark.parametrize(("old", "new", "expected"), [
    ("Range_time_to_first_pixel (2way) (ms):", "Range_time_to_first_pixel:",
     "readfiles: 'Range_time_to_first_pixel (2way) (ms)': missing key"),
    ("Radar_wavelength (m):", "Radar_wave:", "'Radar_wavelength (m)': missing key"),
    ("64.345238126", "sixty-four", "'Range_sampling_rate (computed, MHz)' (line 67): "
     "expected a number, got 'sixty-four'"),
    ("2020-Mar-28 05:49:19.933511", "28/03/2020 05:49",
     "'First_pixel_azimuth_time (UTC)' (line 61): expected a UTC time"),
    ("Number_of_lines_original:                                 14065",
     "Number_of_lines_original:                                 many",
     "'Number_of_lines_original' (line 82): expected an integer"),
    ("NUMBER_OF_DATAPOINTS:       200", "NUMBER_OF_DATAPOINTS:       201",
     "precise_orbits: 'NUMBER_OF_DATAPOINTS' (line 111): says 201 data points, "
     "the section has 200"),
    (" 20900   3851418.693376429 ", " 20900   3851418.69x3376429 ",
     "'NUMBER_OF_DATAPOINTS' (line 147): expected 't(s) X(m) Y(m) Z(m)'"),
    ("* End_precise_orbits:_NORMAL", "* End_of_it_all",
     "section 'precise_orbits' (line 108) has no '* End_precise_orbits' line"),
    ("*_Start_precise_orbits:", "*_Start_something_else:", "end of section 'precise_orbits'"),
])
def test_key_removed_or_broken(tmp_path, old, new, expected):
    path = _broken(tmp_path, old, new)
    with pytest.raises(ProductError) as err:
        read_doris(path)
    one_line(err, str(path), expected)


def test_no_orbit_section(tmp_path):
    text = shared_file(RES).read_text()
    text = text.replace("*_Start_precise_orbits:", "*_Start_no_orbits:").replace(
        "* End_precise_orbits:_NORMAL", "* End_no_orbits:_NORMAL")
    path = tmp_path / "no_orbit.res"
    path.write_text(text)
    with pytest.raises(ProductError) as err:
        read_doris(path)
    one_line(err, "no_orbit.res", "no orbit section")


def test_orbit_not_covering_the_first_line(tmp_path):
    path = _broken(tmp_path, "2020-Mar-28 05:49:19.933511", "2020-Mar-28 07:49:19.933511")
    with pytest.raises(ProductError) as err:
        read_doris(path)
    one_line(err, "broken.res", "precise_orbits", "do not cover the first line")
