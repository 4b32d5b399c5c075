"""Visibility of candidates: backface and occlusion tests, the height-raster rule, facet
shadow and layover, and a planted-truth scene linked with and without them.

The geometry is boxes (LOD1 houses) made into facets by ``facets_from_surfaces``; the
expected occlusions come from an independent ray–box slab test, not from open3d.
"""

from __future__ import annotations

import numpy as np
import pyproj
import pytest

from conftest import one_line
from pcassoc.association import candidates_from, link
from pcassoc.association.visibility import (
    ORIGIN_GRID_M,
    Occluders,
    facet_visibility,
    line_of_sight,
    los_groups,
    visible_candidates,
)
from pcassoc.constants import Surface
from pcassoc.errors import InputError
from pcassoc.facets.surfaces import ModelSurface, facets_from_surfaces
from pcassoc.sar.covariance import jacobian_from_angles
from pcassoc.types import Candidates, Points, Scatterers

RD = pyproj.CRS("EPSG:7415")
HEADING_DEG, INCIDENCE_DEG = 196.2, 24.2  # the paper's ENVISAT IS2 descending track
#: target → sensor: east-south-east and up (a right-looking descending track looks west)
U = -jacobian_from_angles(HEADING_DEG, INCIDENCE_DEG)[0][:, 0]
X0, Y0 = 85000.0, 447000.0  # RD New


def box(x0, y0, dx, dy, height, object_id, z0=0.0, footprint=True):
    """The surfaces of an axis-aligned box, rings counter-clockwise seen from outside."""
    x1, y1, z1 = x0 + dx, y0 + dy, z0 + height
    rings = {
        Surface.ROOF: [(x0, y0, z1), (x1, y0, z1), (x1, y1, z1), (x0, y1, z1)],
        "south": [(x0, y0, z0), (x1, y0, z0), (x1, y0, z1), (x0, y0, z1)],
        "north": [(x1, y1, z0), (x0, y1, z0), (x0, y1, z1), (x1, y1, z1)],
        "east": [(x1, y0, z0), (x1, y1, z0), (x1, y1, z1), (x1, y0, z1)],
        "west": [(x0, y1, z0), (x0, y0, z0), (x0, y0, z1), (x0, y1, z1)],
    }
    surfaces = [ModelSurface(np.array(ring, dtype=np.float64), object_id=object_id,
                             surface=int(Surface.ROOF if key is Surface.ROOF else Surface.FACADE),
                             name=f"{object_id}-{key if isinstance(key, str) else 'roof'}")
                for key, ring in rings.items()]
    if footprint:  # a LOD1 solid's GroundSurface: facing down, inside the building
        bottom = [(x0, y0, z0), (x0, y1, z0), (x1, y1, z0), (x1, y0, z0)]
        surfaces.append(ModelSurface(np.array(bottom), object_id=object_id,
                                     name=f"{object_id}-bottom"))
    return surfaces


def ground(x0, y0, x1, y1, holes=(), z=0.0):
    ring = np.array([(x0, y0, z), (x1, y0, z), (x1, y1, z), (x0, y1, z)])
    return ModelSurface(ring, tuple(np.array(h) for h in holes), object_id=-1,
                        surface=int(Surface.GROUND), name="ground")


def box_bounds(x0, y0, dx, dy, height, z0=0.0):
    return np.array([x0, y0, z0]), np.array([x0 + dx, y0 + dy, z0 + height])


def slab_hits(origin, u, lo, hi, t_min=0.02):
    """(N,) bool: rays origin + t u (t > t_min) meet the box [lo, hi] (slab test)."""
    with np.errstate(divide="ignore"):
        t1, t2 = (lo - origin) / u, (hi - origin) / u
    near = np.minimum(t1, t2).max(axis=1)
    far = np.maximum(t1, t2).min(axis=1)
    return far >= np.maximum(near, t_min)


