"""Benchmark of the link writers on many links: seconds, file size and memory of each format.

The links are made as bench_link.py makes its writers' input: scatterers planted on the
ground and building points of a bench_lidar urban tile (here the smaller tile of
``--points``, default 1e6 points; the tile is cached under benchmarks/.cache/) with the
Table I covariance and a position error drawn from it, the LiDAR points as isotropic
candidates (σ = 0.1 m), and ``pcassoc.link`` (Bhattacharyya, gate p = 0.999).  They are
made once, by a process of their own, and pickled; then each format is written by a fresh
process (this script with ``--child FORMAT``) that loads them and calls
``write_links(links, folder, formats=[FORMAT])`` (ellipsoids at the default limit), and
one more writes the default formats together (``formats=None``, as ``pcassoc link``
does; the row ``default``).  ``gpkg``, not a default format, is measured when
``--formats`` names it.  With ``--baseline DIR`` (a folder holding an earlier ``pcassoc``
package, e.g. a ``git worktree`` of the previous commit) each row is measured twice, in
turn: by that package (``PYTHONPATH=DIR``), then by this one, on the same pickled links.

Printed per format: the seconds of the ``write_links`` call, the size of what it wrote
and the process's peak RSS during the call above its RSS just before it (VmHWM after a
reset through /proc/self/clear_refs: ``bench_lidar.PeakMeter``; "n/a" where the kernel
refuses the reset).  A writer that streams its rows keeps that peak far below the file's
size; one that builds its whole file in memory first shows at least the file's size.

    .venv/bin/python benchmarks/bench_writers.py                     # 1 M links
    .venv/bin/python benchmarks/bench_writers.py --links 100000 --formats csv geojson
    git worktree add /tmp/previous HEAD~1
    .venv/bin/python benchmarks/bench_writers.py --baseline /tmp/previous \
        --formats csv geojson parquet ply ellipsoids default gpkg
"""

from __future__ import annotations

import argparse
import gc
import math
import os
import pickle
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from bench_lidar import (  # noqa: E402  (the shared measuring)
    PeakMeter, load_note, report_result, run_child, status_kib)
from bench_link import (  # noqa: E402  (the writers' input, made as bench_link makes it)
    POINTS_PER_KM2_PER_DENSITY, _plant_scatterers, _scatterers, _tile)

from pcassoc.constants import DEFAULT_LINK_FORMATS, LINK_FORMATS  # noqa: E402

#: the rows: each default format alone, then all of them in one call
ROWS = (*DEFAULT_LINK_FORMATS, "default")
#: the rows --formats may name: also the formats written only when asked for
CHOICES = (*ROWS, *(f for f in LINK_FORMATS if f not in ROWS))


def _make_links(args) -> None:
    """Plant ``--links`` scatterers on the tile, link them, pickle the links to ``--save``."""
    from pcassoc import read_lidar
    from pcassoc.association import candidates_from, link

    t0 = time.perf_counter()
    points = read_lidar(Path(args.tile))
    candidates = candidates_from(points, sigma_m=args.sigma_m)
    xyz, cov, _ = _plant_scatterers(points, args.links, np.random.default_rng([args.seed, 1]))
    scatterers = _scatterers(xyz, cov, args.links, points.crs)
    links = link(scatterers, candidates, method="bhattacharyya",
                 gate_probability=args.gate_probability)
    with open(args.save, "wb") as handle:
        pickle.dump(links, handle, protocol=pickle.HIGHEST_PROTOCOL)
    report_result({"points": len(points), "linked": int(np.count_nonzero(links.candidate >= 0)),
                   "s": time.perf_counter() - t0})


def _sizes(folder: Path) -> dict[str, int]:
    return {p.name: p.stat().st_size for p in folder.iterdir() if p.is_file()}


def _child(args) -> None:
    """Load the pickled links, write ``--child`` (a format, or ``default``), measure."""
    import pcassoc
    from pcassoc.export.links import write_links

    with open(args.load, "rb") as handle:
        links = pickle.load(handle)
    gc.collect()
    folder = Path(tempfile.mkdtemp(prefix="bench-writers-", dir=args.dir))
    try:
        formats = None if args.child == "default" else [args.child]
        meter = PeakMeter()
        rss_before = status_kib("VmRSS")
        t0 = time.perf_counter()
        write_links(links, folder, formats=formats)
        seconds = time.perf_counter() - t0
        peak = meter.stage_kib()
        sizes = _sizes(folder)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    report_result({"s": seconds, "bytes": sum(sizes.values()), "files": sorted(sizes),
                   "rss_before_kib": rss_before, "peak_kib": peak, "reset": meter.refused,
                   "package": str(Path(pcassoc.__file__).parent)})


