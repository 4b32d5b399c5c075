"""The LiDAR side: downsampling, building objects, planar facets, reconstructed facades."""

from .extract import extract_facets
from .options import FacetParams, WallParams
from .voxel import voxel_downsample

__all__ = ["FacetParams", "WallParams", "extract_facets", "voxel_downsample"]
