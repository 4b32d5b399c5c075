"""Many tiles: each processed with a halo, every scatterer owned by one tile; one machine
or a Dask cluster.

The plan (:func:`plan_tiles`):

- the tile index (:func:`pcassoc.io.tile_index.index_tiles`) gives each file's bounds
  from its header (checked against the data when the tile is read);
- every scatterer is *owned* by the one tile whose bounds contain it (ties on shared
  edges go to the first tile; a scatterer outside every tile to the nearest);
- a tile's job reads its own points and its neighbours' within the halo: the gate reach
  of its scatterers plus the neighbourhood facet extraction needs (whole buildings), so
  its candidates are those of the merged scene near its scatterers.

Each job (:func:`run_tile_job`, ≥ 1 s of work: Dask's ~2 ms per task is negligible)
extracts facets, links its scatterers (with ``options.visibility``, to what the radar
sees past the job's own facets and points) and returns their links with *canonical*
facet and object keys (:mod:`pcassoc.tile_columns`).  The merge numbers objects and
facets by sorting the keys each tile owns (and a city model's, all of them: each job gets
the model's objects that meet its extent), exactly as the merged scene numbers them, and
puts the links back in input order.  Baselines (``options.compare`` with a truth) are
linked by each job beside the run's method and merged alike.  With the estimated surface
prior a first pass over every tile gives the scene's densities
(:mod:`pcassoc.tile_density`).  Outputs are written once, at the end, so a failed run
leaves none.

Schedulers: in-process, one tile after another (default); ``workers=N`` local processes
(``dask.distributed.LocalCluster``); ``scheduler="tcp://host:8786"`` a running
dask.distributed scheduler.  The same input gives the same outputs, in the same order,
whatever the scheduler.  A finished job is kept in ``OUT/.pcassoc-tiles/`` (keyed by a
hash of its inputs and options), so a re-run after an interruption skips it.

Errors: one policy whatever the scheduler (:func:`pcassoc.tile_errors.tile_failure`, applied to what a job
raises, in this process, on a Dask worker and to what a Dask future raises here):

- a tile's inputs are bad: a :class:`~pcassoc.errors.PcassocError` (a corrupt, truncated
  or vanished tile, a datum mix-up) or an :class:`OSError` reading them.  That tile failed:
  without ``keep_going`` the run stops with its one-line message, with ``keep_going`` it is
  reported and its scatterers are ``unlinked``, reason ``tile_failed``;
- the job ran out of memory, or the worker running it died (Dask's ``KilledWorker``: the
  nanny's memory limit, the kernel's OOM killer, a crash in compiled code; a child of the
  facet step dying is a :class:`~pcassoc.errors.PcassocError` already).  Infrastructure, not
  a bug, and usually the tile's size: that tile failed too, as above;
- the Dask cluster is lost (the connection to the scheduler closed, the job's future
  cancelled): the run stops with a one-line :class:`~pcassoc.errors.PcassocError`, with
  ``keep_going`` too, as no other tile can run; a re-run computes the tiles not finished;
- anything else is a bug: the run stops with the original exception and its traceback
  (Dask sends a worker's exception back with its type and traceback), which the command
  line shows under ``--debug``.
"""

from __future__ import annotations

import contextlib
import logging
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from .association.link import AMBIGUOUS_MARGIN, gate_chi2
from .association.reach import check_targets_reach
from .chain import baseline_links, link_scene, shifted_objects
from .constants import Surface
from .errors import InputError, PcassocError
from .export.atomic import check_output_dir
from .export.links import write_links
from .facets import voxel_downsample
from .facets.surfaces import ModelTargets
from .io import read_lidar
from .io.tile_index import TileIndex, expand_sources, index_tiles
from .parallel import one_core
from .report import links_summary
from .tile_cache import CACHE_DIR, TileOutcome, cache_key
from .tile_errors import tile_failure
from .tile_columns import (baseline_prefix, facet_owners, link_columns, model_keys, owned_keys,
                           with_prefix)