def analytic_visible(facets, boxes, backface_cos=0.05, offset_m=0.05):
    """(P,) member visibility by the slab test against every box (independent of open3d)."""
    rows = facets.point_facet
    facing = facets.normal[rows] @ U > backface_cos
    start = facets.point_xyz + offset_m * facets.normal[rows]
    hidden = np.zeros(len(rows), dtype=bool)
    for lo, hi in boxes:
        hidden |= slab_hits(start, U, lo, hi)
    return facing & ~hidden


def facet_named(targets, name):
    return targets.facet_object.index(name)


def points_of(facets):
    """The facets' members as LiDAR points (class 6)."""
    n = len(facets.point_xyz)
    return Points(facets.point_xyz, np.full(n, 6, np.uint8), np.full(n, 0.1),
                  np.zeros(n, np.int32), crs=facets.crs)


def make(surfaces, **kw):
    return facets_from_surfaces(surfaces, crs=RD, spacing_m=0.5, **kw)


# ----------------------------------------------------------------------- backface, occlusion


def test_a_wall_facing_away_is_backfacing_and_one_facing_the_sensor_is_not():
    targets = make(box(X0, Y0, 6, 10, 8, 0, footprint=False))
    facets = targets.facets
    candidates = candidates_from(None, facets)
    vis = visible_candidates(candidates, facets, U, Occluders.from_facets(facets))
    back = {name.split("-")[1]: bool(vis.backfacing[candidates.facet_id == row].all())
            for row, name in enumerate(targets.facet_object)}
    # u = (0.394, -0.114, 0.912): east and south (grazing) faces see the sensor
    assert back == {"roof": False, "south": False, "north": True, "east": False, "west": True}
    # a lone convex box hides nothing of itself: every facing candidate is usable
    assert (vis.usable == ~vis.backfacing).all()
    assert not vis.occluded.any()


def two_boxes(x0=X0, y0=Y0, extra=()):
    """A rear box (8 m high) west of, i.e. behind, a 20 m high front box, 4 m apart; the
    front box is 3 m wider each side (rays drift 1.2 m south on their way over the gap)."""
    rear, front = (x0 + 10, y0, 6, 20, 8), (x0 + 20, y0 - 3, 6, 26, 20)
    targets = make(box(*rear, 0) + box(*front, 1) + list(extra))
    return targets, [box_bounds(*rear), box_bounds(*front)]


def test_a_box_behind_a_box_and_a_roof_behind_a_taller_roof_are_occluded():
    targets, boxes = two_boxes()
    facets = targets.facets
    candidates = candidates_from(None, facets)
    occluders = Occluders.from_facets(facets)
    vis = visible_candidates(candidates, facets, U, occluders)
    on = {name: candidates.facet_id == facet_named(targets, name)
          for name in ("0-east", "1-east", "0-roof", "1-roof", "0-bottom")}
    inside = candidates.xyz[:, 1] > Y0 + 0.5  # where the rays meet the front box
    assert vis.occluded[on["0-east"] & inside].all()  # the rear wall facing the sensor
    assert not vis.occluded[on["1-east"]].any()  # the front wall
    assert not vis.occluded[on["1-roof"]].any()
    rear_roof = vis.occluded[on["0-roof"] & inside]
    # hidden where the ray from x meets the 20 m front box: x > 20 - 12 · tan(θ) · |u_h|/u_x
    x = candidates.xyz[on["0-roof"] & inside, 0] - X0
    reach = 12 / U[2] * U[0]
    assert (rear_roof == (x > 20 - reach)).mean() > 0.97
    assert 0.1 < rear_roof.mean() < 0.4
    assert vis.occluded[on["0-bottom"]].all()  # the footprint, inside the building
    # the whole scene agrees with the independent slab test
    expected = analytic_visible(facets, boxes)
    assert (vis.usable == expected).mean() > 0.995
    counts = vis.counts()
    assert counts["candidates"] == (counts["usable"] + counts["backfacing"]
                                    + counts["occluded_by_mesh"] + counts["occluded_by_raster"])
    assert counts["occluded_by_raster"] == 0 and vis.rays_cast == (~vis.backfacing).sum()


