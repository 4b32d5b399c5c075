"""Steps in the ground (curbs): the street's own dihedrals (docs/method.md §4).

A curb is a step of about a decimetre in the ground. Its foot, where the road meets the
curb's face, bounces the radar twice like a wall's foot, but it belongs to the street.
So the ground candidates at the foot of a step get the surface
:attr:`~pcassoc.constants.Surface.CURB` and keep the street's object (-1). Steps are found
from the ground candidates alone, which every airborne scan has:

1. Each ground point's local plane, by least squares over the ground points within
   :data:`STEP_RADIUS_M` (at least :data:`MIN_NEIGHBOURS`). A 0.12 m step makes that
   plane steep: a slope of 0.13 at the step's line. Roads and sidewalks slope by a few per
   cent at most. The plane's slope error is 0.02–0.03 at 10–20 ground points per m².
2. Points steeper than :data:`STEP_MIN_SLOPE`, joined when closer than :data:`JOIN_M`,
   form components. A component is a step when it is long (:data:`MIN_LENGTH_M`) and
   narrow (length ≥ 3 × width), and its points slope across it, not along it (mean
   |∇̂ · along| ≤ :data:`MAX_ALONG`). Short blobs (furniture, parked cars seen as ground,
   noise) and ramps are not steps.
3. Each step is cut into pieces of :data:`PIECE_M` along its principal axis (a corner bends).
   A piece's points lie on both sides of the step, so their mean lies on it. Its foot is
   on the low side, against the mean gradient. The ground candidates within ``band_m`` of
   the foot line on the low side, and no higher than the step's mean height, become
   ``CURB``.

Stairs, low garden walls and ditch edges are steps too and are labelled the same way: a
double bounce of the street's ground either way.

Limits, measured on generated ground (`tests/association/test_curbs.py`, a 0.12 m
step along 30 m): at 20 points per m² with 0.03 m noise, 85 % of the foot strip is
found; at 10 per m², 70 %; at 6 per m², under half, because the steep points thin out
and the step breaks into pieces shorter than :data:`MIN_LENGTH_M`. No ground away from
the step was labelled in any of these runs. On the dense-street sample (6 ground points
per m²), 92 % of the curbs' true phase centres lie within 0.3 m of a curb candidate.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from ..constants import KDTREE_OPTIONS, Surface
from ..types import Candidates

__all__ = ["DEFAULT_CURB_BAND_M", "ground_steps", "mark_curbs"]

#: Radius of each ground point's local plane, metres.
STEP_RADIUS_M = 0.8
#: Fewest ground points for a local plane.
MIN_NEIGHBOURS = 8
#: Slope of the local plane above which a point is on a step (a 0.12 m step gives 0.13 at
#: its line with this radius).
STEP_MIN_SLOPE = 0.08
#: Steep points closer than this are one component, metres.
JOIN_M = 0.7
#: Shortest step, metres.
MIN_LENGTH_M = 4.0
#: Largest mean |cos| between the points' gradients and the step's direction.
MAX_ALONG = 0.45
#: Length of the pieces a step is cut into, metres.
PIECE_M = 3.0
#: Width of a curb's foot strip on the low side, metres (as a wall's junction band).
DEFAULT_CURB_BAND_M = 0.5


@dataclasses.dataclass(frozen=True)
class GroundSteps:
    """Step pieces found in the ground: (K, 2) centres and unit directions along the step,
    (K, 2) unit normals to the low side, (K,) half lengths and mean heights, metres."""

    centre: np.ndarray
    along: np.ndarray
    low: np.ndarray
    half_length_m: np.ndarray
    height_m: np.ndarray

    def __len__(self) -> int:
        return len(self.centre)


#: Ground points' local planes are fitted per square of this side (metres), with a halo
#: of :data:`STEP_RADIUS_M`: the neighbour pairs of one square at a time (tens of
#: millions on a whole tile would need gigabytes).
_CHUNK_M = 100.0


def _local_slopes(xyz: np.ndarray) -> np.ndarray:
    """(N, 2) gradient of each point's least-squares plane over its neighbours within
    :data:`STEP_RADIUS_M` (NaN with fewer than :data:`MIN_NEIGHBOURS`), square by square
    (:data:`_CHUNK_M`)."""
    gradient = np.full((len(xyz), 2), np.nan)
    key = np.floor((xyz[:, :2] - xyz[:, :2].min(axis=0)) / _CHUNK_M).astype(np.int64)
    order = np.lexsort((key[:, 1], key[:, 0]))
    sorted_key = key[order]
    starts = np.flatnonzero(np.r_[True, (sorted_key[1:] != sorted_key[:-1]).any(axis=1)])
    tree = cKDTree(xyz[:, :2], **KDTREE_OPTIONS)
    for a, b in zip(starts, np.r_[starts[1:], len(order)]):
        core = order[a:b]
        low = xyz[core, :2].min(axis=0) - STEP_RADIUS_M
        high = xyz[core, :2].max(axis=0) + STEP_RADIUS_M
        centre, half = (low + high) / 2, (high - low) / 2
        nearby = np.asarray(tree.query_ball_point(centre, float(np.hypot(*half))),
                            dtype=np.int64)
        inside = np.all(np.abs(xyz[nearby, :2] - centre) <= half, axis=1)
        local = nearby[inside]
        is_core = np.zeros(len(xyz), dtype=bool)
        is_core[core] = True
        gradient_local = _plane_gradients(xyz[local])
        keep = is_core[local]
        gradient[local[keep]] = gradient_local[keep]
    return gradient


def _plane_gradients(xyz: np.ndarray) -> np.ndarray:
    """(N, 2) gradient of each point's least-squares plane over the points (N, 3) within
    :data:`STEP_RADIUS_M` of it (NaN with fewer than :data:`MIN_NEIGHBOURS`).

    The normal equations are accumulated over all neighbour pairs at once (coordinates
    relative to each point's own, so they stay small)."""
    n = len(xyz)
    pairs = cKDTree(xyz[:, :2], **KDTREE_OPTIONS).query_pairs(STEP_RADIUS_M,
                                                               output_type="ndarray")
    i = np.concatenate([pairs[:, 0], pairs[:, 1], np.arange(n)])
    j = np.concatenate([pairs[:, 1], pairs[:, 0], np.arange(n)])
    d = xyz[j] - xyz[i]
    dx, dy, dz = d[:, 0], d[:, 1], d[:, 2]

    def total(values: np.ndarray) -> np.ndarray:
        return np.bincount(i, weights=values, minlength=n)

    count = np.bincount(i, minlength=n).astype(np.float64)
    sx, sy, sz = total(dx), total(dy), total(dz)
    sxx, sxy, syy = total(dx * dx), total(dx * dy), total(dy * dy)
    sxz, syz = total(dx * dz), total(dy * dz)
    # centred sums: the plane z = a + b x + c y with its offset eliminated
    with np.errstate(invalid="ignore", divide="ignore"):
        cxx = sxx - sx * sx / count
        cxy = sxy - sx * sy / count
        cyy = syy - sy * sy / count
        cxz = sxz - sx * sz / count
        cyz = syz - sy * sz / count
        det = cxx * cyy - cxy * cxy
        gx = (cyy * cxz - cxy * cyz) / det
        gy = (cxx * cyz - cxy * cxz) / det
    gradient = np.column_stack([gx, gy])
    gradient[(count < MIN_NEIGHBOURS) | ~(np.abs(det) > 1e-12)] = np.nan
    return gradient


def ground_steps(ground_xyz: np.ndarray) -> GroundSteps:
    """The step pieces in ground points (N, 3), metres (module doc, steps 1–3)."""
    empty = GroundSteps(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0),
                        np.zeros(0))
    if len(ground_xyz) < MIN_NEIGHBOURS:
        return empty
    gradient = _local_slopes(ground_xyz)
    slope = np.hypot(gradient[:, 0], gradient[:, 1])
    steep = np.flatnonzero(slope > STEP_MIN_SLOPE)  # NaN compares False
    if len(steep) < MIN_NEIGHBOURS:
        return empty
    xy = ground_xyz[steep, :2]
    pairs = cKDTree(xy, **KDTREE_OPTIONS).query_pairs(JOIN_M, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])),
                       shape=(len(xy), len(xy)))
    _, label = connected_components(graph, directed=False)
    direction = gradient[steep] / slope[steep, None]
    pieces: list[tuple] = []
    for k in np.unique(label):
        members = np.flatnonzero(label == k)
        if len(members) < MIN_NEIGHBOURS:
            continue
        along, length, width = _principal_axis(xy[members])
        if length < MIN_LENGTH_M or length < 3.0 * width:
            continue
        if np.abs(direction[members] @ along).mean() > MAX_ALONG:
            continue
        t = (xy[members] - xy[members].mean(axis=0)) @ along
        cuts = np.floor((t - t.min()) / PIECE_M).astype(np.int64)
        for c in np.unique(cuts):
            part = members[cuts == c]
            if len(part) < MIN_NEIGHBOURS:
                continue
            piece_along, piece_length, _ = _principal_axis(xy[part])
            across = np.array([-piece_along[1], piece_along[0]])
            downhill = -direction[part].mean(axis=0)
            low = across if downhill @ across >= 0 else -across
            pieces.append((xy[part].mean(axis=0), piece_along, low, piece_length / 2,
                           float(ground_xyz[steep[part], 2].mean())))
    if not pieces:
        return empty
    centre, along, low, half, height = (np.array(v) for v in zip(*pieces))
    return GroundSteps(centre, along, low, half, height)


