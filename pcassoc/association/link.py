"""Link every scatterer to its most probable candidate: ``pcassoc.link`` (docs/method.md §4).

Gate, then rank (eqs. 15–19): only candidates with d² = dᵀ (Q + Q_i)⁻¹ d below the
χ²₃ quantile of ``gate_probability`` are ranked, and the one with the smallest
Bhattacharyya distance wins.  The baselines of the paper's figure 1 rank differently:

- ``mahalanobis``: smallest d² in the same gate;
- ``euclidean``: nearest in Euclidean distance, within a ball of the gate ellipsoid's
  major semi-axis;
- ``look``: nearest to the line through the scatterer along its line of sight, in the
  same ball (needs ``Scatterers.look``).

The runner-up is the best-ranked candidate on another object or surface kind than the
winner's (a facade of the same building, the ground, a neighbour's roof), and the margin
B_runner-up − B tells how clear the choice was.

Whose is it — the building's or the street's — is decided over the whole gate, not by its
best point alone (Mahalanobis gates; ``decide``): every gated candidate i weighs
w_i ∝ exp(−d_i²/2)/sqrt|Q + Q_i| (probabilistic data association: each one a priori as
likely to be the phase centre), an object's probability is the sum of its candidates'
weights, and with ``decide='object'`` the link goes to the best-ranked candidate of the
most probable object.  A cigar that lies along a wall and touches the
street at one point is the wall's even when that point ranks first.  The evidence — the
object's probability, the competing object and its probability — is kept
(:class:`~pcassoc.types.ObjectEvidence`); ``decide='candidate'`` (the default) links the
best-ranked candidate of any object (the paper's rule) and keeps the same evidence.

A (P,) bool mask ``usable`` restricts the link to some candidates — those the radar can
see along the line of sight, say: the others are neither gated, counted in
``n_candidates``, ranked nor a runner-up.  :func:`link_masked` also tells, from the same
search, which winners the mask changed.

A scatterer with no candidate is kept, with status ``unlinked`` and the reason:
``outside_candidate_extent`` (its gate does not reach the candidates' bounding box —
often a CRS mix-up), ``no_visible_candidate_in_gate`` (its gate holds candidates, but
none that ``usable`` allows), ``wall_in_gate_without_candidates`` (its gate reaches a
wall of the candidates' facets, but none of the wall's points: a wall sampled more
coarsely than the gate is thin, or scanned only in part) or ``no_candidate_in_gate``.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy.special import chdtri

from ..constants import DEFAULT_GATE_PROBABILITY, LINK_DECISIONS, Surface
from .._numba import numba
from ..compile_notice import announce
from ..errors import CrsError, InputError
from ..types import Candidates, Links, ObjectEvidence, Scatterers
from .candidate_grid import (CandidateGrid, build_grid, grid_cell_m, in_grid_order,
                             visit_order)
from .kernel import MAX_GROUPS, METHOD_CODES, NO_OBJECT, Found, search
from .surface_prior import estimate_surface_density
from .wall_base import walls_in_gate

__all__ = ["DECISIONS", "METHODS", "MaskedLinks", "gate_chi2", "grid_cell_m", "link",
           "link_masked"]

log = logging.getLogger(__name__)

METHODS = tuple(METHOD_CODES)
#: what a link decides first: the object (then its best candidate), or the candidate
DECISIONS = LINK_DECISIONS
#: methods with a Mahalanobis gate, which weigh the objects in it
GATED_METHODS = ("bhattacharyya", "mahalanobis")

#: A link is reported ambiguous when the runner-up's B is within this of the winner's:
#: ln 2, i.e. the winner's Bhattacharyya coefficient exp(−B) is less than twice the
#: runner-up's.
AMBIGUOUS_MARGIN = float(np.log(2.0))

#: scatterers per kernel call: bounds the temporaries and paces the progress bar
_CHUNK = 1 << 16


@numba.njit(cache=True, parallel=True)
def _scatterer_stats(cov, xyz, q6, logdet, largest, problem):
    """Per scatterer: (6,) upper triangle of Q, ln|Q|, its largest eigenvalue, and
    ``problem`` (N,) int8: 0 fine, 1 a NaN or infinite position or covariance, 2 not
    symmetric (as ``np.isclose(Q, Qᵀ, rtol=1e-9, atol=1e-12)``), 3 not positive definite
    (Sylvester's criterion).  One compiled pass: NumPy's eigvalsh and slogdet on 10⁶
    3×3 matrices cost more than the search itself."""
    for k in numba.prange(cov.shape[0]):
        finite = True
        for i in range(3):
            if not math.isfinite(xyz[k, i]):
                finite = False
            for j in range(3):
                if not math.isfinite(cov[k, i, j]):
                    finite = False
        if not finite:
            problem[k] = 1
            continue
        symmetric = True
        for i in range(3):
            for j in range(3):
                if abs(cov[k, i, j] - cov[k, j, i]) > 1e-12 + 1e-9 * abs(cov[k, j, i]):
                    symmetric = False
        if not symmetric:
            problem[k] = 2
            continue
        a, b, c = cov[k, 0, 0], cov[k, 0, 1], cov[k, 0, 2]
        d, e, f = cov[k, 1, 1], cov[k, 1, 2], cov[k, 2, 2]
        q6[k, 0], q6[k, 1], q6[k, 2], q6[k, 3], q6[k, 4], q6[k, 5] = a, b, c, d, e, f
        det = a * (d * f - e * e) - b * (b * f - e * c) + c * (b * e - d * c)
        if a <= 0 or a * d - b * b <= 0 or det <= 0:
            problem[k] = 3
            continue
        logdet[k] = math.log(det)
        # largest eigenvalue, closed form for a symmetric 3×3 (trigonometric solution)
        off = b * b + c * c + e * e
        trace3 = (a + d + f) / 3.0
        if off == 0.0:
            largest[k] = max(a, d, f)
        else:
            p = math.sqrt(((a - trace3) ** 2 + (d - trace3) ** 2 + (f - trace3) ** 2
                           + 2.0 * off) / 6.0)
            ba, bd, bf = (a - trace3) / p, (d - trace3) / p, (f - trace3) / p
            bb, bc, be = b / p, c / p, e / p
            r = (ba * (bd * bf - be * be) - bb * (bb * bf - be * bc)
                 + bc * (bb * be - bd * bc)) / 2.0
            r = min(max(r, -1.0), 1.0)
            largest[k] = trace3 + 2.0 * p * math.cos(math.acos(r) / 3.0)
        problem[k] = 0


def gate_chi2(gate_probability: float) -> float:
    """The χ²₃ quantile of ``gate_probability``: the gate on d² (dimensionless).

    scipy.special's inverse survival function, not ``scipy.stats.chi2.ppf`` (the same
    value to the last bit or one ulp): importing scipy.stats costs ~0.45 s in every
    process, the CLI's and each Dask worker's.
    """
    return float(chdtri(3, 1.0 - gate_probability))


def _check_scatterer_covariances(scatterers: Scatterers
                                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(N, 6) Q terms, (N,) ln|Q| and (N,) largest eigenvalue of each Q; refuses a
    non-finite, non-symmetric or not positive definite one, naming the first."""
    n = len(scatterers)
    q6, logdet, largest = np.zeros((n, 6)), np.zeros(n), np.zeros(n)
    problem = np.zeros(n, dtype=np.int8)
    if n:
        _scatterer_stats(np.ascontiguousarray(scatterers.cov, dtype=np.float64),
                         np.ascontiguousarray(scatterers.xyz, dtype=np.float64),
                         q6, logdet, largest, problem)
    for code in (1, 2, 3):  # the first scatterer with the first kind of problem
        rows = np.flatnonzero(problem == code)
        if not len(rows):
            continue
        row = int(rows[0])
        name = scatterers.ids[row]
        if code == 1:
            raise InputError(f"{scatterers.source}: scatterer {name!r} has a NaN "
                             "or infinite position or covariance")
        if code == 2:
            raise InputError(f"{scatterers.source}: covariance of scatterer "
                             f"{name!r} is not symmetric")
        smallest = float(np.linalg.eigvalsh(scatterers.cov[row])[0])
        raise InputError(f"{scatterers.source}: covariance of scatterer "
                         f"{name!r} is not positive definite (smallest "
                         f"eigenvalue {smallest:.3g} m²)")
    return q6, logdet, largest