def test_local_origin_keeps_rd_coordinates_exact():
    """The same scene at RD coordinates and near 0: the same verdicts, point for point
    (float32 at x ≈ 85 000 m, y ≈ 447 000 m alone resolves only ~3 cm)."""
    at_rd, _ = two_boxes()
    near_zero, _ = two_boxes(0.0, 0.0)
    verdicts = []
    for targets in (at_rd, near_zero):
        candidates = candidates_from(None, targets.facets)
        occluders = Occluders.from_facets(targets.facets)
        verdicts.append(visible_candidates(candidates, targets.facets, U, occluders))
    assert at_rd.facets.point_xyz[:, 0].min() > 85000  # really at RD coordinates
    np.testing.assert_array_equal(verdicts[0].usable, verdicts[1].usable)
    np.testing.assert_array_equal(verdicts[0].occluded, verdicts[1].occluded)
    occluders = Occluders.from_facets(at_rd.facets)
    # the corner of the 1024 m grid below the scene (a tile computes as the merged scene)
    corner = np.floor(np.array([X0 + 10, Y0 - 3, 0.0]) / ORIGIN_GRID_M) * ORIGIN_GRID_M
    np.testing.assert_array_equal(occluders.origin, corner)
    # a ray grazing a roof edge by 1 cm, at RD coordinates: decided right both ways
    edge = np.array([X0 + 20, Y0 + 10, 20.0])  # the front box's west roof edge
    starts = edge - 5.0 * U + np.array([[0, 0, 0.01], [0, 0, -0.01]])
    assert occluders.mesh_occluded(starts, U).tolist() == [False, True]


def test_free_points_are_tested_on_the_height_raster():
    """A ground point under a tree is hidden, one beside a wall foot is not, one in the
    building's shadow is; ground in the open is seen."""
    building = box(X0 + 20, Y0 + 10, 6, 10, 12, 0, footprint=False)
    facets = make(building).facets
    gx, gy = np.meshgrid(np.arange(X0, X0 + 50, 0.5), np.arange(Y0, Y0 + 40, 0.5))
    ground_xyz = np.column_stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)])
    ground_xyz = ground_xyz[~((ground_xyz[:, 0] > X0 + 20) & (ground_xyz[:, 0] < X0 + 26)
                              & (ground_xyz[:, 1] > Y0 + 10) & (ground_xyz[:, 1] < Y0 + 20))]
    rng = np.random.default_rng(5)
    tree_centre = np.array([X0 + 8, Y0 + 30])
    crown = np.column_stack([tree_centre + rng.uniform(-3, 3, (2000, 2)),
                             rng.uniform(5, 12, 2000)])
    probes = np.array([
        [*(tree_centre - 1.0 * U[:2] / np.linalg.norm(U[:2])), 0.0],  # under the crown
        [X0 + 26.3, Y0 + 15, 0.0],  # 0.3 m in front of the east wall's foot
        [X0 + 19.0, Y0 + 15, 0.0],  # 1 m behind the west wall: the building's shadow
        [X0 + 40.0, Y0 + 5, 0.0],  # in the open
    ])
    xyz = np.concatenate([ground_xyz, crown, probes])
    classes = np.concatenate([np.full(len(ground_xyz), 2), np.full(len(crown), 5),
                              np.full(len(probes), 2)]).astype(np.uint8)
    points = Points(xyz, classes, np.full(len(xyz), 0.1), np.zeros(len(xyz), np.int32), crs=RD)
    candidates = candidates_from(points, facets)
    occluders = Occluders.from_facets(facets, points)
    vis = visible_candidates(candidates, facets, U, occluders)
    probe_rows = np.arange(len(candidates) - 4, len(candidates))
    np.testing.assert_array_equal(candidates.xyz[probe_rows], probes)
    assert vis.occluded[probe_rows].tolist() == [True, False, True, False]
    assert not vis.backfacing[probe_rows].any()
    counts = vis.counts()
    assert counts["occluded_by_raster"] > 0 and vis.raster_rays == len(points)
    # the rule's start distance matters: from the wall foot's own cell, the wall hides it
    assert occluders.raster_occluded(probes[1:2], U, min_distance_m=0.0).tolist() == [True]


