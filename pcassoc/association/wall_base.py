"""Wall-base semantics: the wall–ground junction of every wall is a ``dihedral`` surface of
the wall's building (docs/method.md §4).

The strongest scatterer of a facade is the double bounce between the wall and the ground in
front of it; its phase centre lies at the wall's foot.  Its motion is the building's (the
bounce needs the wall), but the candidates nearest to it are ground points, whose object is
the street.  So the candidates of the junction are relabelled: the ground candidates in
front of a wall's foot (horizontally within ``band_m`` of the foot segment, on the
outward side, and within ``band_m`` of its height) and the wall's own candidates within
``band_m`` above its foot get the surface :attr:`~pcassoc.constants.Surface.DIHEDRAL` and
the wall's object.  They keep their facet (a ground point stays a point of the ground facet,
and is seen or hidden as one: the ground in front of a wall that faces away from the
sensor lies in the building's own radar shadow).  A wall whose foot stands on a roof (a party wall above
a lower neighbour, a dormer) is no wall–ground junction: when roof candidates lie within the
band of its foot it is left alone.

Facets from LiDAR and from city models alike: a facade facet's foot is the part of its
outline ring at its lowest height (edges with both ends within ``band_m`` of it).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import shapely
from scipy.spatial import cKDTree

from ..constants import KDTREE_OPTIONS, Surface
from ..errors import InputError
from ..types import Candidates, Facets, Walls

__all__ = ["DEFAULT_DIHEDRAL_BAND_M", "mark_wall_bases", "wall_feet", "walls_in_gate",
           "walls_of"]

#: Width of the junction, metres: ground this far in front of a wall's foot, and the
#: wall this high above it.  A few LiDAR spacings (AHN: 0.25–0.3 m) and about half the
#: overhang a wall reconstructed at the eaves stands in front of the real one; a curb
#: 0.6 m or more in front of a wall stays the street's.
DEFAULT_DIHEDRAL_BAND_M = 0.5

#: a foot edge shorter than this (metres, horizontally) is a vertical edge of the ring
_MIN_EDGE_M = 1e-3


def wall_feet(facets: Facets, band_m: float = DEFAULT_DIHEDRAL_BAND_M
              ) -> tuple[np.ndarray, np.ndarray]:
    """The foot segments of the facade facets.

    Returns
    -------
    segments : (S, 2, 3) float64
        Start and end of each foot edge, metres in the facets' CRS.
    facet_row : (S,) int64
        Row of the facade facet each segment belongs to.
    """
    segments, rows = [], []
    for row in np.flatnonzero(facets.surface == Surface.FACADE):
        ring = np.asarray(facets.outline[row], dtype=np.float64)
        if len(ring) < 3:
            continue
        low = ring[:, 2].min() + band_m
        ends = np.roll(ring, -1, axis=0)
        foot = (ring[:, 2] <= low) & (ends[:, 2] <= low) & (
            np.hypot(*(ends[:, :2] - ring[:, :2]).T) > _MIN_EDGE_M)
        for k in np.flatnonzero(foot):
            segments.append((ring[k], ends[k]))
            rows.append(row)
    if not segments:
        return np.zeros((0, 2, 3)), np.zeros(0, dtype=np.int64)
    return np.array(segments), np.array(rows, dtype=np.int64)


def walls_of(facets: Facets) -> Walls:
    """The facade facets of ``facets`` (their planes and outlines)."""
    rows = np.flatnonzero(facets.surface == Surface.FACADE)
    return Walls(facets.facet_id[rows].copy(), facets.object_id[rows].copy(),
                 facets.normal[rows].copy(), facets.offset_m[rows].copy(),
                 tuple(np.asarray(facets.outline[r], dtype=np.float64) for r in rows))


def walls_in_gate(xyz: np.ndarray, cov: np.ndarray, walls: Walls, chi2: float) -> np.ndarray:
    """(N,) row in ``walls`` of a wall each scatterer's gate reaches, -1 for none.

    A gate {x : (x − μ)ᵀ Q⁻¹ (x − μ) ≤ χ²} reaches a wall's plane n · x + d = 0 when
    |n · μ + d| ≤ sqrt(χ² nᵀ Q n); it reaches the wall when the plane's point of the gate
    nearest its centre in that metric, x* = μ − Q n (n · μ + d) / (nᵀ Q n), lies within the
    wall's outline (a test on that one point: a gate that only grazes a corner is missed).
    Of several walls, the one whose plane is nearest in the metric.

    Parameters: ``xyz`` (N, 3) m and ``cov`` (N, 3, 3) m² of the scatterers, in the
    walls' CRS; ``chi2`` the gate's χ²₃ quantile.
    """
    out = np.full(len(xyz), -1, dtype=np.int64)
    if not len(walls) or not len(xyz):
        return out
    n = walls.normal                                     # (W, 3)
    signed = xyz @ n.T + walls.offset_m[None, :]         # (N, W) n · μ + d
    qn = np.einsum("kij,wj->kwi", cov, n)                # (N, W, 3) Q n
    nqn = np.einsum("wi,kwi->kw", n, qn)                 # (N, W)
    metric = np.abs(signed) / np.sqrt(nqn)
    reach = metric <= np.sqrt(chi2)
    best = np.full(len(xyz), np.inf)
    for w in np.unique(np.nonzero(reach)[1]):
        rows = np.flatnonzero(reach[:, w] & (metric[:, w] < best))
        if not len(rows):
            continue
        nearest = xyz[rows] - qn[rows, w] * (signed[rows, w] / nqn[rows, w])[:, None]
        ring = walls.outline[w]
        origin = ring.mean(axis=0)
        # in-plane axes: horizontal along the wall, then up within the plane
        along = np.cross([0.0, 0.0, 1.0], n[w])
        if np.linalg.norm(along) < 1e-9:
            continue
        along /= np.linalg.norm(along)
        up = np.cross(n[w], along)
        axes = np.stack([along, up])
        polygon = shapely.Polygon((ring - origin) @ axes.T)
        inside = shapely.contains_xy(polygon, *((nearest - origin) @ axes.T).T)
        hit = rows[inside]
        out[hit] = w
        best[hit] = metric[hit, w]
    return out


def _near_segment(xyz: np.ndarray, a: np.ndarray, b: np.ndarray, outward: np.ndarray,
                  band_m: float) -> np.ndarray:
    """(K,) bool: points (K, 3) within ``band_m`` horizontally of segment a–b, on its
    ``outward`` side (a horizontal unit normal; 0.1 band of slack behind it), and within
    ``band_m`` of the segment's height there."""
    ab = b[:2] - a[:2]
    t = np.clip(((xyz[:, :2] - a[:2]) @ ab) / float(ab @ ab), 0.0, 1.0)
    on = a[None, :] + t[:, None] * (b - a)[None, :]
    horizontal = np.hypot(*(xyz[:, :2] - on[:, :2]).T)
    ahead = (xyz[:, :2] - on[:, :2]) @ outward
    return ((horizontal <= band_m) & (ahead >= -0.1 * band_m)
            & (np.abs(xyz[:, 2] - on[:, 2]) <= band_m))


