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
The density of a kind is a property of the scene and its sensor. A tile of a tiled run
estimates its own, so tiled runs with this prior do not equal merged ones.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..constants import KDTREE_OPTIONS, SURFACE_PRIORS, Surface
from ..types import Candidates, Scatterers, matrix_from_cov6

__all__ = ["SAMPLE", "SURFACE_PRIORS", "estimate_surface_density"]


#: Most scatterers the densities are estimated from.
SAMPLE = 4000
#: EM iterations (the shares settle within a few tens).
ITERATIONS = 60
_SEED = 20240601


def _evidence(scatterers: Scatterers, candidates: Candidates, area: np.ndarray,
              rows: np.ndarray, chi2: float) -> np.ndarray:
    """(n, K) PDA evidence W_is of the scatterers ``rows`` on each surface kind."""
    kinds = len(Surface)
    out = np.zeros((len(rows), kinds))
    if not len(candidates):
        return out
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
        out[k] = np.bincount(candidates.surface[j], weights=weight, minlength=kinds)
    return out


def estimate_surface_density(scatterers: Scatterers, candidates: Candidates, chi2: float
                             ) -> np.ndarray:
    """(K,) relative density λ_s of scatterers per square metre of each
    :class:`~pcassoc.constants.Surface` kind (module doc), ground = 1; 1 for a kind the
    candidates do not have.  Over every candidate (visible or not: one prior per scene).
    """
    kinds = len(Surface)
    area = candidates.area_m2 if candidates.area_m2 is not None else np.ones(len(candidates))
    total = np.bincount(candidates.surface, weights=area, minlength=kinds)
    n = len(scatterers)
    rows = np.arange(n)
    if n > SAMPLE:
        rows = np.sort(np.random.default_rng(_SEED).choice(n, SAMPLE, replace=False))
    evidence = _evidence(scatterers, candidates, area, rows, chi2)
    seen = evidence.sum(axis=1) > 0
    evidence = evidence[seen]
    present = total > 0
    density = np.ones(kinds)
    if not len(evidence):
        return density
    for _ in range(ITERATIONS):
        weighted = evidence * density
        share = weighted / weighted.sum(axis=1, keepdims=True)
        mixture = (share.sum(axis=0) + 1.0) / (len(evidence) + kinds)
        density = np.where(present, mixture / np.where(present, total, 1.0), 1.0)
    ground = density[Surface.GROUND] if present[Surface.GROUND] else density[present].min()
    return np.where(present, density / ground, 1.0)