def test_results_repeat_and_do_not_depend_on_threads():
    targets, _ = two_boxes()
    facets = targets.facets
    candidates = candidates_from(None, facets)
    occluders = Occluders.from_facets(facets)
    runs = [visible_candidates(candidates, facets, U, occluders, threads=t) for t in (0, 1, 0)]
    for run in runs[1:]:
        np.testing.assert_array_equal(run.usable, runs[0].usable)
        np.testing.assert_array_equal(run.occluded, runs[0].occluded)
    rebuilt = Occluders.from_facets(facets)
    np.testing.assert_array_equal(
        visible_candidates(candidates, facets, U, rebuilt).usable, runs[0].usable)
    from pcassoc.parallel import one_core

    with one_core():  # a Dask worker's job: one raycasting thread, the same verdicts
        np.testing.assert_array_equal(
            visible_candidates(candidates, facets, U, occluders).usable, runs[0].usable)


# ----------------------------------------------------------------------- line of sight


def test_line_of_sight_from_look_vectors_or_angles():
    n = 3
    cov = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
    plain = Scatterers(("a", "b", "c"), np.zeros((n, 3)), cov)
    los = line_of_sight(plain, INCIDENCE_DEG, HEADING_DEG)
    np.testing.assert_allclose(los, np.broadcast_to(-U, (n, 3)), atol=1e-12)
    per_row = line_of_sight(plain, np.array([24.2, 24.2, 40.0]), HEADING_DEG)
    assert per_row[2, 2] == pytest.approx(-np.cos(np.radians(40.0)))
    left = line_of_sight(plain, INCIDENCE_DEG, HEADING_DEG, look_side="left")
    np.testing.assert_allclose(left[:, :2], -los[:, :2], atol=1e-12)  # mirrored across track
    given = Scatterers(("a", "b", "c"), np.zeros((n, 3)), cov, look=per_row)
    np.testing.assert_allclose(line_of_sight(given), per_row, rtol=0, atol=1e-15)  # its own
    groups = los_groups(per_row)
    assert [g[0].tolist() for g in groups] == [[0, 1], [2]]
    np.testing.assert_allclose(groups[0][1], -U, atol=1e-12)
    wide = los_groups(per_row, tolerance_deg=20.0)
    assert [g[0].tolist() for g in wide] == [[0, 1, 2]]


def test_bad_inputs_are_one_line_errors():
    targets, _ = two_boxes()
    facets = targets.facets
    candidates = candidates_from(None, facets)
    occluders = Occluders.from_facets(facets)
    plain = Scatterers(("a",), np.zeros((1, 3)), np.eye(3)[None], source="ps.csv")
    with pytest.raises(InputError) as err:
        line_of_sight(plain)
    one_line(err, "ps.csv", "incidence_deg", "heading_deg")
    with pytest.raises(InputError) as err:
        line_of_sight(plain, 95.0, 196.2)
    one_line(err, "'a'", "incidence")
    bent = Scatterers(("a",), np.zeros((1, 3)), np.eye(3)[None], look=np.array([[0, 0, -2.0]]))
    with pytest.raises(InputError) as err:
        line_of_sight(bent)
    one_line(err, "'a'", "unit vector")
    with pytest.raises(InputError) as err:
        visible_candidates(candidates, facets, -U, occluders)  # the line of sight itself
    one_line(err, "u_to_sensor", "above the horizon")
    with pytest.raises(InputError) as err:
        visible_candidates(candidates, facets, U[:2], occluders)
    one_line(err, "u_to_sensor", "(3,)")
    other = make(box(X0, Y0, 6, 10, 8, 0, footprint=False)).facets  # 5 facets, not 12
    with pytest.raises(InputError) as err:
        visible_candidates(candidates, other, U, occluders)
    one_line(err, "facet", "not among")
    with pytest.raises(InputError) as err:
        visible_candidates(candidates_from(None, other), other, U, occluders)
    one_line(err, "occluders", "Occluders.from_facets")
    with pytest.raises(InputError) as err:  # a raster alone would test no facet
        visible_candidates(candidates, facets, U, Occluders.from_facets(None, points_of(facets)))
    one_line(err, "occluders", "made from 0 facets")
    with pytest.raises(InputError) as err:
        visible_candidates(candidates, facets, U, occluders, backface_cos=2.0)
    one_line(err, "backface_cos")
    with pytest.raises(InputError) as err:
        visible_candidates(candidates, facets, U, occluders, dsm_margin_m=-1.0)
    one_line(err, "dsm_margin_m")
    with pytest.raises(InputError) as err:
        Occluders.from_facets(facets, raster_cell_m=0.0)
    one_line(err, "raster_cell_m")
    with pytest.raises(InputError) as err:
        Occluders.from_facets(None)
    one_line(err, "occluders")
    with pytest.raises(InputError) as err:
        facet_visibility(facets, U, occluders, range_cell_m=0.0, azimuth_cell_m=4.0)
    one_line(err, "range_cell_m")
    with pytest.raises(InputError) as err:
        los_groups(np.zeros((3, 2)))
    one_line(err, "los", "(N, 3)")


