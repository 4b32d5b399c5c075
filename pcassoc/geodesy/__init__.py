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
from .reproject import reproject_points

__all__ = [
    "crs_from_user_input",
    "horizontal_crs",
    "horizontal_unit_m",
    "reproject_points",
    "require_projected",
    "to_wgs84",
    "transformer",
    "vertical_unit_m",
]
