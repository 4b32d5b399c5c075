"""gecoris station logs: the real Sentinel-1 reflector LHE-KU-1 (ascending track 175)."""

from __future__ import annotations

import gzip
import json

import numpy as np
import pytest

from conftest import doppler_toml, one_line, shared_file
from pcassoc.errors import InputError
from pcassoc.sar.gecoris import read_gecoris_station
from pcassoc.sar.calibration import estimate_calibration
from pcassoc.sar.positioning import Corrections

LOG = "corner_reflectors/gecoris/LHE-KU-1_s1_asc175.json.gz"

pytestmark = pytest.mark.shared_data


@pytest.fixture(scope="module")
def station():
    return read_gecoris_station(shared_file(LOG))


@pytest.fixture(scope="module")
def full_chain(station):
    """The stack calibrated with every correction."""
    return estimate_calibration(station.products, station.reflectors, station.peaks,
                                Corrections(), "ETRF2000")


def test_the_good_epochs_of_the_stack_are_read(station):
    raw = json.loads(gzip.decompress(shared_file(LOG).read_bytes()))
    rows = raw["stacks"][0]["data"]["array"]
    assert len(station.products) == sum(bool(r[2]) for r in rows) == 62
    lon, lat, h = station.reflectors["LHE-KU-1"]
    assert (lon, lat) == pytest.approx((np.degrees(raw["ascending"]["longitude"]),
                                        np.degrees(raw["ascending"]["latitude"])), abs=1e-12)
    assert h == 460.2245
    product = station.products[0]
    # the peak's slant range (one-way range time and RSR, gecoris's convention) is the
    # distance the log stores for the epoch (a few decimetres: the log's is modelled)
    good = [r for r in rows if r[2]]
    _, _, line, pixel = station.peaks[0]
    assert (line, pixel) == (good[0][5], good[0][6])
    assert product.pixel_to_range(pixel) == pytest.approx(good[0][9], abs=1.0)
    assert product.metadata["rank"] == 8 and product.metadata["pri"] > 0


def test_the_full_chain_meets_the_reflector(full_chain):
    """|mean azimuth difference| ≤ 0.25 m and |mean range difference| ≤ 0.15 m with every
    correction (measured 2026-12-17: +0.173 m and −0.050 m; gecoris's own stored means
    +0.116 m and −0.111 m, with its tide evaluated near midnight and the Doppler range
    shift applied)."""
    result = full_chain
    assert abs(result.azimuth_offset_m) <= 0.25
    assert abs(result.range_offset_m) <= 0.15
    assert result.skipped == {}


def test_the_bistatic_term_is_applied_from_the_station_log(station):
    """It removes ≈ 1.95 m of azimuth bias on this stack (data README); the tide is off
    here for speed: it does not change the difference."""
    no_tide = Corrections(solid_earth_tide=False)
    with_term = estimate_calibration(station.products, station.reflectors, station.peaks,
                                     no_tide, "ETRF2000")
    without = estimate_calibration(station.products, station.reflectors, station.peaks,
                                   Corrections(solid_earth_tide=False, bistatic=False),
                                   "ETRF2000")
    assert without.azimuth_offset_m - with_term.azimuth_offset_m == pytest.approx(1.95,
                                                                                  abs=0.05)


def test_bad_logs_fail_in_one_line(tmp_path):
    with pytest.raises(InputError) as error:
        read_gecoris_station(tmp_path / "absent.json")
    assert "station log not found" in one_line(error)
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(InputError) as error:
        read_gecoris_station(bad)
    assert "not a gecoris station log" in one_line(error)
    with pytest.raises(InputError) as error:
        read_gecoris_station(shared_file(LOG), stack="s1_dsc22")
    assert "no stack 's1_dsc22'; the log has s1_asc175" in one_line(error)


def test_a_station_epoch_written_as_toml_calibrates_the_same(station, tmp_path):
    """The TOML description carries every key the chain needs (the bistatic ones and the
    Doppler history too):
    an epoch of the station log written as TOML gives the same differences."""
    from pcassoc import open_product

    product = station.products[0]
    meta = product.metadata
    lines = [f'sensor = "{product.sensor}"', f'first_line_time = "{product.first_line_time}"',
             f"line_interval_s = {product.line_interval_s!r}",
             f"near_range_time_s = {product.near_range_time_s!r}",
             f"range_sampling_rate_hz = {product.range_sampling_rate_hz!r}",
             f"wavelength_m = {product.wavelength_m!r}", 'look_side = "right"',
             "bistatic_delay_applied = true", f"rank = {meta['rank']}",
             f"pri_s = {meta['pri']!r}",
             f"mid_swath_range_time_s = {meta['mid_swath_range_time_s']!r}"]
    orbit = product.orbit
    for t, p, v in zip(orbit.datetimes(orbit.time_s), orbit.position_m, orbit.velocity_m_s):
        lines += ["[[state_vectors]]", f'time = "{t}"',
                  f"position_m = [{', '.join(map(repr, p.tolist()))}]",
                  f"velocity_m_s = [{', '.join(map(repr, v.tolist()))}]"]
    path = tmp_path / "epoch.toml"
    path.write_text("\n".join(lines) + "\n" + doppler_toml(meta["doppler"]))
    corrections = Corrections(solid_earth_tide=False)
    peak = [(0, *station.peaks[0][1:])]
    ours = estimate_calibration([open_product(path), open_product(path)], station.reflectors,
                                peak * 2, corrections, "ETRF2000")
    theirs = estimate_calibration([product, product], station.reflectors, peak * 2,
                                  corrections, "ETRF2000")
    assert ours.skipped == theirs.skipped == {}
    assert ours.azimuth_offset_m == pytest.approx(theirs.azimuth_offset_m, abs=1e-4)
    assert ours.range_offset_m == pytest.approx(theirs.range_offset_m, abs=1e-4)


