"""Instrument timing corrections: ENVISAT ASAR bistatic azimuth shift and LO drift,
and the Sentinel-1 residual bistatic azimuth shift.

Bistatic shift.  ASAR's annotated azimuth time of a target is not its zero-Doppler time:
the processor assumed the echo left and returned at one instant, while the satellite moved
on during the two-way travel time.  The offset is about half the two-way time,
``t_bi = r / c``, per target, so it grows with range: for IS2 (r ≈ 830–875 km,
v_fp ≈ 6.6 km/s) 18.4–19.3 m along track.

Local-oscillator drift.  ASAR's clock drifted; Marinkovic & Larsen (2015) give, in ppm,
``δ(Δy) = 0.7037 + 0.3266 Δy − 0.01481 Δy² + 0.00348 Δy³`` with Δy the time in years since
2008-01-01.  Every instrument timing (range time to the first sample, range sampling
interval, line interval) is scaled by (1 + δ); on range this is ≈ δ · r (≈ 0.3 m per year).

Signs, and where they come from
-------------------------------
*LO drift: r_true = r_annotated · (1 + δ), δ growing with time.*  The oscillator's
frequency decayed, so the range sampling clock derived from it ran slow: a true interval
is (1 + δ) nominal ones, and ranges counted in nominal samples come out short by δ · r.
Independent check: MintPy's ``correct_LOD`` (Fattahi & Yunjun, after Marinkovic & Larsen
2013) removes an apparent line-of-sight displacement of +3.87e-7 · Δr_ref · Δt_yr (MintPy's
positive = towards the satellite, i.e. range shortening that grows with range offset and
time).  That is this model's drift rate dδ/dt ≈ 0.33–0.43 ppm/yr over 2006–2008 with the
same sign: annotated ranges shrink as δ grows, and multiplying by (1 + δ) restores them.

*Bistatic: t_zero_Doppler = t_annotated − r / c.*  The effective monostatic position is
the satellite half-way between transmission and reception, i.e. r / c after transmission
and r / c before reception.  The sign therefore depends only on which instant the ASAR
processor's line times refer to: reception (this module's assumption, following
docs/method.md's wording that the annotated time is the later one) gives −r / c;
transmission would give +r / c.  What was found: the Sentinel-1 rule (s1reader's
``bistatic_delay``, after Gisinger et al. 2021, TGRS 59(2), eq. 21, and the S1-ETAD ATBD)
*adds* τ / 2 (+ a constant) to the S1 annotated time, but S1 raw-data time tags refer to
transmission rank · PRI before the echo window, so it says nothing about PF-ASAR's
convention; the ESA/RSL "Guide to ASAR Geocoding" (Small & Schubert 2008, RSL-ASAR-GC-AD),
the natural reference, was reachable only by its title pages; the paper gives the
magnitude (18.5 m near, 19.5 m far range), not the sign.  An independent implementation
does give it: ESA SNAP's range-Doppler geocoding (``RangeDopplerGeocodingOp``; every mission
but Sentinel-1, TerraSAR-X, COSMO-SkyMed and RADARSAT-2, so ENVISAT and ERS) finds a point's
zero-Doppler time t_zd and reads it from the image line of time t_zd + r / c: this module's
t_zd = t_annotated − r / c (tests/sar/test_positioning.py checks the chain against it).
Real corner reflectors would confirm it at once: with the wrong sign, ``pcassoc calibrate``
returns an azimuth offset of ≈ ±37 m (twice the shift) instead of the paper's 1.58 m, and
the azimuth residuals trend by ≈ 2 · Δr / c · v_fp (≈ 2 m over a 45 km swath) with range;
the simulated experiment cannot decide it (it uses this same model).

Sentinel-1 residual bistatic shift
----------------------------------
The S1 IPF (IW/EW TOPS and SM SLCs; ``bistaticDelayCorrectionApplied`` = true in the
annotation) does not remove each target's own bistatic delay: it shifts all annotated
azimuth times by one bulk value, computed from the two-way slant range time τ_mid at the
middle of a *reference swath*.  The residual, to be *added* to the annotated zero-Doppler
time of a target seen at two-way range time τ, is (:func:`s1_bistatic_azimuth_shift_s`)::

    Δt_bi = τ / 2 + τ_mid / 2 − rank · PRI
          = (τ − τ_mid) / 2          varies across the swath by half its range-time span
                                     (≈ 0.18 ms for IW1, ≈ 1.2 m along track)
          + (τ_mid − rank · PRI)     constant per swath (a few tenths of a millisecond)

with ``rank`` the number of PRIs between a pulse's transmission and its echo's reception
window and PRI the raw-data pulse repetition interval (``downlinkValues/rank`` and
``…/pri`` of the swath's own annotation).  The reference swath is the middle one of the
acquisition: IW2 for IW, EW3 for EW, the swath itself for SM (and WV); τ_mid is its
``slantRangeTime`` plus half its ``numberOfSamples`` over its ``rangeSamplingRate``
(:func:`pcassoc.sar.products.read_sentinel1` finds it, for IW1/IW3 and EW1/2/4/5 in the
reference swath's annotation beside the one read, and puts it in ``product.metadata``).
Sources, re-derived here, not copied: Gisinger et al. 2021, IEEE TGRS 59(2), 1154–1181,
eq. 21 and the S1-ETAD ATBD (ETAD-DLR-DD-0008), as implemented in the OPERA/JPL
isce-framework s1-reader ``Sentinel1BurstSlc.bistatic_delay`` (used by OPERA COMPASS);
the mid-IW2 reference (not the burst's own swath, not IW2's near range as an older ESA
geocoding guide has it) was confirmed by ESA and DLR (isce-framework/s1-reader issue
#35).  An independent implementation, Aresys' SAR Calibration Toolbox (``sct``,
Sentinel-1 IPF custom corrections), splits the term differently: a bistatic part
τ_mid / 2 + τ / 2 − τ_near (τ_near the burst's first range time) and an instrument-timing
part from SWST and the pulse latch time; as τ_near ≈ rank · PRI + SWST (to ≈ 8 µs in the
sarsen IW1 annotation), the two agree to microseconds.

*Sign: t_zero_Doppler = t_annotated + Δt_bi.*  s1-reader: "this correction needs to be
added to the SLC tagged azimuth time"; COMPASS geocodes with the azimuth look-up table
−Δt_bi (the SLC time of a target at zero-Doppler time t is t − Δt_bi); SCT returns −Δt_bi
"to be subtracted from the measured coordinate".  Δt_bi is positive (a few tenths of a
millisecond, ≈ 1–4 m along track): targets lie further along track than the annotation
puts them, the more so at far range.  Unlike ASAR's r / c the term grows by only *half* the
range time and is referenced to a swath, not absolute.

Products whose annotation does not give τ_mid, rank and PRI (an IW1 annotation read without
its IW2 sibling, other sensors), or that say ``bistaticDelayCorrectionApplied`` false, get
no correction (:func:`s1_bistatic_parameters` returns None and logs why at debug level).

What remains unmodelled for Sentinel-1
--------------------------------------
- *Doppler-induced range shift* (Gisinger et al. 2021; s1-reader
  ``doppler_induced_range_shift``; SCT ``compute_doppler_shift_correction``): the range-
  compressed peak of an up-chirp moves by f_D / K_r in range time (K_r =
  ``txPulseRampRate``), f_D being the Doppler at which the target is focused: the
  geometric Doppler centroid (``dcEstimateList``) plus, for TOPS, the beam-steering term
  k_t · (η − η_ref), which varies linearly along each burst (k_t from
  ``azimuthSteeringRate``, the orbit speed and ``azimuthFmRateList``; η the azimuth time
  from the burst centre).  Up to a few decimetres of range at the burst ends.  It needs
  the burst each target lies in and the time-varying DC and FM-rate polynomials; its sign
  could not be pinned down from the implementations read (OPERA COMPASS revised how it
  applies the range and azimuth look-up tables in its PR #85), so it is not added here
  yet (a target's burst is known from its line: :meth:`SarProduct.line_offset_s`).  For SM (no steering) it reduces to the DC polynomial
  at τ over K_r and would be the simpler first step.
- *Azimuth FM-rate mismatch* (ETAD ATBD; s1-reader ``az_fm_rate_mismatch_…``): the IPF
  focuses with an FM rate from a reference ellipsoid height; the true rate at the target's
  height and the orbit's acceleration differs, shifting the peak in azimuth by
  f_D · (1 / K_a,processor − 1 / K_a,geometry).  It needs the DEM height of every target
  and the same per-burst Doppler as above.
- Instrument timing offsets beyond the formula (SWST changes along the product, the
  internal delay, the "pulse latch time"), and the S1 azimuth/range calibration constants:
  the profile's calibration offsets are 0 until estimated from corner reflectors.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping

import numpy as np

from ...constants import SPEED_OF_LIGHT_M_S
from ...errors import InputError

__all__ = [
    "bistatic_azimuth_shift_s",
    "lo_drift_ppm",
    "lo_drift_scale",
    "s1_bistatic_azimuth_shift_s",
    "s1_bistatic_parameters",
]

log = logging.getLogger(__name__)

_LO_DRIFT_EPOCH = np.datetime64("2008-01-01T00:00:00", "ns")
_MISSION_START = np.datetime64("2002-03-01", "ns")
_MISSION_END = np.datetime64("2012-04-30", "ns")
_LO_DRIFT_PPM_COEFFICIENTS = (0.7037, 0.3266, -0.01481, 0.00348)
_SECONDS_PER_YEAR = 365.25 * 86400.0


def bistatic_azimuth_shift_s(slant_range_m: np.ndarray) -> np.ndarray:
    """Azimuth time offset (s) between the annotated and the zero-Doppler time, r / c.

    Subtract it from the annotated azimuth time (ASAR) to get zero-Doppler time.

    Parameters
    ----------
    slant_range_m : array_like
        One-way slant range of each target, metres.

    Examples
    --------
    >>> round(float(bistatic_azimuth_shift_s(850e3)) * 6600.0, 2)  # metres at v_fp 6.6 km/s
    18.71
    """
    return np.asarray(slant_range_m, dtype=np.float64) / SPEED_OF_LIGHT_M_S


def lo_drift_ppm(epoch: np.ndarray) -> np.ndarray:
    """ASAR local-oscillator drift δ in ppm at acquisition times (datetime64).

    The polynomial was fitted over ENVISAT's mission; epochs outside 2002-03-01 …
    2012-04-30 are refused rather than extrapolated (a cubic grows fast: 8.5 ppm, 7 m of
    range, by 2020).

    Examples
    --------
    >>> float(lo_drift_ppm(np.datetime64("2008-01-01")))
    0.7037
    """
    epoch = np.asarray(epoch, dtype="datetime64[ns]")
    outside = (epoch < _MISSION_START) | (epoch > _MISSION_END)
    if np.any(outside):
        first = np.atleast_1d(epoch)[np.atleast_1d(outside)][0]
        raise InputError(f"LO drift: epoch {first} lies outside ENVISAT's mission "
                         f"({_MISSION_START} … {_MISSION_END}); the drift model does not apply")
    years = (epoch - _LO_DRIFT_EPOCH).astype(np.int64) * 1e-9
    dy = years / _SECONDS_PER_YEAR
    c0, c1, c2, c3 = _LO_DRIFT_PPM_COEFFICIENTS
    return c0 + dy * (c1 + dy * (c2 + dy * c3))


def lo_drift_scale(epoch: np.ndarray) -> np.ndarray:
    """Factor (1 + δ) by which ASAR's annotated timings are to be scaled at ``epoch``."""
    return 1.0 + lo_drift_ppm(epoch) * 1e-6


