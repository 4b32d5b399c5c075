"""One run's links from its tiles' outcomes (:func:`merge_outcomes`).

Each tile job (:func:`pcassoc.tiling.run_tile_job`) returns its scatterers' link columns
with the canonical keys of the facets and objects they reached and of those it owns; here
the keys of all tiles are numbered once (sorted), so facet and object ids, the object
evidence and the visibility flags come out as a merged run's.
"""

from __future__ import annotations

import logging
from typing import NamedTuple

import numpy as np

from .chain import with_visibility_decided
from .run_options import AssociationOptions
from .tile_cache import TileOutcome
from .tile_columns import OBJECT_KEY_WIDTH, prefixed
from .types import Links, ObjectEvidence, Scatterers

__all__ = ["Merged", "merge_outcomes"]


class Merged(NamedTuple):
    """The run's ``links`` (input order), the ``failed`` tiles' outcomes and the number
    of LiDAR objects (``lidar_objects``: a city model's are numbered after them)."""

    links: Links
    failed: list[TileOutcome]
    lidar_objects: int

# the tiled run's logger: its lines read as the tiled run's on the command line
log = logging.getLogger("pcassoc.tiling")


def _merged_evidence(outcomes: list, n: int, object_id: np.ndarray,
                     object_table: np.ndarray, prefix: str) -> ObjectEvidence | None:
    """The object evidence of the merged run from the tiles' columns, or None when the
    tiles carry none."""
    good = [o for o in outcomes if o.error is None]
    if not good or prefix + "object_probability" not in good[0].columns:
        return None
    probability, competing_probability = np.full(n, np.nan), np.full(n, np.nan)
    competing = np.full(n, -2, dtype=np.int64)
    has = np.zeros(n, dtype=bool)
    buildings, keys = [np.zeros(0, np.int64)], [np.zeros((0, OBJECT_KEY_WIDTH), np.int64)]
    for outcome in good:
        c, rows = prefixed(outcome.columns, prefix), outcome.rows
        probability[rows] = c["object_probability"]
        competing_probability[rows] = c["competing_probability"]
        has[rows] = c["has_evidence"]
        numbered = np.full(len(rows), -2, dtype=np.int64)
        numbered[c["competing_street"]] = -1
        competing[rows] = numbered
        buildings.append(rows[c["competing_building"]])
        keys.append(c["competing_key"][c["competing_building"]])
    # the tiles' rows are disjoint: their buildings are numbered in one lookup
    ranked = _rank(np.concatenate(keys), object_table)
    competing[np.concatenate(buildings)] = np.where(ranked >= 0, ranked, -2)  # not found
    return ObjectEvidence(np.where(has, object_id, -2), probability, competing,
                          competing_probability, np.full(n, -1, dtype=np.int64))


def _rank(keys: np.ndarray, table: np.ndarray) -> np.ndarray:
    """(N,) row of each key (N, k) in the unique ``table`` (T, k), −1 if absent.

    One sort of table and keys together (integer rows, lexicographic): equal rows are
    neighbours, so each group of equal rows takes the table row among them, if any."""
    if not len(keys) or not len(table):
        return np.full(len(keys), -1, dtype=np.int64)
    rows = np.concatenate([table, keys]).astype(np.int64, copy=False)
    order = np.lexsort(rows.T[::-1])
    ordered = rows[order]
    group = np.empty(len(rows), dtype=np.int64)
    group[order] = np.cumsum(np.r_[True, (ordered[1:] != ordered[:-1]).any(axis=1)]) - 1
    row_of_group = np.full(group.max() + 1, -1, dtype=np.int64)
    row_of_group[group[:len(table)]] = np.arange(len(table))
    return row_of_group[group[len(table):]]


