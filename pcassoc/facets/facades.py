"""Facades reconstructed from roof outlines where the airborne scan saw too little wall.

Airborne LiDAR looks down: many walls get few or no points, yet radar scatterers sit on
walls.  Each roof facet's outline edge is tested for a height drop outside it (to the
ground, or to a lower roof); where the drop exceeds a storey, a vertical wall is built
under the edge, from the roof plane down to the lower surface.  Coplanar pieces of one
object (the two halves of a gable wall) are merged.  Candidate points are sampled on the
wall with covariances that carry the uncertainty of the edge position.  Given the raw
building points, whatever a wall takes from outside its own building (lower roofs, the
ground) lies within :attr:`WallParams.context_radius_m` of its roof edge, so a crop of the
cloud that holds that neighbourhood gives the same wall.

Edge position.  The outline of a point set lies inside the true roof edge by up to a
point spacing.  The points of the roof within a band of depth ``B`` behind the edge are
uniformly spread over [e - B, e] across it (e: the true edge), so ``e = 2 mean + B``
estimates the edge without bias, with standard deviation ``2 std / sqrt(n)``, using all
band points rather than the few outermost ones (which noise pushes outwards).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import shapely
from scipy.spatial import cKDTree

from .covariance import plane_covariance
from .options import WallParams
from .outline import alpha_outline
from .planes import horizontal_azimuth
from .roof_surroundings import Surroundings, flat_hits, ground_heights, medians, surroundings

__all__ = ["RoofFacet", "ScannedFacade", "WallFacet", "covers", "reconstruct_facades",
           "sampled_wall"]

log = logging.getLogger(__name__)



#: Roofs at most this steep take their plan-view outline from their own (in their
#: plane), degrees.
_REUSED_OUTLINE_MAX_SLOPE_DEG = 20.0

#: Share of a wall's length a scanned facade must cover to make the reconstruction redundant.
_COVERED_SHARE = 0.5

#: How far outside the current edge estimate roof points still count, metres: wide enough
#: for horizontal LiDAR noise (3 sigma of 0.1 m), so the band mean stays unbiased.
_OUTSIDE_ALLOWANCE_M = 0.3


@dataclass(frozen=True)
class RoofFacet:
    """A segmented roof: plane ``normal · x + offset_m = 0`` and its member points (K, 3).

    ``sigma_m`` (K,) is the LiDAR precision of the members, metres (None: the
    ``lidar_sigma_m`` of the :class:`~pcassoc.facets.options.WallParams`).  ``outline``
    (L, 3) is the roof's outline in its plane when it has one already (the facet's alpha
    shape): its plan view then gives the edges, without a second alpha shape of the
    points in plan view.
    """

    object_id: int
    normal: np.ndarray
    offset_m: float
    xyz: np.ndarray
    sigma_m: np.ndarray | None = None
    outline: np.ndarray | None = None


@dataclass(frozen=True)
class ScannedFacade:
    """A facade segmented from the scan: plane and outline (K, 3)."""

    object_id: int
    normal: np.ndarray
    offset_m: float
    outline: np.ndarray


def covers(facade: ScannedFacade, wall: "WallFacet", params: WallParams,
           cos_match: float) -> bool:
    """Whether a scanned facade lies on the wall's plane and covers most of its length."""
    if abs(facade.normal @ wall.normal) < cos_match:
        return False
    if abs(facade.normal @ wall.centroid + facade.offset_m) > params.scanned_match_offset_m:
        return False
    along = np.array([-wall.normal[1], wall.normal[0], 0.0])
    wall_u = wall.polygon @ along
    scan_u = facade.outline @ along
    overlap = min(wall_u.max(), scan_u.max()) - max(wall_u.min(), scan_u.min())
    return overlap >= _COVERED_SHARE * (wall_u.max() - wall_u.min())


_covers = covers  # importable under its private name too


@dataclass(frozen=True)
class WallFacet:
    """A reconstructed vertical wall with points sampled on it.

    ``polygon`` (K, 3) is the wall outline and ``centroid`` (3,) its area centroid;
    ``sample_xyz`` (S, 3) and ``sample_cov``
    (S, 3, 3) the candidate points and their covariances; ``sigma_across_m`` the 1-sigma
    uncertainty of the wall plane along its normal.
    """

    object_id: int
    normal: np.ndarray
    offset_m: float
    polygon: np.ndarray
    centroid: np.ndarray
    area_m2: float
    sample_xyz: np.ndarray
    sample_cov: np.ndarray
    sigma_across_m: float


