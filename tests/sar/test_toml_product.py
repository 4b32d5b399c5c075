"""The TOML product description: a real product written as TOML geocodes identically."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import doppler_toml, shared_file
from pcassoc import open_product
from pcassoc.errors import ProductError
from test_geocoding import ENVISAT


def _as_toml(product) -> str:
    lines = [
        f'sensor = "{product.sensor}"',
        f'first_line_time = "{product.first_line_time}"',
        f"line_interval_s = {product.line_interval_s!r}",
        f"near_range_time_s = {product.near_range_time_s!r}",
        f"range_sampling_rate_hz = {product.range_sampling_rate_hz!r}",
        f"wavelength_m = {product.wavelength_m!r}",
        f'look_side = "{product.look_side}"',
        f'orbit_velocities = "{product.orbit.velocities}"',
    ]
    for t, p, v in zip(product.orbit.datetimes(product.orbit.time_s), product.orbit.position_m,
                       product.orbit.velocity_m_s):
        lines += ["[[state_vectors]]", f'time = "{t}"',
                  f"position_m = [{', '.join(map(repr, p.tolist()))}]",
                  f"velocity_m_s = [{', '.join(map(repr, v.tolist()))}]"]
    return "\n".join(lines) + "\n"


def test_envisat_as_toml_geocodes_identically(tmp_path):
    envisat = open_product(shared_file(ENVISAT))
    path = tmp_path / "asar.toml"
    path.write_text(_as_toml(envisat))
    described = open_product(path)
    g = envisat.geolocation_grid()
    np.testing.assert_allclose(
        described.rdr2geo(g["azimuth_time"], g["slant_range"], g["height"]),
        envisat.rdr2geo(g["azimuth_time"], g["slant_range"], g["height"]), atol=1e-6)


GOOD = """sensor = "GENERIC"
first_line_time = "2007-02-21T21:23:45.5"
line_interval_s = 6.05e-4
near_range_time_s = 5.5e-3
range_sampling_rate_hz = 19.2e6
wavelength_m = 0.056
[[state_vectors]]
time = "2007-02-21T21:23:40"
position_m = [7000000.0, 0.0, 0.0]
velocity_m_s = [0.0, 0.0, 7500.0]
[[state_vectors]]
time = "2007-02-21T21:23:50"
position_m = [6999960.0, 0.0, 75000.0]
velocity_m_s = [-80.0, 0.0, 7499.0]
"""


@pytest.mark.parametrize("edit, message", [
    (lambda t: 'colour = "red"\n' + t, "unknown key 'colour'"),
    (lambda t: t.replace("wavelength_m = 0.056\n", ""), "missing key 'wavelength_m'"),
    (lambda t: t.replace("wavelength_m = 0.056", 'wavelength_m = "C"'), "wavelength_m must be"),
    (lambda t: t.replace("[7000000.0, 0.0, 0.0]", "[7000000.0, 0.0]"),
     r"state_vectors\[0\].position_m"),
    (lambda t: t.replace('"2007-02-21T21:23:45.5"', '"yesterday"'), "first_line_time"),
    (lambda t: t.replace("wavelength_m = 0.056", "wavelength_m = -1.0"), "wavelength_m"),
    (lambda t: "sensor = [", "not valid TOML"),
    (lambda t: 'orbit_velocities = "spline"\n' + t, "orbit velocities: expected one of"),
])
def test_bad_descriptions_name_the_key(tmp_path, edit, message):
    path = tmp_path / "p.toml"
    path.write_text(edit(GOOD))
    with pytest.raises(ProductError, match=message) as caught:
        open_product(path)
    assert str(path) in str(caught.value)


def test_good_description_reads(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text(GOOD)
    product = open_product(path)
    assert product.sensor == "GENERIC" and product.look_side == "right"
    assert len(product.orbit.time_s) == 2


@pytest.mark.shared_data
def test_sentinel1_as_toml_carries_the_bistatic_keys(tmp_path):
    """A Sentinel-1 product written as TOML with its four bistatic keys and its [doppler]
    table positions like the annotation; without them the terms are not applied, and the
    result says so."""
    import dataclasses

    from pcassoc.sar.positioning import Corrections, radar_to_ecef
    from pcassoc.sar.products import read_sentinel1

    alone = read_sentinel1(shared_file(
        "sar/s1_sarsen/s1a-iw1-slc-vv-20220104t170558-20220104t170623-041314-04e951-004.xml"))
    tau_mid = alone.near_range_time_s + 0.5 * alone.n_pixels / alone.range_sampling_rate_hz
    product = dataclasses.replace(
        alone, metadata={**alone.metadata, "mid_swath_range_time_s": tau_mid})
    text = _as_toml(product) + "".join([
        "bistatic_delay_applied = true\n", f"rank = {product.metadata['rank']}\n",
        f"pri_s = {product.metadata['pri']!r}\n", f"mid_swath_range_time_s = {tau_mid!r}\n"])
    # the TOML keys go before the first [[state_vectors]] table
    head, vectors = text.split("[[state_vectors]]", 1)
    keys = text[text.index("bistatic_delay_applied"):]
    path = tmp_path / "s1.toml"
    path.write_text(head + keys + "[[state_vectors]]" + vectors.replace(keys, "")
                    + doppler_toml(product.metadata["doppler"]))
    toml = open_product(path)
    only = Corrections(lo_drift=False, troposphere=False, ionosphere=False,
                       solid_earth_tide=False, calibration=False)
    line, pixel = np.array([700.0, 700.0]), np.array([100.0, 20000.0])
    ours = radar_to_ecef(toml, line, pixel, np.zeros(2), 0.0, only)
    theirs = radar_to_ecef(product, line, pixel, np.zeros(2), 0.0, only)
    assert ours.skipped == {} and "bistatic" in ours.azimuth_shift_m
    for name in ("bistatic", "fm_rate_mismatch"):
        np.testing.assert_allclose(ours.azimuth_shift_m[name], theirs.azimuth_shift_m[name],
                                   rtol=1e-9)
    np.testing.assert_allclose(ours.range_shift_m["doppler_range"],
                               theirs.range_shift_m["doppler_range"], rtol=1e-9)
    np.testing.assert_allclose(ours.xyz_ecef, theirs.xyz_ecef, atol=1e-3)
    path.write_text(_as_toml(product))  # without the keys
    bare = radar_to_ecef(open_product(path), line, pixel, np.zeros(2), 0.0, only)
    assert set(bare.skipped) == {"bistatic", "doppler_range", "fm_rate_mismatch"}
    assert "bistatic" not in bare.azimuth_shift_m and "doppler_range" not in bare.range_shift_m
