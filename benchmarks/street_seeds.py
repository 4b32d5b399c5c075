"""Accuracy of the dense-street pipelines over many generated streets, with and without
roof overhang and building footprints.

One street is one realisation of houses, LiDAR noise and scatterers: a figure measured on
the committed sample alone moves by a point or two from one street to the next.  This
script generates the street of ``samples/make_street.py`` for each seed twice, with the
roofs overhanging ``--overhang`` metres (the sample's 0.4 m) and without overhang, runs
``pipelines/street_sample.toml`` (walls under the roof outlines) and
``pipelines/street_footprints.toml`` (walls on the footprints) on both, and prints, per
configuration, the share of scatterers linked within 1 m and within 0.5 m of their true
phase centre (the generator's, not pcassoc's), per kind of phase centre, as the mean over
the streets with its standard error; then the paired difference with footprints minus
without on the same overhanging streets (the same scatterers), and how many streets it
favours.  The streets with and without overhang have different scatterers (the generator
draws them on each geometry), so that comparison is not paired.

    .venv/bin/python benchmarks/street_seeds.py                    # 21 streets, ~4 min
    .venv/bin/python benchmarks/street_seeds.py --seeds 11 12 13   # quicker
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
PIPELINES = ("street_sample", "street_footprints")
KINDS = ("dihedral", "facade", "eave", "roof", "ground", "curb", "furniture")
THRESHOLDS_M = (1.0, 0.5)


def _errors_m(links_csv: Path) -> tuple[np.ndarray, np.ndarray]:
    """(kinds (N,), distance (N,) m of each link to its true phase centre; inf: not linked)."""
    with open(links_csv, newline="") as handle:
        rows = list(csv.DictReader(handle))
    kinds = np.array([r["truth_kind"] for r in rows])
    linked = np.array([r["status"] == "linked" for r in rows])
    xyz = np.array([[float(r[a]) if r[a] else np.nan for a in "xyz"] for r in rows])
    true = np.array([[float(r[f"true_{a}"]) for a in "xyz"] for r in rows])
    distance = np.where(linked, np.linalg.norm(xyz - true, axis=1), np.inf)
    return kinds, distance


def _street(job: tuple[int, float, str]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Generate one street (seed, overhang) under ``folder`` and run both pipelines on it:
    {pipeline: (kinds, distances)}."""
    seed, overhang_m, folder = job
    sys.path.insert(0, str(REPO / "samples"))
    import make_street

    from pcassoc.pipeline import run_pipeline

    scene = Path(folder) / "scene"
    street = make_street.build_street(seed, overhang_m)
    make_street.write_street(street, make_street.plant_scatterers(street, seed), scene)
    out = {}
    for name in PIPELINES:
        text = (REPO / "pipelines" / f"{name}.toml").read_text()
        text = text.replace('"../samples/street/', f'"{scene}/').replace(
            f'dir = "../out/{name}"', f'dir = "{Path(folder) / name}"')
        toml = Path(folder) / f"{name}.toml"
        toml.write_text(text)
        run_pipeline(toml)
        out[name] = _errors_m(Path(folder) / name / "links.csv")
    return out


def _share(kinds: np.ndarray, distance: np.ndarray, kind: str, threshold_m: float) -> float:
    mask = np.ones(len(kinds), bool) if kind == "all" else kinds == kind
    return 100.0 * float(np.mean(distance[mask] <= threshold_m))


def _mean_se(values: list[float]) -> str:
    v = np.asarray(values)
    se = v.std(ddof=1) / np.sqrt(len(v)) if len(v) > 1 else float("nan")
    return f"{v.mean():5.1f}±{se:3.1f}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, nargs="+",
                        help="generator seeds (default: the sample's and 11-30)")
    parser.add_argument("--overhang", type=float, default=0.4, help="metres (default 0.4)")
    parser.add_argument("--processes", type=int, default=min(2, os.cpu_count() or 1))
    args = parser.parse_args(argv)
    sys.path.insert(0, str(REPO / "samples"))
    import make_street

    seeds = args.seeds or [make_street.DEFAULT_SEED, *range(11, 31)]
    with tempfile.TemporaryDirectory() as tmp:
        jobs = [(seed, overhang, str(Path(tmp) / f"{seed}_{overhang}"))
                for seed in seeds for overhang in (args.overhang, 0.0)]
        with ProcessPoolExecutor(args.processes) as pool:
            results = dict(zip([(j[0], j[1]) for j in jobs], pool.map(_street, jobs)))
    configurations = [(f"overhang {args.overhang:g} m", args.overhang),
                      ("no overhang", 0.0)]
    print(f"{len(seeds)} streets (seeds {', '.join(map(str, seeds))}); share of scatterers "
          "linked within the distance of their true phase centre, %, mean ± standard error "
          "over the streets")
    for threshold in THRESHOLDS_M:
        print(f"\nwithin {threshold:g} m")
        print(f"  {'':40s}" + "".join(f"{k:>11s}" for k in ("all", *KINDS)))
        for label, overhang in configurations:
            for name in PIPELINES:
                walls = "footprints" if name == "street_footprints" else "roof outlines"
                cells = [_mean_se([_share(*results[seed, overhang][name], kind, threshold)
                                   for seed in seeds]) for kind in ("all", *KINDS)]
                print(f"  {label + ', walls on ' + walls:40s}" + "".join(f"{c:>11s}"
                                                                         for c in cells))
        paired = [_share(*results[seed, args.overhang]["street_footprints"], "all", threshold)
                  - _share(*results[seed, args.overhang]["street_sample"], "all", threshold)
                  for seed in seeds]
        better = sum(d > 0 for d in paired)
        worse = sum(d < 0 for d in paired)
        print(f"  footprints minus roof outlines, overhang {args.overhang:g} m, same "
              f"scatterers: {_mean_se(paired)} points; better on {better}, worse on "
              f"{worse} of {len(seeds)} streets")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
