"""Calibration offsets from corner reflectors (paper eqs. 3–6), and what each correction does.

For every corner reflector (CR) in every product:

- a_T, r_T: its independently surveyed position (ETRF2000 / ETRS89), moved to ITRF at the
  epoch (plate motion) and radar-coded into the product (zero Doppler);
- a_E, r_E: its measured peak after every modelled correction except calibration,
  positioned on the CR's height *in the orbit's frame* (:func:`surveyed_to_orbit_frame`).

Then ``â_cal = E{a_T − a_E}``, ``σ_a² = D{a_T − a_E}`` and likewise in range.  Azimuth
differences are along-track metres (time × ground speed of the beam footprint).

:func:`correction_epoch_table` shows, epoch by epoch, the shift each correction of the
chain applies and the CR residuals with all of them and with each one left out in turn:

================  ===========================================================
correction        shift (how far it moves the measured CR relative to a_T, r_T)
================  ===========================================================
lo_drift          r δ in range (ASAR; δ from the ppm polynomial of the epoch)
bistatic          −r / c · v_ground in azimuth (ASAR, ≈ −18.7 m); Sentinel-1: +Δt ·
                  v_ground with Δt = τ/2 + τ_mid/2 − rank·PRI (≈ 1–3 m)
troposphere       −slant delay ("full" mode) or −ΔZTD / cos θ ("deviation")
ionosphere        −slant delay ("full" mode only)
solid_earth_tide  −tide (or −(tide − stack mean)) projected on range, azimuth
plate_motion      radar-coded ETRF position − radar-coded ITRF position at the
                  epoch (it moves the reference, so the opposite sign)
calibration       the estimated â_cal, r̂_cal
================  ===========================================================

Residuals are ``a_T − a_E`` after the chain *including* calibration with the estimated
offsets, so leaving a correction out raises them by its shift (to first order): the
residual without it is the full-chain residual plus the shift.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..geodesy.ecef import ecef_to_geodetic, geodetic_to_ecef
from ..geodesy.plate import epoch_year, itrf_to_etrf
from .geocoding import geo2rdr
from .positioning import Corrections, ground_speed_m_s, radar_to_ecef
from .product import SarProduct
from .sensors import SensorProfile, sensor_profile

__all__ = [
    "CORRECTION_CHAIN",
    "CalibrationResult",
    "EpochCorrectionTable",
    "NOTHING_LEFT_OUT",
    "correction_epoch_table",
    "estimate_calibration",
    "surveyed_to_orbit_frame",
]

#: The corrections of the chain, in the order they are applied, as the epoch table names
#: them; the first seven are the switches of :class:`~pcassoc.sar.positioning.Corrections`.
CORRECTION_CHAIN = ("lo_drift", "bistatic", "doppler_range", "fm_rate_mismatch", "troposphere",
                    "ionosphere", "solid_earth_tide", "plate_motion", "calibration")
#: ``left_out`` value of the epoch-table rows with the whole chain applied.
NOTHING_LEFT_OUT = "none"
_SWITCHES = CORRECTION_CHAIN[:7]


@dataclass(frozen=True)
class CalibrationResult:
    """Estimated offsets (m) with their standard deviations and the per-peak table.

    ``table`` columns: ``epoch`` (datetime64), ``cr_id``, ``azimuth_difference_m``
    (a_T − a_E), ``range_difference_m`` (r_T − r_E), ``troposphere_model``,
    ``ionosphere_model`` (what the epoch's path delays came from; "none" where none was
    applied), one row per measured peak.
    ``skipped``: correction → (epochs it could not be applied to, of how many, reason),
    for corrections the sensor needs that some products did not allow.  ``by_platform``:
    when the stack mixes platforms of one mission (Sentinel-1A and 1B), each one's
    (a_cal, sigma, r_cal, sigma, peaks); :meth:`profile` puts them into a sensor profile.
    """

    azimuth_offset_m: float
    azimuth_sigma_m: float
    range_offset_m: float
    range_sigma_m: float
    table: dict
    skipped: dict = field(default_factory=dict)
    by_platform: dict = field(default_factory=dict)

    def profile(self, profile: SensorProfile) -> SensorProfile:
        """``profile`` with these offsets: the stack's, and each platform's own."""
        return dataclasses.replace(
            profile, azimuth_calibration_m=self.azimuth_offset_m,
            range_calibration_m=self.range_offset_m,
            calibration_by_platform={k: (v[0], v[2]) for k, v in self.by_platform.items()})

    def summary(self) -> str:
        n = len(self.table["cr_id"])
        text = (f"a_cal = {self.azimuth_offset_m:.3f} m (sigma {self.azimuth_sigma_m:.3f} m), "
                f"r_cal = {self.range_offset_m:.3f} m (sigma {self.range_sigma_m:.3f} m) "
                f"from {n} corner-reflector peaks")
        for platform, (a, sa, r, sr, count) in self.by_platform.items():
            text += (f"; {platform}: a_cal = {a:.3f} m (sigma {sa:.3f}), r_cal = {r:.3f} m "
                     f"(sigma {sr:.3f}) from {count} peaks")
        for name, (count, total, reason) in self.skipped.items():
            text += f"; NOT APPLIED: {name} on {count} of {total} epochs ({reason})"
        return text


@dataclass(frozen=True)
class EpochCorrectionTable:
    """Per-epoch shifts of each correction and CR residuals with each one left out.

    ``columns``: one row per (epoch, ``left_out``), ``left_out`` being
    :data:`NOTHING_LEFT_OUT` (the whole chain) or a name of :data:`CORRECTION_CHAIN`.

    ============================  ====================================================
    ``epoch``                     first-line time of the product (datetime64[ns])
    ``product``                   the product's source
    ``correction_mode``           ``"full"`` or ``"deviation"`` (sensor profile)
    ``left_out``                  the correction switched off in this row
    ``n_cr``                      corner reflectors measured in the epoch
    ``azimuth_shift_m``,          mean over the CRs of the shift the left-out
    ``range_shift_m``             correction applies with the whole chain (0 for none)
    ``azimuth_mean_m``,           mean and RMS over the CRs of a_T − a_E without the
    ``azimuth_rms_m``             left-out correction, metres
    ``range_mean_m``,             the same for r_T − r_E
    ``range_rms_m``
    ============================  ====================================================
    """

    columns: dict

    def summary(self) -> str:
        """RMS residual over all peaks with each correction left out, and its shifts."""
        c = self.columns
        left_out = np.asarray(c["left_out"])
        n_epochs = int(np.count_nonzero(left_out == NOTHING_LEFT_OUT))
        lines = [f"CR residuals with one correction left out ({n_epochs} epochs, "
                 f"{int(np.sum(np.asarray(c['n_cr'])[left_out == NOTHING_LEFT_OUT]))} "
                 "peaks; RMS over all peaks, shift range over the epochs, m):",
                 f"  {'left out':<17}{'az RMS':>8}{'rg RMS':>8}   {'az shift':>17}   "
                 f"{'rg shift':>17}"]
        for name in (NOTHING_LEFT_OUT, *CORRECTION_CHAIN):
            rows = left_out == name
            if not rows.any():
                continue
            weights = np.asarray(c["n_cr"])[rows]
            rms = [float(np.sqrt(np.sum(weights * np.asarray(c[k])[rows] ** 2)
                                 / weights.sum())) for k in ("azimuth_rms_m", "range_rms_m")]
            shifts = [_span(np.asarray(c[k])[rows]) for k in ("azimuth_shift_m",
                                                              "range_shift_m")]
            if name == NOTHING_LEFT_OUT:
                shifts = ["", ""]
            lines.append(f"  {name:<17}{rms[0]:>8.3f}{rms[1]:>8.3f}   {shifts[0]:>17}   "
                         f"{shifts[1]:>17}")
        return "\n".join(lines)


def _span(values: np.ndarray) -> str:
    low, high = float(values.min()), float(values.max())
    return f"{low:+.3f}" if abs(high - low) < 5e-4 else f"{low:+.3f}..{high:+.3f}"


def surveyed_to_orbit_frame(lon_deg: np.ndarray, lat_deg: np.ndarray, height_m: np.ndarray,
                            epoch: np.datetime64, frame: str = "ETRF2000"
                            ) -> tuple[np.ndarray, np.ndarray]:
    """Surveyed plate-fixed coordinates in the orbit's frame: ITRF2014 at ``epoch``.

    Parameters
    ----------
    lon_deg, lat_deg, height_m : (N,) array_like
        Surveyed geodetic coordinates in ``frame`` (degrees, ellipsoidal metres).
    epoch : datetime64
        Acquisition time (UTC): the epoch of the time-dependent Helmert (plate motion).
    frame : str
        The survey's frame (:data:`pcassoc.geodesy.plate.GEOCENTRIC_FRAME_EPSG`).

    Returns
    -------
    xyz_ecef : (N, 3) float64
        ECEF in ITRF2014 at the epoch, metres.
    height_m : (N,) float64
        Ellipsoidal heights there (WGS84 ellipsoid, as :mod:`pcassoc.geodesy.ecef`): the
        reference heights :func:`~pcassoc.sar.positioning.radar_to_ecef` expects.  At Delft
        in 2003–2008 they are ≈ 7 mm above the ETRF2000 ones.

    Examples
    --------
    >>> xyz, h = surveyed_to_orbit_frame([4.36], [52.01], [45.0], np.datetime64("2007-02-21"))
    >>> bool(0.006 < h[0] - 45.0 < 0.009)                  # ≈ 7 mm higher in ITRF
    True
    """
    surveyed = geodetic_to_ecef(lon_deg, lat_deg, height_m)
    xyz = itrf_to_etrf(surveyed, float(epoch_year(epoch)), source=frame, target="ITRF2014")
    return xyz, ecef_to_geodetic(xyz)[2]


@dataclass(frozen=True)
class _EpochPeaks:
    """The peaks of one product and the surveyed positions of their CRs."""

    product: SarProduct
    ids: list[str]
    line: np.ndarray
    pixel: np.ndarray
    surveyed: tuple[np.ndarray, np.ndarray, np.ndarray]  # lon, lat, h in the survey frame


def _group_peaks(products: list[SarProduct], reflectors: dict[str, tuple[float, float, float]],
                 peaks: list[tuple[int, str, float, float]]) -> list[_EpochPeaks]:
    if len(peaks) < 2:
        raise InputError(f"calibration needs at least 2 corner-reflector peaks, got {len(peaks)}")
    by_product: dict[int, list[int]] = {}
    for number, (index, cr_id, _, _) in enumerate(peaks):
        if cr_id not in reflectors:
            raise InputError(f"peak {number}: unknown corner reflector {cr_id!r}")
        if not 0 <= index < len(products):
            raise InputError(f"peak {number}: no product number {index}")
        by_product.setdefault(index, []).append(number)
    groups = []
    for index, numbers in sorted(by_product.items()):
        ids = [peaks[n][1] for n in numbers]
        groups.append(_EpochPeaks(
            products[index], ids,
            np.array([peaks[n][2] for n in numbers], dtype=np.float64),
            np.array([peaks[n][3] for n in numbers], dtype=np.float64),
            tuple(np.array([reflectors[i][k] for i in ids], dtype=np.float64)
                  for k in range(3))))
    return groups


def _stack_corrections(corrections: Corrections, products: list[SarProduct]) -> Corrections:
    """Calibration off; the mean tide over the products' epochs unless one is given."""
    epochs = corrections.tide_mean_epochs or tuple(p.first_line_time for p in products)
    return dataclasses.replace(corrections, calibration=False, tide_mean_epochs=epochs)