# ----------------------------------------------------------------------- per facet


def test_facet_shadow_observable_share_and_layover():
    # ground east of the 20 m front box: within the wall's reach, and beyond it
    targets, boxes = two_boxes(extra=[ground(X0 + 26, Y0, X0 + 56, Y0 + 20),
                                      ground(X0 + 100, Y0, X0 + 120, Y0 + 20)])
    facets = targets.facets
    occluders = Occluders.from_facets(facets)
    fv = facet_visibility(facets, U, occluders, range_cell_m=7.8, azimuth_cell_m=4.0)
    row = {name: facet_named(targets, name) for name in targets.facet_object}
    near, far = len(facets) - 2, len(facets) - 1
    assert fv.n_points.sum() == len(facets.point_xyz)
    assert fv.in_shadow[row["0-east"]] and fv.observable_share[row["0-east"]] == 0.0
    assert fv.in_shadow[row["1-west"]] and not fv.facing[row["1-west"]]
    assert fv.observable_share[row["1-east"]] == 1.0
    assert fv.in_shadow[row["0-bottom"]]
    expected = analytic_visible(facets, boxes)
    roof = facets.point_facet == row["0-roof"]
    assert fv.observable_share[row["0-roof"]] == pytest.approx(expected[roof].mean(), abs=0.02)
    assert 0.5 < fv.observable_share[row["0-roof"]] < 0.95
    # a wall point at height h has the slant range of the ground d = h u_z / u_x ≈ 2.3 h
    # in front of it: the near ground (d ≤ 30 m) meets the wall below 13 m, the far ground
    # (d ≥ 74 m: beyond 20 m of wall plus a 7.8 m range cell, 20 m on the ground) never
    assert fv.layover_share[row["1-east"]] > 13 / 20
    assert fv.layover_share[near] > 0.9
    assert fv.layover_share[far] == 0.0 and fv.observable_share[far] == 1.0
    # the separation decides: nothing is layover when surfaces must be 1 km apart
    apart = facet_visibility(facets, U, occluders, range_cell_m=7.8, azimuth_cell_m=4.0,
                             min_separation_m=1e3)
    assert (apart.n_layover == 0).all()
    assert np.isnan(fv.layover_share[fv.n_visible == 0]).all()
    np.testing.assert_array_equal(apart.n_visible, fv.n_visible)


def test_coplanar_facets_are_not_layover():
    halves = [ground(X0, Y0, X0 + 20, Y0 + 20), ground(X0 + 20, Y0, X0 + 40, Y0 + 20)]
    facets = make(halves).facets
    fv = facet_visibility(facets, U, Occluders.from_facets(facets), range_cell_m=7.8,
                          azimuth_cell_m=4.0)
    assert fv.observable_share.tolist() == [1.0, 1.0]
    assert fv.layover_share.tolist() == [0.0, 0.0]


