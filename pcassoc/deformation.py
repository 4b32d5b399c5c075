"""Deformation per scatterer and per object: a linear + annual model fitted by least squares.

Model
-----
For each series (one scatterer's, or an object's mean series)::

    d(t) = offset_m + velocity_m_per_yr · t + a_s · sin(2π τ) + a_c · cos(2π τ)
         = offset_m + velocity_m_per_yr · t + amplitude_m · cos(2π (τ − τ_peak))

with ``t`` the time in years (of :data:`DAYS_PER_YEAR` days) since the *reference epoch*,
the first date of the series (so ``offset_m`` is the linear part at the first epoch),
and ``τ`` the time in years since :data:`SEASON_EPOCH` (2000-01-01), so that the annual
term is tied to the calendar, not to the product: its maximum falls at
``τ_peak = phase_deg / 360`` of the year, on day of year
``peak_day_of_year = 1 + τ_peak · 365.25`` (1.0 = 1 January 00:00; the 365.25-day period
drifts against the calendar by a quarter of a day a year, so the peak day of a given
year is right within a day).  ``phase_deg = atan2(a_s, a_c)`` in [0°, 360°) is the phase
lag of the maximum after 1 January; ``amplitude_m = hypot(a_s, a_c)`` is half the peak-
to-peak annual motion.  Displacements are along the line of sight, metres, positive
towards the sensor (:class:`~pcassoc.types.DisplacementSeries`).

Fit
---
Ordinary least squares over the finite epochs of each series (NaN epochs are skipped;
DePSI and EGMS give no per-epoch precision, so every epoch weighs the same).  A series
gets the full model (``model = 'linear+seasonal'``) when it has at least 5 finite
epochs (4 parameters + 1 degree of freedom) spanning at least one year and the annual
terms are not confounded with the others (e.g. every epoch at the same time of year);
otherwise the linear part only (``'linear'``, at least 3 finite epochs; its amplitude
and phase are NaN); otherwise nothing (``'none'``, every parameter NaN).  A product whose
series have fewer than 3 epochs is refused with an :class:`~pcassoc.errors.InputError`.

Standard errors come from the LS covariance ``s² (AᵀA)⁻¹`` with
``s² = Σ r² / (n − p)``; ``residual_rms_m = sqrt(Σ r² / n)``.  They assume white,
uncorrelated noise: the atmosphere makes real PS noise correlated in time, so they are
a lower bound there.  The amplitude and phase errors are first-order propagations; the
amplitude is biased upwards (by about σ²/(2A)) and the phase is meaningless when the
amplitude is not well above its standard error.

The normal equations of all N series are built at once, one design matrix ``A`` (T, 4)
and the (N, T) mask of finite epochs: ``AᵀMᵢA = Σ_t m_it a_t a_tᵀ`` is one matrix
product, and the (N, 4, 4) systems are solved in one batched call.  This is exact for
every NaN pattern, needs no loop over scatterers or patterns, and stays well
conditioned (time in years, columns of order 1; badly conditioned systems are detected
and fall back to the linear model).  Rows are processed in chunks, so memory grows with
the chunk, not with N.

Per object
----------
:func:`object_deformation` groups the linked scatterers that have at least one finite
epoch by (object_id, surface) and by object_id (surface ``'all'``): member count, mean
and spread of the members' fitted velocities, the model fitted to the object's mean
series (per-epoch mean of the members' finite values) and, given a temperature series,
the Pearson correlation of that mean series — detrended by subtracting the linear part
of its fitted model; the temperature is not detrended — with the temperature linearly
interpolated at the epochs (epochs outside the temperature's dates are left out).
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from .constants import Surface
from .errors import InputError
from .io.date_values import read_date_values
from .types import DisplacementSeries, Links

__all__ = [
    "DAYS_PER_YEAR",
    "MODEL_LINEAR",
    "MODEL_NONE",
    "MODEL_SEASONAL",
    "SEASON_EPOCH",
    "MIN_EPOCHS",
    "SURFACE_ALL",
    "ObjectDeformation",
    "SeriesFit",
    "TemperatureSeries",
    "fit_displacement",
    "fit_series",
    "object_deformation",
    "pearson_correlation",
    "read_temperature_csv",
    "temperature_at_epochs",
]

logger = logging.getLogger(__name__)

#: Length of the year of the model, days (Julian year).
DAYS_PER_YEAR = 365.25
#: τ = 0 of the annual term: phases and peak days are counted from 1 January.
SEASON_EPOCH = np.datetime64("2000-01-01", "D")
#: Values of :attr:`SeriesFit.model`.
MODEL_SEASONAL, MODEL_LINEAR, MODEL_NONE = "linear+seasonal", "linear", "none"
#: Surface label of the per-object rows (all surfaces of an object together).
SURFACE_ALL = "all"

#: Parameter order of :attr:`SeriesFit.params`.
_PARAMS = ("offset_m", "velocity_m_per_yr", "sin_m", "cos_m")
#: A series needs this many finite epochs for the full / linear model (p + 1).
_MIN_SEASONAL_EPOCHS, _MIN_LINEAR_EPOCHS = 5, 3
#: Fewest epochs a series needs for any model (a velocity).
MIN_EPOCHS = _MIN_LINEAR_EPOCHS
#: Systems whose column-scaled normal matrix has a larger condition number are treated
#: as singular (1e10 still leaves ~6 significant digits in float64).
_MAX_CONDITION = 1e10
#: Matrix cells (rows × epochs) processed at a time.
_CELLS_PER_CHUNK = 4_000_000


def _row_chunks(n_rows: int, n_epochs: int) -> list[slice]:
    step = max(1, _CELLS_PER_CHUNK // max(1, n_epochs))
    return [slice(start, min(start + step, n_rows)) for start in range(0, n_rows, step)]


def _years(dates: np.ndarray, since: np.datetime64) -> np.ndarray:
    """(T,) float64 years of :data:`DAYS_PER_YEAR` days from ``since`` to ``dates``."""
    seconds = (np.asarray(dates, dtype="datetime64[s]") - since).astype(np.float64)
    return seconds / (86400.0 * DAYS_PER_YEAR)


def _design(dates: np.ndarray, reference_date: np.datetime64) -> np.ndarray:
    """(T, 4) design matrix: 1, t (years since the reference), sin 2πτ, cos 2πτ."""
    angle = 2.0 * np.pi * _years(dates, SEASON_EPOCH)
    return np.column_stack([np.ones(len(dates)), _years(dates, reference_date),
                            np.sin(angle), np.cos(angle)])


@dataclass(frozen=True)
class SeriesFit:
    """The fitted model of N series (see the module docstring for the model).

    Attributes
    ----------
    reference_date : numpy.datetime64
        t = 0 of the linear part: the first date of the series (in its unit).
    model : (N,) str
        'linear+seasonal', 'linear' or 'none'.
    n_epochs : (N,) int64
        Finite epochs used.
    params : (N, 4) float64
        offset_m (m), velocity_m_per_yr (m/yr), a_s and a_c (m); NaN where not estimated.
    cov : (N, 4, 4) float64
        Their covariance (m², m²/yr, ...); NaN where not estimated.
    residual_rms_m : (N,) float64
        RMS of the residuals over the used epochs, metres.
    """

    reference_date: np.datetime64
    model: np.ndarray
    n_epochs: np.ndarray
    params: np.ndarray
    cov: np.ndarray
    residual_rms_m: np.ndarray

    def __len__(self) -> int:
        return len(self.model)

    def _se(self, k: int) -> np.ndarray:
        return np.sqrt(self.cov[:, k, k])

    @property
    def offset_m(self) -> np.ndarray:
        """(N,) linear part at the reference epoch, metres."""
        return self.params[:, 0]

    @property
    def velocity_m_per_yr(self) -> np.ndarray:
        """(N,) line-of-sight velocity, m/yr (positive towards the sensor)."""
        return self.params[:, 1]

    @property
    def velocity_se_m_per_yr(self) -> np.ndarray:
        """(N,) standard error of the velocity, m/yr."""
        return self._se(1)

    @property
    def amplitude_m(self) -> np.ndarray:
        """(N,) annual amplitude hypot(a_s, a_c), metres."""
        return np.hypot(self.params[:, 2], self.params[:, 3])

    @property
    def amplitude_se_m(self) -> np.ndarray:
        """(N,) first-order standard error of the amplitude, metres."""
        a_s, a_c = self.params[:, 2], self.params[:, 3]
        c = self.cov
        with np.errstate(invalid="ignore", divide="ignore"):
            var = (a_s**2 * c[:, 2, 2] + 2 * a_s * a_c * c[:, 2, 3]
                   + a_c**2 * c[:, 3, 3]) / (a_s**2 + a_c**2)
        return np.sqrt(var)

    @property
    def phase_deg(self) -> np.ndarray:
        """(N,) atan2(a_s, a_c) in [0, 360): phase lag of the annual maximum after 1 Jan."""
        return np.mod(np.degrees(np.arctan2(self.params[:, 2], self.params[:, 3])), 360.0)

    @property
    def phase_se_deg(self) -> np.ndarray:
        """(N,) first-order standard error of the phase, degrees."""
        a_s, a_c = self.params[:, 2], self.params[:, 3]
        c = self.cov
        with np.errstate(invalid="ignore", divide="ignore"):
            var = (a_c**2 * c[:, 2, 2] - 2 * a_s * a_c * c[:, 2, 3]
                   + a_s**2 * c[:, 3, 3]) / (a_s**2 + a_c**2) ** 2
        return np.degrees(np.sqrt(var))

    @property
    def peak_day_of_year(self) -> np.ndarray:
        """(N,) day of year of the annual maximum, in [1, 366.25) (1.0 = 1 Jan 00:00)."""
        return 1.0 + self.phase_deg / 360.0 * DAYS_PER_YEAR

    def model_m(self, dates: np.ndarray, rows: slice | np.ndarray = slice(None)) -> np.ndarray:
        """(n_rows, len(dates)) model displacement at ``dates`` (datetime64), metres;
        NaN for series without a model; the linear part only for 'linear' ones."""
        params = np.where(np.isnan(self.params[rows][:, 2:]), 0.0, self.params[rows][:, 2:])
        full = np.column_stack([self.params[rows][:, :2], params])
        return full @ _design(np.asarray(dates), self.reference_date).T

    def linear_part_m(self, dates: np.ndarray,
                      rows: slice | np.ndarray = slice(None)) -> np.ndarray:
        """(n_rows, len(dates)) offset + velocity · t at ``dates``, metres."""
        return self.params[rows][:, :2] @ _design(np.asarray(dates), self.reference_date)[:, :2].T


def _solve(normal: np.ndarray, rhs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Batched solve of (K, p, p) normal equations: (solution, inverse, well-posed)."""
    scale = np.sqrt(np.einsum("kii->ki", normal))
    with np.errstate(invalid="ignore", divide="ignore"):
        scaled = normal / scale[:, :, None] / scale[:, None, :]
    ok = np.isfinite(scaled).all(axis=(1, 2))
    # eigenvalues of the symmetric matrix: half the time of np.linalg.cond's SVD
    eigen = np.linalg.eigvalsh(scaled[ok])
    ok[ok] = eigen[:, 0] > eigen[:, -1] / _MAX_CONDITION
    inverse = np.full_like(normal, np.nan)
    if ok.any():
        # inverting the scaled matrix keeps the solve as accurate as its conditioning
        inverse[ok] = (np.linalg.inv(scaled[ok]) / scale[ok][:, :, None]
                       / scale[ok][:, None, :])
    solution = np.einsum("kij,kj->ki", inverse, rhs)
    return solution, inverse, ok


