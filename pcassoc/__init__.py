"""pcassoc: which real-world object does each radar scatterer come from?"""

from __future__ import annotations

from importlib import metadata as _metadata

from .constants import Surface
from .errors import (
    ConfigError,
    ConvergenceError,
    CrsError,
    InputError,
    LidarFileError,
    PcassocError,
    ProductError,
)
from .export import write_facets
from .facets import FacetParams, WallParams, extract_facets, voxel_downsample
from .io import read_lidar
from .sar.product import GeolocationGrid, SarProduct
from .sar.products import open_product
from .types import Facets, Points

try:
    __version__ = _metadata.version("pcassoc")
except _metadata.PackageNotFoundError:  # running from a source tree without installing
    __version__ = "0+unknown"

__all__ = [
    "ConfigError",
    "ConvergenceError",
    "CrsError",
    "FacetParams",
    "Facets",
    "GeolocationGrid",
    "InputError",
    "LidarFileError",
    "PcassocError",
    "Points",
    "ProductError",
    "SarProduct",
    "Surface",
    "WallParams",
    "__version__",
    "extract_facets",
    "open_product",
    "read_lidar",
    "voxel_downsample",
    "write_facets",
]
