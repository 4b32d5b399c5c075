"""Statistics of a group's members: the rows of the per-object tables
(:mod:`pcassoc.deformation.objects`) and their tracks (:mod:`.object_motion`)."""

from __future__ import annotations

import numpy as np

__all__ = ["SURFACE_ALL", "velocity_statistics"]

#: Surface label of the per-object rows (all surfaces of an object together).
SURFACE_ALL = "all"


def velocity_statistics(velocity: np.ndarray, group: np.ndarray, n_groups: int
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per group: n, mean, std (ddof 1) and standard error of the finite velocities."""
    use = (group >= 0) & np.isfinite(velocity)
    g, v = group[use], velocity[use]
    n = np.bincount(g, minlength=n_groups)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.bincount(g, weights=v, minlength=n_groups) / n
        # two passes: the deviations, not the raw squares, keep small spreads exact
        std = np.sqrt(np.bincount(g, weights=(v - mean[g]) ** 2, minlength=n_groups)
                      / (n - 1))
        std = np.where(n >= 2, std, np.nan)
        se = std / np.sqrt(n)
    return n.astype(np.int64), np.where(n > 0, mean, np.nan), std, se
