"""The same input and seed give bit-identical facets whatever the number of threads."""

from __future__ import annotations

import json
import os
import subprocess
import sys

from conftest import REPO

SAMPLE = REPO / "samples" / "delft" / "delft_lidar.laz"
#: 60 m x 60 m in the south-west corner of the sample: row houses, ground, rebuilt walls.
BBOX = (84400.0, 447350.0, 84460.0, 447410.0)

CODE = f"""
import hashlib, json
import numpy as np
from pcassoc import extract_facets, read_lidar
facets = extract_facets(read_lidar({str(SAMPLE)!r}, bbox={BBOX!r}))
digest = hashlib.sha256()
for array in (facets.normal, facets.offset_m, facets.point_xyz, facets.point_cov,
              facets.point_source):
    digest.update(np.ascontiguousarray(array).tobytes())
print(json.dumps({{"sha256": digest.hexdigest(), "facets": len(facets),
                  "reconstructed": int(facets.reconstructed.sum()),
                  "points": len(facets.point_xyz)}}))
"""


def _environment(threads: int) -> dict[str, str]:
    env = dict(os.environ)
    # OMP_NUM_THREADS alone decides (OpenBLAS and MKL fall back to it)
    for name in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
        env.pop(name, None)
    env["OMP_NUM_THREADS"] = str(threads)
    return env


def test_facets_do_not_depend_on_the_thread_count():
    runs = {
        threads: subprocess.Popen([sys.executable, "-c", CODE], env=_environment(threads),
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for threads in (1, 2)
    }
    results = {}
    for threads, process in runs.items():
        stdout, stderr = process.communicate(timeout=120)
        assert process.returncode == 0, stderr
        results[threads] = json.loads(stdout.strip().splitlines()[-1])
    assert results[1]["facets"] > 10 and results[1]["reconstructed"] > 0
    assert results[1] == results[2]


def test_facets_do_not_depend_on_the_process_count(monkeypatch):
    """Buildings and ground cells segmented on 2 processes (this one and a spawned child)
    give the same facets as in this process alone."""
    import numpy as np

    import pcassoc.facets.extract as extract
    from pcassoc import read_lidar

    points = read_lidar(SAMPLE, bbox=BBOX)
    alone = extract.extract_facets(points, processes=1)
    # the sample corner is small: lower the size threshold and the task size so that the
    # pool really runs, with several tasks
    monkeypatch.setattr(extract, "PARALLEL_MIN_POINTS", 0)
    monkeypatch.setattr(extract, "POINTS_PER_TASK", 2_000)
    shared = extract.extract_facets(points, processes=2)
    assert len(alone) > 10
    for name in ("normal", "offset_m", "point_xyz", "point_cov", "point_source",
                 "order_key", "object_id"):
        np.testing.assert_array_equal(getattr(alone, name), getattr(shared, name), err_msg=name)
