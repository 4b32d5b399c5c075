"""Facets of the two real Amsterdam AHN tiles against the BAG building footprints."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import shapely

from conftest import shared_file
from pcassoc import FacetParams, Surface, extract_facets, read_lidar

# share of class-6 points inside BAG footprints in the raw tiles (data README)
RAW_BUILDING_SHARE = {"ahn_2386_9702": 0.70, "ahn_2397_9705": 0.82}
#: RANSAC seeds the facet shares are averaged over
SEEDS = 6


def _footprints():
    path = shared_file("lidar/ahn_amsterdam/bag_buildings_demo.csv")
    with open(path, newline="") as handle:
        polygons = [shapely.Polygon(json.loads(row["polygon"])) for row in csv.DictReader(handle)]
    return shapely.union_all(shapely.make_valid(shapely.GeometryCollection(polygons)))


@pytest.mark.parametrize("tile", sorted(RAW_BUILDING_SHARE))
def test_building_facets_lie_inside_bag_footprints(tile):
    points = read_lidar(shared_file(f"lidar/ahn_amsterdam/{tile}.laz"), crs="EPSG:7415")
    footprints = _footprints()
    shapely.prepare(footprints)

    def share_inside(xy):
        return float(shapely.contains_xy(footprints, xy[:, 0], xy[:, 1]).mean())

    raw = share_inside(points.xyz[points.classification == 6, :2])
    assert raw == pytest.approx(RAW_BUILDING_SHARE[tile], abs=0.01)

    # RANSAC draws decide a few walls: judge the distribution over seeds, not one draw
    # (with the seeds of the previous, non-tiling seeding, tile 2386 gave a mean of 0.84)
    roof_shares, facade_shares = [], []
    for seed in range(SEEDS):
        facets = extract_facets(points, FacetParams(seed=seed))
        kinds = facets.surface[facets.point_facet]
        on_roofs = (kinds == Surface.ROOF) & (facets.point_source >= 0)
        roof_share = share_inside(facets.point_xyz[on_roofs, :2])
        # roof facets keep the building points that really are buildings: at least raw
        assert roof_share >= raw
        # facade facets (scanned or reconstructed) stand on or inside footprints (walls
        # between roof parts of different heights are inside): centroids within 1 m
        facade_rows = np.flatnonzero(facets.surface == Surface.FACADE)
        facade_shares.append(float(shapely.dwithin(
            shapely.points(facets.centroid[facade_rows, :2]), footprints, 1.0).mean()))
        roof_shares.append(roof_share)
        # ground facets are outside buildings
        ground = (kinds == Surface.GROUND) & (facets.point_source >= 0)
        assert share_inside(facets.point_xyz[ground, :2]) <= 0.01
    print(f"{tile}: raw class-6 share inside BAG {raw:.1%}; roof-facet points "
          f"{np.mean(roof_shares):.1%} ({min(roof_shares):.1%}-{max(roof_shares):.1%}); "
          f"facade centroids within 1 m {np.mean(facade_shares):.1%} "
          f"({min(facade_shares):.1%}-{max(facade_shares):.1%}) over seeds 0-{SEEDS - 1}")
    # measured here (README): roof points 86 % / 94 %, facades 84 % / 95 % (means)
    assert np.mean(roof_shares) >= 0.85 and min(roof_shares) >= 0.83
    assert np.mean(facade_shares) >= 0.82 and min(facade_shares) >= 0.78
