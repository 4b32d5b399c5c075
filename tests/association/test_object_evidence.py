"""The object evidence of pcassoc.link: against brute force over every gated candidate."""

import numpy as np
import pytest
from scipy.stats import chi2

from pcassoc.association import bhattacharyya_distance, link, mahalanobis2
from pcassoc.association.link import link_masked
from pcassoc.sar.covariance import jacobian_from_angles
from pcassoc.types import Candidates, Scatterers

HEADING_DEG, INCIDENCE_DEG = 196.2, 24.2
GATE = chi2.ppf(0.999, 3)


@pytest.fixture(scope="module")
def scene():
    """4000 candidates in a 16 m cube on the street (-1) and 4 buildings, two surface
    kinds, each candidate with its own isotropic σ and area; 120 scatterers around some
    of them with a Table I covariance."""
    rng = np.random.default_rng(23)
    p = 4000
    xyz = rng.uniform(0, 16, (p, 3))
    sigma = rng.uniform(0.05, 0.3, p)
    cov6 = np.zeros((p, 6))
    cov6[:, [0, 3, 5]] = sigma[:, None] ** 2
    area = rng.uniform(0.02, 0.3, p)
    candidates = Candidates(xyz, cov6, np.arange(p), rng.integers(-1, 4, p),
                            rng.integers(1, 4, p).astype(np.uint8), np.arange(p),
                            area_m2=area)
    n = 120
    jac = jacobian_from_angles(np.full(n, HEADING_DEG), np.full(n, INCIDENCE_DEG))
    cov = jac @ np.diag(np.square([0.3, 0.6, 1.5])) @ np.swapaxes(jac, 1, 2)
    truth = rng.integers(0, p, n)
    noise = np.einsum("nij,nj->ni", np.linalg.cholesky(cov), rng.normal(size=(n, 3)))
    scatterers = Scatterers(tuple(f"P{k}" for k in range(n)), xyz[truth] + noise, cov)
    return scatterers, candidates, sigma, rng


def brute_force(scatterers, candidates, sigma, usable, decide):
    """Per scatterer, from every gated usable candidate by the NumPy reference formulas:
    (linked row, runner-up row, linked object, its probability, competing object, its
    probability), -1/-2/NaN for none."""
    group = (candidates.object_id + 1) * 8 + candidates.surface
    out = []
    for k in range(len(scatterers)):
        mu, q = scatterers.xyz[k], scatterers.cov[k]
        rows = np.flatnonzero(usable)
        d2 = np.array([mahalanobis2(mu, q, candidates.xyz[r], np.eye(3) * sigma[r] ** 2)
                       for r in rows])
        rows, d2 = rows[d2 <= GATE], d2[d2 <= GATE]
        if not len(rows):
            out.append((-1, -1, -2, np.nan, -2, np.nan))
            continue
        b = np.array([bhattacharyya_distance(mu, q, candidates.xyz[r],
                                             np.eye(3) * sigma[r] ** 2) for r in rows])
        det = np.array([np.linalg.det(q + np.eye(3) * sigma[r] ** 2) for r in rows])
        w = candidates.area_m2[rows] * np.exp(-0.5 * d2) / np.sqrt(det)
        objects = candidates.object_id[rows]
        share = {o: w[objects == o].sum() / w.sum() for o in np.unique(objects)}
        ranked = sorted(share, key=lambda o: -share[o])
        if decide == "object":
            chosen = ranked[0]
            within = objects == chosen
            winner = rows[within][np.argmin(b[within])]
        else:
            winner = rows[np.argmin(b)]
            chosen = candidates.object_id[winner]
        others = [o for o in ranked if o != chosen]
        other_group = group[rows] != group[winner]
        runner_up = rows[other_group][np.argmin(b[other_group])] if other_group.any() else -1
        out.append((winner, runner_up, chosen, share[chosen],
                    others[0] if others else -2, share[others[0]] if others else np.nan))
    return out


