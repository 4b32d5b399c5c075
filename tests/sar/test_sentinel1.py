"""Sentinel-1 annotation and orbit-file readers, on the real sarsen and s1-reader files."""

from __future__ import annotations

import logging
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pyproj
import pytest
from scipy.interpolate import BarycentricInterpolator

from pcassoc.constants import SPEED_OF_LIGHT_M_S
from pcassoc.errors import InputError, ProductError
from pcassoc.sar.orbit import Orbit
from pcassoc.sar.products import read_eof_orbit, read_sentinel1
from conftest import shared_file, one_line

pytestmark = pytest.mark.shared_data

ANNOTATION = "sar/s1_sarsen/s1a-iw1-slc-vv-20220104t170558-20220104t170623-041314-04e951-004.xml"
MANIFEST = "sar/s1_sarsen/manifest.safe"
EOF = "sar/s1_orbit/S1A_OPER_AUX_RESORB_OPOD_20230823T162050_V20230823T123139_20230823T154909.EOF"
SAFE_NAME = "S1A_IW_SLC__1SDV_20220104T170557_20220104T170624_041314_04E951_1F3C.SAFE"


@pytest.fixture(scope="module")
def product():
    return read_sentinel1(shared_file(ANNOTATION))


@pytest.fixture(scope="module")
def eof_orbit():
    return read_eof_orbit(shared_file(EOF))


# ---------------------------------------------------------------------- annotation

def test_annotation_timing_and_sensor(product):
    assert product.sensor == "SENTINEL-1A"
    assert product.first_line_time == np.datetime64("2022-01-04T17:05:58.268589", "ns")
    assert product.line_interval_s == pytest.approx(2.055556299999998e-03, rel=1e-15)
    assert product.near_range_time_s == pytest.approx(5.336535882737799e-03, rel=1e-15)
    assert product.range_sampling_rate_hz == pytest.approx(6.434523812571428e07, rel=1e-15)
    assert product.wavelength_m == pytest.approx(SPEED_OF_LIGHT_M_S / 5.405000454334350e09)
    assert product.wavelength_m == pytest.approx(0.0555, abs=5e-4)
    assert product.look_side == "right"
    assert (product.n_lines, product.n_pixels) == (13509, 22694)
    assert product.metadata["swath"] == "IW1" and product.metadata["polarisation"] == "VV"
    assert product.metadata["orbit_source"] == "annotation"


def test_annotation_orbit(product):
    orbit = product.orbit
    assert len(orbit.time_s) == 16
    assert np.all(np.diff(orbit.time_s) > 0)
    np.testing.assert_allclose(np.diff(orbit.time_s), 10.0, atol=1e-9)
    assert orbit.reference_time == np.datetime64("2022-01-04T17:04:56.781409", "ns")
    np.testing.assert_allclose(orbit.position_m[0], [5.636962746301e6, 7.91500369838e5,
                                                     4.194525433967e6])
    speed = np.linalg.norm(orbit.velocity_m_s, axis=1)
    assert np.all((speed > 7400) & (speed < 7700))
    radius = np.linalg.norm(orbit.position_m, axis=1)
    assert np.all((radius > 7.0e6) & (radius < 7.1e6))
    stop = product.metadata["productLastLineUtcTime"]
    start = orbit.seconds(product.first_line_time)
    assert orbit.start_s < start < orbit.seconds(stop) < orbit.stop_s


def test_heading_matches_pass(product):
    """Sentinel-1 (sun-synchronous, 98.2°): ascending heads NNW, descending SSW."""
    heading = np.radians(product.heading_deg)
    assert product.metadata["pass"] == "Ascending"
    assert np.cos(heading) > 0.9 and np.sin(heading) < 0  # ≈ -13.7°
    assert product.heading_deg == pytest.approx(-13.677, abs=1e-3)


