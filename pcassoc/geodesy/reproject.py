"""Reprojection of point clouds between CRSs (through the cached transformers)."""

from __future__ import annotations

import numpy as np
import pyproj

from ..types import Points
from .crs import crs_from_user_input, transformer

__all__ = ["reproject_points"]


def _has_vertical_axis(crs: pyproj.CRS) -> bool:
    return crs.is_compound or len(crs.axis_info) == 3


def _horizontal_unit_factor(crs: pyproj.CRS) -> float:
    horizontal = crs.sub_crs_list[0] if crs.is_compound else crs
    return float(horizontal.axis_info[0].unit_conversion_factor) if horizontal.axis_info else 1.0


def reproject_points(points: Points, target_crs: object) -> Points:
    """Transform a cloud to ``target_crs`` (anything pyproj accepts).

    With a vertical axis in both CRSs, heights are transformed by PROJ (a ballpark
    vertical operation is refused: :class:`~pcassoc.errors.CrsError`).  A 2-D source CRS
    (most LAS files) says nothing of heights; following the LAS convention, z is taken in
    the horizontal unit (feet stay feet) and is converted to the target's unit, datum
    unchanged.

    Parameters
    ----------
    points : Points
        Cloud with a CRS.
    target_crs : CRS-like

    Returns
    -------
    Points
        Same points, order and attributes, coordinates in ``target_crs``.

    Examples
    --------
    >>> moved = reproject_points(points, "EPSG:26910")  # doctest: +SKIP
    """
    if points.crs is None:
        raise ValueError("reproject_points: the points have no CRS")
    target = crs_from_user_input(target_crs, "target CRS")
    xyz = points.xyz
    if _has_vertical_axis(points.crs) and _has_vertical_axis(target):
        x, y, z = transformer(points.crs, target).transform(xyz[:, 0], xyz[:, 1], xyz[:, 2])
    else:
        source_2d = points.crs.sub_crs_list[0] if points.crs.is_compound else points.crs
        target_2d = target.sub_crs_list[0] if target.is_compound else target
        x, y = transformer(source_2d, target_2d).transform(xyz[:, 0], xyz[:, 1])
        z = xyz[:, 2] * (_horizontal_unit_factor(points.crs) / _horizontal_unit_factor(target))
    return Points(
        np.column_stack([x, y, z]).astype(np.float64),
        points.classification,
        points.sigma_m,
        points.tile,
        points.tiles,
        target,
    )
