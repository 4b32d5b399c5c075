"""The command line starts light: its help and version load none of the heavy libraries.

Start-up time itself is measured by benchmarks/bench_startup.py, not here.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

#: loaded by the steps that use them, never to parse options or print help
HEAVY = ("numba", "open3d", "dask", "distributed", "matplotlib", "plotly", "pyarrow",
         "scipy", "pyproj", "laspy", "pyogrio", "shapely", "pandas")

#: ``pcassoc ARGS`` run in this process's interpreter, then the heavy modules it loaded
_CODE = """
import runpy, sys
sys.argv = ["pcassoc", *{args!r}]
try:
    runpy.run_module("pcassoc", run_name="__main__")
except SystemExit as done:
    assert done.code in (0, None), done.code
print("LOADED", sorted(m for m in {heavy!r} if m in sys.modules))
"""


def _heavy_loaded(*args: str) -> str:
    done = subprocess.run([sys.executable, "-c", _CODE.format(args=list(args), heavy=HEAVY)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return done.stdout.rsplit("LOADED", 1)[1].strip()


@pytest.mark.parametrize("args", [("--help",), ("--version",), ("link", "--help"),
                                  ("run", "--help"), ("facets", "--help"),
                                  ("position", "--help")])
def test_help_and_version_load_no_heavy_library(args):
    assert _heavy_loaded(*args) == "[]"


def test_version_is_read_only_when_asked_for():
    code = ("import pcassoc\nfrom importlib import metadata\n"
            "print('__version__' in vars(pcassoc), "
            "pcassoc.__version__ == metadata.version('pcassoc'))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60)
    assert done.stdout.split() == ["False", "True"], done.stderr
