"""Satellite orbits from state vectors, interpolated by local Hermite polynomials.

State vectors carry positions *and* velocities.  Between two state vectors the orbit is
the Hermite polynomial that matches position and velocity at the nearest vectors: the two
around the interval (cubic) for state vectors up to 10 s apart, four (degree 7) for
sparser ones.  Its derivatives give velocity and acceleration consistently — what the
zero-Doppler solvers need.

Why the switch: measured on a real Sentinel-1 restituted orbit, the cubic's error grows as
≈ 2.5e-8 m/s⁴ · Δt⁴ — 0.25 mm at 10 s, but 4 mm at 20 s and ~0.3 m at 60 s (DORIS
precise orbits) — while leaving one vector out (a 20 s gap) the four-vector polynomial is
off by only 0.12 mm (an 8-point Lagrange polynomial of positions: 3.5 mm).  At short
spacing the higher degree buys nothing and amplifies the rounding of the annotated
positions (1 cm in ENVISAT headers, 4.6 s apart) into mm/s of velocity, which tilts the
zero-Doppler plane by decimetres at 850 km range.  scipy has no multi-point Hermite
interpolator, hence the few lines here.

**Separate velocities** (``velocities="separate"``).  Not every product's velocities are
the derivative of its positions: Sentinel-1 products processed with the downlink orbit
(``orbitSource`` Downlink) annotate velocities that differ from the positions' derivative
by a smooth few mm/s, and the processor put those velocities in the zero-Doppler equation.
An interpolation that ties velocity to position then tilts the zero-Doppler plane by
decimetres.  In that mode positions and velocities are each interpolated on their own, by
local Lagrange polynomials through :data:`LAGRANGE_NODES` vectors (the acceleration is the
velocity polynomial's derivative), so a point is radar-coded with the velocities the
processor used.

Times are float64 seconds from an explicit ``reference_time`` (``datetime64[ns]``, UTC);
frames are ECEF (EPSG:4978), metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError

__all__ = ["LAGRANGE_NODES", "ORBIT_VELOCITIES", "Orbit"]

#: State vectors per local Hermite polynomial (position and velocity at each) for sparse
#: orbits, and the spacing up to which two (a cubic) are used instead.
_HERMITE_NODES = 4
_CUBIC_MAX_SPACING_S = 10.0
#: State vectors of each local Lagrange polynomial (degree 7) of ``velocities="separate"``
#: (the number SNAP and s1-reader use for Sentinel-1 orbits).
LAGRANGE_NODES = 8
#: How velocities are interpolated: tied to the positions (``"hermite"``), or on their own
#: (``"separate"``: the velocities the processor used, see the module doc).
ORBIT_VELOCITIES = ("hermite", "separate")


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
    velocities : {"hermite", "separate"}
        Velocities tied to the positions (Hermite, the default) or interpolated on their
        own (see the module doc).
    """

    reference_time: np.datetime64
    time_s: np.ndarray
    position_m: np.ndarray
    velocity_m_s: np.ndarray
    source: str = ""
    velocities: str = "hermite"
    _coefficients: np.ndarray = field(init=False, repr=False, compare=False)
    _velocity_coefficients: np.ndarray | None = field(init=False, repr=False, compare=False)
    _scale_s: float = field(init=False, repr=False, compare=False)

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
        if self.velocities not in ORBIT_VELOCITIES:
            raise InputError(f"{where}orbit velocities: expected one of "
                             f"{', '.join(ORBIT_VELOCITIES)}, got {self.velocities!r}")
        scale = float(np.median(np.diff(self.time_s)))
        object.__setattr__(self, "_scale_s", scale)
        if self.velocities == "hermite":
            object.__setattr__(self, "_coefficients", self._fit_intervals(scale))
            object.__setattr__(self, "_velocity_coefficients", None)
        else:
            object.__setattr__(self, "_coefficients",
                               self._fit_lagrange(scale, self.position_m))
            object.__setattr__(self, "_velocity_coefficients",
                               self._fit_lagrange(scale, self.velocity_m_s))

    def _fit_lagrange(self, scale: float, values: np.ndarray) -> np.ndarray:
        """(K-1, n, 3) coefficients of each interval's polynomial in u = (t - t_i)/scale
        through the ``values`` (K, 3) of the n = min(:data:`LAGRANGE_NODES`, K) vectors
        centred on the interval (values only: the Lagrange polynomial)."""
        k = len(self.time_s)
        n = min(LAGRANGE_NODES, k)
        degrees = np.arange(n)
        coefficients = np.empty((k - 1, n, 3))
        for i in range(k - 1):
            first = min(max(i - (n // 2 - 1), 0), k - n)
            nodes = np.arange(first, first + n)
            u = (self.time_s[nodes] - self.time_s[i]) / scale
            coefficients[i] = np.linalg.solve(u[:, None] ** degrees, values[nodes])
        return coefficients

    def _fit_intervals(self, scale: float) -> np.ndarray:
        """(K-1, 2n, 3) coefficients of each interval's polynomial in u = (t - t_i)/scale."""
        k = len(self.time_s)
        n = min(2 if scale <= _CUBIC_MAX_SPACING_S else _HERMITE_NODES, k)
        degrees = np.arange(2 * n)
        coefficients = np.empty((k - 1, 2 * n, 3))
        for i in range(k - 1):
            first = min(max(i - (n // 2 - 1), 0), k - n)
            nodes = np.arange(first, first + n)
            u = (self.time_s[nodes] - self.time_s[i]) / scale
            value_rows = u[:, None] ** degrees
            slope_rows = np.where(degrees > 0, degrees * u[:, None] ** np.maximum(degrees - 1, 0), 0.0)
            design = np.vstack([value_rows, slope_rows / scale])
            target = np.vstack([self.position_m[nodes], self.velocity_m_s[nodes]])
            coefficients[i] = np.linalg.solve(design, target)
        return coefficients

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
        interval = np.clip(np.searchsorted(self.time_s, t, side="right") - 1, 0,
                           len(self.time_s) - 2)
        u = (t - self.time_s[interval]) / self._scale_s
        if self._velocity_coefficients is None:
            c = self._coefficients[interval]  # (N, 2n, 3)
            return tuple(self._derivative(c, u, nu) for nu in range(derivatives + 1))
        out = [self._derivative(self._coefficients[interval], u, 0)]
        velocity = self._velocity_coefficients[interval]
        out += [self._derivative(velocity, u, nu) for nu in range(derivatives)]
        return tuple(out)

    def _derivative(self, c: np.ndarray, u: np.ndarray, nu: int) -> np.ndarray:
        """(N, 3) the nu-th time derivative of sum_j c_j u^j (c (N, J, 3)), by Horner."""
        degree = c.shape[1] - 1
        value = np.zeros((len(u), 3))
        for j in range(degree, nu - 1, -1):
            factor = np.prod(np.arange(j - nu + 1, j + 1)) if nu else 1.0
            value = value * u[:, None] + factor * c[:, j, :]
        return value / self._scale_s**nu