def test_geolocation_grid(product):
    grid = product.geolocation
    assert len(grid) == 210 > 100
    assert grid.azimuth_time.dtype == np.dtype("datetime64[ns]")
    # exact microseconds, not float seconds
    assert grid.azimuth_time[0] == np.datetime64("2022-01-04T17:05:58.268331", "ns")
    assert grid.slant_range[0] == 0.5 * SPEED_OF_LIGHT_M_S * 5.336535882737799e-03
    # The near range is 799.93 km, just under 800 km: IW1 starts at ≈ 30.5° incidence.
    assert 790e3 < grid.slant_range.min() < grid.slant_range.max() < 950e3
    assert grid.slant_range.min() == pytest.approx(799_926.6, abs=0.1)
    assert (grid.line.min(), grid.line.max()) == (0, 13508)
    assert (grid.pixel.min(), grid.pixel.max()) == (0, 22693)
    assert np.all((grid.lat > 40) & (grid.lat < 43) & (grid.lon > 10) & (grid.lon < 14))
    # The grid's range agrees with the product's pixel -> range mapping.
    np.testing.assert_allclose(product.pixel_to_range(grid.pixel), grid.slant_range, atol=1e-6)


def test_geolocation_grid_is_consistent_with_the_orbit(product):
    """Each tie point lies at its slant range from the orbit, at zero Doppler."""
    grid = product.geolocation
    to_ecef = pyproj.Transformer.from_crs("EPSG:4979", "EPSG:4978", always_xy=True)
    ground = np.column_stack(to_ecef.transform(grid.lon, grid.lat, grid.height))
    position, velocity = product.orbit.interpolate(product.orbit.seconds(grid.azimuth_time))
    look = ground - position
    distance = np.linalg.norm(look, axis=1)
    along_track = np.einsum("ij,ij->i", look, velocity) / np.linalg.norm(velocity, axis=1)
    # measured: 0.24 mm in range, 1.0 cm along track
    assert np.abs(distance - grid.slant_range).max() < 0.01
    assert np.abs(along_track).max() < 0.05


def test_bursts(product):
    bursts = product.metadata["bursts"]
    assert bursts["lines_per_burst"] == 1501 and bursts["samples_per_burst"] == 22694
    assert len(bursts["azimuth_time"]) == 9
    assert bursts["azimuth_time"][0] == product.first_line_time
    assert np.all(np.diff(bursts["azimuth_time"]) > np.timedelta64(0, "ns"))
    assert bursts["first_line"].tolist() == [k * 1501 for k in range(9)]
    assert bursts["first_valid_sample"].shape == bursts["last_valid_sample"].shape == (9, 1501)
    assert bursts["first_valid_sample"][0, 0] == -1 and bursts["first_valid_sample"][0, 20] == 536
    assert bursts["lines_per_burst"] * 9 == product.n_lines


def test_line_timing_holds_in_every_burst(product):
    """Burst k starts at its own annotated time, not at t0 + k·L·Δt (bursts overlap by
    ≈ 0.33 s each): line ↔ time goes burst by burst.  Checked against the geolocation
    grid's own (line, azimuth time) tie rows, which the annotation gives independently."""
    bursts = product.metadata["bursts"]
    grid = product.geolocation
    lines = bursts["lines_per_burst"]
    for k in range(1, 9):
        start = bursts["azimuth_time"][k]
        row = grid.azimuth_time[grid.line == bursts["first_line"][k]]
        # the grid row at the burst's first line is at the burst's time (to < 1 ms) ...
        assert np.abs(row - start).max() < np.timedelta64(1, "ms")
        # ... and so is the line's time now; the stacked-lines rule runs ≈ k · 0.327 s ahead
        assert product.line_to_time(bursts["first_line"][k]) == start
        stacked = product.first_line_time + np.timedelta64(
            int(round(bursts["first_line"][k] * product.line_interval_s * 1e9)), "ns")
        assert (stacked - start) / np.timedelta64(1, "s") == pytest.approx(k * 0.3268, abs=0.01)
    off = (product.line_to_time(grid.line) - grid.azimuth_time) / np.timedelta64(1, "s")
    assert np.abs(off).max() < 1e-3
    # time to line, in the burst whose middle is nearest: the round trip at mid-burst lines
    middle = np.arange(9) * lines + lines / 2 + 0.25
    np.testing.assert_allclose(product.time_to_line(product.line_to_time(middle)), middle,
                               atol=1e-4)


# ---------------------------------------------------------------------- SAFE folder and zip

