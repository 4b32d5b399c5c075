"""ECEF (EPSG:4978) ↔ geodetic WGS84 (EPSG:4979), through the cached transformers."""

from __future__ import annotations

import numpy as np
import pyproj

from ..constants import ECEF_CRS, WGS84_3D_CRS
from .crs import transformer

__all__ = ["WGS84_A_M", "WGS84_B_M", "ecef_to_geodetic", "geodetic_to_ecef"]

#: WGS84 semi-major and semi-minor axes, metres.
WGS84_A_M = 6_378_137.0
WGS84_B_M = 6_356_752.314245179


def geodetic_to_ecef(lon_deg: np.ndarray, lat_deg: np.ndarray, height_m: np.ndarray) -> np.ndarray:
    """(N, 3) ECEF metres from longitude, latitude (degrees) and ellipsoidal height (m).

    Examples
    --------
    >>> geodetic_to_ecef(0.0, 0.0, 0.0).round(3).tolist()
    [[6378137.0, 0.0, 0.0]]
    """
    t = transformer(pyproj.CRS(WGS84_3D_CRS), pyproj.CRS(ECEF_CRS))
    x, y, z = t.transform(*np.broadcast_arrays(np.asarray(lon_deg, float),
                                               np.asarray(lat_deg, float),
                                               np.asarray(height_m, float)))
    return np.column_stack([np.ravel(x), np.ravel(y), np.ravel(z)])


def ecef_to_geodetic(xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Longitude, latitude (degrees) and ellipsoidal height (m) of (N, 3) ECEF points."""
    xyz = np.atleast_2d(np.asarray(xyz, dtype=np.float64))
    t = transformer(pyproj.CRS(ECEF_CRS), pyproj.CRS(WGS84_3D_CRS))
    lon, lat, h = t.transform(xyz[:, 0], xyz[:, 1], xyz[:, 2])
    return np.asarray(lon), np.asarray(lat), np.asarray(h)