def merge_outcomes(outcomes: list[TileOutcome], scatterers: Scatterers,
                   options: AssociationOptions, crs,
                   known: tuple[np.ndarray, np.ndarray] | None = None, *, prefix: str = "",
                   method: str | None = None, visibility: bool | None = None) -> Merged:
    """One :class:`Links` in input order from the tiles' outcomes; failed tiles' scatterers
    are ``unlinked`` with reason ``tile_failed``.

    ``known``: the keys of facets (F, 4) and objects (K, 3) numbered whether or not a
    tile owns them (a city model's: :func:`pcassoc.tile_columns.model_keys`); ``prefix``
    the columns of a baseline (:func:`pcassoc.tile_columns.baseline_prefix`) linked with
    ``method`` (default the run's), with the visibility flags when ``visibility``
    (default the run's).
    """
    method = options.method if method is None else method
    visibility = options.visibility if visibility is None else visibility
    n = len(scatterers)
    xyz = np.full((n, 3), np.nan)
    surface = np.zeros(n, np.uint8)
    floats = {k: np.full(n, np.nan) for k in ("bhattacharyya", "mahalanobis2",
                                              "runner_up_bhattacharyya")}
    count = np.zeros(n, np.int64)
    facet_key = np.zeros((n, 4), np.int64)
    object_key = np.zeros((n, OBJECT_KEY_WIDTH), np.int64)
    has_facet = np.zeros(n, bool)
    has_object = np.zeros(n, bool)
    facet_owner = np.full(n, -1, np.int64)
    reason = np.full(n, "no_candidate_in_gate", dtype=object)
    linked = np.zeros(n, bool)
    decided = np.zeros(n, bool) if visibility else None
    failed = [o for o in outcomes if o.error is not None]
    for outcome in outcomes:
        rows = outcome.rows
        if outcome.error is not None:
            reason[rows] = "tile_failed"
            continue
        c = prefixed(outcome.columns, prefix)
        linked[rows] = c["linked"]
        reason[rows[c["outside"]]] = "outside_candidate_extent"
        reason[rows[c["wall_in_gate"]]] = "wall_in_gate_without_candidates"
        xyz[rows] = c["xyz"]
        surface[rows] = c["surface"]
        for key in floats:
            floats[key][rows] = c[key]
        count[rows] = c["n_candidates"]
        facet_key[rows] = c["facet_key"]
        object_key[rows] = c["object_key"]
        has_facet[rows] = c["has_facet"]
        has_object[rows] = c["has_object"]
        facet_owner[rows] = c["facet_owner"]
        if decided is not None:
            decided[rows] = c["visibility_decided"]
            reason[rows[c["hidden"]]] = "no_visible_candidate_in_gate"
    reason[linked] = ""
    good = [o for o in outcomes if o.error is None]
    # a facet whose owner tile ran no job (no scatterers of its own, or failed) is numbered
    # from the keys the links carry; one the owner ran without finding it is a building
    # cut by the halo (below)
    ran = np.array([o.number for o in good], dtype=np.int64)
    orphan = has_facet & ~np.isin(facet_owner, ran)
    facets_known, objects_known = known if known is not None else (
        np.zeros((0, 4), np.int64), np.zeros((0, OBJECT_KEY_WIDTH), np.int64))
    facet_table = np.unique(np.concatenate([o.owned_facet_keys for o in good]
                                           + [facet_key[orphan], facets_known]), axis=0)
    object_table = np.unique(np.concatenate([o.owned_object_keys for o in good]
                                            + [object_key[orphan & has_object],
                                               objects_known]), axis=0)
    facet_id = np.where(has_facet, _rank(facet_key, facet_table), -1)
    object_id = np.where(has_object, _rank(object_key, object_table), -1)
    lost = (has_facet & (facet_id < 0)) | (has_object & (object_id < 0))
    if lost.any():
        log.warning("%d links reached a facet its owner tile did not find (a building "
                    "larger than the halo?); their facet/object ids are -1", int(lost.sum()))
    minus = np.full(n, -1, np.int64)
    if decided is not None:  # as pcassoc.workflow.linked_visibly carries it
        scatterers = with_visibility_decided(scatterers, decided)
    links = Links(
        scatterers=scatterers, method=method,
        gate_probability=options.gate_probability,
        status=np.where(linked, "linked", "unlinked").astype(object), reason=reason,
        candidate=minus.copy(), runner_up=minus.copy(), xyz=xyz, facet_id=facet_id,
        object_id=object_id, surface=surface, bhattacharyya=floats["bhattacharyya"],
        mahalanobis2=floats["mahalanobis2"],
        runner_up_bhattacharyya=floats["runner_up_bhattacharyya"], n_candidates=count,
        crs=crs, objects=_merged_evidence(outcomes, n, object_id, object_table, prefix),
        decide=options.decide)
    return Merged(links, failed, int((object_table[:, 0] == 0).sum()))
