"""Up and east velocities of one object from its line-of-sight velocities on several tracks.

Each track t sees the object's velocity ``v = (east, north, up)`` along its own line of
sight: ``los_t = a_t · v``, with ``a_t`` the unit vector target → sensor in local (east,
north, up) axes (+ towards the sensor, the convention of the deformation tables).  From
two or more tracks whose lines of sight differ, weighted least squares gives east and up.

North is nearly unobservable (docs/method.md section 5): near-polar orbits look almost
east or west, so ``a_t``'s north component is small (|a_n| ≈ 0.1 for Sentinel-1) and the same sign on ascending and
descending tracks.  It is set to zero.  Its effect is stated, not hidden: a north velocity
``n`` shifts the estimate by ``n · sensitivity`` (:attr:`Decomposition.north_sensitivity`),
and a prior ``north_sigma_m_per_yr`` on it (the north motion the user allows) enters the
covariance as ``σ_n² g gᵀ`` (Wright, Parsons & Lu 2004 decompose the same way, north
dropped for the same reason).

Tracks have different dates.  What is combined here are each track's fitted velocities
with their standard errors (``pcassoc.deformation``'s per-object fits, each on its own
epochs), so no series is interpolated onto another track's dates; the model assumes the
motion is linear over the union of the tracks' time spans.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError

__all__ = ["DEFAULT_MAX_CONDITION", "Decomposition", "GroupDecompositions",
           "decompose_groups", "decompose_velocity"]

#: Largest condition number of the lines of sight's (east, up) design accepted (the
#: geometry alone, unweighted: unequal precisions are the weights' business): beyond it the two
#: lines of sight are too alike for east and up to be told apart.
DEFAULT_MAX_CONDITION = 10.0


@dataclass(frozen=True)
class Decomposition:
    """East and up of one object.

    Attributes
    ----------
    east_m_per_yr, up_m_per_yr : float
        The velocities, metres per year (north taken as zero).
    cov : (2, 2) float64
        Their covariance (east, up), (m/yr)², including the north prior's term.
    condition : float
        Condition number of the (east, up) design of the unit lines of sight.
    north_sensitivity : (2,) float64
        Shift of (east, up) per 1 m/yr of north velocity, which the model leaves out.
    chi2 : float
        Weighted sum of squared residuals (NaN with as many tracks as unknowns).
    dof : int
        Degrees of freedom of ``chi2``: tracks − 2.
    """

    east_m_per_yr: float
    up_m_per_yr: float
    cov: np.ndarray
    condition: float
    north_sensitivity: np.ndarray
    chi2: float
    dof: int

    @property
    def east_se_m_per_yr(self) -> float:
        return float(np.sqrt(self.cov[0, 0]))

    @property
    def up_se_m_per_yr(self) -> float:
        return float(np.sqrt(self.cov[1, 1]))


def decompose_velocity(to_sensor: np.ndarray, los_m_per_yr: np.ndarray, se_m_per_yr: np.ndarray,
                       *, north_sigma_m_per_yr: float = 0.0,
                       max_condition: float = DEFAULT_MAX_CONDITION) -> Decomposition:
    """East and up from ``T`` >= 2 tracks' line-of-sight velocities.

    Parameters
    ----------
    to_sensor : (T, 3)
        Unit vectors target → sensor, local (east, north, up), one per track.
    los_m_per_yr, se_m_per_yr : (T,)
        Each track's line-of-sight velocity (+ towards the sensor) and its standard error,
        m/yr.
    north_sigma_m_per_yr : float
        1-sigma of the north velocity allowed for (0: none), m/yr.
    max_condition : float
        Refuse designs with a larger condition number (:data:`DEFAULT_MAX_CONDITION`).

    Raises
    ------
    InputError
        Fewer than two tracks, bad shapes or values, or lines of sight too alike (the
        message gives the condition number).

    Examples
    --------
    Sentinel-1-like ascending and descending lines of sight (incidence 39°, headings
    350° and 190°), a building going down 3 mm/yr and east 1 mm/yr:

    >>> import numpy as np
    >>> a = np.array([[-0.620, -0.109, 0.777], [0.620, -0.109, 0.777]])
    >>> truth = np.array([0.001, 0.0, -0.003])
    >>> d = decompose_velocity(a, a @ truth, np.array([0.0005, 0.0005]))
    >>> round(d.east_m_per_yr, 6), round(d.up_m_per_yr, 6), d.dof
    (0.001, -0.003, 0)
    """
    a = np.asarray(to_sensor, dtype=np.float64)
    v = np.asarray(los_m_per_yr, dtype=np.float64)
    se = np.asarray(se_m_per_yr, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 3 or v.shape != (len(a),) or se.shape != (len(a),):
        raise InputError(f"decomposition: expected (T, 3) lines of sight and (T,) velocities "
                         f"and errors, got {a.shape}, {v.shape}, {se.shape}")
    if len(a) < 2:
        raise InputError(f"decomposition: one track ({len(a)}) sees only its line of sight; "
                         "east and up need at least two tracks")
    if not (np.isfinite(a).all() and np.isfinite(v).all() and np.isfinite(se).all()
            and (se > 0).all()):
        raise InputError("decomposition: expected finite lines of sight and velocities and "
                         "standard errors > 0")
    if not (np.isfinite(north_sigma_m_per_yr) and north_sigma_m_per_yr >= 0):
        raise InputError(f"north_sigma_m_per_yr: expected a value >= 0, got "
                         f"{north_sigma_m_per_yr}")
    batch = decompose_groups(a, v, se, np.array([0, len(a)]),
                             north_sigma_m_per_yr=north_sigma_m_per_yr)
    condition = float(batch.condition[0])
    if not condition <= max_condition:
        raise InputError(f"decomposition: the tracks' lines of sight are too alike to tell "
                         f"east from up (condition number {condition:.1f}, more than "
                         f"{max_condition:g})")
    return Decomposition(float(batch.east_m_per_yr[0]), float(batch.up_m_per_yr[0]),
                         batch.cov[0], condition, batch.north_sensitivity[0],
                         float(batch.chi2[0]), int(batch.dof[0]))


@dataclass(frozen=True)
class GroupDecompositions:
    """East and up of P groups of tracks at once (see :func:`decompose_groups`); the
    fields of :class:`Decomposition` as (P,), (P, 2, 2) and (P, 2) arrays, NaN where a
    group has fewer than two tracks or a singular design (``condition`` inf)."""

    east_m_per_yr: np.ndarray
    up_m_per_yr: np.ndarray
    cov: np.ndarray
    condition: np.ndarray
    north_sensitivity: np.ndarray
    chi2: np.ndarray
    dof: np.ndarray


def _condition(see: np.ndarray, seu: np.ndarray, suu: np.ndarray) -> np.ndarray:
    """(P,) condition numbers of designs whose 2 × 2 normal matrices are [[see, seu],
    [seu, suu]]: the square root of their eigenvalues' ratio (the design's singular
    values' ratio); inf when singular."""
    with np.errstate(invalid="ignore", divide="ignore"):
        half_trace, root = (see + suu) / 2, np.sqrt(((see - suu) / 2) ** 2 + seu ** 2)
        condition = np.sqrt((half_trace + root) / (half_trace - root))
    return np.where(np.isfinite(condition), condition, np.inf)


