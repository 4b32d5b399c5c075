"""Reference radar geometry for the tests, computed without pcassoc.

A circular orbit about the Earth's centre, Earth rotation ignored, has closed-form answers
to everything the positioning chain needs: the zero-Doppler time of a point (the orbit
velocity is perpendicular to the point where the point's projection on the orbit plane
lies), its slant range, the line of sight and the speed of the beam footprint over it.
pcassoc only gets the orbit's state vectors, as it would from a product, and interpolates
them; the tests compare its answers with these.  Geodetic coordinates come from pyproj
(EPSG:4978 → EPSG:4979) and the solid-earth tide from pysolid's own point routine, never
through :mod:`pcassoc.geodesy` or :mod:`pcassoc.sar`; the published conventions a test
checks against (SNAP's bistatic rule, the LO-drift polynomial, Table I) are written in the
test that uses them.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as dt
import io
from dataclasses import dataclass

import numpy as np
import pyproj

from pcassoc.sar.orbit import Orbit
from pcassoc.sar.product import SarProduct

SPEED_OF_LIGHT_M_S = 299_792_458.0
GM_M3_S2 = 3.986004418e14
WGS84_A_M = 6_378_137.0

_TO_GEODETIC = pyproj.Transformer.from_crs("EPSG:4978", "EPSG:4979", always_xy=True)


@dataclass(frozen=True)
class CircularOrbit:
    """``S(t) = R (a cos ωt + b sin ωt)``, a = x axis, b in the y-z plane at ``inclination``;
    t in seconds after the reference time of :meth:`state_vectors`."""

    altitude_m: float = 700e3
    inclination_deg: float = 98.0

    @property
    def radius_m(self) -> float:
        return WGS84_A_M + self.altitude_m

    @property
    def omega_rad_s(self) -> float:
        return float(np.sqrt(GM_M3_S2 / self.radius_m**3))

    @property
    def _plane(self) -> tuple[np.ndarray, np.ndarray]:
        inc = np.radians(self.inclination_deg)
        return np.array([1.0, 0.0, 0.0]), np.array([0.0, np.cos(inc), np.sin(inc)])

    def state(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, 3) position and velocity, ECEF metres and m/s."""
        a, b = self._plane
        u = self.omega_rad_s * np.atleast_1d(np.asarray(t_s, dtype=np.float64))[:, None]
        position = self.radius_m * (a * np.cos(u) + b * np.sin(u))
        velocity = self.radius_m * self.omega_rad_s * (-a * np.sin(u) + b * np.cos(u))
        return position, velocity

    def state_vectors(self, reference_time: str, n: int = 400, spacing_s: float = 1.0
                      ) -> Orbit:
        """The orbit as a product would carry it: n state vectors from ``reference_time``.

        1 s apart: pcassoc's cubic Hermite then follows the circle to micrometres (at
        10 s its velocity error tilts the zero-Doppler plane by ≈ 1 µs, 7 mm along
        track, more than some of the tolerances here)."""
        t = np.arange(n) * spacing_s
        position, velocity = self.state(t)
        return Orbit(np.datetime64(reference_time, "ns"), t, position, velocity, "circular")

    def zero_doppler(self, xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N,) zero-Doppler time (s) and one-way slant range (m) of ECEF points: the
        velocity ``-a sin u + b cos u`` is perpendicular to X where tan u = X·b / X·a."""
        xyz = np.atleast_2d(xyz)
        a, b = self._plane
        t = np.arctan2(xyz @ b, xyz @ a) / self.omega_rad_s
        position, _ = self.state(t)
        return t, np.linalg.norm(xyz - position, axis=1)

    def footprint_speed(self, xyz: np.ndarray) -> np.ndarray:
        """(N,) speed of the beam footprint over ECEF points seen at zero Doppler, m/s.

        Turning the whole geometry about the orbit normal by ω dt keeps range and zero
        Doppler; the point then leaves its ellipsoidal height surface, and is brought back
        along the cross-range direction (which keeps range and Doppler to first order):
        ``v = ω (w − (w·up) / (ĉ·up) ĉ)``, w = normal × X."""
        xyz = np.atleast_2d(xyz)
        a, b = self._plane
        t, _ = self.zero_doppler(xyz)
        los, along, up = self.directions(xyz, t)
        cross = np.cross(los, along)
        w = np.cross(np.cross(a, b), xyz)
        ratio = np.sum(w * up, axis=1) / np.sum(cross * up, axis=1)
        return self.omega_rad_s * np.linalg.norm(w - ratio[:, None] * cross, axis=1)

    def directions(self, xyz: np.ndarray, t_s: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(N, 3) ECEF unit vectors at points seen at times t: line of sight (sensor to
        point), orbit velocity, and the upward vertical of each point (geodetic)."""
        xyz = np.atleast_2d(xyz)
        position, velocity = self.state(t_s)
        los = xyz - position
        los /= np.linalg.norm(los, axis=1)[:, None]
        along = velocity / np.linalg.norm(velocity, axis=1)[:, None]
        up = enu_rows(*geodetic(xyz)[:2])[:, 2, :]
        return los, along, up


