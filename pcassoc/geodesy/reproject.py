"""Reprojection of point clouds between projected CRSs (through the cached transformers).

Heights need care, because most LAS files declare a 2-D CRS that says nothing about them:

==========================  ==========================  ==================================
source CRS                  target CRS                  heights
==========================  ==========================  ==================================
with a vertical part        with a vertical part        transformed by PROJ (datum and
                                                        unit); a ballpark route is refused
2-D                         2-D                         z is taken in the source's
                                                        horizontal unit (the LAS
                                                        convention: feet in a feet CRS)
                                                        and scaled to the target's
                                                        horizontal unit; datum unchanged
with a vertical part        2-D                         scaled from the source's vertical
                                                        unit to the target's horizontal
                                                        unit; the vertical datum is kept
                                                        (logged)
2-D                         with a vertical part        refused (:class:`CrsError`): the
                                                        heights' datum is unknown
==========================  ==========================  ==================================
"""

from __future__ import annotations

import logging

import numpy as np
import pyproj

from ..errors import CrsError
from ..types import Points
from .crs import (
    crs_from_user_input,
    horizontal_crs,
    horizontal_unit_m,
    require_projected,
    transformer,
    vertical_unit_m,
)

__all__ = ["reproject_points"]

log = logging.getLogger(__name__)


def reproject_points(points: Points, target_crs: object) -> Points:
    """Transform a point cloud to another projected CRS.

    Parameters
    ----------
    points : Points
        Cloud with a ``crs``; ``xyz`` (N, 3) in that CRS's units.
    target_crs : CRS-like
        Anything pyproj accepts (``"EPSG:26910"``, WKT, ``pyproj.CRS``); must be
        projected.

    Returns
    -------
    Points
        The same points in the same order with the same attributes (``sigma_m`` stays
        in metres), ``xyz`` (N, 3) float64 in ``target_crs`` and its units, ``crs`` the
        target.  The input is returned unchanged when the CRSs are equal.

    Notes
    -----
    Heights follow the rules in the module table.  In short: with vertical CRSs on both
    sides PROJ transforms them; for a 2-D source (most LAS files) z is assumed to be in
    the source's horizontal unit and is only rescaled, e.g. feet to metres, when
    reprojecting EPSG:2992 (international foot) to EPSG:26910 (metre).

    Raises
    ------
    CrsError
        The points have no CRS; the target is not a projected CRS; PROJ has only a
        ballpark transformation offline (e.g. a datum change whose grid is missing); a
        2-D source would need heights in a target vertical datum; or coordinates fall
        where the transformation is undefined.

    Examples
    --------
    >>> import numpy as np
    >>> feet = Points(np.array([[637012.24, 849028.31, 100.0]]), np.array([2], np.uint8),
    ...               np.array([0.1]), np.array([0], np.int32), ("simple.las",),
    ...               pyproj.CRS("EPSG:2992"))  # Oregon GIC Lambert, international feet
    >>> metres = reproject_points(feet, "EPSG:26910")
    >>> metres.xyz.round(3).tolist()  # UTM 10N, metres; z: 100 ft -> 30.48 m
    [[494428.615, 4877455.589, 30.48]]
    """
    source = points.crs
    if source is None:
        raise CrsError("reproject_points: the points have no CRS; read them with a CRS")
    target = crs_from_user_input(target_crs, "target CRS")
    require_projected(target, "target CRS")
    if source.equals(target):
        return points
    xyz = points.xyz
    source_v, target_v = vertical_unit_m(source), vertical_unit_m(target)
    if source_v is not None and target_v is not None:
        x, y, z = transformer(source, target).transform(xyz[:, 0], xyz[:, 1], xyz[:, 2])
    elif source_v is None and target_v is not None:
        raise CrsError(
            f"cannot give heights in {target.name!r}: the points' CRS {source.name!r} has no "
            "vertical part, so their height datum is unknown; read them with a compound "
            "CRS (e.g. crs='EPSG:2992+6360') or reproject to a 2-D CRS"
        )
    else:
        x, y = transformer(horizontal_crs(source), target).transform(xyz[:, 0], xyz[:, 1])
        z_unit_m = horizontal_unit_m(source) if source_v is None else source_v
        z = xyz[:, 2] * (z_unit_m / horizontal_unit_m(target))
        if source_v is not None:
            log.info("heights keep the vertical datum of %r (rescaled to the unit of %r)",
                     source.sub_crs_list[1].name if source.is_compound else source.name,
                     target.name)
    moved = np.column_stack([x, y, z]).astype(np.float64, copy=False)
    if not np.isfinite(moved).all():
        bad = int((~np.isfinite(moved).all(axis=1)).sum())
        raise CrsError(
            f"{bad} of {len(moved)} points cannot be transformed from {source.name!r} to "
            f"{target.name!r} (outside the area where the transformation is defined)"
        )
    return Points(moved, points.classification, points.sigma_m, points.tile, points.tiles,
                  target)
