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
        Global TEC maps (IONEX, :func:`pcassoc.io.read_ionex`): the vertical TEC at the
        line of sight's pierce point at the acquisition time, instead of ``tec_tecu``.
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
    skipped: dict[str, str] = {}
    azimuth_shift: dict[str, np.ndarray] = {}

    r = product.pixel_to_range(pixel)
    scale = float(lo_drift_scale(epoch)) if (profile.lo_drift and corrections.lo_drift) else 1.0
    offset_s = product.line_offset_s(line)  # burst by burst for TOPS
    t = t0 + offset_s * scale
    if scale != 1.0:
        range_shift["lo_drift"] = r * (scale - 1.0)
        azimuth_shift["lo_drift"] = offset_s * (scale - 1.0)  # s
        r = r * scale
    if profile.bistatic_azimuth and corrections.bistatic:
        shift_s = bistatic_azimuth_shift_s(r)
        t = t - shift_s
        azimuth_shift["bistatic"] = -shift_s  # s, converted to metres below
    elif profile.bistatic_mid_swath and corrections.bistatic:
        parameters = s1_bistatic_parameters(product.metadata, product.source)
        if parameters is not None:
            shift_s = s1_bistatic_azimuth_shift_s(2.0 * r / SPEED_OF_LIGHT_M_S, *parameters)
            t = t + shift_s
            azimuth_shift["bistatic"] = shift_s  # s, converted to metres below
        else:  # metres of azimuth bias: never silent
            skipped["bistatic"] = s1_bistatic_unavailable(product.metadata)
            _warn_skipped(product.source, "bistatic", skipped["bistatic"])
    doppler = None
    if profile.doppler and (corrections.doppler_range or corrections.fm_rate_mismatch):
        history = product.metadata.get("doppler")
        if isinstance(history, DopplerHistory):
            _, velocity = orbit.interpolate(t)
            doppler = history.doppler_hz(orbit.datetimes(t), 2.0 * r / SPEED_OF_LIGHT_M_S,
                                         np.linalg.norm(velocity, axis=1),
                                         product.wavelength_m)
        else:  # decimetres in range at burst edges: never silent
            reason = ("the product gives no Doppler centroid, FM rate and chirp rate "
                      "(Sentinel-1 annotation dcEstimateList, azimuthFmRateList, "
                      "txPulseRampRate; a TOML [doppler] table)")
            for name, wanted in (("doppler_range", corrections.doppler_range),
                                 ("fm_rate_mismatch", corrections.fm_rate_mismatch)):
                if wanted:
                    skipped[name] = reason
                    _warn_skipped(product.source, name, reason)
    if doppler is not None and corrections.doppler_range:
        shift_m = doppler_range_correction_m(doppler[0], history.chirp_rate_hz_s)
        range_shift["doppler_range"] = shift_m
        r = r + shift_m
    # a first position for the angles the remaining corrections depend on
    xyz = geocode_with_cross_range(orbit, t, r, cross_range_m, reference_height_m,
                                   product.look_side)
    first_range = r
    ground_speed = ground_speed_m_s(product, t, xyz)
    for name in ("lo_drift", "bistatic"):  # seconds so far: to along-track metres
        if name in azimuth_shift:
            azimuth_shift[name] = azimuth_shift[name] * ground_speed
    lon, lat, height = ecef_to_geodetic(xyz)
    _, incidence = look_angles(orbit, t, xyz)
    mode = profile.correction_mode(epoch)
    models: dict[str, str] = {}
    if corrections.troposphere:
        delay = np.zeros(len(r))
        if mode == "full":
            zenith_m = corrections.zenith_delay_at(epoch)
            if zenith_m is None:
                delay = tropospheric_slant_delay_m(incidence, lat, height)
                models["troposphere"] = "Saastamoinen, standard atmosphere"
            else:
                delay = np.full(len(r), zenith_m) / np.cos(np.radians(incidence))
                models["troposphere"] = f"measured zenith delay {zenith_m:.4f} m, 1/cos"
        deviation_m = corrections.zenith_delay_deviation_at(epoch)
        if deviation_m:
            delay = delay + deviation_m / np.cos(np.radians(incidence))
        if mode == "full" or deviation_m:
            range_shift["troposphere"] = -delay
            r = r - delay
    if mode == "full" and corrections.ionosphere:
        frequency = SPEED_OF_LIGHT_M_S / product.wavelength_m
        maps = corrections.tec_maps
        if maps is not None:
            satellite, _ = orbit.interpolate(t)
            lon_p, lat_p = pierce_point_deg(xyz, satellite, maps.shell_height_m,
                                            maps.base_radius_m)
            tec = maps.vertical_tec_tecu(lon_p, lat_p, orbit.datetimes(t)[len(t) // 2])
            models["ionosphere"] = (f"TEC maps {maps.source}: {np.median(tec):.1f} TECU at "
                                    "the pierce points")
        else:
            tec, where = corrections.tec_at(epoch)
            models["ionosphere"] = f"{tec:g} TECU ({where})"
        delay = ionospheric_slant_delay_m(incidence, frequency, tec)
        range_shift["ionosphere"] = -delay
        r = r - delay
    if corrections.solid_earth_tide:
        mean = 0.0
        if mode == "deviation":  # first: the stack's epochs at once (pcassoc's tide keeps
            # each epoch's field, so the epoch's own tide below is then at hand)
            mean = mean_solid_earth_tide_enu_m(
                lon, lat, corrections.tide_mean_epochs or same_pass_epochs(epoch),
                model=corrections.tide_model)
        displacement = solid_earth_tide_enu_m(lon, lat, epoch,
                                              model=corrections.tide_model) - mean
        shifts = tide_radar_shift_m(displacement, jacobian_from_geometry(orbit, t, xyz))
        range_shift["solid_earth_tide"] = -shifts[:, 0]
        azimuth_shift["solid_earth_tide"] = -shifts[:, 1]
        r = r - shifts[:, 0]
        t = t - shifts[:, 1] / ground_speed
    if doppler is not None and corrections.fm_rate_mismatch:
        # the processor's FM rate k_a at the measured (t, τ) (taken above); the target's
        # own at its geometry: the first position moved along the line of sight by what
        # the path delays and the tide took off the range since
        position, velocity, acceleration = orbit.interpolate(t, derivatives=2)
        los = position - xyz
        target = xyz + ((first_range - r) / np.linalg.norm(los, axis=1))[:, None] * los
        k_geo = geometric_fm_rate_hz_s(position, velocity, acceleration, target,
                                       product.wavelength_m)
        shift_s = fm_rate_mismatch_correction_s(doppler[0], doppler[1], k_geo)
        azimuth_shift["fm_rate_mismatch"] = shift_s * ground_speed
        t = t + shift_s
    a_cal, r_cal = profile.calibration_m(product.sensor)
    if corrections.calibration and (a_cal or r_cal):
        range_shift["calibration"] = np.full(len(r), r_cal)
        azimuth_shift["calibration"] = np.full(len(r), a_cal)
        r = r + r_cal
        t = t + a_cal / ground_speed
    xyz = geocode_with_cross_range(orbit, t, r, cross_range_m, reference_height_m,
                                   product.look_side)
    return Positions(xyz, t, r, range_shift, azimuth_shift, skipped, models)
