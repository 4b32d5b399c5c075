"""Benchmark of the whole pipeline on one tile: read, downsample, facets, link, write.

On the urban tile of bench_lidar.py (1 km², ~24 M points at 20 points/m², cached under
benchmarks/.cache/), ``--scatterers`` scatterers (default 100 k) are planted on ground and
building points with the Table I covariance (heading 196.2°, incidence 24.2°, σ r, a, c =
0.5, 0.3, 1.5 m) and a position error drawn from it, and written as a PS table (CSV).
Then ``pcassoc.workflow.associate`` runs on the LAZ tile and the table, as ``pcassoc link``
does, with ``--voxel`` downsampling and the facet step on ``--processes`` processes (and,
side by side in the same run, on one process with ``--compare-one-process``).  It prints
the wall time of the whole call and of each stage (the functions ``associate`` calls,
timed where it calls them), the gated pairs per second of the link, and the peak RSS of
this process and of the facet step's child process.

    .venv/bin/python benchmarks/bench_pipeline.py
    .venv/bin/python benchmarks/bench_pipeline.py --size-m 406 --scatterers 20000   # quick
"""

from __future__ import annotations

import argparse
import csv
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from bench_link import _plant_scatterers, _status_kib  # noqa: E402  (Table I scatterers)
from bench_lidar import _tile  # noqa: E402  (the shared tile generator and its cache)
from bench_tiles import _reset_peak  # noqa: E402  (VmHWM back to the current RSS)

import pcassoc.workflow  # noqa: E402
from pcassoc import read_lidar  # noqa: E402
from pcassoc.workflow import AssociationOptions, associate  # noqa: E402

#: The functions ``associate`` calls, by the names its module calls them.
STAGES = ("read_scatterers", "read_lidar", "voxel_downsample", "check_vertical", "extract_facets",
          "candidates_from", "link", "write_links")


def _instrument() -> tuple[dict[str, float], dict[str, float]]:
    """Wrap the stages: (seconds, peak RSS GiB of this process during the stage)."""
    spent = dict.fromkeys(STAGES, 0.0)
    peak = dict.fromkeys(STAGES, 0.0)
    for name in STAGES:
        original = getattr(pcassoc.workflow, name)

        def timed(*args, _original=original, _name=name, **kwargs):
            _reset_peak()
            t0 = time.perf_counter()
            try:
                return _original(*args, **kwargs)
            finally:
                spent[_name] += time.perf_counter() - t0
                peak[_name] = max(peak[_name], _status_kib("VmHWM") / 2**20)

        setattr(pcassoc.workflow, name, timed)
    return spent, peak


def _write_table(path: Path, xyz: np.ndarray, cov: np.ndarray) -> None:
    terms = cov[:, [0, 0, 0, 1, 1, 2], [0, 1, 2, 1, 2, 2]]
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["id", "x", "y", "z", "cxx", "cxy", "cxz", "cyy", "cyz", "czz"])
        for k in range(len(xyz)):
            writer.writerow([f"P{k:07d}", *(f"{v:.4f}" for v in xyz[k]),
                             *(f"{v:.8g}" for v in terms[k])])


def _peak_gib(who: int) -> float:
    return resource.getrusage(who).ru_maxrss / 2**20


def _children_peak_gib() -> list[float]:
    """VmHWM of each live child (the facet step's pool), GiB.

    Read from /proc: ``getrusage(RUSAGE_CHILDREN)`` would count a spawned child's RSS
    before its exec, i.e. a copy of this process's page table, not its own use.
    """
    import psutil

    peaks = []
    for child in psutil.Process().children(recursive=True):
        try:
            with open(f"/proc/{child.pid}/status") as status:
                peaks += [int(line.split()[1]) / 2**20 for line in status
                          if line.startswith("VmHWM:")]
        except OSError:
            pass
    return peaks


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
    args = parser.parse_args()

    path = _tile(args.size_m, args.density, args.seed)
    with tempfile.TemporaryDirectory() as tmp:
        table = Path(tmp) / "ps.csv"
        points = read_lidar(path)
        xyz, cov, _ = _plant_scatterers(points, args.scatterers, np.random.default_rng(args.seed))
        n_points = len(points)
        del points
        _write_table(table, xyz, cov)
        print(f"tile {path.name}: {n_points:,} points; {args.scatterers:,} scatterers; "
              f"voxel {args.voxel:g} m")
        spent, peak = _instrument()
        runs = [args.processes] + ([1] if args.compare_one_process else [])
        totals = {}
        for processes in runs:
            options = AssociationOptions(voxel_m=args.voxel)
            original = pcassoc.workflow.extract_facets

            def facets(*a, _original=original, _processes=processes, **k):
                return _original(*a, processes=_processes, **k)

            pcassoc.workflow.extract_facets = facets
            for name in spent:
                spent[name] = peak[name] = 0.0
            t0 = time.perf_counter()
            result = associate([path], table, Path(tmp) / f"out{processes}", options)
            total = time.perf_counter() - t0
            pcassoc.workflow.extract_facets = original
            label = "every core" if processes is None else f"{processes}"
            totals[label] = total
            links = result.links
            print(f"\n-- facet step processes: {label}")
            print(f"  {'stage':<18} {'seconds':>8}  peak RSS of this process")
            for name, seconds in spent.items():
                print(f"  {name:<18} {seconds:8.1f} s  {peak[name]:6.2f} GiB")
            print(f"  {'rest':<18} {total - sum(spent.values()):8.1f} s")
            print(f"  {'whole pipeline':<18} {total:8.1f} s   "
                  f"({n_points / total / 1e6:.2f} M points/s)")
            linked = int((links.status == "linked").sum())
            pairs = int(np.sum(links.n_candidates))
            print(f"  linked {linked:,} of {len(links):,}; {pairs:,} gated pairs, "
                  f"{pairs / max(spent['link'], 1e-9) / 1e6:.1f} M pairs/s over the link call")
        children = _children_peak_gib()
        top = max(peak.values())
        print(f"\npeak RSS: this process {top:.2f} GiB (stage peaks; since start "
              f"{_peak_gib(resource.RUSAGE_SELF):.2f} GiB), facet child processes "
              f"{', '.join(f'{c:.2f}' for c in children) or 'none'} GiB; "
              f"sum {top + sum(children):.2f} GiB")
        if len(totals) > 1:
            print(f"whole pipeline, 1 process / every core: "
                  f"{totals['1'] / totals['every core']:.2f}x")


if __name__ == "__main__":
    main()
