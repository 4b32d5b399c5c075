"""numba for every compiled kernel of pcassoc, and the one setting pcassoc makes in it.

Import numba from here (``from .._numba import numba``) in modules with kernels.
Importing changes nothing in numba: :func:`prefer_openmp_over_tbb` is called where the
reason for it arises, when open3d is first loaded (:func:`pcassoc._open3d.open3d`).
"""

from __future__ import annotations

import os

import numba

__all__ = ["numba", "prefer_openmp_over_tbb"]


def prefer_openmp_over_tbb() -> None:
    """Have numba's ``parallel=True`` kernels prefer OpenMP, then its own work queue, to TBB.

    open3d loads its own, older TBB into the process; numba would then pick TBB first and
    warn that it is too old.  OpenMP and the work queue serve pcassoc's kernels equally
    well.  A user's ``NUMBA_THREADING_LAYER`` or ``NUMBA_THREADING_LAYER_PRIORITY`` still
    decides, and once numba has launched its threads the layer no longer changes.
    """
    if "NUMBA_THREADING_LAYER_PRIORITY" in os.environ or "NUMBA_THREADING_LAYER" in os.environ:
        return
    numba.config.THREADING_LAYER_PRIORITY = ["omp", "workqueue", "tbb"]
