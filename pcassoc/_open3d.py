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
from collections.abc import Iterator
from types import ModuleType


@functools.cache
def open3d() -> ModuleType:
    """Return the open3d module, importing it (after libusb) on first use."""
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


@contextlib.contextmanager
def open3d_threads(count: int | None) -> Iterator[None]:
    """At most ``count`` threads for open3d's parallel loops in the block (None: as is).

    open3d runs them on TBB, which by default takes every core of the machine; a process
    that shares the cores with sibling processes doing the same work (the facet step's
    pool, Dask workers) would otherwise run twice as many threads as there are cores.
    The limit is process-wide (TBB's), restored after the block.
    """
    if count is None:
        yield
        return
    utility = open3d().utility
    before = utility.get_max_threads()
    utility.set_max_threads(int(count))
    try:
        yield
    finally:
        utility.set_max_threads(before)
