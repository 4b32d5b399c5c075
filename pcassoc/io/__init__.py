"""Readers of the inputs pcassoc takes: LiDAR tiles and their index, scatterer tables."""

from .lidar import lidar_crs, lidar_point_count, read_lidar
from .ps_table import read_ps_table
from .tile_index import TileIndex, index_tiles

__all__ = ["TileIndex", "index_tiles", "lidar_crs", "lidar_point_count", "read_lidar", "read_ps_table"]