# ----------------------------------------------------------------------- planted truth


def row_of_houses(rng):
    """Eight narrow LOD1 houses (6 m deep along the look direction, 10 m wide, 8–15 m
    high) 2 m apart at RD coordinates, with their footprints and the ground around."""
    surfaces, boxes, holes = [], [], []
    for k, height in enumerate(rng.uniform(8, 15, 8)):
        x0 = X0 + 8.0 * k
        surfaces += box(x0, Y0, 6, 10, float(height), k)
        boxes.append(box_bounds(x0, Y0, 6, 10, float(height)))
        holes.append([(x0, Y0, 0), (x0, Y0 + 10, 0), (x0 + 6, Y0 + 10, 0), (x0 + 6, Y0, 0)])
    surfaces.append(ground(X0 - 10, Y0 - 10, X0 + 75, Y0 + 20, holes))
    return make(surfaces), boxes


def right_rate(links, truth_facet):
    return float((links.facet_id == truth_facet).mean())


def test_planted_truth_links_better_with_visibility():
    rng = np.random.default_rng(11)
    targets, boxes = row_of_houses(rng)
    facets = targets.facets
    candidates = candidates_from(None, facets)
    occluders = Occluders.from_facets(facets)
    vis = visible_candidates(candidates, facets, U, occluders)
    seen = analytic_visible(facets, boxes)
    assert (vis.usable == seen).mean() > 0.995  # the module agrees with the slab test
    # truth: members the independent test sees, on the houses' walls and roofs that face
    # the sensor within 70° (n · u > 0.34; a wall at grazing incidence returns little)
    rows = facets.point_facet
    strong = (facets.normal[rows] @ U > 0.34) & (facets.object_id[rows] >= 0)
    truth = rng.choice(np.flatnonzero(seen & strong), 800, replace=False)
    n = len(truth)
    jac = jacobian_from_angles(np.full(n, HEADING_DEG), np.full(n, INCIDENCE_DEG))
    cov = jac @ np.diag([0.5**2, 0.3**2, 1.5**2]) @ np.swapaxes(jac, 1, 2)
    noise = np.einsum("nij,nj->ni", np.linalg.cholesky(cov), rng.normal(size=(n, 3)))
    scatterers = Scatterers(tuple(f"P{k}" for k in range(n)), facets.point_xyz[truth] + noise,
                            cov, look=np.broadcast_to(-U, (n, 3)).copy(), crs=RD)
    truth_facet = rows[truth]

    everything = link(scatterers, candidates)
    restricted = link(scatterers, candidates, usable=vis.usable)
    # the same as linking to the usable candidates alone
    keep = np.flatnonzero(vis.usable)
    visible_only = Candidates(candidates.xyz[keep], candidates.cov6[keep],
                              candidates.facet_id[keep], candidates.object_id[keep],
                              candidates.surface[keep], candidates.source[keep], RD)
    np.testing.assert_array_equal(keep[link(scatterers, visible_only).candidate],
                                  restricted.candidate)
    without, with_visibility = right_rate(everything, truth_facet), right_rate(restricted,
                                                                                truth_facet)
    # measured: 71.5 % → 83.0 % (seeds 1, 2, 3: +11.1, +12.9, +9.3 points); the links
    # still wrong are mostly a roof edge taken for the wall below it (same house)
    assert with_visibility >= without + 0.08, (without, with_visibility)
    assert with_visibility > 0.8
    # what visibility removes: links to the back and the neighbours' walls, footprints
    wrong_hidden = ~vis.usable[everything.candidate[everything.candidate >= 0]]
    assert wrong_hidden.mean() > 0.08
    assert restricted.status.tolist() == everything.status.tolist()  # none lost its link
    # no truth removed: the truth member itself, and its facet's members around it, stay
    assert vis.usable[truth].all()
    for t in truth[:50]:
        same = np.flatnonzero(rows == rows[t])
        nearest = same[np.argsort(np.linalg.norm(facets.point_xyz[same] - facets.point_xyz[t],
                                                 axis=1))[:3]]
        assert vis.usable[nearest].sum() >= 2


