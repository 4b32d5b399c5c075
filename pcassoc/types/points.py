"""LiDAR points: :class:`Points`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyproj

from ..errors import InputError
from .validation import check_shape

__all__ = ["Points"]


@dataclass(frozen=True)
class Points:
    """A LiDAR point cloud in one projected CRS.

    Attributes
    ----------
    xyz : (N, 3) float64
        Coordinates in ``crs`` and its units (x east, y north, z height); metres for
        everything downstream of reading.
    classification : (N,) uint8
        ASPRS class codes (2 ground, 6 building, ...).
    sigma_m : (N,) float64
        Isotropic 1-sigma precision of each point, metres.
    tile : (N,) int32
        Index into ``tiles`` of the file each point came from.
    tiles : tuple of str
        Source file paths.
    crs : pyproj.CRS or None
        Horizontal + vertical CRS of ``xyz``.

    :func:`pcassoc.read_lidar` returns points in global 16 m block order (file order inside
    a block) unless asked for ``spatial_sort=False``.

    Examples
    --------
    >>> points = Points(np.array([[85000.0, 446000.0, 1.2], [85001.0, 446000.5, 9.6]]),
    ...                 np.array([2, 6], np.uint8), np.full(2, 0.1), np.zeros(2, np.int32),
    ...                 crs=pyproj.CRS("EPSG:7415"))
    >>> len(points), points.subset(points.classification == 6).xyz.tolist()
    (2, [[85001.0, 446000.5, 9.6]])
    """

    xyz: np.ndarray
    classification: np.ndarray
    sigma_m: np.ndarray
    tile: np.ndarray
    tiles: tuple[str, ...] = ()
    crs: pyproj.CRS | None = None

    def __post_init__(self) -> None:
        check_shape("Points.xyz", self.xyz, (None, 3))
        n = len(self.xyz)
        for name in ("classification", "sigma_m", "tile"):
            check_shape(f"Points.{name}", getattr(self, name), (n,))
        if self.xyz.dtype != np.float64:
            raise InputError(f"Points.xyz: expected float64, got {self.xyz.dtype}")
        if self.classification.dtype != np.uint8:
            raise InputError(
                f"Points.classification: expected uint8 class codes, got {self.classification.dtype}"
            )
        if n and not np.isfinite(self.xyz).all():
            bad = int(np.flatnonzero(~np.isfinite(self.xyz).all(axis=1))[0])
            raise InputError(f"Points.xyz: point {bad} has a NaN or infinite coordinate")
        if n and not np.all(np.isfinite(self.sigma_m) & (self.sigma_m > 0)):
            raise InputError("Points.sigma_m: every precision must be > 0 m")

    def __len__(self) -> int:
        return len(self.xyz)

    def subset(self, selection: np.ndarray) -> "Points":
        """Points selected by a boolean mask or an index array (order kept)."""
        return Points(
            self.xyz[selection],
            self.classification[selection],
            self.sigma_m[selection],
            self.tile[selection],
            self.tiles,
            self.crs,
        )
