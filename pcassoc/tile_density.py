"""The estimated surface prior of a tiled run, once for the whole scene.

``--surface-prior estimated`` weighs the object decision by each surface kind's scatterer
density λ_s, estimated from the scatterers (:mod:`pcassoc.association.surface_prior`): a
property of the scene, not of a tile.  A tiled run therefore makes a first pass over
every tile (:func:`density_part`: its targets, no link) that returns the tile's part of
the estimate: the areas of the candidates inside the tile's bounds per kind, and the
evidence of the sampled scatterers it owns; :func:`scene_densities` adds the parts up
and runs the estimate once.  The parts add up exactly (integer areas, exactly rounded
evidence), so λ is the merged run's bit for bit, and the second pass links every tile
with it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .association.link import gate_chi2
from .association.surface_prior import (densities_from_evidence, evidence, kind_area_quanta,
                                        sample_rows)
from .chain import scene_targets
from .constants import Surface
from .facets import voxel_downsample
from .facets.surfaces import ModelTargets
from .io import read_lidar
from .io.tile_index import TileIndex
from .run_options import AssociationOptions
from .tile_columns import facet_owners, owned_keys
from .types import Footprints, Scatterers

__all__ = ["DensityPart", "density_part", "sampled_in", "scene_densities"]


@dataclass(frozen=True)
class DensityPart:
    """One tile's part of the scene's surface densities: ``area_quanta`` (K,) int64 the
    candidates' areas inside the tile's bounds per kind
    (:func:`~pcassoc.association.surface_prior.kind_area_quanta`), ``evidence`` (s, K)
    of the sampled scatterers at positions ``sample`` (s,) of the scene's sample; the
    keys of the LiDAR facets (F, 4) and objects (K, 3) the tile owns
    (:func:`pcassoc.tile_columns.owned_keys`); ``error`` the one-line message of a failed
    tile."""

    number: int
    tile: str
    area_quanta: np.ndarray = field(default_factory=lambda: np.zeros(len(Surface), np.int64))
    sample: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    evidence: np.ndarray = field(default_factory=lambda: np.zeros((0, len(Surface))))
    facet_keys: np.ndarray = field(default_factory=lambda: np.zeros((0, 4), np.int64))
    object_keys: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.int64))
    error: str | None = None


def sampled_in(rows: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """For a job's scatterer ``rows`` (sorted input rows of a table of ``n``): the
    positions in the scene's sample of those sampled, and their indices among ``rows``."""
    sample = sample_rows(n)
    if not len(rows):
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    at = np.searchsorted(rows, sample)
    mine = (at < len(rows)) & (rows[np.minimum(at, len(rows) - 1)] == sample)
    return np.flatnonzero(mine), at[mine]


def density_part(number: int, tile: str, read_paths: list[str], bbox: tuple[float, ...],
                 scatterers: Scatterers, sample: np.ndarray, local: np.ndarray,
                 options: AssociationOptions, index: TileIndex,
                 index_cell_m: tuple[float, float], processes: int | None,
                 footprints: Footprints | None, model: ModelTargets | None) -> DensityPart:
    """Tile ``number``'s part (module doc): its points (``read_paths`` inside ``bbox``),
    facets and candidates as its link makes them; ``scatterers`` its own, ``local`` the
    indices among them of the sampled ones at ``sample`` in the scene's sample."""
    points = read_lidar(list(read_paths), crs=options.lidar_crs, bbox=bbox,
                        sigma_m=options.sigma_lidar_m)
    targets = scene_targets(voxel_downsample(points, options.voxel_m), scatterers, options,
                            model=model, footprints=footprints, processes=processes)
    candidates = targets.candidates
    inside = np.asarray(index.owner_of(candidates.xyz[:, :2]), dtype=np.int64) == number
    facet_keys, object_keys = owned_keys(
        targets.facets, facet_owners(targets.facets, index, index_cell_m), number)
    return DensityPart(number, tile, kind_area_quanta(candidates, inside), sample,
                       evidence(scatterers, candidates, local,
                                gate_chi2(options.gate_probability)),
                       facet_keys, object_keys)


def scene_densities(parts: list[DensityPart], n: int) -> np.ndarray:
    """(K,) the scene's densities from every tile's part (failed ones left out), for a
    table of ``n`` scatterers."""
    good = [p for p in parts if p.error is None]
    found = np.zeros((len(sample_rows(n)), len(Surface)))
    quanta = np.zeros(len(Surface), dtype=np.int64)
    for part in good:
        found[part.sample] = part.evidence
        quanta += part.area_quanta
    return densities_from_evidence(found, quanta)
