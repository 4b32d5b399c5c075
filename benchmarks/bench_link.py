"""Benchmark of association: ``pcassoc.link`` on 100 k and 1 M scatterers, and a naive baseline.

On the urban tile of bench_lidar.py (1 km², ~24 M points at 20 points/m², cached under
benchmarks/.cache/), with the LiDAR points themselves as isotropic candidates (σ = 0.1 m;
no facet extraction), scatterers are planted on the surfaces (ground and building points)
with the Table I covariance (heading 196.2°, incidence 24.2°, σ r, a, c = 0.5, 0.3, 1.5 m)
and a position error drawn from it.  Every measurement is a fresh process of its own
(this script with ``--child``), started one after another, ``--repeat`` rounds
interleaved; each figure is printed as the min and the median over the rounds.  Each
process reads the tile, makes the candidates and plants the same scatterers (the same
seed), then:

- ``pcassoc`` (``--child link``): ``pcassoc.link`` (Bhattacharyya, gate p = 0.999) on
  each ``--scatterers`` count, after a 100-scatterer call that loads numba's cache; the
  call's seconds split into input checks, ``build_grid``, the compiled ``search`` (numba,
  parallel, on every thread numba has) and the rest;
- ``naive`` (``--child naive``) on ``--baseline`` scatterers: a ``scipy.spatial.cKDTree``
  built on the candidates, then per scatterer, in a Python loop on one thread, an
  uncapped ball query (every candidate within the gate's major semi-axis
  sqrt(χ²₃(p) (λmax(Q) + σ²)), not the k nearest), the NumPy reference distances of
  :mod:`pcassoc.association.distances`, the gate and an argmin;
- ``kernel threads`` (``--child threads``): on ``--baseline`` scatterers, the compiled
  search alone on every thread and on one thread (numba.set_num_threads), alternating, on
  a grid built beforehand.

Printed ratios, each saying what it compares: the headline, pcassoc's whole process
against the naive whole process (start to exit: start-up, imports, reading, candidates
and the association; same tile, same scatterers); the association step alone (the link
call against tree build + loop); the search alone, the compiled kernel on every thread and
on one thread against the interpreted loop on one thread.  Memory is each process's own
peak RSS (VmHWM, exact), and the peak above its level before the association step.
numba's cold compile time (a process with an empty cache) is printed apart.

    .venv/bin/python benchmarks/bench_link.py                        # 1 km², ~24 M points
    .venv/bin/python benchmarks/bench_link.py --points 1e6 --scatterers 10000 100000

On the largest ``--scatterers`` count a process of its own (``--child write``) links
them and then writes the links in each format alone (``write_links(links, dir, formats=[f])``: csv, geojson, parquet, gpkg, ply,
ellipsoids at the default limit of 10 000) and, as the baseline in the same process,
links.csv and links.geojson with the cell-by-cell reference writer of
``tests/export/row_reference.py`` (the row-by-row writer the columnar one replaced);
``--no-writers`` skips this.

``pcassoc link`` (``--child cli``, ``--no-cli`` skips it) on the largest count: the
planted scatterers as a pcassoc table (id, x, y, z, cxx … czz; written before, not timed)
and the tile, through the command line's own entry point in a fresh process, with its
defaults: facets, the link and every default output written.  The headline of the
acceptance: its scatterers per second (start to exit) against the naive whole process's.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from bench_lidar import (  # noqa: E402  (the shared tile generator and measuring)
    PeakMeter, _tile, load_note, report_result, run_child, spread, status_kib)

#: Points of the bench_lidar tile per km² and per point/m² of design density (24.25 M at 20).
POINTS_PER_KM2_PER_DENSITY = 1.2123e6
#: Table I geometry and radar precision of the planted scatterers.
HEADING_DEG, INCIDENCE_DEG = 196.2, 24.2
SIGMA_RAC_M = (0.5, 0.3, 1.5)
#: LAS classes the scatterers are planted on: ground and building (roofs, facades).
SURFACE_CLASSES = (2, 6)


# --------------------------------------------------------------------------- measuring


def _instrument_link() -> dict[str, float]:
    """Time the stages of ``link`` by wrapping the names its module calls them by.

    Returns the dict the wrappers add their seconds to (reset it before each run).  A stage
    whose name has changed in pcassoc just stays at 0 (printed as "n/a").
    """
    module = sys.modules["pcassoc.association.link"]
    stages = {"_check_scatterer_covariances": "checks", "_check_candidate_covariances": "checks",
              "build_grid": "build_grid", "search": "search"}
    spent = {"checks": 0.0, "build_grid": 0.0, "search": 0.0}
    for name, stage in stages.items():
        original = getattr(module, name, None)
        if original is None:
            continue

        def timed(*args, _original=original, _stage=stage, **kwargs):
            t0 = time.perf_counter()
            try:
                return _original(*args, **kwargs)
            finally:
                spent[_stage] += time.perf_counter() - t0

        setattr(module, name, timed)
    return spent


# --------------------------------------------------------------------------- data


def _plant_scatterers(points, n: int, rng: np.random.Generator):
    """``n`` scatterers on ground and building points, Table I covariance, noise drawn from it.

    Returns (xyz (n, 3) m, cov (n, 3, 3) m², planted point rows (n,)).
    """
    from pcassoc.sar.covariance import jacobian_from_angles, radar_covariance

    jacobian = jacobian_from_angles(HEADING_DEG, INCIDENCE_DEG)
    q = radar_covariance(*SIGMA_RAC_M, jacobian)[0]
    surface = np.flatnonzero(np.isin(points.classification, SURFACE_CLASSES))
    rows = rng.choice(surface, size=n, replace=n > len(surface))
    noise = rng.standard_normal((n, 3)) @ np.linalg.cholesky(q).T
    return points.xyz[rows] + noise, np.repeat(q[None], n, axis=0), rows


def _scatterers(xyz: np.ndarray, cov: np.ndarray, n: int, crs):
    from pcassoc.types import Scatterers

    return Scatterers(tuple(f"PS{i}" for i in range(n)), xyz[:n], cov[:n], crs=crs,
                      source="planted scatterers")


# --------------------------------------------------------------------------- baseline


def _naive_link(tree, candidates, mu: np.ndarray, q: np.ndarray, radius_m: np.ndarray,
                chi2: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per scatterer: KD-tree ball, NumPy Mahalanobis gate, Bhattacharyya, argmin.

    Returns (best candidate row (-1: none), best B, gated count), each (N,).
    """
    from pcassoc.association.distances import bhattacharyya_distance, mahalanobis2
    from pcassoc.types import matrix_from_cov6

    n = len(mu)
    best = np.full(n, -1, dtype=np.int64)
    best_b = np.full(n, np.nan)
    count = np.zeros(n, dtype=np.int64)
    for i in range(n):
        rows = np.asarray(tree.query_ball_point(mu[i], radius_m[i], return_sorted=True),
                          dtype=np.int64)
        if not len(rows):
            continue
        cov_i = matrix_from_cov6(candidates.cov6[rows])
        d2 = mahalanobis2(mu[i], q[i], candidates.xyz[rows], cov_i)
        gated = d2 <= chi2
        count[i] = np.count_nonzero(gated)
        if not count[i]:
            continue
        b = bhattacharyya_distance(mu[i], q[i], candidates.xyz[rows[gated]], cov_i[gated])
        k = int(np.argmin(b))  # first of equal values: the lowest candidate row
        best[i] = rows[gated][k]
        best_b[i] = b[k]
    return best, best_b, count