def _differences(group: _EpochPeaks, corrections: Corrections, frame: str,
                 plate_motion: bool = True):
    """(a_T − a_E, r_T − r_E) in metres and the measured Positions of one epoch's peaks."""
    product = group.product
    if plate_motion:
        reference, height = surveyed_to_orbit_frame(*group.surveyed, product.first_line_time,
                                                    frame)
    else:  # the surveyed coordinates taken as if they were ITRF at the epoch
        reference, height = geodetic_to_ecef(*group.surveyed), group.surveyed[2]
    t_true, r_true = geo2rdr(product.orbit, reference)
    measured = radar_to_ecef(product, group.line, group.pixel, np.zeros(len(group.ids)),
                             height, corrections)
    speed = ground_speed_m_s(product, t_true, reference)
    return (t_true - measured.azimuth_time_s) * speed, r_true - measured.slant_range_m, measured


def estimate_calibration(
    products: list[SarProduct],
    reflectors: dict[str, tuple[float, float, float]],
    peaks: list[tuple[int, str, float, float]],
    corrections: Corrections = Corrections(),
    frame: str = "ETRF2000",
) -> CalibrationResult:
    """Estimate a_cal and r_cal (paper eqs. 3–6) from corner-reflector peaks.

    Parameters
    ----------
    products : list of SarProduct
        One per epoch.
    reflectors : dict of id to (lon_deg, lat_deg, ellipsoidal height m)
        Surveyed CR phase centres in ``frame`` (a plate-fixed frame, e.g. ETRF2000).
    peaks : list of (product index, CR id, line, pixel)
        Measured sub-pixel peaks.
    corrections : Corrections
        The modelled corrections to apply to the peaks (calibration is never applied).
        In "deviation" mode the mean tide is taken over the epochs of ``products`` (the
        stack) unless ``corrections.tide_mean_epochs`` names others.
    frame : str
        Frame of the surveyed coordinates (see :data:`pcassoc.geodesy.GEOCENTRIC_FRAME_EPSG`).

    Raises
    ------
    InputError
        For an unknown CR id or product index (naming the peak), or fewer than 2 peaks.
    """
    groups = _group_peaks(products, reflectors, peaks)
    corrections = _stack_corrections(corrections, products)
    rows: dict[str, list] = {"epoch": [], "sensor": [], "cr_id": [],
                             "azimuth_difference_m": [], "range_difference_m": [],
                             "troposphere_model": [], "ionosphere_model": []}
    skipped: dict[str, tuple[int, int, str]] = {}
    for group in groups:
        da, dr, measured = _differences(group, corrections, frame)
        for name, reason in measured.skipped.items():
            count = skipped.get(name, (0, 0, reason))[0]
            skipped[name] = (count + 1, len(groups), reason)
        rows["epoch"] += [group.product.first_line_time] * len(group.ids)
        rows["sensor"] += [str(group.product.sensor).upper()] * len(group.ids)
        rows["cr_id"] += group.ids
        rows["azimuth_difference_m"] += list(da)
        rows["range_difference_m"] += list(dr)
        for name in ("troposphere", "ionosphere"):  # what each path delay came from
            rows[f"{name}_model"] += [measured.models.get(name, "none")] * len(group.ids)
    table = {k: np.array(v) for k, v in rows.items()}
    da, dr = table["azimuth_difference_m"], table["range_difference_m"]
    platforms = sorted(set(rows["sensor"]))
    by_platform = {}
    if len(platforms) > 1:  # one mission's units apart (a stack of one: the overall)
        def spread(x: np.ndarray) -> float:
            return float(x.std(ddof=1)) if len(x) > 1 else float("nan")

        for platform in platforms:
            mine = table["sensor"] == platform
            a, r = da[mine], dr[mine]
            by_platform[platform] = (float(a.mean()), spread(a), float(r.mean()), spread(r),
                                     int(mine.sum()))
    return CalibrationResult(float(da.mean()), float(da.std(ddof=1)), float(dr.mean()),
                             float(dr.std(ddof=1)), table, skipped, by_platform)


