"""From image coordinates to corrected 3-D positions: paper eq. 1 then eq. 13.

The chain, for N scatterers of one product (one epoch)::

    line, pixel  ──annotated timing──►  t, r
      LO drift (profile)     : r ← r (1 + δ),   t ← t0 + line Δt (1 + δ)
      bistatic (profile)     : t ← t − r / c                                      (ASAR)
                               t ← t + τ/2 + τ_mid/2 − rank·PRI, τ = 2r/c   (Sentinel-1,
                                   where the annotation gives τ_mid, rank and PRI)
      Doppler range (profile): r ← r + (c/2) f / K_r        (f the target's Doppler)
      path delay             : r ← r − troposphere − ionosphere   ("full" mode)
                               r ← r − ΔZTD / cos θ                ("deviation" mode)
      solid-earth tide       : r ← r − d · r̂,   t ← t − (d · â) / v_ground
                               with d = tide(epoch)              ("full" mode)
                                    d = tide(epoch) − mean tide   ("deviation" mode)
      FM-rate mismatch       : t ← t − f (1/k_geo − 1/k_a)    (Sentinel-1: k_a the
                                   processor's at the measured τ, k_geo the target's at
                                   its corrected range)
      calibration            : r ← r + r_cal,   t ← t + a_cal / v_ground
    t, r, cross range c  ──range-Doppler + turn about the orbit──►  X (ECEF)

Each step is switchable (:class:`Corrections`) and applies only where the sensor profile
asks for it; the metres each step moved every scatterer are returned with the positions.

"Deviation" mode (ASAR after the 2003-12-12 SWST bias update, docs/method.md §1): the mean
path delay and the mean tide at the calibration sites are already in the annotated
timing, so only the epoch's deviation from them is removed:

- path delay: the standard-atmosphere model is not applied; a measured zenith delay
  deviation ΔZTD of the epoch (``Corrections.zenith_delay_deviation_m``, e.g. from GNSS or
  a weather model, minus its mean over the stack) is mapped by 1 / cos θ and removed.
  In "full" mode a given ΔZTD is removed on top of the model (it is then the epoch's
  delay minus the model's);
- solid-earth tide: ``tide(epoch) − mean tide``, the mean over the stack's acquisition
  times (``Corrections.tide_mean_epochs``), or, when none are given, over the synthetic
  same-pass stack of :func:`pcassoc.sar.corrections.same_pass_epochs`.  For a
  sun-synchronous stack that mean is the permanent tide plus the aliased solar tides,
  ≈ −3 cm up and −3 cm north at Delft: removing the full tide instead moves targets by
  that much.

Sign conventions of the bistatic and LO-drift terms, with their sources:
:mod:`pcassoc.sar.corrections.timing`.
"""

from __future__ import annotations

import logging

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import NamedTuple

import numpy as np

from ..constants import SPEED_OF_LIGHT_M_S
from ..errors import InputError
from ..geodesy.ecef import ecef_to_geodetic
from .corrections import (
    DopplerHistory,
    bistatic_azimuth_shift_s,
    doppler_range_correction_m,
    fm_rate_mismatch_correction_s,
    geometric_fm_rate_hz_s,
    ionospheric_slant_delay_m,
    lo_drift_scale,
    mean_solid_earth_tide_enu_m,
    s1_bistatic_azimuth_shift_s,
    s1_bistatic_parameters,
    s1_bistatic_unavailable,
    same_pass_epochs,
    solid_earth_tide_enu_m,
    tide_radar_shift_m,
    tropospheric_slant_delay_m,
)
from .corrections.tec_maps import TecMaps, pierce_point_deg
from .corrections.tide import DEFAULT_TIDE_MODEL, TIDE_MODELS
from .covariance import jacobian_from_geometry, look_angles
from .cross_range_geocoding import geocode_with_cross_range
from .geocoding import rdr2geo
from .product import SarProduct
from .sensors import SensorProfile, sensor_profile

