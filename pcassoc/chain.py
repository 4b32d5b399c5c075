"""From points to links: the one chain a whole run and each tile of a tiled run go through.

:func:`link_scene` takes LiDAR points (downsampled), a city model's targets and footprints
(any of them), checks the scatterers' heights against the surface, makes the facets (walls
on the footprints when given), the candidates (facet members, remaining points, the
model's sampled surfaces), and links the scatterers, through the visibility tests when
asked.  :func:`pcassoc.workflow.associate` runs it on the whole scene and
:func:`pcassoc.tiling.run_tile_job` on each tile with its halo, so whatever a run does, a
tile does the same way.
"""

from __future__ import annotations

import ctypes
import dataclasses
from dataclasses import dataclass, field

import numpy as np

from .association import candidates_from, link
from .association.vertical import check_vertical
from .constants import DEFAULT_LIDAR_SIGMA_M
from .facets import extract_facets
from .facets.footprint_walls import FootprintCheck, footprint_check
from .facets.object_footprints import ObjectFootprints, object_footprints
from .facets.surfaces import ModelTargets
from .report import facets_summary, footprints_summary
from .run_options import AssociationOptions
from .types import Candidates, Facets, Footprints, Links, Points, Scatterers

__all__ = ["SceneLinks", "SceneTargets", "baseline_links", "footprints_meeting", "link_candidates",
           "link_scene", "linked_visibly", "resolution_cell_m", "scene_targets",
           "shifted_objects",
           "with_visibility_decided"]


@dataclass(frozen=True)
class SceneLinks:
    """What :func:`link_scene` made.

    ``links`` of every scatterer; ``candidates``; ``facets`` (LiDAR facets and the model's
    surfaces) when kept, else None; ``model`` the city model's targets with their object
    ids after the LiDAR's (or None); ``footprint_check`` how the footprints matched the
    LiDAR buildings (or None); ``visibility`` the
    :class:`~pcassoc.association.visible_link.VisibleLinks` of a run with the visibility
    tests (or None); ``report`` printable lines (height check, facets, footprints, model,
    visibility).
    """

    links: Links
    candidates: Candidates
    facets: Facets | None
    model: ModelTargets | None
    footprint_check: FootprintCheck | None
    visibility: object | None
    report: list[str] = field(default_factory=list)
    #: each object's footprint (:mod:`pcassoc.facets.object_footprints`), when the
    #: scatterers have displacement series (for ``objects.gpkg``), else None
    object_footprints: ObjectFootprints | None = None


def link_scene(points: Points | None, scatterers: Scatterers, options: AssociationOptions,
               *, model: ModelTargets | None = None, footprints: Footprints | None = None,
               keep_facets: bool = True, facet_visibility: bool = True,
               object_outlines: bool = True,
               processes: int | None = None, progress: bool = False,
               surface_density: np.ndarray | None = None) -> SceneLinks:
    """Link ``scatterers`` to the candidates of ``points`` (downsampled already, in the
    scatterers' CRS), the city ``model`` and the ``footprints`` (read in that CRS), as
    ``options`` say.

    ``keep_facets``: False drops the facets before linking (the candidates hold copies of
    their members, and the link's search grid needs the memory: gigabytes on a 20 M-point
    tile); runs with the visibility tests keep them (they are the occluders).
    ``facet_visibility``: with the visibility tests, also each facet's shadow and layover
    per track (for ``facet_visibility.csv``).  ``object_outlines``: the objects'
    footprints too, when the scatterers have series (for ``objects.gpkg``; a tile's job,
    whose facets are not kept, has no use for them).  ``processes``: the facet step's (None: every
    core).  ``surface_density``: (K,) the estimated surface prior's densities, given (a
    tiled run's, for the whole scene) rather than estimated from ``scatterers``.
    """
    targets = scene_targets(points, scatterers, options, model=model,
                            footprints=footprints, processes=processes, progress=progress,
                            surface_density=surface_density)
    candidates, facets, report = targets.candidates, targets.facets, targets.report
    model, check = targets.model, targets.footprint_check
    # no reference to the facets may outlive this unless they are kept: their members
    # (1.9 GiB on a 1 km² tile) would otherwise stay beside the link's search grid
    del targets
    outlines = (object_footprints(facets) if object_outlines and facets is not None
                and scatterers.series is not None else None)
    if not (keep_facets or options.visibility):
        facets = None
    seen = None
    if options.visibility:
        links, seen = linked_visibly(scatterers, candidates, facets, points, options,
                                     progress, facet_visibility)
        report.append(seen.summary())
    else:
        links = link(scatterers, candidates, method=options.method,
                     gate_probability=options.gate_probability, progress=progress,
                     decide=options.decide)
    return SceneLinks(links, candidates, facets, model, check, seen, report, outlines)