def _fit_chunk(design: np.ndarray, days: np.ndarray, values: np.ndarray, seasonal: bool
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
    want = (seasonal & (n >= _MIN_SEASONAL_EPOCHS) & (span_days >= DAYS_PER_YEAR))
    for p, rows, value in ((4, np.flatnonzero(want), 2), (2, None, 1)):
        if rows is None:  # linear: every series the full model did not take
            rows = np.flatnonzero((code == 0) & (n >= _MIN_LINEAR_EPOCHS))
        if not len(rows):
            continue
        solution, inv, ok = _solve(normal[rows][:, :p, :p], rhs[rows][:, :p])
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
    if len(dates) < _MIN_LINEAR_EPOCHS:
        raise InputError(f"{source}: {len(dates)} epoch(s); a velocity needs at least "
                         f"{_MIN_LINEAR_EPOCHS}, the annual term at least "
                         f"{_MIN_SEASONAL_EPOCHS} over a year")
    reference = dates[0]
    design = _design(dates, reference)
    days = _years(dates, reference) * DAYS_PER_YEAR
    n = len(values)
    code = np.zeros(n, dtype=np.int8)
    n_epochs = np.zeros(n, dtype=np.int64)
    params = np.full((n, 4), np.nan)
    cov = np.full((n, 4, 4), np.nan)
    rms = np.full(n, np.nan)
    # one BLAS thread: a multi-threaded matrix product may sum in another order, and the
    # results must not depend on the thread count
    with threadpool_limits(1, user_api="blas"):
        for rows in _row_chunks(n, len(dates)):
            code[rows], n_epochs[rows], params[rows], cov[rows], rms[rows] = _fit_chunk(
                design, days, values[rows], seasonal)
    labels = np.array([MODEL_NONE, MODEL_LINEAR, MODEL_SEASONAL])
    return SeriesFit(reference, labels[code], n_epochs, params, cov, rms)


def fit_series(series: DisplacementSeries, *, seasonal: bool = True) -> SeriesFit:
    """:func:`fit_displacement` of a :class:`~pcassoc.types.DisplacementSeries`."""
    return fit_displacement(series.dates, series.displacement_m, seasonal=seasonal,
                            source=series.source)


# --------------------------------------------------------------------------- temperature


@dataclass(frozen=True)
class TemperatureSeries:
    """Air temperature (or any driver) at dates, to correlate displacements with.

    Attributes
    ----------
    dates : (K,) datetime64[D]
        Strictly increasing.
    value : (K,) float64
        Finite values, in the file's unit (°C usually; correlations do not depend on it).
    source : str
        The file it came from.
    """

    dates: np.ndarray
    value: np.ndarray
    source: str = "temperature"

    def __post_init__(self) -> None:
        if len(self.dates) < 2 or len(self.value) != len(self.dates):
            raise InputError(f"{self.source}: expected at least 2 dated values (dates and "
                             f"values of one length), got {len(self.dates)} dates and "
                             f"{len(self.value)} values")
        if not (np.diff(self.dates) > np.timedelta64(0)).all():
            raise InputError(f"{self.source}: expected strictly increasing dates")
        if not np.isfinite(self.value).all():
            raise InputError(f"{self.source}: every value must be finite")

    def at(self, dates: np.ndarray) -> np.ndarray:
        """(T,) values linearly interpolated at ``dates`` (datetime64); NaN outside the
        dates of the series (never extrapolated)."""
        x = _years(np.asarray(dates), SEASON_EPOCH)
        xp = _years(self.dates, SEASON_EPOCH)
        return np.interp(x, xp, self.value, left=np.nan, right=np.nan)


def temperature_at_epochs(temperature: TemperatureSeries, dates: np.ndarray) -> np.ndarray:
    """(T,) ``temperature`` interpolated at the epochs ``dates`` (datetime64), NaN outside
    its dates; an :class:`InputError` when it covers none of them."""
    at = temperature.at(dates)
    if not np.isfinite(at).any():
        raise InputError(f"{temperature.source}: its dates ({temperature.dates[0]} … "
                         f"{temperature.dates[-1]}) cover none of the displacement "
                         f"epochs ({dates[0]} … {dates[-1]})")
    return at


def read_temperature_csv(path: str | os.PathLike[str]) -> TemperatureSeries:
    """Read a temperature series from a CSV with the header ``date,value``
    (:func:`pcassoc.io.date_values.read_date_values`; values in any unit, °C usually; at
    least 2)."""
    dates, values = read_date_values(path, "temperature", minimum=2)
    return TemperatureSeries(dates, values, str(Path(path)))


# --------------------------------------------------------------------------- correlation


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
    for rows in _row_chunks(len(x), len(y)):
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


def _detrended_correlation(fit: SeriesFit, dates: np.ndarray, values: np.ndarray,
                           temperature: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Correlation of (values − linear part of the fit) with ``temperature`` (T,)."""
    r = np.full(len(values), np.nan)
    n = np.zeros(len(values), dtype=np.int64)
    for rows in _row_chunks(len(values), len(dates)):
        detrended = values[rows] - fit.linear_part_m(dates, rows)
        r[rows], n[rows] = pearson_correlation(detrended, temperature)
    return r, n


# --------------------------------------------------------------------------- objects


@dataclass(frozen=True)
class ObjectDeformation:
    """Deformation of the linked objects, their surfaces and their scatterers.

    G groups, in order of object_id, each object's ``'all'`` row first and then one row
    per surface (by :class:`~pcassoc.constants.Surface` code); N scatterers in link order.

    Attributes
    ----------
    links : Links
        The links the result is of (their scatterers carry the series).
    dates : (T,) datetime64[D]
        Epochs.
    scatterer_fit : SeriesFit
        The model of each of the N scatterers' own series (linked or not).
    scatterer_correlation, scatterer_correlation_n : (N,) float64, (N,) int64
        Each scatterer's detrended series against the temperature, and the epochs used
        (NaN and 0 without a temperature).
    surface_group, object_group : (N,) int64
        Row of each scatterer's (object, surface) and (object, 'all') group; -1 for
        scatterers that are unlinked or have no finite epoch (not members).
    object_id : (G,) int64
        Object of each group (-1: ground and points on no building).
    surface : (G,) str
        'all', 'roof', 'facade', 'ground' or 'other'.
    n_scatterers : (G,) int64
        Members (linked scatterers with at least one finite epoch).
    n_fitted : (G,) int64
        Members whose own series has a model (they make the velocity statistics).
    member_velocity_m_per_yr, member_velocity_std_m_per_yr : (G,) float64
        Mean and standard deviation (ddof 1) of the members' fitted velocities, m/yr.
    member_velocity_se_m_per_yr : (G,) float64
        Standard error of that mean, std / sqrt(n_fitted), m/yr (NaN for n_fitted < 2).
    mean_series_m : (G, T) float64
        Per-epoch mean of the members' finite displacements, metres (NaN: no member).
    mean_count : (G, T) int64
        Members averaged at each epoch.
    mean_fit : SeriesFit
        The model of each group's mean series.
    correlation, correlation_n : (G,) float64, (G,) int64
        The detrended mean series against the temperature, and the epochs used.
    temperature : TemperatureSeries or None
    temperature_at_epochs : (T,) float64 or None
        The temperature interpolated at ``dates``.
    """

    links: Links
    dates: np.ndarray
    scatterer_fit: SeriesFit
    scatterer_correlation: np.ndarray
    scatterer_correlation_n: np.ndarray
    surface_group: np.ndarray
    object_group: np.ndarray
    object_id: np.ndarray
    surface: np.ndarray
    n_scatterers: np.ndarray
    n_fitted: np.ndarray
    member_velocity_m_per_yr: np.ndarray
    member_velocity_std_m_per_yr: np.ndarray
    member_velocity_se_m_per_yr: np.ndarray
    mean_series_m: np.ndarray
    mean_count: np.ndarray
    mean_fit: SeriesFit
    correlation: np.ndarray
    correlation_n: np.ndarray
    temperature: TemperatureSeries | None = None
    temperature_at_epochs: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.object_id)


def _groups(object_id: np.ndarray, surface: np.ndarray, member: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Group table (object_id (G,), surface code (G,), -1 for 'all') and each
    scatterer's surface and object group rows (-1 for non-members)."""
    code = surface.astype(np.int64)
    keys = np.unique(np.concatenate([
        np.column_stack([object_id[member], code[member]]),
        np.column_stack([object_id[member], np.full(int(member.sum()), -1)])]), axis=0)
    # np.unique sorts rows lexicographically: by object, 'all' (-1) first, then codes
    n_surface = len(Surface) + 1
    flat = keys[:, 0] * n_surface + keys[:, 1] + 1

    def rows(column: np.ndarray) -> np.ndarray:
        out = np.full(len(object_id), -1, dtype=np.int64)
        out[member] = np.searchsorted(flat, object_id[member] * n_surface + column[member] + 1)
        return out

    return keys[:, 0], keys[:, 1], rows(code), rows(np.full(len(code), -1))


def _group_sums(values: np.ndarray, group: np.ndarray, n_groups: int
                ) -> tuple[np.ndarray, np.ndarray]:
    """(G, T) sums of the finite values of each group's rows and their counts."""
    sums = np.zeros((n_groups, values.shape[1]))
    counts = np.zeros((n_groups, values.shape[1]), dtype=np.int64)
    for rows in _row_chunks(len(values), values.shape[1]):
        g = group[rows]
        keep = np.flatnonzero(g >= 0)
        if not len(keep):
            continue
        order = keep[np.argsort(g[keep], kind="stable")]
        block = values[rows][order]
        finite = np.isfinite(block)
        sorted_groups = g[order]
        starts = np.flatnonzero(np.r_[True, sorted_groups[1:] != sorted_groups[:-1]])
        targets = sorted_groups[starts]
        sums[targets] += np.add.reduceat(np.where(finite, block, 0.0), starts, axis=0)
        counts[targets] += np.add.reduceat(finite.astype(np.int64), starts, axis=0)
    return sums, counts


def _velocity_statistics(velocity: np.ndarray, group: np.ndarray, n_groups: int
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per group: n, mean, std (ddof 1) and standard error of the finite velocities."""
    use = (group >= 0) & np.isfinite(velocity)
    g, v = group[use], velocity[use]
    n = np.bincount(g, minlength=n_groups)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.bincount(g, weights=v, minlength=n_groups) / n
        # two passes: the deviations, not the raw squares, keep small spreads exact
        std = np.sqrt(np.bincount(g, weights=(v - mean[g]) ** 2, minlength=n_groups)
                      / (n - 1))
        std = np.where(n >= 2, std, np.nan)
        se = std / np.sqrt(n)
    return n.astype(np.int64), np.where(n > 0, mean, np.nan), std, se


def object_deformation(links: Links,
                       temperature: TemperatureSeries | str | os.PathLike[str] | None = None,
                       *, seasonal: bool = True) -> ObjectDeformation:
    """Fit every scatterer's series and each linked object's (and surface's) mean series.

    Parameters
    ----------
    links : Links
        Links whose ``scatterers.series`` is set.
    temperature : TemperatureSeries, path or None
        A temperature series (or a ``date,value`` CSV, :func:`read_temperature_csv`) to
        correlate the detrended series with.
    seasonal : bool
        False: linear models only.

    Returns
    -------
    ObjectDeformation

    Raises
    ------
    InputError
        When the scatterers have no series, there are fewer than 3 epochs, a linked
        surface code is unknown, or the temperature covers none of the epochs.
    """
    series = links.scatterers.series
    if series is None:
        raise InputError(f"{links.scatterers.source}: the scatterers have no displacement "
                         "series; deformation per object needs a product with time series "
                         "(DePSI, EGMS)")
    if isinstance(temperature, (str, os.PathLike)):
        temperature = read_temperature_csv(temperature)
    dates, values = series.dates, series.displacement_m
    scatterer_fit = fit_series(series, seasonal=seasonal)
    temperature_at = None
    r_ps = np.full(len(values), np.nan)
    n_ps = np.zeros(len(values), dtype=np.int64)
    if temperature is not None:
        temperature_at = temperature_at_epochs(temperature, dates)
        r_ps, n_ps = _detrended_correlation(scatterer_fit, dates, values, temperature_at)
    member = (np.asarray(links.status).astype(str) == "linked") & (scatterer_fit.n_epochs > 0)
    unknown = member & ~np.isin(links.surface, [int(s) for s in Surface])
    if unknown.any():
        row = int(np.flatnonzero(unknown)[0])
        raise InputError(f"Links.surface: unknown code {int(links.surface[row])} for "
                         f"scatterer {links.scatterers.ids[row]!r}")
    object_id, code, surface_group, object_group = _groups(
        np.asarray(links.object_id, dtype=np.int64), np.asarray(links.surface), member)
    n_groups = len(object_id)
    sums, counts = _group_sums(values, surface_group, n_groups)
    # the 'all' rows: the sums of their object's surface rows (each member is in one)
    is_surface = code >= 0
    owner = np.flatnonzero(~is_surface)[
        np.searchsorted(object_id[~is_surface], object_id[is_surface])]
    np.add.at(sums, owner, sums[is_surface])
    np.add.at(counts, owner, counts[is_surface])
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_series = np.where(counts > 0, sums / counts, np.nan)
    n_scatterers = np.bincount(surface_group[member], minlength=n_groups)
    n_scatterers += np.bincount(object_group[member], minlength=n_groups)
    velocity = scatterer_fit.velocity_m_per_yr
    stats = [np.where(code >= 0, a, b) for a, b in zip(
        _velocity_statistics(velocity, surface_group, n_groups),
        _velocity_statistics(velocity, object_group, n_groups))]
    mean_fit = fit_displacement(dates, mean_series, seasonal=seasonal,
                                source=f"{series.source}: object mean series")
    r = np.full(n_groups, np.nan)
    r_n = np.zeros(n_groups, dtype=np.int64)
    if temperature_at is not None:
        r, r_n = _detrended_correlation(mean_fit, dates, mean_series, temperature_at)
    # code -1 ('all') indexes the last label
    labels = np.array([s.label for s in Surface] + [SURFACE_ALL])
    logger.info("deformation of %d scatterers (%d linked members) in %d objects",
                len(values), int(member.sum()), int((code == -1).sum()))
    return ObjectDeformation(
        links, dates, scatterer_fit, r_ps, n_ps, surface_group, object_group, object_id,
        labels[code], n_scatterers.astype(np.int64), stats[0], stats[1], stats[2], stats[3],
        mean_series, counts, mean_fit, r, r_n, temperature, temperature_at)
