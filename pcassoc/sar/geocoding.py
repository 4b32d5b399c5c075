"""Range-Doppler geocoding on WGS84, zero Doppler: pure array maths, vectorised.

``rdr2geo`` finds the ECEF point X at a given azimuth time t, one-way slant range r and
ellipsoidal height h:

    |X − S(t)| = r,   (X − S(t)) · V(t) = 0,   height(X) = h,

with S, V the interpolated orbit.  Newton's method on the first two conditions and the
"inflated ellipsoid" x²/(a+h)² + y²/(a+h)² + z²/(b+h)² = 1 (analytic 3 × 3 Jacobian, one
``numpy.linalg.solve`` for all points) converges in a few steps; an outer loop then corrects
the inflated-ellipsoid height to the exact geodetic height (pyproj) to below 0.1 mm.

``geo2rdr`` finds, for X, the time where (X − S(t)) · V(t) = 0 by Newton's method on t
(derivative −|V|² + (X − S) · A), started from the nearest state vector, and r = |X − S|.

A point that does not converge raises :class:`~pcassoc.errors.ConvergenceError` naming it.
"""

from __future__ import annotations

import numpy as np

from ..errors import ConvergenceError, InputError
from ..geodesy.ecef import WGS84_A_M, WGS84_B_M, ecef_to_geodetic
from .orbit import Orbit

__all__ = ["geo2rdr", "rdr2geo"]

_LOOK_SIGN = {"right": 1.0, "left": -1.0}
_NEAREST_CHUNK = 2048


def _initial_guess(position: np.ndarray, velocity: np.ndarray, slant_range_m: np.ndarray,
                   height_m: np.ndarray, look_side: str) -> np.ndarray:
    """A point at the right range, perpendicular to the velocity, on a local sphere."""
    radius_s = np.linalg.norm(position, axis=1)
    up = position / radius_s[:, None]
    speed = np.linalg.norm(velocity, axis=1)
    forward = velocity / speed[:, None]
    # geocentric latitude of the sub-satellite point -> local Earth radius
    sin_lat = up[:, 2]
    cos_lat = np.sqrt(1.0 - sin_lat**2)
    earth = WGS84_A_M * WGS84_B_M / np.sqrt((WGS84_B_M * cos_lat) ** 2 + (WGS84_A_M * sin_lat) ** 2)
    target_radius = earth + height_m
    cos_look = (radius_s**2 + slant_range_m**2 - target_radius**2) / (2 * radius_s * slant_range_m)
    cos_look = np.clip(cos_look, -1.0, 1.0)
    down = -(up - np.einsum("ij,ij->i", up, forward)[:, None] * forward)
    down /= np.linalg.norm(down, axis=1)[:, None]
    side = np.cross(velocity, position)
    side /= np.linalg.norm(side, axis=1)[:, None]
    side *= _LOOK_SIGN[look_side]
    look = cos_look[:, None] * down + np.sqrt(1.0 - cos_look**2)[:, None] * side
    return position + slant_range_m[:, None] * look


def rdr2geo(
    orbit: Orbit,
    azimuth_time_s: np.ndarray,
    slant_range_m: np.ndarray,
    height_m: np.ndarray,
    look_side: str = "right",
    *,
    tolerance_m: float = 1e-5,
    max_iterations: int = 30,
) -> np.ndarray:
    """ECEF points (N, 3), metres, seen at (azimuth time, slant range) on a height.

    Parameters
    ----------
    orbit : Orbit
    azimuth_time_s : (N,) float64
        Zero-Doppler azimuth times, seconds after ``orbit.reference_time``.
    slant_range_m : (N,) float64
        One-way slant ranges, metres.
    height_m : (N,) float64 or scalar
        Ellipsoidal (WGS84) heights of the targets, metres.
    look_side : {"right", "left"}
    tolerance_m : float
        Convergence on the position, metres.
    max_iterations : int

    Raises
    ------
    ConvergenceError
        Naming the first point that did not converge (e.g. a range too short to reach the
        given height).
    InputError
        For NaN inputs or times outside the orbit.
    """
    if look_side not in _LOOK_SIGN:
        raise InputError(f"look_side: expected 'right' or 'left', got {look_side!r}")
    t, r, h = np.broadcast_arrays(np.atleast_1d(np.asarray(azimuth_time_s, dtype=np.float64)),
                                  np.atleast_1d(np.asarray(slant_range_m, dtype=np.float64)),
                                  np.atleast_1d(np.asarray(height_m, dtype=np.float64)))
    bad = ~(np.isfinite(t) & np.isfinite(r) & np.isfinite(h))
    if bad.any():
        raise InputError(f"rdr2geo: point {int(np.flatnonzero(bad)[0])} has a NaN time, range "
                         "or height")
    position, velocity = orbit.interpolate(t)
    x = _initial_guess(position, velocity, r, h, look_side)
    target_h = h.copy()
    for _outer in range(5):
        a2 = (WGS84_A_M + target_h) ** 2
        b2 = (WGS84_B_M + target_h) ** 2
        converged = np.zeros(len(t), dtype=bool)
        for _ in range(max_iterations):
            d = x - position
            residual = np.column_stack([
                np.einsum("ij,ij->i", d, d) - r**2,
                np.einsum("ij,ij->i", d, velocity),
                (x[:, 0] ** 2 + x[:, 1] ** 2) / a2 + x[:, 2] ** 2 / b2 - 1.0,
            ])
            jacobian = np.stack([
                2.0 * d,
                velocity,
                np.column_stack([2 * x[:, 0] / a2, 2 * x[:, 1] / a2, 2 * x[:, 2] / b2]),
            ], axis=1)
            step = np.linalg.solve(jacobian, -residual[:, :, None])[:, :, 0]
            x = x + step
            converged = np.linalg.norm(step, axis=1) < tolerance_m
            if converged.all():
                break
        _, _, actual_h = ecef_to_geodetic(x)
        miss = h - actual_h
        geometric = np.abs(np.linalg.norm(x - position, axis=1) - r) < 1e-3
        if not (converged.all() and geometric.all()):
            failed = int(np.flatnonzero(~(converged & geometric))[0])
            raise ConvergenceError(
                f"rdr2geo: point {failed} (azimuth time {orbit.datetimes(t[failed])}, slant "
                f"range {r[failed]:.3f} m, height {h[failed]:.3f} m) did not converge"
            )
        if np.abs(miss).max() < 1e-4:
            return x
        target_h = target_h + miss
    failed = int(np.argmax(np.abs(miss)))
    raise ConvergenceError(f"rdr2geo: point {failed}: height did not converge ({miss[failed]} m)")