from .tile_density import DensityPart, density_part, sampled_in, scene_densities
from .tile_merge import merge_outcomes
from .tile_cache import load as load_cached
from .tile_cache import store as store_cached
from .types import Facets, Footprints, Links, Scatterers
from .workflow import (
    AssociationOptions,
    AssociationResult,
    check_model_crs,
    read_city_model,
    read_scatterers,
    truth_report,
    write_results_extras,
)

__all__ = ["TileJob", "TileOutcome", "associate_tiles", "plan_tiles", "run_tile_job"]

log = logging.getLogger(__name__)

#: metres added to the gate reach: the neighbourhood facet extraction needs to see whole
#: buildings (and the ground under their walls) next to a tile's scatterers
DEFAULT_HALO_M = 60.0


@dataclass(frozen=True)
class TileJob:
    """One tile's work: read ``read_paths`` inside ``bbox`` (xmin, ymin, xmax, ymax; the
    tile's bounds grown by the halo), link the scatterers ``rows`` (input rows it owns)."""

    number: int
    tile: str
    read_paths: tuple[str, ...]
    bbox: tuple[float, float, float, float]
    rows: np.ndarray


def halo_m(scatterers: Scatterers, options: AssociationOptions,
           extra_m: float = DEFAULT_HALO_M) -> float:
    """Halo, metres: the largest gate reach of any scatterer (its ellipsoid's major
    semi-axis at the gate quantile, plus 1 m for the candidates' own spread) plus
    ``extra_m``."""
    if not len(scatterers):
        return extra_m
    largest = np.linalg.eigvalsh(scatterers.cov)[:, 2].max()
    return float(np.sqrt(gate_chi2(options.gate_probability) * largest) + 1.0 + extra_m)


def plan_tiles(index: TileIndex, scatterers: Scatterers, halo: float,
               every_tile: bool = False) -> list[TileJob]:
    """One job per tile that owns at least one scatterer (see the module doc); with
    ``every_tile`` one per tile."""
    owner = index.owner_of(scatterers.xyz[:, :2]) if len(scatterers) else np.zeros(0, int)
    # each tile's rows, ascending: one stable sort by owner, not a pass per tile
    by_owner = np.argsort(owner, kind="stable")
    ends = np.searchsorted(owner[by_owner], np.arange(len(index) + 1))
    jobs, bounds = [], index.bounds
    for number, path in enumerate(index.paths):
        rows = by_owner[ends[number]:ends[number + 1]].copy()
        if not (len(rows) or every_tile):
            continue
        xmin, ymin, xmax, ymax = bounds[number]
        neighbours = index.neighbours(number, halo)
        jobs.append(TileJob(number, str(path), tuple(str(index.paths[k]) for k in neighbours),
                            (xmin - halo, ymin - halo, xmax + halo, ymax + halo), rows))
    return jobs


def run_tile_job(job: TileJob, scatterers: Scatterers, options: AssociationOptions,
                 index: TileIndex, index_cell_m: tuple[float, float],
                 processes: int | None = 1, footprints: Footprints | None = None,
                 model: ModelTargets | None = None,
                 surface_density: np.ndarray | None = None) -> TileOutcome:
    """Read, extract facets, link ``scatterers`` (the job's rows); see the module doc.

    ``index`` tells which tile owns a canonical cell (the one whose bounds hold its
    centre, or the nearest: cells at the survey's edge); ``index_cell_m`` the building
    and ground raster cells of the facet step; ``processes`` the cores of the job: 1 on a
    Dask worker, whose sibling workers have the other cores (then the job runs on one
    thread, :func:`pcassoc.parallel.one_core`), None for all of them; ``footprints``
    those of ``options.footprints`` that meet the job's extent, in the tiles' CRS;
    ``model`` the city model's objects that do (:meth:`ModelTargets.meeting`);
    ``surface_density`` the scene's (:mod:`pcassoc.tile_density`), with the estimated
    surface prior.

    A tile that fails (its inputs are bad, or it runs out of memory: "Errors" in the
    module doc) comes back as an outcome with its ``error``; a bug is raised.
    """
    try:
        with one_core() if processes == 1 else contextlib.nullcontext():
            return _run_tile_job(job, scatterers, options, index, index_cell_m, processes,
                                 footprints, model, surface_density)
    except Exception as error:
        failed = tile_failure(job, error)
        if failed is None:
            raise  # a bug: the original exception, with its traceback
        return failed