def mark_wall_bases(candidates: Candidates, facets: Facets,
                    band_m: float = DEFAULT_DIHEDRAL_BAND_M) -> Candidates:
    """Candidates with the wall–ground junctions relabelled ``dihedral`` (see the module doc).

    Parameters
    ----------
    candidates : Candidates
        From :func:`pcassoc.association.candidates_from` with these ``facets``.
    facets : Facets
        Their facets (the facade facets' outlines give the feet).
    band_m : float
        Width of the junction, metres (> 0).

    Returns
    -------
    Candidates
        The same rows; ``surface`` and ``object_id`` changed on the junctions (a ground
        candidate in front of two walls goes to the first wall's object, in facet order).
    """
    if not (np.isfinite(band_m) and band_m > 0):
        raise InputError(f"dihedral band: expected a width > 0 m, got {band_m}")
    segments, rows = wall_feet(facets, band_m)
    surface = candidates.surface.copy()
    object_id = candidates.object_id.copy()
    if not len(segments) or not len(candidates):
        return dataclasses.replace(candidates, surface=surface, index={})
    ground = np.flatnonzero(candidates.surface == Surface.GROUND)
    roof = np.flatnonzero(candidates.surface == Surface.ROOF)
    trees = {name: cKDTree(candidates.xyz[rows_of, :2], **KDTREE_OPTIONS)
             for name, rows_of in (("ground", ground), ("roof", roof)) if len(rows_of)}
    # each facet's own candidates: a range of the candidates sorted by facet
    by_facet = np.argsort(candidates.facet_id, kind="stable")
    sorted_facet = candidates.facet_id[by_facet]
    taken = np.zeros(len(candidates), dtype=bool)
    for (a, b), row in zip(segments, rows):
        outward = facets.normal[row, :2]
        norm = float(np.hypot(*outward))
        if norm < 1e-6:
            continue
        outward = outward / norm
        middle = 0.5 * (a + b)
        reach = 0.5 * float(np.hypot(*(b - a)[:2])) + band_m

        def near(name: str, rows_of: np.ndarray) -> np.ndarray:
            if name not in trees:
                return rows_of[:0]
            found = rows_of[trees[name].query_ball_point(middle[:2], reach)]
            return found[_near_segment(candidates.xyz[found], a, b, outward, band_m)]

        if len(near("roof", roof)):
            continue  # the wall stands on a roof
        junction = near("ground", ground)
        junction = junction[~taken[junction]]
        facet = facets.facet_id[row]
        own = by_facet[np.searchsorted(sorted_facet, facet):
                       np.searchsorted(sorted_facet, facet, side="right")]
        foot_height = min(float(a[2]), float(b[2]))
        own = own[candidates.xyz[own, 2] <= foot_height + band_m]
        for part in (junction, own):
            surface[part] = Surface.DIHEDRAL
            object_id[part] = facets.object_id[row]
        taken[junction] = True
    return dataclasses.replace(candidates, surface=surface, object_id=object_id, index={})
