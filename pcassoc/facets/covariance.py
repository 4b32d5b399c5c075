"""Per-point covariances of facet members.

Anisotropic (default): a point on a fitted plane is known across the plane to the fit
residual, and within the plane only to the sampling: a point stands for a patch of about
``spacing`` × ``spacing``, whose position variance is spacing²/12 per axis (uniform
distribution), on top of the LiDAR point precision.  Isotropic: sigma² I, the paper's
choice (sigma = 0.1 m).
"""

from __future__ import annotations

import numpy as np

__all__ = ["MIN_SIGMA_M", "distinct_values", "isotropic_covariance", "plane_covariance",
           "scanned_member_covariance"]

#: Floor on any 1-sigma axis, metres: keeps every covariance positive definite.
MIN_SIGMA_M = 0.01


def plane_covariance(
    basis: np.ndarray, sigma_u_m: float, sigma_v_m: float, sigma_n_m: float
) -> np.ndarray:
    """(3, 3) covariance with 1-sigma ``sigma_u_m``, ``sigma_v_m`` along the in-plane axes
    and ``sigma_n_m`` along the normal.

    Parameters
    ----------
    basis : (3, 3) float64
        Rows u, v, n: orthonormal in-plane axes and the unit normal.
    """
    sigmas = np.maximum([sigma_u_m, sigma_v_m, sigma_n_m], MIN_SIGMA_M)
    return basis.T @ np.diag(sigmas**2) @ basis


def isotropic_covariance(sigma_m: np.ndarray) -> np.ndarray:
    """(N, 3, 3) covariances sigma² I for (N,) sigmas in metres."""
    sigma = np.maximum(np.asarray(sigma_m, dtype=np.float64), MIN_SIGMA_M)
    return sigma[:, None, None] ** 2 * np.eye(3)[None, :, :]


def distinct_values(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct (U,) of (N,) ``values``, sorted, and (N,) int64 which one each is
    (``np.unique(values, return_inverse=True)``; no sort when they are all equal)."""
    if len(values) and values.min() == values.max():
        return values[:1], np.zeros(len(values), dtype=np.int64)
    return np.unique(values, return_inverse=True)


def scanned_member_covariance(
    basis: np.ndarray, rmse_m: float, spacing_m: float, sigma_m: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The anisotropic covariances of N scanned members of one facet: (U, 3, 3) m², one
    per distinct value below, and (N,) int64 which one is each member's.

    Across the plane: the fit RMSE.  In the plane: spacing²/12 plus each point's own
    LiDAR variance ``sigma_m``² (N,).  As distinct matrices, not (N, 3, 3): the facet
    table writes them to its members in one pass.
    """
    in_plane, which = distinct_values(np.sqrt(spacing_m**2 / 12.0 + np.asarray(sigma_m) ** 2))
    matrices = np.empty((len(in_plane), 3, 3))
    for k, sigma in enumerate(in_plane):
        matrices[k] = plane_covariance(basis, sigma, sigma, rmse_m)
    return matrices, which
