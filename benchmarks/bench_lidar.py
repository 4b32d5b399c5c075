"""Benchmark of the LiDAR side: reading, point order, downsampling and facet extraction.

Generates an urban tile (default 1 km², ~20 M points, from samples/make_delft.py), writes
it as LAZ once (cached under benchmarks/.cache/), then times in the same process:

- laspy's own parallel LAZ decode (the baseline): of every field, and of only x, y, z
  and the classification (the fields ``read_lidar`` decodes, same lazrs selection);
- ``pcassoc.read_lidar`` of the same file: decoding every field (the selection turned
  off), in file order (``spatial_sort=False``), and in block order (the default);
- what the order does downstream, on the same points in file order, in block order and
  shuffled (the worst case):
  scipy ``cKDTree`` builds (defaults, and ``leafsize=32, balanced_tree=False,
  compact_nodes=False``) and queries (k = 16 nearest in 3-D; counts in 1 m balls in plan
  view, as the facet steps query), open3d normals (``pcassoc.facets.planes.estimate_normals``)
  and ``voxel_downsample``; the queries and normals on the points of a central box;
- ``pcassoc.voxel_downsample`` at 0.25 m beside open3d's ``voxel_down_sample``, and
  ``pcassoc.extract_facets`` on the downsampled cloud (``--skip-facets`` to leave out);

and prints points/s for each, with the ratios (each the first step's time over the
second's, in this process, on the same points), and the cores each step kept busy (its
CPU time over its wall time: 1.0 for a step on one thread, up to the core count for a
parallel one; so a ratio of a parallel step to a serial one shows as such).
``--repeat N`` keeps the best of N runs of each step (the machine may be shared; ratios
within one run are what count).  The peak RSS printed last is this process's own since
its start (VmHWM), never reset.

    .venv/bin/python benchmarks/bench_lidar.py                 # 1 km², ~20 M points
    .venv/bin/python benchmarks/bench_lidar.py --size-m 200    # a quick run
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import laspy
import numpy as np
from scipy.spatial import cKDTree

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "samples"))

import make_delft  # noqa: E402

import pcassoc.io.lidar  # noqa: E402
from pcassoc import extract_facets, read_lidar, voxel_downsample  # noqa: E402
from pcassoc._open3d import open3d  # noqa: E402
from pcassoc.facets.planes import estimate_normals  # noqa: E402

#: Faster cKDTree builds than the defaults (compared with them below).
FAST_TREE = {"leafsize": 32, "balanced_tree": False, "compact_nodes": False}


# --------------------------------------------------------------------------- measuring
# (shared by the other benchmarks of this folder)


def status_kib(field: str, pid: int | str = "self") -> int:
    """A field of /proc/PID/status in KiB (VmRSS: resident now; VmHWM: its peak)."""
    with open(f"/proc/{pid}/status") as status:
        for line in status:
            if line.startswith(field + ":"):
                return int(line.split()[1])
    raise RuntimeError(f"/proc/{pid}/status has no {field}")


def own_peak_kib() -> int:
    """Peak RSS of this process's own address space since its exec, KiB (VmHWM).

    Not ``getrusage(RUSAGE_SELF).ru_maxrss``: that also counts the parent's pages the
    child held between its fork and its exec, so a child of a large process reads large.
    """
    return status_kib("VmHWM")


class PeakMeter:
    """Peaks of a process's stages, and its peak since start, both exact.

    :meth:`reset` brings VmHWM back to the current RSS (/proc/self/clear_refs), so the
    next :meth:`stage_kib` is the peak since that reset.  Before each reset the peak so far
    is kept, so :meth:`since_start_kib` stays the peak of the whole process.  Where the
    kernel refuses the reset, ``refused`` says why and :meth:`stage_kib` gives None: the
    stage peaks are then printed as unknown, never as a figure of something else.
    """

    def __init__(self) -> None:
        self._before = 0
        self.refused: str | None = None
        self.reset()

    def reset(self) -> None:
        self._before = max(self._before, own_peak_kib())
        if self.refused is not None:
            return
        try:
            with open("/proc/self/clear_refs", "w") as clear:
                clear.write("5")
        except OSError as error:
            self.refused = f"VmHWM reset refused: {error}"
            return
        rss, hwm = status_kib("VmRSS"), own_peak_kib()
        if hwm > rss + 1024:  # the write went through but the peak did not move
            self.refused = f"VmHWM reset had no effect ({hwm} KiB peak, {rss} KiB resident)"

    def stage_kib(self) -> int | None:
        """Peak RSS since the last :meth:`reset`, KiB (None where resets are refused)."""
        return None if self.refused is not None else own_peak_kib()

    def since_start_kib(self) -> int:
        return max(self._before, own_peak_kib())


#: The line a measured child process prints its figures on (JSON after it).
RESULT_MARK = "BENCH-RESULT "


def report_result(result: dict) -> None:
    """In a measured child: print ``result`` for :func:`run_child` (one JSON line)."""
    print(RESULT_MARK + json.dumps(result), flush=True)


def run_child(script: str | Path, args: list[str], env: dict | None = None) -> dict:
    """Run ``python script args`` as a fresh process, wait for it; its reported figures.

    Adds ``wall_s``: from just before the start to just after the exit (start-up,
    imports and teardown included: the whole process).  A child that fails raises, with
    the end of its stderr.
    """
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, str(script), *args], env=env, capture_output=True,
                          text=True)
    wall = time.perf_counter() - t0
    lines = [line for line in done.stdout.splitlines() if line.startswith(RESULT_MARK)]
    if done.returncode != 0 or not lines:
        tail = "\n".join(done.stderr.strip().splitlines()[-15:])
        raise RuntimeError(f"child {' '.join(args)} failed (exit {done.returncode}):\n{tail}")
    return {**json.loads(lines[-1][len(RESULT_MARK):]), "wall_s": wall}


def add_round_arguments(parser, what: str = "run") -> None:
    """``--repeat`` (rounds, interleaved) and the hidden ``--child`` of a measured child."""
    parser.add_argument("--repeat", type=int, default=1,
                        help=f"rounds of every {what}, interleaved (for a busy machine)")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)


def load_note(at_start: tuple[float, float, float]) -> str:
    """The machine's load around a benchmark (other work on the cores slows every figure)."""
    return (f"load average (1 min) {at_start[0]:.1f} at the start, {os.getloadavg()[0]:.1f} "
            f"at the end, on {os.cpu_count()} cores")


