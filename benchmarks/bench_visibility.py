"""Benchmark of the visibility step: rays per second, and its share of the link time.

On an urban tile of samples/make_delft.py (city blocks of gabled houses, flats and
churches, trees and clutter), its true facet polygons (with holes) become a city-model
facet set (``facets_from_surfaces``, members every ``--spacing`` m); the candidates are
those members plus the tile's tree and clutter points (on no facet: the height-raster
rule).  Scatterers are planted on roof and facade members that the radar can see by the
generators' own model (``samples/radar_shadow.py``: the tile's exact building parts, a
surface facing the sensor at all, an exact ray test; not pcassoc's filter), as many per
member as its surface's n · u (PS density follows the area the radar sees), with the
Table I covariance (heading 196.2°, incidence 24.2°, σ r, a, c = 0.5, 0.3, 1.5 m) and a
position error drawn from it.  It prints:

- building the occluders (mesh triangulation + RaycastingScene, height raster), cold
  (the first call imports open3d, ~1 s) and warm;
- ``visible_candidates``: mesh rays per second (all threads and one thread) and raster
  rays per second, with the counts per test;
- ``pcassoc.link`` without a mask, and the visibility step plus ``link(usable=...)``:
  the share of the visibility step in the total;
- against the planted truth: how many true answers pcassoc's filter removed (faced away
  or hidden by its tests, though the radar sees them), and the right-facet share without
  and with visibility, on the same scatterers and candidates.

    .venv/bin/python benchmarks/bench_visibility.py                  # 500 m tile
    .venv/bin/python benchmarks/bench_visibility.py --size-m 1000 --scatterers 200000
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
import pyproj

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "samples"))

import make_delft  # noqa: E402  (samples/ is not an installed package)
import radar_shadow  # noqa: E402

from pcassoc.association import candidates_from, link  # noqa: E402
from pcassoc.association.visibility import Occluders, visible_candidates  # noqa: E402
from pcassoc.constants import RD_NAP_CRS, Surface  # noqa: E402
from pcassoc.facets.surfaces import ModelSurface, facets_from_surfaces  # noqa: E402
from pcassoc.sar.covariance import jacobian_from_angles, radar_covariance  # noqa: E402
from pcassoc.types import Points, Scatterers  # noqa: E402

HEADING_DEG, INCIDENCE_DEG = 196.2, 24.2
SIGMA_RAC_M = (0.5, 0.3, 1.5)
#: LAS classes of the tile left on no facet: clutter (1) and trees (5)
FREE_CLASSES = (1, 5)
SURFACE_CODES = {s.label: int(s) for s in Surface}


def _timed(label: str, func, count: int | None = None, unit: str = "rays"):
    t0 = time.perf_counter()
    result = func()
    seconds = time.perf_counter() - t0
    rate = f"  {count / seconds / 1e6:8.2f} M {unit}/s" if count else ""
    print(f"{label:<52} {seconds:8.3f} s{rate}", flush=True)
    return result, seconds


def _facets(scene, spacing_m: float):
    surfaces = [ModelSurface(np.array(f["polygon"]), tuple(np.array(h) for h in f["holes"]),
                             object_id=int(f["object_id"]),
                             surface=SURFACE_CODES[f["surface"]], name=str(f["facet_id"]))
                for f in scene.truth["facets"]]
    return facets_from_surfaces(surfaces, spacing_m=spacing_m, crs=pyproj.CRS(RD_NAP_CRS))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size-m", type=float, default=500.0, help="tile side, metres")
    parser.add_argument("--density", type=float, default=5.0, help="LiDAR points per m²")
    parser.add_argument("--spacing", type=float, default=0.5,
                        help="member spacing on the model facets, metres")
    parser.add_argument("--scatterers", type=int, default=100_000)
    parser.add_argument("--seed", type=int, default=make_delft.DEFAULT_SEED)
    args = parser.parse_args(argv)
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"Python {platform.python_version()}")

    scene, _ = _timed(f"urban tile {args.size_m:g} m, {args.density:g} points/m²",
                      lambda: make_delft.urban_tile(args.size_m, args.seed, args.density))
    crs = pyproj.CRS(RD_NAP_CRS)
    points = Points(scene.xyz, scene.classification, np.full(len(scene.xyz), 0.1),
                    np.zeros(len(scene.xyz), np.int32), crs=crs)
    targets, _ = _timed("facets from the true polygons", lambda: _facets(scene, args.spacing))
    facets = targets.facets
    free = points.subset(np.isin(points.classification, FREE_CLASSES))
    candidates = candidates_from(free, facets)
    print(f"{len(facets):,} facets, {len(facets.point_xyz):,} members, {len(free):,} free "
          f"points, {len(candidates):,} candidates, {len(points):,} LiDAR points")
    u = -jacobian_from_angles(HEADING_DEG, INCIDENCE_DEG)[0][:, 0]
    if not np.allclose(u, _u_to_sensor(), atol=1e-9):
        raise SystemExit(f"pcassoc's line of sight {u} is not the track's {_u_to_sensor()}")

    _timed("Occluders.from_facets, cold (imports open3d, loads numba)",
           lambda: Occluders.from_facets(facets, points))
    occluders, t_build = _timed("Occluders.from_facets (mesh + height raster)",
                                lambda: Occluders.from_facets(facets, points))
    print(f"  {occluders.n_triangles:,} triangles, raster {occluders.dsm.shape[0]} × "
          f"{occluders.dsm.shape[1]} cells")
    visible_candidates(candidates, facets, u, occluders)  # warm-up: numba, Embree BVH
    vis, t_vis = _timed("visible_candidates (all threads)",
                        lambda: visible_candidates(candidates, facets, u, occluders),
                        None)
    print(f"  mesh rays {vis.rays_cast:,}, raster rays {vis.raster_rays:,}; {vis.counts()}")
    on = np.flatnonzero(vis.on_facet & ~vis.backfacing)
    starts = candidates.xyz[on] + 0.05 * facets.normal[candidates.facet_id[on]]
    for threads in (0, 1):
        _timed(f"  mesh rays, threads={threads or 'all'}",
               lambda t=threads: occluders.mesh_occluded(starts, u, threads=t), len(starts))
    _timed("  raster rays (numba, all threads)",
           lambda: occluders.raster_occluded(free.xyz, u), len(free))

    rng = np.random.default_rng(args.seed)
    truth = _planted_truth(scene, targets, rng, args.scatterers)
    rows = facets.point_facet
    n = len(truth)
    jac = jacobian_from_angles(np.full(n, HEADING_DEG), np.full(n, INCIDENCE_DEG))
    cov = radar_covariance(*SIGMA_RAC_M, jac)
    noise = np.einsum("nij,nj->ni", np.linalg.cholesky(cov), rng.normal(size=(n, 3)))
    scatterers = Scatterers(tuple(f"P{k}" for k in range(n)), facets.point_xyz[truth] + noise,
                            cov, crs=crs)
    warm = scatterers.subset(np.arange(min(n, 1000)))  # warm-up (grid, numba: both kernels)
    link(warm, candidates)
    link(warm, candidates, usable=vis.usable)
    plain, t_plain = _timed(f"link, {n:,} scatterers, no mask",
                            lambda: link(scatterers, candidates), n, "scatterers")
    masked, t_masked = _timed(f"link, {n:,} scatterers, usable mask",
                              lambda: link(scatterers, candidates, usable=vis.usable),
                              n, "scatterers")
    total = t_build + t_vis + t_masked
    print(f"visibility share of the linking time: {(t_build + t_vis) / total:.1%} "
          f"(occluders {t_build:.2f} s + tests {t_vis:.2f} s + masked link {t_masked:.2f} s; "
          f"plain link {t_plain:.2f} s)")
    removed = ~vis.usable[truth]
    print(f"planted truth ({n:,} scatterers, visible by samples/radar_shadow.py): the filter "
          f"removed {int(removed.sum()):,} true answers ({removed.mean():.2%}; "
          f"{int(vis.backfacing[truth].sum()):,} as facing away, "
          f"{int(vis.occluded[truth].sum()):,} as hidden)")
    right_plain = float((plain.facet_id == rows[truth]).mean())
    right_masked = float((masked.facet_id == rows[truth]).mean())
    print(f"right facet, same scatterers and candidates: {right_plain:.1%} without, "
          f"{right_masked:.1%} with visibility ({100 * (right_masked - right_plain):+.1f} "
          "points)")
    return 0


def _u_to_sensor() -> np.ndarray:
    """(3,) unit vector target → sensor (east, north, up) of a right-looking track with
    the benchmark's heading and incidence, written out here (not pcassoc's Jacobian)."""
    look = np.radians(HEADING_DEG + 90.0)  # right-looking: the beam points right of track
    incidence = np.radians(INCIDENCE_DEG)
    return np.array([-np.sin(incidence) * np.sin(look), -np.sin(incidence) * np.cos(look),
                     np.cos(incidence)])


def _planted_truth(scene, targets, rng: np.random.Generator, count: int) -> np.ndarray:
    """Rows of up to ``count`` roof and facade members of ``targets`` (made from the
    scene's true polygons) that the radar sees by the generators' own model, drawn with
    weight n · u (the area the radar sees)."""
    u = _u_to_sensor()
    facets = targets.facets
    rows = facets.point_facet
    on_building = facets.object_id[rows] >= 0
    normal = {int(f["facet_id"]): np.asarray(f["normal"], float) for f in scene.truth["facets"]}
    # the true normal of each member's facet (facets_from_surfaces keeps the names)
    true_normal = np.array([normal[int(name)] for name in targets.facet_object])[rows]
    weight = np.where(on_building & radar_shadow.facing(true_normal, u), true_normal @ u, 0.0)
    drawn = rng.choice(len(rows), min(2 * count, int((weight > 0).sum())), replace=False,
                       p=weight / weight.sum())
    parts = [part for building in scene.buildings for part in building.parts]
    seen = drawn[~radar_shadow.shadowed(parts, facets.point_xyz[drawn], u)]
    return seen[:count]


if __name__ == "__main__":
    raise SystemExit(main())
