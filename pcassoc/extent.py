"""Column-wise minima and maxima of tall arrays: (N, k) rows of a few coordinates.

NumPy's ``a.min(axis=0)`` on a C-ordered (N, 3) array reduces three interleaved values
per row: measured here 0.9 s for 24 M points, against 0.03 s per column reduced on its
own (``a[:, k].min()``).  Bounding boxes of whole tiles are taken on every read, voxel
step, grid build and height check, so they go through these two functions.
"""

from __future__ import annotations

import numpy as np

__all__ = ["column_max", "column_min"]


def column_min(values: np.ndarray) -> np.ndarray:
    """(k,) the minimum of each column of (N, k) ``values`` (N ≥ 1), in their dtype.

    >>> column_min(np.array([[1.0, 5.0], [3.0, -2.0]]))
    array([ 1., -2.])
    """
    return np.array([values[:, k].min() for k in range(values.shape[1])], dtype=values.dtype)


def column_max(values: np.ndarray) -> np.ndarray:
    """(k,) the maximum of each column of (N, k) ``values`` (N ≥ 1), in their dtype.

    >>> column_max(np.array([[1, 5], [3, -2]]))
    array([3, 5])
    """
    return np.array([values[:, k].max() for k in range(values.shape[1])], dtype=values.dtype)
