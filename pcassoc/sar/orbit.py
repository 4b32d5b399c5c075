"""Satellite orbits from state vectors, interpolated as piecewise cubic Hermite splines.

State vectors carry positions *and* velocities; a cubic Hermite spline through both
(:class:`scipy.interpolate.CubicHermiteSpline`) matches them exactly at the nodes, is C¹,
and its derivatives give velocity and acceleration consistently — what the zero-Doppler
solvers need.  Times are float64 seconds from an explicit ``reference_time``
(``datetime64[ns]``, UTC); frames are ECEF (EPSG:4978), metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from ..errors import InputError

__all__ = ["Orbit"]


@dataclass(frozen=True)
class Orbit:
    """An orbit: K state vectors in ECEF.

    Attributes
    ----------
    reference_time : numpy.datetime64
        Epoch of ``time_s`` (UTC, ns precision).
    time_s : (K,) float64
        Strictly increasing times of the state vectors, seconds after ``reference_time``.
    position_m : (K, 3) float64
        ECEF positions, metres.
    velocity_m_s : (K, 3) float64
        ECEF velocities, metres per second.
    source : str
        Where the state vectors came from (file name), for error messages.
    """

    reference_time: np.datetime64
    time_s: np.ndarray
    position_m: np.ndarray
    velocity_m_s: np.ndarray
    source: str = ""
    _spline: CubicHermiteSpline = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        k = len(self.time_s)
        where = f"{self.source}: " if self.source else ""
        if k < 2:
            raise InputError(f"{where}an orbit needs at least 2 state vectors, got {k}")
        if self.position_m.shape != (k, 3) or self.velocity_m_s.shape != (k, 3):
            raise InputError(f"{where}state vectors: expected ({k}, 3) positions and velocities")
        if not (np.isfinite(self.position_m).all() and np.isfinite(self.velocity_m_s).all()):
            raise InputError(f"{where}state vectors contain NaN or infinity")
        if not np.all(np.diff(self.time_s) > 0):
            raise InputError(f"{where}state vector times must be strictly increasing")
        spline = CubicHermiteSpline(self.time_s, self.position_m, self.velocity_m_s, axis=0)
        object.__setattr__(self, "_spline", spline)

    @property
    def start_s(self) -> float:
        return float(self.time_s[0])

    @property
    def stop_s(self) -> float:
        return float(self.time_s[-1])

    def seconds(self, times: np.ndarray) -> np.ndarray:
        """Seconds after ``reference_time`` of ``datetime64`` times (any shape)."""
        delta = np.asarray(times, dtype="datetime64[ns]") - self.reference_time
        return delta.astype("timedelta64[ns]").astype(np.int64) * 1e-9

    def datetimes(self, time_s: np.ndarray) -> np.ndarray:
        """``datetime64[ns]`` of seconds after ``reference_time`` (any shape)."""
        ns = np.round(np.asarray(time_s, dtype=np.float64) * 1e9).astype(np.int64)
        return self.reference_time + ns.astype("timedelta64[ns]")

    def interpolate(
        self, time_s: np.ndarray, derivatives: int = 1
    ) -> tuple[np.ndarray, ...]:
        """Position, velocity (and acceleration when ``derivatives`` = 2) at ``time_s``.

        Parameters
        ----------
        time_s : (N,) float64
            Seconds after ``reference_time``; must lie within the state vectors' span.
        derivatives : {0, 1, 2}

        Returns
        -------
        tuple of (N, 3) float64
            Position (m), then velocity (m/s), then acceleration (m/s²), ECEF.

        Raises
        ------
        InputError
            For a time outside the orbit's span (naming the first such time).
        """
        t = np.atleast_1d(np.asarray(time_s, dtype=np.float64))
        outside = ~((t >= self.start_s) & (t <= self.stop_s)) | ~np.isfinite(t)
        if outside.any():
            bad = int(np.flatnonzero(outside)[0])
            raise InputError(
                f"{self.source + ': ' if self.source else ''}time {self.datetimes(t[bad])} "
                f"(point {bad}) lies outside the orbit's state vectors "
                f"{self.datetimes(self.start_s)} … {self.datetimes(self.stop_s)}"
            )
        return tuple(self._spline(t, nu) for nu in range(derivatives + 1))
