"""Sensor behaviour as data: one frozen profile per sensor, no ``if sensor == …`` branches.

A profile says which timing corrections a sensor's annotation needs (bistatic azimuth
shift — ASAR's r / c, or Sentinel-1's residual of the IPF's mid-swath bulk correction —,
local-oscillator drift), whether atmosphere and tide are applied in full or only as
the deviation from their mean (ASAR products after the 2003-12-12 SWST bias update
already absorb the mean delay), and its calibration offsets.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from ..errors import InputError

__all__ = ["PROFILES", "SensorProfile", "sensor_profile"]


@dataclass(frozen=True)
class SensorProfile:
    """Timing behaviour and calibration of one sensor.

    Attributes
    ----------
    name : str
    bistatic_azimuth : bool
        Annotated azimuth times carry the bistatic offset r / c (ASAR).
    bistatic_mid_swath : bool
        Annotated zero-Doppler times carry a bulk bistatic correction referenced to the
        mid-swath range time, whose residual τ / 2 + τ_mid / 2 − rank · PRI is added
        where the product's annotation gives τ_mid, rank and PRI (Sentinel-1;
        :func:`pcassoc.sar.corrections.s1_bistatic_azimuth_shift_s`).
    doppler : bool
        Focused targets keep their Doppler (TOPS steering, a non-zero centroid), which
        shifts the measured range (range–Doppler coupling) and, with the annotated FM
        rate off the target's own, its azimuth
        (:mod:`pcassoc.sar.corrections.doppler`; Sentinel-1).
    lo_drift : bool
        Timings drift with the local oscillator (ASAR, Marinkovic & Larsen 2015).
    atmosphere_mode : {"full", "deviation"}
        Apply path delays and the solid-earth tide in full, or only their deviation from
        the mean (the mean delay and the mean tide over the stack are then already in
        the annotated timing; :mod:`pcassoc.sar.positioning`).
    deviation_mode_since : numpy.datetime64 or None
        Acquisitions from this date use ``"deviation"`` whatever ``atmosphere_mode`` says.
    azimuth_calibration_m, range_calibration_m : float
        Calibration offsets a_cal, r_cal added to azimuth and range, metres.
    calibration_by_platform : mapping of str to (float, float)
        Offsets (a_cal, r_cal) of single platforms of the mission (``"SENTINEL-1A"``),
        which replace the two above for products of that platform: the units of one
        mission differ (on a real Sentinel-1 reflector, 1A and 1B by 0.34 m in azimuth and
        0.13 m in range).
    azimuth_pixel_m, range_pixel_m : float
        Nominal pixel spacing (azimuth on ground, slant range), metres.
    """

    name: str
    bistatic_azimuth: bool = False
    bistatic_mid_swath: bool = False
    doppler: bool = False
    lo_drift: bool = False
    atmosphere_mode: str = "full"
    deviation_mode_since: np.datetime64 | None = None
    azimuth_calibration_m: float = 0.0
    range_calibration_m: float = 0.0
    azimuth_pixel_m: float = 4.0
    range_pixel_m: float = 8.0
    calibration_by_platform: Mapping[str, tuple[float, float]] = field(
        default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "calibration_by_platform", MappingProxyType(
            {str(k).upper(): (float(a), float(r))
             for k, (a, r) in dict(self.calibration_by_platform).items()}))
        if self.atmosphere_mode not in ("full", "deviation"):
            raise InputError(
                f"{self.name}: atmosphere_mode must be 'full' or 'deviation', "
                f"got {self.atmosphere_mode!r}"
            )
        if self.bistatic_azimuth and self.bistatic_mid_swath:
            raise InputError(f"{self.name}: bistatic_azimuth (r / c) and bistatic_mid_swath "
                             "are two rules for the same term; choose one")

    def calibration_m(self, sensor: str) -> tuple[float, float]:
        """(a_cal, r_cal), metres, for a product of ``sensor`` (its platform's own offsets
        when the profile has them, else the profile's)."""
        return self.calibration_by_platform.get(
            str(sensor).upper(), (self.azimuth_calibration_m, self.range_calibration_m))

    def correction_mode(self, epoch: np.datetime64) -> str:
        """'full' or 'deviation' for an acquisition at ``epoch``."""
        if self.deviation_mode_since is not None and np.datetime64(epoch, "ns") >= np.datetime64(
                self.deviation_mode_since, "ns"):
            return "deviation"
        return self.atmosphere_mode


PROFILES: dict[str, SensorProfile] = {
    profile.name: profile
    for profile in (
        # the paper's calibration (Dheenathayalan et al. 2018): a_cal 1.58 m, r_cal 2.84 m
        SensorProfile("ENVISAT-ASAR", bistatic_azimuth=True, lo_drift=True,
                      deviation_mode_since=np.datetime64("2003-12-12", "ns"),
                      azimuth_calibration_m=1.58, range_calibration_m=2.84,
                      azimuth_pixel_m=4.0, range_pixel_m=7.8),
        # ERS: same product format and the same bistatic convention (SNAP's range-Doppler
        # geocoding applies t_zero_Doppler = t_annotated − r / c to ERS as to ENVISAT);
        # the LO drift is ASAR's own, and no ERS calibration offsets are published here
        SensorProfile("ERS", bistatic_azimuth=True, azimuth_pixel_m=4.0, range_pixel_m=7.9),
        # Sentinel-1 SLC (IW/EW TOPS, SM): annotation times are zero-Doppler up to the
        # residual of the IPF's mid-swath bistatic correction; calibration 0 until estimated
        SensorProfile("SENTINEL-1", bistatic_mid_swath=True, doppler=True, azimuth_pixel_m=14.1,
                      range_pixel_m=2.3),
        # a generic sensor described in a TOML product file
        SensorProfile("GENERIC"),
    )
}


def sensor_profile(sensor: str) -> SensorProfile:
    """The profile of a sensor name as products spell it (``SENTINEL-1A`` → Sentinel-1)."""
    key = sensor.upper()
    for name, profile in PROFILES.items():
        if key == name or key.startswith(name):
            return profile
    raise InputError(f"unknown sensor {sensor!r}; known: {', '.join(PROFILES)}")
