"""Walls on building footprints: a planted terrace of two houses with overhanging roofs."""

import numpy as np
import pyproj
import pytest
import shapely

from pcassoc.constants import Surface
from pcassoc.facets import FacetParams, extract_facets
from pcassoc.facets.footprint_walls import footprint_check, footprint_owner
from pcassoc.report import footprints_summary
from pcassoc.types import Footprints, Points

X0, Y0 = 85000.0, 446000.0
OVERHANG_M = 0.4
#: house A: 10 m × 8 m, flat roof at 9 m; house B east of it, sharing the wall x = 10,
#: mono-pitch roof from 7 m at the street (y = 0) up to 8.6 m at y = 8; a shed with no
#: footprint; a footprint with no building points
A = shapely.box(X0, Y0, X0 + 10, Y0 + 8)
B = shapely.box(X0 + 10, Y0, X0 + 20, Y0 + 8)
EMPTY = shapely.box(X0 + 40, Y0, X0 + 46, Y0 + 6)
SHED = (X0 + 26, Y0 + 2, X0 + 32, Y0 + 7)  # xmin, ymin, xmax, ymax, flat at 3.5 m


def b_roof_z(y):
    return 7.0 + 0.2 * (y - Y0)


def _scene(rng: np.random.Generator) -> Points:
    density = 12.0  # points per m²

    def uniform(xmin, ymin, xmax, ymax):
        n = int(density * (xmax - xmin) * (ymax - ymin))
        return np.column_stack([rng.uniform(xmin, xmax, n), rng.uniform(ymin, ymax, n)])

    # roofs overhang the street side (y < Y0) by OVERHANG_M
    a = uniform(X0, Y0 - OVERHANG_M, X0 + 10, Y0 + 8)
    b = uniform(X0 + 10, Y0 - OVERHANG_M, X0 + 20, Y0 + 8)
    shed = uniform(*SHED)
    ground = uniform(X0 - 15, Y0 - 15, X0 + 55, Y0 + 20)
    covered = (shapely.contains_xy(shapely.box(X0, Y0 - OVERHANG_M, X0 + 20, Y0 + 8), *ground.T)
               | shapely.contains_xy(shapely.box(*SHED), *ground.T))
    ground = ground[~covered]
    xyz = np.vstack([
        np.column_stack([a, np.full(len(a), 9.0)]),
        np.column_stack([b, b_roof_z(b[:, 1])]),
        np.column_stack([shed, np.full(len(shed), 3.5)]),
        np.column_stack([ground, np.zeros(len(ground))]),
    ])
    xyz[:, 2] += rng.normal(0.0, 0.03, len(xyz))
    classes = np.r_[np.full(len(a) + len(b) + len(shed), 6), np.full(len(ground), 2)]
    return Points(xyz, classes.astype(np.uint8), np.full(len(xyz), 0.05),
                  np.zeros(len(xyz), np.int32), crs=pyproj.CRS("EPSG:7415"))


@pytest.fixture(scope="module")
def scene():
    points = _scene(np.random.default_rng(7))
    footprints = Footprints(np.array(["A", "B", "EMPTY"], dtype=object), (A, B, EMPTY),
                            pyproj.CRS("EPSG:28992"), "planted")
    return points, footprints, extract_facets(points, FacetParams(), footprints=footprints)


def _object(facets, name):
    return next(k for k, v in facets.object_names.items() if v == name)


def _walls(facets, object_id, built=False):
    """The object's facade facets (``built``: only those not scanned)."""
    return np.flatnonzero((facets.object_id == object_id) & (facets.surface == Surface.FACADE)
                          & (facets.reconstructed | (not built)))


def test_owner_takes_the_overhang_and_the_nearest_footprint():
    xy = np.array([[X0 + 5, Y0 + 4], [X0 + 5, Y0 - 0.3], [X0 + 9.9, Y0 - 0.3],
                   [X0 + 10.2, Y0 - 0.3], [X0 + 5, Y0 - 1.5]])
    assert footprint_owner(xy, (A, B), 1.0).tolist() == [0, 0, 0, 1, -1]


def test_every_footprint_wall_stands_on_its_footprint_edge(scene):
    _, footprints, facets = scene
    for name, polygon in (("A", A), ("B", B)):
        rows = _walls(facets, _object(facets, name))
        assert len(rows)
        boundary = polygon.boundary
        for row in rows:
            members = facets.point_xyz[facets.point_facet == row]
            off = shapely.distance(boundary, shapely.points(members[:, :2]))
            assert off.max() < 1e-6
            # the normal points out of the footprint
            probe = facets.centroid[row, :2] + 0.5 * facets.normal[row, :2]
            assert not polygon.contains(shapely.Point(probe))