log = logging.getLogger(__name__)

#: Vertical TEC when nothing better is given, TECU (a mid-latitude daytime value).
DEFAULT_TEC_TECU = 10.0

__all__ = ["Corrections", "Positions", "ground_speed_m_s", "radar_to_ecef"]


@dataclass(frozen=True)
class Corrections:
    """Which timing corrections to apply (each only where the sensor profile needs it).

    Attributes
    ----------
    lo_drift, bistatic, doppler_range, fm_rate_mismatch : bool
    troposphere, ionosphere, solid_earth_tide, calibration : bool
        Switch each step of the chain (module doc) on or off.
    tec_tecu : float or mapping of date to float
        Vertical total electron content for the ionospheric delay ("full" mode), TECU:
        one value, or one per acquisition date (``"YYYY-MM-DD"`` keys); a date missing
        from the mapping takes the default 10 TECU (and the outputs say so).
    tec_maps : TecMaps, optional
        Global TEC maps (IONEX, :func:`pcassoc.sar.corrections.ionex.read_ionex`): the
        vertical TEC at the line of sight's pierce point at the acquisition time, instead
        of ``tec_tecu``.
    zenith_delay_m : mapping of date to float
        Measured zenith total delays per acquisition date (GNSS, a weather model),
        metres: in "full" mode they replace the standard-atmosphere model for those dates
        (mapped by 1 / cos θ).
    zenith_delay_deviation_m : float or mapping of date to float
        The epoch's measured zenith path-delay deviation from the mean, metres (positive:
        more delay than the mean); mapped by 1 / cos(incidence) and removed from range
        with the troposphere.  A mapping gives one value per acquisition date
        (``"YYYY-MM-DD"`` or datetime64 keys, UTC) for a stack; a date missing from it
        counts as 0 (unknown).
    tide_mean_epochs : sequence of datetime64
        Acquisition times (UTC) of the stack whose mean tide the annotation holds
        ("deviation" mode).  Empty: the synthetic same-pass stack around the epoch.
    tide_model : {"pytmd", "pysolid"}
        The implementation of the IERS solid-earth tide
        (:mod:`pcassoc.sar.corrections.tide`; pysolid is an optional extra).

    Examples
    --------
    >>> corrections = Corrections(solid_earth_tide=False, tec_tecu={"2007-02-21": 12.5})
    >>> corrections.troposphere, corrections.solid_earth_tide, dict(corrections.tec_tecu)
    (True, False, {'2007-02-21': 12.5})
    >>> Corrections(tide_model="iers")
    Traceback (most recent call last):
        ...
    pcassoc.errors.InputError: tide model: expected one of pytmd, pysolid, got 'iers'
    """

    lo_drift: bool = True
    bistatic: bool = True
    doppler_range: bool = True
    fm_rate_mismatch: bool = True
    troposphere: bool = True
    ionosphere: bool = True
    solid_earth_tide: bool = True
    calibration: bool = True
    tec_tecu: float | Mapping[object, float] = DEFAULT_TEC_TECU
    tec_maps: TecMaps | None = None
    zenith_delay_m: Mapping[object, float] = field(default_factory=dict)
    zenith_delay_deviation_m: float | Mapping[object, float] = 0.0
    tide_mean_epochs: tuple[np.datetime64, ...] = ()
    tide_model: str = DEFAULT_TIDE_MODEL

    def __post_init__(self) -> None:
        if self.tide_model not in TIDE_MODELS:
            raise InputError(f"tide model: expected one of {', '.join(TIDE_MODELS)}, got "
                             f"{self.tide_model!r}")
        object.__setattr__(self, "zenith_delay_m", _by_date(self.zenith_delay_m,
                                                             "zenith_delay_m"))
        if isinstance(self.tec_tecu, Mapping):
            object.__setattr__(self, "tec_tecu", _by_date(self.tec_tecu, "tec_tecu", "TECU"))
        else:
            object.__setattr__(self, "tec_tecu", _finite_m(self.tec_tecu, "tec_tecu", "TECU"))
        deviation = self.zenith_delay_deviation_m
        if isinstance(deviation, Mapping):
            by_date = {}
            for key, value in deviation.items():
                by_date[_date_key(key, "zenith_delay_deviation_m")] = _finite_m(
                    value, f"zenith_delay_deviation_m[{key!r}]")
            object.__setattr__(self, "zenith_delay_deviation_m", MappingProxyType(by_date))
        else:
            object.__setattr__(self, "zenith_delay_deviation_m",
                               _finite_m(deviation, "zenith_delay_deviation_m"))
        try:
            epochs = np.atleast_1d(np.asarray(self.tide_mean_epochs, dtype="datetime64[ns]"))
        except (TypeError, ValueError) as error:
            raise InputError(f"tide_mean_epochs: expected UTC datetime64 values ({error})"
                             ) from None
        if epochs.ndim != 1 or np.isnat(epochs).any():
            raise InputError("tide_mean_epochs: expected a sequence of acquisition times")
        object.__setattr__(self, "tide_mean_epochs", tuple(epochs))

    def zenith_delay_deviation_at(self, epoch: np.datetime64) -> float:
        """The zenith delay deviation (m) of the acquisition at ``epoch`` (0 if unknown)."""
        deviation = self.zenith_delay_deviation_m
        if isinstance(deviation, Mapping):
            return float(deviation.get(_date_key(epoch, "epoch"), 0.0))
        return float(deviation)

    def tec_at(self, epoch: np.datetime64) -> tuple[float, str]:
        """The vertical TEC (TECU) of the acquisition at ``epoch`` and where it came from
        (without ``tec_maps``)."""
        if isinstance(self.tec_tecu, Mapping):
            key = _date_key(epoch, "epoch")
            if key in self.tec_tecu:
                return float(self.tec_tecu[key]), "epoch table"
            return DEFAULT_TEC_TECU, "default, the date is not in the TEC table"
        return float(self.tec_tecu), ("default" if self.tec_tecu == DEFAULT_TEC_TECU
                                      else "given")

    def zenith_delay_at(self, epoch: np.datetime64) -> float | None:
        """The measured zenith total delay (m) of the acquisition at ``epoch``, or None."""
        value = self.zenith_delay_m.get(_date_key(epoch, "epoch"))
        return None if value is None else float(value)