def geodetic(xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(N,) longitude, latitude (degrees) and ellipsoidal height (m) of ECEF points, by
    pyproj."""
    xyz = np.atleast_2d(xyz)
    return _TO_GEODETIC.transform(xyz[:, 0], xyz[:, 1], xyz[:, 2])


def enu_rows(lon_deg: np.ndarray, lat_deg: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rows: the east, north and up unit vectors (ECEF) at geodetic lon, lat."""
    lon, lat = np.radians(np.atleast_1d(lon_deg)), np.radians(np.atleast_1d(lat_deg))
    zero = np.zeros_like(lon)
    east = np.stack([-np.sin(lon), np.cos(lon), zero], axis=-1)
    north = np.stack([-np.sin(lat) * np.cos(lon), -np.sin(lat) * np.sin(lon), np.cos(lat)],
                     axis=-1)
    up = np.stack([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)], axis=-1)
    return np.stack([east, north, up], axis=1)


def asar_like_product(orbit: CircularOrbit = CircularOrbit(),
                      reference_time: str = "2007-02-21T21:20:00",
                      sensor: str = "ENVISAT-ASAR") -> SarProduct:
    """An ASAR IS2-like image (first line 60 s into the orbit, near range 830 km, the IS2
    sampling rate and PRF) on ``orbit``; the default epoch is the paper's master, inside
    ENVISAT's mission (the LO-drift model's span)."""
    vectors = orbit.state_vectors(reference_time)
    return SarProduct(
        sensor=sensor, orbit=vectors, first_line_time=vectors.datetimes(60.0),
        line_interval_s=6.05e-4, near_range_time_s=2 * 830e3 / SPEED_OF_LIGHT_M_S,
        range_sampling_rate_hz=19.20768e6, wavelength_m=0.056236, source="synthetic",
    )


def at_epoch(product: SarProduct, reference_time: str) -> SarProduct:
    """The same geometry acquired at another time (the orbit's reference moved)."""
    orbit = dataclasses.replace(product.orbit,
                                reference_time=np.datetime64(reference_time, "ns"))
    return dataclasses.replace(product, orbit=orbit, first_line_time=orbit.datetimes(60.0))


def annotated_range_m(product: SarProduct, pixel: np.ndarray) -> np.ndarray:
    """One-way slant range of pixels as annotated: c/2 · (τ0 + pixel / f_s)."""
    return 0.5 * SPEED_OF_LIGHT_M_S * (product.near_range_time_s
                                       + np.asarray(pixel) / product.range_sampling_rate_hz)


def pysolid_tide_enu_m(lon_deg: np.ndarray, lat_deg: np.ndarray, epoch: str) -> np.ndarray:
    """(N, 3) solid-earth tide east, north, up (m) at one UTC time, one pysolid
    ``calc_solid_earth_tides_point`` call per point (its own IERS routine)."""
    import pysolid

    start = dt.datetime.fromisoformat(str(np.datetime64(epoch, "s")))
    rows = []
    for lon, lat in zip(np.atleast_1d(lon_deg), np.atleast_1d(lat_deg)):
        with contextlib.redirect_stdout(io.StringIO()):  # pysolid prints a banner
            _, east, north, up = pysolid.calc_solid_earth_tides_point(
                float(lat), float(lon), start, start + dt.timedelta(seconds=60),
                step_sec=60, display=False, verbose=False)
        rows.append((east[0], north[0], up[0]))
    return np.array(rows)
