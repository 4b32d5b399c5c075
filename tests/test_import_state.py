"""Importing pcassoc changes no global state; its settings are made where they are needed."""

from __future__ import annotations

import os
import subprocess
import sys

#: every layer of the package, the command line included
_EVERYTHING = ("pcassoc", "pcassoc.workflow", "pcassoc.tiling", "pcassoc.pipeline",
               "pcassoc.cli", "pcassoc.plot", "pcassoc.geodesy.crs", "pcassoc.parallel")


def _run(code: str) -> str:
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_THREADING_LAYER")}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, timeout=300)
    assert done.returncode == 0, done.stderr
    return done.stdout.strip()


def _state() -> str:
    # the numba cache stays where numba puts it (the notice of first compiles reads it)
    return ("(pyproj.datadir.get_data_dir(), list(numba.config.THREADING_LAYER_PRIORITY), "
            "numba.config.CACHE_DIR, sorted((k, v) for k, v in __import__('os').environ.items() "
            "if k.startswith(('NUMBA', 'PCASSOC'))), "
            "__import__('multiprocessing').active_children())")


def test_importing_pcassoc_changes_no_state_of_proj_or_numba():
    code = (f"import pyproj, numba\nbefore = {_state()}\n"
            + "".join(f"import {m}\n" for m in _EVERYTHING)
            + "from pcassoc import *\n"
            + f"after = {_state()}\nprint(before == after, before, after)")
    assert _run(code).startswith("True"), _run(code)


def test_import_pcassoc_loads_no_numba_open3d_or_pyproj():
    out = _run("import sys, pcassoc\n"
               "print(sorted(m for m in ('numba', 'open3d', 'pyproj', 'dask', 'matplotlib') "
               "if m in sys.modules))")
    assert out == "[]"


def test_the_first_transformer_puts_the_rdnap_grids_on_projs_path():
    out = _run("import pyproj\nfrom pcassoc.geodesy.crs import transformer\n"
               "from pcassoc.geodesy.grids import GRIDS_DIR\n"
               "print(str(GRIDS_DIR) in pyproj.datadir.get_data_dir())\n"
               "t = transformer(pyproj.CRS('EPSG:7415'), pyproj.CRS('EPSG:7931'))\n"
               "print(str(GRIDS_DIR) in pyproj.datadir.get_data_dir())")
    assert out.split() == ["False", "True"]


def test_loading_open3d_keeps_numba_off_its_tbb():
    out = _run("import numba\nprint(list(numba.config.THREADING_LAYER_PRIORITY))\n"
               "from pcassoc._open3d import open3d\nopen3d()\n"
               "print(list(numba.config.THREADING_LAYER_PRIORITY))")
    before, after = out.splitlines()
    assert after == "['omp', 'workqueue', 'tbb']" and before != after
