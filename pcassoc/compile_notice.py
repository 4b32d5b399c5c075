"""The notice that numba compiles pcassoc's kernels: said once, before the first compile.

numba keeps each kernel's machine code (``cache=True``) where the user can write: beside
its module (``__pycache__``), else in the user's cache folder (``~/.cache/numba``), or in
``NUMBA_CACHE_DIR`` when that is set (pcassoc sets none of them).  A kernel compiles when
its cache holds no entry for this machine (CPU name and features), this numba and the
kernel's current source: the first run after installing or upgrading, or on another CPU.
That takes tens of seconds, so before a step first calls its kernels :func:`announce`
reads numba's cache index of each of them (its ``.nbi`` file) and, when one has no entry
for this machine, logs once, at warning level (the command line shows it unless
``--quiet``)::

    compiling the linking kernels, first run only, about 45 s

An index only tells that the kernel was compiled for *some* argument types: a later call
with other types (another dtype, the visibility mask) compiles those without a word.
The groups already announced are kept in ``PCASSOC_COMPILE_NOTICE_SAID``, set when a
notice is logged, so that the processes a run starts (the facet step's pool, Dask
workers on this machine) do not repeat it.
"""

from __future__ import annotations

import importlib
import logging
import os
from typing import NamedTuple

__all__ = ["GROUPS", "SAID_VARIABLE", "KernelGroup", "announce", "has_machine_code", "kernel",
           "pending"]

log = logging.getLogger(__name__)

#: environment variable listing the groups already announced (comma-separated)
SAID_VARIABLE = "PCASSOC_COMPILE_NOTICE_SAID"


class KernelGroup(NamedTuple):
    """Kernels that compile in one step, and the compile time measured here.

    ``kernels`` names, as ``module:function``, the kernels the step always calls from
    Python (those it calls only with some options, or that they call, compile with them
    or seldom; a kernel never called would make the notice come back on every run).
    ``seconds`` is the wall time of the step's first, uncached compile on the 2-core
    machine of docs/cli.md ("Start-up and the first run"), rounded.
    """

    kernels: tuple[str, ...]
    seconds: int


GROUPS = {
    "LiDAR reading": KernelGroup(("pcassoc.io.lidar:_scale_records",), 25),
    "facet": KernelGroup(("pcassoc.facets.planes:_hypothesis_support",
                          "pcassoc.facets.clustering:_parts_of_keys"), 15),
    "linking": KernelGroup(("pcassoc.association.link:_scatterer_stats",
                            "pcassoc.association.candidate_grid:candidate_stats",
                            "pcassoc.association.kernel:_search_kernel"), 45),
}


def has_machine_code(dispatcher) -> bool:
    """Does numba's cache hold the kernel's machine code for this machine, for some
    argument types (or has this process compiled it already)?

    Reads numba's cache index as numba does (0.68: the entries are keyed by signature,
    the CPU's name and features and the kernel's bytecode).  Anything unexpected counts as
    cached: a notice shown by mistake on every run would be worse than none.
    """
    try:
        if dispatcher.overloads:
            return True
        cache = dispatcher._cache
        index = cache._cache_file._load_index()  # {} when missing, stale or another numba
        machine = cache._index_key((), dispatcher.targetctx.codegen())[1:]
        return any(tuple(key[1:]) == machine for key in index)
    except Exception:  # a numba whose cache this does not know
        return True


def kernel(name: str):
    """The numba dispatcher named ``module:function`` (importing the module)."""
    module, function = name.split(":")
    return getattr(importlib.import_module(module), function)


def _cached(name: str) -> bool:
    try:
        return has_machine_code(kernel(name))
    except AttributeError:  # renamed: say nothing rather than on every run
        return True


def _said() -> set[str]:
    return {name for name in os.environ.get(SAID_VARIABLE, "").split(",") if name}


def pending(*groups: str) -> list[str]:
    """The groups, of :data:`GROUPS`, not yet announced with a kernel that would compile."""
    unknown = [name for name in groups if name not in GROUPS]
    if unknown:
        raise ValueError(f"unknown kernel group(s) {unknown}; expected some of {list(GROUPS)}")
    said = _said()
    return [name for name in groups if name not in said
            and not all(_cached(kernel_name) for kernel_name in GROUPS[name].kernels)]


def announce(*groups: str) -> None:
    """Log, once per run, that the groups' kernels compile now, for those that will."""
    names = pending(*groups)
    for name in names:
        log.warning("compiling the %s kernels, first run only, about %d s", name,
                    GROUPS[name].seconds)
    if names:
        os.environ[SAID_VARIABLE] = ",".join(sorted(_said() | set(names)))