def _by_date(values: Mapping[object, float], what: str, unit: str = "metres"
             ) -> Mapping[str, float]:
    """A read-only ``YYYY-MM-DD`` → finite value mapping."""
    if not isinstance(values, Mapping):
        raise InputError(f"{what}: expected a mapping of dates to values")
    return MappingProxyType({_date_key(k, what): _finite_m(v, f"{what}[{k!r}]", unit)
                             for k, v in values.items()})


def _date_key(value: object, what: str) -> str:
    """``YYYY-MM-DD`` (UTC) of a date or time, for looking an epoch up in a mapping."""
    try:
        day = np.datetime64(value.strip() if isinstance(value, str) else value).astype(
            "datetime64[D]")
    except (TypeError, ValueError):
        raise InputError(f"{what}: expected a date (YYYY-MM-DD) or datetime64, got "
                         f"{value!r}") from None
    if np.isnat(day):
        raise InputError(f"{what}: expected a date, got {value!r}")
    return str(day)


def _finite_m(value: object, what: str, unit: str = "metres") -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{what}: expected {unit}, got {value!r}") from None
    if not np.isfinite(number):
        raise InputError(f"{what}: expected a finite value in {unit}, got {value!r}")
    return number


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
    skipped : dict of str to str
        Corrections switched on that the sensor needs but the product does not allow,
        with the reason (each also logged as a warning).
    models : dict of str to str
        What each path delay was computed from (``troposphere``, ``ionosphere``).
    """

    xyz_ecef: np.ndarray
    azimuth_time_s: np.ndarray
    slant_range_m: np.ndarray
    range_shift_m: dict = field(default_factory=dict)
    azimuth_shift_m: dict = field(default_factory=dict)
    skipped: dict = field(default_factory=dict)
    models: dict = field(default_factory=dict)


def _warn_skipped(source: str, correction: str, reason: str) -> None:
    """Log a warning that a correction the sensor needs was not applied to a product."""
    log.warning("%s: the %s correction is not applied: %s", source, correction, reason)


def _record_skipped(skipped: dict[str, str], source: str, reasons: Mapping[str, str]) -> None:
    """Add the corrections in ``reasons`` (name -> why) to ``skipped``, warning of each."""
    for name, reason in reasons.items():
        skipped[name] = reason
        _warn_skipped(source, name, reason)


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


def _image_coordinates(line: np.ndarray, pixel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N,) float64 line and pixel of the scatterers, checked: equal shapes, no NaN."""
    line = np.atleast_1d(np.asarray(line, dtype=np.float64))
    pixel = np.atleast_1d(np.asarray(pixel, dtype=np.float64))
    if line.shape != pixel.shape:
        raise InputError(f"line and pixel: expected equal shapes, got {line.shape} and {pixel.shape}")
    bad = ~(np.isfinite(line) & np.isfinite(pixel))
    if bad.any():
        raise InputError(f"row {int(np.flatnonzero(bad)[0])}: line or pixel is NaN")
    return line, pixel


