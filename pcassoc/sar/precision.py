"""A sensor precision model: radar sigmas (range, azimuth, cross range) of a PS from its
quality, for geocoded PSI products that carry no covariance.

Every quality measure is first turned into one number, the signal-to-clutter ratio SCR
(a linear power ratio), and the sigmas follow from it and the sensor:

================================  ====================================================
quality                           SCR
================================  ====================================================
SCR (linear or dB)                as given
amplitude dispersion D_A          ``SCR = 1 / (2 D_A²)``: D_A ≈ σ_φ, the phase noise of
                                  one image, for D_A < 0.25 (Ferretti et al. 2001), and
                                  σ_φ = 1 / sqrt(2·SCR) for a point target in clutter
temporal / ensemble coherence γ   ``σ_φ,ifg = sqrt(−2 ln γ)``, the residual
                                  interferometric phase (γ = |E exp(j e)| =
                                  exp(−σ_e² / 2) for Gaussian residuals e), then SCR
                                  from ``σ_φ,ifg = sqrt(2 / (2·SCR − 0.55))``
                                  (docs/method.md §2, inverted)
================================  ====================================================

SCR is floored at :data:`SCR_FLOOR_DB` (the phase relation of docs/method.md holds above 1 dB;
a floored PS gets the widest ellipsoid the model gives, and its ``sigma_source`` says so).

Range and azimuth (point-target localisation in clutter, Stein 1981; Bamler & Eineder
2005; used for PS by Dheenathayalan et al. 2016 and 2018)::

    σ_r = sqrt(3) / (π sqrt(2·SCR)) · ρ_r,     σ_a = sqrt(3) / (π sqrt(2·SCR)) · ρ_a

with ρ_r, ρ_a the slant-range and azimuth *resolution* (not pixel spacing), computed by
:func:`pcassoc.sar.peak.peak_position_sigma_px` (in resolution cells; its quantisation
term for a 128× oversampled peak search, 0.002 cells, is negligible).

Cross range from the height precision.  A measured height precision σ_h (m) gives
``σ_c = σ_h / sin θ`` (:mod:`pcassoc.sar.cross_range`: Δh = c sin θ).  Without one, the
stack model of docs/method.md §2 (eq. 10, :func:`pcassoc.sar.cross_range.cross_range_sigma_m`)
with an effective baseline for a least-squares height over K interferograms,
``B_eff = σ_B⊥ · sqrt(K)`` (σ_B⊥: spread of the stack's perpendicular baselines)::

    σ_c² = (λ r σ_φ,ifg / (4π B_eff))² + (σ_H,R / sin θ)²

r: the sensor's mid-swath slant range; σ_H,R: the reference point's height precision
(default 0: a common height error of the reference moves every PS together, which
:mod:`pcassoc.association.vertical` measures against the LiDAR).  The orbit term of
eq. 8 is dropped (the product gives no a-priori cross range c⁰).

Sensor values (:data:`PRECISION_PROFILES`; every one can be overridden per call):

- wavelength: DePSI's sensor table (ERS 0.0565646 m, ASAR 0.0562356 m, Sentinel-1
  0.05546576 m);
- resolution: Sentinel-1 IW SLC 2.7–3.5 m × 22 m (ESA Sentinel-1 user guide, Level-1
  SLC resolutions; 3.1 m = c / (2 · 48.3 MHz), IW2); ERS and ASAR c / (2 B) for their
  15.55 / 16.0 MHz chirps (9.6 / 9.4 m) and half the 10 m antenna (5 m) in azimuth;
- slant range at mid swath: 850 km for ERS / ASAR IS2 (docs/method.md §1: 830–875 km),
  880 km for Sentinel-1 IW (693 km orbit, 39° incidence);
- baseline spread σ_B⊥ (an assumption, not a measurement: set ``baseline_spread_m`` for
  the actual stack): 60 m for Sentinel-1 (its orbital tube of ≈ 100 m radius), 350 m for
  ERS / ASAR (docs/method.md §2: mean B⊥ ≈ 450 m for the paper's stack).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .cross_range import cross_range_sigma_m, phase_sigma_rad, scr_from_db
from .peak import peak_position_sigma_px
from .sensors import sensor_profile

__all__ = [
    "PRECISION_PROFILES",
    "SCR_FLOOR_DB",
    "RadarSigmas",
    "SensorPrecision",
    "modelled_sigmas",
    "scr_from_amplitude_dispersion",
    "scr_from_coherence",
    "sensor_precision",
]

log = logging.getLogger(__name__)

#: SCR (dB) below which the model does not go (docs/method.md §2: its phase relation > 1 dB)
SCR_FLOOR_DB = 2.0
#: D_A ≈ σ_φ holds for D_A below this (Ferretti et al. 2001)
AMPLITUDE_DISPERSION_LIMIT = 0.25
#: oversampling of the processor's sub-pixel peak search assumed for the quantisation term
_PEAK_OVERSAMPLE = 128
#: the constant of docs/method.md's phase relation σ_φ² = 2 / (2·SCR − 0.55), halved
_PHASE_OFFSET = 0.275


@dataclass(frozen=True)
class SensorPrecision:
    """What the precision model needs to know of a sensor (values in the module doc).

    Attributes
    ----------
    name : str
        The :class:`~pcassoc.sar.sensors.SensorProfile` name.
    wavelength_m, range_resolution_m, azimuth_resolution_m : float
        Radar wavelength; slant-range and azimuth resolution of the SLC, m.
    slant_range_m : float
        Mid-swath slant range, m.
    baseline_spread_m : float
        Standard deviation of a stack's perpendicular baselines, m (an assumption).
    """

    name: str
    wavelength_m: float
    range_resolution_m: float
    azimuth_resolution_m: float
    slant_range_m: float
    baseline_spread_m: float

    def __post_init__(self) -> None:
        for field_name in ("wavelength_m", "range_resolution_m", "azimuth_resolution_m",
                           "slant_range_m", "baseline_spread_m"):
            value = getattr(self, field_name)
            if not (np.isfinite(value) and value > 0):
                raise InputError(f"{self.name}: {field_name} must be > 0, got {value!r}")


PRECISION_PROFILES: dict[str, SensorPrecision] = {
    profile.name: profile
    for profile in (
        SensorPrecision("ENVISAT-ASAR", wavelength_m=0.0562356, range_resolution_m=9.4,
                        azimuth_resolution_m=5.0, slant_range_m=850e3,
                        baseline_spread_m=350.0),
        SensorPrecision("ERS", wavelength_m=0.0565646, range_resolution_m=9.6,
                        azimuth_resolution_m=5.0, slant_range_m=850e3,
                        baseline_spread_m=350.0),
        SensorPrecision("SENTINEL-1", wavelength_m=0.05546576, range_resolution_m=3.1,
                        azimuth_resolution_m=22.0, slant_range_m=880e3,
                        baseline_spread_m=60.0),
    )
}


def sensor_precision(sensor: str) -> SensorPrecision:
    """The precision values of a sensor name as products and users spell it
    (``sentinel1``, ``Sentinel-1A``, ``envisat``, ``ERS-2`` …).

    Examples
    --------
    >>> sensor_precision("sentinel1").azimuth_resolution_m
    22.0
    """
    key = sensor.strip().upper().replace("_", "-")
    aliases = {"SENTINEL1": "SENTINEL-1", "S1": "SENTINEL-1", "ENVISAT": "ENVISAT-ASAR",
               "ASAR": "ENVISAT-ASAR"}
    key = next((full for short, full in aliases.items() if key.startswith(short)
                and not key.startswith(full)), key)
    try:
        name = sensor_profile(key).name
    except InputError:
        name = None
    if name is None:
        raise InputError(f"unknown sensor {sensor!r}; known: {', '.join(PRECISION_PROFILES)}")
    if name not in PRECISION_PROFILES:
        raise InputError(f"sensor {sensor!r}: no precision model; known: "
                         f"{', '.join(PRECISION_PROFILES)}")
    return PRECISION_PROFILES[name]


def _values(name: str, value: object) -> np.ndarray:
    try:
        array = np.atleast_1d(np.asarray(value, dtype=np.float64))
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected numbers, got {value!r}") from None
    bad = ~np.isfinite(array)
    if bad.any():
        row = int(np.flatnonzero(bad.ravel())[0])
        raise InputError(f"{name}: row {row}: expected a finite number, got {array.ravel()[row]}")
    return array


def scr_from_amplitude_dispersion(amplitude_dispersion: object) -> np.ndarray:
    """SCR (linear) from the amplitude dispersion D_A = σ_A / μ_A: ``1 / (2 D_A²)``.

    The relation D_A ≈ σ_φ holds for D_A < 0.25; above, the SCR is only indicative (a
    count is logged).

    Examples
    --------
    >>> scr_from_amplitude_dispersion([0.05, 0.25]).round(1).tolist()
    [200.0, 8.0]
    """
    d_a = _values("amplitude_dispersion", amplitude_dispersion)
    if (d_a <= 0).any():
        row = int(np.flatnonzero(d_a <= 0)[0])
        raise InputError(f"amplitude_dispersion: row {row}: expected a dispersion > 0, got "
                         f"{d_a[row]:g}")
    beyond = int((d_a >= AMPLITUDE_DISPERSION_LIMIT).sum())
    if beyond:
        log.info("%d of %d amplitude dispersions are >= %g, where D_A ≈ σ_φ no longer holds",
                 beyond, d_a.size, AMPLITUDE_DISPERSION_LIMIT)
    return 1.0 / (2.0 * d_a**2)


def scr_from_coherence(coherence: object) -> np.ndarray:
    """SCR (linear) from a temporal / ensemble coherence γ in (0, 1).

    ``σ_φ,ifg = sqrt(−2 ln γ)``, then the inverse of docs/method.md's
    ``σ_φ,ifg = sqrt(2 / (2·SCR − 0.55))``: ``SCR = 1 / σ_φ,ifg² + 0.275``.

    Examples
    --------
    >>> scr_from_coherence([0.9, 0.7]).round(2).tolist()
    [5.02, 1.68]
    """
    gamma = _values("coherence", coherence)
    bad = ~((gamma > 0) & (gamma < 1))
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise InputError(f"coherence: row {row}: expected a coherence in (0, 1), got "
                         f"{gamma[row]:g}")
    return 1.0 / (-2.0 * np.log(gamma)) + _PHASE_OFFSET


@dataclass(frozen=True)
class RadarSigmas:
    """Modelled 1-σ radar precision of N scatterers.

    Attributes
    ----------
    sigma_r_m, sigma_a_m, sigma_c_m : (N,) float64
        Slant range, azimuth and cross range, m.
    scr : (N,) float64
        The SCR (linear) the sigmas were computed from, after the floor.
    floored : (N,) bool
        Whether the product's SCR was below :data:`SCR_FLOOR_DB` and raised to it.
    cross_range_source : str
        ``'height_sigma'`` (a measured height precision) or ``'stack_model'``.
    """

    sigma_r_m: np.ndarray
    sigma_a_m: np.ndarray
    sigma_c_m: np.ndarray
    scr: np.ndarray
    floored: np.ndarray
    cross_range_source: str


def modelled_sigmas(scr: object, sensor: SensorPrecision, incidence_deg: object,
                    n_interferograms: int | None = None, *,
                    height_sigma_m: object = None, reference_height_sigma_m: float = 0.0,
                    baseline_spread_m: float | None = None,
                    slant_range_m: float | None = None) -> RadarSigmas:
    """Radar sigmas from the SCR and the sensor (formulas in the module doc).

    Parameters
    ----------
    scr : (N,) array_like
        Signal-to-clutter ratio, linear (:func:`scr_from_amplitude_dispersion`,
        :func:`scr_from_coherence`, :func:`~pcassoc.sar.cross_range.scr_from_db`).
    sensor : SensorPrecision
    incidence_deg : float or (N,)
        Local incidence angle, degrees, in (0, 90).
    n_interferograms : int, optional
        Interferograms K of the stack (epochs − 1 for a single-master stack); needed
        unless ``height_sigma_m`` is given.
    height_sigma_m : float or (N,), optional
        Measured height precision, m: σ_c = σ_h / sin θ instead of the stack model.
    reference_height_sigma_m : float
        Height precision of the product's reference point, m (stack model only).
    baseline_spread_m, slant_range_m : float, optional
        Override the sensor's values.

    Examples
    --------
    >>> s1 = sensor_precision("sentinel-1")
    >>> s = modelled_sigmas(scr_from_amplitude_dispersion(0.25), s1, 39.0, 10)
    >>> [round(float(v[0]), 2) for v in (s.sigma_r_m, s.sigma_a_m, s.sigma_c_m)]
    [0.43, 3.03, 7.37]
    """
    ratio = _values("scr", scr)
    if (ratio <= 0).any():
        row = int(np.flatnonzero(ratio <= 0)[0])
        raise InputError(f"scr: row {row}: expected a linear ratio > 0, got {ratio[row]:g}")
    floor = float(scr_from_db(SCR_FLOOR_DB)[0])
    floored = ratio < floor
    ratio = np.maximum(ratio, floor)
    incidence = _values("incidence_deg", incidence_deg)
    bad = ~((incidence > 0) & (incidence < 90))
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise InputError(f"incidence_deg: row {row}: expected an incidence in (0, 90) "
                         f"degrees, got {incidence[row]:g}")
    ratio, incidence = np.broadcast_arrays(ratio, incidence)
    cells = peak_position_sigma_px(10.0 * np.log10(ratio), _PEAK_OVERSAMPLE)
    sigma_r = cells * sensor.range_resolution_m
    sigma_a = cells * sensor.azimuth_resolution_m
    if height_sigma_m is not None:
        sigma_h = _values("height_sigma_m", height_sigma_m)
        if (sigma_h <= 0).any():
            row = int(np.flatnonzero(sigma_h <= 0)[0])
            raise InputError(f"height_sigma_m: row {row}: expected a precision > 0 m, got "
                             f"{sigma_h[row]:g}")
        sigma_c = np.broadcast_to(sigma_h, ratio.shape) / np.sin(np.radians(incidence))
        source = "height_sigma"
    else:
        if n_interferograms is None or int(n_interferograms) < 1:
            raise InputError("the cross-range model needs the number of interferograms "
                             f"(>= 1), got {n_interferograms!r}; give n_interferograms or "
                             "a measured height precision (height_sigma_m)")
        spread = sensor.baseline_spread_m if baseline_spread_m is None else baseline_spread_m
        slant = sensor.slant_range_m if slant_range_m is None else slant_range_m
        for name, value in (("baseline_spread_m", spread), ("slant_range_m", slant)):
            if not (np.isfinite(value) and value > 0):
                raise InputError(f"{name}: expected a length > 0 m, got {value!r}")
        effective_baseline_m = spread * np.sqrt(int(n_interferograms))
        sigma_c = cross_range_sigma_m(
            np.zeros_like(ratio), slant, effective_baseline_m, sensor.wavelength_m,
            phase_sigma_rad(ratio), 0.0, reference_height_sigma_m, incidence).total_m
        source = "stack_model"
    return RadarSigmas(np.asarray(sigma_r, dtype=np.float64).reshape(ratio.shape),
                       np.asarray(sigma_a, dtype=np.float64).reshape(ratio.shape),
                       np.asarray(sigma_c, dtype=np.float64), ratio.copy(), floored, source)
