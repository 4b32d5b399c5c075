"""LAZ tiles written in the tests (laspy, LAS 1.4 point format 6, millimetre scale)."""

from __future__ import annotations

from pathlib import Path

import laspy
import numpy as np
import pyproj


def write_laz(path: Path, xyz: np.ndarray, classes: np.ndarray, crs: str = "EPSG:7415") -> Path:
    """Write points ``xyz`` (N, 3) with ASPRS ``classes`` (N,) and ``crs`` to ``path``."""
    header = laspy.LasHeader(point_format=6, version="1.4")
    header.scales = np.array([0.001, 0.001, 0.001])
    header.offsets = np.floor(xyz.min(axis=0))
    header.add_crs(pyproj.CRS(crs))
    las = laspy.LasData(header)
    las.x, las.y, las.z = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    las.classification = np.asarray(classes).astype(np.uint8)
    las.write(path)
    return path
