"""numba, configured once for every compiled kernel of pcassoc.

open3d loads its own, older TBB; numba would then try TBB first for ``parallel=True``
kernels and warn that it is too old.  OpenMP, then numba's own work queue, serve these
kernels equally well.  A user's ``NUMBA_THREADING_LAYER(_PRIORITY)`` still decides.
Import numba from here (``from .._numba import numba``) in modules with kernels.
"""

from __future__ import annotations

import os

import numba

__all__ = ["numba"]

if "NUMBA_THREADING_LAYER_PRIORITY" not in os.environ and "NUMBA_THREADING_LAYER" not in os.environ:
    numba.config.THREADING_LAYER_PRIORITY = ["omp", "workqueue", "tbb"]