def _check_usable(usable, candidates: Candidates) -> np.ndarray | None:
    """The (P,) bool mask, or None; refuses any other shape or dtype in one line."""
    if usable is None:
        return None
    mask = np.asarray(usable)
    if mask.dtype != np.bool_ or mask.shape != (len(candidates),):
        raise InputError(f"usable: expected a ({len(candidates)},) bool mask over the "
                         f"candidates, got shape {mask.shape} of {mask.dtype}")
    return mask


def link(scatterers: Scatterers, candidates: Candidates, *, method: str = "bhattacharyya",
         gate_probability: float = DEFAULT_GATE_PROBABILITY, cell_m: float | None = None,
         progress: bool = False, usable: np.ndarray | None = None,
         decide: str = "candidate") -> Links:
    """Link each scatterer to its most probable candidate (see the module doc).

    Parameters
    ----------
    scatterers : Scatterers
        N scatterers, in the candidates' CRS (transform them on reading:
        :func:`pcassoc.read_ps_table` with ``target_crs``).
    candidates : Candidates
        From :func:`pcassoc.candidates_from`.
    method : str
        'bhattacharyya' (default), 'mahalanobis', 'euclidean' or 'look'.
    gate_probability : float
        Probability of the χ²₃ gate, in (0, 1).
    cell_m : float, optional
        Column size of the candidate grid, metres (speed only; results do not depend on
        it); None: :func:`grid_cell_m`.
    progress : bool
        Show a progress bar over chunks of scatterers.
    usable : (P,) bool, optional
        Candidates that may be linked (rows of ``candidates``); None: every one.
    decide : str
        'candidate' (default): the best-ranked candidate; 'object': the most probable
        object of the gate, then its best-ranked candidate (see the module doc).  The
        Euclidean and look baselines always decide by candidate and weigh no objects.

    Returns
    -------
    Links
        One entry per scatterer, in input order.

    Examples
    --------
    >>> from pcassoc import Points, candidates_from
    >>> xyz = np.array([[0.0, 0, 0.1], [1, 0, 0.1], [0, 1, 0.1], [5, 5, 6.0]])
    >>> points = Points(xyz, np.array([2, 2, 2, 6], np.uint8), np.full(4, 0.1),
    ...                 np.zeros(4, np.int32))
    >>> ps = Scatterers(("PS1", "PS2"), np.array([[0.2, 0.1, 0.4], [5.3, 5.2, 6.5]]),
    ...                 np.stack([np.diag([1.0, 0.25, 0.5])] * 2))
    >>> links = link(ps, candidates_from(points))
    >>> links.status.tolist(), links.candidate.tolist(), links.n_candidates.tolist()
    (['linked', 'linked'], [0, 3], [3, 1])
    >>> links.bhattacharyya.round(3).tolist()
    [1.992, 2.112]
    """
    return _link(scatterers, candidates, method, gate_probability, cell_m, progress,
                 _check_usable(usable, candidates), unmasked=False, decide=decide)[0]


