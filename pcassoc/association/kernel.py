"""The compiled gated candidate search: for every scatterer, rank the candidates inside its gate.

Why a hand-written kernel: no maintained library of this field offers a Mahalanobis-gated
nearest-distribution search with per-pair covariances, and a KD-tree with a capped k
returns the *Euclidean*-nearest points — the very bias the method exists to avoid — while
an uncapped ball over a cigar-shaped ellipsoid metres long returns thousands of points per
scatterer.  So the candidates are bucketed once into vertical columns of a 2-D grid
(sorted by height inside each column; :mod:`.candidate_grid`), and numba walks, per
scatterer, only the columns and the height interval of the axis-aligned box that bounds its
gate ellipsoid.

The gate for scatterer N(μ, Q) and candidate N(μ_i, Q_i) is d² = dᵀ (Q + Q_i)⁻¹ d ≤ χ²₃(p).
Because Q_i ⪯ λ I for λ the largest candidate eigenvalue bound, (Q + Q_i)⁻¹ ⪰ (Q + λI)⁻¹,
so ``dᵀ (Q + λI)⁻¹ d ≤ χ²`` is a necessary condition tested first with one precomputed
inverse per scatterer; its box is exact (half-extents sqrt(χ² S_kk)).  Survivors get the
exact d² and the Bhattacharyya distance B = d²/4 + ½ ln|S/2| − ¼ (ln|Q| + ln|Q_i|) from
closed-form 3×3 determinants and inverses.  The logarithm in B is the costliest step; it is
skipped for a candidate whose lower bound d²/4 + ½ max(ln|Q|, ln|Q_i|) − … (S ⪰ Q and
S ⪰ Q_i) already loses to the runner-up, or to the winner in the winner's group: such a
candidate could change neither, so the result is the same as ranking every one.

Methods (the ranking score; lower wins, ties go to the candidate first in (x, y, z) order):

====  ==============  ======================================================================
code  name            gate, score
====  ==============  ======================================================================
0     bhattacharyya   Mahalanobis gate; B
1     mahalanobis     Mahalanobis gate; d²
2     euclidean       ball of the gate's major semi-axis; |d|²
3     look            same ball; squared distance from the line through μ along the look
====  ==============  ======================================================================

The runner-up is the best-ranked gated candidate of another *group* than the winner
(the caller's labels: object and surface kind), so that neighbouring points of the
winning surface do not hide a competing one.

An optional (P,) bool mask ``usable`` (in grid order) takes candidates out of the search —
e.g. those the radar cannot see from its line of sight: an unusable candidate is not
gated, counted, ranked nor a runner-up.  It is dropped on one bool load once it passes
the box and the (Q + λI) pre-test — there, not before: a mask False at random costs a
mispredicted branch per load, and most candidates visited fail the pre-test anyway —
unless the scatterer has no gated candidate yet: then its exact gate test tells "no
candidate in the gate" from "only unusable ones" (``hidden``).  Asked for, the same
pass also ranks every candidate as without the mask (``unmasked_best``: did the mask
change the winner?).  Both are arguments that are ``None`` on the plain path: numba
prunes ``x is None`` branches when it compiles each signature, so the plain search
compiles to the same instructions as without the mask.

Every scatterer is independent (``prange``), so results do not depend on the thread count.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._numba import numba
from ..constants import LINK_METHODS
from ..errors import InputError
from .candidate_grid import CandidateGrid, build_grid
from .symmetric3 import det6 as _det6
from .symmetric3 import quad_inverse as _quad_inverse

__all__ = ["CandidateGrid", "Found", "MAX_GROUPS", "METHOD_CODES", "NO_OBJECT", "build_grid",
           "search"]

METHOD_CODES = {name: code for code, name in enumerate(LINK_METHODS)}

_LN2 = math.log(2.0)

#: scatterers per parallel work item of the search (its scratch is allocated once per item)
_BLOCK = 64

#: groups (object and surface kind) a gate may hold for the object evidence; a gate with
#: more (a regional floor of tens of metres over a dense city) gets none
MAX_GROUPS = 256

#: object id meaning "none" in the object evidence (-1 is the street: no building)
NO_OBJECT = -2

#: subtracted from the lower bound of B before it rules a candidate out: its rounding
#: differs from B's (ln|S| of an ill-conditioned S is good to ~1e-8), and a candidate
#: tied with the runner-up must still be ranked
_BOUND_SLACK = 1e-6


@numba.njit(cache=True, inline="always")
def _bhattacharyya(d2, sdet, logdet_q, logdet_c):
    # B = d²/4 + ½ ln|S/2| − ¼ (ln|Q| + ln|Q_i|), S = Q + Q_i
    # (3×3: ln|S/2| = ln|S| − 3 ln 2)
    return 0.25 * d2 + 0.5 * (math.log(sdet) - 3.0 * _LN2) - 0.25 * (logdet_q + logdet_c)


@numba.njit(cache=True, inline="always")
def _earlier(cxyz, j, k):
    # is candidate j before candidate k (k = -1: none yet) in (x, y, z) order?
    if k < 0:
        return True
    for m in range(3):
        if cxyz[j, m] != cxyz[k, m]:
            return cxyz[j, m] < cxyz[k, m]
    return j < k


# one function: its candidate loop updates ~30 running values a split would pass each call
@numba.njit(cache=True, parallel=True)
def _search_kernel(mu, q6, logdet_q, radius, look, method, chi2, lam,
                   cxyz, ccov, clogdet, cgroup, column_start, ox, oy, cell, nx, ny,
                   best, second, best_d2, best_b, second_b, count,
                   usable, hidden, unmasked_best, cobject, carea, evidence_int, evidence_float,
                   by_group):
    # usable (P,) bool, hidden (N,) bool: both None or both arrays; unmasked_best (N,)
    # int64 or None (then usable is an array); cobject (P,) int64 and carea (P,) float64
    # in grid order, evidence_int (N, 4) int64 and evidence_float (N, 6): all four None or
    # all arrays; by_group: also keep each group's best-ranked candidate (the object
    # decision's winner), else the weights alone.
    # Only plain `x is None` tests on them: numba prunes those before typing (nested, not
    # joined by `and`, to keep each one plain).
    n = mu.shape[0]
    n_blocks = (n + _BLOCK - 1) // _BLOCK
    for block in numba.prange(n_blocks):
        # scratch of the object evidence, per group in the gate: its key and object, the
        # sum of PDA weights, the best score, its slot, d² and B (allocated per block of
        # scatterers, not per scatterer)
        k_max = 1
        if cobject is not None:
            k_max = MAX_GROUPS
        gkey = np.empty(k_max, dtype=np.int64)
        gobj = np.empty(k_max, dtype=np.int64)
        gw = np.empty(k_max)
        gl = np.empty(k_max)  # the weights' low parts: their sums do not depend on order
        gs = np.empty(k_max)
        gj = np.empty(k_max, dtype=np.int64)
        gd2 = np.empty(k_max)
        gb = np.empty(k_max)
        for i in range(block * _BLOCK, min(n, (block + 1) * _BLOCK)):
            mx, my, mz = mu[i, 0], mu[i, 1], mu[i, 2]
            a, b, c, d, e, f = q6[i, 0], q6[i, 1], q6[i, 2], q6[i, 3], q6[i, 4], q6[i, 5]
            pa, pd, pf = a + lam, d + lam, f + lam
            pdet = _det6(pa, b, c, pd, e, pf)
            if method < 2:
                hx = math.sqrt(chi2 * pa)
                hy = math.sqrt(chi2 * pd)
                hz = math.sqrt(chi2 * pf)
            else:
                hx = hy = hz = radius[i]
            r2 = radius[i] * radius[i]
            ux, uy, uz = look[i, 0], look[i, 1], look[i, 2]
            # the gate's shadow on the xy plane and its height over each column (Mahalanobis
            # gates only): S_xy = [[pa, b], [b, pd]]; z given xy has mean mz + gᵀ(p − μ)_xy
            # and variance v_z, so a column whose cell is farther than sqrt(χ²) in the xy
            # metric is skipped and the others are searched over z0 ± (sqrt(χ² v_z) + |g| r)
            det_xy = pa * pd - b * b
            i_xx, i_xy, i_yy = pd / det_xy, -b / det_xy, pa / det_xy
            gx = i_xx * c + i_xy * e
            gy = i_xy * c + i_yy * e
            v_z = max(pf - (c * gx + e * gy), 0.0)
            lam_min_xy = 0.5 * (pa + pd) - math.sqrt(0.25 * (pa - pd) ** 2 + b * b)
            r_cell = 0.5 * math.sqrt(2.0) * cell
            reach_xy = math.sqrt(chi2) + r_cell / math.sqrt(max(lam_min_xy, 1e-300))
            half_z = math.sqrt(chi2 * v_z) + math.sqrt(gx * gx + gy * gy) * r_cell
            ix0 = max(int(math.floor((mx - ox - hx) / cell)), 0)
            ix1 = min(int(math.floor((mx - ox + hx) / cell)), nx - 1)
            iy0 = max(int(math.floor((my - oy - hy) / cell)), 0)
            iy1 = min(int(math.floor((my - oy + hy) / cell)), ny - 1)
            s1 = np.inf
            s2 = np.inf
            j1 = -1
            j2 = -1
            g1 = 0
            d2_1 = np.nan
            b_1 = np.nan
            b_2 = np.nan
            m = 0
            seen = False  # an unusable candidate in the gate
            s0 = np.inf  # the winner without the mask
            j0 = -1
            ng = 0  # groups in the gate (object evidence)
            overflow = False
            for iy in range(iy0, iy1 + 1):
                for ix in range(ix0, ix1 + 1):
                    col = iy * nx + ix
                    lo = column_start[col]
                    hi = column_start[col + 1]
                    if lo == hi:
                        continue
                    z_lo, z_hi = mz - hz, mz + hz
                    if method < 2:
                        qx = ox + (ix + 0.5) * cell - mx
                        qy = oy + (iy + 0.5) * cell - my
                        m_xy = math.sqrt(max(qx * (i_xx * qx + i_xy * qy)
                                             + qy * (i_xy * qx + i_yy * qy), 0.0))
                        if m_xy > reach_xy:
                            continue
                        z0 = mz + gx * qx + gy * qy
                        z_lo = max(z_lo, z0 - half_z)
                        z_hi = min(z_hi, z0 + half_z)
                    # candidates of a column are sorted by height: bisect the interval
                    start = lo + np.searchsorted(cxyz[lo:hi, 2], z_lo)
                    for j in range(start, hi):
                        if cxyz[j, 2] > z_hi:
                            break
                        dz = cxyz[j, 2] - mz
                        dx = cxyz[j, 0] - mx
                        dy = cxyz[j, 1] - my
                        if dx < -hx or dx > hx or dy < -hy or dy > hy:
                            continue
                        if method < 2:
                            if _quad_inverse(pa, b, c, pd, e, pf, pdet, dx, dy, dz) > chi2:
                                continue
                        elif dx * dx + dy * dy + dz * dz > r2:
                            continue
                        if usable is not None:
                            if unmasked_best is None:
                                # the exact gate of an unusable candidate only matters
                                # while no candidate is known to be in the gate
                                if not usable[j] and (m > 0 or seen):
                                    continue
                        sa = a + ccov[j, 0]
                        sb = b + ccov[j, 1]
                        sc = c + ccov[j, 2]
                        sd = d + ccov[j, 3]
                        se = e + ccov[j, 4]
                        sf = f + ccov[j, 5]
                        sdet = _det6(sa, sb, sc, sd, se, sf)
                        d2 = _quad_inverse(sa, sb, sc, sd, se, sf, sdet, dx, dy, dz)
                        if method < 2 and d2 > chi2:
                            continue
                        if usable is not None:
                            if unmasked_best is None:
                                if not usable[j]:
                                    seen = True
                                    continue
                        g = cgroup[j]
                        slot = -1
                        if cobject is not None:
                            counts = True
                            if unmasked_best is not None:
                                if usable is not None:
                                    counts = usable[j]
                            if counts:
                                slot = _group_slot(gkey, ng, g)
                                if slot < 0 and ng < k_max:
                                    slot = ng
                                    gkey[slot], gobj[slot] = g, cobject[j]
                                    gw[slot], gs[slot], gj[slot] = 0.0, np.inf, -1
                                    gl[slot] = 0.0
                                    ng += 1
                                if slot < 0:
                                    overflow = True
                                else:
                                    # PDA weight: the Gaussian density of d given
                                    # N(0, S) (without the constant (2π)^-3/2) times
                                    # the surface the candidate stands for
                                    gw[slot], gl[slot] = _add(
                                        gw[slot], gl[slot],
                                        carea[j] * math.exp(-0.5 * d2) / math.sqrt(sdet))
                        if method == 0:
                            # B needs ln|S|, the costliest step; ln|S| ≥ max(ln|Q|, ln|Q_i|)
                            # (S = Q + Q_i ⪰ both) bounds B from below, and a candidate whose
                            # bound is past the runner-up (or past the winner, in the
                            # winner's group) can change neither: counted, not ranked
                            low = 0.25 * d2 + 0.5 * (max(logdet_q[i], clogdet[j]) - 3.0 * _LN2) \
                                - 0.25 * (logdet_q[i] + clogdet[j]) - _BOUND_SLACK
                            # (with the object evidence: nor its group's best)
                            past_group = True
                            if cobject is not None:
                                past_group = slot < 0 or not by_group or low > gs[slot]
                            if past_group and (low > s2 or (g == g1 and low > s1)):
                                if unmasked_best is not None:
                                    if usable is not None:
                                        if not usable[j]:
                                            seen = True
                                            continue
                                m += 1
                                continue
                            score = _bhattacharyya(d2, sdet, logdet_q[i], clogdet[j])
                        elif method == 1:
                            score = d2
                        elif method == 2:
                            score = dx * dx + dy * dy + dz * dz
                        else:
                            along = dx * ux + dy * uy + dz * uz
                            score = dx * dx + dy * dy + dz * dz - along * along
                        if unmasked_best is not None:
                            if usable is not None:
                                # the same ranking and ties as the plain search
                                if score < s0 or (score == s0 and _earlier(cxyz, j, j0)):
                                    s0, j0 = score, j
                                if not usable[j]:
                                    seen = True
                                    continue
                        m += 1
                        if cobject is not None:
                            if by_group and slot >= 0 and (score < gs[slot] or (
                                    score == gs[slot] and _earlier(cxyz, j, gj[slot]))):
                                gs[slot], gj[slot], gd2[slot] = score, j, d2
                                gb[slot] = score if method == 0 else _bhattacharyya(
                                    d2, sdet, logdet_q[i], clogdet[j])
                        # runner-up: the best candidate of another group than the winner's;
                        # ties go to the lexicographically smallest position: the same
                        # winner whatever the candidates' order or extent.  B of the other
                        # methods' winner and runner-up only (one logarithm each)
                        if score < s1 or (score == s1 and _earlier(cxyz, j, j1)):
                            if j1 >= 0 and g != g1:
                                s2, j2, b_2 = s1, j1, b_1
                            bd = score if method == 0 else _bhattacharyya(d2, sdet, logdet_q[i],
                                                                            clogdet[j])
                            s1, j1, d2_1, b_1, g1 = score, j, d2, bd, g
                        elif g != g1 and (score < s2 or (score == s2 and _earlier(cxyz, j, j2))):
                            bd = score if method == 0 else _bhattacharyya(d2, sdet, logdet_q[i],
                                                                            clogdet[j])
                            s2, j2, b_2 = score, j, bd
            best[i] = j1
            second[i] = j2
            best_d2[i] = d2_1
            best_b[i] = b_1
            second_b[i] = b_2
            count[i] = m
            if hidden is not None:
                hidden[i] = seen and m == 0
            if unmasked_best is not None:
                unmasked_best[i] = j0
            if cobject is not None:
                o_win = NO_OBJECT
                if j1 >= 0:
                    o_win = cobject[j1]
                _decide_object(cxyz, gobj, gw, gl, gs, gj, gd2, gb, ng, overflow, o_win,
                               evidence_int[i], evidence_float[i])


@numba.njit(cache=True, inline="always")
def _group_slot(gkey, ng, g):
    # slot of group g among the first ng, -1 when not there yet (a gate holds a few)
    for k in range(ng):
        if gkey[k] == g:
            return k
    return -1


@numba.njit(cache=True)
def _best_group(cxyz, gs, gj, ng, want_object, gobj, exclude):
    # the group of the best-ranked candidate (ties: first in (x, y, z) order), among the
    # groups of object ``want_object`` (any object: NO_OBJECT), other than slot ``exclude``
    best = -1
    for k in range(ng):
        if k == exclude or gj[k] < 0:
            continue
        if want_object != NO_OBJECT and gobj[k] != want_object:
            continue
        if best < 0 or gs[k] < gs[best] or (gs[k] == gs[best]
                                            and _earlier(cxyz, gj[k], gj[best])):
            best = k
    return best


@numba.njit(cache=True, inline="always")
def _add(high, low, value):
    # (high, low) + value as a double-double (Knuth's TwoSum): high + low holds the sum to
    # about 2⁻¹⁰⁶ of its size, so its rounding is the exact sum's whatever the order of
    # the terms, and a tile's object probabilities are the merged scene's to the bit
    total = high + value
    back = total - high
    return total, low + ((high - (total - back)) + (value - back))


@numba.njit(cache=True)
def _decide_object(cxyz, gobj, gw, gl, gs, gj, gd2, gb, ng, overflow, o_win, out_int,
                   out_float):
    # out_int: the most probable object, the next one, the most probable object's
    # best-ranked slot, the best slot of another group than that one's; out_float: their
    # two probabilities, d² and B of that slot, B of the other group's, and the
    # probability of object o_win (the best-ranked candidate's)
    out_int[0] = out_int[1] = NO_OBJECT
    out_int[2] = out_int[3] = -1
    for k in range(6):
        out_float[k] = np.nan
    if ng == 0 or overflow:
        return
    total, total_low, w_win, w_win_low = 0.0, 0.0, 0.0, 0.0
    for k in range(ng):
        total, total_low = _add(total, total_low + gl[k], gw[k])
        if gobj[k] == o_win:
            w_win, w_win_low = _add(w_win, w_win_low + gl[k], gw[k])
    total += total_low
    w_win += w_win_low
    # per object: the sum of its groups' weights (objects in order of first appearance)
    w1 = -1.0
    w2 = -1.0
    o1 = NO_OBJECT
    o2 = NO_OBJECT
    for k in range(ng):
        first = True
        for q in range(k):
            if gobj[q] == gobj[k]:
                first = False
                break
        if not first:
            continue
        w, w_low = 0.0, 0.0
        for q in range(k, ng):
            if gobj[q] == gobj[k]:
                w, w_low = _add(w, w_low + gl[q], gw[q])
        w += w_low
        # ties: the smaller object id (-1, the street, before any building)
        if w > w1 or (w == w1 and gobj[k] < o1):
            w2, o2 = w1, o1
            w1, o1 = w, gobj[k]
        elif w > w2 or (w == w2 and gobj[k] < o2):
            w2, o2 = w, gobj[k]
    out_int[0] = o1
    out_float[0] = w1 / total if total > 0 else np.nan
    if o2 != NO_OBJECT:
        out_int[1] = o2
        out_float[1] = w2 / total if total > 0 else np.nan
    winner = _best_group(cxyz, gs, gj, ng, o1, gobj, -1)
    if winner >= 0:
        out_int[2] = gj[winner]
        out_float[2] = gd2[winner]
        out_float[3] = gb[winner]
        other = _best_group(cxyz, gs, gj, ng, NO_OBJECT, gobj, winner)
        if other >= 0:
            out_int[3] = gj[other]
            out_float[4] = gb[other]
    out_float[5] = w_win / total if total > 0 else np.nan


class Found(NamedTuple):
    """What :func:`search` returns, per scatterer (N,): candidate rows are -1 for none.

    ``best``, ``second`` int64 the winner and runner-up rows; ``best_d2``, ``best_b``,
    ``second_b`` float64 the winner's d² and B and the runner-up's B (NaN for none);
    ``count`` int64 the (usable) gated candidates; ``hidden`` bool, with a mask only
    (else None): no usable candidate but an unusable one in the gate; ``unmasked_best``
    int64, when asked for (else None): the winner had every candidate been usable.
    ``evidence_int`` (N, 4) int64 and ``evidence_float`` (N, 6), with ``objects`` only (else
    None): the object evidence (see :func:`search`).
    """

    best: np.ndarray
    second: np.ndarray
    best_d2: np.ndarray
    best_b: np.ndarray
    second_b: np.ndarray
    count: np.ndarray
    hidden: np.ndarray | None = None
    unmasked_best: np.ndarray | None = None
    evidence_int: np.ndarray | None = None
    evidence_float: np.ndarray | None = None


def search(grid: CandidateGrid, group: np.ndarray, mu: np.ndarray, q6: np.ndarray,
           logdet_q: np.ndarray,
           radius_m: np.ndarray, look: np.ndarray, method: str, chi2: float,
           usable: np.ndarray | None = None, unmasked: bool = False,
           objects: np.ndarray | None = None, area_m2: np.ndarray | None = None,
           by_group: bool = True) -> Found:
    """Rank the gated candidates of each scatterer.

    Parameters
    ----------
    grid : CandidateGrid
    group : (P,) int64
        Group of each candidate *in grid order* (``candidate_groups[grid.order]``).
    mu : (N, 3) float64
        Scatterer positions, metres, in the candidates' CRS.
    q6 : (N, 6) float64
        Scatterer covariances, m² (:data:`pcassoc.types.COV6_TERMS` order).
    logdet_q : (N,) ln|Q|.
    radius_m : (N,) float64
        Ball radius of the Euclidean and look baselines, metres.
    look : (N, 3) float64
        Unit line of sight (only used by 'look').
    method : str
        A key of :data:`METHOD_CODES`.
    chi2 : float
        Gate quantile χ²₃(p).
    usable : (P,) bool, optional
        Candidates that may be linked, *in grid order* (``mask[grid.order]``); None: all.
    unmasked : bool
        With ``usable``: also return the winner without the mask (one more comparison
        per gated candidate, and unusable ones get the full gate test).
    objects, area_m2 : (P,) int64 and (P,) float64, optional
        Object of each candidate and the surface it stands for, m², *in grid order*: also
        weigh the objects in each gate (Mahalanobis gates only).  Every gated (usable)
        candidate i gets the weight of probabilistic data association times its area,
        w_i = A_i exp(−d_i²/2) / sqrt|S_i| (so that a sum over a surface's candidates
        approximates the integral of the density over the surface, whatever its point
        density); an object's
        probability is the sum of its candidates' weights over all of them.  Per
        scatterer, ``evidence_int`` holds the most probable object, the competing one
        (the next most probable; :data:`NO_OBJECT` for none), the row of the best-ranked
        candidate of the most probable object and the best-ranked candidate of another
        group than that one's; ``evidence_float`` their probabilities, that candidate's d²
        and B, the other's B, and the probability of the best-ranked candidate's object.
        A gate of more than :data:`MAX_GROUPS` groups,
        or none, gets no evidence (NO_OBJECT, -1, NaN).
    by_group : bool
        With ``objects``: also find the best-ranked candidate of the most probable object
        and of another group (the object decision; more logarithms of B to take).  False:
        the weights alone (those two rows -1).

    Returns
    -------
    Found
        Per scatterer, rows of the candidates (not grid slots).
    """
    n = len(mu)
    best = np.empty(n, dtype=np.int64)
    second = np.empty(n, dtype=np.int64)
    best_d2 = np.empty(n)
    best_b = np.empty(n)
    second_b = np.empty(n)
    count = np.empty(n, dtype=np.int64)
    if usable is not None:
        usable = np.ascontiguousarray(usable, dtype=np.bool_)
        hidden = np.zeros(n, dtype=np.bool_)
    elif unmasked:
        raise ValueError("search: unmasked=True needs a usable mask")
    else:
        hidden = None
    unmasked_best = np.empty(n, dtype=np.int64) if unmasked else None
    evidence_int = evidence_float = None
    if objects is not None:
        if METHOD_CODES[method] >= 2:
            raise InputError(f"method {method!r}: the object evidence needs a Mahalanobis gate")
        objects = np.ascontiguousarray(objects, dtype=np.int64)
        area_m2 = np.ascontiguousarray(area_m2, dtype=np.float64)
        evidence_int = np.empty((n, 4), dtype=np.int64)
        evidence_float = np.empty((n, 6))
    if n:
        _search_kernel(np.ascontiguousarray(mu), np.ascontiguousarray(q6),
                       logdet_q, radius_m, np.ascontiguousarray(look), METHOD_CODES[method],
                       float(chi2), grid.max_eigenvalue_m2, grid.xyz, grid.cov6, grid.logdet, group,
                       grid.column_start, float(grid.origin[0]), float(grid.origin[1]),
                       grid.cell_m, grid.nx, grid.ny,
                       best, second, best_d2, best_b, second_b, count,
                       usable, hidden, unmasked_best, objects, area_m2, evidence_int,
                       evidence_float,
                       bool(by_group))
    # sorted slots -> candidate rows
    evidence_slots = () if evidence_int is None else (evidence_int[:, 2], evidence_int[:, 3])
    for slots in (best, second, unmasked_best, *evidence_slots):
        if slots is None:
            continue
        found = slots >= 0
        slots[found] = grid.order[slots[found]]
    return Found(best, second, best_d2, best_b, second_b, count, hidden, unmasked_best,
                 evidence_int, evidence_float)
