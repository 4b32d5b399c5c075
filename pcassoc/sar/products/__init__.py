"""Product adapters: one reader per SAR product format, each filling a ``SarProduct``."""

from __future__ import annotations

import os
import zipfile
from pathlib import Path

from ...errors import ProductError
from ..product import SarProduct
from .doris import read_doris
from .envisat import read_envisat
from .sentinel1 import read_eof_orbit, read_sentinel1
from .toml_product import read_toml_product

__all__ = [
    "open_product",
    "read_doris",
    "read_envisat",
    "read_eof_orbit",
    "read_sentinel1",
    "read_toml_product",
]


def open_product(path: str | os.PathLike[str], orbit_file: str | os.PathLike[str] | None = None
                 ) -> SarProduct:
    """Read any supported product, recognised by its content.

    ENVISAT/ERS ``.N1``/``.E1``/``.E2`` (Envisat format), a Sentinel-1 annotation XML, SAFE
    folder or SAFE zip (``orbit_file``: an optional ``.EOF``), a DORIS ``.res`` file, or a
    TOML product description (``.toml``, see :mod:`.toml_product`).

    Raises
    ------
    ProductError
        For a missing file or one that is none of these formats.

    Examples
    --------
    >>> product = open_product("samples/asar_delft/products/asar_20070221.toml")
    >>> product.sensor, str(product.first_line_time), product.look_side
    ('ENVISAT-ASAR', '2007-02-21T10:00:30.922380535', 'right')
    >>> open_product("no/such/file.N1")
    Traceback (most recent call last):
        ...
    pcassoc.errors.ProductError: no/such/file.N1: no such file or folder
    """
    path = Path(path)
    if not path.exists():
        raise ProductError(f"{path}: no such file or folder")
    if path.suffix.lower() == ".toml":
        return read_toml_product(path)
    if path.is_dir() or zipfile.is_zipfile(path) or path.suffix.lower() == ".xml":
        return read_sentinel1(path, orbit_file)
    with open(path, "rb") as handle:
        head = handle.read(4096)
    if head.startswith(b"PRODUCT="):
        return read_envisat(path)
    if head.lstrip().startswith(b"<?xml") or head.lstrip().startswith(b"<product"):
        return read_sentinel1(path, orbit_file)
    if b"Start_readfiles" in head or b"MASTER RESULTFILE" in head.upper() or b"*_Start_" in head:
        return read_doris(path)
    raise ProductError(
        f"{path}: not a SAR product pcassoc reads (expected an ENVISAT/ERS .N1/.E1, a "
        "Sentinel-1 annotation XML / SAFE folder / zip, or a DORIS .res file)"
    )