def test_the_units_alternate_and_calibrate_apart_as_gecoris_measured(station, full_chain):
    """The log names no unit; pcassoc finds it from each epoch's orbit.  Sentinel-1A and
    1B fly the same track 6 days apart, so the units alternate every 6 days and repeat
    every 12.  Each unit's offsets differ as gecoris's own stored differences, grouped by
    that 6-day lattice (independent of the orbit-phase test), differ: 0.347 m in azimuth
    and 0.135 m in range (1A lower)."""
    days = np.array([p.first_line_time.astype("datetime64[D]") for p in station.products])
    lattice = ((days - days[0]).astype(np.int64) // 6) % 2
    units = np.array([p.sensor for p in station.products])
    assert set(units) == {"SENTINEL-1A", "SENTINEL-1B"}
    assert all(len(set(units[lattice == k])) == 1 for k in (0, 1))
    raw = json.loads(gzip.decompress(shared_file(LOG).read_bytes()))
    good = [r for r in raw["stacks"][0]["data"]["array"] if r[2]]
    first_a = units[lattice == 0][0] == "SENTINEL-1A"
    is_a = (lattice == 0) == first_a
    gecoris_az = np.array([r[7] for r in good])
    gecoris_rg = np.array([r[8] for r in good])
    expected = (gecoris_az[is_a].mean() - gecoris_az[~is_a].mean(),
                gecoris_rg[is_a].mean() - gecoris_rg[~is_a].mean())
    a, b = full_chain.by_platform["SENTINEL-1A"], full_chain.by_platform["SENTINEL-1B"]
    assert a[4] == b[4] == 31
    assert a[0] - b[0] == pytest.approx(expected[0], abs=0.03)
    assert a[2] - b[2] == pytest.approx(expected[1], abs=0.03)


def test_gecoris_s_midnight_tide_explains_most_of_the_per_epoch_range_difference(station,
                                                                                 full_chain):
    """gecoris evaluates the tide at the acquisition's decimal hour taken as seconds of
    the day (data README): near 00:00 UTC.  pcassoc's tide model evaluated at that time
    instead of the acquisition's accounts for most of the epoch-to-epoch scatter of
    pcassoc − gecoris in range (0.126 m → 0.057 m, measured 2026-12-18) and some in
    azimuth; what stays is said in docs/radar.md."""
    from pcassoc.sar.corrections import tide_radar_shift_m
    from pcassoc.sar.corrections.tide import solid_earth_tide_series_enu_m
    from pcassoc.sar.covariance import jacobian_from_geometry
    from pcassoc.sar.positioning import radar_to_ecef

    raw = json.loads(gzip.decompress(shared_file(LOG).read_bytes()))
    stack = raw["stacks"][0]
    good = [r for r in stack["data"]["array"] if r[2]]
    result = full_chain
    theirs = np.array([[r[7], r[8]] for r in good])
    ours = np.column_stack([result.table["azimuth_difference_m"],
                            result.table["range_difference_m"]])
    lon, lat, _ = station.reflectors["LHE-KU-1"]
    jacobians, when, gecoris_time = [], [], []
    for product, (_, _, line, pixel), row in zip(station.products, station.peaks, good):
        at = radar_to_ecef(product, np.array([line]), np.array([pixel]), np.zeros(1), 460.0,
                           Corrections(solid_earth_tide=False, calibration=False))
        jacobians.append(jacobian_from_geometry(product.orbit, at.azimuth_time_s,
                                                at.xyz_ecef)[0])
        when.append(product.orbit.datetimes(at.azimuth_time_s)[0])
        start = stack["stack"]["metadata"][row[0]]["acqDate"]["str"]  # "YYYY-MM-DD hh:mm:ss"
        hours, minutes, seconds = (int(v) for v in start[11:].split(":"))
        gecoris_time.append(np.datetime64(start[:10], "ns") + np.timedelta64(
            int((hours + minutes / 60 + seconds / 3600) * 1e9), "ns"))
    tide = (solid_earth_tide_series_enu_m([lon], [lat], np.array(when))
            - solid_earth_tide_series_enu_m([lon], [lat], np.array(gecoris_time)))[:, 0]
    moved = tide_radar_shift_m(tide, np.array(jacobians))[:, ::-1]  # azimuth, range
    difference = ours - theirs
    explained = difference - moved
    assert difference[:, 1].std(ddof=1) > 0.10
    assert explained[:, 1].std(ddof=1) < 0.07
    assert explained[:, 0].std(ddof=1) < difference[:, 0].std(ddof=1)
