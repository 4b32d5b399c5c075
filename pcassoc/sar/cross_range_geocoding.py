"""3-D positions from (azimuth time, slant range, cross range): paper eqs. 7 and 13.

Range and zero Doppler put a scatterer on a circle around the orbit (radius r, in the plane
perpendicular to the velocity).  Its place on that circle is the look angle.  InSAR
gives it relative to a reference point R: c = r · θ_PR.  So the point is the one at the
reference height on the same circle, turned about the orbit by θ = c / r, upwards for
positive c.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .geocoding import rdr2geo
from .orbit import Orbit

__all__ = ["geocode_with_cross_range"]


def _rotate(vectors: np.ndarray, axes: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Rodrigues rotation of (N, 3) vectors about unit (N, 3) axes by (N,) angles (rad)."""
    cos, sin = np.cos(angles)[:, None], np.sin(angles)[:, None]
    dot = np.einsum("ij,ij->i", axes, vectors)[:, None]
    return vectors * cos + np.cross(axes, vectors) * sin + axes * dot * (1.0 - cos)


def geocode_with_cross_range(
    orbit: Orbit,
    azimuth_time_s: np.ndarray,
    slant_range_m: np.ndarray,
    cross_range_m: np.ndarray,
    reference_height_m: float | np.ndarray,
    look_side: str = "right",
) -> np.ndarray:
    """ECEF (N, 3) m of scatterers at cross range ``c`` from the reference height's look.

    Parameters
    ----------
    orbit : Orbit
    azimuth_time_s : (N,) float64
        Zero-Doppler times, seconds after ``orbit.reference_time`` (corrected).
    slant_range_m : (N,) float64
        One-way slant ranges (corrected), metres.
    cross_range_m : (N,) float64
        Cross range relative to the reference point, metres, positive upwards (a point
        above the reference height has c > 0).
    reference_height_m : float or (N,)
        Ellipsoidal height of the reference point, metres.
    look_side : {"right", "left"}

    Examples
    --------
    With c = 0 the point is the one at the reference height:

    >>> import numpy as np  # doctest: +SKIP
    >>> geocode_with_cross_range(orbit, t, r, np.zeros(len(t)), 0.0)  # doctest: +SKIP
    """
    t = np.atleast_1d(np.asarray(azimuth_time_s, dtype=np.float64))
    r = np.atleast_1d(np.asarray(slant_range_m, dtype=np.float64))
    c = np.atleast_1d(np.asarray(cross_range_m, dtype=np.float64))
    if not np.isfinite(c).all():
        raise InputError(f"cross range: row {int(np.flatnonzero(~np.isfinite(c))[0])} is NaN")
    at_reference = rdr2geo(orbit, t, r, reference_height_m, look_side)
    position, velocity = orbit.interpolate(t)
    axis = velocity / np.linalg.norm(velocity, axis=1)[:, None]
    los = at_reference - position
    # the turn that lifts the point: its sign follows from which way "up" lies
    up = at_reference / np.linalg.norm(at_reference, axis=1)[:, None]
    lift = np.sign(np.einsum("ij,ij->i", np.cross(axis, los), up))
    return position + _rotate(los, axis, lift * c / r)
