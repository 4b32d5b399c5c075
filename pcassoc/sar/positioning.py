"""From image coordinates to corrected 3-D positions: paper eq. 1 then eq. 13.

The chain, for N scatterers of one product (one epoch)::

    line, pixel  ──annotated timing──►  t, r
      LO drift (profile)     : r ← r (1 + δ),   t ← t0 + line Δt (1 + δ)
      bistatic (profile)     : t ← t − r / c
      path delay             : r ← r − troposphere − ionosphere   ("full" mode only)
      solid-earth tide       : r ← r − d · r̂,   t ← t − (d · â) / v_ground
      calibration            : r ← r + r_cal,   t ← t + a_cal / v_ground
    t, r, cross range c  ──range-Doppler + turn about the orbit──►  X (ECEF)

Each step is switchable (:class:`Corrections`) and applies only where the sensor profile
asks for it; the metres each step moved every scatterer are returned with the positions.
In "deviation" mode (ASAR after 2003-12-12) only the epoch's deviation from the mean
delay is applied: for one product with a standard atmosphere that deviation is zero.

Open point (issue 3): the *sign* of the ASAR bistatic term follows method.md's
"t_bi ≈ r / v0 between annotated and zero-Doppler time" with the annotated time later; it
is to be confirmed on corner reflectors (``pcassoc calibrate``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..constants import SPEED_OF_LIGHT_M_S
from ..errors import InputError
from ..geodesy.ecef import ecef_to_geodetic
from .corrections import (
    bistatic_azimuth_shift_s,
    ionospheric_slant_delay_m,
    lo_drift_scale,
    solid_earth_tide_enu_m,
    tide_radar_shift_m,
    tropospheric_slant_delay_m,
)
from .covariance import jacobian_from_geometry, look_angles
from .cross_range_geocoding import geocode_with_cross_range
from .geocoding import rdr2geo
from .product import SarProduct
from .sensors import SensorProfile, sensor_profile

__all__ = ["Corrections", "Positions", "ground_speed_m_s", "radar_to_ecef"]


@dataclass(frozen=True)
class Corrections:
    """Which timing corrections to apply (each only where the sensor profile needs it)."""

    lo_drift: bool = True
    bistatic: bool = True
    troposphere: bool = True
    ionosphere: bool = True
    solid_earth_tide: bool = True
    calibration: bool = True
    tec_tecu: float = 10.0


@dataclass(frozen=True)
class Positions:
    """Corrected radar coordinates and ECEF positions of N scatterers.

    Attributes
    ----------
    xyz_ecef : (N, 3) float64
        ECEF positions (the orbit's frame: ITRF at the epoch), metres.
    azimuth_time_s : (N,) float64
        Corrected zero-Doppler times, seconds after ``orbit.reference_time``.
    slant_range_m : (N,) float64
        Corrected one-way slant ranges, metres.
    range_shift_m, azimuth_shift_m : dict of str to (N,) float64
        How far each applied correction moved each scatterer, metres.
    """

    xyz_ecef: np.ndarray
    azimuth_time_s: np.ndarray
    slant_range_m: np.ndarray
    range_shift_m: dict = field(default_factory=dict)
    azimuth_shift_m: dict = field(default_factory=dict)


def ground_speed_m_s(product: SarProduct, t: np.ndarray, xyz: np.ndarray) -> np.ndarray:
    """(N,) speed of the beam footprint over targets ``xyz`` seen at times ``t``, m/s.

    Taken from the geocoder itself: the distance between the points at the same range
    and height half a tenth of a second either side (orbit speed scaled by radii is 0.4-0.6 %
    off across an ASAR swath).
    """
    position, _ = product.orbit.interpolate(t)
    slant_range = np.linalg.norm(xyz - position, axis=1)
    _, _, height = ecef_to_geodetic(xyz)
    step_s = 0.05
    t_lo = np.maximum(t - step_s, product.orbit.start_s)
    t_hi = np.minimum(t + step_s, product.orbit.stop_s)
    ahead = rdr2geo(product.orbit, t_hi, slant_range, height, product.look_side)
    behind = rdr2geo(product.orbit, t_lo, slant_range, height, product.look_side)
    return np.linalg.norm(ahead - behind, axis=1) / (t_hi - t_lo)


def radar_to_ecef(
    product: SarProduct,
    line: np.ndarray,
    pixel: np.ndarray,
    cross_range_m: np.ndarray,
    reference_height_m: float,
    corrections: Corrections = Corrections(),
    profile: SensorProfile | None = None,
) -> Positions:
    """Corrected ECEF positions of scatterers given by (sub-pixel) line and pixel.

    Parameters
    ----------
    product : SarProduct
    line, pixel : (N,) float64
        Sub-pixel image position of each scatterer's peak.
    cross_range_m : (N,) float64
        Cross range relative to the reference point (positive up), metres.
    reference_height_m : float
        Ellipsoidal height of the reference point, metres.
    corrections : Corrections
    profile : SensorProfile, optional
        Defaults to the profile of ``product.sensor``.
    """
    line = np.atleast_1d(np.asarray(line, dtype=np.float64))
    pixel = np.atleast_1d(np.asarray(pixel, dtype=np.float64))
    if line.shape != pixel.shape:
        raise InputError(f"line and pixel: expected equal shapes, got {line.shape} and {pixel.shape}")
    bad = ~(np.isfinite(line) & np.isfinite(pixel))
    if bad.any():
        raise InputError(f"row {int(np.flatnonzero(bad)[0])}: line or pixel is NaN")
    profile = profile or sensor_profile(product.sensor)
    orbit = product.orbit
    epoch = product.first_line_time
    t0 = float(orbit.seconds(epoch))
    range_shift: dict[str, np.ndarray] = {}
    azimuth_shift: dict[str, np.ndarray] = {}

    r = product.pixel_to_range(pixel)
    scale = float(lo_drift_scale(epoch)) if (profile.lo_drift and corrections.lo_drift) else 1.0
    t = t0 + line * product.line_interval_s * scale
    if scale != 1.0:
        range_shift["lo_drift"] = r * (scale - 1.0)
        r = r * scale
    if profile.bistatic_azimuth and corrections.bistatic:
        shift_s = bistatic_azimuth_shift_s(r)
        t = t - shift_s
        azimuth_shift["bistatic"] = -shift_s  # converted to metres below
    # a first position for the angles the remaining corrections depend on
    xyz = geocode_with_cross_range(orbit, t, r, cross_range_m, reference_height_m,
                                   product.look_side)
    ground_speed = ground_speed_m_s(product, t, xyz)
    if "bistatic" in azimuth_shift:
        azimuth_shift["bistatic"] = azimuth_shift["bistatic"] * ground_speed
    lon, lat, height = ecef_to_geodetic(xyz)
    _, incidence = look_angles(orbit, t, xyz)
    if profile.correction_mode(epoch) == "full":
        if corrections.troposphere:
            delay = tropospheric_slant_delay_m(incidence, lat, height)
            range_shift["troposphere"] = -delay
            r = r - delay
        if corrections.ionosphere:
            frequency = SPEED_OF_LIGHT_M_S / product.wavelength_m
            delay = ionospheric_slant_delay_m(incidence, frequency, corrections.tec_tecu)
            range_shift["ionosphere"] = -delay
            r = r - delay
    if corrections.solid_earth_tide:
        displacement = solid_earth_tide_enu_m(lon, lat, epoch)
        shifts = tide_radar_shift_m(displacement, jacobian_from_geometry(orbit, t, xyz))
        range_shift["solid_earth_tide"] = -shifts[:, 0]
        azimuth_shift["solid_earth_tide"] = -shifts[:, 1]
        r = r - shifts[:, 0]
        t = t - shifts[:, 1] / ground_speed
    if corrections.calibration and (profile.range_calibration_m or profile.azimuth_calibration_m):
        range_shift["calibration"] = np.full(len(r), profile.range_calibration_m)
        azimuth_shift["calibration"] = np.full(len(r), profile.azimuth_calibration_m)
        r = r + profile.range_calibration_m
        t = t + profile.azimuth_calibration_m / ground_speed
    xyz = geocode_with_cross_range(orbit, t, r, cross_range_m, reference_height_m,
                                   product.look_side)
    return Positions(xyz, t, r, range_shift, azimuth_shift)