# --------------------------------------------------------------------------- compile time


def _compile_probe() -> None:
    """Run in a subprocess with an empty NUMBA_CACHE_DIR: print the first call's extra seconds."""
    from pcassoc.association import link
    from pcassoc.types import Candidates, Scatterers

    rng = np.random.default_rng(0)
    xyz = rng.uniform(0, 50, (20000, 3))
    cov6 = np.zeros((len(xyz), 6))
    cov6[:, [0, 3, 5]] = 0.01
    minus_one = np.full(len(xyz), -1, dtype=np.int64)
    candidates = Candidates(xyz, cov6, minus_one, minus_one, np.zeros(len(xyz), np.uint8),
                            np.arange(len(xyz)))
    scatterers = Scatterers(tuple(map(str, range(100))), xyz[:100] + 0.1,
                            np.repeat(np.eye(3)[None] * 0.25, 100, axis=0))
    seconds = []
    for _ in range(2):
        t0 = time.perf_counter()
        link(scatterers, candidates)
        seconds.append(time.perf_counter() - t0)
    report_result({"first_call_extra_s": seconds[0] - seconds[1]})


def _compile_seconds(cold: bool) -> float | None:
    """The first call's extra seconds in a fresh process: with an empty numba cache
    (``cold``: the compile) or with the usual one (a cache load; it also fills the cache)."""
    with tempfile.TemporaryDirectory(prefix="numba-cache-") as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache) if cold else None
        try:
            return run_child(__file__, ["--compile-probe"], env=env)["first_call_extra_s"]
        except RuntimeError as error:
            print(f"compile probe failed: {error}")
            return None


