"""The batched least-squares fit of the model to N series at once (see
:mod:`pcassoc.deformation`, section Fit)."""

from __future__ import annotations

import numpy as np
from threadpoolctl import threadpool_limits

from ..errors import InputError
from ..types import DisplacementSeries
from .chunks import row_chunks
from .model import DAYS_PER_YEAR, MODEL_LINEAR, MODEL_NONE, MODEL_SEASONAL, SeriesFit, design, years

__all__ = ["MAX_CONDITION", "MIN_EPOCHS", "MIN_LINEAR_EPOCHS", "MIN_SEASONAL_EPOCHS",
           "fit_chunk", "fit_displacement", "fit_series", "solve"]

#: A series needs this many finite epochs for the full / linear model (p + 1).
MIN_SEASONAL_EPOCHS, MIN_LINEAR_EPOCHS = 5, 3
#: Fewest epochs a series needs for any model (a velocity).
MIN_EPOCHS = MIN_LINEAR_EPOCHS
#: Systems whose column-scaled normal matrix has a larger condition number are treated
#: as singular (1e10 still leaves ~6 significant digits in float64).
MAX_CONDITION = 1e10


def solve(normal: np.ndarray, rhs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Batched solve of (K, p, p) normal equations: (solution, inverse, well-posed)."""
    scale = np.sqrt(np.einsum("kii->ki", normal))
    with np.errstate(invalid="ignore", divide="ignore"):
        scaled = normal / scale[:, :, None] / scale[:, None, :]
    ok = np.isfinite(scaled).all(axis=(1, 2))
    # eigenvalues of the symmetric matrix: half the time of np.linalg.cond's SVD
    eigen = np.linalg.eigvalsh(scaled[ok])
    ok[ok] = eigen[:, 0] > eigen[:, -1] / MAX_CONDITION
    inverse = np.full_like(normal, np.nan)
    if ok.any():
        # inverting the scaled matrix keeps the solve as accurate as its conditioning
        inverse[ok] = (np.linalg.inv(scaled[ok]) / scale[ok][:, :, None]
                       / scale[ok][:, None, :])
    solution = np.einsum("kij,kj->ki", inverse, rhs)
    return solution, inverse, ok


def fit_chunk(design: np.ndarray, days: np.ndarray, values: np.ndarray, seasonal: bool
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Fit K series (K, T): (model code 0 none / 1 linear / 2 full, n, params, cov, rms)."""
    k, t = values.shape
    valid = np.isfinite(values)
    weights = valid.astype(np.float64)
    filled = np.where(valid, values, 0.0)
    n = valid.sum(axis=1)
    first = np.argmax(valid, axis=1)
    last = t - 1 - np.argmax(valid[:, ::-1], axis=1)
    span_days = np.where(n > 0, days[last] - days[first], 0.0)
    outer = (design[:, :, None] * design[:, None, :]).reshape(t, 16)
    normal = (weights @ outer).reshape(k, 4, 4)
    rhs = filled @ design
    code = np.zeros(k, dtype=np.int8)
    params = np.full((k, 4), np.nan)
    inverse = np.full((k, 4, 4), np.nan)
    want = (seasonal & (n >= MIN_SEASONAL_EPOCHS) & (span_days >= DAYS_PER_YEAR))
    for p, rows, value in ((4, np.flatnonzero(want), 2), (2, None, 1)):
        if rows is None:  # linear: every series the full model did not take
            rows = np.flatnonzero((code == 0) & (n >= MIN_LINEAR_EPOCHS))
        if not len(rows):
            continue
        solution, inv, ok = solve(normal[rows][:, :p, :p], rhs[rows][:, :p])
        rows = rows[ok]
        params[rows, :p] = solution[ok]
        inverse[rows, :p, :p] = inv[ok]
        code[rows] = value
    fitted = code > 0
    zero_filled = np.where(np.isnan(params), 0.0, params)
    residual = np.where(valid, filled - zero_filled @ design.T, 0.0)
    rss = np.einsum("kt,kt->k", residual, residual)
    n_params = np.where(code == 2, 4, 2)
    with np.errstate(invalid="ignore", divide="ignore"):
        variance = np.where(fitted, rss / (n - n_params), np.nan)
        rms = np.where(fitted, np.sqrt(rss / n), np.nan)
    return code, n, params, inverse * variance[:, None, None], rms


def fit_displacement(dates: np.ndarray, displacement_m: np.ndarray, *,
                     seasonal: bool = True, source: str = "series") -> SeriesFit:
    """Fit the linear + annual model to N displacement series.

    Parameters
    ----------
    dates : (T,) datetime64
        Epochs, strictly increasing.
    displacement_m : (N, T) float64
        Line-of-sight displacements, metres; NaN where missing.
    seasonal : bool
        False: fit the linear part only, for every series.
    source : str
        Named in error messages.

    Returns
    -------
    SeriesFit
        With ``reference_date = dates[0]``.

    Raises
    ------
    InputError
        When there are fewer than 3 epochs, or the shapes do not match.

    Examples
    --------
    >>> dates = np.arange("2016-01-01", "2019-01-01", 12, dtype="datetime64[D]")
    >>> tau = ((dates - np.datetime64("2000-01-01")) / np.timedelta64(1, "D")) / 365.25
    >>> d = 0.002 * np.cos(2 * np.pi * (tau - 0.5))  # 2 mm, peak at mid-year
    >>> fit = fit_displacement(dates, d[None, :])
    >>> str(fit.model[0]), round(float(fit.amplitude_m[0]), 6), round(float(fit.phase_deg[0]), 3)
    ('linear+seasonal', 0.002, 180.0)
    """
    dates = np.asarray(dates)
    values = np.asarray(displacement_m, dtype=np.float64)
    if values.ndim != 2 or values.shape[1] != len(dates):
        raise InputError(f"{source}: expected displacements of shape (N, {len(dates)}), "
                         f"got {values.shape}")
    if len(dates) < MIN_LINEAR_EPOCHS:
        raise InputError(f"{source}: {len(dates)} epoch(s); a velocity needs at least "
                         f"{MIN_LINEAR_EPOCHS}, the annual term at least "
                         f"{MIN_SEASONAL_EPOCHS} over a year")
    reference = dates[0]
    matrix = design(dates, reference)
    days = years(dates, reference) * DAYS_PER_YEAR
    n = len(values)
    code = np.zeros(n, dtype=np.int8)
    n_epochs = np.zeros(n, dtype=np.int64)
    params = np.full((n, 4), np.nan)
    cov = np.full((n, 4, 4), np.nan)
    rms = np.full(n, np.nan)
    # one BLAS thread: a multi-threaded matrix product may sum in another order, and the
    # results must not depend on the thread count
    with threadpool_limits(1, user_api="blas"):
        for rows in row_chunks(n, len(dates)):
            code[rows], n_epochs[rows], params[rows], cov[rows], rms[rows] = fit_chunk(
                matrix, days, values[rows], seasonal)
    labels = np.array([MODEL_NONE, MODEL_LINEAR, MODEL_SEASONAL])
    return SeriesFit(reference, labels[code], n_epochs, params, cov, rms)


def fit_series(series: DisplacementSeries, *, seasonal: bool = True) -> SeriesFit:
    """:func:`fit_displacement` of a :class:`~pcassoc.types.DisplacementSeries`."""
    return fit_displacement(series.dates, series.displacement_m, seasonal=seasonal,
                            source=series.source)
