"""pcassoc.link: the gated kernel against brute force, the long-axis case, planted truth."""

import json

import numpy as np
import pytest
import shapely
from scipy.stats import chi2

from conftest import REPO, one_line
from pcassoc import read_lidar, extract_facets
from pcassoc.association import bhattacharyya_distance, candidates_from, link, mahalanobis2
from pcassoc.constants import Surface
from pcassoc.errors import CrsError, InputError
from pcassoc.evaluation import load_truth_scene, score_links
from pcassoc.sar.covariance import jacobian_from_angles
from pcassoc.types import Candidates, Scatterers, cov6_from_matrix

SAMPLE = REPO / "samples" / "delft"
HEADING_DEG, INCIDENCE_DEG = 196.2, 24.2  # the paper's ENVISAT IS2 descending track


def isotropic_candidates(xyz, sigma_m=0.1):
    n = len(xyz)
    cov6 = np.zeros((n, 6))
    cov6[:, [0, 3, 5]] = sigma_m**2
    return Candidates(xyz, cov6, np.arange(n), np.arange(n), np.zeros(n, np.uint8),
                      np.arange(n))


def radar_cov(n, sigma_rac=(0.5, 0.3, 1.5)):
    jac = jacobian_from_angles(np.full(n, HEADING_DEG), np.full(n, INCIDENCE_DEG))
    return jac @ np.diag(np.square(sigma_rac)) @ np.swapaxes(jac, 1, 2), jac


def test_kernel_equals_brute_force_where_the_gate_keeps_the_truth():
    rng = np.random.default_rng(3)
    cand_xyz = rng.uniform(0, 60, (30000, 3))
    candidates = isotropic_candidates(cand_xyz)
    n = 300
    truth = rng.integers(0, len(cand_xyz), n)
    cov, _ = radar_cov(n)
    noise = np.einsum("nij,nj->ni", np.linalg.cholesky(cov + 0.01 * np.eye(3)),
                      rng.normal(size=(n, 3)))
    mu = cand_xyz[truth] + noise
    scatterers = Scatterers(tuple(f"P{k}" for k in range(n)), mu, cov)
    links = link(scatterers, candidates)
    chi2_gate = chi2.ppf(0.999, 3)
    checked = 0
    for k in range(n):
        q_c = np.eye(3) * 0.01
        if mahalanobis2(mu[k], cov[k], cand_xyz[truth[k]], q_c) > chi2_gate:
            continue  # the gate drops the truth: brute force may differ there
        b = bhattacharyya_distance(mu[k], cov[k], cand_xyz, q_c)  # every candidate, no gate
        assert links.candidate[k] == int(np.argmin(b))
        assert links.bhattacharyya[k] == pytest.approx(b.min(), rel=1e-9)
        d2 = mahalanobis2(mu[k], cov[k], cand_xyz, q_c)
        assert links.n_candidates[k] == int((d2 <= chi2_gate).sum())
        checked += 1
    assert checked > 0.95 * n


def test_finds_the_candidate_metres_away_along_the_long_axis():
    """A cigar 1.5 m (1σ) along cross range: the right candidate lies 3 m away along it,
    a decoy 1.5 m away across it (3σ in range).  Bhattacharyya links the far one;
    Euclidean and look-direction the decoy."""
    cov, jac = radar_cov(1)
    mu = np.array([[100.0, 200.0, 10.0]])
    along = jac[0, :, 2]  # cross-range direction
    across = jac[0, :, 0]  # range direction
    cand = np.array([mu[0] + 3.0 * along, mu[0] + 1.5 * across])
    candidates = isotropic_candidates(cand)
    scatterers = Scatterers(("P",), mu, cov)
    assert link(scatterers, candidates).candidate[0] == 0
    assert link(scatterers, candidates, method="euclidean").candidate[0] == 1
    look = jac[:, :, 0]
    ps = Scatterers(("P",), mu, cov, look=look)
    # the decoy lies on the line of sight through the scatterer: the look baseline takes it
    assert link(ps, candidates, method="look").candidate[0] == 1