def check(links, expected):
    evidence = links.objects
    for k, (winner, runner_up, chosen, p, competing, p_competing) in enumerate(expected):
        assert links.candidate[k] == winner, k
        assert links.runner_up[k] == runner_up, k
        assert evidence.object_id[k] == chosen, k
        np.testing.assert_allclose(evidence.probability[k], p, rtol=1e-9, atol=1e-12)
        assert evidence.competing_object_id[k] == competing, k
        np.testing.assert_allclose(evidence.competing_probability[k], p_competing,
                                   rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("decide", ["candidate", "object"])
def test_object_evidence_is_the_sum_over_every_gated_candidate(scene, decide):
    scatterers, candidates, sigma, _ = scene
    links = link(scatterers, candidates, decide=decide)
    expected = brute_force(scatterers, candidates, sigma, np.ones(len(candidates), bool),
                           decide)
    check(links, expected)
    # the scene has real competition: else the test could not tell the rules apart
    assert (links.objects.competing_object_id >= -1).mean() > 0.9
    if decide == "object":
        plain = link(scatterers, candidates, decide="candidate")
        assert (plain.object_id != links.object_id).sum() >= 3


def test_object_evidence_under_a_mask(scene):
    scatterers, candidates, sigma, rng = scene
    usable = rng.random(len(candidates)) < 0.6
    found = link_masked(scatterers, candidates, usable, decide="object")
    check(found.links, brute_force(scatterers, candidates, sigma, usable, "object"))
    # what the mask changed is judged on the best-ranked candidates, with and without it
    plain = link(scatterers, candidates, decide="object")
    expected_change = (found.links.objects.candidate_winner
                       != plain.objects.candidate_winner)
    assert np.array_equal(found.winner_changed, expected_change)


def test_the_baselines_weigh_no_objects(scene):
    scatterers, candidates, _, _ = scene
    assert link(scatterers, candidates, method="euclidean", decide="object").objects is None


def test_thread_count_does_not_change_the_object_decision(scene):
    import numba

    from test_link_mask import assert_same_links

    scatterers, candidates, _, _ = scene
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = link(scatterers, candidates, decide="object")
        numba.set_num_threads(max(before, 2))
        two = link(scatterers, candidates, decide="object")
    finally:
        numba.set_num_threads(before)
    assert_same_links(one, two)


def test_candidate_areas_must_be_positive_and_finite():
    from conftest import one_line
    from pcassoc.errors import InputError

    xyz = np.zeros((3, 3))
    cov6 = np.tile([0.01, 0, 0, 0.01, 0, 0.01], (3, 1))
    ids = np.arange(3)
    for bad in (-5.0, np.nan, 0.0):
        with pytest.raises(InputError) as error:
            Candidates(xyz, cov6, ids, ids, np.ones(3, np.uint8), ids,
                       area_m2=np.array([1.0, bad, 1.0]))
        assert one_line(error).startswith("Candidates.area_m2: expected areas > 0 m², got ")
        assert "candidate 1" in str(error.value)


def test_a_gate_with_too_many_objects_is_linked_by_candidate_and_said(caplog):
    """300 buildings' points within one gate: more groups than the search keeps apart."""
    import logging

    from pcassoc.association.kernel import MAX_GROUPS

    rng = np.random.default_rng(2)
    p = MAX_GROUPS + 44
    xyz = rng.normal(0.0, 0.3, (p, 3))
    cov6 = np.tile([0.01, 0, 0, 0.01, 0, 0.01], (p, 1))
    candidates = Candidates(xyz, cov6, np.arange(p), np.arange(p),
                            np.full(p, 2, np.uint8), np.arange(p))
    ps = Scatterers(("crowded",), np.zeros((1, 3)), np.eye(3)[None] * 1.0)
    with caplog.at_level(logging.WARNING, logger="pcassoc.association.link"):
        links = link(ps, candidates, decide="object")
    assert links.status[0] == "linked"
    assert links.candidate[0] == link(ps, candidates, decide="candidate").candidate[0]
    assert links.objects.object_id[0] == -2 and np.isnan(links.objects.probability[0])
    assert f"1 scatterers' gates hold more than {MAX_GROUPS} objects" in caplog.text