def _run_tile_job(job: TileJob, scatterers: Scatterers, options: AssociationOptions,
                  index: TileIndex, index_cell_m: tuple[float, float],
                  processes: int | None, footprints: Footprints | None,
                  model: ModelTargets | None, surface_density: np.ndarray | None
                  ) -> TileOutcome:
    points = read_lidar(list(job.read_paths), crs=options.lidar_crs, bbox=job.bbox,
                        sigma_m=options.sigma_lidar_m)
    # the occluders of the visibility tests are the job's facets and points: the halo
    # holds every building a ray from the tile's candidates can pass (at 24° incidence a
    # ray climbs 2.2 m per metre, over the roofs within 30 m); a datum mix-up fails the
    # tile with the height check's one-line reason
    points = voxel_downsample(points, options.voxel_m)
    scene = link_scene(points, scatterers, options, model=model, footprints=footprints,
                       facet_visibility=False, object_outlines=False, processes=processes,
                       surface_density=surface_density)
    links, facets = scene.links, scene.facets
    owner = facet_owners(facets, index, index_cell_m)
    decided = scene.visibility.decided if scene.visibility is not None else None
    columns = link_columns(links, facets, decided, owner)
    if options.truth is not None and (options.compare or options.visibility):
        by_method, plain = baseline_links(scatterers, scene.candidates, facets, points,
                                          options, links, scene.visibility)
        for method, found in by_method.items():
            if method != options.method:  # scored only: no visibility flags kept
                columns.update(with_prefix(link_columns(found, facets, None, owner),
                                           baseline_prefix(method, plain is not None)))
        for method, found in (plain or {}).items():
            columns.update(with_prefix(link_columns(found, facets, None, owner),
                                       baseline_prefix(method, False)))
    owned_facets, owned_objects = owned_keys(facets, owner, job.number)
    return TileOutcome(job.number, job.tile, job.rows, columns, owned_facets, owned_objects)


def _cache_key(job: TileJob, scatterers: Scatterers, options: AssociationOptions,
               surface_density: np.ndarray | None = None):
    """The cache key of a job's outcome (:func:`pcassoc.tile_cache.cache_key`): its tile
    and halo files, the footprints and city model files, the options, the job's
    scatterers and the scene's surface densities (if estimated)."""
    read = list(job.read_paths)
    if options.footprints is not None:
        read.append(options.footprints.path)
    if options.citymodel is not None:
        read.append(options.citymodel.path)
    arrays = (scatterers.xyz, scatterers.cov)
    if surface_density is not None:
        arrays += (surface_density,)
    return cache_key(job.number, job.bbox, read, options, arrays)


def _client(workers: int | None, scheduler: str | None):
    """A dask.distributed client, or None for in-process.

    The local cluster has no dashboard (its scheduler's HTTP server on a free port, not
    8787, which another cluster may hold); its workers (and dask.distributed's own log
    handler here, while it runs) log only critical messages: what a job raises comes back
    here (re-raised or reported, see "Errors" in the module doc), and a worker's log of it
    would print it a second time, traceback and all.
    """
    if workers is None and scheduler is None:
        return None, None
    from distributed import Client, LocalCluster

    if scheduler is not None:
        return Client(scheduler), None
    if workers < 1:
        raise InputError(f"--workers: expected at least 1, got {workers}")
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=None, silence_logs=logging.CRITICAL,
                           scheduler_kwargs={"dashboard_address": ":0"})
    return Client(cluster), cluster