@dataclass(frozen=True)
class MaskedLinks:
    """Links under a mask, and the winners the mask took away.

    Attributes
    ----------
    links : Links
        As :func:`link` with ``usable``.
    unmasked_candidate : (N,) int64
        Row of the candidate each scatterer would link to with every candidate usable
        (``link(...).candidate`` without the mask), -1 when its gate holds none.
    """

    links: Links
    unmasked_candidate: np.ndarray

    @property
    def winner_changed(self) -> np.ndarray:
        """(N,) bool: the mask changed the best-ranked candidate (to another, or to none).

        The best-ranked one of any object, also when the link decided by object first
        (``ObjectEvidence.candidate_winner``): what the mask did, not what the object
        decision did."""
        chosen = (self.links.candidate if self.links.objects is None
                  else self.links.objects.candidate_winner)
        return chosen != self.unmasked_candidate


def link_masked(scatterers: Scatterers, candidates: Candidates, usable: np.ndarray, *,
                method: str = "bhattacharyya",
                gate_probability: float = DEFAULT_GATE_PROBABILITY,
                cell_m: float | None = None, progress: bool = False,
                decide: str = "candidate") -> MaskedLinks:
    """:func:`link` with a mask, and which winners the mask changed, in one search.

    Cheaper than two :func:`link` calls: the one pass ranks every gated candidate twice
    over, with and without the mask (the masked one alone skips unusable candidates
    before their gate test).  Parameters as :func:`link`; ``usable`` (P,) bool is required.

    Examples
    --------
    >>> import numpy as np
    >>> from pcassoc.types import Candidates, Scatterers
    >>> xyz = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0]])
    >>> cov6 = np.tile([0.01, 0.0, 0.0, 0.01, 0.0, 0.01], (2, 1))
    >>> candidates = Candidates(xyz, cov6, np.array([0, 1]), np.array([0, 1]),
    ...                         np.zeros(2, np.uint8), np.arange(2))
    >>> ps = Scatterers(("a",), np.array([[0.1, 0.0, 0.0]]), np.eye(3)[None] * 0.25)
    >>> found = link_masked(ps, candidates, np.array([False, True]))
    >>> found.links.candidate, found.unmasked_candidate, found.winner_changed
    (array([1]), array([0]), array([ True]))
    """
    mask = _check_usable(usable, candidates)
    if mask is None:
        raise InputError("usable: expected a bool mask over the candidates, got None "
                         "(use link() without a mask)")
    links, unmasked = _link(scatterers, candidates, method, gate_probability, cell_m,
                            progress, mask, unmasked=True, decide=decide)
    return MaskedLinks(links, unmasked)