def test_unlinked_reasons_and_runner_up():
    cov, _ = radar_cov(3)
    cand = np.array([[0.0, 0, 0], [0.3, 0, 0], [50.0, 50, 50]])
    candidates = Candidates(cand, cov6_from_matrix(np.tile(np.eye(3) * 0.01, (3, 1, 1))),
                            np.array([0, 0, 1]), np.array([5, 5, 6]),
                            np.full(3, Surface.ROOF, np.uint8), np.arange(3))
    mu = np.array([[0.1, 0, 0], [25.0, 25, 25], [5000.0, 0, 0]])
    links = link(Scatterers(("a", "b", "c"), mu, cov), candidates)
    assert links.status.tolist() == ["linked", "unlinked", "unlinked"]
    assert links.reason.tolist() == ["", "no_candidate_in_gate", "outside_candidate_extent"]
    # candidates 0 and 1 are both roof of building 5: no runner-up from another surface
    assert links.runner_up[0] == -1 and np.isnan(links.runner_up_bhattacharyya[0])
    assert np.isnan(links.xyz[1]).all() and links.object_id[1] == -1
    # make candidate 1 a facade: it becomes the runner-up, with its B and the margin
    facade = Candidates(candidates.xyz, candidates.cov6, np.array([0, 1, 2]),
                        candidates.object_id,
                        np.array([Surface.ROOF, Surface.FACADE, Surface.ROOF], np.uint8),
                        candidates.source)
    links = link(Scatterers(("a",), mu[:1], cov[:1]), facade)
    assert links.candidate[0] == 0 and links.runner_up[0] == 1
    expected = bhattacharyya_distance(mu[0], cov[0], cand[1], np.eye(3) * 0.01)
    assert links.runner_up_bhattacharyya[0] == pytest.approx(expected, rel=1e-9)
    assert links.margin[0] == pytest.approx(expected - links.bhattacharyya[0], rel=1e-9)


def test_thread_count_does_not_change_results():
    import numba

    rng = np.random.default_rng(4)
    candidates = isotropic_candidates(rng.uniform(0, 40, (20000, 3)))
    n = 500
    cov, _ = radar_cov(n)
    scatterers = Scatterers(tuple(map(str, range(n))), rng.uniform(5, 35, (n, 3)), cov)
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = link(scatterers, candidates)
        numba.set_num_threads(max(before, 2))
        two = link(scatterers, candidates)
    finally:
        numba.set_num_threads(before)
    assert (one.candidate == two.candidate).all() and (one.runner_up == two.runner_up).all()
    assert np.array_equal(one.bhattacharyya, two.bhattacharyya, equal_nan=True)


def _link_columns(links):
    return (links.candidate, links.runner_up, links.bhattacharyya, links.mahalanobis2,
            links.runner_up_bhattacharyya, links.n_candidates)


@pytest.mark.parametrize("method", ["bhattacharyya", "mahalanobis", "euclidean", "look"])
def test_grid_cell_does_not_change_results(method):
    # the grid only decides which candidates are visited, and in which order: winner,
    # runner-up (many groups, random covariances: the skipped logarithms of B included)
    # and counts must not move by one bit between cell sizes
    rng = np.random.default_rng(11)
    p = 30000
    xyz = rng.uniform([0, 0, 0], [60, 60, 20], (p, 3))
    a = rng.normal(size=(p, 3, 3)) * 0.15
    cov6 = cov6_from_matrix(a @ np.swapaxes(a, 1, 2) + np.eye(3) * 1e-3)
    candidates = Candidates(xyz, cov6, rng.integers(-1, 50, p), rng.integers(-1, 12, p),
                            rng.integers(0, 4, p).astype(np.uint8), np.arange(p))
    n = 2000
    cov, jac = radar_cov(n)
    xyz = rng.uniform([5, 5, 2], [55, 55, 18], (n, 3))
    scatterers = Scatterers(tuple(map(str, range(n))), xyz, cov, look=jac[:, :, 0])
    runs = [link(scatterers, candidates, method=method, cell_m=cell)
            for cell in (None, 0.3, 1.0, 2.5)]
    assert (runs[0].n_candidates > 5).mean() > 0.9  # a real competition in most gates
    assert (runs[0].runner_up >= 0).mean() > 0.5
    for other in runs[1:]:
        for a_column, b_column in zip(_link_columns(runs[0]), _link_columns(other)):
            assert np.array_equal(a_column, b_column, equal_nan=a_column.dtype.kind == "f")


@pytest.mark.parametrize("bad, message", [
    ("nan", "NaN"), ("singular", "not positive definite"), ("asymmetric", "not symmetric")])