def decompose_groups(to_sensor: np.ndarray, los_m_per_yr: np.ndarray,
                     se_m_per_yr: np.ndarray, starts: np.ndarray, *,
                     north_sigma_m_per_yr: float = 0.0) -> GroupDecompositions:
    """:func:`decompose_velocity` of P groups at once, without its refusals.

    ``to_sensor`` (R, 3), ``los_m_per_yr`` and ``se_m_per_yr`` (R,) are the tracks of
    every group, group p's rows ``starts[p]:starts[p + 1]`` (``starts`` (P + 1,),
    increasing); every value finite, every error > 0.  The normal equations of each
    group are summed over its rows and solved in closed form (2 × 2): one pass for a
    city's objects rather than a solve per object.
    """
    a = np.asarray(to_sensor, dtype=np.float64)
    v = np.asarray(los_m_per_yr, dtype=np.float64)
    w2 = 1.0 / np.asarray(se_m_per_yr, dtype=np.float64) ** 2
    starts = np.asarray(starts, dtype=np.int64)
    count = np.diff(starts)
    p = len(count)
    e, n, u = a[:, 0], a[:, 1], a[:, 2]

    def total(values: np.ndarray) -> np.ndarray:
        sums = np.zeros(p)
        nonempty = count > 0
        if len(values):
            sums[nonempty] = np.add.reduceat(values, starts[:-1][nonempty])
        return sums

    # the geometry's condition: the unweighted normal matrix of the unit lines of sight
    condition = _condition(total(e * e), total(e * u), total(u * u))
    see, seu, suu = total(w2 * e * e), total(w2 * e * u), total(w2 * u * u)
    sev, suv = total(w2 * e * v), total(w2 * u * v)
    sen, sun = total(w2 * e * n), total(w2 * u * n)
    det = see * suu - seu * seu
    with np.errstate(invalid="ignore", divide="ignore"):
        solvable = (count >= 2) & (det > 0) & np.isfinite(condition)
        inv = np.stack([np.stack([suu, -seu], -1), np.stack([-seu, see], -1)], -2)
        inv /= det[:, None, None]
        east = (suu * sev - seu * suv) / det
        up = (see * suv - seu * sev) / det
        sensitivity = np.stack([suu * sen - seu * sun, see * sun - seu * sen], -1)
        sensitivity /= det[:, None]
        cov = inv + north_sigma_m_per_yr ** 2 * (sensitivity[:, :, None]
                                                 * sensitivity[:, None, :])
        group = np.repeat(np.arange(p), count)
        residual = v - e * east[group] - u * up[group]
        dof = count - 2
        chi2 = np.where(dof > 0, total(w2 * residual ** 2), np.nan)
    condition = np.where(solvable, condition, np.inf)
    for array in (east, up, chi2):
        array[~solvable] = np.nan
    cov[~solvable] = np.nan
    sensitivity[~solvable] = np.nan
    return GroupDecompositions(east, up, cov, condition, sensitivity, chi2, dof)
