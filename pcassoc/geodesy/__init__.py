"""Frames and coordinate transformations (all pyproj use goes through here)."""

from .crs import (
    crs_from_user_input,
    require_projected,
    to_wgs84,
    transformer,
)
from .reproject import reproject_points

__all__ = ["crs_from_user_input", "reproject_points", "require_projected", "to_wgs84",
           "transformer"]
