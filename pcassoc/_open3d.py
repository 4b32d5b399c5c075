"""Lazy, robust access to open3d.

``import open3d`` costs ~1 s and, on a bare machine, fails because the wheel links
``libusb-1.0.so.0``.  The ``libusb-package`` wheel (a dependency) ships that library;
loading it globally before the import satisfies the dynamic linker without any system
package.  A system libusb, where present, is then simply shadowed by the same library.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import threading
from collections.abc import Iterator
from types import ModuleType


@functools.cache
def open3d() -> ModuleType:
    """Return the open3d module, importing it (after libusb) on first use."""
    from ._numba import prefer_openmp_over_tbb

    prefer_openmp_over_tbb()  # open3d brings its own TBB: keep numba's kernels off it
    try:
        import libusb_package

        library = libusb_package.get_library_path()
        if library is not None:
            ctypes.CDLL(str(library), mode=ctypes.RTLD_GLOBAL)
    except (ImportError, OSError):
        pass  # fall through: a system libusb may still satisfy open3d
    try:
        import open3d as o3d
    except ImportError as error:
        raise ImportError(
            f"open3d could not be imported ({error}); it needs libusb-1.0.so.0: "
            "`pip install libusb-package` or `apt-get install libusb-1.0-0`"
        ) from error
    return o3d


#: Blocks of :func:`one_open3d_thread` open now, in any thread, and the limit before the
#: first of them: TBB's limit is one for the whole process, so the last block to close
#: restores it, not each block its own view of it.
_ONE_THREAD_LOCK = threading.Lock()
_ONE_THREAD_OPEN = 0
_LIMIT_BEFORE = 0


@contextlib.contextmanager
def one_open3d_thread() -> Iterator[None]:
    """One thread for open3d's parallel loops while the block runs.

    open3d runs them on TBB, which by default takes every core of the machine; a process
    that shares the cores with sibling processes doing the same work (the facet step's
    pool, Dask workers) would otherwise run twice as many threads as there are cores.
    The limit is process-wide (TBB's): blocks may overlap in several threads (a threaded
    Dask worker's tile jobs), and the limit from before the first is restored when the
    last one ends.
    """
    global _ONE_THREAD_OPEN, _LIMIT_BEFORE
    utility = open3d().utility
    with _ONE_THREAD_LOCK:
        if _ONE_THREAD_OPEN == 0:
            _LIMIT_BEFORE = utility.get_max_threads()
            utility.set_max_threads(1)
        _ONE_THREAD_OPEN += 1
    try:
        yield
    finally:
        with _ONE_THREAD_LOCK:
            _ONE_THREAD_OPEN -= 1
            if _ONE_THREAD_OPEN == 0:
                utility.set_max_threads(_LIMIT_BEFORE)
