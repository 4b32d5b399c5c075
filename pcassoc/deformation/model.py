"""The linear + annual displacement model: its constants, time axes and fitted parameters.

See :mod:`pcassoc.deformation` for the model and the meaning of every parameter.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["DAYS_PER_YEAR", "MODEL_LINEAR", "MODEL_NONE", "MODEL_SEASONAL", "PARAMS",
           "SEASON_EPOCH", "SeriesFit", "design", "years"]

#: Length of the year of the model, days (Julian year).
DAYS_PER_YEAR = 365.25
#: τ = 0 of the annual term: phases and peak days are counted from 1 January.
SEASON_EPOCH = np.datetime64("2000-01-01", "D")
#: Values of :attr:`SeriesFit.model`.
MODEL_SEASONAL, MODEL_LINEAR, MODEL_NONE = "linear+seasonal", "linear", "none"

#: Parameter order of :attr:`SeriesFit.params`.
PARAMS = ("offset_m", "velocity_m_per_yr", "sin_m", "cos_m")


def years(dates: np.ndarray, since: np.datetime64) -> np.ndarray:
    """(T,) float64 years of :data:`DAYS_PER_YEAR` days from ``since`` to ``dates``."""
    seconds = (np.asarray(dates, dtype="datetime64[s]") - since).astype(np.float64)
    return seconds / (86400.0 * DAYS_PER_YEAR)


def design(dates: np.ndarray, reference_date: np.datetime64) -> np.ndarray:
    """(T, 4) design matrix: 1, t (years since the reference), sin 2πτ, cos 2πτ."""
    angle = 2.0 * np.pi * years(dates, SEASON_EPOCH)
    return np.column_stack([np.ones(len(dates)), years(dates, reference_date),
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
        return full @ design(np.asarray(dates), self.reference_date).T

    def linear_part_m(self, dates: np.ndarray,
                      rows: slice | np.ndarray = slice(None)) -> np.ndarray:
        """(n_rows, len(dates)) offset + velocity · t at ``dates``, metres."""
        return self.params[rows][:, :2] @ design(np.asarray(dates), self.reference_date)[:, :2].T

