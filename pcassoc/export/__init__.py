"""Outputs at the edge of the chain: every file pcassoc writes, written atomically."""

from .atomic import atomic_path, atomic_write_text
from .facets import (
    write_facet_points_ply,
    write_facets,
    write_facets_csv,
    write_facets_geojson,
)

__all__ = [
    "atomic_path",
    "atomic_write_text",
    "write_facet_points_ply",
    "write_facets",
    "write_facets_csv",
    "write_facets_geojson",
]
