"""Up and east velocities per object and surface, from the tracks that see it.

The groups of an :class:`~pcassoc.deformation.objects.ObjectDeformation` are
(object, surface, track).  For each (object, surface) seen by two or more tracks, the
tracks' line-of-sight velocities are decomposed into east and up
(:mod:`pcassoc.deformation.decomposition`, north set to zero; docs/method.md section 5):

- a track's velocity is the mean of its members' fitted velocities; its standard error
  is sqrt(max(s², mean σ_i²) / n): the members' spread s (ddof 1: real differential
  motion within the object included), never below what the members' own least-squares
  errors σ_i give (a spread of two or three members is itself uncertain, and identical
  members would give none); a track with one member uses its own error;
- its line of sight is the mean of its members' unit vectors target → sensor;
- a geometry whose (east, up) design of unit lines of sight has a condition number
  above ``max_condition`` is refused for that row, with the number in ``note``;
- with three or more tracks the residual chi² tests whether the tracks agree: an
  upper-tail probability below ``1 - disagreement_probability`` (0.99 by default) sets
  ``tracks_disagree``.  Two tracks have no redundancy (two equations, two unknowns): their
  agreement cannot be tested, and the flag is left empty.

Every row of one (object, surface) carries the same values; a refused row keeps only its
condition number and note.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import chi2 as chi2_distribution

from ..errors import InputError
from .decomposition import DEFAULT_MAX_CONDITION, decompose_groups

__all__ = ["DEFAULT_DISAGREEMENT_PROBABILITY", "ObjectMotion", "object_motion"]

#: Confidence of the tracks' disagreement flag (chi² upper tail below 1 - this).
DEFAULT_DISAGREEMENT_PROBABILITY = 0.99


@dataclass(frozen=True)
class ObjectMotion:
    """East and up per group row of an ObjectDeformation (G rows; NaN where none).

    Attributes
    ----------
    n_tracks : (G,) int64
        Tracks that see the row's (object, surface) with at least one fitted member.
    east_m_per_yr, up_m_per_yr : (G,) float64
        Velocities, metres per year, north taken as zero.
    east_se_m_per_yr, up_se_m_per_yr : (G,) float64
        Their standard errors.
    condition : (G,) float64
        Condition number of the (east, up) design of the unit lines of sight.
    north_sensitivity : (G, 2) float64
        Shift of (east, up) per 1 m/yr of north velocity.
    chi2, p_value : (G,) float64
        Residual chi² of the tracks and its upper-tail probability (three or more tracks).
    tracks_disagree : (G,) object
        ``"yes"``, ``"no"``, or ``""`` where it cannot be tested.
    note : (G,) object
        Why a row has no decomposition (``""`` where it has one).
    """

    n_tracks: np.ndarray
    east_m_per_yr: np.ndarray
    up_m_per_yr: np.ndarray
    east_se_m_per_yr: np.ndarray
    up_se_m_per_yr: np.ndarray
    condition: np.ndarray
    north_sensitivity: np.ndarray
    chi2: np.ndarray
    p_value: np.ndarray
    tracks_disagree: np.ndarray
    note: np.ndarray


def _to_sensor(result) -> np.ndarray:
    """(G, 3) unit mean of each group's members' vectors target → sensor (NaN: none)."""
    look = result.links.scatterers.look
    out = np.full((len(result), 3), np.nan)
    if look is None:
        return out
    for group in (result.surface_group, result.object_group):
        member = group >= 0
        for axis in range(3):
            total = np.bincount(group[member], weights=-look[member, axis],
                                minlength=len(result))
            used = np.bincount(group[member], minlength=len(result)) > 0
            out[used, axis] = total[used]
    with np.errstate(invalid="ignore", divide="ignore"):
        return out / np.linalg.norm(out, axis=1, keepdims=True)


def _track_se(result) -> np.ndarray:
    """(G,) standard error of each group's track velocity (see the module doc)."""
    own = result.scatterer_fit.velocity_se_m_per_yr
    mean_own = np.full(len(result), np.nan)
    for group in (result.surface_group, result.object_group):
        member = (group >= 0) & np.isfinite(own)
        n = np.bincount(group[member], minlength=len(result))
        total = np.bincount(group[member], weights=own[member] ** 2, minlength=len(result))
        with np.errstate(invalid="ignore", divide="ignore"):
            mean_own = np.where(n > 0, total / n, mean_own)
    spread = result.member_velocity_std_m_per_yr ** 2
    n = result.n_fitted
    with np.errstate(invalid="ignore", divide="ignore"):
        variance = np.where(n >= 2, np.fmax(spread, mean_own), mean_own) / n
    return np.where(n >= 1, np.sqrt(variance), np.nan)


