"""Calibration offsets from corner reflectors (paper eqs. 3–6).

For every corner reflector (CR) in every product:

- a_T, r_T: its independently surveyed position (ETRF2000 / ETRS89), moved to ITRF at the
  epoch (plate motion) and radar-coded into the product (zero Doppler);
- a_E, r_E: its measured peak after every modelled correction except calibration.

Then ``â_cal = E{a_T − a_E}``, ``σ_a² = D{a_T − a_E}`` and likewise in range.  Azimuth
differences are along-track metres (time × ground speed of the beam footprint).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..geodesy.ecef import geodetic_to_ecef
from ..geodesy.plate import epoch_year, itrf_to_etrf
from .geocoding import geo2rdr
from .positioning import Corrections, ground_speed_m_s, radar_to_ecef
from .product import SarProduct

__all__ = ["CalibrationResult", "estimate_calibration"]


@dataclass(frozen=True)
class CalibrationResult:
    """Estimated offsets (m) with their standard deviations and the per-peak table.

    ``table`` columns: ``epoch`` (datetime64), ``cr_id``, ``azimuth_difference_m``
    (a_T − a_E), ``range_difference_m`` (r_T − r_E), one row per measured peak.
    """

    azimuth_offset_m: float
    azimuth_sigma_m: float
    range_offset_m: float
    range_sigma_m: float
    table: dict

    def summary(self) -> str:
        n = len(self.table["cr_id"])
        return (f"a_cal = {self.azimuth_offset_m:.3f} m (sigma {self.azimuth_sigma_m:.3f} m), "
                f"r_cal = {self.range_offset_m:.3f} m (sigma {self.range_sigma_m:.3f} m) "
                f"from {n} corner-reflector peaks")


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
    frame : str
        Frame of the surveyed coordinates (see :data:`pcassoc.geodesy.GEOCENTRIC_FRAME_EPSG`).

    Raises
    ------
    InputError
        For an unknown CR id or product index (naming the peak), or fewer than 2 peaks.
    """
    if len(peaks) < 2:
        raise InputError(f"calibration needs at least 2 corner-reflector peaks, got {len(peaks)}")
    corrections = dataclasses.replace(corrections, calibration=False)
    rows = {"epoch": [], "cr_id": [], "azimuth_difference_m": [], "range_difference_m": []}
    by_product: dict[int, list[int]] = {}
    for number, (index, cr_id, _, _) in enumerate(peaks):
        if cr_id not in reflectors:
            raise InputError(f"peak {number}: unknown corner reflector {cr_id!r}")
        if not 0 <= index < len(products):
            raise InputError(f"peak {number}: no product number {index}")
        by_product.setdefault(index, []).append(number)
    for index, numbers in sorted(by_product.items()):
        product = products[index]
        ids = [peaks[n][1] for n in numbers]
        line = np.array([peaks[n][2] for n in numbers], dtype=np.float64)
        pixel = np.array([peaks[n][3] for n in numbers], dtype=np.float64)
        lon, lat, h = (np.array([reflectors[i][k] for i in ids]) for k in range(3))
        surveyed = geodetic_to_ecef(lon, lat, h)
        at_epoch = itrf_to_etrf(surveyed, float(epoch_year(product.first_line_time)),
                                source=frame, target="ITRF2014")
        t_true, r_true = geo2rdr(product.orbit, at_epoch)
        measured = radar_to_ecef(product, line, pixel, np.zeros(len(ids)), h, corrections)
        speed = ground_speed_m_s(product, t_true, at_epoch)
        rows["epoch"] += [product.first_line_time] * len(ids)
        rows["cr_id"] += ids
        rows["azimuth_difference_m"] += list((t_true - measured.azimuth_time_s) * speed)
        rows["range_difference_m"] += list(r_true - measured.slant_range_m)
    da = np.array(rows["azimuth_difference_m"])
    dr = np.array(rows["range_difference_m"])
    table = {k: np.array(v) for k, v in rows.items()}
    return CalibrationResult(float(da.mean()), float(da.std(ddof=1)), float(dr.mean()),
                             float(dr.std(ddof=1)), table)