class _AnnotatedTiming(NamedTuple):
    """Radar coordinates of N scatterers from the annotated timing, LO drift applied."""

    azimuth_time_s: np.ndarray  # (N,) s after orbit.reference_time
    slant_range_m: np.ndarray  # (N,) one-way, m
    lo_drift_range_m: np.ndarray | None  # (N,) m the drift added to range; None: no drift
    lo_drift_azimuth_s: np.ndarray | None  # (N,) s it added to the time since the first line


def _annotated_timing(product: SarProduct, line: np.ndarray, pixel: np.ndarray,
                      lo_drift: bool) -> _AnnotatedTiming:
    """Times and ranges of (N,) ``line`` and ``pixel``: ``t0 + line Δt (1 + δ)`` and
    ``r (1 + δ)``, with δ the LO drift at the epoch when ``lo_drift``, else 0."""
    t0 = float(product.orbit.seconds(product.first_line_time))
    r = product.pixel_to_range(pixel)
    scale = float(lo_drift_scale(product.first_line_time)) if lo_drift else 1.0
    offset_s = product.line_offset_s(line)  # burst by burst for TOPS
    t = t0 + offset_s * scale
    if scale == 1.0:
        return _AnnotatedTiming(t, r, None, None)
    return _AnnotatedTiming(t, r * scale, r * (scale - 1.0), offset_s * (scale - 1.0))


class _AzimuthStep(NamedTuple):
    """Times after a timing correction, the shift it made and what it could not do."""

    azimuth_time_s: np.ndarray  # (N,) corrected, s after orbit.reference_time
    shift_s: np.ndarray | None  # (N,) s added to the times; None: not applied
    skipped: dict[str, str]  # correction name -> why it is not applied


def _bistatic_step(product: SarProduct, t: np.ndarray, r: np.ndarray, profile: SensorProfile,
                   corrections: Corrections) -> _AzimuthStep:
    """The bistatic azimuth term of the sensor at (N,) times ``t`` (s) and one-way ranges
    ``r`` (m): ``t − r / c`` (ASAR) or the Sentinel-1 mid-swath rule, where the product's
    metadata allows it."""
    if profile.bistatic_azimuth and corrections.bistatic:
        shift_s = bistatic_azimuth_shift_s(r)
        return _AzimuthStep(t - shift_s, -shift_s, {})
    if profile.bistatic_mid_swath and corrections.bistatic:
        parameters = s1_bistatic_parameters(product.metadata, product.source)
        if parameters is not None:
            shift_s = s1_bistatic_azimuth_shift_s(2.0 * r / SPEED_OF_LIGHT_M_S, *parameters)
            return _AzimuthStep(t + shift_s, shift_s, {})
        # metres of azimuth bias: never silent
        return _AzimuthStep(t, None, {"bistatic": s1_bistatic_unavailable(product.metadata)})
    return _AzimuthStep(t, None, {})