def object_motion(result, *, north_sigma_m_per_yr: float = 0.0,
                  max_condition: float = DEFAULT_MAX_CONDITION,
                  disagreement_probability: float = DEFAULT_DISAGREEMENT_PROBABILITY
                  ) -> ObjectMotion:
    """East and up of every (object, surface) of ``result`` (an
    :class:`~pcassoc.deformation.objects.ObjectDeformation`) seen by two or more tracks;
    see the module doc."""
    if not 0 < disagreement_probability < 1:
        raise InputError(f"disagreement_probability: expected a value in (0, 1), got "
                         f"{disagreement_probability}")
    g = len(result)
    a = _to_sensor(result)
    v = result.member_velocity_m_per_yr
    se = _track_se(result)
    usable = np.isfinite(a).all(axis=1) & np.isfinite(v) & np.isfinite(se) & (se > 0)
    # the rows of one (object, surface) are consecutive (groups are sorted so)
    pair = np.r_[True, (np.diff(result.object_id) != 0)
                 | (result.surface[1:] != result.surface[:-1])] if g else np.zeros(0, bool)
    pair_of_row = np.cumsum(pair) - 1
    rows = np.flatnonzero(usable)
    rows = rows[np.argsort(pair_of_row[rows], kind="stable")]
    n_pairs = int(pair.sum())
    count = np.bincount(pair_of_row[rows], minlength=n_pairs)
    starts = np.r_[0, np.cumsum(count)]
    batch = decompose_groups(a[rows], v[rows], se[rows], starts,
                             north_sigma_m_per_yr=north_sigma_m_per_yr)
    refused = (count >= 2) & ~(batch.condition <= max_condition)
    for array in (batch.east_m_per_yr, batch.up_m_per_yr, batch.chi2):
        array[refused] = np.nan
    batch.cov[refused] = np.nan
    batch.north_sensitivity[refused] = np.nan
    with np.errstate(invalid="ignore"):
        p_value = np.where(batch.dof > 0, chi2_distribution.sf(batch.chi2, batch.dof), np.nan)
    disagree = np.where(~np.isfinite(p_value), "",
                        np.where(p_value < 1 - disagreement_probability, "yes", "no"))
    note = np.full(n_pairs, "", dtype=object)
    note[count == 1] = "one track"
    note[count == 0] = "no track with a fitted velocity and line of sight"
    if result.links.scatterers.look is None:
        note[:] = "no line of sight"
    for k in np.flatnonzero(refused):
        note[k] = (f"lines of sight too alike (condition number {batch.condition[k]:.1f} > "
                   f"{max_condition:g})")
    at = pair_of_row
    return ObjectMotion(
        count[at].astype(np.int64), batch.east_m_per_yr[at], batch.up_m_per_yr[at],
        np.sqrt(batch.cov[at, 0, 0]), np.sqrt(batch.cov[at, 1, 1]),
        np.where(count >= 2, batch.condition, np.nan)[at], batch.north_sensitivity[at],
        batch.chi2[at], p_value[at], disagree.astype(object)[at], note[at])
