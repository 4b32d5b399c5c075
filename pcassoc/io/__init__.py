"""Readers of the inputs pcassoc takes (LiDAR tiles so far)."""

from .lidar import read_lidar

__all__ = ["read_lidar"]
