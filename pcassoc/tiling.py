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
facet and object keys (:attr:`pcassoc.types.Facets.order_key`).  The merge numbers objects and
facets by sorting the keys each tile owns, exactly as the merged scene numbers them, and
puts the links back in input order.  Outputs are written once, at the end, so a failed run
leaves none.

Schedulers: in-process, one tile after another (default); ``workers=N`` local processes
(``dask.distributed.LocalCluster``); ``scheduler="tcp://host:8786"`` a running
dask.distributed scheduler.  The same input gives the same outputs, in the same order,
whatever the scheduler.  A finished job is kept in ``OUT/.pcassoc-tiles/`` (keyed by a
hash of its inputs and options), so a re-run after an interruption skips it.

Errors: one policy whatever the scheduler (:func:`_tile_failure`, applied to what a job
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
import sys
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .association.link import AMBIGUOUS_MARGIN, gate_chi2
from .chain import link_scene
from .errors import InputError, PcassocError
from .export.atomic import check_output_dir
from .export.links import write_links
from .facets import voxel_downsample
from .io import read_lidar
from .io.tile_index import TileIndex, expand_sources, index_tiles
from .parallel import one_core
from .report import links_summary
from .tile_cache import CACHE_DIR, TileOutcome, cache_key
from .tile_merge import merge_outcomes
from .tile_cache import load as load_cached
from .tile_cache import store as store_cached
from .types import Facets, Footprints, Links, Scatterers
from .workflow import (
    AssociationOptions,
    AssociationResult,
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


def plan_tiles(index: TileIndex, scatterers: Scatterers, halo: float) -> list[TileJob]:
    """One job per tile that owns at least one scatterer (see the module doc)."""
    owner = index.owner_of(scatterers.xyz[:, :2]) if len(scatterers) else np.zeros(0, int)
    jobs = []
    for number, path in enumerate(index.paths):
        rows = np.flatnonzero(owner == number)
        if not len(rows):
            continue
        xmin, ymin, xmax, ymax = index.bounds[number]
        neighbours = index.neighbours(number, halo)
        jobs.append(TileJob(number, str(path), tuple(str(index.paths[k]) for k in neighbours),
                            (xmin - halo, ymin - halo, xmax + halo, ymax + halo), rows))
    return jobs


_LINK_COLUMNS = ("linked", "outside", "xyz", "surface", "bhattacharyya", "mahalanobis2",
                 "runner_up_bhattacharyya", "n_candidates", "has_facet", "facet_key",
                 "has_object", "object_key", "facet_owner")


def run_tile_job(job: TileJob, scatterers: Scatterers, options: AssociationOptions,
                 index: TileIndex, index_cell_m: tuple[float, float],
                 processes: int | None = 1, footprints: Footprints | None = None
                 ) -> TileOutcome:
    """Read, extract facets, link ``scatterers`` (the job's rows); see the module doc.

    ``index`` tells which tile owns a canonical cell (the one whose bounds hold its
    centre, or the nearest: cells at the survey's edge); ``index_cell_m`` the building
    and ground raster cells of the facet step; ``processes`` the cores of the job: 1 on a
    Dask worker, whose sibling workers have the other cores (then the job runs on one
    thread, :func:`pcassoc.parallel.one_core`), None for all of them; ``footprints``
    those of ``options.footprints`` that meet the job's extent, in the tiles' CRS.

    A tile that fails (its inputs are bad, or it runs out of memory: "Errors" in the
    module doc) comes back as an outcome with its ``error``; a bug is raised.
    """
    try:
        with one_core() if processes == 1 else contextlib.nullcontext():
            return _run_tile_job(job, scatterers, options, index, index_cell_m, processes,
                                 footprints)
    except Exception as error:
        failed = _tile_failure(job, error)
        if failed is None:
            raise  # a bug: the original exception, with its traceback
        return failed


#: What a tile's bad inputs raise (see "Errors" in the module doc): that tile failed.
_INPUT_ERRORS = (PcassocError, OSError)


def _first_line(error: BaseException) -> str:
    text = str(error).splitlines()
    return text[0] if text and text[0] else type(error).__name__


def _detail(error: BaseException) -> str:
    """The error's type and the first line of its message (if any)."""
    return ": ".join([type(error).__name__, *str(error).splitlines()[:1]])


def _dask_errors() -> tuple[tuple[type, ...], tuple[type, ...]]:
    """Dask's exceptions for (a worker that died, the cluster lost); none before
    dask.distributed is imported (nothing can raise them then)."""
    if "distributed" not in sys.modules:
        return (), ()
    from distributed import KilledWorker
    from distributed.client import FutureCancelledError
    from distributed.comm import CommClosedError

    return (KilledWorker,), (FutureCancelledError, CommClosedError)


def _tile_failure(job: TileJob, error: Exception) -> TileOutcome | None:
    """The failed outcome of ``job`` whose run raised ``error``, or None when ``error`` is a
    bug (the caller re-raises it); the one error policy of every scheduler (see "Errors" in
    the module doc).

    Raises
    ------
    PcassocError
        When ``error`` says the Dask cluster is lost.
    """
    died, lost = _dask_errors()
    # first: a closed connection is an OSError too, but it is not the tile's
    if isinstance(error, lost):
        raise PcassocError(
            f"{job.tile}: the Dask cluster was lost while the tile ran ({_detail(error)}); "
            "no tile can run: a re-run computes the unfinished tiles") from error
    if isinstance(error, died):
        message = f"the worker running it died ({_detail(error)})"
    elif isinstance(error, MemoryError):
        message = f"out of memory ({_first_line(error)})"
    elif isinstance(error, _INPUT_ERRORS):  # the tile's name once (its report names it)
        message = _first_line(error).removeprefix(f"{job.tile}: ")
    else:
        return None
    return TileOutcome(job.number, job.tile, job.rows, error=message)


def _run_tile_job(job: TileJob, scatterers: Scatterers, options: AssociationOptions,
                  index: TileIndex, index_cell_m: tuple[float, float],
                  processes: int | None, footprints: Footprints | None) -> TileOutcome:
    points = read_lidar(list(job.read_paths), crs=options.lidar_crs, bbox=job.bbox,
                        sigma_m=options.sigma_lidar_m)
    # the occluders of the visibility tests are the job's facets and points: the halo
    # holds every building a ray from the tile's candidates can pass (at 24° incidence a
    # ray climbs 2.2 m per metre, over the roofs within 30 m); a datum mix-up fails the
    # tile with the height check's one-line reason
    scene = link_scene(voxel_downsample(points, options.voxel_m), scatterers, options,
                       footprints=footprints, facet_visibility=False, processes=processes)
    links, facets = scene.links, scene.facets
    decided = scene.visibility.decided if scene.visibility is not None else None
    linked = links.status == "linked"
    facet_key = np.zeros((len(links), 4), dtype=np.int64)
    object_key = np.zeros((len(links), 2), dtype=np.int64)
    on_facet = linked & (links.facet_id >= 0)
    # by the candidate's object, not its facet's: a dihedral is a ground point (of a
    # ground facet, or of none) that belongs to the wall's building
    on_object = linked & (links.object_id >= 0)
    facet_owner = np.full(len(links), -1, dtype=np.int64)
    owned_facets = np.zeros((0, 4), np.int64)
    owned_objects = np.zeros((0, 2), np.int64)
    if facets is not None and len(facets):
        keys = facets.order_key
        facet_key[on_facet] = keys[links.facet_id[on_facet]]
        object_key[on_object] = _object_keys(facets)[links.object_id[on_object]]
        # a facet (and its object) belongs to the tile holding its canonical cell
        building_cell, ground_cell = index_cell_m
        cell = np.where(keys[:, :1] == 1, ground_cell, building_cell)
        owner = np.asarray(index.owner_of((keys[:, 1:3] + 0.5) * cell), dtype=np.int64)
        facet_owner[on_facet] = owner[links.facet_id[on_facet]]
        mine = owner == job.number
        owned_facets = keys[mine]
        buildings = mine & (keys[:, 0] == 0)
        owned_objects = np.unique(keys[buildings, 1:3], axis=0)
    outside = links.reason == "outside_candidate_extent"
    columns = {"linked": linked, "outside": outside,
               "wall_in_gate": links.reason == "wall_in_gate_without_candidates",
               "xyz": links.xyz,
               "surface": links.surface, "bhattacharyya": links.bhattacharyya,
               "mahalanobis2": links.mahalanobis2,
               "runner_up_bhattacharyya": links.runner_up_bhattacharyya,
               "n_candidates": links.n_candidates, "has_facet": on_facet,
               "facet_key": facet_key, "has_object": on_object, "object_key": object_key,
               "facet_owner": facet_owner}
    if decided is not None:
        columns["visibility_decided"] = decided
        columns["hidden"] = links.reason == "no_visible_candidate_in_gate"
    if links.objects is not None:
        columns.update(_evidence_columns(links, facets))
    return TileOutcome(job.number, job.tile, job.rows, columns, owned_facets, owned_objects)


def _object_keys(facets: Facets) -> np.ndarray:
    """(max object id + 1, 2) the canonical key (the building's first raster cell) of
    each of the facets' objects: what numbers them in the merged run."""
    building = facets.object_id >= 0
    table = np.zeros((int(facets.object_id.max(initial=-1)) + 1, 2), dtype=np.int64)
    table[facets.object_id[building]] = facets.order_key[building, 1:3]
    return table


def _evidence_columns(links: Links, facets: Facets | None) -> dict[str, np.ndarray]:
    """The object evidence of a tile's links, its competing objects by canonical key
    (the tile's object numbers mean nothing in the merged run)."""
    evidence = links.objects
    competing = evidence.competing_object_id
    key = np.zeros((len(links), 2), dtype=np.int64)
    building = competing >= 0
    if facets is not None and len(facets) and building.any():
        key[building] = _object_keys(facets)[competing[building]]
    return {"object_probability": evidence.probability,
            "competing_probability": evidence.competing_probability,
            "competing_key": key, "competing_building": building,
            "competing_street": competing == -1, "has_evidence": evidence.object_id != -2}


def _cache_key(job: TileJob, scatterers: Scatterers, options: AssociationOptions):
    """The cache key of a job's outcome (:func:`pcassoc.tile_cache.cache_key`): its tile
    and halo files, the footprints file, the options and the job's scatterers."""
    read = list(job.read_paths)
    if options.footprints is not None:
        read.append(options.footprints.path)
    return cache_key(job.number, job.bbox, read, options, (scatterers.xyz, scatterers.cov))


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
    if options.compare:
        log.warning("baselines (%s) are not run on tiled runs; run them on one tile",
                    ", ".join(options.compare))
    if options.write_facets:
        log.warning("the facets of a tiled run are not kept (each tile's job drops them); "
                    "no facets.csv is written: run `pcassoc facets` on the tiles for them")
    if options.citymodel is not None:
        raise InputError("--citymodel: city models are linked in one run over one LiDAR "
                         "file (or none), not tile by tile; leave out --workers/--scheduler "
                         "and give one tile or none")
    out_dir = check_output_dir(out_dir)
    index, unreadable = _index(sources, options, keep_going)
    scatterers = read_scatterers(ps, options, index.crs)
    footprints = (options.footprints.read(index.crs)
                  if options.footprints is not None and options.facets is not None else None)
    halo = halo_m(scatterers, options, halo_extra_m)
    jobs = plan_tiles(index, scatterers, halo)
    cells = ((options.facets.cluster_cell_m, options.facets.ground_cell_m)
             if options.facets is not None else (1.0, 1.0))
    cache = out_dir / CACHE_DIR
    outcomes: list[TileOutcome] = []
    pending = []
    for job in jobs:
        part = scatterers.subset(job.rows)
        key = _cache_key(job, part, options)
        cached = load_cached(cache, key)
        if cached is not None:
            log.info("%s: done in an earlier run, skipped", job.tile)
            outcomes.append(cached)
        else:
            pending.append((job, part, key))
    client, cluster = _client(workers, scheduler)
    try:
        outcomes += _run_jobs(pending, options, index, cells, cache, client, keep_going,
                              progress, footprints)
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    outcomes.sort(key=lambda o: o.number)
    links, failed = merge_outcomes(outcomes, scatterers, options, index.crs)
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
    if options.truth is not None:
        report.append(truth_report(options.truth, {options.method: links}))
    outputs = write_links(links, out_dir, ellipsoid_sigma=options.ellipsoid_sigma,
                          ellipsoids=options.ellipsoids)
    # deformation, pictures (of the links: the tiles' facets are not kept) and the page
    outputs.update(write_results_extras(links, out_dir, options, report))
    return AssociationResult(links, outputs, "\n".join(report))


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


def _estimated_points(job: TileJob, index: TileIndex) -> int:
    """Points a job reads, from the headers: each file's count times the share of its
    bounds inside the job's box (a job's work grows with its points)."""
    total = 0.0
    paths = {path: k for k, path in enumerate(index.paths)}
    bounds = index.bounds
    for path in job.read_paths:
        k = paths[path]
        xmin, ymin, xmax, ymax = bounds[k]
        width = max(min(xmax, job.bbox[2]) - max(xmin, job.bbox[0]), 0.0)
        height = max(min(ymax, job.bbox[3]) - max(ymin, job.bbox[1]), 0.0)
        area = max((xmax - xmin) * (ymax - ymin), 1e-9)
        total += index.point_count[k] * min(width * height / area, 1.0)
    return int(total)


def _job_footprints(job: TileJob, footprints: Footprints | None) -> Footprints | None:
    """The footprints that meet a job's extent (tile and halo), or None."""
    return None if footprints is None else footprints.meeting(*job.bbox)


def _run_jobs(pending, options, index, cells, cache, client, keep_going, progress,
              footprints=None):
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
                                    footprints=_job_footprints(job, footprints)), key)
        else:
            from distributed import as_completed

            # the largest jobs first, so that no big tile is left to run alone at the end:
            # submitted in that order too (the first ones start before the priorities of
            # the later ones are known)
            size = {job.number: _estimated_points(job, index) for job, _, _ in pending}
            futures = {client.submit(run_tile_job, job, part, options, index, cells,
                                     footprints=_job_footprints(job, footprints),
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
                    outcome = _tile_failure(job, error)
                    if outcome is None:
                        raise
                finish(outcome, key)
    finally:
        bar.close()
    return outcomes
