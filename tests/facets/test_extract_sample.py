"""Planted truth: the facets of the embedded Delft-like sample recover its true planes."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from conftest import REPO
from pcassoc import FacetParams, Surface, extract_facets, read_lidar

SAMPLE = REPO / "samples" / "delft"
MAX_ANGLE_DEG = 2.0
MAX_OFFSET_M = 0.1


@pytest.fixture(scope="module")
def truth():
    return json.loads((SAMPLE / "truth.json").read_text())


@pytest.fixture(scope="module")
def points():
    return read_lidar(SAMPLE / "delft_lidar.laz")


@pytest.fixture(scope="module")
def facets(points):
    return extract_facets(points)


def _matches(facets, truth_facet):
    """Detected facets of the same kind on the true plane (angle, offset at the true centre)."""
    normal = np.array(truth_facet["normal"])
    polygon = np.array(truth_facet["polygon"])
    centre = polygon.mean(axis=0)
    kind = Surface[truth_facet["surface"].upper()]
    angle = np.degrees(np.arccos(np.clip(facets.normal @ normal, -1, 1)))
    offset = facets.normal @ centre + facets.offset_m
    lo, hi = polygon.min(axis=0) - 2.0, polygon.max(axis=0) + 2.0
    inside = np.all((facets.centroid >= lo) & (facets.centroid <= hi), axis=1)
    ok = (facets.surface == kind) & (angle <= MAX_ANGLE_DEG) & (np.abs(offset) <= MAX_OFFSET_M)
    return np.flatnonzero(ok & inside)


def test_every_true_roof_and_facade_is_found(facets, truth):
    missed = [
        (t["facet_id"], t["surface"], t["point_density_per_m2"])
        for t in truth["facets"]
        if t["surface"] in ("roof", "facade") and len(_matches(facets, t)) == 0
    ]
    assert not missed, f"true facets with no detected facet within 2°/0.1 m: {missed}"


def test_facades_the_scan_missed_are_reconstructed(facets, truth):
    for t in truth["facets"]:
        if t["surface"] == "facade" and t["n_points"] == 0:
            found = _matches(facets, t)
            assert facets.reconstructed[found].all(), t["facet_id"]
    # walls with plenty of points are segmented from the scan, not reconstructed
    dense = [t for t in truth["facets"] if t["surface"] == "facade"
             and t["point_density_per_m2"] >= 6]
    assert all(not facets.reconstructed[_matches(facets, t)].all() for t in dense)


def test_ground_facets_follow_the_true_ground(facets, truth):
    ground = next(t for t in truth["facets"] if t["surface"] == "ground")
    normals = facets.normal[facets.surface == Surface.GROUND]
    assert len(normals) > 0
    angle = np.degrees(np.arccos(np.clip(normals @ np.array(ground["normal"]), -1, 1)))
    assert angle.max() <= MAX_ANGLE_DEG


def test_one_detected_object_per_true_building(facets, truth):
    detected = {}
    for t in truth["facets"]:
        if t["surface"] != "roof":
            continue
        ids = set(facets.object_id[_matches(facets, t)].tolist())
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
    np.testing.assert_array_equal(facets.point_xyz[scanned], points.xyz[facets.point_source[scanned]])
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