def _make_safe(folder: Path, extra_swath: bool = False) -> Path:
    safe = folder / SAFE_NAME
    (safe / "annotation" / "calibration").mkdir(parents=True)
    shutil.copy(shared_file(MANIFEST), safe / "manifest.safe")
    source = shared_file(ANNOTATION)
    shutil.copy(source, safe / "annotation" / source.name)
    (safe / "annotation" / "calibration" / ("calibration-" + source.name)).write_text("<x/>")
    if extra_swath:
        text = source.read_text().replace("<swath>IW1</swath>", "<swath>IW2</swath>", 1)
        (safe / "annotation" / source.name.replace("-iw1-", "-iw2-")).write_text(text)
    return safe


def _zip(safe: Path) -> Path:
    archive = safe.with_suffix(".zip")
    with zipfile.ZipFile(archive, "w", zipfile.ZIP_DEFLATED) as out:
        for file in sorted(safe.rglob("*")):
            out.write(file, file.relative_to(safe.parent).as_posix())
    return archive


def _same(a, b):
    assert a.first_line_time == b.first_line_time and a.n_lines == b.n_lines
    np.testing.assert_array_equal(a.orbit.position_m, b.orbit.position_m)
    np.testing.assert_array_equal(a.geolocation.slant_range, b.geolocation.slant_range)


def test_safe_folder_and_manifest(tmp_path, product):
    safe = _make_safe(tmp_path)
    from_folder = read_sentinel1(safe)
    _same(from_folder, product)
    assert from_folder.source.endswith("annotation/" + Path(ANNOTATION).name)
    _same(read_sentinel1(safe / "manifest.safe"), product)
    _same(read_sentinel1(str(safe), swath="iw1", polarisation="vv"), product)


def test_safe_zip(tmp_path, product):
    archive = _zip(_make_safe(tmp_path))
    from_zip = read_sentinel1(archive)
    _same(from_zip, product)
    assert from_zip.source == f"{archive}!{SAFE_NAME}/annotation/{Path(ANNOTATION).name}"


def test_several_swaths_default_to_the_first_and_log(tmp_path, caplog):
    safe = _make_safe(tmp_path, extra_swath=True)
    with caplog.at_level(logging.INFO, logger="pcassoc.sar.products.sentinel1"):
        chosen = read_sentinel1(safe)
    assert chosen.metadata["swath"] == "IW1"
    assert "swath=" in caplog.text and "IW1/VV, IW2/VV" in caplog.text
    assert read_sentinel1(safe, swath="IW2").metadata["swath"] == "IW2"
    assert read_sentinel1(_zip(safe), swath="IW2").metadata["swath"] == "IW2"
    with pytest.raises(ProductError) as err:
        read_sentinel1(safe, swath="IW3")
    one_line(err, str(safe), "IW3", "available swath/polarisation: IW1/VV, IW2/VV")
    with pytest.raises(ProductError) as err:
        read_sentinel1(safe, polarisation="VH")
    one_line(err, "VH")


# ---------------------------------------------------------------------- bistatic timing values

def _mid_swath_s(text: str) -> float:
    """slantRangeTime + numberOfSamples / 2 / rangeSamplingRate, read from the text."""
    def value(tag):
        return float(text.split(f"<{tag}>", 1)[1].split("<", 1)[0])
    return value("slantRangeTime") + 0.5 * value("numberOfSamples") / value("rangeSamplingRate")


def test_raw_timing_of_the_bistatic_correction(product):
    assert product.metadata["rank"] == 9
    assert product.metadata["pri"] == pytest.approx(5.823674372819869e-04, rel=1e-15)
    assert 1.0 / product.metadata["pri"] == pytest.approx(1.717128973878037e03, rel=1e-12)
    assert product.metadata["bistaticDelayCorrectionApplied"] is True


def test_iw1_alone_has_no_mid_swath_range_time(caplog):
    """The IPF's reference is mid-IW2; ../shared holds the IW1 annotation only."""
    with caplog.at_level(logging.DEBUG, logger="pcassoc.sar.products.sentinel1"):
        alone = read_sentinel1(shared_file(ANNOTATION))
    assert "mid_swath_range_time_s" not in alone.metadata
    assert "no IW2 annotation beside it" in caplog.text
    assert all(r.levelno == logging.DEBUG for r in caplog.records if "IW2" in r.getMessage())