def _check_tiled_options(options: AssociationOptions) -> None:
    """Refuse what a tiled run cannot do, and say what it leaves out."""
    if options.write_facets:
        log.warning("the facets of a tiled run are not kept (each tile's job drops them); "
                    "no facets.csv is written: run `pcassoc facets` on the tiles for them")
    if options.target_crs is not None:
        # the tile index, halos and jobs are in the tiles' CRS units
        raise InputError("--target-crs: tiled runs (several tiles, --workers, --scheduler) "
                         "need tiles in a metric CRS; reproject them first (e.g. with PDAL) "
                         "or link one tile at a time")


def associate_tiles(sources: Sequence[str | os.PathLike[str]] | str,
                    ps: str | os.PathLike[str] | Scatterers, out_dir: str | os.PathLike[str],
                    options: AssociationOptions = AssociationOptions(), *,
                    workers: int | None = None, scheduler: str | None = None,
                    keep_going: bool = False, halo_extra_m: float = DEFAULT_HALO_M,
                    progress: bool = False) -> AssociationResult:
    """:func:`pcassoc.workflow.associate` over many tiles (see the module doc).

    ``sources``: files, folders or glob patterns of LAS/LAZ tiles.  ``ps``: a table for
    :func:`pcassoc.read_ps_table`, or scatterers already in the tiles' CRS.
    ``keep_going``: a
    failed tile is reported and its scatterers are ``unlinked`` (reason ``tile_failed``);
    otherwise the first failure stops the run with its error and no outputs.

    Examples
    --------
    The street sample as one tile found in its folder, linked to its LiDAR points (no
    facets here, for speed), gives the links a single run gives:

    >>> import tempfile
    >>> from pcassoc import AssociationOptions, associate
    >>> options = AssociationOptions(facets=None, ellipsoids=False)
    >>> tiled = associate_tiles(["samples/street/*.laz"], "samples/street/ps_street.csv",
    ...                         tempfile.mkdtemp(), options)
    >>> print(tiled.report.splitlines()[0])
    1 tiles, 1 with scatterers, halo 69.7 m
    >>> single = associate(["samples/street/street_lidar.laz"],
    ...                    "samples/street/ps_street.csv", tempfile.mkdtemp(), options)
    >>> tiled.outputs["csv"].read_bytes() == single.outputs["csv"].read_bytes()
    True
    """
    _check_tiled_options(options)
    out_dir = check_output_dir(out_dir)
    index, unreadable = _index(sources, options, keep_going)
    model = None
    if options.citymodel is not None:
        model = read_city_model(options.citymodel)
        check_model_crs(model, index.crs)
    scatterers = read_scatterers(ps, options, index.crs)
    bounds = index.bounds
    check_targets_reach(scatterers, options.gate_probability,
                        (*bounds[:, :2].min(axis=0), *bounds[:, 2:].max(axis=0)),
                        model.facets.point_xyz if model is not None else None, index.crs.name)
    footprints = (options.footprints.read(index.crs)
                  if options.footprints is not None and options.facets is not None else None)
    halo = halo_m(scatterers, options, halo_extra_m)
    jobs = plan_tiles(index, scatterers, halo)
    cells = ((options.facets.cluster_cell_m, options.facets.ground_cell_m)
             if options.facets is not None else (1.0, 1.0))
    cache = out_dir / CACHE_DIR
    outcomes: list[TileOutcome] = []
    known = (model_keys(model.facets, model.object_names) if model is not None
             else None)
    client, cluster = _client(workers, scheduler)
    try:
        density = None
        if options.surface_prior == "estimated":
            density, every_tile = _scene_densities(index, scatterers, options, halo, cells,
                                                   client, keep_going, progress, footprints,
                                                   model)
            known = _with_keys(known, every_tile)
        pending = []
        for job in jobs:
            part = scatterers.subset(job.rows)
            key = _cache_key(job, part, options, density)
            cached = load_cached(cache, key)
            if cached is not None:
                log.info("%s: done in an earlier run, skipped", job.tile)
                outcomes.append(cached)
            else:
                pending.append((job, part, key))
        outcomes += _run_jobs(pending, options, index, cells, cache, client, keep_going,
                              progress, footprints, model, density)
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    outcomes.sort(key=lambda o: o.number)
    links, failed, lidar_objects = merge_outcomes(outcomes, scatterers, options, index.crs,
                                                  known)
    report = _report(index, jobs, halo, unreadable, failed, links, options)
    if options.truth is not None:
        report.append(truth_report(options.truth, *_merged_baselines(
            outcomes, scatterers, options, index.crs, known, links)))
    outputs = write_links(links, out_dir, ellipsoid_sigma=options.ellipsoid_sigma,
                          ellipsoids=options.ellipsoids, formats=options.formats,
                          ellipsoid_limit=options.ellipsoid_limit)
    outputs.update(_model_and_extras(links, out_dir, options, report, model, lidar_objects))
    return AssociationResult(links, outputs, "\n".join(report))