@dataclass
class _Piece:
    """One roof edge with a drop outside it: the seed of a wall."""

    roof: RoofFacet
    start: np.ndarray  # (2,) xy of the outline edge, counter-clockwise
    end: np.ndarray
    bottom: float  # height of the lower surface outside, metres


def _roof_height(roof: RoofFacet, xy: np.ndarray) -> np.ndarray:
    n = roof.normal
    return -(n[0] * xy[..., 0] + n[1] * xy[..., 1] + roof.offset_m) / n[2]


def _other_roof_of_object(roof: RoofFacet, roof_number: int, hits: np.ndarray,
                          around: Surroundings) -> np.ndarray:
    """(H,) bool: the roof points ``hits`` belong to another roof of ``roof``'s object."""
    return ((around.roof_of_point[hits] != roof_number)
            & (around.roof_object[hits] == roof.object_id))


def _lower_heights(roof: RoofFacet, roof_number: int, probe: np.ndarray,
                   around: Surroundings, params: WallParams
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Height (S,) of the surface under each probe point outside a roof edge (NaN:
    unknown), and (S,) bool: it is another roof of the same object.

    Another roof of the same object (the nave under a tower), or the points of another
    building, when at least two lie within ``probe_radius_m``; else the ground.  Other
    buildings are seen through their raw points, not their segmented roofs, so that the
    answer depends on the input within ``params.context_radius_m`` only.
    """
    hits, owner = flat_hits(around.roof_tree.query_ball_point(probe, params.probe_radius_m))
    # other roofs only: a simplified outline can cut into this roof's own points
    keep = around.roof_of_point[hits] != roof_number
    own_roof = np.bincount(owner[_other_roof_of_object(roof, roof_number, hits, around)],
                           minlength=len(probe)) >= 2
    if around.building_tree is not None:
        keep &= around.roof_object[hits] == roof.object_id
        others, other_owner = flat_hits(
            around.building_tree.query_ball_point(probe, params.probe_radius_m))
        other = around.building_object[others] != roof.object_id
        heights = np.concatenate([around.roof_z[hits[keep]], around.building_z[others[other]]])
        owner = np.concatenate([owner[keep], other_owner[other]])
    else:
        heights, owner = around.roof_z[hits[keep]], owner[keep]
    lower, counts = medians(owner, heights, len(probe))
    on_ground = counts < 2
    lower[on_ground] = ground_heights(around, probe[on_ground], params)
    return lower, own_roof


def _meets_another_roof(roof: RoofFacet, roof_number: int, xy: np.ndarray,
                        around: Surroundings, params: WallParams) -> np.ndarray:
    """(S,) bool: another roof of the same object reaches the points ``xy`` (S, 2) of this
    roof's edge at this roof's height (at least two of its points within ``probe_m``
    lie within half a storey of it): a hip, valley or ridge, where the two roofs meet.

    The probe outside such an edge lands on the other roof, which falls away from the
    junction; on a steep roof (a spire, a steep gable) it falls more than a storey within
    ``probe_m``, yet there is no wall under the edge.
    """
    hits, owner = flat_hits(around.roof_tree.query_ball_point(xy, params.probe_m))
    other = _other_roof_of_object(roof, roof_number, hits, around)
    hits, owner = hits[other], owner[other]
    level = np.abs(around.roof_z[hits] - _roof_height(roof, xy[owner]))
    return np.bincount(owner[level < params.min_wall_height_m / 2], minlength=len(xy)) >= 2


@dataclass(frozen=True)
class _Edge:
    """One outline edge of a roof: from ``start`` to ``end`` (plan view, metres), with
    ``s`` the distances along it of its probes."""

    start: np.ndarray
    end: np.ndarray
    s: np.ndarray


def _plan_outline(roof: RoofFacet, origin: np.ndarray, params: WallParams
                  ) -> shapely.Polygon | None:
    """The roof's outline in plan view, relative to ``origin`` (2,), simplified by
    ``params.outline_simplify_m``.

    A roof within :data:`_REUSED_OUTLINE_MAX_SLOPE_DEG` of flat has its own outline
    projected: its plan view is its plane's up to a shortening of at most 6 %, so the
    projected alpha shape is the plan view's.  Steeper roofs (a gable, a spire) get the
    alpha shape of their points in plan view: across the slope the plane's alpha is a
    shorter one in plan, which cuts notches into the outline that the walls would follow.
    """
    if (roof.outline is not None and len(roof.outline) >= 3
            and abs(roof.normal[2]) >= np.cos(np.radians(_REUSED_OUTLINE_MAX_SLOPE_DEG))):
        polygon = shapely.Polygon(roof.outline[:, :2] - origin)
        if polygon.is_valid and polygon.area > 0:
            return shapely.simplify(polygon, params.outline_simplify_m, preserve_topology=True)
    return alpha_outline(roof.xyz[:, :2] - origin, params.alpha_m, params.outline_simplify_m)


def _pieces_of_roof(roof: RoofFacet, roof_number: int, around: Surroundings,
                    params: WallParams) -> list[_Piece]:
    xy = roof.xyz[:, :2]
    origin = xy.mean(axis=0)
    polygon = _plan_outline(roof, origin, params)
    if polygon is None:
        return []
    ring = np.asarray(shapely.geometry.polygon.orient(polygon, 1.0).exterior.coords)[:-1] + origin
    edges, on_edge, probe = [], [], []
    for a, b in zip(ring, np.roll(ring, -1, axis=0)):
        length = float(np.hypot(*(b - a)))
        if length < params.min_edge_m:
            continue
        t = (b - a) / length
        outward = np.array([t[1], -t[0]])  # exterior ring is counter-clockwise
        s = np.arange(0.5, length - 0.49, 1.0)
        edges.append(_Edge(a, b, s))
        on_edge.append(a + s[:, None] * t)
        probe.append(on_edge[-1] + params.probe_m * outward)
    if not edges:
        return []
    # a lower surface outside each edge: another roof, or else the ground (all the
    # roof's probes in one lookup)
    lower_all, own_roof = _lower_heights(roof, roof_number, np.concatenate(probe), around,
                                         params)
    # where the probe landed on another roof of the object, that roof may meet this one
    junction_all = np.zeros(len(own_roof), dtype=bool)
    on_edge_all = np.concatenate(on_edge)
    junction_all[own_roof] = _meets_another_roof(roof, roof_number, on_edge_all[own_roof],
                                                 around, params)
    ends = np.cumsum([len(edge.s) for edge in edges])
    pieces = []
    for edge, points, lower, junction in zip(edges, on_edge, np.split(lower_all, ends[:-1]),
                                             np.split(junction_all, ends[:-1])):
        known = np.isfinite(lower) & ~junction
        wall = np.zeros(len(edge.s), dtype=bool)
        wall[known] = _roof_height(roof, points[known]) - lower[known] >= params.min_wall_height_m
        # the share of the edge with a drop, where no other roof meets it
        if junction.all() or np.mean(wall[~junction]) < 0.6:
            continue
        pieces.append(_Piece(roof, edge.start, edge.end, float(np.median(lower[wall]))))
    return pieces


def _direction(start: np.ndarray, end: np.ndarray) -> np.ndarray:
    return (end - start) / np.linalg.norm(end - start)


def _merge(pieces: list[_Piece], params: WallParams) -> list[list[_Piece]]:
    """Group nearly collinear pieces of one object, then split each group where its pieces
    leave a gap along the line.

    Greedy, longest piece first (stable order: deterministic): a group is judged by its
    longest piece, whose line is the best known, so a short slanted corner piece never
    decides where the long edge beside it belongs.  A gap along a group's line that
    another wall of the object covers splits it (:func:`_split_where_set_back`).
    """
    groups: list[list[_Piece]] = []
    cos_merge = np.cos(np.radians(params.merge_angle_deg))
    lengths = [float(np.linalg.norm(p.end - p.start)) for p in pieces]
    for index in np.argsort(-np.asarray(lengths), kind="stable"):
        piece = pieces[index]
        t = _direction(piece.start, piece.end)
        mid = (piece.start + piece.end) / 2
        for group in groups:
            g = group[0]
            g_t = _direction(g.start, g.end)
            g_outward = np.array([g_t[1], -g_t[0]])
            if (
                g.roof.object_id == piece.roof.object_id
                and t @ g_t >= cos_merge
                and abs((mid - g.start) @ g_outward) <= params.merge_offset_m
            ):
                group.append(piece)
                break
        else:
            groups.append([piece])
    return [run for group in groups
            for run in _split_where_set_back(group, groups, cos_merge, params.merge_gap_m)]


#: A parallel wall of the same object facing the same way within this distance across
#: is the same row's wall set back or forward (terraced houses: 0.5–3 m), metres
_SET_BACK_MAX_M = 5.0


def _union(spans: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Overlapping intervals merged (sorted, disjoint): what they cover, counted once."""
    out: list[list[float]] = []
    for low, high in sorted(spans):
        if out and low <= out[-1][1]:
            out[-1][1] = max(out[-1][1], high)
        else:
            out.append([low, high])
    return [(low, high) for low, high in out]


def _split_where_set_back(group: list[_Piece], groups: list[list[_Piece]], cos_merge: float,
                          gap_m: float) -> list[list[_Piece]]:
    """``group`` split at the gaps along its line (longer than ``gap_m``) that a parallel
    group of the same object, facing the same way within :data:`_SET_BACK_MAX_M`, covers
    — there the wall stands elsewhere (a house set back
    or forward in a terrace), and one wall over the gap would stand in front of it or
    inside.  A gap no other wall covers (a tree or a car in front of the wall took the
    drop away) is bridged: the wall goes on.  Each run keeps its longest piece first."""
    t = _direction(group[0].start, group[0].end)

    def span(piece: _Piece) -> tuple[float, float]:
        a, b = float(piece.start @ t), float(piece.end @ t)
        return (a, b) if a <= b else (b, a)

    outward = np.array([t[1], -t[0]])
    others = [span(p) for g in groups if g is not group
              and g[0].roof.object_id == group[0].roof.object_id
              and _direction(g[0].start, g[0].end) @ t >= cos_merge  # facing the same way
              and abs((g[0].start - group[0].start) @ outward) <= _SET_BACK_MAX_M
              for p in g]
    covering = _union(others)
    spans = [span(p) for p in group]
    order = sorted(range(len(group)), key=lambda k: spans[k])
    runs: list[list[int]] = [[order[0]]]
    reach = spans[order[0]][1]
    for k in order[1:]:
        low, high = reach, spans[k][0]
        covered = sum(max(0.0, min(high, b) - max(low, a)) for a, b in covering)
        if high - low > gap_m and covered >= 0.5 * (high - low):
            runs.append([k])
            reach = spans[k][1]
        else:
            runs[-1].append(k)
            reach = max(reach, spans[k][1])
    # the pieces of each run in their group order (the longest first)
    return [[group[k] for k in sorted(run)] for run in runs]


def _fit_edge_line(
    group: list[_Piece], anchor: np.ndarray, t: np.ndarray, band_m: float,
    fixed_direction: bool = False,
) -> tuple[float, float, float]:
    """Refine a wall line from the roof points behind it (see the module doc).

    Within a band [line(s) - B, line(s) + 0.3 m] around the current line estimate, the
    across-edge coordinate ``w`` of roof points is uniform on [line(s) - B, e(s)], with
    the true edge e(s) = e0 + k s linear along the edge; so a least-squares line fit(s)
    through (s, w) gives e(s) = 2 fit(s) - line(s) + B, iterated.  With
    ``fixed_direction`` only e0 is estimated (k = 0 along ``t``).

    Returns
    -------
    e0 : float
        Offset of the edge along the outward normal of ``t`` at ``anchor``, metres.
    k : float
        Rotation of the edge relative to ``t``, metres per metre.
    sigma_e0 : float
        1-sigma of e0, metres.
    """
    outward = np.array([t[1], -t[0]])
    s_parts, w_parts = [], []
    for piece in group:
        rel = piece.roof.xyz[:, :2] - anchor
        s, w = rel @ t, rel @ outward
        s0, s1 = sorted(((piece.start - anchor) @ t, (piece.end - anchor) @ t))
        keep = (s >= s0 + 0.5) & (s <= s1 - 0.5)
        s_parts.append(s[keep])
        w_parts.append(w[keep])
    s_all, w_all = np.concatenate(s_parts), np.concatenate(w_parts)
    e0, k = 0.0, 0.0
    sigma_e0 = band_m / np.sqrt(12.0)
    for _ in range(3):  # re-centre the band on the current line estimate
        line = e0 + k * s_all
        sel = (w_all >= line - band_m) & (w_all <= line + _OUTSIDE_ALLOWANCE_M)
        if sel.sum() < 10:
            break
        columns = [np.ones(sel.sum())] if fixed_direction else [np.ones(sel.sum()), s_all[sel]]
        design = np.column_stack(columns)
        solution, *_ = np.linalg.lstsq(design, w_all[sel], rcond=None)
        residual = w_all[sel] - design @ solution
        # E[w | s] = (line(s) - B + e(s)) / 2, hence e(s) = 2 fit(s) - line(s) + B
        e0 = float(2.0 * solution[0] - e0 + band_m)
        if not fixed_direction:
            k = float(2.0 * solution[1] - k)
        variance = residual.var() * np.linalg.inv(design.T @ design)
        sigma_e0 = float(2.0 * np.sqrt(variance[0, 0]))
    return e0, k, sigma_e0


def _snap_direction(t: np.ndarray, axes_rad: list[float], tolerance_deg: float) -> np.ndarray | None:
    """``t`` turned onto the nearest of the building axes (mod 90°), if within tolerance."""
    angle = np.arctan2(t[1], t[0])
    for axis in axes_rad:
        # difference folded into [-45°, 45°)
        delta = (angle - axis + np.pi / 4) % (np.pi / 2) - np.pi / 4
        if abs(delta) <= np.radians(tolerance_deg):
            snapped = angle - delta
            return np.array([np.cos(snapped), np.sin(snapped)])
    return None


def _lidar_sigma(group: list[_Piece], params: WallParams) -> float:
    """LiDAR precision (m) of a wall: median over the members of the roofs it hangs from."""
    roofs = {id(p.roof): p.roof for p in group}.values()  # each roof once, group order
    sigmas = [r.sigma_m for r in roofs if r.sigma_m is not None and len(r.sigma_m)]
    return float(np.median(np.concatenate(sigmas))) if sigmas else params.lidar_sigma_m


def _wall_from_group(
    group: list[_Piece], params: WallParams, axes_rad: tuple[float, ...] = ()
) -> WallFacet | None:
    lengths = np.array([np.linalg.norm(p.end - p.start) for p in group])
    directions = np.array([_direction(p.start, p.end) for p in group])
    t0 = (directions * lengths[:, None]).sum(axis=0)
    t0 /= np.linalg.norm(t0)
    anchor = np.average([(p.start + p.end) / 2 for p in group], axis=0, weights=lengths)
    # rectilinear buildings: walls run along or across the slope of their roofs, or along
    # the building's axes; snapping to them fixes the direction the short edges of a
    # sparse scan cannot
    axes = [a for a in (horizontal_azimuth(p.roof.normal) for p in group) if a is not None] + list(axes_rad)
    snapped = _snap_direction(t0, axes, params.snap_tolerance_deg)
    if snapped is not None:
        t0 = snapped
    e0, k, sigma_e = _fit_edge_line(group, anchor, t0, params.band_m,
                                    fixed_direction=snapped is not None)
    # the refined line: anchor + e0 * outward at s = 0, rotated by atan(k)
    outward0 = np.array([t0[1], -t0[0]])
    origin = anchor + e0 * outward0
    t = t0 + k * outward0
    t /= np.linalg.norm(t)
    # outline in (u along the wall, z) coordinates: convex hull of all pieces
    uz = []
    for p in group:
        for xy in (p.start, p.end):
            u = float((xy - origin) @ t)
            on_line = origin + u * t
            uz.extend([(u, p.bottom), (u, float(_roof_height(p.roof, on_line)))])
    hull = shapely.MultiPoint(uz).convex_hull
    if not isinstance(hull, shapely.Polygon) or hull.area < 1.0:
        return None
    lidar_sigma = _lidar_sigma(group, params)
    sigma_in_plane = float(np.sqrt(params.sample_spacing_m**2 / 12.0 + lidar_sigma**2))
    return sampled_wall(group[0].roof.object_id, origin, t, hull, params.sample_spacing_m,
                        sigma_in_plane, sigma_in_plane, float(np.hypot(sigma_e, lidar_sigma)))


def sampled_wall(object_id: int, origin: np.ndarray, t: np.ndarray, uz: shapely.Polygon,
                 spacing_m: float, sigma_along_m: float, sigma_up_m: float,
                 sigma_across_m: float) -> WallFacet:
    """A vertical wall through ``origin`` (2,) along the unit direction ``t`` (2,), its
    outward normal on the right of ``t``; ``uz`` its outline in (distance along ``t``,
    height) coordinates, metres.  Candidate points on a grid of ``spacing_m`` inside
    it, each with the 1-sigma uncertainties along the wall, up and across it."""
    uz = shapely.geometry.polygon.orient(uz, 1.0)
    ring = np.asarray(uz.exterior.coords)[:-1]
    polygon = np.column_stack(
        [origin[0] + ring[:, 0] * t[0], origin[1] + ring[:, 0] * t[1], ring[:, 1]]
    )
    normal = np.array([t[1], -t[0], 0.0])
    offset = float(-(normal[:2] @ origin))
    (u0, z0, u1, z1) = uz.bounds
    h = spacing_m
    gu, gz = np.meshgrid(np.arange(u0 + h / 2, u1, h), np.arange(z0 + h / 2, z1, h))
    gu, gz = gu.ravel(), gz.ravel()
    inside = shapely.contains_xy(uz, gu, gz)
    gu, gz = gu[inside], gz[inside]
    samples = np.column_stack([origin[0] + gu * t[0], origin[1] + gu * t[1], gz])
    basis = np.vstack([np.array([t[0], t[1], 0.0]), np.array([0.0, 0.0, 1.0]), normal])
    cov = plane_covariance(basis, sigma_along_m, sigma_up_m, sigma_across_m)
    centre_u, centre_z = uz.centroid.x, uz.centroid.y
    centroid = np.array([origin[0] + centre_u * t[0], origin[1] + centre_u * t[1], centre_z])
    return WallFacet(
        object_id,
        normal,
        offset,
        polygon,
        centroid,
        float(uz.area),
        samples,
        np.broadcast_to(cov, (len(samples), 3, 3)).copy(),
        sigma_across_m,
    )


def reconstruct_facades(
    roofs: list[RoofFacet],
    ground_xyz: np.ndarray,
    scanned_facades: list[ScannedFacade],
    params: WallParams = WallParams(),
    building_axes_rad: dict[int, float] | None = None,
    *,
    building_xyz: np.ndarray | None = None,
    building_object: np.ndarray | None = None,
    building_tree: cKDTree | None = None,
) -> list[WallFacet]:
    """Walls under roof edges that have a height drop outside and no scanned facade.

    Parameters
    ----------
    roofs : list of RoofFacet
        Segmented roofs.  Without ``building_xyz`` these are all the roofs of the scene,
        and their points also tell which side of an edge carries another, lower roof.
    ground_xyz : (G, 3) float64
        Ground points, metres; the wall foot is their median height near the edge
        (within ``params.ground_radius_m``, widened up to ``params.ground_max_radius_m``;
        where there is none, the edge has no wall there).
    scanned_facades : list of ScannedFacade
        Facades found in the scan; a reconstructed wall on the same plane whose length
        they cover for the most part is dropped.
    params : WallParams
    building_axes_rad : dict of int to float, optional
        Dominant axis azimuth (rad, mod 90°) per object; wall directions within
        ``params.snap_tolerance_deg`` of an axis (or of their roof's slope direction) are
        snapped to it.
    building_xyz : (B, 3) float64, optional
        All building points of the scene, metres, with ``building_object`` (B,) int64
        their object ids (-1: none).  When given, a lower roof outside an edge is another
        roof of the same object or the raw points of another building; a wall then
        depends only on its own object's roofs and on the input points within
        ``params.context_radius_m`` of the roof edge, whatever else ``roofs`` holds.
        ``building_tree``: their plan-view tree, if built already (KDTREE_OPTIONS).

    Returns
    -------
    list of WallFacet, in the order of ``roofs`` (deterministic).
    """
    if not roofs:
        return []
    if len(ground_xyz) == 0:
        # no ground class: walls cannot be footed, except on lower roofs
        log.warning("no ground points: facades are reconstructed only above lower roofs")
    around = surroundings(roofs, ground_xyz, building_xyz, building_object, building_tree)
    by_object: dict[int, list[_Piece]] = {}
    for number, roof in enumerate(roofs):
        by_object.setdefault(roof.object_id, []).extend(
            _pieces_of_roof(roof, number, around, params))
    cos_match = np.cos(np.radians(params.scanned_match_angle_deg))
    # each object's scanned facades: a wall is compared with its own object's only (all
    # facades of a city for each of its walls would be quadratic in the tile's size)
    facades_of: dict[int, list[ScannedFacade]] = {}
    for facade in scanned_facades:
        facades_of.setdefault(facade.object_id, []).append(facade)
    walls = []
    for object_id, pieces in by_object.items():
        for group in _merge(pieces, params):
            axis = (building_axes_rad or {}).get(object_id)
            wall = _wall_from_group(group, params, () if axis is None else (axis,))
            if wall is None:
                continue
            duplicate = any(covers(facade, wall, params, cos_match)
                            for facade in facades_of.get(object_id, ()))
            if not duplicate:
                walls.append(wall)
    return walls