def test_street_walls_run_from_the_ground_to_the_roof_at_the_edge(scene):
    _, _, facets = scene
    for name, top in (("A", 9.0), ("B", b_roof_z(Y0))):
        rows = _walls(facets, _object(facets, name))
        street = [r for r in rows if facets.normal[r, 1] < -0.99]
        assert len(street) == 1
        ring = facets.outline[street[0]]
        # the mono-pitch roof's height at the edge (7 m), not at a probe inside it
        assert ring[:, 2].max() == pytest.approx(top, abs=0.1)
        assert ring[:, 2].min() == pytest.approx(0.0, abs=0.1)
        xs = ring[:, 0]
        assert xs.min() == pytest.approx(A.bounds[0] if name == "A" else B.bounds[0], abs=0.01)


def test_the_shared_wall_stands_only_above_the_lower_roof(scene):
    _, _, facets = scene
    on_shared = []
    for name in ("A", "B"):
        for row in _walls(facets, _object(facets, name)):
            ring = facets.outline[row]
            if np.allclose(ring[:, 0], X0 + 10, atol=1e-6):
                on_shared.append((name, row))
    # only A's roof (9 m) stands above B's (7 … 8.6 m) by a storey's minimum (1.5 m), where
    # B's roof is below 7.5 m: y < Y0 + 2.5
    assert [name for name, _ in on_shared] == ["A"]
    ring = facets.outline[on_shared[0][1]]
    assert ring[:, 2].max() == pytest.approx(9.0, abs=0.1)
    assert ring[:, 2].min() == pytest.approx(b_roof_z(Y0), abs=0.3)
    assert ring[:, 1].max() - Y0 == pytest.approx(2.5, abs=0.6)


def test_roofs_are_clipped_to_the_footprint_and_keep_the_overhang_points(scene):
    _, _, facets = scene
    for name, polygon in (("A", A), ("B", B)):
        roofs = np.flatnonzero((facets.object_id == _object(facets, name))
                               & (facets.surface == Surface.ROOF))
        assert len(roofs) == 1
        outline = shapely.Polygon(facets.outline[roofs[0]][:, :2])
        assert outline.within(polygon.buffer(1e-6))
        assert outline.area == pytest.approx(polygon.area, rel=0.05)
        members = facets.point_xyz[facets.point_facet == roofs[0]]
        assert members[:, 1].min() < Y0 - 0.3  # the overhang's points stay


def test_disagreements_are_reported(scene):
    _, footprints, facets = scene
    shed = [k for k in np.unique(facets.object_id[facets.object_id >= 0])
            if k not in facets.object_names]
    assert len(shed) == 1  # the shed: a LiDAR building without footprint
    assert set(facets.object_names.values()) == {"A", "B"}
    # its walls stand under its roof outline, not on a footprint
    walls = _walls(facets, shed[0])
    assert len(walls) == 4 and facets.reconstructed[walls].all()
    check = footprint_check(facets, footprints)
    assert check.footprint_id.tolist() == ["A", "B", "EMPTY", ""]
    assert check.status.tolist() == ["walls", "walls", "no_lidar_points",
                                     "lidar_building_without_footprint"]
    assert check.object_id.tolist() == [_object(facets, "A"), _object(facets, "B"), -1, shed[0]]
    text = footprints_summary(check)
    assert "1 without LiDAR building points: EMPTY" in text
    assert f"1 LiDAR buildings outside every footprint" in text and f"objects {shed[0]}" in text


def test_without_footprints_the_walls_stand_at_the_eaves(scene):
    points, _, _ = scene
    facets = extract_facets(points, FacetParams())
    street = [r for r in np.flatnonzero(facets.surface == Surface.FACADE)
              if facets.normal[r, 1] < -0.99 and facets.centroid[r, 0] < X0 + 20]
    assert street
    # the roof outline's wall stands about the overhang in front of the footprint's
    assert np.median(facets.centroid[street, 1]) == pytest.approx(Y0 - OVERHANG_M, abs=0.15)


# --------------------------------------------------------------------------- real files

AHN_TILES = ("ahn_2386_9702.laz", "ahn_2397_9705.laz")


def _amsterdam(tile: str, source: str):
    from conftest import shared_file

    from pcassoc.io import read_lidar
    from pcassoc.workflow import FootprintSource, footprints_meeting

    points = read_lidar([shared_file(f"lidar/ahn_amsterdam/{tile}")], crs="EPSG:7415")
    footprints = footprints_meeting(FootprintSource(
        shared_file(f"lidar/ahn_amsterdam/{source}_buildings_demo.csv"),
        crs="EPSG:28992").read(points.crs), points)
    return points, footprints, extract_facets(points, FacetParams(), footprints=footprints)