def _model_and_extras(links: Links, out_dir: Path, options: AssociationOptions,
                      report: list[str], model, lidar_objects: int) -> dict[str, Path]:
    """model_objects.csv (with a city model), then the deformation, the per-object results
    (on the model's objects: the tiles' facets are not kept), the pictures and the page."""
    outputs: dict[str, Path] = {}
    footprints = None
    if model is not None:
        from .export.model_objects import write_model_objects

        model = shifted_objects(model, lidar_objects)
        outputs["model_objects"] = write_model_objects(model, out_dir)
        if links.scatterers.series is not None:
            from .facets.object_footprints import object_footprints

            footprints = object_footprints(model.facets)
    outputs.update(write_results_extras(links, out_dir, options, report,
                                        object_footprints=footprints, model=model))
    return outputs


def _report(index: TileIndex, jobs: list[TileJob], halo: float, unreadable, failed,
            links: Links, options: AssociationOptions) -> list[str]:
    """The tiled run's report lines: tiles, failures, visibility, links."""
    report = [f"{len(index.paths)} tiles, {len(jobs)} with scatterers, halo {halo:.1f} m"]
    for path, message in unreadable:
        report.append(f"  failed: {path}: {message} (left out; its scatterers went to the "
                      "nearest other tile)")
    for outcome in failed:
        report.append(f"  failed: {outcome.tile}: {outcome.error}")
    if options.visibility:
        changed = int((links.scatterers.extra["visibility_decided"] == "1").sum())
        report.append(f"visibility: each tile's facets and LiDAR occlude; the line-of-sight "
                      f"tests changed {changed} of {len(links)} links (no "
                      "facet_visibility.csv on tiled runs)")
    report.append(links_summary(links, AMBIGUOUS_MARGIN))
    return report


def _index(sources, options: AssociationOptions, keep_going: bool
           ) -> tuple[TileIndex, list[tuple[str, str]]]:
    """The tile index; with ``keep_going`` tiles whose headers fail are left out and
    returned as (path, message)."""
    try:
        return index_tiles(sources, crs=options.lidar_crs), []
    except PcassocError as error:
        if not keep_going:
            raise PcassocError(f"{str(error).splitlines()[0]} (--keep-going to go on with the "
                               "other tiles)") from None
    good, unreadable = [], []
    for path in expand_sources(sources):
        try:
            index_tiles([path], crs=options.lidar_crs)
            good.append(path)
        except PcassocError as error:
            log.warning("%s", error)
            unreadable.append((str(path), str(error).splitlines()[0].removeprefix(f"{path}: ")))
    if not good:
        raise InputError("no readable tile among the sources")
    return index_tiles(good, crs=options.lidar_crs), unreadable


