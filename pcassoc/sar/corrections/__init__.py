"""Timing corrections of radar coordinates (docs/method.md §1), each a separate function."""

from .atmosphere import (
    ionospheric_slant_delay_m,
    saastamoinen_zenith_delay_m,
    standard_atmosphere,
    tropospheric_slant_delay_m,
)
from .doppler import (
    DopplerBurst,
    DopplerHistory,
    doppler_range_correction_m,
    fm_rate_mismatch_correction_s,
    geometric_fm_rate_hz_s,
)
from .tide import (
    GRID_ROUTE_MIN_POINTS,
    mean_solid_earth_tide_enu_m,
    same_pass_epochs,
    solid_earth_tide_enu_m,
    tide_radar_shift_m,
)
from .timing import (
    bistatic_azimuth_shift_s,
    lo_drift_ppm,
    lo_drift_scale,
    s1_bistatic_azimuth_shift_s,
    s1_bistatic_parameters,
    s1_bistatic_unavailable,
)

__all__ = [
    "DopplerBurst",
    "DopplerHistory",
    "GRID_ROUTE_MIN_POINTS",
    "bistatic_azimuth_shift_s",
    "doppler_range_correction_m",
    "fm_rate_mismatch_correction_s",
    "geometric_fm_rate_hz_s",
    "ionospheric_slant_delay_m",
    "lo_drift_ppm",
    "lo_drift_scale",
    "mean_solid_earth_tide_enu_m",
    "s1_bistatic_azimuth_shift_s",
    "s1_bistatic_parameters",
    "s1_bistatic_unavailable",
    "saastamoinen_zenith_delay_m",
    "same_pass_epochs",
    "solid_earth_tide_enu_m",
    "standard_atmosphere",
    "tide_radar_shift_m",
    "tropospheric_slant_delay_m",
]
