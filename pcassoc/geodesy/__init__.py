"""Frames and coordinate transformations (all pyproj use goes through here)."""

from .crs import (
    crs_from_user_input,
    require_projected,
    to_wgs84,
    transformer,
)

__all__ = ["crs_from_user_input", "require_projected", "to_wgs84", "transformer"]
