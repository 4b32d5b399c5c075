"""Orbit interpolation: Hermite (velocity tied to position) against separately
interpolated velocities, on a downlink-like orbit whose velocities are not the
derivative of its positions."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from pcassoc.errors import InputError
from pcassoc.sar.geocoding import geo2rdr, rdr2geo
from pcassoc.sar.orbit import Orbit

RADIUS_M = 6_378_137.0 + 700_000.0
OMEGA = np.sqrt(3.986004418e14 / RADIUS_M**3)
INCLINATION = np.radians(98.0)
EPOCH = np.datetime64("2020-01-01T00:00:00", "ns")


def true_position(t):
    u = OMEGA * np.asarray(t, dtype=float)
    return RADIUS_M * np.stack([np.cos(u), np.sin(u) * np.cos(INCLINATION),
                                np.sin(u) * np.sin(INCLINATION)], axis=-1)


def true_velocity(t):
    u = OMEGA * np.asarray(t, dtype=float)
    return RADIUS_M * OMEGA * np.stack([-np.sin(u), np.cos(u) * np.cos(INCLINATION),
                                        np.cos(u) * np.sin(INCLINATION)], axis=-1)


def velocity_bias(t):
    """A smooth bias of about 6 mm/s rms, as in Sentinel-1 downlink-orbit annotations."""
    t = np.asarray(t, dtype=float)
    return np.stack([0.008 * np.sin(2 * np.pi * t / 700.0),
                     0.006 * np.cos(2 * np.pi * t / 900.0),
                     0.004 * np.sin(2 * np.pi * t / 500.0 + 1.0)], axis=-1)


def annotated_velocity(t):
    return true_velocity(t) + velocity_bias(t)


def _orbit(velocities: str, spacing_s: float = 10.0, n: int = 40) -> Orbit:
    t = np.arange(n) * spacing_s
    return Orbit(EPOCH, t, true_position(t), annotated_velocity(t), "downlink-like",
                 velocities=velocities)


def processor_time(xyz: np.ndarray, near_s: float) -> float:
    """The azimuth time the processor gives a point: zero Doppler with the annotated
    velocities, (p(t) − x) · v_annotated(t) = 0, solved here on the analytic orbit."""
    return brentq(lambda t: float((true_position(t) - xyz) @ annotated_velocity(t)),
                  near_s - 5.0, near_s + 5.0, xtol=1e-12)


@pytest.fixture(scope="module")
def targets():
    """Ground points 820–880 km from the orbit (placed with the true orbit)."""
    t = np.arange(60) * 10.0
    true = Orbit(EPOCH, t, true_position(t), true_velocity(t), "true")
    rng = np.random.default_rng(1)
    time_s = rng.uniform(100.0, 300.0, 40)
    return time_s, rdr2geo(true, time_s, rng.uniform(820e3, 880e3, 40), 0.0, "right")


def test_the_velocity_bias_is_like_a_downlink_orbit():
    t = np.arange(0.0, 400.0, 1.0)
    rms = np.sqrt(np.mean(np.sum(velocity_bias(t) ** 2, axis=1)))
    assert 0.004 < rms < 0.008


def test_separate_velocities_reproduce_the_processor_where_hermite_does_not(targets):
    near, xyz = targets
    expected = np.array([processor_time(x, t) for x, t in zip(xyz, near)])
    speed = np.linalg.norm(true_velocity(expected), axis=1)
    off_m = {}
    for mode in ("separate", "hermite"):
        time_s, _ = geo2rdr(_orbit(mode), xyz)
        off_m[mode] = np.abs(time_s - expected) * speed
    assert off_m["separate"].max() < 0.01       # metres along track
    assert np.median(off_m["hermite"]) > 0.1    # decimetres: the tilted zero-Doppler plane


def test_separate_interpolation_is_exact_at_the_vectors_and_close_between():
    orbit = _orbit("separate")
    position, velocity, acceleration = orbit.interpolate(orbit.time_s[3:-3], derivatives=2)
    np.testing.assert_allclose(position, orbit.position_m[3:-3], atol=1e-6)
    np.testing.assert_allclose(velocity, orbit.velocity_m_s[3:-3], atol=1e-9)
    t = np.linspace(35.0, 355.0, 97)
    position, velocity, acceleration = orbit.interpolate(t, derivatives=2)
    np.testing.assert_allclose(position, true_position(t), atol=1e-3)
    np.testing.assert_allclose(velocity, annotated_velocity(t), atol=1e-6)
    # the acceleration is the derivative of the velocities' polynomial
    step = 1e-3
    _, ahead = orbit.interpolate(t + step)
    _, behind = orbit.interpolate(t - step)
    np.testing.assert_allclose(acceleration, (ahead - behind) / (2 * step), atol=1e-6)


def test_unknown_velocity_mode_is_refused():
    with pytest.raises(InputError, match="orbit velocities: expected one of hermite, separate"):
        _orbit("spline")
