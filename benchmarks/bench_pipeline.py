"""Benchmark of the whole pipeline on one tile: read, downsample, facets, link, write.

On the urban tile of bench_lidar.py (1 km², ~24 M points at 20 points/m², cached under
benchmarks/.cache/), ``--scatterers`` scatterers (default 100 k) are planted on ground and
building points with the Table I covariance (heading 196.2°, incidence 24.2°, σ r, a, c =
0.5, 0.3, 1.5 m) and a position error drawn from it, and written as a PS table (CSV).
Then ``pcassoc.workflow.associate`` runs on the LAZ tile and the table, as ``pcassoc link``
does, with ``--voxel`` downsampling and the facet step on ``--processes`` processes (and,
with ``--compare-one-process``, also on one process).  Each run is a fresh process of its
own (this script with ``--child``); ``--repeat`` rounds are interleaved, and each figure is
printed as the min and the median over the rounds.  It prints the wall time of the whole
process (start to exit) and of each stage (the functions ``associate`` calls, timed where
they are called), the gated pairs per second of the link, and memory: the run's own peak
RSS since its start, each stage's peak, and the peak of each of the facet step's child
processes (all VmHWM, exact).

    .venv/bin/python benchmarks/bench_pipeline.py
    .venv/bin/python benchmarks/bench_pipeline.py --size-m 406 --scatterers 20000   # quick
"""

from __future__ import annotations

import argparse
import csv
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from bench_lidar import (  # noqa: E402  (the shared tile generator and measuring)
    PeakMeter, _tile, add_round_arguments, load_note, report_result, run_child, spread,
    status_kib)
from bench_link import _plant_scatterers  # noqa: E402  (Table I scatterers)

#: The functions a run calls, each with the module that calls it (by that name).
STAGE_MODULES = {"read_scatterers": "pcassoc.workflow", "read_lidar": "pcassoc.workflow",
                 "voxel_downsample": "pcassoc.workflow", "check_vertical": "pcassoc.chain",
                 "extract_facets": "pcassoc.chain", "candidates_from": "pcassoc.chain",
                 "link": "pcassoc.chain", "write_links": "pcassoc.workflow"}
STAGES = tuple(STAGE_MODULES)


def _instrument(meter: PeakMeter) -> tuple[dict[str, float], dict[str, int | None]]:
    """Wrap the stages: (seconds, peak RSS KiB of this process during the stage)."""
    import importlib

    spent = dict.fromkeys(STAGES, 0.0)
    peak: dict[str, int | None] = dict.fromkeys(STAGES, 0)
    for name in STAGES:
        module = importlib.import_module(STAGE_MODULES[name])
        original = getattr(module, name)

        def timed(*args, _original=original, _name=name, **kwargs):
            meter.reset()
            t0 = time.perf_counter()
            try:
                return _original(*args, **kwargs)
            finally:
                spent[_name] += time.perf_counter() - t0
                stage = meter.stage_kib()
                peak[_name] = None if stage is None else max(peak[_name], stage)

        setattr(module, name, timed)
    return spent, peak


def _write_table(path: Path, xyz: np.ndarray, cov: np.ndarray) -> None:
    terms = cov[:, [0, 0, 0, 1, 1, 2], [0, 1, 2, 1, 2, 2]]
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["id", "x", "y", "z", "cxx", "cxy", "cxz", "cyy", "cyz", "czz"])
        for k in range(len(xyz)):
            writer.writerow([f"P{k:07d}", *(f"{v:.4f}" for v in xyz[k]),
                             *(f"{v:.8g}" for v in terms[k])])


def children_peaks_kib() -> list[tuple[str, int]]:
    """(name, VmHWM KiB) of each live descendant of this process: each one's own peak
    since its exec (read from /proc, not ``getrusage(RUSAGE_CHILDREN)``, which would also
    count the pages of this process a child held before its exec)."""
    import psutil

    peaks = []
    for child in psutil.Process().children(recursive=True):
        try:
            line = " ".join(child.cmdline())
            name = ("resource tracker" if "resource_tracker" in line else
                    "worker" if "spawn_main" in line or "forkserver" in line else child.name())
            peaks.append((name, status_kib("VmHWM", child.pid)))
        except (OSError, psutil.Error):
            pass
    return peaks


