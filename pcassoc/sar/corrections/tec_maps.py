"""Global maps of vertical total electron content, interpolated in space and time.

The maps come from IONEX files (:func:`pcassoc.sar.corrections.ionex.read_ionex`).
Interpolation follows the IONEX format's own recommendation (Schaer, Gurtner & Feltens
1998): bilinear in latitude and longitude, and between two maps in time with each map
rotated with the Sun (longitude shifted by 360° per day times the time from the map's
epoch), since the ionosphere is fixed to the Sun rather than the Earth.  The value is taken
at the line of sight's pierce point through the maps' thin shell (:func:`pierce_point_deg`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import InputError
from ...geodesy.ecef import ecef_to_geodetic

__all__ = ["TecMaps", "pierce_point_deg"]


@dataclass(frozen=True)
class TecMaps:
    """Vertical TEC maps (one or more IONEX files).

    Attributes
    ----------
    epochs : (M,) datetime64[ns]
        UTC time of each map, increasing.
    lat_deg : (Y,) float64, increasing
    lon_deg : (X,) float64, increasing
    tec_tecu : (M, Y, X) float64
        Vertical TEC, TECU (NaN where the file has no value).
    shell_height_m : float
        Height of the single-layer shell the maps refer to.
    base_radius_m : float
    source : str
    """

    epochs: np.ndarray
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    tec_tecu: np.ndarray
    shell_height_m: float
    base_radius_m: float
    source: str

    def vertical_tec_tecu(self, lon_deg: np.ndarray, lat_deg: np.ndarray,
                          time_utc: np.datetime64) -> np.ndarray:
        """(N,) vertical TEC at points of the shell (lon, lat in degrees) at one time.

        Raises
        ------
        InputError
            When the time lies outside the maps, or a point falls on a missing value.
        """
        lon = np.atleast_1d(np.asarray(lon_deg, dtype=np.float64))
        lat = np.atleast_1d(np.asarray(lat_deg, dtype=np.float64))
        when = np.datetime64(time_utc, "ns")
        if not self.epochs[0] <= when <= self.epochs[-1]:
            raise InputError(f"{self.source}: no TEC map around {when} (the maps cover "
                             f"{self.epochs[0]} … {self.epochs[-1]})")
        k = int(np.clip(np.searchsorted(self.epochs, when, side="right") - 1, 0,
                        len(self.epochs) - 2)) if len(self.epochs) > 1 else 0
        if len(self.epochs) == 1:
            return self._bilinear(0, lon, lat)
        t0, t1 = self.epochs[k], self.epochs[k + 1]
        span_s = (t1 - t0) / np.timedelta64(1, "s")
        since_s = (when - t0) / np.timedelta64(1, "s")
        # maps fixed to the Sun: the longitude the point had under each map's Sun
        weight = since_s / span_s
        tec = np.zeros(len(lon))
        if weight < 1.0:
            tec += (1.0 - weight) * self._bilinear(k, lon + since_s * 360.0 / 86400.0, lat)
        if weight > 0.0:
            tec += weight * self._bilinear(k + 1, lon + (since_s - span_s) * 360.0 / 86400.0,
                                           lat)
        if np.isnan(tec).any():
            bad = int(np.flatnonzero(np.isnan(tec))[0])
            raise InputError(f"{self.source}: no TEC value at lon {lon[bad]:.2f}, lat "
                             f"{lat[bad]:.2f} around {when}")
        return tec

    def _bilinear(self, k: int, lon: np.ndarray, lat: np.ndarray) -> np.ndarray:
        lon_axis, lat_axis = self.lon_deg, self.lat_deg
        span = lon_axis[-1] - lon_axis[0]
        if span >= 359.0:  # global: wrap into the grid's longitudes
            lon = (lon - lon_axis[0]) % 360.0 + lon_axis[0]
            lon = np.minimum(lon, lon_axis[-1])
        if (lat < lat_axis[0]).any() or (lat > lat_axis[-1]).any() \
                or (lon < lon_axis[0]).any() or (lon > lon_axis[-1]).any():
            raise InputError(f"{self.source}: a point lies outside the maps' grid")
        i = np.clip(np.searchsorted(lon_axis, lon, side="right") - 1, 0, len(lon_axis) - 2)
        j = np.clip(np.searchsorted(lat_axis, lat, side="right") - 1, 0, len(lat_axis) - 2)
        p = (lon - lon_axis[i]) / (lon_axis[i + 1] - lon_axis[i])
        q = (lat - lat_axis[j]) / (lat_axis[j + 1] - lat_axis[j])
        grid = self.tec_tecu[k]
        return ((1 - p) * (1 - q) * grid[j, i] + p * (1 - q) * grid[j, i + 1]
                + (1 - p) * q * grid[j + 1, i] + p * q * grid[j + 1, i + 1])


def pierce_point_deg(target_m: np.ndarray, satellite_m: np.ndarray, shell_height_m: float,
                     radius_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(lon, lat) in degrees where the line from each target (N, 3) to its satellite
    (N, 3), ECEF, crosses a sphere ``radius_m + shell_height_m`` about the Earth's
    centre (the target's own distance from the centre standing in for ``radius_m``)."""
    target = np.asarray(target_m, dtype=np.float64)
    unit = np.asarray(satellite_m, dtype=np.float64) - target
    unit /= np.linalg.norm(unit, axis=1)[:, None]
    r0 = np.linalg.norm(target, axis=1)
    shell = r0 + shell_height_m
    b = np.einsum("ni,ni->n", target, unit)
    s = -b + np.sqrt(b * b - r0 * r0 + shell * shell)
    lon, lat, _ = ecef_to_geodetic(target + s[:, None] * unit)
    return lon, lat
