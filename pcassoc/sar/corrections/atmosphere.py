"""Atmospheric path delays: troposphere (Saastamoinen) and ionosphere (first order).

All delays are one-way excess path lengths in metres along the line of sight; add them to
nothing — subtract them from the measured slant range (the signal arrives late, so the
annotated range is too long by the delay).

Troposphere: Saastamoinen's zenith hydrostatic delay from surface pressure, latitude and
height, plus the wet delay from temperature and water-vapour pressure, mapped to slant by
1/cos θ (θ: incidence angle; bending is negligible below 87°).  Surface meteorology may be
given, or taken from a standard atmosphere.

Ionosphere: the group delay 40.3 · TEC / f² (TEC in electrons/m², f in Hz), mapped to
slant through a thin shell at 450 km (≈ 14 mm per TECU at C band in the zenith).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "ionospheric_slant_delay_m",
    "saastamoinen_zenith_delay_m",
    "standard_atmosphere",
    "tropospheric_slant_delay_m",
]

#: 1 TEC unit, electrons per m².
TECU = 1e16
_IONO_CONSTANT = 40.3  # m³/s², first-order group delay coefficient
_SHELL_HEIGHT_M = 450e3
_EARTH_RADIUS_M = 6_371_000.0


def standard_atmosphere(height_m: np.ndarray, relative_humidity: float = 0.5
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Surface pressure (hPa), temperature (K) and water-vapour pressure (hPa) at a height
    (m) in a standard atmosphere (Berg 1948, as used with Saastamoinen)."""
    h = np.asarray(height_m, dtype=np.float64)
    pressure = 1013.25 * (1.0 - 2.2557e-5 * h) ** 5.2568
    temperature = 288.15 - 0.0065 * h
    vapour = relative_humidity * 6.11 * np.exp(17.27 * (temperature - 273.15)
                                               / (temperature - 35.85))
    return pressure, temperature, vapour


def saastamoinen_zenith_delay_m(
    pressure_hpa: np.ndarray,
    temperature_k: np.ndarray,
    vapour_hpa: np.ndarray,
    latitude_deg: np.ndarray,
    height_m: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Zenith hydrostatic and wet delays (m), Saastamoinen (1972).

    Examples
    --------
    >>> zhd, zwd = saastamoinen_zenith_delay_m(1013.25, 288.15, 0.0, 45.0, 0.0)
    >>> round(float(zhd), 3)
    2.307
    """
    phi = np.radians(np.asarray(latitude_deg, dtype=np.float64))
    h_km = np.asarray(height_m, dtype=np.float64) / 1000.0
    gravity = 1.0 - 0.00266 * np.cos(2 * phi) - 0.00028 * h_km
    hydrostatic = 0.0022768 * np.asarray(pressure_hpa, dtype=np.float64) / gravity
    wet = 0.002277 * (1255.0 / np.asarray(temperature_k, dtype=np.float64) + 0.05) * np.asarray(
        vapour_hpa, dtype=np.float64)
    return hydrostatic, wet


def tropospheric_slant_delay_m(
    incidence_deg: np.ndarray,
    latitude_deg: np.ndarray,
    height_m: np.ndarray,
    pressure_hpa: np.ndarray | None = None,
    temperature_k: np.ndarray | None = None,
    vapour_hpa: np.ndarray | None = None,
) -> np.ndarray:
    """One-way tropospheric slant delay (m): Saastamoinen zenith delay / cos(incidence).

    Meteorology not given comes from :func:`standard_atmosphere` at ``height_m``.
    """
    p0, t0, e0 = standard_atmosphere(height_m)
    zhd, zwd = saastamoinen_zenith_delay_m(
        p0 if pressure_hpa is None else pressure_hpa,
        t0 if temperature_k is None else temperature_k,
        e0 if vapour_hpa is None else vapour_hpa,
        latitude_deg,
        height_m,
    )
    return (zhd + zwd) / np.cos(np.radians(np.asarray(incidence_deg, dtype=np.float64)))


def ionospheric_slant_delay_m(incidence_deg: np.ndarray, frequency_hz: float,
                              tec_tecu: np.ndarray = 10.0) -> np.ndarray:
    """One-way ionospheric group delay (m) along the line of sight.

    Parameters
    ----------
    incidence_deg : array_like
        Incidence angle at the ground, degrees.
    frequency_hz : float
        Radar carrier frequency (C band ≈ 5.3 GHz).
    tec_tecu : array_like
        Vertical total electron content, TEC units (default 10, a mid-latitude value).

    Examples
    --------
    >>> round(float(ionospheric_slant_delay_m(0.0, 5.331e9, 1.0)) * 1000, 1)  # mm per TECU
    14.2
    """
    zenith = _IONO_CONSTANT * np.asarray(tec_tecu, dtype=np.float64) * TECU / frequency_hz**2
    sin_shell = _EARTH_RADIUS_M / (_EARTH_RADIUS_M + _SHELL_HEIGHT_M) * np.sin(
        np.radians(np.asarray(incidence_deg, dtype=np.float64)))
    return zenith / np.sqrt(1.0 - sin_shell**2)