class _CandidateColumns(NamedTuple):
    """The grid a link searches and the per-candidate columns it reads, in grid order.

    ``grid``; ``group`` (P,) int64 the runner-up groups (object and surface kind);
    ``objects`` (P,) int64 and ``area_m2`` (P,) float64 the object of each candidate and
    the surface it stands for, m² (times its kind's density relative to ground when the
    link decides by object), both None for a method that weighs no objects.
    """

    grid: CandidateGrid
    group: np.ndarray
    objects: np.ndarray | None
    area_m2: np.ndarray | None


class _Gates(NamedTuple):
    """The scatterers' side of the search, per scatterer (N,).

    ``q6`` (N, 6) m² the terms of Q; ``logdet_q`` (N,) ln|Q|; ``radius_m`` (N,) metres,
    the ball of the Euclidean and look baselines and the reach of the extent test;
    ``look`` (N, 3) the unit line of sight, local ENU (zeros without one); ``chi2`` the
    gate on d² (dimensionless).
    """

    q6: np.ndarray
    logdet_q: np.ndarray
    radius_m: np.ndarray
    look: np.ndarray
    chi2: float


def _check_arguments(scatterers: Scatterers, candidates: Candidates, method: str,
                     gate_probability: float, cell_m: float | None, decide: str) -> str:
    """Refuse, in this order, an unknown method or decision, a gate probability outside
    (0, 1), a cell ≤ 0 m, scatterers and candidates in different CRSs, 'look' without the
    line of sight and no candidates; returns the decision to make ('candidate' for the
    Euclidean and look baselines, which weigh no objects)."""
    if method not in METHOD_CODES:
        raise InputError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
    if decide not in DECISIONS:
        raise InputError(f"decide: expected one of {', '.join(DECISIONS)}, got {decide!r}")
    if method not in GATED_METHODS:
        decide = "candidate"
    if not 0.0 < gate_probability < 1.0:
        raise InputError(f"gate_probability: expected a probability in (0, 1), got "
                         f"{gate_probability}")
    if cell_m is not None and not cell_m > 0:
        raise InputError(f"cell_m: expected a grid cell > 0 m, got {cell_m}")
    if (scatterers.crs is not None and candidates.crs is not None
            and not scatterers.crs.equals(candidates.crs)):
        raise CrsError(f"{scatterers.source}: scatterers are in {scatterers.crs.name} but the "
                       f"candidates in {candidates.crs.name}; transform them first")
    if method == "look" and scatterers.look is None:
        raise InputError(f"{scatterers.source}: method 'look' needs the line of sight "
                         "(incidence_deg and heading_deg columns)")
    if len(candidates) == 0:
        raise InputError("candidates: there are no candidate points to link to")
    return decide