def _estimated_points(job: TileJob, index: TileIndex,
                      numbers: dict[str, int] | None = None) -> int:
    """Points a job reads, from the headers: each file's count times the share of its
    bounds inside the job's box (a job's work grows with its points); ``numbers`` each
    path's tile number (built from ``index`` if not given: pass it for many jobs)."""
    total = 0.0
    paths = numbers if numbers is not None else {p: k for k, p in enumerate(index.paths)}
    for path in job.read_paths:
        k = paths[path]
        xmin, ymin, _, xmax, ymax, _ = index.header_bounds[k]
        width = max(min(xmax, job.bbox[2]) - max(xmin, job.bbox[0]), 0.0)
        height = max(min(ymax, job.bbox[3]) - max(ymin, job.bbox[1]), 0.0)
        area = max((xmax - xmin) * (ymax - ymin), 1e-9)
        total += index.point_count[k] * min(width * height / area, 1.0)
    return int(total)


def _job_footprints(job: TileJob, footprints: Footprints | None) -> Footprints | None:
    """The footprints that meet a job's extent (tile and halo), or None."""
    return None if footprints is None else footprints.meeting(*job.bbox)


def _job_model(job: TileJob, model: ModelTargets | None) -> ModelTargets | None:
    """The city model's objects that meet a job's extent (tile and halo), or None."""
    return None if model is None else model.meeting(*job.bbox)


def _merged_baselines(outcomes, scatterers, options, crs, known, links):
    """The run's links and its baselines' (``options.compare``), merged from the tiles'
    columns, by method: under the visibility tests when the run has them, then also all
    of them linked to every candidate (else None); as :func:`baseline_links` gives them."""
    def merged(method: str, visible: bool) -> Links:
        return merge_outcomes(outcomes, scatterers, options, crs, known,
                              prefix=baseline_prefix(method, visible), method=method,
                              visibility=False).links

    visible = options.visibility
    by_method = {m: links if m == options.method else merged(m, visible)
                 for m in (options.method, *options.compare)}
    plain = ({m: merged(m, False) for m in (options.method, *options.compare)}
             if visible else None)
    return by_method, plain


def _with_keys(known, keys):
    """The facet and object keys of ``known`` (or None) and ``keys``, joined."""
    if known is None:
        return keys
    return tuple(np.concatenate([a, b]) for a, b in zip(known, keys))


def _scene_densities(index: TileIndex, scatterers: Scatterers, options: AssociationOptions,
                     halo: float, cells: tuple[float, float], client, keep_going: bool,
                     progress: bool, footprints: Footprints | None,
                     model: ModelTargets | None) -> tuple[np.ndarray, tuple]:
    """The estimated surface prior's densities of the whole scene: a first pass over
    every tile (:mod:`pcassoc.tile_density`), in this process or on ``client``; and the
    keys of every tile's facets (F, 4) and objects (K, 3), so that those of tiles without
    scatterers are numbered as in the merged run."""
    from tqdm import tqdm

    jobs = plan_tiles(index, scatterers, halo, every_tile=True)
    bar = tqdm(total=len(jobs), desc="surface densities", unit="tile", disable=not progress)
    calls = []
    for job in jobs:
        sample, local = sampled_in(job.rows, len(scatterers))
        calls.append((job, scatterers.subset(job.rows), sample, local,
                      _job_footprints(job, footprints), _job_model(job, model)))
    parts = []
    try:
        if client is None:
            for job, *rest in calls:
                parts.append(run_density_job(job, *rest, options, index, cells,
                                             processes=None))
                bar.update(1)
        else:
            futures = [(job, client.submit(run_density_job, job, *rest, options, index,
                                           cells, pure=False)) for job, *rest in calls]
            for job, future in futures:
                try:
                    parts.append(future.result())
                except Exception as error:  # the worker, or the cluster, failing
                    failed = tile_failure(job, error)
                    if failed is None:
                        raise
                    parts.append(DensityPart(job.number, job.tile, error=failed.error))
                bar.update(1)
    finally:
        bar.close()
    for part in parts:
        if part.error is not None:
            if not keep_going:
                raise PcassocError(f"{part.tile}: {part.error} (--keep-going to go on with "
                                   "the other tiles)")
            log.warning("%s failed (surface densities estimated without it): %s",
                        part.tile, part.error)
    density = scene_densities(parts, len(scatterers))
    log.info("surface densities relative to ground (%d tiles): %s", len(parts),
             ", ".join(f"{s.label} {density[s]:.3g}" for s in Surface))
    good = [p for p in parts if p.error is None]
    keys = (np.concatenate([np.zeros((0, 4), np.int64)] + [p.facet_keys for p in good]),
            np.concatenate([np.zeros((0, 3), np.int64)] + [p.object_keys for p in good]))
    return density, keys