def s1_bistatic_azimuth_shift_s(
    range_time_s: np.ndarray,
    mid_swath_range_time_s: float,
    rank: int,
    pri_s: float,
) -> np.ndarray:
    """Residual bistatic shift Δt_bi (s) of Sentinel-1 annotated zero-Doppler times.

    ``Δt_bi = τ / 2 + τ_mid / 2 − rank · PRI``; *add* it to the annotated azimuth time
    (module doc: formula, sign and sources — Gisinger et al. 2021 eq. 21, S1-ETAD ATBD,
    s1-reader ``bistatic_delay``).

    Parameters
    ----------
    range_time_s : array_like
        Two-way slant range time τ of each target (2 r / c), seconds.
    mid_swath_range_time_s : float
        Two-way slant range time τ_mid at the middle of the IPF's reference swath (IW2,
        EW3, or the SM swath itself), seconds.
    rank : int
        Number of PRIs between a pulse and its echo window (``downlinkValues/rank``).
    pri_s : float
        Raw-data pulse repetition interval (``downlinkValues/pri``), seconds.

    Returns
    -------
    ndarray
        Δt_bi with the shape of ``range_time_s``, seconds.

    Raises
    ------
    InputError
        A non-positive or non-finite time, or a negative or non-integer rank.

    Examples
    --------
    IW1 of the sarsen sample (rank 9, PRI 0.582 ms) referenced, for illustration, to its
    own mid-swath: ≈ 0.18 ms at near range, ≈ 1.3 m along track at 7 km/s.

    >>> shift = s1_bistatic_azimuth_shift_s(5.3365e-3, 5.5129e-3, 9, 5.8237e-4)
    >>> round(float(shift) * 1e3, 3), round(float(shift) * 7000.0, 1)
    (0.183, 1.3)
    """
    tau = np.asarray(range_time_s, dtype=np.float64)
    if not (np.all(np.isfinite(tau)) and np.all(tau > 0)):
        raise InputError(f"S1 bistatic shift: expected two-way range times > 0 s, got {tau!r}")
    for name, value in (("mid_swath_range_time_s", mid_swath_range_time_s), ("pri_s", pri_s)):
        if not (np.isfinite(value) and value > 0):
            raise InputError(f"S1 bistatic shift: {name} must be a time > 0 s, got {value!r}")
    if isinstance(rank, bool) or int(rank) != rank or rank < 0:
        raise InputError(f"S1 bistatic shift: rank must be an integer >= 0, got {rank!r}")
    return 0.5 * tau + 0.5 * float(mid_swath_range_time_s) - int(rank) * float(pri_s)