def spread(values: list[float], digits: int = 2, unit: str = "") -> str:
    """``min X / median Y`` of repeated runs (the machine is shared: quote the median)."""
    if len(values) == 1:
        return f"{values[0]:.{digits}f}{unit} (1 run)"
    return (f"min {min(values):.{digits}f}{unit} / median "
            f"{statistics.median(values):.{digits}f}{unit} ({len(values)} runs)")



def _tile(size_m: float, density: float, seed: int) -> Path:
    cache = HERE / ".cache"
    cache.mkdir(exist_ok=True)
    path = cache / f"urban_{int(size_m)}m_{density:g}ppm2_seed{seed}.laz"
    if not path.exists():
        t0 = time.perf_counter()
        scene = make_delft.urban_tile(size_m=size_m, seed=seed, density_per_m2=density)
        make_delft.write_laz(scene, path)
        print(f"generated {path.name}: {len(scene.xyz):,} points in "
              f"{time.perf_counter() - t0:.1f} s")
    return path


class Timer:
    """Runs and prints timed steps; keeps the best of ``repeat`` runs."""

    def __init__(self, repeat: int) -> None:
        self.repeat = repeat
        self.seconds: dict[str, float] = {}

    def __call__(self, label: str, n_points: int, func):
        best, cores, result = float("inf"), 0.0, None
        for _ in range(self.repeat):
            result = None  # free the previous result before the next run
            t0, c0 = time.perf_counter(), time.process_time()
            result = func()
            wall = time.perf_counter() - t0
            if wall < best:
                best, cores = wall, (time.process_time() - c0) / wall
        self.seconds[label] = best
        print(f"{label:<44} {best:8.2f} s  {n_points / best / 1e6:8.2f} M points/s  "
              f"{cores:4.1f} cores busy", flush=True)
        return result

    def ratio(self, label: str, slow: str, fast: str) -> None:
        """``slow``'s best time over ``fast``'s, both in this process on the same points."""
        print(f"  {label:<58} {self.seconds[slow] / self.seconds[fast]:6.2f}x")


