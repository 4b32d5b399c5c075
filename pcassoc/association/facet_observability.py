"""What one track observes of each facet: the share it sees, its radar shadow, its layover.

For planning which facades to monitor.  A facet's member points are tested as candidates
are (:mod:`.visibility`): its normal faces the sensor, then a ray per member against the
occluders; the visible members are then binned into slant range × azimuth resolution cells
to find those sharing a cell with another surface.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..types import Facets
from .occluders import Occluders, facet_rows
from .sensor_direction import to_sensor
from .visibility_rule import BACKFACE_COS, MIN_HIT_M, ORIGIN_OFFSET_M, check_rule, ray_starts

__all__ = ["FacetVisibility", "facet_visibility", "layover_members", "radar_axes"]


@dataclass(frozen=True)
class FacetVisibility:
    """What one track observes of each facet (for planning which facades to monitor).

    Attributes
    ----------
    facing : (M,) bool
        The facet's normal faces the sensor (n · u > ``backface_cos``).
    n_points : (M,) int64
        Member points.
    n_visible : (M,) int64
        Members facing the sensor and not occluded.
    observable_share : (M,) float64
        ``n_visible / n_points``: 0 for a facet in radar shadow (facing away, or hidden by
        others); NaN for a facet without members.
    in_shadow : (M,) bool
        Facets with members of which none is visible.
    n_layover : (M,) int64
        Visible members whose (range, azimuth) resolution cell holds visible members of
        another facet at a different position along cross range (the two returns add up
        in one pixel).
    layover_share : (M,) float64
        ``n_layover / n_visible``; NaN where no member is visible.
    """

    facing: np.ndarray
    n_points: np.ndarray
    n_visible: np.ndarray
    observable_share: np.ndarray
    in_shadow: np.ndarray
    n_layover: np.ndarray
    layover_share: np.ndarray


def radar_axes(u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit slant range (away from the sensor), azimuth (horizontal, ⟂ range) and cross
    range (⟂ both, upwards) axes for the direction ``u`` target → sensor."""
    los = -u
    azimuth = np.cross(los, [0.0, 0.0, 1.0])
    if np.linalg.norm(azimuth) < 1e-9:  # looking straight down: any horizontal axis
        azimuth = np.array([1.0, 0.0, 0.0])
    azimuth /= np.linalg.norm(azimuth)
    cross = np.cross(los, azimuth)
    cross *= np.sign(cross[2]) if cross[2] != 0 else 1.0
    return los, azimuth, cross


def layover_members(local: np.ndarray, facet_row: np.ndarray, facets: Facets,
                    origin: np.ndarray, u: np.ndarray, range_cell_m: float,
                    azimuth_cell_m: float, min_separation_m: float) -> np.ndarray:
    """(V,) bool for visible member points ``local`` (V, 3) (local frame) of facet rows
    ``facet_row``: another facet with visible members in the same resolution cell has,
    along this point's cross-range line, its plane more than ``min_separation_m`` away.

    The other facet's plane, not its points: coplanar neighbours (a roof cut in two)
    are then one surface, whereas points of one plane spread over ~cell / tan θ along
    cross range within a cell.
    """
    los, azimuth, cross = radar_axes(u)
    r, a, c = local @ los, local @ azimuth, local @ cross
    key_r = np.floor(r / range_cell_m).astype(np.int64)
    key_a = np.floor(a / azimuth_cell_m).astype(np.int64)
    _, cell = np.unique(np.column_stack([key_r, key_a]), axis=0, return_inverse=True)
    cell = cell.reshape(-1)
    # the distinct (cell, facet) pairs, sorted by cell
    pairs = np.unique(np.column_stack([cell, facet_row]), axis=0)
    first = np.searchsorted(pairs[:, 0], cell, side="left")
    last = np.searchsorted(pairs[:, 0], cell, side="right")
    per_point = last - first
    point = np.repeat(np.arange(len(local)), per_point)
    # pair rows first … last-1 of each point, flattened
    within = np.arange(len(point)) - np.repeat(np.cumsum(per_point) - per_point, per_point)
    other = pairs[np.repeat(first, per_point) + within, 1]
    keep = other != facet_row[point]
    point, other = point[keep], other[keep]
    # the other plane n·x + d = 0 in local coordinates, met along x = r los + a az + c' cr
    normal = facets.normal[other]
    offset = facets.offset_m[other] + normal @ origin
    along = normal @ cross
    base = r[point, None] * los + a[point, None] * azimuth
    with np.errstate(divide="ignore", invalid="ignore"):
        c_other = -(offset + np.einsum("ij,ij->i", normal, base)) / along
    apart = (np.abs(along) > 1e-6) & (np.abs(c_other - c[point]) > min_separation_m)
    out = np.zeros(len(local), dtype=bool)
    out[point[apart]] = True
    return out