def test_mid_swath_range_time_from_the_iw2_annotation(tmp_path):
    """In a SAFE (folder or zip) the IW2 annotation gives IW1's mid-swath range time.

    The IW2 file here is the IW1 annotation relabelled (``_make_safe``): it tests where
    the value comes from, not the value of a real IW2 swath."""
    safe = _make_safe(tmp_path, extra_swath=True)
    iw2_name = Path(ANNOTATION).name.replace("-iw1-", "-iw2-")
    expected = _mid_swath_s((safe / "annotation" / iw2_name).read_text())
    assert expected == pytest.approx(5.3365e-3 + 0.1763e-3, abs=1e-7)
    for source in (safe, _zip(safe)):
        iw1 = read_sentinel1(source, swath="IW1")
        assert iw1.metadata["mid_swath_range_time_s"] == pytest.approx(expected, rel=1e-15)
        assert iw1.metadata["mid_swath_reference"].startswith("IW2 ")
        assert iw1.metadata["mid_swath_reference"].endswith(iw2_name)
        iw2 = read_sentinel1(source, swath="IW2")  # the reference swath uses itself
        assert iw2.metadata["mid_swath_reference"] == f"IW2 {iw2.source}"


def test_mid_swath_range_time_from_a_sibling_file(tmp_path):
    """A lone IW1 annotation takes it from the IW2 annotation of the same datatake beside it."""
    source = shared_file(ANNOTATION)
    iw1 = tmp_path / source.name
    shutil.copy(source, iw1)
    text = source.read_text().replace("<swath>IW1</swath>", "<swath>IW2</swath>", 1)
    text = text.replace("<slantRangeTime>5.336535882737799e-03</slantRangeTime>",
                        "<slantRangeTime>5.65e-03</slantRangeTime>", 1)
    sibling = tmp_path / source.name.replace("-iw1-", "-iw2-")
    sibling.write_text(text)
    got = read_sentinel1(iw1).metadata["mid_swath_range_time_s"]
    assert got == pytest.approx(_mid_swath_s(text), rel=1e-15)
    assert got == pytest.approx(5.65e-3 + 0.5 * 22694 / 6.434523812571428e07, rel=1e-12)
    # another datatake's IW2 is not used
    sibling.write_text(text.replace("<missionDataTakeId>", "<missionDataTakeId>9", 1))
    assert "mid_swath_range_time_s" not in read_sentinel1(iw1).metadata


def test_bistatic_flag_must_be_a_boolean(tmp_path):
    text = shared_file(ANNOTATION).read_text()
    old = "<bistaticDelayCorrectionApplied>true</bistaticDelayCorrectionApplied>"
    assert old in text
    path = tmp_path / "s1a-iw1-slc-vv-flag.xml"
    path.write_text(text.replace(old, old.replace("true", "yes")))
    with pytest.raises(ProductError) as err:
        read_sentinel1(path)
    one_line(err, "processingInformation/bistaticDelayCorrectionApplied", "'yes'")
    path.write_text(text.replace(old, old.replace("true", "false")))
    assert read_sentinel1(path).metadata["bistaticDelayCorrectionApplied"] is False


def test_keyword_that_contradicts_the_annotation(product):
    with pytest.raises(ProductError) as err:
        read_sentinel1(shared_file(ANNOTATION), polarisation="VH")
    one_line(err, Path(ANNOTATION).name, "adsHeader/polarisation", "'VV'")


def test_safe_without_annotation(tmp_path):
    (tmp_path / "empty.SAFE" / "annotation").mkdir(parents=True)
    with pytest.raises(ProductError) as err:
        read_sentinel1(tmp_path / "empty.SAFE")
    one_line(err, "empty.SAFE", "no annotation XML")
    with pytest.raises(ProductError) as err:
        read_sentinel1(tmp_path)
    one_line(err, "no annotation/ folder")


# ---------------------------------------------------------------------- orbit files

def test_eof_reads(eof_orbit):
    assert len(eof_orbit.time_s) == 1186
    np.testing.assert_allclose(np.diff(eof_orbit.time_s), 10.0, atol=1e-9)
    assert eof_orbit.reference_time == np.datetime64("2023-08-23T12:31:39.035127", "ns")
    assert eof_orbit.datetimes(eof_orbit.stop_s) == np.datetime64("2023-08-23T15:49:09.035127")
    np.testing.assert_allclose(eof_orbit.position_m[0], [923782.276306, 7016372.549440,
                                                         -39701.370546])
    np.testing.assert_allclose(eof_orbit.velocity_m_s[-1], [888.186404, -1311.672243,
                                                            7430.221896])
    speed = np.linalg.norm(eof_orbit.velocity_m_s, axis=1)
    assert np.all((speed > 7400) & (speed < 7700))