def _read_every_field(path: Path):
    """read_lidar with the field selection turned off (every layer decompressed)."""
    chosen = pcassoc.io.lidar._FIELDS
    pcassoc.io.lidar._FIELDS = laspy.DecompressionSelection.all()
    try:
        return read_lidar(path, spatial_sort=False)
    finally:
        pcassoc.io.lidar._FIELDS = chosen


def _downstream(timed: "Timer", points, unsorted, n: int, box_m: float) -> None:
    """Trees, queries and normals on the same points in file order, block order, shuffled."""
    print("-- downstream, the same points in file order, in block order and shuffled")
    centre = np.median(points.xyz[:, :2], axis=0)
    # shuffled: the worst case, what the sort protects against (files in another order)
    shuffled = unsorted.xyz[np.random.default_rng(0).permutation(n)]
    orders = {"file": unsorted.xyz, "block": points.xyz, "shuffled": shuffled}
    boxes = {}
    for name, xyz in orders.items():
        inside = np.all(np.abs(xyz[:, :2] - centre) <= box_m / 2, axis=1)
        boxes[name] = xyz[inside]
    m = len(boxes["file"])
    print(f"central {box_m:g} m box: {m:,} points")
    for name, xyz in orders.items():
        timed(f"cKDTree build, defaults, {name} order", n, lambda: cKDTree(xyz))
    for name, xyz in orders.items():
        timed(f"cKDTree build, fast options, {name} order", n,
              lambda: cKDTree(xyz, **FAST_TREE))
    for name, xyz in orders.items():
        tree = cKDTree(xyz)
        timed(f"cKDTree query k=16 (box), {name} order", m,
              lambda: tree.query(boxes[name], k=16))
        fast = cKDTree(xyz, **FAST_TREE)
        timed(f"fast cKDTree query k=16 (box), {name} order", m,
              lambda: fast.query(boxes[name], k=16))
        del tree, fast
    for name in orders:
        plan = cKDTree(boxes[name][:, :2])
        timed(f"2-D cKDTree ball 1 m (box), {name} order", m,  # counts: no Python lists
              lambda: plan.query_ball_point(boxes[name][:, :2], 1.0, return_length=True))
    for name in orders:
        timed(f"open3d normals k=16 (box), {name} order", m,
              lambda: estimate_normals(boxes[name]))
    for other in ("file", "shuffled"):
        for step in ("cKDTree build, defaults", "cKDTree build, fast options",
                     "cKDTree query k=16 (box)", "fast cKDTree query k=16 (box)",
                     "2-D cKDTree ball 1 m (box)", "open3d normals k=16 (box)"):
            timed.ratio(f"{step}: {other} / block", f"{step}, {other} order",
                        f"{step}, block order")
    timed.ratio("cKDTree build, block order: defaults / fast options",
                "cKDTree build, defaults, block order", "cKDTree build, fast options, block order")
    timed.ratio("cKDTree build: defaults file order / fast options block order",
                "cKDTree build, defaults, file order", "cKDTree build, fast options, block order")
    timed.ratio("cKDTree query k=16, block order: defaults / fast options",
                "cKDTree query k=16 (box), block order",
                "fast cKDTree query k=16 (box), block order")



