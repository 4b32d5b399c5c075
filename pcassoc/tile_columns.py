"""A tile's links as columns with canonical keys (:func:`link_columns`), what a tile job
returns and :mod:`pcassoc.tile_merge` turns back into one run's links.

A tile numbers its facets and objects its own way; the keys do not depend on the tile:
a facet's :attr:`~pcassoc.types.Facets.order_key` (4 integers) and an object's key of 3,
``(0, ix, iy)`` for a LiDAR building (its first raster cell) and ``(1, model object id,
0)`` for a city model's object.  Sorted, the keys number facets and objects as the
merged run does: the LiDAR's first, then the model's in its own order.
"""

from __future__ import annotations

import numpy as np

from .facets.groups import KIND_BUILDING, KIND_GROUND, KIND_MODEL
from .io.tile_index import TileIndex
from .types import Facets, Links

__all__ = ["OBJECT_KEY_WIDTH", "baseline_prefix", "facet_owners", "link_columns", "model_keys", "object_keys", "owned_keys",
           "prefixed", "with_prefix"]

#: integers in an object's canonical key
OBJECT_KEY_WIDTH = 3


def object_keys(facets: Facets) -> np.ndarray:
    """(max object id + 1, 3) the canonical key of each of the facets' objects (module
    doc); rows of ids no facet has are zeros."""
    table = np.zeros((int(facets.object_id.max(initial=-1)) + 1, OBJECT_KEY_WIDTH),
                     dtype=np.int64)
    keys = facets.order_key
    lidar = (facets.object_id >= 0) & (keys[:, 0] != KIND_MODEL)
    table[facets.object_id[lidar], 1:] = keys[lidar, 1:3]
    model = (facets.object_id >= 0) & (keys[:, 0] == KIND_MODEL)
    table[facets.object_id[model], 0] = 1
    table[facets.object_id[model], 1] = keys[model, 2]
    return table


def facet_owners(facets: Facets | None, index: TileIndex,
                 index_cell_m: tuple[float, float]) -> np.ndarray | None:
    """(M,) the tile holding each LiDAR facet's canonical cell (it owns the facet and its
    object), −1 for a city model's surfaces; ``index_cell_m`` the facet step's building
    and ground raster cells."""
    if facets is None or not len(facets):
        return None
    keys = facets.order_key
    building_cell, ground_cell = index_cell_m
    cell = np.where(keys[:, :1] == KIND_GROUND, ground_cell, building_cell)
    owner = np.asarray(index.owner_of((keys[:, 1:3] + 0.5) * cell), dtype=np.int64)
    return np.where(keys[:, 0] == KIND_MODEL, -1, owner)


def model_keys(facets: Facets, object_ids) -> tuple[np.ndarray, np.ndarray]:
    """The canonical keys of a whole city model's facets (M, 4) and of its objects
    ``object_ids`` (K, 3): the merge numbers them all, as a run over the model does."""
    objects = np.zeros((len(object_ids), OBJECT_KEY_WIDTH), dtype=np.int64)
    objects[:, 0] = 1
    objects[:, 1] = sorted(object_ids)
    return facets.order_key, objects


def link_columns(links: Links, facets: Facets | None, decided: np.ndarray | None,
                 owner_of_facet: np.ndarray | None) -> dict[str, np.ndarray]:
    """The per-scatterer link columns of a tile's ``links`` (N), with the facets'
    (``facets``, with order keys) and objects' canonical keys; ``decided`` (N,) the
    visibility tests' flags (or None); ``owner_of_facet`` (M,) the tile owning each facet
    (−1 for a city model's, which the merge numbers from the whole model)."""
    n = len(links)
    linked = links.status == "linked"
    facet_key = np.zeros((n, 4), dtype=np.int64)
    object_key = np.zeros((n, OBJECT_KEY_WIDTH), dtype=np.int64)
    on_facet = linked & (links.facet_id >= 0)
    # by the candidate's object, not its facet's: a dihedral is a ground point (of a
    # ground facet, or of none) that belongs to the wall's building
    on_object = linked & (links.object_id >= 0)
    facet_owner = np.full(n, -1, dtype=np.int64)
    if facets is not None and len(facets):
        facet_key[on_facet] = facets.order_key[links.facet_id[on_facet]]
        object_key[on_object] = object_keys(facets)[links.object_id[on_object]]
        facet_owner[on_facet] = owner_of_facet[links.facet_id[on_facet]]
    columns = {"linked": linked, "outside": links.reason == "outside_candidate_extent",
               "wall_in_gate": links.reason == "wall_in_gate_without_candidates",
               "xyz": links.xyz, "surface": links.surface,
               "bhattacharyya": links.bhattacharyya, "mahalanobis2": links.mahalanobis2,
               "runner_up_bhattacharyya": links.runner_up_bhattacharyya,
               "n_candidates": links.n_candidates, "has_facet": on_facet,
               "facet_key": facet_key, "has_object": on_object, "object_key": object_key,
               "facet_owner": facet_owner}
    if decided is not None:
        columns["visibility_decided"] = decided
        columns["hidden"] = links.reason == "no_visible_candidate_in_gate"
    if links.objects is not None:
        columns.update(_evidence_columns(links, facets))
    return columns


def owned_keys(facets: Facets | None, owner_of_facet: np.ndarray | None, tile: int
               ) -> tuple[np.ndarray, np.ndarray]:
    """The keys of the LiDAR facets (F, 4) and buildings (K, 3) whose canonical cell lies
    in ``tile`` (``owner_of_facet`` (M,) per facet)."""
    if facets is None or not len(facets):
        return np.zeros((0, 4), np.int64), np.zeros((0, OBJECT_KEY_WIDTH), np.int64)
    keys = facets.order_key
    mine = owner_of_facet == tile
    buildings = mine & (keys[:, 0] == KIND_BUILDING)
    objects = np.unique(keys[buildings, 1:3], axis=0)
    return keys[mine], np.column_stack([np.zeros(len(objects), np.int64), objects])


def _evidence_columns(links: Links, facets: Facets | None) -> dict[str, np.ndarray]:
    """The object evidence of a tile's links, its competing objects by canonical key
    (the tile's object numbers mean nothing in the merged run)."""
    evidence = links.objects
    competing = evidence.competing_object_id
    key = np.zeros((len(links), OBJECT_KEY_WIDTH), dtype=np.int64)
    building = competing >= 0
    if facets is not None and len(facets) and building.any():
        key[building] = object_keys(facets)[competing[building]]
    return {"object_probability": evidence.probability,
            "competing_probability": evidence.competing_probability,
            "competing_key": key, "competing_building": building,
            "competing_street": competing == -1, "has_evidence": evidence.object_id != -2}


def baseline_prefix(method: str, visible: bool) -> str:
    """The column prefix of a baseline method's links, under the visibility tests or
    linked to every candidate."""
    return f"baseline.{'visible' if visible else 'plain'}.{method}."


def with_prefix(columns: dict[str, np.ndarray], prefix: str) -> dict[str, np.ndarray]:
    """``columns`` under names ``prefix + name`` (a baseline's links beside the run's)."""
    return {prefix + name: values for name, values in columns.items()}


def prefixed(columns: dict[str, np.ndarray], prefix: str) -> dict[str, np.ndarray]:
    """The columns stored under ``prefix`` (:func:`with_prefix`), by their own names; ""
    gives every column (the run's own names are not prefixed)."""
    return {name[len(prefix):]: values for name, values in columns.items()
            if name.startswith(prefix)}
