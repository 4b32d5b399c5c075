"""The background points of a scene: gathered and labelled, then thinned.

Background points are the LiDAR points (labelled by their facet's surface kind when a
facet member, else by LAS class name) and the facet points that are no LiDAR point
(sampled on reconstructed facades), or the facet members alone when there is no LiDAR.
They are thinned deterministically to at most ``max_points``: every point within the gate
reach of a scatterer is kept first (the candidates the ellipsoid views show; an even
stride through them if there are too many), the rest of the budget is an even stride
through the others, and the kept points stay in their input order.  All coordinates in
the run's projected CRS, metres.
"""

from __future__ import annotations

import numpy as np

from ..types import Facets, Points
from .point_labels import class_names

__all__ = ["background_from_files", "background_from_results", "thin"]


def background_from_results(points: Points | None, facets: Facets | None
                            ) -> tuple[np.ndarray, np.ndarray]:
    """(P, 3) float64 background points (m) and their (P,) str labels, before thinning:
    the LiDAR ``points`` then the facet points sampled on reconstructed facades, or the
    facet points alone when ``points`` is None."""
    member_label = None
    if facets is not None:
        member_label = facets.surface_labels()[facets.point_facet].astype(str)
    if points is None:
        if facets is None:
            return np.zeros((0, 3)), np.zeros(0, str)
        return np.asarray(facets.point_xyz, dtype=np.float64), member_label
    label = class_names(points.classification).astype(object)
    xyz = np.asarray(points.xyz, dtype=np.float64)
    if facets is None:
        return xyz, label.astype(str)
    scanned = facets.point_source >= 0
    # the first facet of a point that is a member of several wins (as in the file path)
    source = facets.point_source[scanned]
    first = np.unique(source, return_index=True)[1]
    label[source[first]] = member_label[scanned][first]
    sampled = ~scanned
    return (np.concatenate([xyz, facets.point_xyz[sampled]]),
            np.concatenate([label, member_label[sampled]]).astype(str))




def background_from_files(points: Points | None, members: dict | None
                          ) -> tuple[np.ndarray, np.ndarray]:
    """As :func:`background_from_results`, with the members of a ``facet_points.ply``
    (:func:`~pcassoc.plot.facet_ply_reader.read_facet_points_ply`) matched to the tile
    points by their exact coordinates."""
    if points is None:
        if members is None:
            return np.zeros((0, 3)), np.zeros(0, str)
        return members["xyz"], members["surface"]
    xyz = np.asarray(points.xyz, dtype=np.float64)
    label = class_names(points.classification).astype(object)
    if members is None:
        return xyz, label.astype(str)
    # exact float64 coordinates identify a scanned member with its tile point
    key = np.ascontiguousarray(xyz).view(np.dtype((np.void, 24))).ravel()
    member_key = np.ascontiguousarray(members["xyz"]).view(np.dtype((np.void, 24))).ravel()
    order = np.argsort(key, kind="stable")
    at = np.searchsorted(key[order], member_key)
    at = np.minimum(at, max(len(key) - 1, 0))
    found = (key[order][at] == member_key) if len(key) else np.zeros(len(member_key), bool)
    rows = order[at[found]]
    first = np.unique(rows, return_index=True)[1]
    label[rows[first]] = members["surface"][found][first]
    return (np.concatenate([xyz, members["xyz"][~found]]),
            np.concatenate([label, members["surface"][~found]]).astype(str))


def _reach_m(cov: np.ndarray, gate_probability: float) -> np.ndarray:
    """(N,) radius (m) of each scatterer's gate ellipsoid: √(χ²₃ quantile · λ_max(Q))."""
    from ..association.link import gate_chi2  # here: the link module loads its kernels

    if not len(cov):
        return np.zeros(0)
    largest = np.linalg.eigvalsh(0.5 * (cov + np.swapaxes(cov, 1, 2)))[:, -1]
    return np.sqrt(gate_chi2(gate_probability) * np.clip(np.nan_to_num(largest), 0, None))


def _stride(rows: np.ndarray, budget: int) -> np.ndarray:
    """At most ``budget`` of ``rows``, evenly spread (first kept)."""
    if len(rows) <= budget:
        return rows
    if budget == 0:
        return rows[:0]
    return rows[np.floor(np.arange(budget) * (len(rows) / budget)).astype(np.int64)]


def thin(xyz: np.ndarray, ps_xyz: np.ndarray, ps_cov: np.ndarray, gate_probability: float,
         max_points: int) -> np.ndarray:
    """Sorted rows of ``xyz`` ((P, 3), m) to keep, at most ``max_points``: those within
    gate reach of a scatterer (``ps_xyz`` (N, 3) m, ``ps_cov`` (N, 3, 3) m²) first."""
    n = len(xyz)
    if n <= max_points:
        return np.arange(n)
    near = np.zeros(n, dtype=bool)
    finite = np.isfinite(ps_xyz).all(axis=1)
    if finite.any():
        from scipy.spatial import cKDTree

        from ..constants import KDTREE_OPTIONS

        # a 0.5 m allowance for the candidates' own precision (LiDAR σ is ~0.1 m)
        reach = _reach_m(ps_cov[finite], gate_probability) + 0.5
        tree = cKDTree(xyz, **KDTREE_OPTIONS)
        for hits in tree.query_ball_point(ps_xyz[finite], reach):
            near[hits] = True
    close = _stride(np.flatnonzero(near), max_points)
    far = _stride(np.flatnonzero(~near), max_points - len(close))
    return np.sort(np.concatenate([close, far]))
