"""Wall-base semantics: the wall–ground junctions as dihedral candidates of the building."""

from pathlib import Path

import numpy as np
import pytest
import shapely

from conftest import one_line
from pcassoc.association import candidates_from
from pcassoc.association.wall_base import DEFAULT_DIHEDRAL_BAND_M, MAX_HIDDEN_M, mark_wall_bases
from pcassoc.constants import Surface
from pcassoc.errors import InputError
from pcassoc.facets import extract_facets
from pcassoc.io import read_lidar

BAND = DEFAULT_DIHEDRAL_BAND_M


@pytest.fixture(scope="module")
def sample_points():
    return read_lidar(Path(__file__).parents[2] / "samples" / "delft" / "delft_lidar.laz")


@pytest.fixture(scope="module")
def sample_facets(sample_points):
    return extract_facets(sample_points)


def feet_by_shapely(facets):
    """Per facade facet: its foot as a shapely line (the ring's edges at its lowest
    height), its object, its outward normal, its foot height."""
    out = []
    for row in np.flatnonzero(facets.surface == Surface.FACADE):
        ring = np.asarray(facets.outline[row])
        low = ring[:, 2].min()
        edges = [(p, q) for p, q in zip(ring, np.roll(ring, -1, axis=0))
                 if p[2] <= low + BAND and q[2] <= low + BAND
                 and np.hypot(*(q - p)[:2]) > 1e-3]
        if edges:
            line = shapely.MultiLineString([[p[:2], q[:2]] for p, q in edges])
            out.append((line, facets.object_id[row], facets.normal[row, :2], low))
    return out


def test_the_sample_junctions_are_ground_in_front_of_a_wall_foot(sample_points, sample_facets):
    plain = candidates_from(sample_points, sample_facets, dihedral_band_m=None)
    marked = candidates_from(sample_points, sample_facets)
    changed = marked.surface != plain.surface
    dihedral = marked.surface == Surface.DIHEDRAL
    curb = marked.surface == Surface.CURB  # ground at steps (test_curbs.py), the street's
    assert np.array_equal(changed, dihedral | curb)
    assert (plain.surface[curb] == Surface.GROUND).all()
    assert (marked.object_id[curb] == -1).all()
    # only ground and facade candidates become dihedrals, and only they change object
    assert set(plain.surface[dihedral].tolist()) <= {Surface.GROUND, Surface.FACADE}
    assert np.array_equal(marked.object_id != plain.object_id,
                          dihedral & (plain.object_id != marked.object_id))
    assert np.array_equal(marked.facet_id, plain.facet_id)
    assert (marked.object_id[dihedral] >= 0).all()
    feet = feet_by_shapely(sample_facets)
    ground = np.flatnonzero(dihedral & (plain.surface == Surface.GROUND))
    assert len(ground) > 200
    points = shapely.points(marked.xyz[ground, :2])
    all_ground = np.flatnonzero(plain.surface == Surface.GROUND)
    all_points = shapely.points(plain.xyz[all_ground, :2])
    # each one within the band of a foot of a wall of the object it got, the band starting
    # where the ground in front of the foot starts (bounded here by the median over 0.5 m
    # pieces of the foot of the nearest ground point in front: no less than the strip
    # pcassoc skips)
    near_own = np.zeros(len(ground), bool)
    for line, obj, normal, low in feet:
        d = shapely.distance(line, all_points)
        ahead = ((plain.xyz[all_ground, :2] - np.asarray(line.centroid.coords)[0]) @ normal
                 > -0.1 * BAND) & (d <= BAND + MAX_HIDDEN_M)
        start = 0.0
        if ahead.any():
            piece = np.floor(shapely.line_locate_point(
                shapely.line_merge(line), all_points[ahead]) / 0.5)
            start = np.median([d[ahead][piece == k].min() for k in np.unique(piece)])
        close = (shapely.distance(line, points) <= BAND + start + 1e-9) & (
            np.abs(marked.xyz[ground, 2] - low) <= 2 * BAND)
        near_own |= close & (marked.object_id[ground] == obj)
    assert near_own.all()
    # and ground points far from every foot stay the street's
    untouched = all_ground
    far = np.ones(len(untouched), bool)
    pts = all_points
    for line, _, _, _ in feet:
        far &= shapely.distance(line, pts) > BAND + MAX_HIDDEN_M + 1e-6
    assert far.sum() > 1000
    # (ground, or curb: the street's steps)
    assert np.isin(marked.surface[untouched[far]], (Surface.GROUND, Surface.CURB)).all()
    assert (marked.object_id[untouched[far]] == -1).all()