@pytest.mark.shared_data
@pytest.mark.parametrize("tile", AHN_TILES)
def test_real_ahn_tiles_with_bag_footprints(tile):
    points, footprints, facets = _amsterdam(tile, "bag")
    building = points.xyz[points.classification == 6, :2]
    inside = np.array([shapely.contains_xy(g, *building.T).sum() for g in footprints.geometry])
    named = {v: k for k, v in facets.object_names.items()}
    for k, name in enumerate(footprints.footprint_id):
        if inside[k] < FacetParams().min_object_points:
            continue
        # a footprint with LiDAR building points is an object, with walls on its edges
        assert name in named, name
        walls = _walls(facets, named[name], built=True)
        assert len(walls)
        boundary = footprints.geometry[k].simplify(FacetParams().footprints.simplify_m).boundary
        members = facets.point_xyz[np.isin(facets.point_facet, walls)]
        assert shapely.distance(boundary, shapely.points(members[:, :2])).max() < 1e-6
    # and a roof (a flat one where the points gave no plane)
    roofed = [k for k in facets.object_names
              if ((facets.object_id == k) & (facets.surface == Surface.ROOF)).any()]
    assert len(roofed) == len(facets.object_names)
    # what the footprints and the scan disagree on is listed
    text = footprints_summary(footprint_check(facets, footprints))
    assert f"{len(footprints)} read, {len(facets.object_names)} with LiDAR" in text
    unused = len(footprints) - len(facets.object_names)
    assert (f"{unused} without LiDAR building points" in text) == (unused > 0)


@pytest.mark.shared_data
@pytest.mark.parametrize("tile", AHN_TILES)
def test_real_bgt_walls_agree_with_the_bag_walls_within_their_outlines_difference(tile):
    """BGT outlines are the building at ground level, BAG's its top view: the walls of one
    building differ by no more than its two outlines do (Hausdorff distance)."""
    bag = _amsterdam(tile, "bag")
    bgt = _amsterdam(tile, "bgt")

    def walls_of_footprint(result, k):
        _, footprints, facets = result
        name = footprints.footprint_id[k]
        named = {v: o for o, v in facets.object_names.items()}
        if name not in named:
            return None
        rows = _walls(facets, named[name], built=True)
        return facets.point_xyz[np.isin(facets.point_facet, rows), :2]

    compared = 0
    for k, shape in enumerate(bgt[1].geometry):
        overlap = [j for j, other in enumerate(bag[1].geometry)
                   if shape.intersection(other).area > 0.5 * shape.area]
        if len(overlap) != 1:
            continue
        ours, theirs = walls_of_footprint(bgt, k), walls_of_footprint(bag, overlap[0])
        if ours is None or theirs is None or not len(ours) or not len(theirs):
            continue
        # (the walls stand on the outlines simplified by simplify_m)
        allowed = shapely.hausdorff_distance(shape.boundary, bag[1].geometry[overlap[0]].boundary
                                             ) + FacetParams().footprints.simplify_m
        # every BGT wall point lies within that distance of the BAG building's outline,
        # and so of where its walls can stand (corners and cut-off ends aside: 0.5 m)
        off = shapely.distance(bag[1].geometry[overlap[0]].boundary, shapely.points(ours))
        assert np.percentile(off, 95) <= allowed + 1e-6
        assert off.max() <= allowed + 0.5
        compared += 1
    assert compared >= 3


def test_the_dihedral_band_starts_where_the_ground_is_seen_under_the_overhang(scene):
    """The airborne scan has no ground under the 0.4 m overhang: the junction in front of a
    footprint wall is the ground within the band beyond that hidden strip, as for a wall
    reconstructed at the eaves."""
    from pcassoc.association import candidates_from
    from pcassoc.association.wall_base import DEFAULT_DIHEDRAL_BAND_M

    points, _, facets = scene
    candidates = candidates_from(points, facets)
    a = _object(facets, "A")
    ground = ((candidates.surface == Surface.DIHEDRAL) & (candidates.object_id == a)
              & (candidates.xyz[:, 2] < 0.2) & (candidates.xyz[:, 1] < Y0)
              & (candidates.xyz[:, 0] > X0 + 1) & (candidates.xyz[:, 0] < X0 + 9))
    out = Y0 - candidates.xyz[ground, 1]  # in front of A's street wall
    assert out.min() >= OVERHANG_M - 1e-9
    # the strip is the median first ground less half a spacing (12 points/m²: 0.14 m)
    assert out.max() == pytest.approx(OVERHANG_M + DEFAULT_DIHEDRAL_BAND_M, abs=0.15)
    assert out.max() > OVERHANG_M + 0.5 * DEFAULT_DIHEDRAL_BAND_M