# --------------------------------------------------------------------------- children


def _prepare(args):
    """A child's inputs: the tile's points, their candidates, the planted scatterers
    (the same in every child: the same seed, the first ``--n`` of ``--plant``), the
    gate and the ball radius."""
    from scipy.stats import chi2 as chi2_distribution

    from pcassoc import read_lidar
    from pcassoc.association import candidates_from

    t0 = time.perf_counter()
    points = read_lidar(Path(args.tile))
    t_read = time.perf_counter() - t0
    t0 = time.perf_counter()
    candidates = candidates_from(points, sigma_m=args.sigma_m)
    t_candidates = time.perf_counter() - t0
    xyz, cov, _ = _plant_scatterers(points, args.plant, np.random.default_rng([args.seed, 1]))
    chi2 = float(chi2_distribution.ppf(args.gate_probability, 3))
    radius = math.sqrt(chi2 * (np.linalg.eigvalsh(cov[0])[-1] + args.sigma_m**2))
    return points, candidates, xyz[:args.n], cov[:args.n], chi2, radius, {
        "read_s": t_read, "candidates_s": t_candidates}


def _warm_up(points, xyz, cov, sigma_m: float) -> float:
    """link on 100 scatterers of a 60 m corner: numba's cache load (or compile); seconds."""
    from pcassoc.association import candidates_from, link

    near = np.flatnonzero(np.all(np.abs(points.xyz[:, :2] - xyz[0, :2]) < 30.0, axis=1))
    small = candidates_from(points.subset(near), sigma_m=sigma_m)
    warm = _scatterers(points.xyz[near[:100]] + 0.1, cov, 100, points.crs)
    t0 = time.perf_counter()
    link(warm, small)
    return time.perf_counter() - t0


#: the formats timed by --child link (each written alone, one after another)
WRITER_FORMATS = ("csv", "geojson", "parquet", "gpkg", "ply", "ellipsoids")