class _TargetDoppler(NamedTuple):
    """The Doppler of N targets and the rates the Doppler corrections need."""

    frequency_hz: np.ndarray  # (N,) each target's Doppler f, Hz
    fm_rate_hz_s: np.ndarray  # (N,) the processor's FM rate k_a at the measured (t, τ), Hz/s
    chirp_rate_hz_s: float  # the transmitted pulse's chirp rate K_r, Hz/s


def _target_doppler(product: SarProduct, t: np.ndarray, r: np.ndarray, profile: SensorProfile,
                    corrections: Corrections) -> tuple[_TargetDoppler | None, dict[str, str]]:
    """The Doppler of targets at (N,) times ``t`` (s) and one-way ranges ``r`` (m) when a
    Doppler correction is wanted and the product's metadata gives it, and the wanted
    corrections it cannot serve (name -> why)."""
    if not (profile.doppler and (corrections.doppler_range or corrections.fm_rate_mismatch)):
        return None, {}
    history = product.metadata.get("doppler")
    if isinstance(history, DopplerHistory):
        _, velocity = product.orbit.interpolate(t)
        f, k_a = history.doppler_hz(product.orbit.datetimes(t), 2.0 * r / SPEED_OF_LIGHT_M_S,
                                    np.linalg.norm(velocity, axis=1), product.wavelength_m)
        return _TargetDoppler(f, k_a, history.chirp_rate_hz_s), {}
    # decimetres in range at burst edges: never silent
    reason = ("the product gives no Doppler centroid, FM rate and chirp rate "
              "(Sentinel-1 annotation dcEstimateList, azimuthFmRateList, "
              "txPulseRampRate; a TOML [doppler] table)")
    return None, {name: reason for name, wanted in (
        ("doppler_range", corrections.doppler_range),
        ("fm_rate_mismatch", corrections.fm_rate_mismatch)) if wanted}


class _FirstPosition(NamedTuple):
    """A first position of N targets, for the angles the remaining corrections need."""

    xyz_ecef: np.ndarray  # (N, 3) ECEF, m
    slant_range_m: np.ndarray  # (N,) the one-way ranges it was geocoded at, m
    ground_speed_m_s: np.ndarray  # (N,) footprint speed there, m/s
    lon_deg: np.ndarray  # (N,) WGS84 longitude
    lat_deg: np.ndarray  # (N,) WGS84 latitude
    height_m: np.ndarray  # (N,) ellipsoidal height
    incidence_deg: np.ndarray  # (N,) incidence angle


def _first_position(product: SarProduct, t: np.ndarray, r: np.ndarray,
                    cross_range_m: np.ndarray, reference_height_m: float) -> _FirstPosition:
    """Geocode (N,) times ``t`` (s) and ranges ``r`` (m) with their cross range, and take
    the footprint speed, geodetic coordinates and incidence there."""
    xyz = geocode_with_cross_range(product.orbit, t, r, cross_range_m, reference_height_m,
                                   product.look_side)
    ground_speed = ground_speed_m_s(product, t, xyz)
    lon, lat, height = ecef_to_geodetic(xyz)
    _, incidence = look_angles(product.orbit, t, xyz)
    return _FirstPosition(xyz, r, ground_speed, lon, lat, height, incidence)