def _child_run(args) -> None:
    """One pipeline run in this fresh process; reports its figures."""
    import pcassoc.chain
    import pcassoc.workflow
    from pcassoc.workflow import AssociationOptions, associate

    meter = PeakMeter()
    spent, peak = _instrument(meter)
    # the facet step, and the start of its processes while the tile is read, on
    # --processes processes
    extract, start = pcassoc.chain.extract_facets, pcassoc.workflow.start_processes
    pcassoc.chain.extract_facets = lambda *a, **k: extract(
        *a, **{**k, "processes": args.processes})
    pcassoc.workflow.start_processes = lambda n: start(n, processes=args.processes)
    t0 = time.perf_counter()
    result = associate([Path(args.tile)], Path(args.table), Path(args.out),
                       AssociationOptions(voxel_m=args.voxel))
    total = time.perf_counter() - t0
    links = result.links
    report_result({"stages": spent, "stage_peak_kib": peak, "associate_s": total,
                   "peak_kib": meter.since_start_kib(), "reset": meter.refused,
                   "children": children_peaks_kib(),
                   "linked": int((links.status == "linked").sum()), "n": len(links),
                   "pairs": int(np.sum(links.n_candidates))})


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size-m", type=float, default=1000.0)
    parser.add_argument("--density", type=float, default=20.0, help="points per m²")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--scatterers", type=int, default=100_000)
    parser.add_argument("--voxel", type=float, default=0.25, help="voxel edge, m")
    parser.add_argument("--processes", type=int, default=None,
                        help="processes of the facet step (default: every core)")
    parser.add_argument("--compare-one-process", action="store_true",
                        help="also run the whole pipeline with the facet step on 1 process")
    add_round_arguments(parser)
    parser.add_argument("--tile", help=argparse.SUPPRESS)
    parser.add_argument("--table", help=argparse.SUPPRESS)
    parser.add_argument("--out", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        if args.processes == 0:
            args.processes = None
        _child_run(args)
        return
    if args.repeat < 1:
        parser.error(f"--repeat: expected at least 1 run, got {args.repeat}")

    from pcassoc import read_lidar

    load = os.getloadavg()
    path = _tile(args.size_m, args.density, args.seed)
    with tempfile.TemporaryDirectory() as tmp:
        table = Path(tmp) / "ps.csv"
        points = read_lidar(path)
        xyz, cov, _ = _plant_scatterers(points, args.scatterers, np.random.default_rng(args.seed))
        n_points = len(points)
        del points
        _write_table(table, xyz, cov)
        print(f"tile {path.name}: {n_points:,} points; {args.scatterers:,} scatterers; "
              f"voxel {args.voxel:g} m; each run a fresh process, {args.repeat} round(s) "
              f"interleaved")
        configs = [args.processes] + ([1] if args.compare_one_process else [])
        runs: dict[str, list[dict]] = {}
        for round_ in range(args.repeat):
            for processes in configs:
                label = "every core" if processes is None else f"{processes}"
                out = Path(tmp) / f"out_{label.replace(' ', '_')}_{round_}"
                runs.setdefault(label, []).append(run_child(__file__, [
                    "--child", "--tile", str(path), "--table", str(table), "--out", str(out),
                    "--voxel", str(args.voxel), "--processes", str(processes or 0)]))
            print(f"round {round_ + 1} of {args.repeat} done", file=sys.stderr, flush=True)

    for label, done in runs.items():
        median = statistics.median
        print(f"\n-- facet step processes: {label}")
        print(f"  {'stage':<18} {'seconds':>8}  peak RSS of the run's process during the stage")
        for name in STAGES:
            peaks = [r["stage_peak_kib"][name] for r in done]
            shown = ("n/a" if None in peaks else f"{max(peaks) / 2**20:5.2f} GiB")
            print(f"  {name:<18} {median(r['stages'][name] for r in done):8.1f} s  {shown}")
        rest = [r["associate_s"] - sum(r["stages"].values()) for r in done]
        print(f"  {'rest':<18} {median(rest):8.1f} s")
        associate_s = [r["associate_s"] for r in done]
        print(f"  {'associate call':<18} {median(associate_s):8.1f} s  "
              f"({n_points / median(associate_s) / 1e6:.2f} M points/s)")
        whole = [r["wall_s"] for r in done]
        print(f"  whole process (start to exit, start-up and imports included): "
              f"{spread(whole, 1, ' s')}")
        first = done[0]
        link_s = median(r["stages"]["link"] for r in done)
        print(f"  linked {first['linked']:,} of {first['n']:,}; {first['pairs']:,} gated pairs, "
              f"{first['pairs'] / max(link_s, 1e-9) / 1e6:.1f} M pairs/s over the link call")
        own = max(r["peak_kib"] for r in done) / 2**20
        children = max(done, key=lambda r: r["peak_kib"])["children"]
        listed = ", ".join(f"{name} {kib / 2**20:.2f} GiB" for name, kib in children)
        total = own + sum(kib for _, kib in children) / 2**20
        print(f"  peak RSS (largest of the rounds): the run's process {own:.2f} GiB since "
              f"its start; its child processes: {listed or 'none'}; sum {total:.2f} GiB "
              f"(an upper bound: the peaks need not coincide)")
        refused = {r["reset"] for r in done if r["reset"]}
        if refused:
            print(f"  stage peaks unknown: {'; '.join(sorted(refused))}")
    if len(runs) > 1:
        main_label = next(iter(runs))
        every, one = runs[main_label], runs["1"]
        ratios = [a["wall_s"] / b["wall_s"] for a, b in zip(one, every)]
        print(f"\nwhole process, facet step on 1 process / on {main_label} (the rest of the "
              f"pipeline identical, paired by round): {spread(ratios, unit='x')}")
    print(load_note(load))


if __name__ == "__main__":
    main()