def test_bad_scatterer_covariances_are_refused(bad, message):
    cov, _ = radar_cov(2)
    if bad == "nan":
        cov[1, 0, 0] = np.nan
    elif bad == "singular":
        cov[1] = np.diag([1.0, 1.0, 0.0])
    else:
        cov[1, 0, 1] += 0.5
    with pytest.raises(InputError) as err:
        link(Scatterers(("a", "b"), np.zeros((2, 3)), cov), isotropic_candidates(np.ones((4, 3))))
    one_line(err, "'b'", message)


def test_options_and_frames_are_checked():
    import pyproj

    cov, _ = radar_cov(1)
    candidates = isotropic_candidates(np.ones((4, 3)))
    ps = Scatterers(("a",), np.zeros((1, 3)), cov)
    with pytest.raises(InputError) as err:
        link(ps, candidates, method="closest")
    one_line(err, "method", "bhattacharyya")
    with pytest.raises(InputError):
        link(ps, candidates, gate_probability=1.0)
    with pytest.raises(InputError) as err:
        link(ps, candidates, method="look")
    one_line(err, "line of sight")
    rd = Candidates(*(getattr(candidates, k) for k in ("xyz", "cov6", "facet_id", "object_id",
                                                       "surface", "source")),
                    crs=pyproj.CRS("EPSG:28992"))
    with pytest.raises(CrsError) as err:
        link(Scatterers(("a",), np.zeros((1, 3)), cov, crs=pyproj.CRS("EPSG:32631")), rd)
    one_line(err, "transform")


# ----------------------------------------------------------------- planted truth, the sample


@pytest.fixture(scope="module")
def sample_points():
    return read_lidar(SAMPLE / "delft_lidar.laz")


@pytest.fixture(scope="module")
def sample_facets(sample_points):
    return extract_facets(sample_points)


def plant_scatterers(rng, per_facet=6, edge_margin_m=0.5, sigma_rac=(0.5, 0.3, 1.5),
                     facade_band_m=None):
    """Phase centres on the true facets the sensor sees (roofs, facing facades, ground),
    at least ``edge_margin_m`` inside their outlines (facade ones within ``facade_band_m``
    above the facade's foot when given: the dihedral zone), and scatterer positions drawn
    from N(truth, Q) with Q from Table I."""
    truth = json.loads((SAMPLE / "truth.json").read_text())
    scene = load_truth_scene(SAMPLE / "truth.json")
    look = jacobian_from_angles(HEADING_DEG, INCIDENCE_DEG)[0, :, 0]
    points, objects, surfaces, facet_ids = [], [], [], []
    for column, facet in enumerate(truth["facets"]):
        if np.asarray(facet["normal"]) @ look >= -0.05:  # back-facing
            continue
        ring = np.asarray(facet["polygon"])
        count = 4 * per_facet if facet["surface"] == "ground" else per_facet
        # uniform in the facet's bounding box on its plane, kept when well inside
        origin = ring.mean(axis=0)
        _, _, axes = np.linalg.svd(ring - origin)
        flat = (ring - origin) @ axes[:2].T
        trial = rng.uniform(flat.min(axis=0), flat.max(axis=0), (4000, 2))
        xyz = origin + trial @ axes[:2]
        on_facet = scene.distance_m(xyz)[:, column] < 1e-6
        if facade_band_m is not None and facet["surface"] == "facade":
            on_facet &= xyz[:, 2] <= ring[:, 2].min() + facade_band_m
        inside = xyz[on_facet]
        ring_2d = shapely.LinearRing(flat)
        keep = [p for p, q in zip(inside, trial[on_facet])
                if ring_2d.distance(shapely.Point(q)) >= edge_margin_m][:count]
        points += keep
        objects += [facet["object_id"]] * len(keep)
        surfaces += [facet["surface"]] * len(keep)
        facet_ids += [facet["facet_id"]] * len(keep)
    truth_xyz = np.array(points)
    n = len(truth_xyz)
    cov, _ = radar_cov(n, sigma_rac)
    noise = np.einsum("nij,nj->ni", np.linalg.cholesky(cov), rng.normal(size=(n, 3)))
    return (truth_xyz, truth_xyz + noise, cov, np.array(objects), np.array(surfaces),
            np.array(facet_ids))