def run_density_job(job: TileJob, scatterers: Scatterers, sample: np.ndarray,
                    local: np.ndarray, footprints: Footprints | None,
                    model: ModelTargets | None, options: AssociationOptions,
                    index: TileIndex, index_cell_m: tuple[float, float],
                    processes: int | None = 1) -> DensityPart:
    """A tile's part of the scene's surface densities
    (:func:`pcassoc.tile_density.density_part`), under the error policy of
    :func:`run_tile_job`."""
    try:
        with one_core() if processes == 1 else contextlib.nullcontext():
            return density_part(job.number, job.tile, job.read_paths, job.bbox, scatterers,
                                sample, local, options, index, index_cell_m, processes,
                                footprints, model)
    except Exception as error:
        failed = tile_failure(job, error)
        if failed is None:
            raise
        return DensityPart(job.number, job.tile, error=failed.error)


def _run_jobs(pending, options, index, cells, cache, client, keep_going, progress,
              footprints=None, model=None, density=None):
    from tqdm import tqdm

    bar = tqdm(total=len(pending), desc="tiles", unit="tile", disable=not progress)
    outcomes = []

    def finish(outcome: TileOutcome, key) -> None:
        bar.update(1)
        if outcome.error is not None:
            if not keep_going:
                raise PcassocError(f"{outcome.tile}: {outcome.error} (--keep-going to go on "
                                   "with the other tiles)")
            log.warning("%s failed: %s", outcome.tile, outcome.error)
        else:
            store_cached(cache, key, outcome)
        outcomes.append(outcome)

    try:
        if client is None:
            for job, part, key in pending:
                # one tile at a time here, its facet step on every core
                finish(run_tile_job(job, part, options, index, cells, processes=None,
                                    footprints=_job_footprints(job, footprints),
                                    model=_job_model(job, model), surface_density=density),
                       key)
        else:
            from distributed import as_completed

            # the largest jobs first, so that no big tile is left to run alone at the end:
            # submitted in that order too (the first ones start before the priorities of
            # the later ones are known)
            numbers = {path: k for k, path in enumerate(index.paths)}
            size = {job.number: _estimated_points(job, index, numbers)
                    for job, _, _ in pending}
            futures = {client.submit(run_tile_job, job, part, options, index, cells,
                                     footprints=_job_footprints(job, footprints),
                                     model=_job_model(job, model), surface_density=density,
                                     pure=False, priority=size[job.number]):
                       (job, key)
                       for job, part, key in sorted(pending, key=lambda p: -size[p[0].number])}
            for future in as_completed(futures):
                job, key = futures[future]
                try:
                    # a job's own error comes back with its type and the worker's traceback
                    outcome = future.result()
                except Exception as error:
                    # run_tile_job applied the policy to its errors on the worker; what
                    # comes here is a bug it re-raised or the worker, or cluster, failing
                    outcome = tile_failure(job, error)
                    if outcome is None:
                        raise
                finish(outcome, key)
    finally:
        bar.close()
    return outcomes