@dataclass(frozen=True)
class SceneTargets:
    """What :func:`scene_targets` made: the ``candidates``, the ``facets`` (LiDAR facets
    and the model's surfaces, or None), the ``model`` with its object ids after the
    LiDAR's (or None), the ``footprint_check`` (or None) and the ``report`` lines."""

    candidates: Candidates
    facets: Facets | None
    model: ModelTargets | None
    footprint_check: FootprintCheck | None
    report: list[str]


def scene_targets(points: Points | None, scatterers: Scatterers, options: AssociationOptions,
                  *, model: ModelTargets | None = None, footprints: Footprints | None = None,
                  processes: int | None = None, progress: bool = False,
                  surface_density: np.ndarray | None = None) -> SceneTargets:
    """The first half of :func:`link_scene`: the height check of ``scatterers``, the
    facets, the city model's surfaces and the candidates (arguments as there)."""
    report: list[str] = []
    if options.vertical_check:
        surface = points if points is not None else _model_points(model)
        report.append(check_vertical(
            scatterers, surface, tolerance_m=options.vertical_tolerance_m,
            surface_name="LiDAR" if points is not None else "city-model").summary())
    facets = check = None
    if points is not None and options.facets is not None:
        footprints = footprints_meeting(footprints, points) if footprints is not None else None
        facets = extract_facets(points, options.facets, progress=progress,
                                processes=processes, footprints=footprints)
        _release_free_heap()
        report.append(facets_summary(facets, points.classification))
        if footprints is not None:
            check = footprint_check(facets, footprints)
            report.append(footprints_summary(check))
    if model is not None:
        first = int(facets.object_id.max()) + 1 if facets is not None and len(facets) else 0
        model = shifted_objects(model, max(first, 0))
        report.append(f"city model {model.source}: {len(model.facets)} surfaces of "
                      f"{len(model.object_names)} objects, "
                      f"{len(model.facets.point_xyz):,} sampled candidate points")
        facets = model.facets if facets is None else Facets.concatenate([facets,
                                                                         model.facets])
    candidates = link_candidates(points, facets, options, surface_density)
    return SceneTargets(candidates, facets, model, check, report)


def _release_free_heap() -> None:
    """Hand the C heap's free pages back to the system (glibc's ``malloc_trim``; a no-op
    elsewhere).

    The facet step's many arrays below glibc's mmap threshold come from the heap, and once
    freed they stay resident there, fragmented, where the far larger (mmapped) arrays of
    the candidates and of the search grid never reuse them: 1.9 GiB free in the heap after
    the facets of a 1 km² tile, a third of the run's memory then.
    """
    try:
        trim = ctypes.CDLL(None).malloc_trim
    except (AttributeError, OSError, TypeError):  # not glibc
        return
    trim.argtypes, trim.restype = [ctypes.c_size_t], ctypes.c_int
    trim(0)


def baseline_links(scatterers: Scatterers, candidates: Candidates, facets: Facets | None,
                   points: Points | None, options: AssociationOptions, links: Links,
                   seen) -> tuple[dict[str, Links], dict[str, Links] | None]:
    """The links of the run's method (``links``) and of ``options.compare``, every method
    on the same candidates, by method: under the same visibility tests (``seen``, the run's
    :class:`~pcassoc.association.visible_link.VisibleLinks`) when the run has them, then
    also all of them linked to every candidate (else None)."""
    methods = (options.method, *options.compare)

    def plain(method: str) -> Links:
        return link(scatterers, candidates, method=method,
                    gate_probability=options.gate_probability, decide=options.decide)

    if seen is None:
        return {m: links if m == options.method else plain(m) for m in methods}, None
    from .association.visible_link import link_visible

    visible = {m: links if m == options.method else link_visible(
        scatterers, candidates, facets, points, method=m,
        gate_probability=options.gate_probability, tracks=seen.tracks,
        decide=options.decide).links
        for m in methods}
    return visible, {m: plain(m) for m in methods}


