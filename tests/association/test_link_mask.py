"""pcassoc.link with a per-candidate ``usable`` mask, and link_masked: against brute force."""

import dataclasses

import numpy as np
import pytest
from scipy.stats import chi2

from conftest import one_line
from pcassoc.association import bhattacharyya_distance, link, mahalanobis2
from pcassoc.association.link import link_masked
from pcassoc.errors import InputError
from pcassoc.sar.covariance import jacobian_from_angles
from pcassoc.types import Candidates, Scatterers

HEADING_DEG, INCIDENCE_DEG = 196.2, 24.2
SIGMA_M = 0.1  # candidates' isotropic 1σ
GATE = chi2.ppf(0.999, 3)


def radar_cov(n, sigma_rac=(0.5, 0.3, 1.5)):
    jac = jacobian_from_angles(np.full(n, HEADING_DEG), np.full(n, INCIDENCE_DEG))
    return jac @ np.diag(np.square(sigma_rac)) @ np.swapaxes(jac, 1, 2), jac


@pytest.fixture(scope="module")
def scene():
    """6000 candidates in a 20 m cube on 4 objects × 2 surface kinds, 150 scatterers
    drawn around some of them with the Table I covariance."""
    rng = np.random.default_rng(11)
    p = 6000
    xyz = rng.uniform(0, 20, (p, 3))
    cov6 = np.zeros((p, 6))
    cov6[:, [0, 3, 5]] = SIGMA_M**2
    candidates = Candidates(xyz, cov6, np.arange(p), rng.integers(0, 4, p),
                            rng.integers(1, 3, p).astype(np.uint8), np.arange(p))
    n = 150
    cov, jac = radar_cov(n)
    truth = rng.integers(0, p, n)
    noise = np.einsum("nij,nj->ni", np.linalg.cholesky(cov), rng.normal(size=(n, 3)))
    scatterers = Scatterers(tuple(f"P{k}" for k in range(n)), xyz[truth] + noise, cov,
                            look=jac[:, :, 0])
    return scatterers, candidates, rng


def brute_force(scatterers, candidates, usable):
    """Per scatterer, over every candidate: (winner, runner-up, usable gated count) by
    the NumPy reference distances, the runner-up on another object or surface kind."""
    q_c = np.eye(3) * SIGMA_M**2
    group = (candidates.object_id + 1) * 8 + candidates.surface
    best, second, count = [], [], []
    for k in range(len(scatterers)):
        mu, q = scatterers.xyz[k], scatterers.cov[k]
        gated = (mahalanobis2(mu, q, candidates.xyz, q_c) <= GATE) & usable
        rows = np.flatnonzero(gated)
        count.append(len(rows))
        if not len(rows):
            best.append(-1)
            second.append(-1)
            continue
        b = bhattacharyya_distance(mu, q, candidates.xyz[rows], q_c)
        winner = rows[np.argmin(b)]
        other = group[rows] != group[winner]
        best.append(winner)
        second.append(rows[other][np.argmin(b[other])] if other.any() else -1)
    return np.array(best), np.array(second), np.array(count)


def assert_same_links(a, b):
    for field in dataclasses.fields(a):
        x, y = getattr(a, field.name), getattr(b, field.name)
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype, field.name
            if x.dtype.kind == "f":
                assert np.array_equal(x, y, equal_nan=True), field.name
            else:
                assert np.array_equal(x, y), field.name
        elif dataclasses.is_dataclass(x) and field.name != "scatterers":
            assert_same_links(x, y)  # the object evidence
        elif field.name != "scatterers":
            assert x == y, field.name


def test_a_masked_winner_is_never_chosen_the_next_usable_one_is(scene):
    scatterers, candidates, _ = scene
    plain = link(scatterers, candidates)
    assert (plain.candidate >= 0).mean() > 0.9
    usable = np.ones(len(candidates), dtype=bool)
    usable[plain.candidate[plain.candidate >= 0]] = False
    masked = link(scatterers, candidates, usable=usable)
    chosen = masked.candidate[masked.candidate >= 0]
    assert usable[chosen].all()
    best, second, count = brute_force(scatterers, candidates, usable)
    assert np.array_equal(masked.candidate, best)
    assert np.array_equal(masked.runner_up, second)
    assert np.array_equal(masked.n_candidates, count)
    # every winner moved to another candidate, each within its gate
    moved = plain.candidate >= 0
    assert (masked.candidate[moved] != plain.candidate[moved]).all()
    assert (masked.mahalanobis2[masked.candidate >= 0] <= GATE).all()


@pytest.mark.parametrize("method", ["bhattacharyya", "mahalanobis", "euclidean", "look"])
def test_an_all_true_mask_is_no_mask(scene, method):
    scatterers, candidates, _ = scene
    assert_same_links(link(scatterers, candidates, method=method),
                      link(scatterers, candidates, method=method,
                           usable=np.ones(len(candidates), dtype=bool)))


