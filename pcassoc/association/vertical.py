"""Do the scatterers' heights fit the LiDAR?  A check for the classic vertical-datum error.

A PS product in ellipsoidal heights read as if they were NAP or EGM heights (or the other
way round) lands tens of metres above or below the city: the geoid is ≈ 43 m above the
GRS80 / WGS84 ellipsoid in the Netherlands (≈ 40–50 m over Europe).  Nothing links then,
or worse, scatterers link to the wrong roofs.  This check compares each scatterer's
height with the LiDAR surface around it in plan — the lowest and the highest LiDAR z
within ``radius_m`` (a square of side 2 · ``radius_m`` of grid cells) — and refuses a
table whose median scatterer lies more than ``tolerance_m`` above the local top or below
the local bottom.  The tolerance is at least three times the scatterers' median vertical
1-σ, so wide modelled ellipsoids are not refused for their width.

Only scatterers with LiDAR around them count; with none, nothing is decided (another
check reports scatterers outside the LiDAR extent).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from .._numba import numba
from ..errors import InputError
from ..extent import column_max, column_min
from ..sorting import run_starts, stable_order
from ..types import Points, Scatterers

__all__ = ["VerticalCheck", "check_vertical", "vertical_offsets"]

log = logging.getLogger(__name__)

#: the geoid above the ellipsoid in the Netherlands, m (for the message)
_NL_GEOID_M = 43.0


@dataclass(frozen=True)
class VerticalCheck:
    """Heights of scatterers against the LiDAR surface around them.

    Attributes
    ----------
    n_compared : int
        Scatterers with LiDAR points within the radius.
    n_scatterers : int
    median_above_top_m : float
        Median of (scatterer z − highest LiDAR z around it), m; NaN when none compared.
    median_above_bottom_m : float
        Median of (scatterer z − lowest LiDAR z around it), m.
    share_above_top, share_below_bottom : float
        Shares of the compared scatterers more than the tolerance above the top or below
        the bottom.
    tolerance_m : float
        The tolerance used, m.
    radius_m : float
    """

    n_compared: int
    n_scatterers: int
    median_above_top_m: float
    median_above_bottom_m: float
    share_above_top: float
    share_below_bottom: float
    tolerance_m: float
    radius_m: float
    #: what the heights were compared with, for the messages ('LiDAR', 'city-model')
    surface_name: str = "LiDAR"

    @property
    def plausible(self) -> bool:
        """False when the median scatterer is above the top or below the bottom by more
        than the tolerance (True when nothing could be compared)."""
        if self.n_compared == 0:
            return True
        return (self.median_above_top_m <= self.tolerance_m
                and self.median_above_bottom_m >= -self.tolerance_m)

    def summary(self) -> str:
        """One line for the run's report."""
        if self.n_compared == 0:
            return (f"vertical check: no scatterer has {self.surface_name} points within "
                    f"{self.radius_m:g} m; "
                    "not checked")
        return (f"vertical check: {self.n_compared} of {self.n_scatterers} scatterers "
                f"compared within {self.radius_m:g} m: median {self.median_above_top_m:+.1f} m "
                f"above the local {self.surface_name} top, {self.median_above_bottom_m:+.1f} m "
                "above the "
                f"local bottom ({100 * self.share_above_top:.0f} % above the top and "
                f"{100 * self.share_below_bottom:.0f} % below the bottom by more than "
                f"{self.tolerance_m:.1f} m)")


#: Most cells of the dense table of :func:`_cell_extremes` (beyond: a sort of the keys)
_MAX_DENSE_CELLS = 1 << 24


