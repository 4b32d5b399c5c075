"""Displacement time series of scatterers: :class:`DisplacementSeries`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .validation import check_shape

__all__ = ["DisplacementSeries"]


@dataclass(frozen=True)
class DisplacementSeries:
    """Line-of-sight displacement time series of N scatterers at T epochs.

    Attributes
    ----------
    dates : (T,) datetime64[D]
        Acquisition dates, strictly increasing.
    displacement_m : (N, T) float64
        Displacement along the line of sight at each epoch, metres, relative to the
        product's reference epoch; positive towards the sensor (the PSI convention of
        DePSI and EGMS); NaN where the product has no value.
    source : str
        What the series came from (file and columns), for messages and outputs.
    """

    dates: np.ndarray
    displacement_m: np.ndarray
    source: str = "series"

    def __post_init__(self) -> None:
        if self.dates.ndim != 1 or not np.issubdtype(self.dates.dtype, np.datetime64):
            raise InputError(f"{self.source}: DisplacementSeries.dates: expected (T,) "
                             f"datetime64, got {self.dates.dtype} of shape {self.dates.shape}")
        if len(self.dates) > 1 and not (np.diff(self.dates) > np.timedelta64(0)).all():
            raise InputError(f"{self.source}: DisplacementSeries.dates: expected strictly "
                             "increasing dates")
        check_shape("DisplacementSeries.displacement_m", self.displacement_m,
                     (None, len(self.dates)))

    def __len__(self) -> int:
        return len(self.displacement_m)

    def subset(self, rows: np.ndarray) -> "DisplacementSeries":
        """The series of ``rows`` (indices or a boolean mask), in that order."""
        return DisplacementSeries(self.dates, self.displacement_m[rows], self.source)