def test_a_footprint_whose_points_give_no_plane_gets_a_flat_roof_at_their_median():
    rng = np.random.default_rng(3)
    hut = shapely.box(X0, Y0, X0 + 4, Y0 + 3)
    # 80 points scattered 1 m up and down: no plane within the 0.2 m RANSAC distance
    xy = np.column_stack([rng.uniform(X0, X0 + 4, 80), rng.uniform(Y0, Y0 + 3, 80)])
    z = 3.0 + rng.uniform(-1.0, 1.0, 80)
    ground = np.column_stack([rng.uniform(X0 - 10, X0 + 14, 4000),
                              rng.uniform(Y0 - 10, Y0 + 13, 4000)])
    ground = ground[~shapely.contains_xy(hut, *ground.T)]
    xyz = np.vstack([np.column_stack([xy, z]), np.column_stack([ground, np.zeros(len(ground))])])
    classes = np.r_[np.full(80, 6), np.full(len(ground), 2)].astype(np.uint8)
    points = Points(xyz, classes, np.full(len(xyz), 0.05), np.zeros(len(xyz), np.int32),
                    crs=pyproj.CRS("EPSG:7415"))
    footprints = Footprints(np.array(["hut"], dtype=object), (hut,), None, "planted")
    facets = extract_facets(points, FacetParams(), footprints=footprints)
    roofs = np.flatnonzero((facets.object_id == 0) & (facets.surface == Surface.ROOF))
    assert len(roofs) == 1
    assert facets.normal[roofs[0]].tolist() == [0.0, 0.0, 1.0]
    assert facets.centroid[roofs[0], 2] == pytest.approx(np.median(z), abs=1e-9)
    assert shapely.Polygon(facets.outline[roofs[0]][:, :2]).equals(hut)
    assert facets.n_points[roofs[0]] == 80
    # and the walls reach up to it
    walls = _walls(facets, 0)
    assert len(walls) == 4
    assert all(facets.outline[w][:, 2].max() == pytest.approx(np.median(z), abs=0.01)
               for w in walls)



def test_every_footprint_format_gives_the_same_facets(scene, tmp_path):
    """GeoPackage, GeoJSON with a CRS member and in lon/lat without one, Shapefile and
    CSV with WKT: the same footprints, so the same facets (the lon/lat round trip to within
    a micrometre)."""
    import warnings

    import pyogrio.raw

    from pcassoc.workflow import FootprintSource

    points, _, reference = scene
    shapes, ids = [A, B, EMPTY], np.array(["A", "B", "EMPTY"], dtype=object)
    to_lonlat = pyproj.Transformer.from_crs("EPSG:28992", "EPSG:4326", always_xy=True)
    lonlat = [shapely.transform(g, lambda xy: np.column_stack(to_lonlat.transform(*xy.T)))
              for g in shapes]
    files = {}
    for name, driver, geometry, crs in (("fp.gpkg", "GPKG", shapes, "EPSG:28992"),
                                        ("fp.geojson", "GeoJSON", shapes, "EPSG:28992"),
                                        ("lonlat.geojson", "GeoJSON", lonlat, None),
                                        ("fp.shp", "ESRI Shapefile", shapes, "EPSG:28992")):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            pyogrio.raw.write(str(tmp_path / name), geometry=np.array(
                [shapely.to_wkb(g) for g in geometry], dtype=object), field_data=[ids],
                fields=["identificatie"], crs=crs, geometry_type="Polygon", driver=driver)
        files[name] = FootprintSource(tmp_path / name)
    (tmp_path / "fp.csv").write_text("identificatie,wkt\n" + "".join(
        f'{i},"{shapely.to_wkt(g, rounding_precision=-1)}"\n' for i, g in zip(ids, shapes)))
    files["fp.csv"] = FootprintSource(tmp_path / "fp.csv", crs="EPSG:28992")
    assert "crs" not in (tmp_path / "lonlat.geojson").read_text()
    for name, source in files.items():
        facets = extract_facets(points, FacetParams(), footprints=source.read(points.crs))
        assert facets.object_names == reference.object_names, name
        assert len(facets) == len(reference), name
        np.testing.assert_array_equal(facets.surface, reference.surface, err_msg=name)
        np.testing.assert_allclose(facets.point_xyz, reference.point_xyz, atol=1e-6,
                                   err_msg=name)