def test_planted_truth_ellipsoid_link_beats_euclidean(sample_points, sample_facets):
    """The paper's figure-1 argument on the sample scene: ~1,500 phase centres on roofs,
    ground and the lower 4 m of the facades the sensor sees (the facade-ground dihedral
    zone), σ (r, a, c) = (0.5, 0.3, 1.5) m as for the church PS.  Bhattacharyya links
    ≥ 95 % to the right object; the Euclidean baseline is clearly worse on the facades,
    where the long, shallow ellipsoid axis makes the ground look nearer.

    Measured (seeds 5 and 9): Bhattacharyya 96.2 / 96.1 %, Euclidean 93.2 / 93.3 %;
    facades 93.9 / 93.6 % against 87.2 / 86.8 %.
    """
    rng = np.random.default_rng(5)
    _, mu, cov, true_object, true_surface, true_facet = plant_scatterers(
        rng, per_facet=40, facade_band_m=4.0)
    facade = true_surface == "facade"
    assert facade.sum() >= 500 and (true_surface == "roof").sum() >= 500
    scene = load_truth_scene(SAMPLE / "truth.json")
    candidates = candidates_from(sample_points, sample_facets)
    scatterers = Scatterers(tuple(map(str, range(len(mu)))), mu, cov, crs=sample_points.crs)
    score = {method: score_links(link(scatterers, candidates, method=method), true_object,
                                 scene, true_facet)
             for method in ("bhattacharyya", "euclidean")}
    ellipsoid, euclidean = score["bhattacharyya"], score["euclidean"]
    assert ellipsoid.share_right >= 0.95
    assert ellipsoid.right[facade].mean() >= 0.92
    assert euclidean.right[facade].mean() <= ellipsoid.right[facade].mean() - 0.05
    assert euclidean.share_right <= ellipsoid.share_right - 0.02


def test_facade_scatterers_link_to_reconstructed_walls(sample_points, sample_facets):
    """Walls with no LiDAR point: their scatterers link to the reconstructed facade."""
    truth = json.loads((SAMPLE / "truth.json").read_text())
    look = jacobian_from_angles(HEADING_DEG, INCIDENCE_DEG)[0, :, 0]
    unscanned = [f for f in truth["facets"] if f["surface"] == "facade" and f["n_points"] == 0
                 and np.asarray(f["normal"]) @ look < -0.05]
    assert unscanned, "the sample has visible walls without scan points"
    rng = np.random.default_rng(6)
    centres = np.array([np.asarray(f["polygon"]).mean(axis=0) for f in unscanned])
    cov, _ = radar_cov(len(centres))
    mu = centres + np.einsum("nij,nj->ni", np.linalg.cholesky(cov),
                             rng.normal(size=(len(centres), 3)))
    links = link(Scatterers(tuple(map(str, range(len(mu)))), mu, cov, crs=sample_points.crs),
                 candidates_from(sample_points, sample_facets))
    linked_reconstructed = sample_facets.reconstructed[links.facet_id[links.facet_id >= 0]]
    assert (links.surface == Surface.FACADE).mean() >= 0.9
    assert linked_reconstructed.mean() >= 0.9
    score = score_links(links, np.array([f["object_id"] for f in unscanned]),
                        load_truth_scene(SAMPLE / "truth.json"))
    assert score.right.mean() >= 0.9


def test_facade_scatterers_link_when_the_lidar_has_no_facade_points(sample_points):
    """Every scanned facade point removed: walls exist only as reconstructions from the
    roof outlines, and the facade scatterers still link to them, on the right building."""
    import make_delft

    scene = make_delft.read_scene(SAMPLE / "delft_lidar.laz", SAMPLE / "truth.json")
    surface_of = {f["facet_id"]: f["surface"] for f in scene.truth["facets"]}
    on_facade = np.array([surface_of.get(int(f)) == "facade" for f in scene.truth_facet])
    in_file_order = read_lidar(SAMPLE / "delft_lidar.laz", spatial_sort=False)
    assert np.allclose(scene.xyz, in_file_order.xyz) and on_facade.sum() > 5000
    roofs_and_ground = in_file_order.subset(~on_facade)
    facets = extract_facets(roofs_and_ground)
    assert facets.reconstructed[facets.surface == Surface.FACADE].all()
    rng = np.random.default_rng(7)
    _, mu, cov, true_object, true_surface, true_facet = plant_scatterers(rng, per_facet=8)
    facade = true_surface == "facade"
    links = link(Scatterers(tuple(map(str, range(int(facade.sum())))), mu[facade],
                            cov[facade], crs=sample_points.crs),
                 candidates_from(roofs_and_ground, facets))
    score = score_links(links, true_object[facade], load_truth_scene(SAMPLE / "truth.json"),
                        true_facet[facade])
    assert facade.sum() >= 100
    assert (links.surface == Surface.FACADE).mean() >= 0.85
    assert score.share_right >= 0.9


