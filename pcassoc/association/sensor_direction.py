"""The sensor's direction: each scatterer's line of sight, and its grouping by track.

Lines of sight are unit vectors sensor → target in the local (east, north, up) axes of the
CRS, as ``Scatterers.look``; the visibility tests (:mod:`.visibility`) take the opposite,
target → sensor, one direction per track (:func:`to_sensor` checks it).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from ..sar.covariance import jacobian_from_angles
from ..types import Scatterers

__all__ = ["line_of_sight", "los_groups", "to_sensor"]


def line_of_sight(scatterers: Scatterers, incidence_deg: float | np.ndarray | None = None,
                  heading_deg: float | np.ndarray | None = None,
                  look_side: str = "right") -> np.ndarray:
    """(N, 3) unit vectors sensor → target in the local (east, north, up) axes of the CRS.

    ``Scatterers.look`` when the table has it (readers fill it from the product or the
    incidence/heading columns, with the row's look side); otherwise the range column of
    :func:`~pcassoc.sar.covariance.jacobian_from_angles` of the given angles (one value for
    the whole table, or one per scatterer).

    Parameters
    ----------
    scatterers : Scatterers
    incidence_deg, heading_deg : float or (N,) array, optional
        Local incidence and heading (clockwise from north), degrees; used only when
        ``scatterers.look`` is None.
    look_side : {"right", "left"}

    Examples
    --------
    >>> s = Scatterers(("a",), np.zeros((1, 3)), np.eye(3)[None])
    >>> line_of_sight(s, 24.2, 196.2).round(3).tolist()
    [[-0.394, 0.114, -0.912]]
    """
    n = len(scatterers)
    if scatterers.look is not None:
        look = np.asarray(scatterers.look, dtype=np.float64)
        norm = np.linalg.norm(look, axis=1)
        bad = ~(np.isfinite(norm) & (np.abs(norm - 1.0) < 1e-6))
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            raise InputError(f"{scatterers.source}: scatterer {scatterers.ids[row]!r} has a "
                             f"line of sight that is not a finite unit vector ({look[row]})")
        return look / norm[:, None]
    if incidence_deg is None or heading_deg is None:
        raise InputError(f"{scatterers.source}: visibility needs the line of sight: a "
                         "product with look vectors or incidence_deg/heading_deg columns, "
                         "or one incidence_deg and heading_deg for the table")
    incidence = np.broadcast_to(np.asarray(incidence_deg, dtype=np.float64), (n,))
    heading = np.broadcast_to(np.asarray(heading_deg, dtype=np.float64), (n,))
    bad = ~(np.isfinite(incidence) & (incidence > 0) & (incidence < 90) & np.isfinite(heading))
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise InputError(f"{scatterers.source}: scatterer {scatterers.ids[row]!r}: expected "
                         f"an incidence in (0°, 90°) and a finite heading, got "
                         f"{incidence[row]}° and {heading[row]}°")
    if n == 0:
        return np.zeros((0, 3))
    return jacobian_from_angles(heading, incidence, look_side)[:, :, 0].copy()


def los_groups(los: np.ndarray, tolerance_deg: float = 0.5
               ) -> list[tuple[np.ndarray, np.ndarray]]:
    """Scatterers grouped by nearly equal line of sight (one track → one group).

    Greedy and deterministic: the first scatterer (in input order) not yet grouped leads a
    group of every ungrouped scatterer within ``tolerance_deg`` of it, so a group spans at
    most twice the tolerance.

    Parameters
    ----------
    los : (N, 3) float64
        Unit lines of sight (:func:`line_of_sight`).
    tolerance_deg : float
        Largest angle between a member and its group's first member, degrees.

    Returns
    -------
    list of (rows, unit)
        ``rows`` (K,) int64 indices in increasing order; ``unit`` (3,) the normalised mean
        line of sight of the group (sensor → target).  Groups in order of their first row.

    Examples
    --------
    >>> los = np.array([[0, 0.4, -0.9165], [0, 0.6, -0.8], [0, 0.4001, -0.9165]])
    >>> [rows.tolist() for rows, _ in los_groups(los)]
    [[0, 2], [1]]
    """
    los = np.asarray(los, dtype=np.float64)
    if los.ndim != 2 or los.shape[1] != 3:
        raise InputError(f"los: expected an (N, 3) array of unit vectors, got shape {los.shape}")
    if not (np.isfinite(tolerance_deg) and 0 <= tolerance_deg < 90):
        raise InputError(f"tolerance_deg: expected an angle in [0°, 90°), got {tolerance_deg}")
    # unique directions first: a table with one geometry is one vector, whatever its size
    unique, inverse = np.unique(los, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    first_row = np.full(len(unique), len(los), dtype=np.int64)
    np.minimum.at(first_row, inverse, np.arange(len(los)))
    order = np.argsort(first_row, kind="stable")  # leaders in input order
    cos_tol = math.cos(math.radians(tolerance_deg))
    group_of = np.full(len(unique), -1, dtype=np.int64)
    leaders = []
    for u in order:
        if group_of[u] >= 0:
            continue
        free = group_of < 0
        near = free & (unique @ unique[u] >= cos_tol - 1e-15)
        group_of[near] = len(leaders)
        leaders.append(u)
    row_group = group_of[inverse]
    groups = []
    for g in range(len(leaders)):
        rows = np.flatnonzero(row_group == g)
        mean = los[rows].sum(axis=0)
        groups.append((rows, mean / np.linalg.norm(mean)))
    return groups


def to_sensor(u_to_sensor: np.ndarray) -> np.ndarray:
    """The (3,) unit direction target → sensor from ``u_to_sensor`` (any length); refuses
    one that is not finite, not (3,), zero, or not above the horizon."""
    u = np.asarray(u_to_sensor, dtype=np.float64).reshape(-1)
    if u.shape != (3,) or not np.isfinite(u).all() or np.linalg.norm(u) == 0:
        raise InputError(f"u_to_sensor: expected one finite (3,) direction target → sensor, "
                         f"got {np.asarray(u_to_sensor).tolist()}")
    u = u / np.linalg.norm(u)
    if u[2] <= 0:
        raise InputError(f"u_to_sensor: the sensor must be above the horizon (an upward "
                         f"direction, target → sensor; minus the line of sight), got "
                         f"{u.round(6).tolist()}")
    return u
