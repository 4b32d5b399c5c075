"""pcassoc: which real-world object does each radar scatterer come from?

The public API is the names in ``__all__`` (docs/cli.md, "Python API"); the deeper
modules (``pcassoc.sar``, ``pcassoc.association``, …) are advanced and may change.  The
names are imported on first use (PEP 562): ``import pcassoc`` loads neither numba,
open3d, dask nor pyproj's transformations, and changes no global state of them.
"""

from __future__ import annotations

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

#: public name → the module it is imported from, in the order of the chain
_LAZY = {
    # data: frozen dataclasses of numpy columns (x, y, z on the last axis, metres)
    "Points": "pcassoc.types",
    "Facets": "pcassoc.types",
    "Scatterers": "pcassoc.types",
    "Candidates": "pcassoc.types",
    "Links": "pcassoc.types",
    # options, checked when made
    "FacetParams": "pcassoc.facets",
    "WallParams": "pcassoc.facets",
    "AssociationOptions": "pcassoc.workflow",
    # inputs: LiDAR, footprints, city models, scatterer tables and products
    "read_lidar": "pcassoc.io",
    "read_footprints": "pcassoc.io",
    "read_citymodel": "pcassoc.facets.citymodel",
    "read_ps_table": "pcassoc.sar.ps_table",
    "read_ps_product": "pcassoc.sar.ps_products",
    "read_gecoris_station": "pcassoc.sar.gecoris",
    # the radar side: products and the positioning of radar-coordinate tables
    "SarProduct": "pcassoc.sar.product",
    "GeolocationGrid": "pcassoc.sar.product",
    "open_product": "pcassoc.sar.products",
    "read_radar_ps": "pcassoc.io.radar_ps",
    "Corrections": "pcassoc.sar.positioning",
    "position_scatterers": "pcassoc.sar.position_table",
    # the LiDAR side
    "voxel_downsample": "pcassoc.facets",
    "extract_facets": "pcassoc.facets",
    # association, step by step and end to end
    "candidates_from": "pcassoc.association",
    "check_vertical": "pcassoc.association",
    "link": "pcassoc.association",
    "associate": "pcassoc.workflow",
    "associate_tiles": "pcassoc.tiling",
    # deformation per object
    "object_deformation": "pcassoc.deformation",
    # outputs
    "write_scatterers_csv": "pcassoc.export.scatterers",
    "write_facets": "pcassoc.export",
    "write_links": "pcassoc.export",
    "write_deformation": "pcassoc.export.deformation",
    # pictures and the 3-D page
    "Scene": "pcassoc.plot.scene",
    "write_plots": "pcassoc.plot.maps",
    "write_view": "pcassoc.plot.html",
}


def _version() -> str:
    # importlib.metadata adds tens of ms to every command's start-up: read when asked for
    from importlib import metadata

    try:
        return metadata.version("pcassoc")
    except metadata.PackageNotFoundError:  # running from a source tree without installing
        return "0+unknown"


def __getattr__(name: str):
    if name == "__version__":
        globals()[name] = value = _version()
        return value
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value  # once loaded, an ordinary attribute
        return value
    raise AttributeError(f"module 'pcassoc' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY) | {"__version__"})


__all__ = sorted(["ConfigError", "ConvergenceError", "CrsError", "InputError",
                  "LidarFileError", "PcassocError", "ProductError", "Surface", "__version__",
                  *_LAZY])
