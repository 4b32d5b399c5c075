"""Scaling estimate of a tiled run: measured per-tile costs and overheads, and a model.

Each part is measured in a fresh process (this script with ``--child``), on 3 × 3 grids of
``bench_tiles.make_tiles`` (the centre tile's job has its whole halo) with ``bench_tiles``'
scatterers: the centre job on one thread (Dask's worker environment) for ``--tile-m`` and
each ``--fit-m``: its read (each file it opens is decoded whole), the rest (facets, link,
link columns), its peak RSS, a worker's first-job cost (imports, kernel loading); Dask on a
``LocalCluster`` of 2 single-threaded workers (start, close, trivial tasks, tasks with a
job's arguments and with an index of ``--index-tiles``); the driver's serial parts (index,
plan on synthetic indexes, merge and writing of copies of the measured tile's outcome).
Then the estimate for ``--area-km2`` on ``--cores`` with tiles of ``--country-tile-m``, and
the prediction of the default ``bench_tiles.py`` run on 1 and 2 workers.  Storage is not
measured: ``--storage-mb-s`` is an assumption.

    .venv/bin/python benchmarks/scaling_estimate.py
    .venv/bin/python benchmarks/scaling_estimate.py --tile-m 80 --fit-m 60 --density 5  # quick
"""

from __future__ import annotations

import argparse
import math
import os
import pickle
import sys
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