def test_eof_interpolation_drop_every_other(eof_orbit):
    """Interpolate at the dropped times from every other vector (20 s spacing).

    At 20 s spacing the Orbit uses four-vector Hermite polynomials: measured 0.20 mm max
    (a cubic Hermite, the h⁴/384 · rω⁴ bound, gave 4.09 mm).
    """
    o = eof_orbit
    keep, drop = np.arange(0, len(o.time_s), 2), np.arange(1, len(o.time_s) - 1, 2)
    sparse = Orbit(o.reference_time, o.time_s[keep], o.position_m[keep], o.velocity_m_s[keep])
    position, velocity = sparse.interpolate(o.time_s[drop])
    error = np.linalg.norm(position - o.position_m[drop], axis=1)
    assert error.max() < 0.001
    assert np.linalg.norm(velocity - o.velocity_m_s[drop], axis=1).max() < 1e-4


def test_eof_interpolation_at_10s_spacing_is_sub_millimetre(eof_orbit):
    """Between the 10 s nodes the Hermite spline agrees with an 8-point Lagrange
    interpolant (leave-one-out error ≈ 0.01 mm) to 0.27 mm (measured)."""
    o = eof_orbit
    mid = o.time_s[:-1] + 5.0
    hermite = o.interpolate(mid, derivatives=0)[0]
    worst = 0.0
    for j in range(10, len(mid) - 10, 7):
        nodes = np.arange(j - 3, j + 5)
        lagrange = BarycentricInterpolator(o.time_s[nodes], o.position_m[nodes])(mid[j])
        worst = max(worst, float(np.linalg.norm(lagrange - hermite[j])))
    assert worst < 0.0005


def _write_eof(path: Path, times, position, velocity, frame="EARTH_FIXED",
               mission="Sentinel-1A", count=None) -> Path:
    osvs = "".join(
        f"<OSV><UTC>UTC={np.datetime_as_string(t, unit='us')}</UTC>"
        f"<X unit=\"m\">{float(p[0])!r}</X><Y unit=\"m\">{float(p[1])!r}</Y>"
        f"<Z unit=\"m\">{float(p[2])!r}</Z>"
        f"<VX>{float(v[0])!r}</VX><VY>{float(v[1])!r}</VY><VZ>{float(v[2])!r}</VZ></OSV>"
        for t, p, v in zip(times, position, velocity)
    )
    path.write_text(
        '<?xml version="1.0"?><Earth_Explorer_File><Earth_Explorer_Header><Fixed_Header>'
        f"<Mission>{mission}</Mission></Fixed_Header><Variable_Header>"
        f"<Ref_Frame>{frame}</Ref_Frame><Time_Reference>UTC</Time_Reference>"
        "</Variable_Header></Earth_Explorer_Header><Data_Block type=\"xml\">"
        f"<List_of_OSVs count=\"{len(times) if count is None else count}\">{osvs}"
        "</List_of_OSVs></Data_Block></Earth_Explorer_File>"
    )
    return path


def test_orbit_file_replaces_the_annotation_orbit(tmp_path, product):
    o = product.orbit
    eof = _write_eof(tmp_path / "same.EOF", o.datetimes(o.time_s), o.position_m, o.velocity_m_s)
    replaced = read_sentinel1(shared_file(ANNOTATION), orbit_file=eof)
    assert replaced.metadata["orbit_source"] == str(eof)
    assert replaced.orbit.source == str(eof)
    np.testing.assert_array_equal(replaced.orbit.position_m, o.position_m)
    assert replaced.orbit.reference_time == o.reference_time


