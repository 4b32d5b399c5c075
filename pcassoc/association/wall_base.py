"""Wall-base semantics: the wall–ground junction of every wall is a ``dihedral`` surface of the
wall's building (docs/method.md §4).

The strongest scatterer of a facade is the double bounce between the wall and the ground in
front of it; its phase centre lies at the wall's foot. Its motion is the building's (the
bounce needs the wall), but the candidates nearest to it are ground points, whose object is
the street. So the candidates of the junction are relabelled: the ground candidates in front
of a wall's foot (horizontally within ``band_m`` of the foot segment, on the outward side,
and within ``band_m`` of its height) and the wall's own candidates within ``band_m`` above
its foot get the surface :attr:`~pcassoc.constants.Surface.DIHEDRAL` and the wall's object.
The ground's band starts where the ground in front of the foot starts
(:func:`_hidden_strip_m`): an airborne scan sees none under an overhang.
They keep their facet (a ground point stays a point of the ground facet, and is seen or
hidden as one: the ground in front of a wall that faces away from the sensor lies in the
building's own radar shadow). A wall whose foot stands on a roof (a party wall above a lower
neighbour, a dormer) is no wall–ground junction: when roof candidates lie within the band of
its foot it is left alone.

Facets from LiDAR and from city models alike: a facade facet's foot is the part of its
outline ring at its lowest height (edges with both ends within ``band_m`` of it).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import shapely
from scipy.spatial import cKDTree

from .._numba import numba
from ..constants import KDTREE_OPTIONS, Surface
from ..errors import InputError
from ..facets.roof_surroundings import medians as _medians
from ..types import Candidates, Facets, Walls
from .foot_band import pairs_in_band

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
    # walls within reach of a scatterer: its gate's largest semi-axis plus the wall's
    # size around its centre (bounds the (N, W) work to the walls nearby)
    centre = np.array([ring.mean(axis=0) for ring in walls.outline])
    size = np.array([np.linalg.norm(ring - ring.mean(axis=0), axis=1).max()
                     for ring in walls.outline])
    reach = np.sqrt(chi2 * np.linalg.eigvalsh(cov)[:, -1])
    tree = cKDTree(centre, **KDTREE_OPTIONS)
    for start in range(0, len(xyz), _GATE_CHUNK):
        rows = np.arange(start, min(start + _GATE_CHUNK, len(xyz)))
        near = tree.query_ball_point(xyz[rows], reach[rows] + size.max())
        nearby = np.unique(np.concatenate([np.asarray(k, dtype=np.int64) for k in near]
                                          + [np.zeros(0, np.int64)]))
        if len(nearby):
            found = _walls_in_gate(xyz[rows], cov[rows], walls, nearby, chi2)
            out[rows] = np.where(found >= 0, nearby[np.maximum(found, 0)], -1)
    return out


#: scatterers tested against the walls at a time
_GATE_CHUNK = 1024


def _walls_in_gate(xyz: np.ndarray, cov: np.ndarray, walls: Walls, which: np.ndarray,
                   chi2: float) -> np.ndarray:
    """:func:`walls_in_gate` over the walls ``which``: (N,) index into ``which``, -1."""
    out = np.full(len(xyz), -1, dtype=np.int64)
    n = walls.normal[which]                              # (W, 3)
    signed = xyz @ n.T + walls.offset_m[which][None, :]  # (N, W) n · μ + d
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
        ring = walls.outline[which[w]]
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


#: Widest strip in front of a wall foot that the band skips for want of ground points,
#: metres: roofs overhang their walls by 0.3–0.6 m and hide the ground under them from an
#: airborne scanner.
MAX_HIDDEN_M = 1.0
#: Foot segments are cut into pieces this long (metres) to find the first ground in front.
_PIECE_M = 0.5


def _hidden_strip_m(xyz: np.ndarray, ground: np.ndarray, segment: np.ndarray,
                    distance: np.ndarray, segments: np.ndarray,
                    area_m2: np.ndarray | None) -> np.ndarray:
    """(S,) width of the strip in front of each foot segment where the LiDAR has no ground,
    metres (0 … :data:`MAX_HIDDEN_M`).

    Per piece of :data:`_PIECE_M` along the segment, the nearest ground candidate in front
    (``ground`` rows of ``xyz``, their ``segment`` and horizontal ``distance``); the
    segment's strip is
    the median over its pieces, less half the local point spacing (sqrt of the candidates'
    area), so that ground seen up to the foot gives 0.  The junction is then the ground
    within the band beyond that strip: a wall on a footprint under a 0.4 m overhang
    reaches the first ground the scan saw, as a wall reconstructed at the eaves does.
    """
    hidden = np.zeros(len(segments))
    if not len(ground):
        return hidden
    length = np.hypot(*(segments[:, 1, :2] - segments[:, 0, :2]).T)
    a = segments[segment, 0, :2]
    along = np.einsum("ki,ki->k", xyz[ground, :2] - a, (segments[segment, 1, :2] - a)
                      ) / np.maximum(length[segment], 1e-9)
    piece = np.floor(np.clip(along, 0.0, length[segment]) / _PIECE_M).astype(np.int64)
    key = segment * (int(piece.max()) + 1) + piece
    nearest = _nearest_of_each(key, distance)  # the nearest ground of each piece
    spacing = np.sqrt(area_m2[ground[nearest]]) if area_m2 is not None else 0.0
    gap = distance[nearest] - spacing / 2
    median, counts = _medians(segment[nearest], gap, len(segments))
    some = counts > 0
    hidden[some] = np.clip(median[some], 0.0, MAX_HIDDEN_M)
    return hidden


#: Largest key range :func:`_nearest_of_each` takes in one table (beyond: a sort)
_MAX_KEYS = 1 << 26


def _nearest_of_each(key: np.ndarray, distance: np.ndarray) -> np.ndarray:
    """The row of the smallest ``distance`` of each distinct ``key`` (K,) (ties: the first
    row), in increasing key order: what a stable sort by (key, distance) puts first of
    each key, in one pass over a table of the key range (0.8 s of sorting for 2.2 M ground
    pairs on a 1 km² tile, 10 ms this way)."""
    if not len(key):
        return np.zeros(0, dtype=np.int64)
    if int(key.max()) >= _MAX_KEYS:  # a regional extent's sparse keys: sorted
        order = np.lexsort((distance, key))
        first = np.ones(len(order), dtype=bool)
        first[1:] = key[order][1:] != key[order][:-1]
        return order[first]
    best = _nearest_table(key, distance, int(key.max()) + 1)
    return best[best >= 0]


@numba.njit(cache=True, nogil=True)
def _nearest_table(key, distance, n_keys):
    best = np.full(n_keys, -1, dtype=np.int64)
    for row in range(len(key)):
        k = key[row]
        if best[k] < 0 or distance[row] < distance[best[k]]:
            best[k] = row
    return best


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
        candidate in front of two walls goes to the nearer wall's object).
    """
    if not (np.isfinite(band_m) and band_m > 0):
        raise InputError(f"dihedral band: expected a width > 0 m, got {band_m}")
    segments, rows = wall_feet(facets, band_m)
    surface = candidates.surface.copy()
    object_id = candidates.object_id.copy()
    outward = facets.normal[rows, :2] if len(rows) else np.zeros((0, 2))
    norm = np.hypot(outward[:, 0], outward[:, 1])
    keep = norm > 1e-6
    segments, rows, outward = segments[keep], rows[keep], outward[keep] / norm[keep, None]
    if not len(segments) or not len(candidates):
        return dataclasses.replace(candidates, surface=surface, index={})
    xyz = candidates.xyz
    # a foot with roof candidates in its band stands on a roof: no junction
    _, on_roof, _ = pairs_in_band(xyz, np.flatnonzero(candidates.surface == Surface.ROOF),
                                     segments, outward, band_m)
    standing = np.ones(len(segments), dtype=bool)
    standing[on_roof] = False
    # ground in front of a standing foot, beyond the strip an overhang hides: the nearest
    # such foot's building (ties: the first in facet order)
    ground, segment, distance = pairs_in_band(
        xyz, np.flatnonzero(candidates.surface == Surface.GROUND), segments, outward,
        band_m + MAX_HIDDEN_M)
    hidden = _hidden_strip_m(xyz, ground, segment, distance, segments, candidates.area_m2)
    keep = standing[segment] & (distance <= hidden[segment] + band_m)
    ground, segment, distance = ground[keep], segment[keep], distance[keep]
    order = np.lexsort((segment, distance, ground))
    ground, segment = ground[order], segment[order]
    first = np.ones(len(ground), dtype=bool)
    first[1:] = ground[1:] != ground[:-1]
    junction, segment = ground[first], segment[first]
    surface[junction] = Surface.DIHEDRAL
    object_id[junction] = facets.object_id[rows[segment]]
    # the wall's own lowest strip, above each standing foot (only the candidates of those
    # walls sorted by facet, not every candidate of the tile)
    walled = np.flatnonzero(np.isin(candidates.facet_id, facets.facet_id[rows[standing]]))
    by_facet = walled[np.argsort(candidates.facet_id[walled], kind="stable")]
    sorted_facet = candidates.facet_id[by_facet]
    for (a, b), row in zip(segments[standing], rows[standing]):
        facet = facets.facet_id[row]
        own = by_facet[np.searchsorted(sorted_facet, facet):
                       np.searchsorted(sorted_facet, facet, side="right")]
        own = own[xyz[own, 2] <= min(float(a[2]), float(b[2])) + band_m]
        surface[own] = Surface.DIHEDRAL
        object_id[own] = facets.object_id[row]
    return dataclasses.replace(candidates, surface=surface, object_id=object_id, index={})
