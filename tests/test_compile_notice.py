"""The first run says once that numba compiles the kernels; later runs say nothing.

Each check runs in a fresh process with ``NUMBA_CACHE_DIR`` pointed at its own folder
(numba reads it when imported), so that the kernels' cache starts empty whatever the
source tree's ``__pycache__`` holds.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from conftest import REPO
from pcassoc.compile_notice import GROUPS, SAID_VARIABLE

SAMPLE = REPO / "samples" / "delft" / "delft_lidar.laz"
#: the notice's words, without the group and the seconds
NOTICE = "kernels, first run only, about"


def _env(cache: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != SAID_VARIABLE}
    env["NUMBA_CACHE_DIR"] = str(cache)
    return env


def _python(code: str, cache: Path, cwd: Path | None = None) -> subprocess.CompletedProcess:
    done = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                          text=True, env=_env(cache), cwd=cwd, timeout=600)
    assert done.returncode == 0, done.stderr
    return done


#: a module with one cached kernel, and a check of it in a fresh process: before a call,
#: after it, and with the CPU numba keys the cache by changed
_MODULE = "import numba\n\n@numba.njit(cache=True)\ndef add_one(x):\n    return x + 1\n"
_CHECK = """
    import sys
    sys.path.insert(0, ".")
    from tiny_kernels import add_one
    from pcassoc.compile_notice import has_machine_code

    before = has_machine_code(add_one)
    codegen = type(add_one.targetctx.codegen())
    real = codegen.magic_tuple
    codegen.magic_tuple = lambda self: ("another-triple", "another-cpu", "")
    elsewhere = has_machine_code(add_one)
    codegen.magic_tuple = real
    add_one(1)
    print(before, elsewhere, has_machine_code(add_one))
"""


def test_machine_code_is_found_in_numbas_cache_for_this_cpu_and_source(tmp_path):
    (tmp_path / "tiny_kernels.py").write_text(_MODULE)
    cache = tmp_path / "numba"
    first = _python(_CHECK, cache, cwd=tmp_path).stdout.split()
    assert first == ["False", "False", "True"]  # nothing cached; compiled in the process
    assert list(cache.rglob("tiny_kernels.add_one-*.nbi"))  # numba wrote where it was told
    second = _python(_CHECK, cache, cwd=tmp_path).stdout.split()
    assert second == ["True", "False", "True"]  # cached here, not for another CPU
    (tmp_path / "tiny_kernels.py").write_text(_MODULE + "# changed\n")
    assert _python(_CHECK, cache, cwd=tmp_path).stdout.split()[0] == "False"  # stale


def test_every_group_names_cached_kernels_that_python_calls():
    from numba.core.caching import FunctionCache
    from numba.core.registry import CPUDispatcher

    from pcassoc.compile_notice import kernel

    for group in GROUPS.values():
        assert group.kernels and group.seconds > 0
        for name in group.kernels:
            found = kernel(name)
            assert isinstance(found, CPUDispatcher), name
            assert isinstance(found._cache, FunctionCache), name
            assert found.targetoptions.get("inline") != "always", name


def test_announce_logs_each_group_once_and_tells_the_processes_it_starts(tmp_path):
    code = """
        import logging, os, subprocess, sys
        logging.basicConfig(level=logging.WARNING, format="%(message)s")
        from pcassoc.compile_notice import SAID_VARIABLE, announce, pending
        announce("linking")
        announce("linking")
        print(os.environ[SAID_VARIABLE])
        child = "from pcassoc.compile_notice import pending; print(pending('linking'))"
        print(subprocess.run([sys.executable, "-c", child], capture_output=True,
                             text=True).stdout.strip())
    """
    done = _python(code, tmp_path / "numba")
    assert done.stderr.count(NOTICE) == 1
    assert "compiling the linking kernels, first run only, about" in done.stderr
    assert done.stdout.split() == ["linking", "[]"]


def test_unknown_group_is_refused():
    from pcassoc.compile_notice import pending

    with pytest.raises(ValueError, match="unknown kernel group"):
        pending("linkin")


@pytest.mark.slow
def test_first_link_run_says_it_compiles_and_the_second_does_not(tmp_path):
    """A link on the Delft sample without facets: the LiDAR reading and the linking
    kernels compile (about a minute), once."""
    table = tmp_path / "ps.csv"
    table.write_text("id,x,y,z,cxx,cxy,cxz,cyy,cyz,czz\n"
                     "r7,84456.3,447444.2,19.2,0.30,0.05,0.02,0.20,0.01,0.25\n")
    cache = tmp_path / "numba"

    def run(out: str) -> subprocess.CompletedProcess:
        done = subprocess.run([sys.executable, "-m", "pcassoc", "link", "--lidar", SAMPLE,
                               "--ps", table, "--out", tmp_path / out, "--no-facets"],
                              capture_output=True, text=True, env=_env(cache), timeout=900)
        assert done.returncode == 0, done.stderr
        return done

    first = run("first")
    assert first.stderr.count(NOTICE) == 2, first.stderr
    assert "compiling the LiDAR reading kernels, first run only" in first.stderr
    assert "compiling the linking kernels, first run only" in first.stderr
    assert list(cache.rglob("link._scatterer_stats-*.nbi"))
    second = run("second")
    assert NOTICE not in second.stderr, second.stderr
