"""pcassoc.sar.corrections.ionex.read_ionex and TecMaps: a small IONEX file written here
by the format's rules, with a TEC field fixed to the Sun (the independent truth of the
interpolation)."""

from __future__ import annotations

import gzip

import numpy as np
import pytest

from conftest import one_line
from pcassoc.errors import InputError
from pcassoc.sar.corrections.ionex import read_ionex
from pcassoc.sar.corrections.tec_maps import pierce_point_deg

LATS = np.arange(60.0, 39.9, -2.5)     # IONEX runs north to south
LONS = np.arange(-180.0, 180.1, 5.0)  # global, as the IGS maps


def sun_fixed_tecu(lon_deg, lat_deg, seconds_of_day):
    """A TEC field that moves with the Sun: linear in local solar longitude and latitude."""
    return 20.0 + 0.1 * (lon_deg + 360.0 * seconds_of_day / 86400.0) - 0.2 * (lat_deg - 50.0)


def label(text: str, name: str) -> str:
    return f"{text:<60}{name}"


def write_ionex(path, hours=(0, 2, 4), exponent=-1, hole=None):
    lines = [label("     1.0            IONOSPHERE MAPS     GPS", "IONEX VERSION / TYPE"),
             label(f"{len(hours):6d}", "# OF MAPS IN FILE"),
             label("  6371.0", "BASE RADIUS"),
             label("   450.0 450.0   0.0", "HGT1 / HGT2 / DHGT"),
             label(f"  {LATS[0]:6.1f}{LATS[-1]:6.1f}{-2.5:6.1f}", "LAT1 / LAT2 / DLAT"),
             label(f"  {LONS[0]:6.1f}{LONS[-1]:6.1f}{5.0:6.1f}", "LON1 / LON2 / DLON"),
             label(f"{exponent:6d}", "EXPONENT"), label("", "END OF HEADER")]
    for number, hour in enumerate(hours, start=1):
        lines += [label(f"{number:6d}", "START OF TEC MAP"),
                  label(f"  2020     3     1{hour:6d}     0     0", "EPOCH OF CURRENT MAP")]
        for lat in LATS:
            lines.append(label(f"  {lat:6.1f}{LONS[0]:6.1f}{LONS[-1]:6.1f}{5.0:6.1f}{450.0:6.1f}",
                               "LAT/LON1/LON2/DLON/H"))
            values = np.round(sun_fixed_tecu(LONS, lat, hour * 3600.0) / 10.0**exponent)
            values = values.astype(int)
            if hole is not None and lat == hole[1]:
                values[list(LONS).index(hole[0])] = 9999
            for start in range(0, len(values), 16):
                lines.append("".join(f"{v:5d}" for v in values[start:start + 16]))
        lines.append(label(f"{number:6d}", "END OF TEC MAP"))
    lines.append(label("", "END OF FILE"))
    text = "\n".join(lines) + "\n"
    if str(path).endswith(".gz"):
        path.write_bytes(gzip.compress(text.encode()))
    else:
        path.write_text(text)
    return path


def test_maps_read_and_interpolate_with_the_sun(tmp_path):
    maps = read_ionex(write_ionex(tmp_path / "codg0610.20i"))
    assert maps.tec_tecu.shape == (3, len(LATS), len(LONS))
    assert maps.shell_height_m == 450e3 and maps.lat_deg[0] < maps.lat_deg[-1]
    lon = np.array([4.37, 12.1, 18.99])
    lat = np.array([52.0, 41.3, 48.78])
    for hms in ("00:00:00", "01:00:00", "02:45:00", "04:00:00"):
        seconds = (np.datetime64(f"2020-03-01T{hms}") - np.datetime64("2020-03-01")) \
            / np.timedelta64(1, "s")
        got = maps.vertical_tec_tecu(lon, lat, np.datetime64(f"2020-03-01T{hms}"))
        # exact for a Sun-fixed linear field, up to the file's 0.1 TECU rounding
        np.testing.assert_allclose(got, sun_fixed_tecu(lon, lat, seconds), atol=0.06)


def test_several_days_merge_and_gzip_reads(tmp_path):
    one = write_ionex(tmp_path / "a.20i", hours=(0, 2))
    two = write_ionex(tmp_path / "b.20i.gz", hours=(2, 4))
    maps = read_ionex([one, two])
    assert len(maps.epochs) == 3


@pytest.mark.parametrize("edit, message", [
    (lambda p: p.write_text("not an ionex file\n"), "no END OF HEADER"),
    (lambda p: write_ionex(p, hole=(5.0, 52.5)), "no TEC value"),
])
def test_bad_files_and_holes_fail_in_one_line(tmp_path, edit, message):
    path = tmp_path / "x.20i"
    edit(path)
    with pytest.raises(InputError) as error:
        read_ionex(path).vertical_tec_tecu([4.9], [52.4], np.datetime64("2020-03-01T00:00"))
    one_line(error, str(path), message)


def test_a_time_outside_the_maps_is_refused(tmp_path):
    maps = read_ionex(write_ionex(tmp_path / "c.20i"))
    with pytest.raises(InputError) as error:
        maps.vertical_tec_tecu([4.0], [52.0], np.datetime64("2020-03-02T12:00"))
    one_line(error, "no TEC map around")


def test_the_pierce_point_lies_toward_the_satellite_on_the_shell():
    """A target on the equator at 0° E, the satellite 30° off zenith toward the east at
    700 km: the pierce point at 450 km lies east of it by the angle the spherical
    triangle gives (law of sines, written out here)."""
    r_e, shell = 6371e3, 450e3
    target = np.array([[r_e, 0.0, 0.0]])
    zenith = np.radians(30.0)
    # the satellite far along the line: 30° from the local vertical, in the x-y plane
    satellite = target + 2e6 * np.array([[np.cos(zenith), np.sin(zenith), 0.0]])
    lon, lat = pierce_point_deg(target, satellite, shell, r_e)
    # angle at the Earth's centre: 180° − (180° − 30°) − asin(r_e sin(150°) / (r_e + H))
    inner = np.arcsin(r_e * np.sin(np.pi - zenith) / (r_e + shell))
    expected = np.degrees(zenith - inner)
    assert lat[0] == pytest.approx(0.0, abs=1e-9)
    assert lon[0] == pytest.approx(expected, abs=1e-6)
