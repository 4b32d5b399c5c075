"""Planted truth: the facets of the embedded Delft-like sample recover its true planes.

Every roof and facade facet found is matched to the true facets of ``truth.json`` by this
file's own geometry (never by pcassoc's scoring): it matches a true facet of its surface
when its normal lies within ``MATCH_ANGLE_DEG`` of the true normal and most of its member
points lie on the true plane (within the generator's 4-sigma noise truncation) and on the
true polygon (within ``MEMBER_MARGIN_M`` in the plane).  Of the facets matching a true
facet, the one covering most of its polygon is the facet that recovers it; the others are
splits.  A facet matching no true facet is spurious.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass

import numpy as np
import pytest
import shapely

from conftest import REPO
from pcassoc import FacetParams, Facets, Surface, extract_facets, read_lidar

SAMPLE = REPO / "samples" / "delft"
#: A found facet's normal within this angle of a true facet's, and ...
MATCH_ANGLE_DEG = 2.0
#: ... at least this share of its members within NOISE_SIGMAS of the true facet's noise
#: sigma of its plane (the generator truncates the noise there) and within MEMBER_MARGIN_M
#: of its polygon in the plane.
MIN_MEMBER_SHARE = 0.5
NOISE_SIGMAS = 4.0
MEMBER_MARGIN_M = 0.5
#: The facet recovering a true facet: plane within this distance at the true centre.
MAX_OFFSET_M = 0.1
#: Bounds just above the measured worst errors of the recovering facets per surface:
#: normal (degrees) and plane at the true facet's centre (m).
WORST_ERRORS = {"roof": (0.3, 0.005), "facade": (0.7, 0.05)}
#: The measured splits (further pieces of a recovered true facet) and spurious facets
#: (matching no true facet), per surface.  The splits are four small scanned patches of
#: walls also rebuilt from the roof outlines.  A spurious facade would be, e.g., a wall
#: rebuilt along a hip of the tower's steep spire, where the other roof face falls away.
MAX_SPLITS = {"roof": 0, "facade": 4}
MAX_SPURIOUS = {"roof": 0, "facade": 0}
KINDS = ("roof", "facade")


@pytest.fixture(scope="module")
def truth():
    return json.loads((SAMPLE / "truth.json").read_text())


@pytest.fixture(scope="module")
def points():
    return read_lidar(SAMPLE / "delft_lidar.laz")


@pytest.fixture(scope="module")
def facets(points):
    return extract_facets(points)


@pytest.fixture(scope="module")
def matching(facets, truth):
    return _classify(facets, truth)


@dataclass(frozen=True)
class Matching:
    """Found facets against the true ones: ``pieces[true id]`` lists the rows of the found
    facets matching it, the recovering one first; ``spurious`` the rows matching none."""

    pieces: dict[int, list[int]]
    spurious: list[int]

    def splits(self) -> list[int]:
        return [row for rows in self.pieces.values() for row in rows[1:]]


def _plane_axes(normal: np.ndarray) -> np.ndarray:
    """(2, 3) orthonormal in-plane axes of a plane with this unit normal."""
    helper = np.array([0.0, 0.0, 1.0]) if abs(normal[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(normal, helper)
    u /= np.linalg.norm(u)
    return np.stack([u, np.cross(normal, u)])


def _classify(facets: Facets, truth: dict) -> Matching:
    """Match every roof and facade facet found to the true facets (see the module's text)."""
    true_facets = [t for t in truth["facets"] if t["surface"] in KINDS]
    pieces: dict[int, list[tuple[float, int]]] = {t["facet_id"]: [] for t in true_facets}
    spurious = []
    for row in np.flatnonzero(np.isin(facets.surface, [Surface.ROOF, Surface.FACADE])):
        kind = Surface(facets.surface[row]).name.lower()
        members = facets.point_xyz[facets.point_facet == row]
        best_share, best = 0.0, None
        for t in true_facets:
            normal = np.array(t["normal"])
            angle = np.degrees(np.arccos(np.clip(facets.normal[row] @ normal, -1, 1)))
            if t["surface"] != kind or angle > MATCH_ANGLE_DEG:
                continue
            axes = _plane_axes(normal)
            polygon = shapely.Polygon(np.array(t["polygon"]) @ axes.T)
            across = np.abs(members @ normal + t["offset_m"])
            along = shapely.distance(polygon, shapely.points(members @ axes.T))
            share = np.mean((across <= NOISE_SIGMAS * t["noise_sigma_m"])
                            & (along <= MEMBER_MARGIN_M))
            if share >= MIN_MEMBER_SHARE and share > best_share:
                outline = shapely.make_valid(shapely.Polygon(facets.outline[row] @ axes.T))
                best_share, best = share, (t["facet_id"], outline.intersection(polygon).area)
        if best is None:
            spurious.append(int(row))
        else:
            pieces[best[0]].append((best[1], int(row)))
    ranked = {tid: [row for _, row in sorted(found, reverse=True)]
              for tid, found in pieces.items()}
    return Matching(ranked, spurious)


def _recovery_errors(facets: Facets, truth: dict, matching: Matching) -> dict[int, tuple]:
    """Normal error (degrees) and plane distance at the true centre (m) of the facet
    recovering each true facet that has one."""
    errors = {}
    for t in truth["facets"]:
        rows = matching.pieces.get(t["facet_id"])
        if rows:
            row = rows[0]
            centre = np.array(t["polygon"]).mean(axis=0)
            angle = np.degrees(np.arccos(np.clip(facets.normal[row] @ t["normal"], -1, 1)))
            errors[t["facet_id"]] = (angle, abs(facets.normal[row] @ centre + facets.offset_m[row]))
    return errors


def _count(facets: Facets, rows: list[int]) -> dict[str, int]:
    labels = [Surface(facets.surface[row]).name.lower() for row in rows]
    return {kind: labels.count(kind) for kind in KINDS}


def _check_splits_and_spurious(facets: Facets, matching: Matching) -> None:
    splits, spurious = _count(facets, matching.splits()), _count(facets, matching.spurious)
    for kind in KINDS:
        assert splits[kind] <= MAX_SPLITS[kind], (
            f"{splits[kind]} {kind} splits, at most {MAX_SPLITS[kind]}: {matching.pieces}")
        assert spurious[kind] <= MAX_SPURIOUS[kind], (
            f"{spurious[kind]} spurious {kind}s, at most {MAX_SPURIOUS[kind]}: "
            f"rows {matching.spurious}")


def _with_wall(facets: Facets, corners: np.ndarray, spacing_m: float = 0.5) -> Facets:
    """The facets plus one vertical rectangular wall of members sampled every
    ``spacing_m`` on these (4, 3) corners: bottom first to second, then up to the third;
    its normal is (second - first) × up."""
    along = corners[1] - corners[0]
    normal = np.cross(along, [0.0, 0.0, 1.0])
    normal /= np.linalg.norm(normal)
    height = corners[2, 2] - corners[1, 2]
    s, z = np.meshgrid(np.arange(0, 1, spacing_m / np.linalg.norm(along)),
                       np.arange(0, height, spacing_m))
    members = corners[0] + s.reshape(-1, 1) * along + z.reshape(-1, 1) * [0.0, 0.0, 1.0]
    p = len(members)
    wall = Facets(
        facet_id=np.array([0]), object_id=np.array([-1]),
        surface=np.array([Surface.FACADE], dtype=facets.surface.dtype),
        normal=normal[None], offset_m=np.array([-normal @ corners[0]]),
        centroid=corners.mean(axis=0)[None], area_m2=np.array([np.linalg.norm(along) * height]),
        n_points=np.array([p]), rmse_m=np.array([0.05]), reconstructed=np.array([True]),
        outline=(corners,), point_xyz=members, point_facet=np.zeros(p, dtype=np.int64),
        point_cov=np.broadcast_to(0.0025 * np.eye(3), (p, 3, 3)).copy(),
        point_source=np.full(p, -1), crs=facets.crs)
    return Facets.concatenate([facets, wall])


def _true_facade(truth: dict, facet_id: int) -> dict:
    return next(t for t in truth["facets"] if t["facet_id"] == facet_id)


def test_every_true_roof_and_facade_is_recovered(facets, truth, matching):
    errors = _recovery_errors(facets, truth, matching)
    missed = [(t["facet_id"], t["surface"], t["point_density_per_m2"])
              for t in truth["facets"] if t["surface"] in KINDS and t["facet_id"] not in errors]
    assert not missed, f"true facets no found facet recovers: {missed}"
    far = {tid: e for tid, e in errors.items() if e[1] > MAX_OFFSET_M}
    assert not far, f"recovering facets off the true plane at its centre: {far}"


@pytest.mark.parametrize("kind", KINDS)
def test_worst_recovery_errors(facets, truth, matching, kind):
    errors = _recovery_errors(facets, truth, matching)
    angle, offset = np.array([errors[t["facet_id"]] for t in truth["facets"]
                              if t["surface"] == kind and t["facet_id"] in errors]).T
    worst_angle_deg, worst_offset_m = WORST_ERRORS[kind]
    assert angle.max() <= worst_angle_deg, angle.max()
    assert offset.max() <= worst_offset_m, offset.max()


def test_splits_and_spurious_facets_are_bounded(facets, matching):
    _check_splits_and_spurious(facets, matching)


#: Walls fabricated on the nave's long south wall (true facet 1), from its first corner
#: (west end, on the ground): shift of the wall's first corner and its far top corner
#: from there, m.  One runs through the nave at 45° to its walls and lies on no true
#: facet; the other is a 3 m by 3 m patch in the south wall's plane, a further piece of it.
EXTRA_WALLS = {
    "spurious": ([10.0, 0.0, 0.0], [6.0, 6.0, 8.0]),
    "splits": ([20.0, 0.0, 2.0], [3.0, 0.0, 3.0]),
}


@pytest.mark.parametrize("role", EXTRA_WALLS)
def test_one_extra_wall_fails_the_bound(facets, truth, matching, role):
    shift, (dx, dy, dz) = EXTRA_WALLS[role]
    start = np.array(_true_facade(truth, 1)["polygon"][0]) + shift
    corners = start + np.array([[0, 0, 0], [dx, dy, 0], [dx, dy, dz], [0, 0, dz]])
    more = _with_wall(facets, corners)
    extra = _classify(more, truth)
    row = len(facets)
    if role == "spurious":
        assert extra == Matching(matching.pieces, matching.spurious + [row])
    else:
        assert extra == Matching({**matching.pieces, 1: matching.pieces[1] + [row]},
                                 matching.spurious)
    with pytest.raises(AssertionError, match=role):
        _check_splits_and_spurious(more, extra)


def test_facades_the_scan_missed_are_reconstructed(facets, truth, matching):
    for t in truth["facets"]:
        if t["surface"] == "facade" and t["n_points"] == 0:
            assert facets.reconstructed[matching.pieces[t["facet_id"]]].all(), t["facet_id"]
    # walls with plenty of points are segmented from the scan, not reconstructed
    dense = [t for t in truth["facets"] if t["surface"] == "facade"
             and t["point_density_per_m2"] >= 6]
    assert all(not facets.reconstructed[matching.pieces[t["facet_id"]]].all() for t in dense)


def test_ground_facets_follow_the_true_ground(facets, truth):
    ground = next(t for t in truth["facets"] if t["surface"] == "ground")
    normals = facets.normal[facets.surface == Surface.GROUND]
    assert len(normals) > 0
    angle = np.degrees(np.arccos(np.clip(normals @ np.array(ground["normal"]), -1, 1)))
    assert angle.max() <= MATCH_ANGLE_DEG


def test_one_detected_object_per_true_building(facets, truth, matching):
    detected = {}
    for t in truth["facets"]:
        if t["surface"] != "roof":
            continue
        ids = set(facets.object_id[matching.pieces[t["facet_id"]]].tolist())
        detected.setdefault(t["object_id"], set()).update(ids)
    assert all(len(ids) == 1 for ids in detected.values()), detected
    flat = [next(iter(ids)) for ids in detected.values()]
    assert len(set(flat)) == len(flat) == len(truth["objects"])


def test_member_covariances_are_spd_and_thin_across_the_plane(facets):
    cov = facets.point_cov
    np.testing.assert_allclose(cov, np.swapaxes(cov, 1, 2), atol=1e-15)
    values, vectors = np.linalg.eigh(cov)
    assert values.min() > 0
    scanned_roof = (facets.surface[facets.point_facet] == Surface.ROOF)
    # the smallest axis of a roof point's ellipsoid is its facet's normal
    smallest = vectors[scanned_roof, :, 0]
    normals = facets.normal[facets.point_facet[scanned_roof]]
    assert np.abs(np.einsum("ij,ij->i", smallest, normals)).min() > 0.99
    assert (values[scanned_roof, 0] < values[scanned_roof, 1]).all()


def test_member_points_and_sources(facets, points):
    scanned = facets.point_source >= 0
    np.testing.assert_array_equal(facets.point_xyz[scanned],
                                  points.xyz[facets.point_source[scanned]])
    on_reconstructed = facets.reconstructed[facets.point_facet]
    assert scanned[~on_reconstructed].all() and not scanned[on_reconstructed].any()
    # each scanned point belongs to one facet at most
    assert len(np.unique(facets.point_source[scanned])) == scanned.sum()
    # member points lie on their facet's plane
    distance = np.einsum("ij,ij->i", facets.point_xyz, facets.normal[facets.point_facet])
    distance += facets.offset_m[facets.point_facet]
    assert np.abs(distance).max() <= FacetParams().distance_m + 1e-6


def test_same_input_same_facets(points, facets):
    again = extract_facets(points)
    for field in dataclasses.fields(facets):
        a, b = getattr(facets, field.name), getattr(again, field.name)
        if field.name == "outline":
            assert all(np.array_equal(x, y) for x, y in zip(a, b))
        elif isinstance(a, np.ndarray):
            np.testing.assert_array_equal(a, b, err_msg=field.name)


def test_isotropic_covariance_option(points):
    facets = extract_facets(points.subset(points.xyz[:, 0] < points.xyz[:, 0].min() + 60),
                            FacetParams(covariance="isotropic"))
    scanned = facets.point_source >= 0
    expected = points.sigma_m[facets.point_source[scanned]] ** 2
    np.testing.assert_allclose(facets.point_cov[scanned], expected[:, None, None] * np.eye(3))