def _candidate_columns(scatterers: Scatterers, candidates: Candidates, chi2: float,
                       cell_m: float | None, weigh: bool, decide: str) -> _CandidateColumns:
    """The candidate grid of ``cell_m`` (None: :func:`grid_cell_m`) and the columns the
    search reads (``weigh``: also the objects and areas), all kept with the candidates for
    the next link on them."""
    if cell_m is None:
        cell_m = candidates.index.get("cell_m")
        if cell_m is None:
            cell_m = candidates.index["cell_m"] = grid_cell_m(candidates)
    grid = candidates.index.get(cell_m)
    if grid is None:  # built once per candidate set: baselines and chunks reuse it
        grid = candidates.index[cell_m] = build_grid(candidates.xyz, candidates.cov6, cell_m)
    # runner-up groups: object and surface kind (not facet: the ground and large roofs
    # come in many adjoining facets, whose competition says nothing to a user); in grid
    # order, kept with the grid
    group = in_grid_order(candidates, grid, "group", lambda: _groups(candidates))
    objects = area = None
    if weigh:
        objects = in_grid_order(candidates, grid, "object", lambda: candidates.object_id)
        area = in_grid_order(candidates, grid, "area", lambda: candidates.area_m2)
    if weigh and decide == "object" and candidates.estimate_surface_density:
        # over every candidate, visible or not: one prior per scene, the same for the
        # runs with and without visibility and for every gated method (kept with the
        # candidates for the next method on the same scatterers)
        cached = candidates.index.get("surface_density")
        if candidates.surface_density is not None:
            density = candidates.surface_density
        elif cached is not None and cached[0] is scatterers and cached[1] == chi2:
            density = cached[2]
        else:
            density = estimate_surface_density(scatterers, candidates, chi2)
            candidates.index["surface_density"] = (scatterers, chi2, density)
            log.info("surface densities relative to ground (%s): %s", scatterers.source,
                     ", ".join(f"{s.label} {density[s]:.3g}" for s in Surface))
        surface = in_grid_order(candidates, grid, "surface", lambda: candidates.surface)
        area = area * density[surface]
    return _CandidateColumns(grid, group, objects, area)


def _groups(candidates: Candidates) -> np.ndarray:
    """(P,) int64 runner-up group of each candidate, (object id + 1) · 8 + surface code,
    computed in place (one column of the candidates' size, not four)."""
    group = candidates.object_id.astype(np.int64)
    group += 1
    group *= 8
    group += candidates.surface
    return group


