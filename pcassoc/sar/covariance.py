"""Radar precision (range, azimuth, cross range) to 3-D error ellipsoids.

The radar coordinates of a scatterer are slant range r (along the line of sight, away
from the sensor), azimuth a (along track) and cross range c (perpendicular to both, in the
zero-Doppler plane, positive upwards).  Their covariance ``Q_rac = diag(σ_r², σ_a², σ_c²)``
propagates as ``Q = J Q_rac Jᵀ`` with J = ∂(e, n, h)/∂(r, a, c), paper eq. 14.

Two ways to get J, which agree (tested):

- :func:`jacobian_from_geometry`: from the actual orbit and target — the unit line of
  sight, the along-track direction and their cross product, rotated to the local ENU
  frame.  Nothing depends on a sign convention.
- :func:`jacobian_from_angles`: Table I of the paper from heading α_h and incidence θ,
  for tables that carry only those angles (right-looking; a left-looking sensor mirrors
  the cross-track terms).
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..geodesy.ecef import ecef_to_geodetic
from ..geodesy.enu import enu_rotation
from .orbit import Orbit

__all__ = [
    "ellipsoid_axes",
    "jacobian_from_angles",
    "jacobian_from_geometry",
    "look_angles",
    "radar_covariance",
]


def jacobian_from_angles(heading_deg: np.ndarray, incidence_deg: np.ndarray,
                         look_side: str = "right") -> np.ndarray:
    """(N, 3, 3) J = ∂(e, n, h)/∂(r, a, c) from heading and incidence (paper Table I).

    Columns: the ENU directions of increasing range, azimuth and cross range.

    Examples
    --------
    >>> J = jacobian_from_angles(196.2, 24.2)[0]
    >>> J[:, 0].round(3).tolist()  # range: away from the sensor, west-north-west and down
    [-0.394, 0.114, -0.912]
    """
    if look_side not in ("right", "left"):
        raise InputError(f"look_side: expected 'right' or 'left', got {look_side!r}")
    alpha = np.radians(np.atleast_1d(np.asarray(heading_deg, dtype=np.float64)))
    theta = np.radians(np.atleast_1d(np.asarray(incidence_deg, dtype=np.float64)))
    alpha, theta = np.broadcast_arrays(alpha, theta)
    side = 1.0 if look_side == "right" else -1.0
    ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
    d_range = np.stack([side * ca * st, -side * sa * st, -ct], axis=-1)
    d_azimuth = np.stack([sa, ca, np.zeros_like(ca)], axis=-1)
    d_cross = np.stack([side * ca * ct, -side * sa * ct, st], axis=-1)
    return np.stack([d_range, d_azimuth, d_cross], axis=-1)


def look_angles(orbit: Orbit, azimuth_time_s: np.ndarray, xyz_ecef: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """Heading (deg, clockwise from north, of the along-track direction at the target)
    and incidence (deg, between the ellipsoid normal and the direction to the sensor)."""
    jac = jacobian_from_geometry(orbit, azimuth_time_s, xyz_ecef)
    along = jac[:, :, 1]
    heading = np.degrees(np.arctan2(along[:, 0], along[:, 1])) % 360.0
    incidence = np.degrees(np.arccos(np.clip(-jac[:, 2, 0], -1.0, 1.0)))
    return heading, incidence


def jacobian_from_geometry(orbit: Orbit, azimuth_time_s: np.ndarray,
                           xyz_ecef: np.ndarray) -> np.ndarray:
    """(N, 3, 3) J = ∂(e, n, h)/∂(r, a, c) at targets ``xyz_ecef`` seen at their
    zero-Doppler times ``azimuth_time_s`` (s after ``orbit.reference_time``).

    Range: the unit vector from the sensor to the target.  Azimuth: the orbit velocity
    made perpendicular to it.  Cross range: perpendicular to both, pointing up.
    """
    xyz = np.atleast_2d(np.asarray(xyz_ecef, dtype=np.float64))
    position, velocity = orbit.interpolate(np.atleast_1d(azimuth_time_s))
    los = xyz - position
    los /= np.linalg.norm(los, axis=1)[:, None]
    along = velocity - np.einsum("ij,ij->i", velocity, los)[:, None] * los
    along /= np.linalg.norm(along, axis=1)[:, None]
    cross = np.cross(los, along)
    lon, lat, _ = ecef_to_geodetic(xyz)
    rotation = enu_rotation(lon, lat)  # (N, 3, 3) ECEF -> ENU
    up = rotation[:, 2, :]
    cross *= np.sign(np.einsum("ij,ij->i", cross, up))[:, None]
    columns = np.stack([los, along, cross], axis=-1)  # ECEF, (N, 3, 3)
    return rotation @ columns


def radar_covariance(sigma_r_m: np.ndarray, sigma_a_m: np.ndarray, sigma_c_m: np.ndarray,
                     jacobian: np.ndarray) -> np.ndarray:
    """(N, 3, 3) covariance Q = J diag(σ_r², σ_a², σ_c²) Jᵀ in J's output frame, m².

    Raises
    ------
    InputError
        For a non-positive or non-finite sigma (naming the first bad row).
    """
    sigmas = np.column_stack(np.broadcast_arrays(
        *(np.atleast_1d(np.asarray(s, dtype=np.float64)) for s in (sigma_r_m, sigma_a_m, sigma_c_m))))
    bad = ~(np.isfinite(sigmas) & (sigmas > 0)).all(axis=1)
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise InputError(f"row {row}: radar sigmas must be finite and > 0 m, got {sigmas[row]}")
    scaled = jacobian * sigmas[:, None, :]
    return scaled @ np.swapaxes(scaled, 1, 2)


def ellipsoid_axes(covariance: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """1-sigma semi-axes (N, 3), largest first, and their unit directions (N, 3, 3) as
    columns, of (N, 3, 3) covariances."""
    values, vectors = np.linalg.eigh(np.atleast_3d(covariance).reshape(-1, 3, 3))
    order = np.argsort(-values, axis=1)
    values = np.take_along_axis(values, order, axis=1)
    vectors = np.take_along_axis(vectors, order[:, None, :], axis=2)
    return np.sqrt(np.maximum(values, 0.0)), vectors
