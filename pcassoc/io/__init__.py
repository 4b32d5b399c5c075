"""Readers of the inputs pcassoc takes: LiDAR tiles and their index, scatterer tables and
the PS products of PSI processors (DePSI, EGMS, mapped CSV / Parquet), building footprints."""

from .footprints import read_footprints
from .gecoris import read_gecoris_station
from .lidar import lidar_crs, lidar_point_count, read_lidar
from .ps_products import (
    SeriesColumns,
    detect_format,
    read_depsi,
    read_egms,
    read_mapped_table,
    read_ps_product,
)
from .ps_table import read_ps_table
from .tile_index import TileIndex, index_tiles

__all__ = ["SeriesColumns", "TileIndex", "detect_format", "index_tiles", "lidar_crs",
           "lidar_point_count", "read_depsi", "read_egms", "read_footprints",
           "read_gecoris_station", "read_lidar", "read_mapped_table", "read_ps_product",
           "read_ps_table"]