def _principal_axis(xy: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Unit direction of largest spread, and the length and width of a uniform strip of
    that spread (2·sqrt(3·variance) along and across)."""
    centred = xy - xy.mean(axis=0)
    values, vectors = np.linalg.eigh(centred.T @ centred / len(xy))
    return (vectors[:, 1], 2.0 * np.sqrt(3.0 * max(values[1], 0.0)),
            2.0 * np.sqrt(3.0 * max(values[0], 0.0)))


def mark_curbs(candidates: Candidates, band_m: float = DEFAULT_CURB_BAND_M) -> Candidates:
    """Candidates with the ground at the foot of each step relabelled
    :attr:`~pcassoc.constants.Surface.CURB` (object -1, the street; module doc).

    Ground candidates only (a wall's junction, already ``DIHEDRAL``, stays the
    building's). Returns the same rows.
    """
    ground = np.flatnonzero(candidates.surface == Surface.GROUND)
    steps = ground_steps(candidates.xyz[ground])
    if not len(steps):
        return candidates
    xyz = candidates.xyz[ground]
    tree = cKDTree(steps.centre, **KDTREE_OPTIONS)
    reach = float(steps.half_length_m.max()) + band_m
    near = tree.query_ball_point(xyz[:, :2], reach)
    sizes = np.fromiter((len(k) for k in near), dtype=np.int64, count=len(near))
    if not sizes.sum():
        return candidates
    row = np.repeat(np.arange(len(xyz)), sizes)
    piece = np.concatenate([np.asarray(k, dtype=np.int64) for k in near if len(k)])
    offset = xyz[row, :2] - steps.centre[piece]
    along = np.einsum("ki,ki->k", offset, steps.along[piece])
    out = np.einsum("ki,ki->k", offset, steps.low[piece])
    foot = ((np.abs(along) <= steps.half_length_m[piece]) & (out >= 0.0) & (out <= band_m)
            & (xyz[row, 2] <= steps.height_m[piece]))
    curb = ground[np.unique(row[foot])]
    if not len(curb):
        return candidates
    surface = candidates.surface.copy()
    surface[curb] = Surface.CURB
    object_id = candidates.object_id.copy()
    object_id[curb] = -1
    return dataclasses.replace(candidates, surface=surface, object_id=object_id, index={})
