"""Range-Doppler geocoding: real Sentinel-1 tie points, round trips, clear failures."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import shared_file
from pcassoc.errors import ConvergenceError, InputError
from pcassoc.geodesy.ecef import ecef_to_geodetic, geodetic_to_ecef
from pcassoc.sar.geocoding import geo2rdr, rdr2geo
from pcassoc.sar.orbit import Orbit

S1_ANNOTATION = "sar/s1_sarsen/s1a-iw1-slc-vv-20220104t170558-20220104t170623-041314-04e951-004.xml"


def _circular_orbit(inclination_deg=98.0, n=30, spacing_s=10.0):
    """A circular orbit 700 km up (Kepler speed), ECEF ignoring Earth rotation."""
    radius = 6_378_137.0 + 700_000.0
    omega = np.sqrt(3.986004418e14 / radius**3)
    t = np.arange(n) * spacing_s
    inc = np.radians(inclination_deg)
    u = omega * t
    position = radius * np.column_stack([np.cos(u), np.sin(u) * np.cos(inc), np.sin(u) * np.sin(inc)])
    velocity = radius * omega * np.column_stack(
        [-np.sin(u), np.cos(u) * np.cos(inc), np.cos(u) * np.sin(inc)])
    return Orbit(np.datetime64("2020-01-01T00:00:00", "ns"), t, position, velocity, "synthetic")


def test_round_trip_on_a_synthetic_orbit_is_sub_millimetre():
    orbit = _circular_orbit()
    rng = np.random.default_rng(0)
    t = rng.uniform(50, 230, 500)
    r = rng.uniform(800e3, 900e3, 500)
    h = rng.uniform(-50, 3000, 500)
    for side in ("right", "left"):
        xyz = rdr2geo(orbit, t, r, h, side)
        _, _, height = ecef_to_geodetic(xyz)
        np.testing.assert_allclose(height, h, atol=1e-4)
        t2, r2 = geo2rdr(orbit, xyz)
        np.testing.assert_allclose(t2, t, atol=1e-8)
        np.testing.assert_allclose(r2, r, atol=1e-4)
        again = rdr2geo(orbit, t2, r2, h, side)
        assert np.linalg.norm(again - xyz, axis=1).max() < 1e-3
    # the two sides are mirror images across the ground track
    assert np.linalg.norm(rdr2geo(orbit, t, r, h, "left") - rdr2geo(orbit, t, r, h, "right"),
                          axis=1).min() > 100e3


def test_right_looking_is_to_the_right_of_the_velocity():
    orbit = _circular_orbit()
    xyz = rdr2geo(orbit, [100.0], [850e3], [0.0], "right")
    position, velocity = orbit.interpolate(np.array([100.0]))
    right = np.cross(velocity[0], position[0])
    assert (xyz[0] - position[0]) @ right > 0


def test_failures_name_the_point():
    orbit = _circular_orbit()
    with pytest.raises(ConvergenceError, match="point 1"):
        rdr2geo(orbit, [100.0, 100.0], [850e3, 100e3], [0.0, 0.0])  # 100 km cannot reach
    with pytest.raises(InputError, match="outside the orbit"):
        rdr2geo(orbit, [1e5], [850e3], [0.0])
    with pytest.raises(InputError, match="point 0 has a NaN"):
        rdr2geo(orbit, [np.nan], [850e3], [0.0])
    with pytest.raises(InputError, match="NaN"):
        geo2rdr(orbit, np.array([[np.nan, 0, 0]]))
    far = geodetic_to_ecef(0.0, -80.0, 0.0)  # never at zero Doppler within this short arc
    with pytest.raises(ConvergenceError, match="point 0"):
        geo2rdr(_circular_orbit(n=3), far)


@pytest.fixture(scope="module")
def sentinel1():
    from pcassoc.sar.products import read_sentinel1

    return read_sentinel1(shared_file(S1_ANNOTATION))


def test_sentinel1_geolocation_grid_rdr2geo_within_5_cm(sentinel1):
    g = sentinel1.geolocation_grid()
    xyz = sentinel1.rdr2geo(g["azimuth_time"], g["slant_range"], g["height"])
    truth = geodetic_to_ecef(g["lon"], g["lat"], g["height"])
    error = np.linalg.norm(xyz - truth, axis=1)
    assert error.max() < 0.05, f"max 3-D error {error.max():.4f} m"


def test_sentinel1_geolocation_grid_geo2rdr(sentinel1):
    g = sentinel1.geolocation_grid()
    truth = geodetic_to_ecef(g["lon"], g["lat"], g["height"])
    azimuth_time, slant_range = sentinel1.geo2rdr(truth)
    azimuth_error_s = np.abs((azimuth_time - g["azimuth_time"]).astype(np.int64)) * 1e-9
    assert azimuth_error_s.max() < 2e-6, f"azimuth {azimuth_error_s.max() * 1e6:.2f} µs"
    assert np.abs(slant_range - g["slant_range"]).max() < 0.01
    back = sentinel1.rdr2geo(azimuth_time, slant_range, g["height"])
    assert np.linalg.norm(back - truth, axis=1).max() < 1e-3


def test_many_points_vectorised(sentinel1):
    g = sentinel1.geolocation_grid()
    n = 200_000
    rng = np.random.default_rng(1)
    pick = rng.integers(0, len(g), n)
    xyz = sentinel1.rdr2geo(g["azimuth_time"][pick], g["slant_range"][pick] + rng.normal(0, 50, n),
                            g["height"][pick])
    assert xyz.shape == (n, 3) and np.isfinite(xyz).all()


ENVISAT = ("sar/envisat_pyrosar/ASA_IMS_1PNESA20040703_205338_000000182028_00172_12250_"
           "00001672562030318361237.N1")


def test_envisat_tie_points_within_30_cm_at_the_header_terrain_height():
    from pcassoc.sar.products.envisat import read_envisat

    product = read_envisat(shared_file(ENVISAT))
    g = product.geolocation_grid()
    xyz = product.rdr2geo(g["azimuth_time"], g["slant_range"], g["height"])
    truth = geodetic_to_ecef(g["lon"], g["lat"], g["height"])
    error = np.linalg.norm(xyz - truth, axis=1)
    # the annotation rounds lat/lon to 1e-6° (≈ 0.1 m) and its grid to the processor's
    # own orbit model: measured max 0.294 m, median 0.157 m
    assert error.max() < 0.3, f"max {error.max():.3f} m"