# ----------------------------------------------------------------------- real city models


@pytest.mark.parametrize("name, crs", [("rotterdam_subset.json", "EPSG:7415"),
                                       ("zurich_subset_lod2.json", None)])
def test_real_lod2_models_hide_footprints_and_keep_roofs(name, crs):
    """Real LOD2 CityJSON (Rotterdam in RD; Zürich in EPSG:2056, x ≈ 2.68·10⁶ m, where
    float32 alone resolves 0.25 m): footprints lie inside closed solids, so the sensor
    sees none of them; roofs face it and are rarely hidden; about half the walls face away."""
    from conftest import shared_file
    from pcassoc.facets.citymodel import read_citymodel

    model = read_citymodel(shared_file(f"citymodels/cjio/{name}"), crs)
    facets = model.facets
    candidates = candidates_from(None, facets)
    occluders = Occluders.from_facets(facets)
    vis = visible_candidates(candidates, facets, U, occluders)
    semantic = np.array(model.facet_semantic)[candidates.facet_id]
    footprint, roof, wall = (semantic == s for s in ("GroundSurface", "RoofSurface",
                                                     "WallSurface"))
    assert footprint.sum() > 1000 and roof.sum() > 1000 and wall.sum() > 1000
    assert vis.occluded[footprint].mean() > 0.98  # measured 0.988 and 0.999 (see below)
    assert vis.usable[roof].mean() > 0.9  # measured 0.937 and 0.936
    assert 0.4 < vis.backfacing[wall].mean() < 0.6  # measured 0.471 and 0.519
    assert 0.0 < vis.occluded[wall].mean() < 0.15  # neighbours hide some walls
    fv = facet_visibility(facets, U, occluders, range_cell_m=7.8, azimuth_cell_m=4.0)
    rows = np.array(model.facet_semantic) == "GroundSurface"
    # real solids are not watertight everywhere: a few members by a wall's foot see out,
    # and half of one Rotterdam house's footprint (some of its walls start 3.4 m up: the
    # solid is open below them)
    assert np.median(fv.observable_share[rows]) == 0.0
    assert fv.in_shadow[rows].mean() > 0.6
    np.testing.assert_array_equal(fv.n_visible, np.bincount(
        candidates.facet_id[vis.usable], minlength=len(facets)))


def test_methods_linked_under_one_visibility_see_the_same_candidates():
    """The tests run once (``tracks``) and a second method linked under them gives what
    a fresh run of that method gives: baselines are scored on the same candidates."""
    from pcassoc.association import link_visible

    rng = np.random.default_rng(5)
    targets, _ = row_of_houses(rng)
    facets = targets.facets
    candidates = candidates_from(None, facets)
    picked = rng.choice(len(facets.point_xyz), 200, replace=False)
    jac = jacobian_from_angles(np.full(200, HEADING_DEG), np.full(200, INCIDENCE_DEG))
    cov = jac @ np.diag([0.5**2, 0.3**2, 1.5**2]) @ np.swapaxes(jac, 1, 2)
    scatterers = Scatterers(tuple(f"P{k}" for k in range(200)),
                            facets.point_xyz[picked] + rng.normal(0, 0.5, (200, 3)), cov,
                            look=np.broadcast_to(-U, (200, 3)).copy(), crs=RD)
    first = link_visible(scatterers, candidates, facets)
    for method in ("mahalanobis", "euclidean", "look"):
        again = link_visible(scatterers, candidates, facets, method=method,
                             tracks=first.tracks)
        fresh = link_visible(scatterers, candidates, facets, method=method)
        assert again.links.candidate.tolist() == fresh.links.candidate.tolist(), method
        usable = first.tracks.groups[0][1].usable
        linked = again.links.candidate[again.links.candidate >= 0]
        assert usable[linked].all(), method  # no baseline link to a hidden candidate
        plain = link(scatterers, candidates, method=method).candidate
        assert not usable[plain[plain >= 0]].all(), method  # the filter matters here
