"""Frames and coordinate transformations (all pyproj use goes through here)."""

from .crs import (
    crs_from_user_input,
    horizontal_crs,
    horizontal_unit_m,
    require_projected,
    to_wgs84,
    transformer,
    vertical_unit_m,
)
from .plate import GEOCENTRIC_FRAME_EPSG, epoch_year, itrf_to_etrf, plate_velocity_enu_m_per_yr
from .reproject import reproject_points

__all__ = [
    "GEOCENTRIC_FRAME_EPSG",
    "crs_from_user_input",
    "epoch_year",
    "horizontal_crs",
    "horizontal_unit_m",
    "itrf_to_etrf",
    "plate_velocity_enu_m_per_yr",
    "reproject_points",
    "require_projected",
    "to_wgs84",
    "transformer",
    "vertical_unit_m",
]
