"""Benchmark of the LiDAR side: reading, downsampling and facet extraction.

Generates an urban tile (default 1 km², ~20 M points, from samples/make_delft.py), writes
it as LAZ once (cached under benchmarks/.cache/), then times in the same process:

- laspy's own parallel LAZ decode of x, y, z and classification (the baseline),
- ``pcassoc.read_lidar`` of the same file,
- ``pcassoc.voxel_downsample`` at 0.25 m, and open3d's ``voxel_down_sample`` beside it,
- ``pcassoc.extract_facets`` on the downsampled cloud,

and prints points/s for each with the ratio of pcassoc's read to laspy's decode.

    .venv/bin/python benchmarks/bench_lidar.py                 # 1 km², ~20 M points
    .venv/bin/python benchmarks/bench_lidar.py --size-m 200    # a quick run
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
from pathlib import Path

import laspy
import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "samples"))

import make_delft  # noqa: E402

from pcassoc import extract_facets, read_lidar, voxel_downsample  # noqa: E402
from pcassoc._open3d import open3d  # noqa: E402


def _peak_rss_gib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20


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


def _timed(label: str, n_points: int, func):
    t0 = time.perf_counter()
    result = func()
    seconds = time.perf_counter() - t0
    print(f"{label:<28} {seconds:8.2f} s  {n_points / seconds / 1e6:8.2f} M points/s")
    return result, seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size-m", type=float, default=1000.0)
    parser.add_argument("--density", type=float, default=20.0, help="points per m²")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--voxel-m", type=float, default=0.25)
    args = parser.parse_args()

    path = _tile(args.size_m, args.density, args.seed)
    open3d()  # import once, outside the timings
    n = laspy.open(path).header.point_count
    print(f"tile {path.name}: {n:,} points, {path.stat().st_size / 2**20:.1f} MiB")

    def laspy_decode():
        las = laspy.read(path, laz_backend=laspy.LazBackend.LazrsParallel)
        return las.x.array, las.y.array, las.z.array, np.asarray(las.classification)

    _, t_laspy = _timed("laspy decode (baseline)", n, laspy_decode)
    points, t_read = _timed("pcassoc.read_lidar", n, lambda: read_lidar(path))
    down, t_voxel = _timed(f"voxel_downsample {args.voxel_m} m", n,
                           lambda: voxel_downsample(points, args.voxel_m))

    def open3d_voxel():  # the alternative: open3d's voxel grid (no per-class attributes)
        o3d = open3d()
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points.xyz - points.xyz.min(0)))
        return cloud.voxel_down_sample(args.voxel_m)

    _, t_o3d = _timed(f"open3d voxel_down_sample", n, open3d_voxel)
    facets, _ = _timed("extract_facets", len(down), lambda: extract_facets(down))
    print(f"read / laspy decode: {t_read / t_laspy:.2f}x")
    print(f"voxel_downsample / open3d voxel_down_sample: {t_voxel / t_o3d:.2f}x")
    print(f"{len(down):,} points after downsampling, {len(facets):,} facets")
    print(f"peak RSS {_peak_rss_gib():.2f} GiB")


if __name__ == "__main__":
    main()
