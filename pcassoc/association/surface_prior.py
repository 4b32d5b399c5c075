"""How often each kind of surface holds a scatterer, estimated from the scene's own
scatterers (docs/method.md §4).

The object decision weighs every gated candidate by the surface it stands for: a priori
every square metre is as likely to hold the phase centre as any other. Radar does not
see it that way. Double bounces at wall feet and curbs, and the corners of facades, make
far more persistent scatterers per square metre than open ground does. With that prior,
a curb's ellipsoid, which runs up into the wall a few decimetres above the street, weighs
the wall's large area against a narrow strip of road.

So the densities are estimated, one per surface kind s (other, ground, roof, facade,
dihedral, curb), by expectation–maximisation of the mixture the scatterers are drawn
from (empirical Bayes; no truth used):

    W_is   = Σ_{gated candidates j of kind s} A_j exp(−d_ij²/2) / sqrt|S_ij|
    r_is   = λ_s W_is / Σ_s' λ_s' W_is'        the share of scatterer i's evidence on s
    π_s    = (Σ_i r_is + 1) / (N + K)          a pseudo-count of one per kind
    λ_s    = π_s / A_s                          A_s the kinds' total area

The evidence W is the same PDA weight as the link's (:mod:`pcassoc.association.kernel`).
The link then weighs each candidate by A_j λ_s instead of A_j. It is computed on at most
:data:`SAMPLE` scatterers, drawn with a fixed seed: the same input gives the same λ.
The density of a kind is a property of the scene and its sensor, so a tiled run estimates
it once for the whole scene from its tiles' parts (:func:`sample_rows`,
:func:`kind_area_quanta`, :func:`evidence`, :func:`densities_from_evidence`).  Each part
is exact whatever the order of the sums: W is an exactly rounded sum (``math.fsum``) per
scatterer and kind, and A_s a sum of integers (each candidate's area in units of
:data:`AREA_QUANTUM_M2`), so a tiled run's λ equals the merged run's bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from ..constants import KDTREE_OPTIONS, SURFACE_PRIORS, Surface
from ..types import Candidates, Scatterers, matrix_from_cov6

__all__ = ["AREA_QUANTUM_M2", "SAMPLE", "SURFACE_PRIORS", "densities_from_evidence",
           "estimate_surface_density", "evidence", "kind_area_quanta", "sample_rows"]


#: Most scatterers the densities are estimated from.
SAMPLE = 4000
#: EM iterations (the shares settle within a few tens).
ITERATIONS = 60
_SEED = 20240601
#: unit of the candidates' areas in the kinds' totals, m² (2⁻²⁰: a micro square metre;
#: a square kilometre of candidates is 2⁴⁰ units, far inside int64)
AREA_QUANTUM_M2 = 2.0 ** -20


def sample_rows(n: int) -> np.ndarray:
    """The sorted rows of the (at most :data:`SAMPLE`) scatterers of a table of ``n``
    that the densities are estimated from (a fixed seed: the same for a table linked
    whole or tile by tile)."""
    if n <= SAMPLE:
        return np.arange(n)
    return np.sort(np.random.default_rng(_SEED).choice(n, SAMPLE, replace=False))


def _areas(candidates: Candidates) -> np.ndarray:
    return candidates.area_m2 if candidates.area_m2 is not None else np.ones(len(candidates))


def kind_area_quanta(candidates: Candidates, mask: np.ndarray | None = None) -> np.ndarray:
    """(K,) int64 total area of the candidates (those of ``mask``, (P,) bool) of each
    surface kind, in units of :data:`AREA_QUANTUM_M2` (module doc: sums of parts add up
    exactly)."""
    quanta = np.rint(_areas(candidates) / AREA_QUANTUM_M2).astype(np.int64)
    surface = candidates.surface
    if mask is not None:
        quanta, surface = quanta[mask], surface[mask]
    out = np.zeros(len(Surface), dtype=np.int64)
    np.add.at(out, surface.astype(np.intp), quanta)
    return out


def evidence(scatterers: Scatterers, candidates: Candidates, rows: np.ndarray,
             chi2: float) -> np.ndarray:
    """(n, K) PDA evidence W_is of the scatterers ``rows`` on each surface kind (module
    doc), each an exactly rounded sum: the same for any order of the candidates."""
    kinds = len(Surface)
    out = np.zeros((len(rows), kinds))
    if not len(candidates):
        return out
    area = _areas(candidates)
    # the trace bounds each candidate's largest eigenvalue: a reach that misses none
    cov6 = candidates.cov6
    largest_candidate = float((cov6[:, 0] + cov6[:, 3] + cov6[:, 5]).max())
    tree = cKDTree(candidates.xyz, **KDTREE_OPTIONS)
    for k, i in enumerate(rows):
        q = scatterers.cov[i]
        reach = np.sqrt(chi2 * (np.linalg.eigvalsh(q).max() + largest_candidate))
        near = np.asarray(tree.query_ball_point(scatterers.xyz[i], reach), dtype=np.int64)
        if not len(near):
            continue
        s = q[None] + matrix_from_cov6(cov6[near])
        d = candidates.xyz[near] - scatterers.xyz[i]
        d2 = np.einsum("ni,ni->n", d, np.linalg.solve(s, d[:, :, None])[:, :, 0])
        gated = d2 <= chi2
        if not gated.any():
            continue
        j = near[gated]
        weight = area[j] * np.exp(-0.5 * d2[gated]) / np.sqrt(np.linalg.det(s[gated]))
        kind = candidates.surface[j]
        for s_ in np.unique(kind).tolist():
            out[k, s_] = math.fsum(weight[kind == s_].tolist())
    return out


def densities_from_evidence(found: np.ndarray, area_quanta: np.ndarray) -> np.ndarray:
    """(K,) relative density λ_s per square metre of each kind, ground = 1, from the
    sample's evidence ``found`` (n, K) (rows in :func:`sample_rows` order) and the kinds'
    areas ``area_quanta`` (K,) (:func:`kind_area_quanta`); 1 for a kind of no area."""
    kinds = len(Surface)
    total = np.asarray(area_quanta, dtype=np.float64) * AREA_QUANTUM_M2
    found = found[found.sum(axis=1) > 0]
    present = total > 0
    density = np.ones(kinds)
    if not len(found):
        return density
    for _ in range(ITERATIONS):
        weighted = found * density
        share = weighted / weighted.sum(axis=1, keepdims=True)
        mixture = (share.sum(axis=0) + 1.0) / (len(found) + kinds)
        density = np.where(present, mixture / np.where(present, total, 1.0), 1.0)
    ground = density[Surface.GROUND] if present[Surface.GROUND] else density[present].min()
    return np.where(present, density / ground, 1.0)


def estimate_surface_density(scatterers: Scatterers, candidates: Candidates, chi2: float
                             ) -> np.ndarray:
    """(K,) relative density λ_s of scatterers per square metre of each
    :class:`~pcassoc.constants.Surface` kind (module doc), ground = 1; 1 for a kind the
    candidates do not have.  Over every candidate (visible or not: one prior per scene).
    """
    rows = sample_rows(len(scatterers))
    return densities_from_evidence(evidence(scatterers, candidates, rows, chi2),
                                   kind_area_quanta(candidates))