def footprints_meeting(footprints: Footprints, points: Points) -> Footprints:
    """The footprints that meet the points' extent (plan view): those beyond it are not
    the cloud's to confirm or contradict."""
    if not len(points.xyz):
        return footprints.subset(np.zeros(len(footprints), dtype=bool))
    low, high = points.xyz[:, :2].min(axis=0), points.xyz[:, :2].max(axis=0)
    return footprints.meeting(*low, *high)


def shifted_objects(model: ModelTargets, first: int) -> ModelTargets:
    """The model's targets with object ids from ``first`` on (apart from the LiDAR's)."""
    object_id = np.where(model.facets.object_id >= 0, model.facets.object_id + first, -1)
    return dataclasses.replace(
        model, facets=dataclasses.replace(model.facets, object_id=object_id),
        object_names={k + first: v for k, v in model.object_names.items()})


def _model_points(model: ModelTargets) -> Points:
    """The model's sampled surface points as a point cloud (for the height check)."""
    n = len(model.facets.point_xyz)
    return Points(model.facets.point_xyz, np.zeros(n, np.uint8),
                  np.full(n, DEFAULT_LIDAR_SIGMA_M), np.zeros(n, np.int32), (model.source,),
                  model.facets.crs)


def link_candidates(points: Points | None, facets: Facets | None,
                    options: AssociationOptions,
                    surface_density: np.ndarray | None = None) -> Candidates:
    """The candidates of ``points`` and ``facets`` as ``options`` link them: curbs
    labelled or not, the surface prior estimated at link time (or its densities given,
    ``surface_density`` (K,)) or not (a tiled run's job calls this too, so a tile is
    linked like a whole run)."""
    candidates = candidates_from(points, facets, curbs=options.curbs)
    if options.surface_prior == "estimated":
        candidates = dataclasses.replace(candidates, estimate_surface_density=True,
                                         surface_density=surface_density)
    return candidates


def linked_visibly(scatterers: Scatterers, candidates: Candidates, facets: Facets | None,
                   points: Points | None, options: AssociationOptions,
                   progress: bool = False, facet_visibility: bool = True):
    """:func:`~pcassoc.association.visible_link.link_visible`, with the per-scatterer
    ``visibility_decided`` column (``1`` where the tests removed the candidate that would
    otherwise have won, else ``0``) added to the carried-along columns; and the
    :class:`~pcassoc.association.visible_link.VisibleLinks` (counts, facets' shadow and
    layover per track)."""
    from .association.visible_link import link_visible

    found = link_visible(scatterers, candidates, facets, points, method=options.method,
                         gate_probability=options.gate_probability, progress=progress,
                         resolution_cell_m=(resolution_cell_m(options)
                                            if facet_visibility else None),
                         decide=options.decide)
    flagged = with_visibility_decided(found.links.scatterers, found.decided)
    return dataclasses.replace(found.links, scatterers=flagged), found


def with_visibility_decided(scatterers: Scatterers, decided: np.ndarray) -> Scatterers:
    """``scatterers`` with the carried-along ``visibility_decided`` column: ``1`` where
    (N,) ``decided`` (the visibility tests removed the would-be winner), else ``0``."""
    return dataclasses.replace(scatterers, extra={
        **scatterers.extra, "visibility_decided": np.where(decided, "1", "0").astype(object)})


def resolution_cell_m(options: AssociationOptions) -> tuple[float, float]:
    """(slant range, azimuth) resolution of the run's sensor, metres, for the facets'
    layover (``--sensor``; ENVISAT ASAR's, the paper's, when none is named)."""
    from .sar.precision import sensor_precision

    sensor = sensor_precision(options.ps_options.get("sensor") or "envisat")
    return sensor.range_resolution_m, sensor.azimuth_resolution_m
