"""pcassoc: which real-world object does each radar scatterer come from?

The names below are imported on first use (PEP 562): ``import pcassoc`` loads neither
numba, open3d nor pyproj's transformations, and changes no global state of them.
"""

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

#: public name → the module that defines it
_LAZY = {
    "AssociationOptions": "pcassoc.workflow",
    "Candidates": "pcassoc.types",
    "FacetParams": "pcassoc.facets",
    "Facets": "pcassoc.types",
    "GeolocationGrid": "pcassoc.sar.product",
    "Links": "pcassoc.types",
    "Points": "pcassoc.types",
    "SarProduct": "pcassoc.sar.product",
    "Scatterers": "pcassoc.types",
    "WallParams": "pcassoc.facets",
    "associate": "pcassoc.workflow",
    "candidates_from": "pcassoc.association",
    "extract_facets": "pcassoc.facets",
    "link": "pcassoc.association",
    "open_product": "pcassoc.sar.products",
    "read_gecoris_station": "pcassoc.sar.gecoris",
    "read_lidar": "pcassoc.io",
    "read_ps_product": "pcassoc.sar.ps_products",
    "read_ps_table": "pcassoc.sar.ps_table",
    "voxel_downsample": "pcassoc.facets",
    "write_facets": "pcassoc.export",
    "write_links": "pcassoc.export",
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value  # once loaded, an ordinary attribute
        return value
    raise AttributeError(f"module 'pcassoc' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


try:
    __version__ = _metadata.version("pcassoc")
except _metadata.PackageNotFoundError:  # running from a source tree without installing
    __version__ = "0+unknown"

__all__ = sorted(["ConfigError", "ConvergenceError", "CrsError", "InputError",
                  "LidarFileError", "PcassocError", "ProductError", "Surface", "__version__",
                  *_LAZY])