#: what a Dask nanny sets in its workers' environment (distributed.nanny.pre-spawn-environ)
WORKER_ENV = {"MALLOC_TRIM_THRESHOLD_": "65536", "OMP_NUM_THREADS": "1",
              "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
GIB = 2 ** 30


# ------------------------------------------------------ the model (then the measuring)


@dataclass(frozen=True)
class Costs:
    """The model's measured inputs: seconds on one core, bytes, each per the unit named."""

    read_fixed_s: float          # a job's read: per job
    read_point_s: float          # per point of the files it opens (all decoded)
    work_fixed_s: float          # facets, link, link columns: per job
    work_point_s: float          # per point inside tile + halo
    rss_fixed_b: float           # a worker's peak RSS during a job: fixed
    rss_point_b: float           # per point inside tile + halo
    worker_first_s: float        # a worker's first job: imports, compiled kernels
    task_s: float                # per trivial task (2 workers, throughput)
    job_task_s: float            # per task carrying a job's arguments (small index)
    index_tile_task_s: float     # per task, per tile of the index it carries
    args_b: float                # a task's arguments: a job's with a small index
    index_tile_b: float          # more per tile of the index
    header_s: float              # the index: per tile header
    owner_s: float               # the plan: owners and their sort by tile, per scatterer
    plan_tile_s: float           # the plan: neighbours, jobs and points read, per tile
    plan_s: float                # more per tile² (each tile's neighbours among all tiles)
    merge_fixed_s: float
    merge_tile_s: float
    merge_link_s: float          # (all tiles' keys numbered in one sort)
    write_fixed_s: float
    write_link_s: float
    driver_link_b: float         # the driver's peak RSS growth per link (merge, writing)
    start_s: float               # the driver: interpreter, imports
    cluster_start_s: float
    cluster_close_s: float


def fit_line(x: list[float], y: list[float]) -> tuple[float, float]:
    """Least-squares ``y = slope · x + intercept``, the intercept ≥ 0 (a cost's fixed part;
    else the line through 0); (slope, intercept)."""
    n, mx, my = len(x), sum(x) / len(x), sum(y) / len(y)
    sxx = sum((a - mx) ** 2 for a in x)
    slope = sum((a - mx) * (b - my) for a, b in zip(x, y)) / sxx if n > 1 and sxx else 0.0
    if my - slope * mx >= 0:
        return slope, my - slope * mx
    return sum(a * b for a, b in zip(x, y)) / sum(a * a for a in x), 0.0


def fit_terms(columns: list[list[float]], y: list[float]) -> list[float]:
    """Least-squares ``y = Σ k_j · columns[j]``, every ``k_j`` ≥ 0 (costs); the ``k_j``."""
    import numpy as np
    from scipy.optimize import nnls

    return nnls(np.array(columns, dtype=float).T, np.asarray(y, dtype=float))[0].tolist()


def makespan(costs: list[float], workers: int, start: float = 0.0) -> float:
    """Seconds until the last job ends: jobs largest first (the tiled run's priorities),
    each to the worker free first; every worker busy ``start`` s before its first job."""
    loads = [start] * workers
    for cost in sorted(costs, reverse=True):
        loads[loads.index(min(loads))] += cost
    return max(loads)


def files_per_job(tile_m: float, halo_m: float) -> int:
    """Files an interior tile's job opens on a square grid: its own, its halo's."""
    side = 2 * math.ceil(halo_m / tile_m) + 1
    return side * side


def job_seconds(c: Costs, points_halo: float, points_files: float) -> float:
    """One job on one core: its read and its work."""
    return (c.read_fixed_s + c.read_point_s * points_files
            + c.work_fixed_s + c.work_point_s * points_halo)


def serial_seconds(c: Costs, tiles: int, links: float) -> dict[str, float]:
    """Seconds of the driver's parts that no worker shares, by name."""
    return {"start and imports": c.start_s,
            "cluster start and close": c.cluster_start_s + c.cluster_close_s,
            "index (headers)": c.header_s * tiles,
            "plan": c.owner_s * links + c.plan_tile_s * tiles + c.plan_s * tiles ** 2,
            "merge": c.merge_fixed_s + c.merge_tile_s * tiles + c.merge_link_s * links,
            "write": c.write_fixed_s + c.write_link_s * links}


def estimate(c: Costs, *, area_km2: float, tile_m: float, halo_m: float, points_m2: float,
             cores: int, scatterers_km2: float, storage_mb_s: float,
             laz_bytes_per_point: float) -> dict:
    """The model for a run over ``area_km2`` of square tiles on ``cores`` workers, in
    seconds and bytes.  Every job is an interior tile's, all of one cost, run in rounds of
    ``cores``.  The parallel part is the slowest of the cores, the storage (each file a job
    opens is read whole) and the tasks (each carries the whole index)."""
    tiles = math.ceil(area_km2 * 1e6 / tile_m ** 2)
    files = files_per_job(tile_m, halo_m)
    points_halo = points_m2 * (tile_m + 2 * halo_m) ** 2
    points_files = files * points_m2 * tile_m ** 2
    job = job_seconds(c, points_halo, points_files)
    read_bytes = tiles * points_files * laz_bytes_per_point
    parallel = {"cores": math.ceil(tiles / cores) * job + c.worker_first_s,
                "storage": read_bytes / (storage_mb_s * 1e6),
                "tasks": tiles * max(c.task_s, c.job_task_s + tiles * c.index_tile_task_s)}
    links = area_km2 * scatterers_km2
    serial = serial_seconds(c, tiles, links)
    bound = max(parallel, key=parallel.get)
    return {"tiles": tiles, "files_per_job": files, "points_halo": points_halo,
            "points_files": points_files, "overlap": (tile_m + 2 * halo_m) ** 2 / tile_m ** 2,
            "job_s": job, "core_s": tiles * job, "read_bytes": read_bytes,
            "parallel": parallel, "bound": bound, "serial": serial, "links": links,
            "wall_s": parallel[bound] + sum(serial.values()),
            "worker_rss_b": c.rss_fixed_b + c.rss_point_b * points_halo,
            "driver_rss_b": c.driver_link_b * links,
            "tasks_b": tiles * (c.args_b + tiles * c.index_tile_b),
            "storage_bound_mb_s": read_bytes / parallel["cores"] / 1e6}


def predict_run(c: Costs, jobs: list[tuple[float, float]], workers: int, links: int
                ) -> dict:
    """The model for ``jobs`` ((points inside tile + halo, points in the files read)
    each) on ``workers`` single-threaded workers, storage not counted."""
    costs = [job_seconds(c, halo, files) for halo, files in jobs]
    tasks = len(jobs) * max(c.task_s, c.job_task_s + len(jobs) * c.index_tile_task_s)
    parallel = max(makespan(costs, workers, c.worker_first_s), tasks)
    serial = serial_seconds(c, len(jobs), links)
    return {"jobs_s": costs, "parallel_s": parallel, "serial": serial,
            "wall_s": parallel + sum(serial.values())}


def _timed(func, *arguments, **keywords) -> tuple[object, float]:
    """``func``'s result and its seconds."""
    t0 = time.perf_counter()
    result = func(*arguments, **keywords)
    return result, time.perf_counter() - t0


def _centre_job(folder: Path, table: Path):
    """The index, options, scatterers, the 3 × 3 grid's centre job, cells and halo."""
    from pcassoc.io import index_tiles
    from pcassoc.sar.ps_table import read_ps_table
    from pcassoc.tiling import halo_m, plan_tiles
    from pcassoc.workflow import AssociationOptions

    options = AssociationOptions()
    index = index_tiles(sorted(folder.glob("tile_*.laz")))
    scatterers = read_ps_table(table, target_crs=index.crs)
    halo = halo_m(scatterers, options, 60.0)
    job = next(j for j in plan_tiles(index, scatterers, halo)
               if Path(j.tile).name == "tile_1_1.laz")
    cells = (options.facets.cluster_cell_m, options.facets.ground_cell_m)
    return index, options, scatterers, job, cells, halo


def _child_tile(args) -> None:
    """One tile's job on one thread, as a warm Dask worker runs it."""
    t0 = time.perf_counter()
    import numpy as np

    from bench_lidar import PeakMeter, report_result
    from pcassoc.io import read_lidar
    from pcassoc.parallel import one_core
    from pcassoc.tiling import TileJob, run_tile_job
    imports = time.perf_counter() - t0
    index, options, scatterers, job, cells, halo = _centre_job(Path(args.folder), Path(args.table))
    part = scatterers.subset(job.rows)
    # a 60 m job first: the facet step's imports and the compiled kernels' loading
    centre = index.bounds[job.number].reshape(2, 2).mean(axis=0)
    near = np.flatnonzero((np.abs(part.xyz[:, :2] - centre) <= 30.0).all(axis=1))
    small = TileJob(job.number, job.tile, (job.tile,), (*(centre - 30), *(centre + 30)),
                    job.rows[near])
    _, first = _timed(run_tile_job, small, part.subset(near), options, index, cells, 1)
    with one_core():
        points, read = _timed(read_lidar, list(job.read_paths), crs=options.lidar_crs,
                              bbox=job.bbox, sigma_m=options.sigma_lidar_m)
    points_halo, points = len(points), None
    meter = PeakMeter()
    outcome, seconds = _timed(run_tile_job, job, part, options, index, cells, 1)
    if outcome.error is not None:
        raise RuntimeError(f"{job.tile}: {outcome.error}")
    peak = meter.stage_kib()
    with open(args.out, "wb") as handle:
        pickle.dump((outcome, part), handle)
    counts = dict(zip(index.paths, index.point_count.tolist()))
    area = (index.bounds[:, 2:] - index.bounds[:, :2]).prod(axis=1).sum()
    report_result({"imports_s": imports, "small_s": first, "read_s": read, "job_s": seconds,
                   "points_halo": points_halo, "files": len(job.read_paths),
                   "points_files": sum(counts[p] for p in job.read_paths),
                   "links": len(job.rows), "halo_m": halo, "outcome_b": len(pickle.dumps(outcome)),
                   "peak_b": None if peak is None else peak * 1024, "area_m2": float(area),
                   "laz_b": sum(os.path.getsize(p) for p in index.paths),
                   "points": int(index.point_count.sum())})


def _carry(*arguments, reply_b: int = 0) -> bytes:
    """A task taking ``arguments`` (a tile job's, or none), returning ``reply_b`` bytes."""
    return bytes(reply_b)


def _big_index(crs, tiles: int):
    """A synthetic index of ``tiles`` 1 km tiles in ``crs``, a square grid, long paths."""
    import numpy as np

    from pcassoc.io.tile_index import TileIndex

    k = np.arange(tiles)
    side = math.ceil(math.sqrt(tiles))
    x, y = 100000.0 + 1000.0 * (k % side), 300000.0 + 1000.0 * (k // side)
    bounds = np.column_stack([x, y, np.zeros(tiles), x + 999.99, y + 999.99,
                              np.full(tiles, 50.0)])
    paths = tuple(f"/shared/lidar/ahn/tiles/C_{int(a) // 1000:03d}_{int(b) // 1000:03d}.laz"
                  for a, b in zip(x, y))
    return TileIndex(paths, bounds, np.full(tiles, 20_000_000), crs)


def _child_dask(args) -> None:
    """Dask's overheads on a LocalCluster of 2 single-threaded worker processes."""
    inside = time.perf_counter()
    from distributed import wait

    import pcassoc.tiling as tiling
    from bench_lidar import report_result
    imports = time.perf_counter() - inside

    def timed_tasks(count: int, *arguments, reply_b: int = 0) -> float:
        """Seconds a task: ``count`` tasks submitted one by one, then all awaited."""
        return _timed(lambda: wait([client.submit(_carry, *arguments, reply_b=reply_b,
                                                  pure=False) for _ in range(count)]))[1] / count

    index, options, scatterers, job, cells, _ = _centre_job(Path(args.folder), Path(args.table))
    small = (job, scatterers.subset(job.rows), options, index, cells)
    big = (*small[:3], _big_index(index.crs, args.index_tiles), cells)
    (client, cluster), start = _timed(tiling._client, 2, None)
    timed_tasks(20)  # both workers warm
    trivial = timed_tasks(2000)
    _, one_by_one = _timed(lambda: [client.submit(_carry, pure=False).result()
                                    for _ in range(50)])
    carry = timed_tasks(200, *small, reply_b=int(args.reply_b))
    carry_big = timed_tasks(10, *big, reply_b=int(args.reply_b))
    _, close = _timed(lambda: (client.close(), cluster.close()))
    report_result({"imports_s": imports, "cluster_start_s": start, "cluster_close_s": close,
                   "task_s": trivial, "round_trip_s": one_by_one / 50, "job_task_s": carry,
                   "big_task_s": carry_big, "big_tiles": args.index_tiles,
                   "args_b": len(pickle.dumps(small)), "big_args_b": len(pickle.dumps(big)),
                   "inside_s": time.perf_counter() - inside})


def _copies(outcome, part, copies: int, per_tile: int):
    """``copies`` tile outcomes, each ``per_tile`` copies of ``outcome`` joined, each copy
    with its own rows and keys (the keys' x cell shifted by 10⁶); their scatterers."""
    import numpy as np

    from pcassoc.tile_cache import TileOutcome
    from pcassoc.types import Scatterers

    n, shifted = len(outcome.rows), []
    for q in range(copies * per_tile):
        c = {k: np.array(v) for k, v in outcome.columns.items()}
        for key, has in (("facet_key", "has_facet"), ("object_key", "has_object"),
                         ("competing_key", "competing_building")):
            if key in c:
                c[key][c[has], 1] += q * 1_000_000
        c["facet_owner"] = np.where(c["has_facet"], q // per_tile, -1)
        keys = [k + np.array([0, q * 1_000_000] + [0] * (k.shape[1] - 2))
                for k in (outcome.owned_facet_keys, outcome.owned_object_keys)]
        shifted.append((c, *keys))
    outcomes = []
    for tile in range(copies):
        group = shifted[tile * per_tile:(tile + 1) * per_tile]
        outcomes.append(TileOutcome(
            tile, f"tile_{tile}", np.arange(tile * per_tile * n, (tile + 1) * per_tile * n),
            {k: np.concatenate([g[0][k] for g in group]) for k in group[0][0]},
            np.concatenate([g[1] for g in group]), np.concatenate([g[2] for g in group])))
    total = copies * per_tile
    return outcomes, Scatterers(tuple(f"P{q}_{i}" for q in range(total) for i in range(n)),
                                np.tile(part.xyz, (total, 1)),
                                np.tile(part.cov, (total, 1, 1)), crs=part.crs)


def _merge_and_write(outcome, part, copies: int, per_tile: int, out: Path, write: bool):
    """Seconds of the merge (and of the writing, else None) of copies of a tile's
    outcome; the peak RSS growth, bytes (None where VmHWM cannot be reset)."""
    from bench_lidar import PeakMeter, status_kib
    from pcassoc.export.links import write_links
    from pcassoc.tile_merge import merge_outcomes
    from pcassoc.workflow import AssociationOptions, write_results_extras

    options = AssociationOptions()
    before, meter = status_kib("VmRSS"), PeakMeter()
    outcomes, scatterers = _copies(outcome, part, copies, per_tile)
    merged, merge = _timed(merge_outcomes, outcomes, scatterers, options, part.crs)
    written = None
    if write:
        _, written = _timed(lambda: (
            write_links(merged.links, out, ellipsoid_sigma=options.ellipsoid_sigma,
                        ellipsoids=options.ellipsoids, formats=options.formats,
                        ellipsoid_limit=options.ellipsoid_limit),
            write_results_extras(merged.links, out, options, [])))
    peak = meter.stage_kib()
    return merge, written, None if peak is None else (peak - before) * 1024


def _plan_times(crs, tiles: int, per_tile: int, halo: float) -> dict:
    """Seconds of the plan on a synthetic grid index of 1 km tiles in ``crs`` with
    ``per_tile`` scatterers each (uniform): the owners and their sort by tile (as
    ``plan_tiles`` sorts them); the rest with the points read (as the driver estimates
    them, one path → tile lookup for all jobs).  Each the median of 3 runs."""
    import statistics

    import numpy as np

    from pcassoc.tiling import _estimated_points, plan_tiles
    from pcassoc.types import Scatterers

    index = _big_index(crs, tiles)
    n = tiles * per_tile
    low, high = index.bounds[:, :2].min(axis=0), index.bounds[:, 2:].max(axis=0)
    xyz = np.column_stack([np.random.default_rng(1).uniform(low, high, (n, 2)), np.zeros(n)])
    scatterers = Scatterers(tuple(map(str, range(n))), xyz, np.tile(np.eye(3), (n, 1, 1)),
                            crs=index.crs)
    median = lambda func: statistics.median(_timed(func)[1] for _ in range(3))  # noqa: E731
    owner = median(lambda: np.argsort(index.owner_of(xyz), kind="stable"))
    plan = median(lambda: plan_tiles(index, scatterers, halo))
    jobs, numbers = plan_tiles(index, scatterers, halo), dict(zip(index.paths, range(tiles)))
    points = median(lambda: [_estimated_points(job, index, numbers) for job in jobs])
    return {"tiles": tiles, "scatterers": n, "owner_s": owner, "plan_s": plan - owner + points}


def _child_serial(args) -> None:
    """The driver's serial parts: index, plan, merge, writing; and the check's jobs
    ((points inside tile + halo, points in the files read), from the headers)."""
    import statistics

    from bench_lidar import report_result
    from pcassoc.io import index_tiles
    from pcassoc.sar.ps_table import read_ps_table
    from pcassoc.tiling import _estimated_points, halo_m, plan_tiles
    from pcassoc.workflow import AssociationOptions

    paths = sorted(Path(args.folder).glob("tile_*.laz"))
    header = statistics.median(_timed(index_tiles, paths)[1] for _ in range(5)) / len(paths)
    plans = [_plan_times(index_tiles(paths).crs, t, k, float(args.halo))
             for t, k in ((400, 50), (1600, 50), (1600, 1000), (6400, 50), (25600, 10))]
    with open(args.outcome, "rb") as handle:
        outcome, part = pickle.load(handle)
    merges = []
    for copies, per_tile, write in ((4, 1, True), (64, 1, True), (16, 4, False), (64, 4, True),
                                    (16, 16, False), (32, 4, False), (256, 1, False)):
        out = Path(args.out) / f"merge_{copies}_{per_tile}"
        out.mkdir()
        merge, written, grown = _merge_and_write(outcome, part, copies, per_tile, out, write)
        merges.append({"tiles": copies, "links": copies * per_tile * len(outcome.rows),
                       "merge_s": merge, "write_s": written, "grown_b": grown})
    index = index_tiles(sorted(Path(args.check_folder).glob("tile_*.laz")))
    scatterers = read_ps_table(args.check_table, target_crs=index.crs)
    jobs = plan_tiles(index, scatterers, halo_m(scatterers, AssociationOptions(), 60.0))
    counts = dict(zip(index.paths, index.point_count.tolist()))
    report_result({"header_s": header, "plans": plans, "merges": merges[1:],  # 1st: imports
                   "check_jobs": [(_estimated_points(j, index),
                                   sum(counts[p] for p in j.read_paths)) for j in jobs]})


def _fitted(columns: list[list[float]], y: list[float]) -> tuple[list[float], str]:
    """:func:`fit_terms`' costs and ``measured - fit: …`` of each of ``y``, seconds."""
    k = fit_terms(columns, y)
    fit = [sum(kj * col[i] for kj, col in zip(k, columns)) for i in range(len(y))]
    return k, "measured - fit: " + ", ".join(f"{a - b:+.3f}" for a, b in zip(y, fit)) + " s"


def _serial_fits(serial: dict) -> tuple[dict, list[str]]:
    """The plan's and the merge's costs and a line on each fit."""
    p, m = serial["plans"], serial["merges"]
    tiles, n, links = [x["tiles"] for x in p], [x["tiles"] for x in m], [x["links"] for x in m]
    owner, owner_misfit = _fitted([[x["scatterers"] for x in p]], [x["owner_s"] for x in p])
    rest, rest_misfit = _fitted([tiles, [t * t for t in tiles]], [x["plan_s"] for x in p])
    one, merged = [1.0] * len(m), [x["merge_s"] for x in m]
    merge, merge_misfit = _fitted([one, n, links], merged)
    square, square_misfit = _fitted([one, n, links, [a * b for a, b in zip(n, links)]], merged)
    per = ", ".join(f"{x['tiles']:,} tiles {x['owner_s'] / x['scatterers'] * 1e9:.0f}" for x in p)
    return {"owner_s": owner[0], "plan_tile_s": rest[0], "plan_s": rest[1],
            "merge_fixed_s": merge[0], "merge_tile_s": merge[1], "merge_link_s": merge[2]}, [
        f"owners and their sort = {owner[0] * 1e9:.0f} ns × scatterers ({owner_misfit}; "
        f"ns a scatterer at {per})",
        f"plan's rest = {rest[0] * 1e6:.1f} µs × tiles + {rest[1] * 1e9:.2f} ns × tiles² "
        f"({rest_misfit})",
        f"merge = {merge[0]:.3f} s + {merge[1] * 1e3:.2f} ms × tiles + {merge[2] * 1e6:.2f} µs "
        f"× links ({merge_misfit}); a tile × link term fitted too: {square[3] * 1e12:.1f} ps "
        f"({square_misfit})"]


def _costs(tiles: list[dict], dask: dict, serial: dict, main: dict) -> tuple[Costs, list[str]]:
    """The model's inputs from the children's figures; a line on each fit."""
    read = fit_line([t["points_files"] for t in tiles], [t["read_s"] for t in tiles])
    work = fit_line([t["points_halo"] for t in tiles], [t["job_s"] - t["read_s"] for t in tiles])
    peaks = [t for t in tiles if t["peak_b"] is not None]
    rss = fit_line([t["points_halo"] for t in peaks], [t["peak_b"] for t in peaks])
    fitted, serial_lines = _serial_fits(serial)
    writes = [x for x in serial["merges"] if x["write_s"] is not None]
    write = fit_line([x["links"] for x in writes], [x["write_s"] for x in writes])
    grown = [x for x in writes if x["grown_b"] is not None]
    costs = Costs(
        read_fixed_s=read[1], read_point_s=read[0], work_fixed_s=work[1],
        work_point_s=work[0], rss_fixed_b=rss[1], rss_point_b=rss[0],
        worker_first_s=main["imports_s"] + main["small_s"], task_s=dask["task_s"],
        job_task_s=dask["job_task_s"],
        index_tile_task_s=max(0.0, (dask["big_task_s"] - dask["job_task_s"]) / dask["big_tiles"]),
        args_b=dask["args_b"],
        index_tile_b=(dask["big_args_b"] - dask["args_b"]) / dask["big_tiles"],
        header_s=serial["header_s"], **fitted, write_fixed_s=write[1], write_link_s=write[0],
        driver_link_b=fit_line([x["links"] for x in grown], [x["grown_b"] for x in grown])[0],
        start_s=dask["wall_s"] - dask["inside_s"] + dask["imports_s"],
        cluster_start_s=dask["cluster_start_s"], cluster_close_s=dask["cluster_close_s"])
    rest = lambda t: t["job_s"] - t["read_s"]  # noqa: E731
    fits = [f"{name} = {b:.2f} s + {a * 1e6:.3f} µs × {x.replace('_', ' ')} (measured - fit: "
            + ", ".join(f"{y(t) - (b + a * t[x]):+.2f}" for t in tiles) + " s)"
            for name, (a, b), x, y in (("read", read, "points_files", lambda t: t["read_s"]),
                                       ("rest", work, "points_halo", rest))]
    fits.append(f"worker's peak RSS = {rss[1] / GIB:.2f} GiB + {rss[0]:.0f} B × points halo")
    return costs, fits + serial_lines


def _print_measured(tiles: list[dict], fits: list[str], c: Costs, dask: dict, serial: dict,
                    main: dict) -> None:
    print("measured, each part a fresh process; tile jobs on one thread, as a Dask worker "
          "runs them:")
    for t in tiles:
        peak = "unknown" if t["peak_b"] is None else f"{t['peak_b'] / GIB:.2f} GiB"
        print(f"  tile {t['tile_m']:g} m: the centre job opens {t['files']} files, "
              f"{t['points_files']:,} points decoded (points files), {t['points_halo']:,} "
              f"inside tile + halo (points halo); read {t['read_s']:.1f} s, rest "
              f"{t['job_s'] - t['read_s']:.1f} s, peak RSS {peak}; {t['links']:,} scatterers")
    print("".join(f"  fit: {line}\n" for line in fits), end="")
    print(f"  a worker's first job: imports {main['imports_s']:.1f} s + a 60 m job "
          f"{main['small_s']:.1f} s (the compiled kernels loaded); tiles: "
          f"{main['points'] / main['area_m2']:.1f} points/m² (headers), "
          f"{main['laz_b'] / main['points']:.2f} LAZ bytes a point; halo {main['halo_m']:.1f} m")
    print(f"  Dask, LocalCluster of 2 workers: start {c.cluster_start_s:.1f} s, close "
          f"{c.cluster_close_s:.1f} s; trivial tasks {c.task_s * 1e3:.2f} ms each (2000, "
          f"throughput), {dask['round_trip_s'] * 1e3:.2f} ms one at a time; with a job's "
          f"arguments ({dask['args_b'] / 1e3:.0f} kB) {c.job_task_s * 1e3:.2f} ms; with an "
          f"index of {dask['big_tiles']:,} tiles ({dask['big_args_b'] / 1e6:.1f} MB) "
          f"{dask['big_task_s'] * 1e3:.1f} ms")
    plans = "; ".join(f"{p['tiles']:,} tiles, {p['scatterers']:,} scatterers: owners "
                      f"{p['owner_s']:.3f} s, rest {p['plan_s']:.3f} s" for p in serial["plans"])
    print(f"  driver: start and imports {c.start_s:.1f} s; index {c.header_s * 1e3:.2f} ms a "
          f"header; plan ({plans}; the rest: neighbours, jobs, points read)")
    print("  driver: merge (" + ", ".join(f"{x['tiles']} tiles × {x['links'] // x['tiles']:,} "
                                          f"links {x['merge_s']:.3f} s" for x in serial["merges"])
          + f"); writing {c.write_fixed_s:.2f} s + {c.write_link_s * 1e6:.1f} µs a link; "
          f"peak RSS {c.driver_link_b:.0f} B more a link")


def _hours(seconds: float) -> str:
    return f"{seconds / 3600:.1f} h" if seconds >= 3600 else f"{seconds:.0f} s"


def _print_estimate(c: Costs, args, main: dict) -> None:
    points_m2 = args.points_m2 or main["points"] / main["area_m2"]
    given = dict(area_km2=args.area_km2, tile_m=args.country_tile_m, points_m2=points_m2,
                 cores=args.cores, halo_m=main["halo_m"], scatterers_km2=args.scatterers_km2,
                 storage_mb_s=args.storage_mb_s,
                 laz_bytes_per_point=main["laz_b"] / main["points"])
    e = estimate(c, **given)
    p, s = e["parallel"], e["serial"]
    print(f"\nestimate: {args.area_km2:,.0f} km² in tiles of {args.country_tile_m:g} m at "
          f"{points_m2:.1f} points/m², {args.scatterers_km2:,.0f} scatterers/km², "
          f"{args.cores} single-threaded workers, storage {args.storage_mb_s:g} MB/s (assumed)")
    print(f"  {e['tiles']:,} tiles; a job opens {e['files_per_job']} files "
          f"({e['points_files'] / 1e6:.1f} M points decoded, "
          f"{e['read_bytes'] / e['tiles'] / 1e6:.0f} MB), {e['points_halo'] / 1e6:.1f} M "
          f"inside tile + halo ({e['overlap']:.2f}x the "
          f"tile): {e['job_s']:.0f} s on one core, peak RSS {e['worker_rss_b'] / GIB:.1f} GiB")
    print(f"  parallel: cores {_hours(p['cores'])} ({e['core_s'] / 3600:,.0f} core-hours), "
          f"storage {_hours(p['storage'])} ({e['read_bytes'] / 1e12:.1f} TB read; it bounds "
          f"below {e['storage_bound_mb_s']:.0f} MB/s), tasks {_hours(p['tasks'])} (each "
          f"carries the {e['tiles']:,}-tile index: {e['tasks_b'] / GIB:,.0f} GiB of arguments)")
    print("  serial: " + ", ".join(f"{k} {_hours(v)}" for k, v in s.items())
          + f"; the driver holds {e['links'] / 1e6:.0f} M links, "
          f"~{e['driver_rss_b'] / GIB:.0f} GiB")
    print(f"  wall {_hours(e['wall_s'])}: bound by the {e['bound']}; the serial parts "
          f"{sum(s.values()) / e['wall_s']:.0%} of it")
    own = replace(c, index_tile_task_s=0.0)  # a task carrying its part of the index only
    for label, costs, key, value in (
            ("at 10 points/m²", c, "points_m2", 10.0), ("at 20 points/m²", c, "points_m2", 20.0),
            ("tiles of 500 m", c, "tile_m", 500.0), ("tiles of 2000 m", c, "tile_m", 2000.0),
            ("1,000 scatterers/km²", c, "scatterers_km2", 1000.0), ("256 cores", c, "cores", 256),
            ("no task × tile (each task its part of the index)", own, "cores", args.cores)):
        o = estimate(costs, **{**given, key: value})
        print(f"  {label}: wall {_hours(o['wall_s'])} ({o['bound']} "
              f"{_hours(o['parallel'][o['bound']])}, serial {_hours(sum(o['serial'].values()))}"
              f"), {o['tiles']:,} tiles, {o['overlap']:.2f}x, {o['worker_rss_b'] / GIB:.1f} GiB")


def _print_check(c: Costs, jobs: list[tuple[int, int]], links: int) -> None:
    print(f"\ncheck: the default bench_tiles.py run ({len(jobs)} tiles of 120 m, 10 points/m², "
          f"{links:,} scatterers; storage not counted), the model's whole process:")
    for workers in (1, 2):
        r = predict_run(c, jobs, workers, links)
        print(f"  {workers} worker{'s' if workers > 1 else ''}: {r['wall_s']:.1f} s (jobs "
              f"{min(r['jobs_s']):.1f}–{max(r['jobs_s']):.1f} s each; parallel part "
              f"{r['parallel_s']:.1f} s with the workers' first jobs, serial "
              f"{sum(r['serial'].values()):.1f} s)")
    big = max(halo for halo, _ in jobs)
    print(f"  a worker's peak RSS: {(c.rss_fixed_b + c.rss_point_b * big) / GIB:.2f} GiB (the "
          f"largest job, {big:,} points inside tile + halo)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add = parser.add_argument
    add("--tile-m", type=float, default=250.0, help="the tile size measured, metres (its "
        "job's outcome is merged, its arguments sent to Dask)")
    add("--fit-m", type=float, nargs="*", default=[125.0, 500.0],
        help="more tile sizes measured, metres (the cost lines are fitted to all)")
    add("--density", type=float, default=15.0, help="the generator's points/m²")
    add("--scatterers-km2", type=float, default=8000.0)
    add("--seed", type=int, default=1)
    add("--area-km2", type=float, default=40000.0)
    add("--cores", type=int, default=64)
    add("--country-tile-m", type=float, default=1000.0)
    add("--points-m2", type=float, default=0.0,
        help="points/m² of the estimate (default: the measured tiles')")
    add("--storage-mb-s", type=float, default=1000.0,
        help="assumed read bandwidth of the shared storage, all workers together, MB/s")
    add("--index-tiles", type=int, default=0,
        help="tiles of the index the measured tasks carry (default: the estimate's)")
    add("--child", choices=("tile", "dask", "serial"), help=argparse.SUPPRESS)
    for hidden in ("--folder", "--table", "--out", "--outcome", "--check-folder",
                   "--check-table", "--reply-b", "--halo"):
        add(hidden, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        {"tile": _child_tile, "dask": _child_dask, "serial": _child_serial}[args.child](args)
        return
    args.sizes = sorted({args.tile_m, *args.fit_m})
    if min(args.sizes) <= 0 or args.cores < 1 or args.storage_mb_s <= 0:
        parser.error("--tile-m, --fit-m, --cores, --storage-mb-s: expected positive values")
    args.index_tiles = (args.index_tiles
                        or math.ceil(args.area_km2 * 1e6 / args.country_tile_m ** 2))
    _run(args)


def _run(args) -> None:
    import bench_tiles
    from bench_lidar import load_note, run_child

    load = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        root, t0, tiles = Path(tmp), time.perf_counter(), []
        for size in args.sizes:  # a 3 × 3 grid of tiles and a table for each size
            (root / f"{size:g}").mkdir()
            paths = bench_tiles.make_tiles(root / f"{size:g}", size, (3, 3), args.density,
                                           args.seed)
            count = max(1, round(args.scatterers_km2 * (3 * size) ** 2 / 1e6))
            bench_tiles.plant_table(root / f"{size:g}" / "ps.csv", paths, count, args.seed)
        check = root / "check"  # the default bench_tiles.py tiles and table
        check.mkdir()
        bench_tiles.plant_table(check / "ps.csv",
                                bench_tiles.make_tiles(check, 120.0, (4, 2), 10.0, 1), 4000, 1)
        print(f"tiles made in {time.perf_counter() - t0:.0f} s: a 3 × 3 grid for each of "
              f"{', '.join(f'{s:g}' for s in args.sizes)} m at {args.density:g} points/m² "
              f"(generator), {args.scatterers_km2:,.0f} scatterers/km²; {os.cpu_count()} "
              "cores", flush=True)
        for size in args.sizes:
            folder, out = root / f"{size:g}", root / f"outcome_{size:g}.pickle"
            tiles.append({**run_child(__file__, ["--child", "tile", "--folder", str(folder),
                                                 "--table", str(folder / "ps.csv"),
                                                 "--out", str(out)],
                                      env={**os.environ, **WORKER_ENV}),
                          "tile_m": size, "outcome": out})
            print(f"tile job {size:g} m measured", file=sys.stderr, flush=True)
        main = next(t for t in tiles if t["tile_m"] == args.tile_m)
        folder = root / f"{args.tile_m:g}"
        dask = run_child(__file__, ["--child", "dask", "--folder", str(folder), "--table",
                                    str(folder / "ps.csv"), "--reply-b", str(main["outcome_b"]),
                                    "--index-tiles", str(args.index_tiles)])
        serial = run_child(__file__, ["--child", "serial", "--folder", str(folder),
                                      "--outcome", str(main["outcome"]), "--out", tmp,
                                      "--halo", str(main["halo_m"]), "--check-folder",
                                      str(check), "--check-table", str(check / "ps.csv")])
    costs, fits = _costs(tiles, dask, serial, main)
    _print_measured(tiles, fits, costs, dask, serial, main)
    print("model: job = read fixed + d · points files + rest fixed + a · points halo; wall = "
          "max(cores: ceil(tiles / cores) · job + first job, storage: bytes read / bandwidth, "
          "tasks: tiles · task(tiles)) + serial (start, cluster, index, plan, merge, write)")
    _print_check(costs, serial["check_jobs"], 4000)
    _print_estimate(costs, args, main)
    print(load_note(load))


if __name__ == "__main__":
    main()