def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size-m", type=float, default=1000.0)
    parser.add_argument("--density", type=float, default=20.0, help="points per m²")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--voxel-m", type=float, default=0.25)
    parser.add_argument("--box-m", type=float, default=300.0,
                        help="side of the central box of the queries and normals, m")
    parser.add_argument("--repeat", type=int, default=1, help="best of N runs per step")
    parser.add_argument("--skip-facets", action="store_true")
    parser.add_argument("--skip-downstream", action="store_true",
                        help="leave out the point-order comparisons (trees, normals)")
    args = parser.parse_args()

    path = _tile(args.size_m, args.density, args.seed)
    open3d()  # import once, outside the timings
    with laspy.open(path) as reader:
        n = reader.header.point_count
        point_format = reader.header.point_format.id
    print(f"tile {path.name}: {n:,} points (format {point_format}), "
          f"{path.stat().st_size / 2**20:.1f} MiB")
    timed = Timer(args.repeat)

    def laspy_decode(selection):
        las = laspy.read(path, laz_backend=laspy.LazBackend.LazrsParallel,
                         decompression_selection=selection)
        # float64 coordinates (X * scale + offset), as read_lidar gives them
        return np.asarray(las.x), np.asarray(las.y), np.asarray(las.z), \
            np.asarray(las.classification)

    print("-- reading")
    timed("laspy decode, every field (baseline)", n,
          lambda: laspy_decode(laspy.DecompressionSelection.all()))
    timed("laspy decode, x y z class", n, lambda: laspy_decode(pcassoc.io.lidar._FIELDS))
    timed("read_lidar, every field decoded, file order", n, lambda: _read_every_field(path))
    unsorted = timed("read_lidar, file order", n,
                     lambda: read_lidar(path, spatial_sort=False))
    points = timed("read_lidar (block order, default)", n, lambda: read_lidar(path))
    timed.ratio("read_lidar / laspy decode of the same fields",
                "read_lidar (block order, default)", "laspy decode, x y z class")
    timed.ratio("read_lidar file order / laspy decode of the same fields",
                "read_lidar, file order", "laspy decode, x y z class")
    timed.ratio("field selection: every field / x y z class (read_lidar)",
                "read_lidar, every field decoded, file order", "read_lidar, file order")
    timed.ratio("field selection: every field / x y z class (laspy)",
                "laspy decode, every field (baseline)", "laspy decode, x y z class")
    timed.ratio("block sort: block order / file order (cost of the sort)",
                "read_lidar (block order, default)", "read_lidar, file order")

    if not args.skip_downstream:
        _downstream(timed, points, unsorted, n, args.box_m)

    print("-- downsampling and facets")
    timed(f"voxel_downsample {args.voxel_m} m, file order", n,
          lambda: voxel_downsample(unsorted, args.voxel_m))
    del unsorted
    down = timed(f"voxel_downsample {args.voxel_m} m, block order", n,
                 lambda: voxel_downsample(points, args.voxel_m))

    def open3d_voxel():  # the alternative: open3d's voxel grid (no per-class attributes)
        o3d = open3d()
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points.xyz - points.xyz.min(0)))
        return cloud.voxel_down_sample(args.voxel_m)

    timed("open3d voxel_down_sample", n, open3d_voxel)
    timed.ratio("voxel_downsample: file / block", f"voxel_downsample {args.voxel_m} m, file order",
                f"voxel_downsample {args.voxel_m} m, block order")
    timed.ratio("open3d voxel_down_sample / voxel_downsample (block order)",
                "open3d voxel_down_sample", f"voxel_downsample {args.voxel_m} m, block order")
    print(f"{len(down):,} points after downsampling")
    if not args.skip_facets:
        facets = timed("extract_facets", len(down), lambda: extract_facets(down))
        print(f"{len(facets):,} facets")
    print(f"peak RSS of this process since its start {own_peak_kib() / 2**20:.2f} GiB")


if __name__ == "__main__":
    main()