def test_runner_up_and_count_are_among_usable_candidates(scene):
    scatterers, candidates, rng = scene
    usable = rng.random(len(candidates)) < 0.5
    plain = link(scatterers, candidates)
    masked = link(scatterers, candidates, usable=usable)
    best, second, count = brute_force(scatterers, candidates, usable)
    assert np.array_equal(masked.candidate, best)
    assert np.array_equal(masked.runner_up, second)
    assert usable[masked.runner_up[masked.runner_up >= 0]].all()
    assert (masked.runner_up >= 0).sum() > 0.5 * len(scatterers)
    assert np.array_equal(masked.n_candidates, count)
    assert (masked.n_candidates < plain.n_candidates).all()
    rows = masked.runner_up >= 0
    q_c = np.eye(3) * SIGMA_M**2
    expected = [bhattacharyya_distance(scatterers.xyz[k], scatterers.cov[k],
                                       candidates.xyz[masked.runner_up[k]], q_c)
                for k in np.flatnonzero(rows)]
    assert masked.runner_up_bhattacharyya[rows] == pytest.approx(expected, rel=1e-9)


def test_a_gate_of_unusable_candidates_gives_its_own_reason(scene):
    scatterers, candidates, _ = scene
    # a scatterer amid the candidates, one 4 m above them (its gate: 3.1 m high), one far away
    cov, _ = radar_cov(3)
    mu = np.array([scatterers.xyz[0], [10.0, 10.0, 24.0], [5000.0, 0.0, 0.0]])
    ps = Scatterers(("in", "above", "far"), mu, cov)
    plain = link(ps, candidates)
    assert plain.reason.tolist() == ["", "no_candidate_in_gate", "outside_candidate_extent"]
    none = link(ps, candidates, usable=np.zeros(len(candidates), dtype=bool))
    assert none.status.tolist() == ["unlinked"] * 3
    assert none.reason.tolist() == ["no_visible_candidate_in_gate", "no_candidate_in_gate",
                                    "outside_candidate_extent"]
    assert none.n_candidates.tolist() == [0, 0, 0]
    assert none.runner_up.tolist() == [-1, -1, -1] and np.isnan(none.xyz).all()
    # link_masked tells the same reasons (its pass gates every unusable candidate)
    both = link_masked(ps, candidates, np.zeros(len(candidates), dtype=bool))
    assert_same_links(both.links, none)
    assert np.array_equal(both.unmasked_candidate, plain.candidate)
    assert both.winner_changed.tolist() == [True, False, False]
    # hide exactly the gate of the first one: the same reason; leave one: linked to it
    gated = mahalanobis2(mu[0], cov[0], candidates.xyz, np.eye(3) * SIGMA_M**2) <= GATE
    usable = ~gated
    alone = Scatterers(("in",), mu[:1], cov[:1])
    assert link(alone, candidates, usable=usable).reason[0] == "no_visible_candidate_in_gate"
    keep = np.flatnonzero(gated)[-1]
    usable[keep] = True
    one = link(ps, candidates, usable=usable)
    assert one.candidate[0] == keep and one.n_candidates[0] == 1 and one.runner_up[0] == -1


def test_link_masked_tells_which_winners_the_mask_changed(scene):
    scatterers, candidates, rng = scene
    usable = rng.random(len(candidates)) < 0.9
    found = link_masked(scatterers, candidates, usable)
    assert_same_links(found.links, link(scatterers, candidates, usable=usable))
    plain = link(scatterers, candidates)
    assert np.array_equal(found.unmasked_candidate, plain.candidate)
    changed = found.links.candidate != plain.candidate
    assert np.array_equal(found.winner_changed, changed)
    assert 0 < changed.sum() < len(scatterers)
    # exactly the scatterers whose plain winner was masked out
    assert np.array_equal(changed, (plain.candidate >= 0) & ~usable[plain.candidate])


@pytest.mark.parametrize("method", ["mahalanobis", "euclidean", "look"])
def test_link_masked_for_the_baselines(scene, method):
    scatterers, candidates, rng = scene
    usable = rng.random(len(candidates)) < 0.7
    found = link_masked(scatterers, candidates, usable, method=method)
    assert_same_links(found.links, link(scatterers, candidates, method=method, usable=usable))
    assert np.array_equal(found.unmasked_candidate,
                          link(scatterers, candidates, method=method).candidate)
    assert usable[found.links.candidate[found.links.candidate >= 0]].all()


def test_thread_count_does_not_change_masked_results(scene):
    import numba

    scatterers, candidates, rng = scene
    usable = rng.random(len(candidates)) < 0.6
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = link_masked(scatterers, candidates, usable)
        numba.set_num_threads(max(before, 2))
        two = link_masked(scatterers, candidates, usable)
    finally:
        numba.set_num_threads(before)
    assert_same_links(one.links, two.links)
    assert np.array_equal(one.unmasked_candidate, two.unmasked_candidate)


@pytest.mark.parametrize("bad, words", [
    (np.ones(5, dtype=bool), ["usable", "(6000,) bool", "(5,)"]),
    (np.ones((6000, 1), dtype=bool), ["usable", "(6000, 1)"]),
    (np.ones(6000, dtype=np.int64), ["usable", "bool", "int64"]),
    (np.ones(6000), ["usable", "float64"]),
])
def test_bad_masks_are_refused(scene, bad, words):
    scatterers, candidates, _ = scene
    with pytest.raises(InputError) as err:
        link(scatterers, candidates, usable=bad)
    one_line(err, *words)
    with pytest.raises(InputError) as err:
        link_masked(scatterers, candidates, bad)
    one_line(err, *words)


def test_link_masked_needs_a_mask(scene):
    scatterers, candidates, _ = scene
    with pytest.raises(InputError) as err:
        link_masked(scatterers, candidates, None)
    one_line(err, "usable", "link()")
