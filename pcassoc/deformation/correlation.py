"""Pearson correlation of displacement series with a driver (temperature), batched over rows."""

from __future__ import annotations

import numpy as np

from .chunks import row_chunks
from .model import SeriesFit

__all__ = ["detrended_correlation", "pearson_correlation"]


def pearson_correlation(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pearson correlation of each row of ``x`` with ``y`` over the epochs both have.

    Written with NumPy rather than scipy.stats.pearsonr, which takes neither a batch of
    rows nor a different NaN pattern per row.

    Parameters
    ----------
    x : (N, T) float64
        Series, NaN where missing.
    y : (T,) float64
        One series, NaN where missing.

    Returns
    -------
    r : (N,) float64
        Correlation coefficient; NaN with fewer than 3 common epochs or no variance.
    n : (N,) int64
        Epochs used.

    Examples
    --------
    >>> r, n = pearson_correlation(np.array([[1.0, 2.0, np.nan, 4.0]]),
    ...                            np.array([2.0, 4.0, 5.0, 8.0]))
    >>> round(float(r[0]), 12), int(n[0])
    (1.0, 3)
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    r = np.full(len(x), np.nan)
    n = np.zeros(len(x), dtype=np.int64)
    for rows in row_chunks(len(x), len(y)):
        both = np.isfinite(x[rows]) & np.isfinite(y)
        count = both.sum(axis=1)
        xs = np.where(both, x[rows], 0.0)
        ys = np.where(both, y, 0.0)
        with np.errstate(invalid="ignore", divide="ignore"):
            dx = np.where(both, xs - (xs.sum(axis=1) / count)[:, None], 0.0)
            dy = np.where(both, ys - (ys.sum(axis=1) / count)[:, None], 0.0)
            value = (np.einsum("kt,kt->k", dx, dy)
                     / np.sqrt(np.einsum("kt,kt->k", dx, dx) * np.einsum("kt,kt->k", dy, dy)))
        r[rows] = np.where(count >= 3, value, np.nan)
        n[rows] = count
    return np.clip(r, -1.0, 1.0), n


def detrended_correlation(fit: SeriesFit, dates: np.ndarray, values: np.ndarray,
                          temperature: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Correlation of (values − linear part of the fit) with ``temperature`` (T,).

    ``values`` (N, T) metres are the series ``fit`` was fitted to, at ``dates`` (T,)
    datetime64; returns r (N,) and the epochs used (N,), as :func:`pearson_correlation`."""
    r = np.full(len(values), np.nan)
    n = np.zeros(len(values), dtype=np.int64)
    for rows in row_chunks(len(values), len(dates)):
        detrended = values[rows] - fit.linear_part_m(dates, rows)
        r[rows], n[rows] = pearson_correlation(detrended, temperature)
    return r, n
