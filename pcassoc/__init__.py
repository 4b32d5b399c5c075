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
from .export import write_facets, write_links
from .facets import FacetParams, WallParams, extract_facets, voxel_downsample
from .io import read_gecoris_station, read_lidar, read_ps_product, read_ps_table
from .sar.product import GeolocationGrid, SarProduct
from .sar.products import open_product
from .types import Candidates, Facets, Links, Points, Scatterers

# The association imports numba (≈ 0.5 s): loaded on first use, not with every command.
_LAZY = {"link": "pcassoc.association", "candidates_from": "pcassoc.association",
         "associate": "pcassoc.workflow", "AssociationOptions": "pcassoc.workflow"}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'pcassoc' has no attribute {name!r}")

try:
    __version__ = _metadata.version("pcassoc")
except _metadata.PackageNotFoundError:  # running from a source tree without installing
    __version__ = "0+unknown"

__all__ = [
    "AssociationOptions",
    "Candidates",
    "ConfigError",
    "ConvergenceError",
    "CrsError",
    "FacetParams",
    "Facets",
    "GeolocationGrid",
    "InputError",
    "LidarFileError",
    "Links",
    "PcassocError",
    "Points",
    "ProductError",
    "SarProduct",
    "Scatterers",
    "Surface",
    "WallParams",
    "__version__",
    "associate",
    "candidates_from",
    "extract_facets",
    "link",
    "open_product",
    "read_gecoris_station",
    "read_lidar",
    "read_ps_product",
    "read_ps_table",
    "voxel_downsample",
    "write_facets",
    "write_links",
]
