"""Whether any scatterer can reach the targets at all, checked from extents before work.

A PS table in the wrong CRS (lon/lat read as metres, RD for UTM) lands kilometres from the
tiles: every scatterer ends ``outside_candidate_extent`` after minutes of reading and
segmenting.  The tiles' headers and the table give the answer first: when no scatterer's
gate reaches the plan-view extent of the targets, the run is refused, and the message
gives the distance and both extents so the user sees which side is off.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .link import gate_chi2

__all__ = ["CANDIDATE_MARGIN_M", "check_scatterers_reach", "check_targets_reach"]

#: Added to each scatterer's reach: the candidates' own spread (LiDAR sigma, the walls'
#: sample spacing) and headers rounded outwards, generously.
CANDIDATE_MARGIN_M = 10.0


def check_scatterers_reach(xyz: np.ndarray, cov: np.ndarray, gate_probability: float,
                           extent: tuple[float, float, float, float], *, source: str,
                           targets: str, crs_name: str) -> None:
    """Refuse scatterers none of which can reach the targets' plan-view ``extent``.

    Parameters
    ----------
    xyz, cov : (N, 3), (N, 3, 3)
        Positions (metres) and covariances (m²) in the targets' CRS.
    gate_probability : float
        The link's gate; a scatterer reaches ``sqrt(chi2 · trace(cov))`` (an upper bound
        of its gate's largest half-axis) plus :data:`CANDIDATE_MARGIN_M`.
    extent : (xmin, ymin, xmax, ymax)
        The targets' plan-view extent, metres.
    source, targets, crs_name : str
        The table, what the targets are ("LiDAR tiles"), the CRS: for the message.

    Examples
    --------
    >>> cov = np.eye(3)[None] * 4.0
    >>> check_scatterers_reach(np.array([[5.0, 5.0, 0.0]]), cov, 0.999, (0, 0, 10, 10),
    ...                        source="ps.csv", targets="LiDAR tiles", crs_name="RD")
    >>> check_scatterers_reach(np.array([[5.0, 5005.0, 0.0]]), cov, 0.999, (0, 0, 10, 10),
    ...                        source="ps.csv", targets="LiDAR tiles", crs_name="RD")
    Traceback (most recent call last):
    ...
    pcassoc.errors.InputError: ps.csv: no scatterer reaches the LiDAR tiles: the nearest lies 4,995 m from their extent (x 0.0 … 10.0, y 0.0 … 10.0 in RD), the scatterers span x 5.0 … 5.0, y 5005.0 … 5005.0; are they in another CRS (--ps-crs)?
    """
    xyz = np.asarray(xyz, dtype=np.float64)
    finite = np.isfinite(xyz[:, :2]).all(axis=1) if len(xyz) else np.zeros(0, bool)
    if not finite.any():
        return
    xy, cov = xyz[finite, :2], np.asarray(cov, dtype=np.float64)[finite]
    xmin, ymin, xmax, ymax = (float(v) for v in extent)
    dx = np.maximum(np.maximum(xmin - xy[:, 0], xy[:, 0] - xmax), 0.0)
    dy = np.maximum(np.maximum(ymin - xy[:, 1], xy[:, 1] - ymax), 0.0)
    distance = np.hypot(dx, dy)
    trace = np.maximum(np.trace(cov, axis1=1, axis2=2), 0.0)
    reach = np.sqrt(gate_chi2(gate_probability) * trace) + CANDIDATE_MARGIN_M
    if (distance <= reach).any():
        return
    low, high = xy.min(axis=0), xy.max(axis=0)
    raise InputError(
        f"{source}: no scatterer reaches the {targets}: the nearest lies "
        f"{distance.min():,.0f} m from their extent (x {xmin:.1f} … {xmax:.1f}, y "
        f"{ymin:.1f} … {ymax:.1f} in {crs_name}), the scatterers span x {low[0]:.1f} … "
        f"{high[0]:.1f}, y {low[1]:.1f} … {high[1]:.1f}; are they in another CRS "
        "(--ps-crs)?")


def check_targets_reach(scatterers, gate_probability: float, lidar_extent=None,
                        model_xyz: np.ndarray | None = None, crs_name: str = "") -> None:
    """:func:`check_scatterers_reach` for a run's ``scatterers`` (:class:`Scatterers` in
    the targets' CRS) against the union of the tiles' ``lidar_extent`` (xmin, ymin, xmax,
    ymax, or None) and the city model's points ``model_xyz`` (P, 3) (or None)."""
    extents, names = [], []
    if lidar_extent is not None:
        extents.append(np.asarray(lidar_extent, dtype=np.float64))
        names.append("LiDAR tiles")
    if model_xyz is not None and len(model_xyz):
        xy = np.asarray(model_xyz, dtype=np.float64)[:, :2]
        extents.append(np.concatenate([np.nanmin(xy, axis=0), np.nanmax(xy, axis=0)]))
        names.append("city model")
    if not extents:
        return
    stacked = np.array(extents)
    extent = (*stacked[:, :2].min(axis=0), *stacked[:, 2:].max(axis=0))
    check_scatterers_reach(scatterers.xyz, scatterers.cov, gate_probability, extent,
                           source=scatterers.source, targets=" and ".join(names),
                           crs_name=crs_name)