def test_orbit_file_is_trimmed_to_the_acquisition(tmp_path, product, eof_orbit):
    """The real EOF's vectors, relabelled to 2022-01-04 so that they cover the product."""
    shift = product.first_line_time - eof_orbit.datetimes(5000.0)
    times = eof_orbit.datetimes(eof_orbit.time_s) + shift
    eof = _write_eof(tmp_path / "shifted.EOF", times, eof_orbit.position_m,
                     eof_orbit.velocity_m_s)
    orbit = read_sentinel1(shared_file(ANNOTATION), orbit_file=eof).orbit
    start = orbit.seconds(product.first_line_time)
    stop = orbit.seconds(product.metadata["productLastLineUtcTime"])
    before = np.count_nonzero(orbit.time_s <= start)
    after = np.count_nonzero(orbit.time_s >= stop)
    assert (before, after) == (11, 11)  # 10 margin vectors + the one bracketing each end
    inside = np.count_nonzero((orbit.time_s > start) & (orbit.time_s < stop))
    assert len(orbit.time_s) == 22 + inside
    assert orbit.reference_time == orbit.datetimes(orbit.time_s[0])


def test_orbit_file_not_covering_the_acquisition(product):
    with pytest.raises(ProductError) as err:
        read_sentinel1(shared_file(ANNOTATION), orbit_file=shared_file(EOF))
    one_line(err, Path(EOF).name, "do not cover the acquisition", "2022-01-04T17:05:58")


def test_orbit_file_of_another_mission(tmp_path, product):
    o = product.orbit
    eof = _write_eof(tmp_path / "s1b.EOF", o.datetimes(o.time_s), o.position_m, o.velocity_m_s,
                     mission="Sentinel-1B")
    with pytest.raises(ProductError) as err:
        read_sentinel1(shared_file(ANNOTATION), orbit_file=eof)
    one_line(err, "s1b.EOF", "Sentinel-1B", "S1A")


@pytest.mark.parametrize(("change", "expected"), [
    ({"frame": "INERTIAL"}, "Variable_Header/Ref_Frame: expected EARTH_FIXED"),
    ({"count": 99}, 'count="99" but 16 <OSV>'),
])
def test_eof_bad_header(tmp_path, product, change, expected):
    o = product.orbit
    eof = _write_eof(tmp_path / "bad.EOF", o.datetimes(o.time_s), o.position_m, o.velocity_m_s,
                     **change)
    with pytest.raises(ProductError) as err:
        read_eof_orbit(eof)
    one_line(err, "bad.EOF", expected)


def test_eof_missing_and_bad_values(tmp_path, eof_orbit):
    text = shared_file(EOF).read_text()
    (tmp_path / "noX.EOF").write_text(text.replace('<X unit="m">923782.276306</X>', "", 1))
    with pytest.raises(ProductError) as err:
        read_eof_orbit(tmp_path / "noX.EOF")
    one_line(err, "noX.EOF", "Data_Block/List_of_OSVs/OSV/X: missing element")
    (tmp_path / "badtime.EOF").write_text(
        text.replace("UTC=2023-08-23T12:31:39.035127", "UTC=23-08-2023 12:31:39", 1))
    with pytest.raises(ProductError) as err:
        read_eof_orbit(tmp_path / "badtime.EOF")
    one_line(err, "badtime.EOF", "OSV/UTC", "expected a UTC time")
    (tmp_path / "noframe.EOF").write_text(text.replace("<Ref_Frame>EARTH_FIXED</Ref_Frame>", ""))
    with pytest.raises(ProductError) as err:
        read_eof_orbit(tmp_path / "noframe.EOF")
    one_line(err, "noframe.EOF", "Earth_Explorer_Header/Variable_Header/Ref_Frame")


# ---------------------------------------------------------------------- bad inputs

@pytest.mark.parametrize("reader", [read_sentinel1, read_eof_orbit])
def test_missing_file(tmp_path, reader):
    with pytest.raises(ProductError) as err:
        reader(tmp_path / "nowhere.xml")
    one_line(err, "nowhere.xml", "no such file")
    assert isinstance(err.value, InputError) and isinstance(err.value, ValueError)


@pytest.mark.parametrize("reader", [read_sentinel1, read_eof_orbit])
def test_text_file(tmp_path, reader):
    path = tmp_path / "notes.xml"
    path.write_text("these are not the droids\n")
    with pytest.raises(ProductError) as err:
        reader(path)
    one_line(err, "notes.xml", "not an XML file")


