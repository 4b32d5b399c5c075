"""Benchmark of the command line's start-up: ``pcassoc --help`` against its floor.

The floor is ``python -c "import numpy, typer"``: the two libraries every ``pcassoc``
command loads before it can parse its options.  Each command runs as a fresh subprocess
of this interpreter, the rounds interleaved (one run of every command per round), so a
machine shared with other work slows every command alike; the best wall time of each
over the rounds is printed, with its ratio to the floor's.

Also timed: ``pcassoc --version`` and the help of the two largest commands,
``pcassoc link --help`` and ``pcassoc run --help``.

``--compile`` also measures what the first run after installing costs: each kernel group
of :data:`pcassoc.compile_notice.GROUPS` run on the Delft sample (reading, the facets,
one link) in a process whose numba cache (``NUMBA_CACHE_DIR``) is an empty folder, then
again in a second process on the cache the first wrote; the difference per step is its
compile time, the figure the notice states.

    .venv/bin/python benchmarks/bench_startup.py              # best of 5 rounds
    .venv/bin/python benchmarks/bench_startup.py --rounds 3
    .venv/bin/python benchmarks/bench_startup.py --compile    # also the first run's compile
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

#: the floor: what every command imports before pcassoc's own code runs
BASELINE = ("import numpy, typer", [sys.executable, "-c", "import numpy, typer"])


def pcassoc_command() -> list[str]:
    """The ``pcassoc`` console script beside this interpreter, else ``python -m pcassoc``."""
    script = Path(sys.executable).with_name("pcassoc")
    if script.exists():
        return [str(script)]
    found = shutil.which("pcassoc")
    return [found] if found else [sys.executable, "-m", "pcassoc"]


def commands() -> list[tuple[str, list[str]]]:
    """(label, argv) of each timed command, the floor first."""
    pcassoc = pcassoc_command()
    return [BASELINE] + [(f"pcassoc {' '.join(args)}", [*pcassoc, *args])
                         for args in (["--help"], ["--version"], ["link", "--help"],
                                      ["run", "--help"])]


def wall_time(argv: list[str]) -> float:
    """Seconds from starting ``argv`` to its exit; a failing command stops the benchmark."""
    start = time.perf_counter()
    done = subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                          env={**os.environ, "COLUMNS": "100"})
    elapsed = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed: {done.stderr.decode()[-500:]}")
    return elapsed


#: each kernel group's step on the Delft sample, timed: prints "group seconds" lines
STEPS = """
import sys, time
import numpy as np
from pcassoc import (FacetParams, Points, Scatterers, candidates_from, extract_facets, link,
                     read_lidar)
start = time.perf_counter()
points = read_lidar([sys.argv[1]])
print("LiDAR reading", time.perf_counter() - start, flush=True)
start = time.perf_counter()
extract_facets(points, FacetParams())
print("facet", time.perf_counter() - start, flush=True)
xyz = np.array([[0.0, 0, 0.1], [1, 0, 0.1], [0, 1, 0.1], [5, 5, 6.0]])
few = Points(xyz, np.array([2, 2, 2, 6], np.uint8), np.full(4, 0.1), np.zeros(4, np.int32))
ps = Scatterers(("a", "b"), np.array([[0.2, 0.1, 0.4], [5.3, 5.2, 6.5]]),
                np.stack([np.diag([1.0, 0.25, 0.5])] * 2))
start = time.perf_counter()
link(ps, candidates_from(few))
print("linking", time.perf_counter() - start, flush=True)
"""


def compile_times() -> dict[str, tuple[float, float]]:
    """{group: (first run's seconds, second run's)} of each step, on an empty numba cache."""
    sample = HERE.parent / "samples" / "delft" / "delft_lidar.laz"
    with tempfile.TemporaryDirectory() as cache:
        env = {k: v for k, v in os.environ.items() if not k.startswith("PCASSOC_COMPILE")}
        env["NUMBA_CACHE_DIR"] = cache
        runs = []
        for _ in range(2):
            done = subprocess.run([sys.executable, "-c", STEPS, str(sample)], env=env,
                                  capture_output=True, text=True, check=True)
            runs.append({line.rsplit(" ", 1)[0]: float(line.rsplit(" ", 1)[1])
                         for line in done.stdout.splitlines()})
    return {group: (runs[0][group], runs[1][group]) for group in runs[0]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5,
                        help="rounds; each runs every command once (default 5)")
    parser.add_argument("--compile", action="store_true",
                        help="also time the kernels' first compile (about two minutes)")
    args = parser.parse_args()
    timed = commands()
    best = {label: float("inf") for label, _ in timed}
    for label, argv in timed:  # one untimed run each: the files are in the page cache
        wall_time(argv)
    for _ in range(args.rounds):
        for label, argv in timed:
            best[label] = min(best[label], wall_time(argv))
    floor = best[BASELINE[0]]
    print(f"best of {args.rounds} rounds, interleaved, {os.cpu_count()} cores; "
          f"python {sys.version.split()[0]}")
    for label, _ in timed:
        print(f"  {label:32s} {best[label]:6.3f} s  {best[label] / floor:5.2f}x the floor")
    if args.compile:
        print("first run on an empty numba cache, then the second (Delft sample):")
        for group, (first, second) in compile_times().items():
            print(f"  {group:16s} {first:6.1f} s, then {second:5.1f} s: "
                  f"compiling {first - second:5.1f} s")


if __name__ == "__main__":
    main()