def facet_visibility(facets: Facets, u_to_sensor: np.ndarray, occluders: Occluders, *,
                     range_cell_m: float, azimuth_cell_m: float,
                     min_separation_m: float = 2.0, backface_cos: float = BACKFACE_COS,
                     origin_offset_m: float = ORIGIN_OFFSET_M, min_hit_m: float = MIN_HIT_M,
                     threads: int = 0) -> FacetVisibility:
    """Observable share, shadow and layover of each facet for one track.

    Members are tested as candidates are (:func:`visible_candidates`): the facet's normal,
    then a ray per member.  Layover: visible members are binned into slant range × azimuth
    cells of the given size (range along the line of sight ``-u_to_sensor``, azimuth the
    horizontal axis across it, both anchored at the occluders' origin); a member is in
    layover when its cell also holds visible members of another facet whose plane, met
    along this member's cross-range line, lies more than ``min_separation_m`` away.

    Parameters
    ----------
    facets : Facets
    u_to_sensor : (3,) float64
        Unit direction target → sensor, local ENU.
    occluders : Occluders
        Of these facets.
    range_cell_m, azimuth_cell_m : float
        Resolution cell, metres: slant range and azimuth (e.g. the sensor profile's
        ``range_pixel_m`` and ``azimuth_pixel_m``: 7.8 and 4.0 for ENVISAT ASAR).
    min_separation_m : float
        Cross-range distance between surfaces that counts as layover, metres.
    backface_cos, origin_offset_m, min_hit_m, threads
        As for :func:`visible_candidates`.

    Returns
    -------
    FacetVisibility
    """
    check_rule(backface_cos, origin_offset_m, min_hit_m, 0.0, 0.0)
    for name, value in (("range_cell_m", range_cell_m), ("azimuth_cell_m", azimuth_cell_m)):
        if not (np.isfinite(value) and value > 0):
            raise InputError(f"{name}: expected a resolution cell > 0 m, got {value}")
    if not (np.isfinite(min_separation_m) and min_separation_m >= 0):
        raise InputError(f"min_separation_m: expected a distance ≥ 0 m, got {min_separation_m}")
    u = to_sensor(u_to_sensor)
    facet_rows(facets.point_facet, facets, occluders, "facets")
    m = len(facets)
    facing = facets.normal @ u > backface_cos
    rows = facets.point_facet
    test = np.flatnonzero(facing[rows])
    starts = ray_starts(facets.point_xyz[test], rows[test], facets, origin_offset_m)
    hidden = occluders.mesh_occluded(starts, u, min_hit_m=min_hit_m, threads=threads)
    visible = test[~hidden]
    n_points = np.bincount(rows, minlength=m).astype(np.int64)
    n_visible = np.bincount(rows[visible], minlength=m).astype(np.int64)
    layover = layover_members(facets.point_xyz[visible] - occluders.origin, rows[visible],
                              facets, occluders.origin, u, range_cell_m, azimuth_cell_m,
                              min_separation_m)
    n_layover = np.bincount(rows[visible][layover], minlength=m).astype(np.int64)
    with np.errstate(divide="ignore", invalid="ignore"):
        observable = np.where(n_points > 0, n_visible / n_points, np.nan)
        layover_share = np.where(n_visible > 0, n_layover / n_visible, np.nan)
    return FacetVisibility(facing, n_points, n_visible, observable,
                           (n_points > 0) & (n_visible == 0), n_layover, layover_share)