def test_xml_of_another_kind():
    with pytest.raises(ProductError) as err:
        read_sentinel1(shared_file(EOF))
    one_line(err, Path(EOF).name, "<Earth_Explorer_File>", "expected <product>")
    with pytest.raises(ProductError) as err:
        read_eof_orbit(shared_file(ANNOTATION))
    one_line(err, Path(ANNOTATION).name, "<product>", "expected <Earth_Explorer_File>")
    with pytest.raises(ProductError) as err:
        read_sentinel1(shared_file(MANIFEST).parent / "LICENSE")
    one_line(err, "LICENSE", "not an XML file")


def test_bad_zip(tmp_path):
    (tmp_path / "broken.zip").write_bytes(b"PK\x03\x04 not really")
    with pytest.raises(ProductError) as err:
        read_sentinel1(tmp_path / "broken.zip")
    one_line(err, "broken.zip", "not a readable zip archive")


@pytest.mark.parametrize(("old", "new", "expected"), [
    ("<azimuthTimeInterval>2.055556299999998e-03</azimuthTimeInterval>", "",
     "imageAnnotation/imageInformation/azimuthTimeInterval: missing element"),
    ("<radarFrequency>5.405000454334350e+09</radarFrequency>", "",
     "generalAnnotation/productInformation/radarFrequency: missing element"),
    ("<rangeSamplingRate>6.434523812571428e+07</rangeSamplingRate>",
     "<rangeSamplingRate>64 MHz</rangeSamplingRate>",
     "productInformation/rangeSamplingRate: expected a number, got '64 MHz'"),
    ("<productFirstLineUtcTime>2022-01-04T17:05:58.268589</productFirstLineUtcTime>",
     "<productFirstLineUtcTime>04/01/2022</productFirstLineUtcTime>",
     "imageInformation/productFirstLineUtcTime: expected a UTC time"),
    ("<numberOfLines>13509</numberOfLines>", "<numberOfLines></numberOfLines>",
     "imageInformation/numberOfLines: empty element"),
    ("<frame>Earth Fixed</frame>", "<frame>Inertial</frame>",
     "orbitList/orbit/frame: expected 'Earth Fixed'"),
    ("<geolocationGrid>", "<geolocationGridRenamed>",
     "geolocationGrid/geolocationGridPointList: missing element"),
])
def test_annotation_with_a_key_removed_or_broken(tmp_path, old, new, expected):
    text = shared_file(ANNOTATION).read_text()
    assert old in text
    if old == "<geolocationGrid>":
        text = text.replace("</geolocationGrid>", "</geolocationGridRenamed>")
    path = tmp_path / "s1a-iw1-slc-vv-broken.xml"
    path.write_text(text.replace(old, new, 1))
    with pytest.raises(ProductError) as err:
        read_sentinel1(path)
    one_line(err, str(path), expected)


def _along_track_m(product) -> np.ndarray:
    """Along-track offset (m) of each geolocation tie point from zero Doppler."""
    grid = product.geolocation
    to_ecef = pyproj.Transformer.from_crs("EPSG:4979", "EPSG:4978", always_xy=True)
    ground = np.column_stack(to_ecef.transform(grid.lon, grid.lat, grid.height))
    position, velocity = product.orbit.interpolate(product.orbit.seconds(grid.azimuth_time))
    return np.einsum("ij,ij->i", ground - position, velocity) / np.linalg.norm(velocity, axis=1)


def test_a_downlink_orbit_has_its_velocities_interpolated_on_their_own(tmp_path, product):
    """orbitSource Downlink: velocities on their own (pcassoc.sar.orbit); Auxiliary
    (this product): tied to the positions.  On an auxiliary orbit both agree to ~1 cm at
    the tie points (the velocities are the positions' derivative there)."""
    assert product.orbit.velocities == "hermite"
    assert product.metadata["orbit_velocities"] == "hermite"
    text = shared_file(ANNOTATION).read_text()
    old = "<orbitSource>Auxiliary</orbitSource>"
    assert old in text
    path = tmp_path / "s1a-iw1-slc-vv-downlink.xml"
    path.write_text(text.replace(old, "<orbitSource>Downlink</orbitSource>"))
    downlink = read_sentinel1(path)
    assert downlink.orbit.velocities == "separate"
    assert downlink.metadata["orbit_velocities"] == "separate"
    np.testing.assert_allclose(_along_track_m(downlink), _along_track_m(product), atol=0.015)
    assert np.abs(_along_track_m(downlink)).max() < 0.05
