"""Symmetric 3×3 covariances stored as their 6 distinct terms, (N, 6) m²."""

from __future__ import annotations

import numpy as np

__all__ = ["COV6_COLUMNS", "COV6_TERMS", "cov6_from_matrix", "matrix_from_cov6"]

#: Order of the 6 distinct terms of a symmetric 3×3 covariance stored as a (N, 6) array.
COV6_TERMS = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))
#: Their column names in CSV tables (m²).
COV6_COLUMNS = ("cxx", "cxy", "cxz", "cyy", "cyz", "czz")


def cov6_from_matrix(cov: np.ndarray) -> np.ndarray:
    """(N, 3, 3) symmetric covariances → (N, 6) in :data:`COV6_TERMS` order."""
    return np.stack([cov[:, i, j] for i, j in COV6_TERMS], axis=-1)


def matrix_from_cov6(cov6: np.ndarray) -> np.ndarray:
    """(N, 6) covariances in :data:`COV6_TERMS` order → (N, 3, 3) symmetric matrices."""
    out = np.empty((len(cov6), 3, 3))
    for k, (i, j) in enumerate(COV6_TERMS):
        out[:, i, j] = cov6[:, k]
        out[:, j, i] = cov6[:, k]
    return out
