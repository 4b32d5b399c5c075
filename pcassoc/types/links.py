"""The association's result: :class:`Links` and their :class:`ObjectEvidence`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyproj

from .scatterers import Scatterers

__all__ = ["Links", "ObjectEvidence"]


@dataclass(frozen=True)
class ObjectEvidence:
    """Which object each scatterer belongs to, weighed over every candidate in its gate.

    Each gated candidate i gets the probabilistic-data-association weight
    w_i ∝ exp(−d_i²/2) / sqrt|Q + Q_i| (every gated candidate a priori equally likely to
    be the phase centre); an object's probability is the sum of its candidates' weights
    over the gate's (docs/method.md §4).  Object -1 is the street (ground and everything
    on no building).

    Attributes
    ----------
    object_id : (N,) int64
        The most probable object; -2 when the gate holds no candidate (or more than the
        search keeps apart, see :data:`pcassoc.association.kernel.MAX_GROUPS`).
    probability : (N,) float64
        Its probability (NaN without evidence).
    competing_object_id : (N,) int64
        The next most probable object, -2 for none.
    competing_probability : (N,) float64
        Its probability (NaN for none).
    candidate_winner : (N,) int64
        Row of the best-ranked candidate of any object (the link of ``decide='candidate'``),
        -1 for none.
    """

    object_id: np.ndarray
    probability: np.ndarray
    competing_object_id: np.ndarray
    competing_probability: np.ndarray
    candidate_winner: np.ndarray

    #: the decision is flagged ambiguous when the competing object is at least half as
    #: probable: the same factor 2 as the Bhattacharyya margin's ln 2
    AMBIGUOUS_RATIO = 2.0

    def __len__(self) -> int:
        return len(self.object_id)

    @property
    def ambiguous(self) -> np.ndarray:
        """(N,) bool: the competing object is at least half as probable as the chosen one."""
        with np.errstate(invalid="ignore"):
            return self.competing_probability * self.AMBIGUOUS_RATIO >= self.probability


@dataclass(frozen=True)
class Links:
    """One link (or its absence) per scatterer, in the scatterers' input order.

    Attributes
    ----------
    scatterers : Scatterers
        The linked scatterers (in the candidates' CRS).
    method : str
        'bhattacharyya', 'mahalanobis', 'euclidean' or 'look'.
    gate_probability : float
        Chi-squared (3 dof) probability of the Mahalanobis gate.
    status : (N,) str
        'linked' or 'unlinked'.
    reason : (N,) str
        Why a scatterer is unlinked ('' when linked): 'no_candidate_in_gate',
        'no_visible_candidate_in_gate' (its gate holds candidates, but none that the
        ``usable`` mask of :func:`pcassoc.link` allows, e.g. none the radar can see),
        'wall_in_gate_without_candidates' (its gate reaches a wall, but none of the
        wall's points) or 'outside_candidate_extent'.
    candidate : (N,) int64
        Row of the linked candidate in the :class:`Candidates`, -1 when unlinked.
    runner_up : (N,) int64
        Row of the best-ranked gated candidate on another object or surface kind than the
        linked one, -1 when there is none.
    xyz : (N, 3) float64
        The linked candidate's position (NaN when unlinked), metres in ``crs``.
    facet_id, object_id : (N,) int64
        Of the linked candidate (-1 when unlinked or not on a facet / building).
    surface : (N,) uint8
        :class:`~pcassoc.constants.Surface` code of the linked candidate.
    bhattacharyya, mahalanobis2 : (N,) float64
        B (eq. 18) and d² = (μ_i − μ)ᵀ (Q + Q_i)⁻¹ (μ_i − μ) of the linked candidate.
    runner_up_bhattacharyya : (N,) float64
        B of the runner-up (NaN when there is none).
    n_candidates : (N,) int64
        Candidates that passed the gate (only usable ones when the link had a mask).
    crs : pyproj.CRS or None
    objects : ObjectEvidence or None
        The object decision's evidence (Mahalanobis-gated methods), else None.
    decide : str
        'object' (the most probable object first, then its best-ranked candidate) or
        'candidate' (the best-ranked candidate of any object).

    Examples
    --------
    Two candidates 0.5 m apart and a scatterer near the first (:func:`pcassoc.link`):

    >>> from pcassoc import Candidates, Scatterers, link
    >>> candidates = Candidates(np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0]]),
    ...                         np.tile([0.01, 0.0, 0.0, 0.01, 0.0, 0.01], (2, 1)),
    ...                         np.array([0, 1]), np.array([0, 1]),
    ...                         np.zeros(2, np.uint8), np.arange(2))
    >>> ps = Scatterers(("a",), np.array([[0.1, 0.0, 0.0]]), np.eye(3)[None] * 0.25)
    >>> links = link(ps, candidates)
    >>> links.status.tolist(), links.candidate.tolist(), links.runner_up.tolist()
    (['linked'], [0], [1])
    >>> links.margin.round(4).tolist()  # runner-up B minus the linked B
    [0.1442]
    """

    scatterers: Scatterers
    method: str
    gate_probability: float
    status: np.ndarray
    reason: np.ndarray
    candidate: np.ndarray
    runner_up: np.ndarray
    xyz: np.ndarray
    facet_id: np.ndarray
    object_id: np.ndarray
    surface: np.ndarray
    bhattacharyya: np.ndarray
    mahalanobis2: np.ndarray
    runner_up_bhattacharyya: np.ndarray
    n_candidates: np.ndarray
    crs: pyproj.CRS | None = None
    objects: ObjectEvidence | None = None
    decide: str = "candidate"

    def __len__(self) -> int:
        return len(self.status)

    @property
    def margin(self) -> np.ndarray:
        """(N,) runner-up B minus the linked B: small values flag ambiguous links."""
        return self.runner_up_bhattacharyya - self.bhattacharyya
