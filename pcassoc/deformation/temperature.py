"""Temperature (or any other driver) series to correlate displacements with."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io.date_values import read_date_values
from .model import SEASON_EPOCH, years

__all__ = ["TemperatureSeries", "read_temperature_csv", "temperature_at_epochs"]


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
        x = years(np.asarray(dates), SEASON_EPOCH)
        xp = years(self.dates, SEASON_EPOCH)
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
