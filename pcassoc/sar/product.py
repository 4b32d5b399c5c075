"""A SAR product's geometry: orbit, timing and sensor, whatever file it came from.

Readers (``pcassoc.sar.products``) fill a :class:`SarProduct`; geocoding works on it.
Slant range is one-way, metres: ``r = c/2 · (τ0 + pixel / f_s)``; azimuth time is
``datetime64[ns]`` (UTC): ``t = t0 + line · Δt``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..constants import SPEED_OF_LIGHT_M_S
from ..errors import InputError
from .geocoding import geo2rdr, rdr2geo
from .orbit import Orbit

__all__ = ["GeolocationGrid", "SarProduct"]


@dataclass(frozen=True)
class GeolocationGrid:
    """Annotated tie points of a product (columns of equal length G).

    Attributes
    ----------
    azimuth_time : (G,) datetime64[ns]
        Zero-Doppler azimuth time (UTC), the form ``SarProduct.rdr2geo`` accepts.
    slant_range : (G,) float64
        One-way slant range, metres.
    lat, lon : (G,) float64
        Geodetic latitude and longitude (WGS84), degrees.
    height : (G,) float64
        Ellipsoidal height, metres.
    line, pixel : (G,) float64
        Image coordinates of the tie points.

    Examples
    --------
    >>> grid = GeolocationGrid(np.array(["2007-02-21T10:00:40"], "datetime64[ns]"),
    ...                        np.array([861783.7]), np.array([52.0107]), np.array([4.3600]),
    ...                        np.array([44.0]), np.array([15000.0]), np.array([2500.0]))
    >>> len(grid), grid["slant_range"].tolist()  # columns by name, as SarProduct.rdr2geo takes
    (1, [861783.7])
    """

    azimuth_time: np.ndarray
    slant_range: np.ndarray
    lat: np.ndarray
    lon: np.ndarray
    height: np.ndarray
    line: np.ndarray
    pixel: np.ndarray

    def __getitem__(self, column: str) -> np.ndarray:
        return getattr(self, column)

    def __len__(self) -> int:
        return len(self.azimuth_time)


@dataclass(frozen=True)
class SarProduct:
    """Geometry of one SAR acquisition.

    Attributes
    ----------
    sensor : str
        Sensor / profile name, e.g. ``"ENVISAT-ASAR"``, ``"SENTINEL-1A"``.
    orbit : Orbit
        State vectors (ECEF) covering the acquisition.
    first_line_time : numpy.datetime64
        Azimuth time of line 0 (UTC, ns).
    line_interval_s : float
        Azimuth time between lines, seconds (1/PRF for stripmap).
    near_range_time_s : float
        Two-way slant range time of pixel 0, seconds.
    range_sampling_rate_hz : float
        Range sampling rate, Hz.
    wavelength_m : float
        Radar wavelength, metres.
    look_side : {"right", "left"}
    heading_deg : float or None
        Platform heading, degrees clockwise from north, where annotated.
    n_lines, n_pixels : int or None
        Image size, where annotated.
    geolocation : GeolocationGrid or None
        Annotated tie points, where the product has them.
    source : str
        File the product was read from.
    metadata : dict
        Other annotated values, as read (names as in the product).

    Examples
    --------
    A round trip, image position → ECEF at 44 m ellipsoidal height → image position:

    >>> from pcassoc import open_product
    >>> product = open_product("samples/asar_delft/products/asar_20070221.toml")
    >>> t = product.line_to_time(np.array([15000.0]))  # zero-Doppler time, datetime64[ns]
    >>> r = product.pixel_to_range(np.array([2500.0]))  # one-way slant range, m
    >>> str(t[0]), r.round(3).tolist()
    ('2007-02-21T10:00:40.000000000', [861783.729])
    >>> xyz = product.rdr2geo(t, r, np.array([44.0]))  # (N, 3) ECEF, m
    >>> t2, r2 = product.geo2rdr(xyz)
    >>> product.time_to_line(t2).round(3).tolist(), product.range_to_pixel(r2).round(3).tolist()
    ([15000.0], [2500.0])
    """

    sensor: str
    orbit: Orbit
    first_line_time: np.datetime64
    line_interval_s: float
    near_range_time_s: float
    range_sampling_rate_hz: float
    wavelength_m: float
    look_side: str = "right"
    heading_deg: float | None = None
    n_lines: int | None = None
    n_pixels: int | None = None
    geolocation: GeolocationGrid | None = None
    source: str = ""
    metadata: dict = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        where = f"{self.source}: " if self.source else ""
        if self.look_side not in ("right", "left"):
            raise InputError(f"{where}look_side: expected 'right' or 'left', got {self.look_side!r}")
        for name in ("line_interval_s", "near_range_time_s", "range_sampling_rate_hz",
                     "wavelength_m"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise InputError(f"{where}{name}: expected a value > 0, got {value!r}")

    # --- image coordinates <-> time and range -----------------------------------------
    def _bursts_s(self) -> tuple[int, np.ndarray] | None:
        """(lines per burst, (B,) start of each burst in seconds after
        ``first_line_time``) of a burst (TOPS) product, or None."""
        bursts = self.metadata.get("bursts") if isinstance(self.metadata, dict) else None
        if not bursts or len(bursts.get("azimuth_time", ())) == 0:
            return None
        starts = np.asarray(bursts["azimuth_time"], dtype="datetime64[ns]") - self.first_line_time
        return int(bursts["lines_per_burst"]), starts.astype(np.int64) * 1e-9

    def line_offset_s(self, line: np.ndarray) -> np.ndarray:
        """Seconds after ``first_line_time`` of (fractional) lines.

        ``line · Δt``; for a burst (TOPS) product within each line's burst: burst k holds
        lines k·L … (k+1)·L − 1 and starts at its own annotated time (the bursts overlap
        in time, so the stacked lines are no single time axis).
        """
        line = np.asarray(line, dtype=np.float64)
        bursts = self._bursts_s()
        if bursts is None:
            return line * self.line_interval_s
        lines, starts = bursts
        k = np.clip(np.floor(line / lines), 0, len(starts) - 1).astype(np.int64)
        return starts[k] + (line - k * lines) * self.line_interval_s

    def line_to_time(self, line: np.ndarray) -> np.ndarray:
        """Azimuth time (datetime64[ns]) of (fractional) lines (burst by burst for TOPS)."""
        ns = np.round(self.line_offset_s(line) * 1e9)
        return self.first_line_time + ns.astype(np.int64).astype("timedelta64[ns]")

    def time_to_line(self, azimuth_time: np.ndarray) -> np.ndarray:
        """Fractional line of azimuth times (datetime64).  For a burst (TOPS) product, in
        the burst whose middle is nearest the time (bursts overlap: a time lies in two)."""
        delta = np.asarray(azimuth_time, dtype="datetime64[ns]") - self.first_line_time
        offset = delta.astype(np.int64) * 1e-9
        bursts = self._bursts_s()
        if bursts is None:
            return offset / self.line_interval_s
        lines, starts = bursts
        middle = starts + 0.5 * lines * self.line_interval_s
        k = np.abs(np.atleast_1d(offset)[:, None] - middle[None, :]).argmin(axis=1)
        out = k * lines + (np.atleast_1d(offset) - starts[k]) / self.line_interval_s
        return out.reshape(np.shape(offset))

    def pixel_to_range(self, pixel: np.ndarray) -> np.ndarray:
        """One-way slant range (m) of (fractional) pixels."""
        pixel = np.asarray(pixel, dtype=np.float64)
        return 0.5 * SPEED_OF_LIGHT_M_S * (self.near_range_time_s + pixel / self.range_sampling_rate_hz)

    def range_to_pixel(self, slant_range_m: np.ndarray) -> np.ndarray:
        """Fractional pixel of one-way slant ranges (m)."""
        two_way = 2.0 * np.asarray(slant_range_m, dtype=np.float64) / SPEED_OF_LIGHT_M_S
        return (two_way - self.near_range_time_s) * self.range_sampling_rate_hz

    # --- geocoding --------------------------------------------------------------------
    def rdr2geo(self, azimuth_time: np.ndarray, slant_range: np.ndarray,
                height: np.ndarray) -> np.ndarray:
        """ECEF (N, 3) m of zero-Doppler azimuth times (datetime64), one-way slant ranges
        (m) and ellipsoidal heights (m); see :func:`pcassoc.sar.geocoding.rdr2geo`."""
        t = self.orbit.seconds(np.asarray(azimuth_time, dtype="datetime64[ns]"))
        return rdr2geo(self.orbit, t, slant_range, height, self.look_side)

    def geo2rdr(self, xyz_ecef: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Zero-Doppler azimuth time (datetime64[ns]) and one-way slant range (m) of ECEF
        points (N, 3); see :func:`pcassoc.sar.geocoding.geo2rdr`."""
        t, r = geo2rdr(self.orbit, xyz_ecef)
        return self.orbit.datetimes(t), r

    def geolocation_grid(self) -> GeolocationGrid:
        """The annotated tie points; InputError when the product has none."""
        if self.geolocation is None:
            raise InputError(f"{self.source or 'product'}: has no geolocation grid")
        return self.geolocation