def _above(r: dict) -> str:
    return (f"{(r['peak_kib'] - r['rss_before_kib']) / 1024:7.0f} MiB"
            if r["peak_kib"] is not None else f"{'n/a':>11}")


def _row(name: str, r: dict, files: str) -> str:
    return (f"{name:<11} {r['s']:8.2f} {r['bytes'] / 1e6:9.1f} "
            f"{r['rss_before_kib'] / 1024:7.0f} MiB {_above(r)}  {files}")


def _ratios(r: dict, base: dict) -> str:
    """This package's figures against the baseline's: time and peak above start."""
    if r["peak_kib"] is None or base["peak_kib"] is None:
        peak = "n/a"
    else:
        above = [x["peak_kib"] - x["rss_before_kib"] for x in (r, base)]
        peak = f"{above[0] / max(1, above[1]):.2f}x"
    return f"(this one: {r['s'] / base['s']:.2f}x the time, {peak} the peak above)"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--links", type=int, default=1_000_000, help="links to write")
    parser.add_argument("--points", type=float, default=1e6,
                        help="approximate size of the tile the scatterers are planted on, "
                             "points (a square tile of --density)")
    parser.add_argument("--density", type=float, default=20.0, help="points per m²")
    parser.add_argument("--formats", nargs="+", choices=CHOICES, default=list(ROWS),
                        help="the rows to measure (default: every default format, then "
                             "all of them together; gpkg only when named)")
    parser.add_argument("--baseline", type=Path,
                        help="a folder holding an earlier pcassoc package: every row also "
                             "measured with it, in turn with this one")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--sigma-m", type=float, default=0.1, help="candidate 1-sigma, m")
    parser.add_argument("--gate-probability", type=float, default=0.999)
    parser.add_argument("--child", choices=CHOICES, help=argparse.SUPPRESS)
    parser.add_argument("--make", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--tile", help=argparse.SUPPRESS)
    parser.add_argument("--save", help=argparse.SUPPRESS)
    parser.add_argument("--load", help=argparse.SUPPRESS)
    parser.add_argument("--dir", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.links < 1:
        parser.error(f"--links: expected at least 1 link, got {args.links}")
    if args.baseline is not None and not (args.baseline / "pcassoc" / "__init__.py").is_file():
        parser.error(f"--baseline: expected a folder holding a pcassoc package, got "
                     f"{args.baseline}")
    if args.make:
        _make_links(args)
        return
    if args.child:
        _child(args)
        return

    size_m = max(100.0, round(1000.0 * math.sqrt(
        args.points / (POINTS_PER_KM2_PER_DENSITY * args.density))))
    tile = _tile(size_m, args.density, args.seed)
    load = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="bench-writers-") as tmp:
        pickled = Path(tmp) / "links.pickle"
        made = run_child(__file__, [
            "--make", "--tile", str(tile), "--links", str(args.links), "--save", str(pickled),
            "--seed", str(args.seed), "--sigma-m", str(args.sigma_m),
            "--gate-probability", str(args.gate_probability)])
        print(f"{args.links:,} links ({made['linked']:,} linked) of scatterers planted on "
              f"{tile.name} ({made['points']:,} points), made in {made['s']:.1f} s and "
              f"pickled ({pickled.stat().st_size / 1e6:.0f} MB)")
        child = ["--load", str(pickled), "--dir", tmp]
        base_env = None
        if args.baseline is not None:
            base_env = {**os.environ, "PYTHONPATH": os.pathsep.join(
                p for p in (str(args.baseline.resolve()), os.environ.get("PYTHONPATH"))
                if p)}
        done, before = {}, {}
        for name in args.formats:
            if base_env is not None:
                before[name] = run_child(__file__, ["--child", name, *child], env=base_env)
            done[name] = run_child(__file__, ["--child", name, *child])
    refused = {r["reset"] for r in (*done.values(), *before.values()) if r["reset"]}
    print(f"\n{'format':<11} {'write s':>8} {'wrote MB':>9} {'RSS before':>11} "
          f"{'peak above':>11}  files")
    for name, r in done.items():
        print(_row(name, r, ", ".join(r["files"])))
        if name in before:
            print(_row("  baseline", before[name], _ratios(r, before[name])))
    print("(each row a fresh process that loads the links, then write_links(formats=[f]); "
          "'default': the default formats in one call; write s: that call, fsync included; "
          "peak above: the process's peak RSS during the call above its RSS before it"
          + (f" — n/a: {'; '.join(sorted(refused))})" if refused else ")"))
    packages = {r["package"] for r in done.values()}
    print(f"pcassoc: {', '.join(sorted(packages))}" + (
        f"; baseline: {', '.join(sorted({r['package'] for r in before.values()}))}"
        if before else ""))
    print(load_note(load))


if __name__ == "__main__":
    main()
