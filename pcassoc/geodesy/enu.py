"""Local east-north-up frames on the WGS84 ellipsoid."""

from __future__ import annotations

import numpy as np

__all__ = ["enu_rotation"]


def enu_rotation(lon_deg: np.ndarray, lat_deg: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations from ECEF to local east, north, up (rows e, n, u).

    ``R @ v_ecef`` gives a vector's (e, n, u) components at a point of geodetic longitude
    and latitude (degrees); ``R.T`` goes back.

    Examples
    --------
    >>> (enu_rotation(0.0, 0.0)[0].round(12) + 0.0).tolist()
    [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]
    """
    lon = np.radians(np.atleast_1d(np.asarray(lon_deg, dtype=np.float64)))
    lat = np.radians(np.atleast_1d(np.asarray(lat_deg, dtype=np.float64)))
    sl, cl, sp, cp = np.sin(lon), np.cos(lon), np.sin(lat), np.cos(lat)
    zero = np.zeros_like(lon)
    east = np.stack([-sl, cl, zero], axis=-1)
    north = np.stack([-sp * cl, -sp * sl, cp], axis=-1)
    up = np.stack([cp * cl, cp * sl, sp], axis=-1)
    return np.stack([east, north, up], axis=1)
