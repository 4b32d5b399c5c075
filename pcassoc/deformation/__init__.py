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

With several tracks (the scatterers' ``track`` column, :mod:`pcassoc.io.ps_tracks`) the
groups are (object_id, surface, track): each track's line-of-sight statistics are its
own, and :mod:`.object_motion` combines the tracks of every (object, surface) into its up
and east velocities (:mod:`.decomposition`; north set to zero, its effect stated).

Modules
-------
- :mod:`.model` — the model: its constants, time axes, design matrix and :class:`SeriesFit`;
- :mod:`.chunks` — the row chunks that bound the memory of every (N, T) computation;
- :mod:`.fit` — the batched least-squares fit, :func:`fit_displacement`;
- :mod:`.temperature` — :class:`TemperatureSeries` and its reader;
- :mod:`.correlation` — :func:`pearson_correlation` and the detrended correlation;
- :mod:`.objects` — the per-object aggregation, :func:`object_deformation`;
- :mod:`.decomposition` — east and up from several lines of sight;
- :mod:`.object_motion` — that decomposition for every object and surface.
"""

from __future__ import annotations

import logging

from ..constants import Surface
from ..errors import InputError
from ..io.date_values import read_date_values
from ..types import DisplacementSeries, Links
from .correlation import pearson_correlation
from .fit import MIN_EPOCHS, fit_displacement, fit_series
from .model import DAYS_PER_YEAR, MODEL_LINEAR, MODEL_NONE, MODEL_SEASONAL, SEASON_EPOCH, SeriesFit
from .objects import SURFACE_ALL, ObjectDeformation, object_deformation
from .temperature import TemperatureSeries, read_temperature_csv, temperature_at_epochs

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

# the logger of :mod:`.objects` too: log lines keep the package's name
logger = logging.getLogger(__name__)