def test_the_junction_band_is_a_length():
    with pytest.raises(InputError) as error:
        mark_wall_bases(None, None, band_m=0.0)
    assert one_line(error) == "dihedral band: expected a width > 0 m, got 0.0"


def test_a_gate_that_reaches_a_wall_but_none_of_its_points_says_so():
    """A 10 m × 6 m wall (the plane x = 0, facing east) sampled only on its lower metre,
    a ground point far away; a thin gate 0.3 m in front of the wall at 4 m height holds
    no candidate but crosses the wall (its plane is 0.3 m off, 2 sigmas of 0.15 m across
    it: within sqrt(χ²₃(0.999)) = 4.03), one 0.8 m in front does not (5.3 sigmas)."""
    from pcassoc.association import link
    from pcassoc.types import Candidates, Scatterers, Walls

    ring = np.array([[0.0, 0.0, 0.0], [0.0, 10.0, 0.0], [0.0, 10.0, 6.0], [0.0, 0.0, 6.0]])
    walls = Walls(np.array([0]), np.array([0]), np.array([[1.0, 0.0, 0.0]]), np.array([0.0]),
                  (ring,))
    y, z = np.meshgrid(np.arange(0.25, 10, 0.5), [0.25, 0.75])
    wall_points = np.column_stack([np.zeros(y.size), y.ravel(), z.ravel()])
    xyz = np.vstack([wall_points, [[30.0, 5.0, 0.0]]])
    p = len(xyz)
    cov6 = np.tile([0.01, 0, 0, 0.01, 0, 0.01], (p, 1))
    candidates = Candidates(xyz, cov6, np.zeros(p, int), np.zeros(p, int),
                            np.full(p, Surface.FACADE, np.uint8), np.arange(p), walls=walls)
    # thin across the wall (x), long along it (y), 0.3 m tall
    cov = np.diag([0.15**2, 1.0, 0.3**2])
    ps = Scatterers(("near", "far"), np.array([[0.3, 5.0, 4.0], [0.8, 5.0, 4.0]]),
                    np.stack([cov, cov]))
    links = link(ps, candidates)
    assert links.status.tolist() == ["unlinked", "unlinked"]
    assert links.reason.tolist() == ["wall_in_gate_without_candidates", "no_candidate_in_gate"]


def test_the_nearest_of_each_piece_is_the_first_of_a_stable_sort(monkeypatch):
    # the reference: a plain stable sort by (key, distance), first row of each key;
    # distances drawn from a few values, so that ties are many
    from pcassoc.association import wall_base

    rng = np.random.default_rng(4)
    key = rng.integers(0, 500, 20_000)
    distance = rng.integers(0, 6, 20_000) * 0.25
    order = sorted(range(len(key)), key=lambda r: (key[r], distance[r]))
    expected = [r for k, r in enumerate(order) if k == 0 or key[r] != key[order[k - 1]]]
    assert wall_base._nearest_of_each(key, distance).tolist() == expected
    monkeypatch.setattr(wall_base, "_MAX_KEYS", 100)  # the sorted path of sparse keys
    assert wall_base._nearest_of_each(key, distance).tolist() == expected
    assert wall_base._nearest_of_each(key[:0], distance[:0]).tolist() == []