def _time_writers(links, folder: Path) -> dict[str, dict[str, float]]:
    """Seconds and MB of each format written alone by ``write_links`` (ellipsoids at the
    default limit), and of links.csv / links.geojson by the cell-by-cell reference writer
    (tests/export/row_reference.py, the writer before the columnar one), in this process."""
    sys.path.insert(0, str(HERE.parent / "tests" / "export"))
    import row_reference

    from pcassoc.export import links as links_module
    from pcassoc.export.link_checks import check_links
    from pcassoc.export.links import write_links
    from pcassoc.formats.geojson import geojson_text

    out = {}
    for name in WRITER_FORMATS:
        t0 = time.perf_counter()
        path = write_links(links, folder / name, formats=[name])[name]
        out[name] = {"s": time.perf_counter() - t0, "mb": path.stat().st_size / 1e6}
    t0 = time.perf_counter()
    (folder / "reference.csv").write_text(row_reference.csv_text(links), encoding="utf-8")
    out["csv"]["reference_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    geo = links_module._geo_positions(links, check_links(links))
    features = row_reference.geojson_features(links, geo.geometry, geo.ps_lonlat, geo.ps_h)
    text = geojson_text({"type": "FeatureCollection", "features": []})[:-2]
    (folder / "reference.geojson").write_text(
        text + row_reference.features_text(features) + "]}\n", encoding="utf-8")
    out["geojson"]["reference_s"] = time.perf_counter() - t0
    same = (folder / "csv" / "links.csv").read_bytes() == (folder / "reference.csv").read_bytes()
    out["csv"]["same"] = float(same)
    return out


def _child_link(args) -> None:
    import numba

    from pcassoc.association import link

    points, candidates, xyz, cov, _, _, result = _prepare(args)
    result["warm_up_s"] = _warm_up(points, xyz, cov, args.sigma_m)
    scatterers = _scatterers(xyz, cov, args.n, points.crs)
    del points
    spent = _instrument_link()
    meter = PeakMeter()
    rss_before = status_kib("VmRSS")
    t0 = time.perf_counter()
    links = link(scatterers, candidates, method="bhattacharyya",
                 gate_probability=args.gate_probability)
    result["step_s"] = time.perf_counter() - t0
    step_peak = meter.stage_kib()
    result.update(stages=spent, pairs=int(links.n_candidates.sum()),
                  linked=float(np.mean(links.candidate >= 0)), threads=numba.get_num_threads(),
                  rss_before_kib=rss_before, step_peak_kib=step_peak, reset=meter.refused,
                  peak_kib=meter.since_start_kib())
    if args.save:
        np.savez(args.save, candidate=links.candidate, b=links.bhattacharyya,
                 count=links.n_candidates)
    report_result(result)


def _child_write(args) -> None:
    """link on the scatterers, then the writers timed (:func:`_time_writers`)."""
    from pcassoc.association import link

    points, candidates, xyz, cov, _, _, result = _prepare(args)
    scatterers = _scatterers(xyz, cov, args.n, points.crs)
    del points
    links = link(scatterers, candidates, method="bhattacharyya",
                 gate_probability=args.gate_probability)
    with tempfile.TemporaryDirectory(prefix="bench-writers-") as folder:
        result["writers"] = _time_writers(links, Path(folder))
    report_result(result)


def _write_table(path: Path, xyz: np.ndarray, cov: np.ndarray) -> None:
    """The scatterers as a pcassoc PS table: id, x, y, z and the six covariance terms."""
    from pcassoc.types import COV6_TERMS

    columns = {"id": np.char.add("P", np.arange(len(xyz)).astype(str))}
    for axis, name in enumerate("xyz"):
        columns[name] = np.char.mod("%.4f", xyz[:, axis])
    for (i, j), name in zip(COV6_TERMS, ("cxx", "cxy", "cxz", "cyy", "cyz", "czz")):
        columns[name] = np.char.mod("%.8g", cov[:, i, j])
    rows = np.column_stack(list(columns.values()))
    with open(path, "w", encoding="utf-8") as handle:
        handle.write(",".join(columns) + "\n")
        handle.write("\n".join(",".join(row) for row in rows.tolist()) + "\n")


def _child_cli(args) -> None:
    """``pcassoc link`` on the tile and ``--table``, its defaults, as the console script
    runs it (:func:`pcassoc.cli.main`); the outputs' sizes."""
    from pcassoc.cli import main as pcassoc_main

    with tempfile.TemporaryDirectory(prefix="bench-cli-") as out:
        sys.argv = ["pcassoc", "-q", "link", "--lidar", args.tile, "--ps", args.table,
                    "--out", out]
        try:
            pcassoc_main()
        except SystemExit as stop:
            if stop.code:
                raise
        sizes = {p.name: p.stat().st_size for p in Path(out).iterdir() if p.is_file()}
    report_result({"outputs": sizes, "peak_kib": PeakMeter().since_start_kib()})


def _child_naive(args) -> None:
    from scipy.spatial import cKDTree

    points, candidates, mu, q, chi2, radius, result = _prepare(args)
    del points
    meter = PeakMeter()
    rss_before = status_kib("VmRSS")
    t0 = time.perf_counter()
    tree = cKDTree(candidates.xyz)
    t_tree = time.perf_counter() - t0
    t0 = time.perf_counter()
    best, best_b, count = _naive_link(tree, candidates, mu, q, np.full(args.n, radius), chi2)
    t_loop = time.perf_counter() - t0
    step_peak = meter.stage_kib()
    result.update(step_s=t_tree + t_loop, stages={"checks": 0.0, "build_grid": t_tree,
                                                  "search": t_loop},
                  pairs=int(count.sum()), linked=float(np.mean(best >= 0)), threads=1,
                  rss_before_kib=rss_before, step_peak_kib=step_peak, reset=meter.refused,
                  peak_kib=meter.since_start_kib(), radius_m=radius, chi2=chi2)
    if args.save:
        np.savez(args.save, candidate=best, b=best_b, count=count)
    report_result(result)


def _child_threads(args) -> None:
    """The compiled search on every thread and on one, alternating, the grid built first."""
    import numba

    from pcassoc.association import link

    points, candidates, xyz, cov, _, _, result = _prepare(args)
    _warm_up(points, xyz, cov, args.sigma_m)
    scatterers = _scatterers(xyz, cov, args.n, points.crs)
    del points
    every = numba.get_num_threads()
    link(scatterers, candidates, gate_probability=args.gate_probability)  # builds the grid
    spent = _instrument_link()
    search = {every: [], 1: []}
    for _ in range(3):
        for threads in (every, 1):
            numba.set_num_threads(threads)
            spent["search"] = 0.0
            link(scatterers, candidates, gate_probability=args.gate_probability)
            search[threads].append(spent["search"])
    numba.set_num_threads(every)
    result.update(threads=every, search_every_s=min(search[every]), search_one_s=min(search[1]))
    report_result(result)


# --------------------------------------------------------------------------- main


def _machine() -> str:
    import numba

    model = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as info:
            model = next(line.split(":", 1)[1].strip() for line in info
                         if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    memory = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
    return (f"machine: {os.cpu_count()} cores ({model}), {memory:.1f} GiB RAM, load average "
            f"{os.getloadavg()[0]:.1f}; numba {numba.__version__}: "
            f"{numba.config.NUMBA_NUM_THREADS} threads")


def _cli_table(tile: Path, n: int, seed: int, table: Path) -> None:
    """The first ``n`` planted scatterers (as every child plants them) as a PS table."""
    from pcassoc import read_lidar

    points = read_lidar(tile)
    xyz, cov, _ = _plant_scatterers(points, n, np.random.default_rng([seed, 1]))
    _write_table(table, xyz[:n], cov[:n])


def _print_cli(done: list[dict], n: int, naive: list[dict], n_naive: int) -> None:
    """The whole `pcassoc link` command's rate against the naive whole process's."""
    if not done:
        return
    whole = [r["wall_s"] for r in done]
    outputs = done[0]["outputs"]
    print(f"\npcassoc link (the command, its defaults: facets, link, every default output) "
          f"on {n:,} scatterers: whole process {spread(whole, unit='s')}, peak RSS "
          f"{max(r['peak_kib'] for r in done) / 2**20:.2f} GiB; wrote "
          + ", ".join(f"{name} {size / 1e6:.1f} MB" for name, size in sorted(outputs.items())))
    if naive:
        rates = [(n / a) / (n_naive / b["wall_s"]) for a, b in zip(whole, naive)]
        print(f"  scatterers per second, pcassoc link / naive whole process: "
              f"{spread(rates, unit='x')}  ({n:,} scatterers in {min(whole):.1f} s against "
              f"the naive loop's {n_naive:,} in {min(r['wall_s'] for r in naive):.1f} s, "
              "paired by round; the naive loop makes no facets and writes nothing)")
        # the naive process at the same count: its fixed part (start-up, reading,
        # candidates) plus its per-scatterer loop scaled from the measured one
        projected = [b["wall_s"] - b["step_s"] + b["step_s"] * n / n_naive for b in naive]
        fair = [p / a for a, p in zip(whole, projected)]
        print(f"  the same at {n:,} scatterers for both (the naive process projected: its "
              f"fixed part plus its loop scaled to {n:,}, {min(projected):.0f} s): "
              f"{spread(fair, unit='x')}")


def _print_writers(done: list[dict], n: int) -> None:
    """The writers' seconds per format (min over the rounds), against the reference."""
    timed = [r["writers"] for r in done if "writers" in r]
    if not timed:
        return
    print(f"\nwriters on {n:,} links (each format alone, write_links(formats=[f]); "
          f"min over {len(timed)} round(s)):")
    for name in WRITER_FORMATS:
        seconds = min(t[name]["s"] for t in timed)
        line = f"  {name:<11} {seconds:7.2f} s {timed[0][name]['mb']:9.1f} MB"
        if "reference_s" in timed[0][name]:
            reference = min(t[name]["reference_s"] for t in timed)
            line += (f"   cell-by-cell reference writer {reference:7.2f} s: "
                     f"{reference / seconds:5.1f}x")
        print(line)
    print(f"  links.csv byte-identical to the reference writer's: "
          f"{all(t['csv']['same'] for t in timed)}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=float, default=None,
                        help="approximate tile size in points (picks a smaller square tile "
                             "of the same density); default: the 1 km² tile")
    parser.add_argument("--density", type=float, default=20.0, help="points per m²")
    parser.add_argument("--scatterers", type=int, nargs="+", default=[100_000, 1_000_000])
    parser.add_argument("--baseline", type=int, default=10_000,
                        help="scatterers for the naive baseline (0: skip)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--sigma-m", type=float, default=0.1, help="candidate 1-sigma, m")
    parser.add_argument("--gate-probability", type=float, default=0.999)
    parser.add_argument("--repeat", type=int, default=1,
                        help="rounds of every measurement, interleaved (for a busy machine)")
    parser.add_argument("--no-cold-compile", action="store_true",
                        help="skip measuring numba's compile time with an empty cache")
    parser.add_argument("--compile-probe", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--no-cli", action="store_true",
                        help="skip the whole `pcassoc link` command on the largest count")
    parser.add_argument("--table", help=argparse.SUPPRESS)
    parser.add_argument("--child", choices=("link", "naive", "threads", "write", "cli"),
                        help=argparse.SUPPRESS)
    parser.add_argument("--tile", help=argparse.SUPPRESS)
    parser.add_argument("--n", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--plant", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--save", help=argparse.SUPPRESS)
    parser.add_argument("--no-writers", action="store_true",
                        help="skip timing the link writers (each format, and the "
                             "cell-by-cell reference writer) on the largest count")
    args = parser.parse_args()
    if args.repeat < 1:
        parser.error(f"--repeat: expected at least 1 run, got {args.repeat}")
    if args.compile_probe:
        _compile_probe()
        return
    if args.child:
        {"link": _child_link, "naive": _child_naive, "threads": _child_threads,
         "write": _child_write, "cli": _child_cli}[args.child](args)
        return

    size_m = 1000.0
    if args.points is not None:
        size_m = max(100.0, round(1000.0 * math.sqrt(
            args.points / (POINTS_PER_KM2_PER_DENSITY * args.density))))
    path = _tile(size_m, args.density, args.seed)
    load = os.getloadavg()
    counts = sorted(set(args.scatterers) | ({args.baseline} if args.baseline else set()))
    warm = _compile_seconds(cold=False)  # fills numba's cache for the children
    cold = None if args.no_cold_compile else _compile_seconds(cold=True)
    print(_machine())
    print("numba compile: " + (f"cold {cold:.1f} s (empty cache), " if cold is not None else "")
          + (f"a fresh process with the cache {warm:.2f} s" if warm is not None else ""))

    with tempfile.TemporaryDirectory(prefix="bench-link-") as tmp:
        def child(role: str, n: int, save: bool = False) -> dict:
            argv = ["--child", role, "--tile", str(path), "--n", str(n),
                    "--plant", str(max(counts)), "--seed", str(args.seed),
                    "--sigma-m", str(args.sigma_m),
                    "--gate-probability", str(args.gate_probability)]
            if save:
                argv += ["--save", str(Path(tmp) / f"{role}.npz")]
            return run_child(__file__, argv)

        runs: dict[tuple[str, int], list[dict]] = {}
        for round_ in range(args.repeat):  # interleaved: a slow hour hits every role alike
            for n in counts:
                runs.setdefault(("link", n), []).append(
                    child("link", n, save=round_ == 0 and n == args.baseline))
            if args.baseline:
                runs.setdefault(("naive", args.baseline), []).append(
                    child("naive", args.baseline, save=round_ == 0))
                runs.setdefault(("threads", args.baseline), []).append(
                    child("threads", args.baseline))
            if not args.no_writers:
                runs.setdefault(("write", max(counts)), []).append(child("write", max(counts)))
            if not args.no_cli:
                if round_ == 0:
                    table = Path(tmp) / "ps.csv"
                    _cli_table(path, max(counts), args.seed, table)
                runs.setdefault(("cli", max(counts)), []).append(run_child(
                    __file__, ["--child", "cli", "--tile", str(path), "--table", str(table)]))
            print(f"round {round_ + 1} of {args.repeat} done", file=sys.stderr, flush=True)
        saved = ({role: dict(np.load(Path(tmp) / f"{role}.npz")) for role in ("link", "naive")}
                 if args.baseline else {})

    first = runs[("link", counts[0])]
    print(f"tile: {path.name} over {size_m:g} m x {size_m:g} m; candidates: the points, σ = "
          f"{args.sigma_m:g} m; in each process read_lidar "
          f"{statistics.median(r['read_s'] for r in first):.1f} s, candidates_from "
          f"{statistics.median(r['candidates_s'] for r in first):.1f} s (medians)")
    first = first[0]
    print(f"scatterers: on ground/building points, Table I Q (heading {HEADING_DEG}°, "
          f"incidence {INCIDENCE_DEG}°, σ r/a/c = {'/'.join(map(str, SIGMA_RAC_M))} m) + noise "
          f"from Q; gate p = {args.gate_probability}"
          + (f", naive ball radius {runs[('naive', args.baseline)][0]['radius_m']:.2f} m"
             if args.baseline else ""))
    print(f"each row: one fresh process per round, {args.repeat} round(s) interleaved; "
          f"'whole' min/median; the step and its parts from the round of the median step")

    def cell(value, width: int, digits: int = 2) -> str:
        return f"{value:{width}.{digits}f}" if value else f"{'n/a':>{width}}"

    print()
    print(f"{'process':<22} {'scatterers':>10} {'whole s':>13} {'step s':>7} {'checks':>7} "
          f"{'grid/tree':>9} {'search':>7} {'other':>6} {'gated pairs':>12} {'M pairs/s':>9} "
          f"{'peak RSS':>9} {'step ΔRSS':>10} {'linked':>7}")
    rows = [("pcassoc.link", ("link", n)) for n in counts]
    if args.baseline:
        rows.append(("naive cKDTree + NumPy", ("naive", args.baseline)))
    for label, key in rows:
        done = runs[key]
        whole = [r["wall_s"] for r in done]
        middle = sorted(done, key=lambda r: r["step_s"])[(len(done) - 1) // 2]
        step, stage = middle["step_s"], middle["stages"]  # the round of the median step
        pairs = done[0]["pairs"]
        peak = max(r["peak_kib"] for r in done) / 2**20
        deltas = [r["step_peak_kib"] - r["rss_before_kib"] for r in done
                  if r["step_peak_kib"] is not None]
        delta = f"{max(deltas) / 1024:6.0f} MiB" if deltas else f"{'n/a':>10}"
        print(f"{label:<22} {key[1]:>10,} {min(whole):6.1f}/{statistics.median(whole):6.1f} "
              f"{step:7.2f} "
              f"{cell(stage['checks'], 7)} {cell(stage['build_grid'], 9)} "
              f"{cell(stage['search'], 7)} {step - sum(stage.values()):6.2f} {pairs:>12,} "
              f"{pairs / step / 1e6:9.2f} {peak:5.2f} GiB {delta} "
              f"{100 * done[0]['linked']:6.1f}%")
    refused = {r["reset"] for done in runs.values() for r in done if r.get("reset")}
    print(f"(whole: the process from start to exit: start-up, imports, read_lidar, "
          f"candidates_from, planting, numba's cache load and the step; step: the link call, "
          f"or the baseline's tree build + loop; grid/tree: pcassoc's build_grid (inside "
          f"the call) or the cKDTree build; search: the compiled kernel on "
          f"{first['threads']} threads, or the baseline's Python loop on 1 thread; peak RSS: "
          f"the process's own peak (VmHWM); step ΔRSS: its peak during the step above its "
          f"RSS before it"
          + (f" — n/a: {'; '.join(sorted(refused))})" if refused else ")"))

    _print_writers(runs.get(("write", max(counts)), []), max(counts))
    _print_cli(runs.get(("cli", max(counts)), []), max(counts),
               runs.get(("naive", args.baseline), []), args.baseline)
    if not args.baseline:
        print(load_note(load))
        return
    n = args.baseline
    ours, naive, threads = runs[("link", n)], runs[("naive", n)], runs[("threads", n)]
    every = threads[0]["threads"]

    def ratio(label: str, slow: list[float], fast: list[float], what: str) -> None:
        pairs_ = [a / b for a, b in zip(slow, fast)]
        print(f"  {label:<52} {spread(pairs_, unit='x')}  ({what})")

    print(f"\nratios on the same {n:,} scatterers and the same candidates, paired by round "
          f"(min / median over the rounds' ratios):")
    ratio("whole process: naive / pcassoc", [r["wall_s"] for r in naive],
          [r["wall_s"] for r in ours],
          f"headline: pcassoc.link with numba on {every} threads against cKDTree + a "
          f"Python loop on 1 thread, each a whole process, reading the tile included")
    ratio("association step: tree + loop / link call", [r["step_s"] for r in naive],
          [r["step_s"] for r in ours],
          f"the link call, grid build included, on {every} threads, against the cKDTree build"
          " + the loop on 1 thread; reading and candidates left out")
    ratio(f"search: Python loop / compiled kernel, {every} threads",
          [r["stages"]["search"] for r in naive], [r["search_every_s"] for r in threads],
          f"compiled and parallel against interpreted on 1 thread: not like for like")
    ratio("search: Python loop / compiled kernel, 1 thread",
          [r["stages"]["search"] for r in naive], [r["search_one_s"] for r in threads],
          "compiled against interpreted, both on 1 thread")
    ratio(f"search: kernel on 1 thread / on {every} threads",
          [r["search_one_s"] for r in threads], [r["search_every_s"] for r in threads],
          "the same kernel, the same process")

    ours_best, naive_best = saved["link"]["candidate"], saved["naive"]["candidate"]
    same = ours_best == naive_best
    differ = np.flatnonzero(~same & (ours_best >= 0) & (naive_best >= 0))
    ties = np.abs(saved["link"]["b"][differ] - saved["naive"]["b"][differ]) <= 1e-9 * \
        np.maximum(1.0, np.abs(saved["naive"]["b"][differ]))
    same_count = np.mean(saved["link"]["count"] == saved["naive"]["count"])
    print(f"same linked candidate: {100 * same.mean():.2f}% of {n:,} "
          f"({int((~same).sum())} differ, {int(ties.sum())} of them exact ties in B); "
          f"same gated count: {100 * same_count:.2f}%")
    print(load_note(load))


if __name__ == "__main__":
    main()
