"""Reconstructed walls of terraced houses whose back walls are set back and forth."""

from pathlib import Path

import numpy as np
import pytest

from pcassoc.constants import Surface
from pcassoc.evaluation import load_truth_scene
from pcassoc.facets import FacetParams, extract_facets
from pcassoc.io import read_lidar

STREET = Path(__file__).parents[2] / "samples" / "street"
#: the generator's roof overhang (samples/make_street.py): walls rebuilt from the roof
#: outlines stand at the eaves, this far in front of the true wall
OVERHANG_M = 0.4


@pytest.fixture(scope="module")
def street_facets():
    return extract_facets(read_lidar(STREET / "street_lidar.laz"), FacetParams(seed=0))


#: below this height above the street every wall of the scene is a house's own (the
#: lowest eave is at 5 m): higher up, a rebuilt wall follows the roofs of both neighbours
LOW_M = 3.0


def test_no_reconstructed_wall_stands_in_a_yard(street_facets):
    """Every point sampled on the lower part of a reconstructed wall lies near a true
    wall (the overhang in front of it, and the LiDAR's edge noise): none on a wall drawn
    across the yards of houses set back from their neighbours.  One wall over a whole
    terrace row at one depth stood 1–2 m in front of the set-back houses (a q99 of 1.8 m
    here)."""
    truth = load_truth_scene(STREET / "truth.json")
    walls = np.flatnonzero(truth.surface == Surface.FACADE.label)
    facets = street_facets
    rebuilt = np.flatnonzero(facets.reconstructed & (facets.surface == Surface.FACADE))
    assert len(rebuilt) >= 20
    street_z = float(np.median(facets.centroid[facets.surface == Surface.GROUND, 2]))
    low = np.isin(facets.point_facet, rebuilt) & (facets.point_xyz[:, 2] < street_z + LOW_M)
    sample = np.flatnonzero(low)[::5]
    assert len(sample) > 500
    distance = truth.distance_m(facets.point_xyz[sample])[:, walls].min(axis=1)
    assert np.quantile(distance, 0.99) <= OVERHANG_M + 0.3, np.quantile(distance, 0.99)
