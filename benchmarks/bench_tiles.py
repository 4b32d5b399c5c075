"""Benchmark of tiled runs: 2 Dask workers against the default in-process run, and 1 worker.

A synthetic city (``make_delft.urban_tile``) is cut into a grid of square LAZ tiles
(default 4 × 2 tiles of 120 m, 10 points/m²), scatterers are planted on its ground and
building points with Table I covariances (heading 196.2°, incidence 24.2°, σ r, a, c =
0.5, 0.3, 1.5 m), and ``pcassoc.tiling.associate_tiles`` links them with facets.  Each run
is a fresh process of its own (this script with ``--child``), as a ``pcassoc link`` command
would be; ``--repeat`` rounds are interleaved, and figures are the min and the median:

- in-process (tiles one after another, each tile's facet step on every core: what
  ``pcassoc link`` does without ``--workers``), on a ``LocalCluster`` of 1 worker and of 2
  workers (its start included): the whole process's wall time (start to exit); the
  headline, 2 workers against the in-process run; 2 workers against 1 (Dask's scaling);
  whether the runs wrote byte-identical ``links.csv`` / ``links.ply`` / ``links.geojson``;
- the machine's ceiling for this speed-up: one tile's job twice on 1 worker against once
  on each of 2 workers at the same time;
- memory: each run's own peak RSS (VmHWM, exact), with the peaks of its facet child
  processes or of its Dask workers; and one tile's job alone (the run over all tiles given
  only the scatterers of the tile that reads the most points with its halo) against the
  run over all tiles, both in-process.

    .venv/bin/python benchmarks/bench_tiles.py
    .venv/bin/python benchmarks/bench_tiles.py --tile-m 250 --grid 4 2 --density 15
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import tempfile
import time
from pathlib import Path

import laspy
import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "samples"))
sys.path.insert(0, str(HERE))

import make_delft  # noqa: E402
from bench_lidar import (  # noqa: E402  (measuring)
    PeakMeter, add_round_arguments, load_note, report_result, run_child, spread)
from bench_pipeline import children_peaks_kib  # noqa: E402

from pcassoc.sar.covariance import jacobian_from_angles  # noqa: E402
from pcassoc.workflow import AssociationOptions  # noqa: E402


def make_tiles(folder: Path, tile_m: float, grid: tuple[int, int], density: float,
               seed: int) -> list[Path]:
    nx, ny = grid
    size = tile_m * max(nx, ny)
    scene = make_delft.urban_tile(size_m=size, seed=seed, density_per_m2=density)
    origin = np.array([84000.0, 446000.0])
    ij = np.floor((scene.xyz[:, :2] - origin) / tile_m).astype(int)
    paths = []
    for j in range(ny):
        for i in range(nx):
            mask = (ij[:, 0] == i) & (ij[:, 1] == j)
            path = folder / f"tile_{i}_{j}.laz"
            part = make_delft.Scene(scene.xyz[mask], scene.classification[mask],
                                    scene.truth_facet[mask], scene.truth)
            make_delft.write_laz(part, path)
            paths.append(path)
    return paths


def plant_table(path: Path, tiles: list[Path], count: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    xyz = np.concatenate([np.column_stack([np.asarray(las.x), np.asarray(las.y),
                                           np.asarray(las.z)])[np.isin(las.classification, (2, 6))]
                          for las in (laspy.read(t) for t in tiles)])
    truth = xyz[rng.choice(len(xyz), count, replace=False)]
    jac = jacobian_from_angles(196.2, 24.2)[0]
    cov = jac @ np.diag(np.square([0.5, 0.3, 1.5])) @ jac.T
    mu = truth + rng.multivariate_normal(np.zeros(3), cov, count)
    terms = [cov[0, 0], cov[0, 1], cov[0, 2], cov[1, 1], cov[1, 2], cov[2, 2]]
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["id", "x", "y", "z", "cxx", "cxy", "cxz", "cyy", "cyz", "czz"])
        for k, p in enumerate(mu):
            writer.writerow([f"P{k:06d}", *(f"{v:.4f}" for v in p), *(f"{v:.8g}" for v in terms)])


def _largest_tile(tiles: list[Path], table: Path) -> tuple[int, str]:
    """Index of the tile whose job reads the most points (its own and its halo's, from
    the headers): the job that needs the most memory; and a line on its halo."""
    from pcassoc.io import index_tiles
    from pcassoc.sar.ps_table import read_ps_table
    from pcassoc.tiling import _estimated_points, halo_m, plan_tiles

    index = index_tiles(tiles)
    scatterers = read_ps_table(table, target_crs=index.crs)
    halo = halo_m(scatterers, AssociationOptions(), 60.0)
    jobs = plan_tiles(index, scatterers, halo)
    job = max(jobs, key=lambda job: _estimated_points(job, index))
    read, own = _estimated_points(job, index), int(index.point_count[job.number])
    return job.number, (f"halo {halo:.1f} m (gate reach + 60 m): the {tiles[job.number].name} "
                        f"job reads ~{read:,} points (from the headers), {read / own:.2f}x "
                        f"its tile's own {own:,}")


def _keep_rows_of_tile(table: Path, out: Path, tiles: list[Path], tile: int) -> None:
    """Copy the rows of ``table`` that ``tiles[tile]`` owns (its index bounds hold them)."""
    from pcassoc.io import index_tiles

    index = index_tiles(tiles)
    with open(table, newline="") as source, open(out, "w", newline="") as target:
        reader, writer = csv.reader(source), csv.writer(target)
        writer.writerow(next(reader))
        rows = list(reader)
        owner = index.owner_of(np.array([[float(r[1]), float(r[2])] for r in rows]))
        writer.writerows(r for r, o in zip(rows, owner) if o == tile)


def _scaling_ceiling(tiles: list[Path], table: Path, tile: int) -> tuple[float, float]:
    """The machine's ceiling for this work: the job of ``tiles[tile]`` twice on one worker
    against once on each of two workers (no imbalance, no scheduling between them).

    Returns (seconds on 1 worker, seconds on 2 workers), both warm.
    """
    from distributed import Client, LocalCluster, wait

    from pcassoc.io import index_tiles
    from pcassoc.sar.ps_table import read_ps_table
    from pcassoc.tiling import halo_m, plan_tiles, run_tile_job

    options = AssociationOptions()
    index = index_tiles(tiles)
    scatterers = read_ps_table(table, target_crs=index.crs)
    job = next(j for j in plan_tiles(index, scatterers, halo_m(scatterers, options, 60.0))
               if j.number == tile)
    part = scatterers.subset(job.rows)
    cells = (options.facets.cluster_cell_m, options.facets.ground_cell_m)
    seconds = []
    for workers in (1, 2):
        with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                          dashboard_address=None) as cluster, Client(cluster) as client:
            wait([client.submit(run_tile_job, job, part, options, index, cells, pure=False)
                  for _ in range(workers)])  # warm every worker
            start = time.perf_counter()
            wait([client.submit(run_tile_job, job, part, options, index, cells, pure=False)
                  for _ in range(2)])
            seconds.append(time.perf_counter() - start)
    return seconds[0], seconds[1]


def _worker_peak_kib() -> int:
    """In a Dask worker: its own VmHWM, KiB (defined here, so it is sent by value)."""
    with open("/proc/self/status") as status:
        return next(int(line.split()[1]) for line in status if line.startswith("VmHWM:"))


def _child_run(args) -> None:
    """One tiled run in this fresh process; reports its figures."""
    import pcassoc.tiling as tiling

    meter = PeakMeter()
    clients, workers_kib = [], {}
    if hasattr(tiling, "_client") and hasattr(tiling, "_run_jobs"):
        # the workers' own peaks, asked of them before the cluster closes
        make_client, run_jobs = tiling._client, tiling._run_jobs

        def client(*a, **k):
            pair = make_client(*a, **k)
            clients.append(pair[0])
            return pair

        def jobs(*a, **k):
            try:
                return run_jobs(*a, **k)
            finally:
                for c in clients:
                    if c is not None:
                        workers_kib.update(c.run(_worker_peak_kib))

        tiling._client, tiling._run_jobs = client, jobs
    tiles = sorted(Path(args.tiles).glob("tile_*.laz"))
    t0 = time.perf_counter()
    tiling.associate_tiles(tiles, Path(args.table), Path(args.out), AssociationOptions(),
                           workers=args.workers or None)
    report_result({"associate_s": time.perf_counter() - t0, "peak_kib": meter.since_start_kib(),
                   "children": children_peaks_kib(),
                   "workers": sorted(workers_kib.values()) if workers_kib else None,
                   "asked_workers": any(c is not None for c in clients)})


def _memory(run: dict) -> str:
    """A run's own peak and its helpers' (facet children or Dask workers), GiB."""
    own = run["peak_kib"] / 2**20
    if run["workers"]:
        helpers = [("worker", kib) for kib in run["workers"]]
    elif run["asked_workers"] and run["workers"] is None:
        return f"{own:.2f} GiB, workers' peaks unknown"
    else:
        helpers = [(name, kib) for name, kib in run["children"] if name != "resource tracker"]
    listed = " + ".join(f"{kib / 2**20:.2f}" for _, kib in helpers)
    total = own + sum(kib for _, kib in helpers) / 2**20
    return f"{own:.2f}" + (f" + {listed} = {total:.2f}" if helpers else "") + " GiB"


def _total_gib(run: dict) -> float:
    helpers = run["workers"] or [kib for name, kib in run["children"] if name != "resource tracker"]
    return (run["peak_kib"] + sum(helpers)) / 2**20


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tile-m", type=float, default=120.0)
    parser.add_argument("--grid", type=int, nargs=2, default=(4, 2))
    parser.add_argument("--density", type=float, default=10.0)
    parser.add_argument("--scatterers", type=int, default=4000)
    parser.add_argument("--seed", type=int, default=1)
    add_round_arguments(parser, "timed run")
    parser.add_argument("--tiles", help=argparse.SUPPRESS)
    parser.add_argument("--table", help=argparse.SUPPRESS)
    parser.add_argument("--out", help=argparse.SUPPRESS)
    parser.add_argument("--workers", type=int, default=0, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        _child_run(args)
        return
    if args.repeat < 1:
        parser.error(f"--repeat: expected at least 1 run, got {args.repeat}")
    load = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        t0 = time.perf_counter()
        tiles = make_tiles(folder, args.tile_m, tuple(args.grid), args.density, args.seed)
        n_points = sum(laspy.open(t).header.point_count for t in tiles)
        table = folder / "ps.csv"
        plant_table(table, tiles, args.scatterers, args.seed)
        print(f"{len(tiles)} tiles of {args.tile_m:g} m, {n_points:,} points, "
              f"{args.scatterers:,} scatterers (made in {time.perf_counter() - t0:.1f} s); "
              f"{os.cpu_count()} cores; each run a fresh process, {args.repeat} round(s) "
              f"interleaved")
        # one tile's job alone: the run over all tiles with only the scatterers of the
        # tile whose job reads the most points
        one, halo_line = _largest_tile(tiles, table)
        print(halo_line)
        one_table = folder / "ps_one.csv"
        _keep_rows_of_tile(table, one_table, tiles, one)

        def run(name: str, workers: int, ps: Path = table) -> dict:
            out = folder / f"out_{name.replace(' ', '_')}_{len(outputs)}"
            outputs.append(out)
            return {**run_child(__file__, ["--child", "--tiles", str(folder), "--table",
                                           str(ps), "--out", str(out),
                                           "--workers", str(workers)]), "out": out}

        outputs: list[Path] = []
        runs: dict[str, list[dict]] = {}
        configs = (("in-process", 0), ("1 worker", 1), ("2 workers", 2))
        for round_ in range(args.repeat):
            for name, workers in configs:
                runs.setdefault(name, []).append(run(name, workers))
            print(f"round {round_ + 1} of {args.repeat} done", file=sys.stderr, flush=True)
        alone = run("one tile", 0, one_table)

        print(f"\n{'run':<12}{'whole process s':>26}   peak RSS: the run's process + its "
              f"facet children or Dask workers (largest round)")
        for name, done in runs.items():
            peak = max(done, key=_total_gib)
            print(f"{name:<12}{spread([r['wall_s'] for r in done], 1):>26}   {_memory(peak)}")
        print("(whole process: start to exit, start-up, imports and the cluster's start "
              "included)")

        def ratio(slow: str, fast: str, what: str) -> None:
            values = [a["wall_s"] / b["wall_s"] for a, b in zip(runs[slow], runs[fast])]
            print(f"whole process, {slow} / {fast}: {spread(values, unit='x')} ({what}; "
                  f"paired by round; above 1: {fast} is faster)")

        ratio("in-process", "2 workers",
              "headline: 2 workers against the default run without --workers, whose facet "
              "steps use every core")
        ratio("1 worker", "2 workers", "Dask's scaling: each worker on one thread")
        biggest = max(runs["in-process"], key=_total_gib)
        print(f"one tile's job alone ({tiles[one].name} and its halo), in-process: peak "
              f"{_memory(alone)}; all {len(tiles)} tiles in-process: {_memory(biggest)} "
              f"({_total_gib(biggest) / _total_gib(alone):.2f}x)")
        one_worker, two_workers = _scaling_ceiling(tiles, table, one)
        print(f"ceiling of this machine for this work: the {tiles[one].name} job twice, on 1 "
              f"worker {one_worker:.1f} s, on 2 workers at once {two_workers:.1f} s: "
              f"{one_worker / two_workers:.2f}x (warm workers, in one process)")
        reference = outputs[0]
        same = all((out / f"links.{k}").read_bytes() == (reference / f"links.{k}").read_bytes()
                   for out in outputs[:-1] for k in ("csv", "ply", "geojson"))
        print(f"byte-identical links.csv / links.ply / links.geojson across the runs: {same}")
    print(load_note(load))


if __name__ == "__main__":
    main()