def _nearest_node(orbit: Orbit, xyz: np.ndarray) -> np.ndarray:
    """Time of the state vector closest to each point (start for Newton)."""
    start = np.empty(len(xyz))
    for lo in range(0, len(xyz), _NEAREST_CHUNK):
        chunk = xyz[lo:lo + _NEAREST_CHUNK]
        d2 = ((chunk[:, None, :] - orbit.position_m[None, :, :]) ** 2).sum(axis=2)
        start[lo:lo + _NEAREST_CHUNK] = orbit.time_s[np.argmin(d2, axis=1)]
    return start


def geo2rdr(
    orbit: Orbit,
    xyz_ecef: np.ndarray,
    *,
    tolerance_s: float = 1e-10,
    max_iterations: int = 50,
) -> tuple[np.ndarray, np.ndarray]:
    """Zero-Doppler azimuth time (s after ``orbit.reference_time``) and one-way slant range
    (m) of (N, 3) ECEF points.

    Raises
    ------
    ConvergenceError
        Naming the first point whose zero-Doppler time was not found within the orbit.
    InputError
        For NaN coordinates.
    """
    xyz = np.atleast_2d(np.asarray(xyz_ecef, dtype=np.float64))
    if xyz.shape[1] != 3:
        raise InputError(f"geo2rdr: expected (N, 3) ECEF coordinates, got {xyz.shape}")
    bad = ~np.isfinite(xyz).all(axis=1)
    if bad.any():
        raise InputError(f"geo2rdr: point {int(np.flatnonzero(bad)[0])} has a NaN coordinate")
    t = _nearest_node(orbit, xyz)
    done = np.zeros(len(xyz), dtype=bool)
    for _ in range(max_iterations):
        position, velocity, acceleration = orbit.interpolate(t, derivatives=2)
        d = xyz - position
        f = np.einsum("ij,ij->i", d, velocity)
        df = -np.einsum("ij,ij->i", velocity, velocity) + np.einsum("ij,ij->i", d, acceleration)
        step = -f / df
        t_new = np.clip(t + step, orbit.start_s, orbit.stop_s)
        done = np.abs(t_new - t) < tolerance_s
        t = t_new
        if done.all():
            break
    position, velocity = orbit.interpolate(t)
    # along-track distance still left to zero Doppler: non-zero at a clipped orbit end
    # means the true zero-Doppler time lies outside the orbit
    along_track_m = np.abs(np.einsum("ij,ij->i", xyz - position, velocity)) / np.linalg.norm(
        velocity, axis=1)
    at_edge = (t <= orbit.start_s) | (t >= orbit.stop_s)
    failed = (~done & ~at_edge) | (along_track_m > 1e-4)
    if failed.any():
        i = int(np.flatnonzero(failed)[0])
        reason = "its zero-Doppler time lies outside the orbit" if at_edge[i] else "no convergence"
        raise ConvergenceError(f"geo2rdr: point {i} ({xyz[i].round(3).tolist()} m ECEF): {reason}")
    return t, np.linalg.norm(xyz - position, axis=1)
