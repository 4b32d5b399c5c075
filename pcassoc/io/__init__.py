"""Readers of the inputs pcassoc takes, parsed into pcassoc's types: LiDAR tiles and their
index, building footprints, and the tables the radar side reads its scatterers from.

Parsing only: a reader that models physics with what it reads (the PS tables and products
with their covariances, gecoris station logs, IONEX maps, corner-reflector stacks) is on
the radar side, :mod:`pcassoc.sar` (:mod:`~pcassoc.sar.ps_table`,
:mod:`~pcassoc.sar.ps_products`, :mod:`~pcassoc.sar.gecoris`, …), and the city-model and
mesh readers, which build facet targets, are among the facets
(:mod:`pcassoc.facets.citymodel`, :mod:`pcassoc.facets.mesh`).  The package-level
``pcassoc.read_ps_product``, ``pcassoc.read_ps_table`` and
``pcassoc.read_gecoris_station`` lead there.
"""

from .footprints import read_footprints
from .lidar import lidar_crs, lidar_point_count, read_lidar
from .series_columns import SeriesColumns
from .tile_index import TileIndex, index_tiles

__all__ = ["SeriesColumns", "TileIndex", "index_tiles", "lidar_crs", "lidar_point_count",
           "read_footprints", "read_lidar"]