def _search_all(scatterers: Scatterers, columns: _CandidateColumns, gates: _Gates,
                method: str, usable: np.ndarray | None, unmasked: bool, by_group: bool,
                progress: bool) -> Found:
    """:func:`~pcassoc.association.kernel.search` over every scatterer, chunk by chunk in
    the grid's visit order; ``usable`` (P,) bool over the candidates' rows, or None.

    Returns the :class:`~pcassoc.association.kernel.Found` of all N scatterers, in input
    order: ``hidden`` with a mask only, ``unmasked_best`` when ``unmasked``, the evidence
    when the columns hold objects."""
    n = len(scatterers)
    grid = columns.grid
    weigh = columns.objects is not None
    outputs = [np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64), np.empty(n),
               np.empty(n), np.empty(n), np.empty(n, dtype=np.int64)]
    if usable is not None:
        usable = usable[grid.order]  # the kernel walks grid slots
        outputs.append(np.empty(n, dtype=np.bool_))
        if unmasked:
            outputs.append(np.empty(n, dtype=np.int64))
    starts = range(0, n, _CHUNK)
    if progress and n > _CHUNK:
        from tqdm import tqdm

        starts = tqdm(starts, desc="linking", unit="chunk", total=-(-n // _CHUNK))
    evidence_int = np.empty((n, 4), dtype=np.int64) if weigh else None
    evidence_float = np.empty((n, 6)) if weigh else None
    visit = visit_order(scatterers.xyz, grid)
    for start in starts:
        part = visit[start:start + _CHUNK]
        found = search(grid, columns.group, scatterers.xyz[part], gates.q6[part],
                       gates.logdet_q[part], gates.radius_m[part], gates.look[part], method,
                       gates.chi2, usable=usable, unmasked=unmasked, objects=columns.objects,
                       area_m2=columns.area_m2, by_group=by_group)
        for column, values in zip(outputs, found[:8]):  # the None outputs come last
            column[part] = values
        if weigh:
            evidence_int[part] = found.evidence_int
            evidence_float[part] = found.evidence_float
    outputs += [None] * (8 - len(outputs))
    return Found(*outputs, evidence_int, evidence_float)


def _object_decision(candidates: Candidates, found: Found, decide: str
                     ) -> tuple[Found, ObjectEvidence]:
    """The object evidence of each scatterer (N,) from a search that weighed the objects,
    and with ``decide='object'`` the links moved to the most probable object's best-ranked
    candidate (and the runner-up to the best of another group than that one's)."""
    best, evidence_int, evidence_float = found.best, found.evidence_int, found.evidence_float
    best_object = np.where(best >= 0, candidates.object_id[np.maximum(best, 0)], NO_OBJECT)
    evidence = _evidence(evidence_int, evidence_float, best, best_object, decide)
    crowded = int(((best >= 0) & (evidence_int[:, 0] == NO_OBJECT)).sum())
    if crowded:
        log.warning("%d scatterers' gates hold more than %d objects and surface kinds: "
                    "no object evidence for them, linked by candidate", crowded,
                    MAX_GROUPS)
    if decide == "object":
        # the most probable object's best-ranked candidate, and the best of another
        # group than that one's (NO_OBJECT evidence: the candidate decision stands)
        moved = (evidence_int[:, 2] >= 0) & (evidence_int[:, 2] != best)
        found = found._replace(
            best=np.where(moved, evidence_int[:, 2], best),
            second=np.where(moved, evidence_int[:, 3], found.second),
            best_d2=np.where(moved, evidence_float[:, 2], found.best_d2),
            best_b=np.where(moved, evidence_float[:, 3], found.best_b),
            second_b=np.where(moved, evidence_float[:, 4], found.second_b))
    return found, evidence


def _unlinked_reason(scatterers: Scatterers, candidates: Candidates, found: Found,
                     grid: CandidateGrid, gates: _Gates) -> np.ndarray:
    """(N,) object array: '' for a linked scatterer, else the reason of the module doc."""
    n = len(scatterers)
    linked = found.best >= 0
    reach = gates.radius_m[:, None]
    outside = ((scatterers.xyz + reach < grid.bounds_min) |
               (scatterers.xyz - reach > grid.bounds_max)).any(axis=1) if n else np.zeros(0, bool)
    # object arrays filled in place: np.where over strings, then astype(object), costs
    # ~0.2 s per million scatterers
    reason = np.full(n, "no_candidate_in_gate", dtype=object)
    reason[outside] = "outside_candidate_extent"
    if found.hidden is not None:
        reason[found.hidden] = "no_visible_candidate_in_gate"
    reason[linked] = ""
    if candidates.walls is not None:
        # a gate that reaches a wall but none of its candidates: say so
        empty = np.flatnonzero(reason == "no_candidate_in_gate")
        if len(empty):
            wall = walls_in_gate(scatterers.xyz[empty], scatterers.cov[empty],
                                 candidates.walls, gates.chi2)
            reason[empty[wall >= 0]] = "wall_in_gate_without_candidates"
    return reason


def _link(scatterers: Scatterers, candidates: Candidates, method: str,
          gate_probability: float, cell_m: float | None, progress: bool,
          usable: np.ndarray | None, unmasked: bool, decide: str = "candidate"
          ) -> tuple[Links, np.ndarray | None]:
    """:func:`link` on a checked mask; also the unmasked winners when ``unmasked``."""
    decide = _check_arguments(scatterers, candidates, method, gate_probability, cell_m, decide)
    announce("linking")  # before the first kernel call: the first run compiles them
    weigh = method in GATED_METHODS
    q6, logdet_q, largest = _check_scatterer_covariances(scatterers)

    chi2 = gate_chi2(gate_probability)
    columns = _candidate_columns(scatterers, candidates, chi2, cell_m, weigh, decide)
    n = len(scatterers)
    radius = np.sqrt(chi2 * (largest + columns.grid.max_eigenvalue_m2))
    look = scatterers.look if scatterers.look is not None else np.zeros((n, 3))
    gates = _Gates(q6, logdet_q, radius, look, chi2)
    found = _search_all(scatterers, columns, gates, method, usable, unmasked,
                        decide == "object", progress)
    evidence = None
    if weigh:
        found, evidence = _object_decision(candidates, found, decide)

    reason = _unlinked_reason(scatterers, candidates, found, columns.grid, gates)
    best, second = found.best, found.second
    linked = best >= 0
    status = np.full(n, "unlinked", dtype=object)
    status[linked] = "linked"
    rows = np.where(linked, best, 0)
    xyz = np.where(linked[:, None], candidates.xyz[rows], np.nan)
    links = Links(
        scatterers=scatterers, method=method, gate_probability=float(gate_probability),
        status=status, reason=reason,
        candidate=best, runner_up=second, xyz=xyz,
        facet_id=np.where(linked, candidates.facet_id[rows], -1),
        object_id=np.where(linked, candidates.object_id[rows], -1),
        surface=np.where(linked, candidates.surface[rows], 0).astype(np.uint8),
        bhattacharyya=np.where(linked, found.best_b, np.nan),
        mahalanobis2=np.where(linked, found.best_d2, np.nan),
        runner_up_bhattacharyya=np.where(second >= 0, found.second_b, np.nan),
        n_candidates=found.count, crs=candidates.crs, objects=evidence, decide=decide,
    )
    return links, found.unmasked_best


def _evidence(evidence_int: np.ndarray, evidence_float: np.ndarray, best: np.ndarray,
              best_object: np.ndarray, decide: str) -> ObjectEvidence:
    """The evidence of the linked object — the most probable one (``decide='object'``)
    or the best-ranked candidate's — against the most probable other object, from the
    kernel's (N, 4) and (N, 6) outputs, the best-ranked candidates ``best`` (N,) and
    their objects ``best_object`` (N,)."""
    top, second = evidence_int[:, 0], evidence_int[:, 1]
    p_top, p_second, p_best = evidence_float[:, 0], evidence_float[:, 1], evidence_float[:, 5]
    if decide == "object":
        chosen, p_chosen, competing, p_competing = top, p_top, second, p_second
    else:
        no_evidence = top == NO_OBJECT
        chosen = np.where(no_evidence, NO_OBJECT, best_object)
        p_chosen = np.where(no_evidence, np.nan, p_best)
        is_top = chosen == top
        competing = np.where(is_top, second, top)
        p_competing = np.where(is_top, p_second, p_top)
    return ObjectEvidence(np.array(chosen, dtype=np.int64), np.array(p_chosen, dtype=float),
                          np.array(competing, dtype=np.int64),
                          np.array(p_competing, dtype=float), best.copy())