def _cell_extremes(xyz: np.ndarray, origin: np.ndarray, radius_m: float, span: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The occupied cells (keys ``(ix + 1) · span₁ + iy + 1`` of the cells of ``radius_m``
    from ``origin`` (2,)) of the (N, 3) points ``xyz`` in increasing order, and the
    highest and lowest height in each (NaN if one is NaN)."""
    xyz = np.ascontiguousarray(xyz, dtype=np.float64)
    n_cells = int(span[0]) * int(span[1])
    if n_cells <= _MAX_DENSE_CELLS:  # a tile: one compiled pass over a table of cells
        count, top, bottom = _dense_extremes(xyz, origin, float(radius_m), int(span[1]),
                                             n_cells)
        occupied = np.flatnonzero(count)
        return occupied, top[occupied], bottom[occupied]
    keys = _cell_keys(xyz, origin, float(radius_m), int(span[1]))
    order, sorted_keys = stable_order(keys)  # a regional extent: sorted
    starts = run_starts(sorted_keys)[:-1]
    z_sorted = xyz[order, 2]
    return (sorted_keys[starts], np.maximum.reduceat(z_sorted, starts),
            np.minimum.reduceat(z_sorted, starts))


@numba.njit(cache=True, nogil=True, inline="always")
def _key_of(x, y, origin, radius_m, span_y):
    return ((np.int64(math.floor((x - origin[0]) / radius_m)) + 1) * span_y
            + np.int64(math.floor((y - origin[1]) / radius_m)) + 1)


@numba.njit(cache=True, nogil=True, parallel=True)
def _cell_keys(xyz, origin, radius_m, span_y):
    keys = np.empty(len(xyz), dtype=np.int64)
    for i in numba.prange(len(xyz)):
        keys[i] = _key_of(xyz[i, 0], xyz[i, 1], origin, radius_m, span_y)
    return keys


@numba.njit(cache=True, nogil=True)
def _dense_extremes(xyz, origin, radius_m, span_y, n_cells):
    count = np.zeros(n_cells, dtype=np.int64)
    top = np.full(n_cells, -np.inf)
    bottom = np.full(n_cells, np.inf)
    for i in range(len(xyz)):
        k = _key_of(xyz[i, 0], xyz[i, 1], origin, radius_m, span_y)
        height = xyz[i, 2]
        count[k] += 1
        if height > top[k] or height != height:  # NaN kept, as np.maximum keeps it
            top[k] = height
        if height < bottom[k] or height != height:
            bottom[k] = height
    return count, top, bottom


def vertical_offsets(scatterers: Scatterers, points: Points, radius_m: float = 10.0
                     ) -> tuple[np.ndarray, np.ndarray]:
    """(N,) z − local LiDAR top and (N,) z − local LiDAR bottom, m (NaN without LiDAR).

    "Local" is the grid cells of size ``radius_m`` around the scatterer's cell (3 × 3), so
    every LiDAR point within ``radius_m`` in plan counts, and some up to 2√2 · radius_m.
    Both inputs in one projected CRS.

    Examples
    --------
    >>> ground = Points(np.array([[0.0, 0, 1], [5, 5, 2], [100, 100, 0]]),
    ...                 np.zeros(3, np.uint8), np.full(3, 0.1), np.zeros(3, np.int32), ())
    >>> ps = Scatterers(("A", "B"), np.array([[1.0, 1, 44], [300, 300, 0]]),
    ...                 np.tile(np.eye(3), (2, 1, 1)))
    >>> [v.round(1).tolist() for v in vertical_offsets(ps, ground)]
    [[42.0, nan], [43.0, nan]]
    """
    if not (np.isfinite(radius_m) and radius_m > 0):
        raise InputError(f"vertical check radius: expected a length > 0 m, got {radius_m!r}")
    n = len(scatterers)
    above_top = np.full(n, np.nan)
    above_bottom = np.full(n, np.nan)
    if n == 0 or len(points) == 0:
        return above_top, above_bottom
    xyz = points.xyz
    origin = column_min(xyz[:, :2])
    # the floor is monotonic: the highest cell is the highest point's; a margin of one
    # cell on each side
    span = np.floor((column_max(xyz[:, :2]) - origin) / radius_m).astype(np.int64) + 3
    unique_keys, top, bottom = _cell_extremes(xyz, origin, radius_m, span)
    ps_cells = np.floor((scatterers.xyz[:, :2] - origin) / radius_m).astype(np.int64) + 1
    local_top = np.full(n, -np.inf)
    local_bottom = np.full(n, np.inf)
    # a scatterer in the margin still sees the points of the cells next to it
    inside = ((ps_cells >= 0) & (ps_cells <= span - 1)).all(axis=1)
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            key = (ps_cells[:, 0] + dx) * span[1] + (ps_cells[:, 1] + dy)
            at = np.searchsorted(unique_keys, key)
            at = np.minimum(at, len(unique_keys) - 1)
            hit = inside & (unique_keys[at] == key)
            local_top[hit] = np.maximum(local_top[hit], top[at[hit]])
            local_bottom[hit] = np.minimum(local_bottom[hit], bottom[at[hit]])
    found = np.isfinite(local_top)
    z = scatterers.xyz[:, 2]
    above_top[found] = z[found] - local_top[found]
    above_bottom[found] = z[found] - local_bottom[found]
    return above_top, above_bottom


def check_vertical(scatterers: Scatterers, points: Points, *, radius_m: float = 10.0,
                   tolerance_m: float = 10.0, refuse: bool = True,
                   surface_name: str = "LiDAR") -> VerticalCheck:
    """Compare scatterer heights with the LiDAR around them; refuse an implausible table.

    Parameters
    ----------
    scatterers : Scatterers
        In the CRS of ``points`` (heights in its vertical datum).
    points : Points
        The LiDAR (before or after downsampling).
    radius_m : float
        Plan distance within which LiDAR points describe a scatterer's surroundings, m.
    tolerance_m : float
        Smallest accepted offset of the median scatterer above the local top or below
        the local bottom, m; raised to three times the median vertical 1-σ.
    refuse : bool
        Raise on an implausible table (else only log a warning).
    surface_name : str
        What ``points`` are, for the messages (``"city-model"`` for a model's sampled
        surface points).

    Returns
    -------
    VerticalCheck
        The offset statistics (``summary()`` gives the report line).

    Raises
    ------
    InputError
        One line naming the offset, the likely cause and the fix.

    Examples
    --------
    >>> xyz = np.array([[0.0, 0, 0.1], [1, 0, 0.1], [0, 1, 0.1], [5, 5, 6.0]])
    >>> points = Points(xyz, np.array([2, 2, 2, 6], np.uint8), np.full(4, 0.1),
    ...                 np.zeros(4, np.int32))
    >>> cov = np.stack([np.diag([1.0, 0.25, 0.5])] * 2)
    >>> ps = Scatterers(("PS1", "PS2"), np.array([[0.2, 0.1, 0.4], [5.3, 5.2, 6.5]]), cov)
    >>> check_vertical(ps, points).plausible
    True
    >>> high = Scatterers(ps.ids, ps.xyz + [0, 0, 45.0], cov, source="ps.csv")  # ellipsoidal
    >>> check_vertical(high, points)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
        ...
    pcassoc.errors.InputError: ps.csv: implausible scatterer heights: ... 42.5 m above ... LiDAR ...
    """
    if not (np.isfinite(tolerance_m) and tolerance_m > 0):
        raise InputError(f"vertical check tolerance: expected a length > 0 m, got "
                         f"{tolerance_m!r}")
    if scatterers.crs is not None and points.crs is not None \
            and not scatterers.crs.equals(points.crs):
        raise InputError(f"{scatterers.source}: the vertical check needs the scatterers in "
                         f"the {surface_name}'s CRS {points.crs.name!r}, got "
                         f"{scatterers.crs.name!r}")
    above_top, above_bottom = vertical_offsets(scatterers, points, radius_m)
    found = np.isfinite(above_top)
    sigma_up_m = np.sqrt(np.maximum(scatterers.cov[:, 2, 2], 0.0))
    tolerance = float(max(tolerance_m, 3.0 * np.median(sigma_up_m))) if len(sigma_up_m) \
        else float(tolerance_m)
    n = int(found.sum())
    result = VerticalCheck(
        n_compared=n, n_scatterers=len(scatterers),
        median_above_top_m=float(np.median(above_top[found])) if n else float("nan"),
        median_above_bottom_m=float(np.median(above_bottom[found])) if n else float("nan"),
        share_above_top=float((above_top[found] > tolerance).mean()) if n else 0.0,
        share_below_bottom=float((above_bottom[found] < -tolerance).mean()) if n else 0.0,
        tolerance_m=tolerance, radius_m=float(radius_m), surface_name=surface_name)
    log.info("%s: %s", scatterers.source, result.summary())
    if result.plausible:
        return result
    if result.median_above_top_m > tolerance:
        where = f"{result.median_above_top_m:.1f} m above the highest"
        guess = "ellipsoidal heights read as NAP / EGM (gravity-related) heights"
    else:
        where = f"{-result.median_above_bottom_m:.1f} m below the lowest"
        guess = "NAP / EGM (gravity-related) heights read as ellipsoidal heights"
    message = (f"{scatterers.source}: implausible scatterer heights: the median scatterer is "
               f"{where} {surface_name} point within {radius_m:g} m ({n} of {len(scatterers)} "
               f"compared, tolerance {tolerance:.1f} m); likely {guess} (the geoid is "
               f"≈ {_NL_GEOID_M:.0f} m above the ellipsoid in the Netherlands) or a wrong "
               "vertical CRS: give the PS table's CRS with its height datum (--ps-crs "
               "EPSG:4979 for lon, lat, ellipsoidal h; EPSG:7415 for RD New + NAP) or use "
               "the product's other height column (EGMS: height_wgs84 vs height)")
    if refuse:
        raise InputError(message)
    log.warning("%s", message)
    return result