def _tropospheric_delay_m(corrections: Corrections, mode: str, epoch: np.datetime64,
                          first: _FirstPosition) -> tuple[np.ndarray | None, str | None]:
    """(N,) slant tropospheric delay to remove from range, m (None: none in "deviation"
    mode without a measured deviation), and the model of "full" mode (else None)."""
    incidence = first.incidence_deg
    delay = np.zeros(len(first.slant_range_m))
    model = None
    if mode == "full":
        zenith_m = corrections.zenith_delay_at(epoch)
        if zenith_m is None:
            delay = tropospheric_slant_delay_m(incidence, first.lat_deg, first.height_m)
            model = "Saastamoinen, standard atmosphere"
        else:
            delay = np.full(len(first.slant_range_m), zenith_m) / np.cos(np.radians(incidence))
            model = f"measured zenith delay {zenith_m:.4f} m, 1/cos"
    deviation_m = corrections.zenith_delay_deviation_at(epoch)
    if deviation_m:
        delay = delay + deviation_m / np.cos(np.radians(incidence))
    return (delay if mode == "full" or deviation_m else None), model


def _ionospheric_delay_m(product: SarProduct, corrections: Corrections, t: np.ndarray,
                         first: _FirstPosition) -> tuple[np.ndarray, str]:
    """(N,) slant ionospheric delay at the radar frequency, m, from the TEC maps at the
    pierce points (or the epoch's TEC), and what it was computed from."""
    frequency = SPEED_OF_LIGHT_M_S / product.wavelength_m
    maps = corrections.tec_maps
    if maps is not None:
        satellite, _ = product.orbit.interpolate(t)
        lon_p, lat_p = pierce_point_deg(first.xyz_ecef, satellite, maps.shell_height_m,
                                        maps.base_radius_m)
        tec = maps.vertical_tec_tecu(lon_p, lat_p, product.orbit.datetimes(t)[len(t) // 2])
        model = f"TEC maps {maps.source}: {np.median(tec):.1f} TECU at the pierce points"
    else:
        tec, where = corrections.tec_at(product.first_line_time)
        model = f"{tec:g} TECU ({where})"
    return ionospheric_slant_delay_m(first.incidence_deg, frequency, tec), model


def _tide_radar_shift_m(product: SarProduct, corrections: Corrections, mode: str,
                        t: np.ndarray, first: _FirstPosition) -> np.ndarray:
    """(N, 2) range and along-track shift, m, of the solid-earth tide at the epoch (minus
    the stack's mean tide in "deviation" mode) at targets seen at times ``t`` (s)."""
    epoch = product.first_line_time
    mean = 0.0
    if mode == "deviation":  # first: the stack's epochs at once (pcassoc's tide keeps
        # each epoch's field, so the epoch's own tide below is then at hand)
        epochs = corrections.tide_mean_epochs or same_pass_epochs(epoch)
        mean = mean_solid_earth_tide_enu_m(first.lon_deg, first.lat_deg, epochs,
                                           model=corrections.tide_model)
    displacement = solid_earth_tide_enu_m(first.lon_deg, first.lat_deg, epoch,
                                          model=corrections.tide_model) - mean
    jacobian = jacobian_from_geometry(product.orbit, t, first.xyz_ecef)
    return tide_radar_shift_m(displacement, jacobian)


def _fm_rate_mismatch_shift_s(product: SarProduct, t: np.ndarray, r: np.ndarray,
                              first: _FirstPosition, doppler: _TargetDoppler) -> np.ndarray:
    """(N,) azimuth time correction, s, for the FM rate the processor used (k_a, at the
    measured timing) against the target's own at its corrected range ``r`` (m)."""
    # the target's geometry: the first position moved along the line of sight by what the
    # path delays and the tide took off the range since
    position, velocity, acceleration = product.orbit.interpolate(t, derivatives=2)
    xyz = first.xyz_ecef
    los = position - xyz
    target = xyz + ((first.slant_range_m - r) / np.linalg.norm(los, axis=1))[:, None] * los
    k_geo = geometric_fm_rate_hz_s(position, velocity, acceleration, target,
                                   product.wavelength_m)
    return fm_rate_mismatch_correction_s(doppler.frequency_hz, doppler.fm_rate_hz_s, k_geo)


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
    reference_height_m : float or (N,) float64
        Ellipsoidal height (WGS84 ellipsoid) of the cross-range reference point *in the
        orbit's frame* (ITRF at the epoch), metres.  A height surveyed in a plate-fixed
        frame (ETRF2000) differs by millimetres to centimetres (≈ 7 mm at Delft in
        2003-2008), which moves the point 1 / sin θ ≈ 2.4 times as far along its range circle: convert
        it first (:func:`pcassoc.sar.calibration.surveyed_to_orbit_frame`).
    corrections : Corrections
    profile : SensorProfile, optional
        Defaults to the profile of ``product.sensor``.
    """
    line, pixel = _image_coordinates(line, pixel)
    profile = profile or sensor_profile(product.sensor)
    epoch = product.first_line_time
    range_shift: dict[str, np.ndarray] = {}
    skipped: dict[str, str] = {}
    azimuth_shift: dict[str, np.ndarray] = {}
    models: dict[str, str] = {}

    timing = _annotated_timing(product, line, pixel, profile.lo_drift and corrections.lo_drift)
    t, r = timing.azimuth_time_s, timing.slant_range_m
    if timing.lo_drift_range_m is not None:
        range_shift["lo_drift"] = timing.lo_drift_range_m
        azimuth_shift["lo_drift"] = timing.lo_drift_azimuth_s  # s
    bistatic = _bistatic_step(product, t, r, profile, corrections)
    t = bistatic.azimuth_time_s
    if bistatic.shift_s is not None:
        azimuth_shift["bistatic"] = bistatic.shift_s  # s, converted to metres below
    _record_skipped(skipped, product.source, bistatic.skipped)
    doppler, reasons = _target_doppler(product, t, r, profile, corrections)
    _record_skipped(skipped, product.source, reasons)
    if doppler is not None and corrections.doppler_range:
        shift_m = doppler_range_correction_m(doppler.frequency_hz, doppler.chirp_rate_hz_s)
        range_shift["doppler_range"] = shift_m
        r = r + shift_m
    first = _first_position(product, t, r, cross_range_m, reference_height_m)
    ground_speed = first.ground_speed_m_s
    for name in ("lo_drift", "bistatic"):  # seconds so far: to along-track metres
        if name in azimuth_shift:
            azimuth_shift[name] = azimuth_shift[name] * ground_speed
    mode = profile.correction_mode(epoch)
    if corrections.troposphere:
        delay, model = _tropospheric_delay_m(corrections, mode, epoch, first)
        if model is not None:
            models["troposphere"] = model
        if delay is not None:
            range_shift["troposphere"] = -delay
            r = r - delay
    if mode == "full" and corrections.ionosphere:
        delay, models["ionosphere"] = _ionospheric_delay_m(product, corrections, t, first)
        range_shift["ionosphere"] = -delay
        r = r - delay
    if corrections.solid_earth_tide:
        shifts = _tide_radar_shift_m(product, corrections, mode, t, first)
        range_shift["solid_earth_tide"] = -shifts[:, 0]
        azimuth_shift["solid_earth_tide"] = -shifts[:, 1]
        r = r - shifts[:, 0]
        t = t - shifts[:, 1] / ground_speed
    if doppler is not None and corrections.fm_rate_mismatch:
        shift_s = _fm_rate_mismatch_shift_s(product, t, r, first, doppler)
        azimuth_shift["fm_rate_mismatch"] = shift_s * ground_speed
        t = t + shift_s
    a_cal, r_cal = profile.calibration_m(product.sensor)
    if corrections.calibration and (a_cal or r_cal):
        range_shift["calibration"] = np.full(len(r), r_cal)
        azimuth_shift["calibration"] = np.full(len(r), a_cal)
        r = r + r_cal
        t = t + a_cal / ground_speed
    xyz = geocode_with_cross_range(product.orbit, t, r, cross_range_m, reference_height_m,
                                   product.look_side)
    return Positions(xyz, t, r, range_shift, azimuth_shift, skipped, models)