def s1_bistatic_unavailable(metadata: Mapping) -> str | None:
    """Why the Sentinel-1 bistatic azimuth term cannot be applied to a product (its
    metadata, as :func:`pcassoc.sar.products.read_sentinel1` or a TOML description fills
    it), or None when it can.

    It needs the annotation to say the IPF applied its bulk bistatic correction
    (``bistaticDelayCorrectionApplied``), and the mid-swath range time
    (``mid_swath_range_time_s``), ``rank`` and ``pri``.

    >>> s1_bistatic_unavailable({"bistaticDelayCorrectionApplied": True, "rank": 9})
    'mid_swath_range_time_s, pri not in the product metadata'
    """
    applied = metadata.get("bistaticDelayCorrectionApplied")
    if applied is not True:
        return ("the product does not say the IPF applied its bulk bistatic correction "
                f"(bistaticDelayCorrectionApplied={applied!r})")
    missing = [key for key in ("mid_swath_range_time_s", "rank", "pri") if key not in metadata]
    if missing:
        return f"{', '.join(missing)} not in the product metadata"
    return None


def s1_bistatic_parameters(metadata: Mapping, source: str = "product"
                           ) -> tuple[float, int, float] | None:
    """(τ_mid s, rank, PRI s) for :func:`s1_bistatic_azimuth_shift_s` from a product's
    metadata, or None when :func:`s1_bistatic_unavailable` gives a reason (``source``
    names the product in messages of callers).

    Examples
    --------
    >>> s1_bistatic_parameters({"bistaticDelayCorrectionApplied": True, "rank": 9,
    ...                         "pri": 5.8237e-4, "mid_swath_range_time_s": 5.84e-3})
    (0.00584, 9, 0.00058237)
    >>> s1_bistatic_parameters({"rank": 9}) is None
    True
    """
    if s1_bistatic_unavailable(metadata) is not None:
        return None
    return (float(metadata["mid_swath_range_time_s"]), int(metadata["rank"]),
            float(metadata["pri"]))