def correction_epoch_table(
    products: list[SarProduct],
    reflectors: dict[str, tuple[float, float, float]],
    peaks: list[tuple[int, str, float, float]],
    corrections: Corrections = Corrections(),
    frame: str = "ETRF2000",
    calibration: CalibrationResult | None = None,
) -> EpochCorrectionTable:
    """Per-epoch table of what each correction does to the CR residuals (module doc).

    Parameters are those of :func:`estimate_calibration`; ``calibration`` is its result
    for the same inputs (estimated here when not given).  Each epoch is positioned once
    with the whole chain and once with each correction left out, so this costs about
    seven calibrations.  A correction that ``corrections`` already switches off, or that
    the sensor profile does not apply, shows a zero shift and unchanged residuals.

    Examples
    --------
    See ``tests/sar/test_calibration.py`` (``samples/asar_delft``); ``pcassoc calibrate
    --epoch-table FILE.csv`` writes the table and prints :meth:`EpochCorrectionTable.summary`.
    """
    groups = _group_peaks(products, reflectors, peaks)
    if calibration is None:
        calibration = estimate_calibration(products, reflectors, peaks, corrections, frame)
    corrections = _stack_corrections(corrections, products)
    offsets = np.array([calibration.azimuth_offset_m, calibration.range_offset_m])
    names = ("epoch", "product", "correction_mode", "left_out", "n_cr", "azimuth_shift_m",
             "range_shift_m", "azimuth_mean_m", "azimuth_rms_m", "range_mean_m",
             "range_rms_m")
    rows: dict[str, list] = {k: [] for k in names}
    for group in groups:
        product = group.product
        da, dr, measured = _differences(group, corrections, frame)
        full = np.array([da, dr])                      # (2, n): azimuth, range differences
        residual_all = full - offsets[:, None]
        runs = {NOTHING_LEFT_OUT: (np.zeros_like(full), residual_all)}
        for name in _SWITCHES:
            applied = name in measured.azimuth_shift_m or name in measured.range_shift_m
            shift = np.array([measured.azimuth_shift_m.get(name, np.zeros(len(da))),
                              measured.range_shift_m.get(name, np.zeros(len(da)))])
            without = residual_all
            if applied:
                off = dataclasses.replace(corrections, **{name: False})
                without = np.array(_differences(group, off, frame)[:2]) - offsets[:, None]
            runs[name] = (shift, without)
        without = np.array(_differences(group, corrections, frame, plate_motion=False)[:2]
                           ) - offsets[:, None]
        runs["plate_motion"] = (without - residual_all, without)
        runs["calibration"] = (np.repeat(offsets[:, None], len(da), axis=1), full)
        mode = sensor_profile(product.sensor).correction_mode(product.first_line_time)
        for name in (NOTHING_LEFT_OUT, *CORRECTION_CHAIN):
            shift, residual = runs[name]
            rows["epoch"].append(product.first_line_time)
            rows["product"].append(str(product.source))
            rows["correction_mode"].append(mode)
            rows["left_out"].append(name)
            rows["n_cr"].append(len(group.ids))
            rows["azimuth_shift_m"].append(float(shift[0].mean()))
            rows["range_shift_m"].append(float(shift[1].mean()))
            rows["azimuth_mean_m"].append(float(residual[0].mean()))
            rows["azimuth_rms_m"].append(float(np.sqrt(np.mean(residual[0] ** 2))))
            rows["range_mean_m"].append(float(residual[1].mean()))
            rows["range_rms_m"].append(float(np.sqrt(np.mean(residual[1] ** 2))))
    return EpochCorrectionTable({k: np.array(v) for k, v in rows.items()})
