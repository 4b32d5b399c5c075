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

The annual term is decomposed the same way (the stated model: a 3-D annual oscillation,
north zero): the members' mean sine and cosine coefficients of each track, with their
errors as above, give the sine and cosine terms of up and of east, and from them the
amplitudes and peak days (:attr:`ObjectMotion.up_annual`, ``east_annual``).

Every row of one (object, surface) carries the same values; a refused row keeps only its
condition number and note.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import chi2 as chi2_distribution

from ..errors import InputError
from .decomposition import DEFAULT_MAX_CONDITION, decompose_groups
from .member_statistics import SURFACE_ALL, velocity_statistics
from .model import MODEL_NONE, MODEL_SEASONAL, SeriesFit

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
    up_annual, east_annual : SeriesFit
        The annual term of up and of east (G rows: ``amplitude_m``, ``amplitude_se_m``,
        ``peak_day_of_year``, …; model ``none`` where not decomposed).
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
    up_annual: SeriesFit | None = None
    east_annual: SeriesFit | None = None


def _to_sensor(result) -> np.ndarray:
    """(G, 3) unit mean of each group's members' vectors target → sensor (NaN: none)."""
    look = result.links.scatterers.look
    if look is None:
        return np.full((len(result), 3), np.nan)
    mean = np.column_stack([_per_group(result, -look[:, axis], velocity_statistics)[1]
                            for axis in range(3)])
    with np.errstate(invalid="ignore", divide="ignore"):
        return mean / np.linalg.norm(mean, axis=1, keepdims=True)


def _per_group(result, values: np.ndarray, reduce) -> list[np.ndarray]:
    """``reduce(values, group, G)`` over the surface groups for the surface rows and over
    the object groups for the 'all' rows."""
    surface_rows = result.surface != SURFACE_ALL
    return [np.where(surface_rows, a, b) for a, b in zip(
        reduce(values, result.surface_group, len(result)),
        reduce(values, result.object_group, len(result)))]


def _track_values(result, values: np.ndarray, own_se: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """(G,) each group's mean of its members' finite ``values`` (N,) and its standard
    error sqrt(max(s², mean own_se²) / n) (see the module doc)."""
    n, mean, std, _ = _per_group(result, values, velocity_statistics)
    own = np.where(np.isfinite(values), own_se ** 2, np.nan)
    _, mean_own, _, _ = _per_group(result, own, velocity_statistics)
    with np.errstate(invalid="ignore", divide="ignore"):
        variance = np.where(n >= 2, np.fmax(std ** 2, mean_own), mean_own) / n
    return mean, np.where(n >= 1, np.sqrt(variance), np.nan)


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
    fit = result.scatterer_fit
    # the rows of one (object, surface) are consecutive (groups are sorted so)
    pair = np.r_[True, (np.diff(result.object_id) != 0)
                 | (result.surface[1:] != result.surface[:-1])] if g else np.zeros(0, bool)
    pair_of_row = np.cumsum(pair) - 1
    n_pairs = int(pair.sum())

    def solve(values: np.ndarray, own_se: np.ndarray):
        """The decomposition of each pair's tracks' mean ``values`` and its count."""
        mean, se = _track_values(result, values, own_se)
        usable = np.isfinite(a).all(axis=1) & np.isfinite(mean) & np.isfinite(se) & (se > 0)
        rows = np.flatnonzero(usable)
        rows = rows[np.argsort(pair_of_row[rows], kind="stable")]
        count = np.bincount(pair_of_row[rows], minlength=n_pairs)
        found = decompose_groups(a[rows], mean[rows], se[rows], np.r_[0, np.cumsum(count)],
                                 north_sigma_m_per_yr=north_sigma_m_per_yr)
        refused = (count >= 2) & ~(found.condition <= max_condition)
        for array in (found.east_m_per_yr, found.up_m_per_yr, found.chi2):
            array[refused] = np.nan
        found.cov[refused] = np.nan
        found.north_sensitivity[refused] = np.nan
        return found, count, refused

    batch, count, refused = solve(fit.velocity_m_per_yr, fit.velocity_se_m_per_yr)
    # the annual term's sine and cosine coefficients, decomposed as the velocities are
    annual = [solve(fit.params[:, k], np.sqrt(fit.cov[:, k, k]))[0] for k in (2, 3)]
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
        batch.chi2[at], p_value[at], disagree.astype(object)[at], note[at],
        *(_annual(result, annual, axis, at) for axis in (1, 0)))


def _annual(result, annual, axis: int, at: np.ndarray) -> SeriesFit:
    """The annual term of the component ``axis`` (0 east, 1 up) of each row as a
    SeriesFit (its amplitude, phase and peak day as the fits' own; no offset, no
    velocity) from the decompositions of the sine and cosine coefficients."""
    sine, cosine = annual
    values = [sine.east_m_per_yr, sine.up_m_per_yr][axis], \
        [cosine.east_m_per_yr, cosine.up_m_per_yr][axis]
    params = np.full((len(at), 4), np.nan)
    cov = np.full((len(at), 4, 4), np.nan)
    params[:, 2], params[:, 3] = values[0][at], values[1][at]
    cov[:, 2, 2], cov[:, 3, 3] = sine.cov[at, axis, axis], cosine.cov[at, axis, axis]
    cov[:, 2, 3] = cov[:, 3, 2] = 0.0  # the members' sine and cosine: taken independent
    model = np.where(np.isfinite(params[:, 2:]).all(axis=1), MODEL_SEASONAL, MODEL_NONE)
    return SeriesFit(result.dates[0], model, np.zeros(len(at), np.int64), params, cov,
                     np.full(len(at), np.nan))