def test_gate_keeps_every_candidate_for_random_covariances():
    """The column and height pruning never drops a candidate the gate keeps: random SPD
    covariances of all shapes and orientations, counts equal to brute force."""
    rng = np.random.default_rng(12)
    cand_xyz = rng.uniform(0, 30, (20000, 3))
    cand_cov = np.tile(np.eye(3) * 0.04, (len(cand_xyz), 1, 1))
    candidates = Candidates(cand_xyz, cov6_from_matrix(cand_cov), np.arange(len(cand_xyz)),
                            np.arange(len(cand_xyz)), np.zeros(len(cand_xyz), np.uint8),
                            np.arange(len(cand_xyz)))
    n = 200
    a = rng.normal(size=(n, 3, 3)) * rng.uniform(0.1, 1.5, (n, 1, 1))
    cov = a @ np.swapaxes(a, 1, 2) + 0.005 * np.eye(3)
    mu = rng.uniform(3, 27, (n, 3))
    links = link(Scatterers(tuple(map(str, range(n))), mu, cov), candidates)
    gate = chi2.ppf(0.999, 3)
    for k in range(n):
        d2 = mahalanobis2(mu[k], cov[k], cand_xyz, cand_cov)
        assert links.n_candidates[k] == int((d2 <= gate).sum())


@pytest.mark.parametrize("cell_m", [0.5, 1e-310])
def test_visit_order_is_a_permutation_whatever_the_positions(cell_m):
    """Scatterers far outside the candidates, on them, or all at one spot, and a cell
    far too small for the extent: every scatterer is visited once."""

    from pcassoc.association.candidate_grid import build_grid, visit_order

    rng = np.random.default_rng(4)
    candidates = rng.random((50, 3)) * [30.0, 20.0, 5.0] + [84000.0, 447000.0, 0.0]
    if cell_m < 1e-300:
        candidates[:, :2] = candidates[0, :2]  # one column: the grid keeps the tiny cell
    grid = build_grid(candidates, np.tile([0.01, 0, 0, 0.01, 0, 0.01], (50, 1)), cell_m)
    xyz = np.vstack([rng.random((200, 3)) * [40.0, 30.0, 5.0] + [83995.0, 446995.0, 0.0],
                     [[84000.0 + 1e6, 447000.0 - 1e6, 0.0], [-1e300, 1e300, 0.0]],
                     np.repeat(candidates[:1], 5, axis=0)])
    order = visit_order(xyz, grid)
    np.testing.assert_array_equal(np.sort(order), np.arange(len(xyz)))


def test_the_grid_sorts_by_column_then_height():
    # the order of np.lexsort by (column, height), ties in input order, and each
    # column's slot range
    from pcassoc.association import candidate_grid

    rng = np.random.default_rng(5)
    xyz = rng.random((300, 3)) * [12.0, 7.0, 4.0] + [84000.0, 447000.0, 0.0]
    xyz[::3, 2] = 1.0  # ties in height
    grid = candidate_grid.build_grid(xyz, np.tile([0.01, 0, 0, 0.01, 0, 0.01], (300, 1)), 1.5)
    ix = np.floor((xyz[:, 0] - xyz[:, 0].min()) / 1.5).astype(int)
    iy = np.floor((xyz[:, 1] - xyz[:, 1].min()) / 1.5).astype(int)
    column = iy * grid.nx + ix
    np.testing.assert_array_equal(grid.order, np.lexsort((np.arange(300), xyz[:, 2], column)))
    starts = np.searchsorted(np.sort(column), np.arange(grid.nx * grid.ny + 1))
    np.testing.assert_array_equal(grid.column_start, starts)
    np.testing.assert_array_equal(grid.xyz, xyz[grid.order])
