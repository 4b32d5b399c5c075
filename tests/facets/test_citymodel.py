"""CityJSON city models as association targets: real cjio files and generated houses."""

from __future__ import annotations

import json
import logging
from collections import Counter

import numpy as np
import pytest
import shapely

from conftest import one_line, shared_file
from pcassoc import link
from pcassoc.association import candidates_from
from pcassoc.constants import Surface
from pcassoc.errors import CrsError, InputError
from pcassoc.facets.planes import plane_basis
from pcassoc.facets.citymodel import read_citymodel
from pcassoc.sar.covariance import jacobian_from_angles, radar_covariance
from pcassoc.types import Scatterers

HEADING_DEG, INCIDENCE_DEG = 196.2, 24.2
#: where the generated house stands, RD New (metres)
ORIGIN = np.array([85_123.456, 446_789.012, 1.5])


def assert_on_planes_and_inside(facets, tolerance_m=1e-6):
    """Unit normals; every member point on its facet's plane and inside its outline."""
    assert np.allclose(np.linalg.norm(facets.normal, axis=1), 1.0, atol=1e-12)
    rows = facets.point_facet
    distance = np.einsum("ij,ij->i", facets.normal[rows], facets.point_xyz) + facets.offset_m[rows]
    assert np.abs(distance).max() <= tolerance_m
    assert np.array_equal(np.bincount(rows, minlength=len(facets)), facets.n_points)
    assert (facets.n_points >= 1).all()
    starts = np.concatenate([[0], np.cumsum(facets.n_points)])
    for k, outline in enumerate(facets.outline):
        basis = plane_basis(facets.normal[k])
        centre = facets.centroid[k]
        ring = (outline - centre) @ basis.T
        polygon = shapely.Polygon(ring).buffer(1e-6)
        members = (facets.point_xyz[starts[k]:starts[k + 1]] - centre) @ basis.T
        assert shapely.contains_xy(polygon, members[:, 0], members[:, 1]).all(), k
        # the outline lies on the plane too
        assert np.abs(outline @ facets.normal[k] + facets.offset_m[k]).max() <= tolerance_m


# --------------------------------------------------------------------------- real files

REAL = [
    # file, CRS to give (None: the file's), version, EPSG of the result
    ("DH_01_subs.city.json", "EPSG:7415", "1.1", 7415),
    ("rotterdam_subset.json", "EPSG:7415", "2.0", 7415),
    ("zurich_subset_lod2.json", None, "1.1", 2056),
]


def semantic_polygon_counts(document):
    """Polygons per semantic type in the file, counted straight from the JSON."""
    counts = Counter()
    for city_object in document["CityObjects"].values():
        for geometry in city_object.get("geometry", []):
            values = geometry["semantics"]["values"]
            flat = values if geometry["type"] == "MultiSurface" else values[0]
            counts.update(geometry["semantics"]["surfaces"][v]["type"] for v in flat)
    return counts


@pytest.mark.parametrize("name, crs, version, epsg", REAL)
def test_real_city_models_load_as_targets(name, crs, version, epsg):
    path = shared_file(f"citymodels/cjio/{name}")
    document = json.loads(path.read_text())
    assert document["version"] == version
    model = read_citymodel(path, crs=crs)
    facets = model.facets
    assert facets.crs.to_epsg() == epsg
    labels = facets.surface_labels()
    wanted = semantic_polygon_counts(document)
    dropped = model.skipped.get("degenerate", 0)
    # every semantic polygon is a facet of its kind (zero-area walls are dropped)
    assert (labels == "roof").sum() == wanted["RoofSurface"]
    assert (labels == "ground").sum() == wanted["GroundSurface"]
    assert (labels == "facade").sum() == wanted["WallSurface"] - dropped
    assert len(facets) == sum(wanted.values()) - dropped
    assert facets.params["origin"] == "citymodel" and not facets.reconstructed.any()
    assert (facets.point_source == -1).all()
    # roofs and ground point up, facades are vertical
    assert (facets.normal[labels == "roof", 2] > 0).all()
    assert (facets.normal[labels == "ground", 2] > 0.97).all()
    assert np.abs(facets.normal[labels == "facade", 2]).max() < 0.01
    # the roofs, seen from above, cover the footprints
    roofs, ground = labels == "roof", labels == "ground"
    roof_plan_m2 = (facets.area_m2[roofs] * facets.normal[roofs, 2]).sum()
    assert roof_plan_m2 >= facets.area_m2[ground].sum() * 0.999
    # about 4 members per m² at 0.5 m spacing
    density = facets.n_points.sum() / facets.area_m2.sum()
    assert 3.5 < density < 4.5
    assert_on_planes_and_inside(facets)
    # every object id has its CityJSON id, roots only (parts belong to their building)
    assert set(np.unique(facets.object_id)) == set(model.object_names)
    for object_id, root in model.object_names.items():
        assert not document["CityObjects"][root].get("parents")
        parts = {model.facet_object[k] for k in np.flatnonzero(facets.object_id == object_id)}
        for part in parts:
            assert part == root or document["CityObjects"][part]["parents"][0] == root
    candidates = candidates_from(facets=facets)
    assert len(candidates) == len(facets.point_xyz)
    assert candidates.crs.equals(facets.crs)


def test_closed_real_solids_have_roofs_exactly_over_their_footprints():
    # Den Haag (Solids) and Rotterdam (closed MultiSurfaces): plan roof area = footprint
    for name in ("DH_01_subs.city.json", "rotterdam_subset.json"):
        facets = read_citymodel(shared_file(f"citymodels/cjio/{name}"), "EPSG:7415").facets
        labels = facets.surface_labels()
        roofs = labels == "roof"
        plan = (facets.area_m2[roofs] * facets.normal[roofs, 2]).sum()
        assert plan == pytest.approx(facets.area_m2[labels == "ground"].sum(), rel=1e-4)


def test_zurich_keeps_its_swiss_crs():
    model = read_citymodel(shared_file("citymodels/cjio/zurich_subset_lod2.json"))
    facets = model.facets
    assert facets.crs.to_epsg() == 2056  # CH1903+ / LV95, stated as a 2.0-style URL in v1.1
    assert (2.6e6 < facets.point_xyz[:, 0]).all() and (facets.point_xyz[:, 0] < 2.7e6).all()
    assert (1.2e6 < facets.point_xyz[:, 1]).all() and (facets.point_xyz[:, 1] < 1.3e6).all()
    assert (350 < facets.point_xyz[:, 2]).all() and (facets.point_xyz[:, 2] < 700).all()
    # the coordinates are the file's, de-quantised: the first vertex
    document = json.loads(shared_file("citymodels/cjio/zurich_subset_lod2.json").read_text())
    t = document["transform"]
    first = np.array(document["vertices"][0]) * t["scale"] + t["translate"]
    assert np.min([np.abs(o - first).sum(axis=1).min() for o in facets.outline]) < 1e-6


def test_real_file_without_crs_needs_one():
    path = shared_file("citymodels/cjio/DH_01_subs.city.json")
    with pytest.raises(CrsError) as err:
        read_citymodel(path)
    one_line(err, str(path), "no CRS", "give the CRS", "--citymodel-crs")


def test_a_given_crs_overrides_the_file_with_a_warning(caplog):
    path = shared_file("citymodels/cjio/zurich_subset_lod2.json")
    with caplog.at_level(logging.WARNING):
        model = read_citymodel(path, crs="EPSG:2056+5728", lod="2")
    assert model.facets.crs.is_compound
    assert "using the given CRS" in caplog.text


# ---------------------------------------------------------------- a generated LOD2 house

# 10 m × 8 m footprint, walls 6 m, a gable roof with its ridge along x at 9 m
HOUSE = np.array([[0, 0, 0], [10, 0, 0], [10, 8, 0], [0, 8, 0],
                  [0, 0, 6], [10, 0, 6], [10, 8, 6], [0, 8, 6],
                  [0, 4, 9], [10, 4, 9]], dtype=np.float64)
# counter-clockwise seen from outside; (semantic type, vertex indices)
HOUSE_FACES = [
    ("GroundSurface", [0, 3, 2, 1]),
    ("WallSurface", [0, 1, 5, 4]),  # south
    ("WallSurface", [1, 2, 6, 9, 5]),  # east gable
    ("WallSurface", [2, 3, 7, 6]),  # north
    ("WallSurface", [3, 0, 4, 8, 7]),  # west gable
    ("RoofSurface", [4, 5, 9, 8]),  # south slope
    ("RoofSurface", [6, 7, 8, 9]),  # north slope
]
# area, outward (roof/ground: upward) unit normal of each face, exactly
HOUSE_TRUTH = [
    (80.0, (0, 0, 1)),
    (60.0, (0, -1, 0)),
    (60.0, (1, 0, 0)),
    (60.0, (0, 1, 0)),
    (60.0, (-1, 0, 0)),
    (50.0, (0, -0.6, 0.8)),
    (50.0, (0, 0.6, 0.8)),
]
HOUSE_KINDS = [Surface.GROUND] + [Surface.FACADE] * 4 + [Surface.ROOF] * 2

CRS_TEXT = {
    "1.0": "urn:ogc:def:crs:EPSG::7415",
    "1.1": "urn:ogc:def:crs:EPSG::7415",
    "2.0": "https://www.opengis.net/def/crs/EPSG/0/7415",
}


def house_geometry(kind, lod, faces=HOUSE_FACES, semantics=True):
    surfaces = [[list(indices)] for _, indices in faces]
    types = list(dict.fromkeys(t for t, _ in faces))
    values = [types.index(t) for t, _ in faces]
    if kind in ("MultiSurface", "CompositeSurface"):
        boundaries, nested = surfaces, values
    elif kind == "Solid":
        boundaries, nested = [surfaces], [values]
    else:  # MultiSolid, CompositeSolid
        boundaries, nested = [[surfaces]], [[values]]
    geometry = {"type": kind, "lod": lod, "boundaries": boundaries}
    if semantics:
        geometry["semantics"] = {"surfaces": [{"type": t} for t in types], "values": nested}
    return geometry


def city_json(version, geometry, *, transform=True, crs=True, offset=0, objects=None):
    vertices = HOUSE + ORIGIN
    document = {"type": "CityJSON", "version": version}
    if transform:
        scale = np.array([0.001, 0.001, 0.001])
        translate = ORIGIN.round(0)
        document["transform"] = {"scale": scale.tolist(), "translate": translate.tolist()}
        document["vertices"] = np.round((vertices - translate) / scale).astype(int).tolist()
    else:
        document["vertices"] = vertices.tolist()
    if crs:
        document["metadata"] = {"referenceSystem": CRS_TEXT[version]}
    document["CityObjects"] = objects if objects is not None else {
        "house-1": {"type": "Building", "geometry": [geometry]}}
    return document


def write(tmp_path, document, name="house.city.json"):
    path = tmp_path / name
    path.write_text(json.dumps(document))
    return path


@pytest.mark.parametrize("version, transform, lod", [
    ("1.0", False, 2), ("1.0", True, 2.2), ("1.1", True, "2.2"), ("1.1", False, "2"),
    ("2.0", True, "2.2")])
@pytest.mark.parametrize("kind", ["Solid", "MultiSurface", "CompositeSurface", "MultiSolid",
                                  "CompositeSolid"])
def test_generated_house_gives_exact_areas_and_normals(tmp_path, version, transform, lod, kind):
    path = write(tmp_path, city_json(version, house_geometry(kind, lod), transform=transform))
    model = read_citymodel(path, spacing_m=0.5, sigma_m=0.3)
    facets = model.facets
    assert facets.crs.to_epsg() == 7415
    assert len(facets) == 7
    assert facets.surface.tolist() == [int(k) for k in HOUSE_KINDS]
    assert model.facet_semantic == tuple(t for t, _ in HOUSE_FACES)
    for k, (area, normal) in enumerate(HOUSE_TRUTH):
        assert facets.area_m2[k] == pytest.approx(area, abs=1e-6)
        assert np.allclose(facets.normal[k], normal, atol=1e-9)
    # the south wall's plane is y = ORIGIN y: n · x + d = 0 with n = (0, -1, 0)
    assert facets.offset_m[1] == pytest.approx(ORIGIN[1], abs=1e-6)
    # the area centroid of the east gable: rectangle 8 × 6 plus a triangle 8 × 3 on top
    gable_z = (48 * 3 + 12 * 7) / 60
    assert np.allclose(facets.centroid[2], ORIGIN + [10, 4, gable_z], atol=1e-6)
    # a 10 m × 6 m wall holds 20 × 12 grid points at 0.5 m
    assert facets.n_points[1] == 240
    assert facets.rmse_m.tolist() == pytest.approx([0.3] * 7)
    assert model.object_names == {0: "house-1"}
    assert (facets.object_id == 0).all()
    assert_on_planes_and_inside(facets)
    # each outline is its ring's corners, counter-clockwise seen from the normal side
    for k, (_, indices) in enumerate(HOUSE_FACES):
        outline = facets.outline[k]
        corners = HOUSE[indices] + ORIGIN
        assert len(outline) == len(indices)
        assert np.abs(outline[:, None, :] - corners[None]).sum(axis=2).min(axis=1).max() < 1e-6
        centred = outline - outline.mean(axis=0)
        area_vector = np.cross(centred, np.roll(centred, -1, axis=0)).sum(axis=0) / 2
        assert np.allclose(area_vector, facets.area_m2[k] * facets.normal[k], atol=1e-6)


def test_member_covariance_is_the_model_accuracy_across_and_the_patch_in_plane(tmp_path):
    path = write(tmp_path, city_json("2.0", house_geometry("Solid", "2.2")))
    facets = read_citymodel(path, spacing_m=1.0, sigma_m=0.25).facets
    south = facets.point_facet == 1
    cov = facets.point_cov[south][0]
    n, u, v = np.array([0, -1.0, 0]), np.array([1.0, 0, 0]), np.array([0, 0, 1.0])
    assert n @ cov @ n == pytest.approx(0.25**2)
    assert u @ cov @ u == pytest.approx(1.0 / 12 + 0.25**2)
    assert v @ cov @ v == pytest.approx(1.0 / 12 + 0.25**2)
    assert np.all(np.linalg.eigvalsh(facets.point_cov) > 0)


def test_without_crs_a_generated_file_needs_the_users(tmp_path):
    path = write(tmp_path, city_json("1.1", house_geometry("Solid", "2.2"), crs=False))
    with pytest.raises(CrsError) as err:
        read_citymodel(path)
    one_line(err, "house.city.json", "no CRS", "give the CRS")
    facets = read_citymodel(path, crs="EPSG:7415").facets
    assert facets.crs.to_epsg() == 7415 and len(facets) == 7


def test_a_geographic_crs_is_refused(tmp_path):
    path = write(tmp_path, city_json("2.0", house_geometry("Solid", "2.2"), crs=False))
    with pytest.raises(CrsError) as err:
        read_citymodel(path, crs="EPSG:4979")
    one_line(err, "house.city.json", "geographic")


def test_highest_lod_by_default_and_a_chosen_lod(tmp_path):
    block_faces = [(None, f) for f in ([0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5],
                                       [2, 3, 7, 6], [3, 0, 4, 7])]
    block = {"type": "Solid", "lod": "1.2",
             "boundaries": [[[list(f)] for _, f in block_faces]]}
    objects = {"house-1": {"type": "Building",
                           "geometry": [block, house_geometry("Solid", "2.2")]}}
    path = write(tmp_path, city_json("2.0", None, objects=objects))
    assert len(read_citymodel(path).facets) == 7  # LOD 2.2, the highest
    lod1 = read_citymodel(path, lod="1.2")
    # no semantics: bottom → ground, top → roof, sides → facades (by their normals)
    assert lod1.facets.surface_labels().tolist() == ["ground", "roof"] + ["facade"] * 4
    assert lod1.facet_semantic == ("",) * 6
    assert lod1.facets.area_m2.tolist() == pytest.approx([80, 80, 60, 48, 60, 48])
    assert lod1.facets.params["lod"] == "1.2"
    with pytest.raises(InputError) as err:
        read_citymodel(path, lod="3")
    one_line(err, "house.city.json", "LOD 3", "1.2, 2.2")


def test_down_facing_faces_above_the_bottom_are_other():
    from pcassoc.facets.surfaces import ModelSurface, facets_from_surfaces

    # an overhang: its underside, 3 m up, faces down but is not the footprint
    underside = np.array([[0, 0, 3.0], [0, 2, 3], [4, 2, 3], [4, 0, 3]])
    footprint = np.array([[0, 0, 0.0], [0, 8, 0], [4, 8, 0], [4, 0, 0]])
    targets = facets_from_surfaces([ModelSurface(underside, object_id=1),
                                    ModelSurface(footprint, object_id=1)], spacing_m=1.0)
    assert targets.facets.surface_labels().tolist() == ["other", "ground"]
    assert targets.facets.normal[0, 2] == pytest.approx(-1.0)  # other keeps outward
    assert targets.facets.normal[1, 2] == pytest.approx(1.0)  # ground points up


def test_a_window_hole_reduces_the_area_and_holds_no_member(tmp_path):
    vertices = np.vstack([HOUSE, [[4, 0, 2], [4, 0, 4], [5, 0, 4], [5, 0, 2]]])  # 1 m × 2 m
    faces = [("WallSurface", [0, 1, 5, 4])]
    geometry = {"type": "MultiSurface", "lod": "2.2",
                "boundaries": [[[0, 1, 5, 4], [10, 11, 12, 13]]],
                "semantics": {"surfaces": [{"type": "WallSurface"}], "values": [0]}}
    document = city_json("2.0", geometry, transform=False)
    document["vertices"] = (vertices + ORIGIN).tolist()
    facets = read_citymodel(write(tmp_path, document)).facets
    assert len(faces) == len(facets) == 1
    assert facets.area_m2[0] == pytest.approx(58.0)
    assert len(facets.outline[0]) == 4  # the exterior ring only
    local = facets.point_xyz - ORIGIN
    in_window = (local[:, 0] > 4) & (local[:, 0] < 5) & (local[:, 2] > 2) & (local[:, 2] < 4)
    assert not in_window.any()
    assert facets.n_points[0] == 240 - 8


def test_parts_belong_to_their_building_and_closure_surfaces_are_skipped(tmp_path):
    west = [("WallSurface", f) for f in ([0, 1, 5, 4], [3, 0, 4, 8, 7])]
    east = [("ClosureSurface", [1, 2, 6, 9, 5]), ("RoofSurface", [4, 5, 9, 8])]
    objects = {
        "part-b": {"type": "BuildingPart", "parents": ["bldg"],
                   "geometry": [house_geometry("MultiSurface", "2.2", east)]},
        "bldg": {"type": "Building", "children": ["part-a", "part-b"]},
        "part-a": {"type": "BuildingPart", "parents": ["bldg"],
                   "geometry": [house_geometry("MultiSurface", "2.2", west)]},
        "shed": {"type": "Building", "geometry": [house_geometry("Solid", "2.2")]},
    }
    path = write(tmp_path, city_json("1.1", None, objects=objects))
    model = read_citymodel(path, first_object_id=100)
    assert model.object_names == {100: "bldg", 101: "shed"}
    assert model.facet_object == ("part-b", "part-a", "part-a") + ("shed",) * 7
    assert model.facets.object_id.tolist() == [100] * 3 + [101] * 7
    assert model.skipped["closure_or_interior"] == 1


@pytest.mark.parametrize("change, words", [
    (lambda d: d.update(type="FeatureCollection"), ["not a CityJSON file", "FeatureCollection"]),
    (lambda d: d.update(version="0.9"), ["version '0.9'", "1.0, 1.1, 2.0"]),
    (lambda d: d["vertices"].append([1, 2]), ["'vertices'", "[x, y, z]"]),
    (lambda d: d["CityObjects"]["house-1"]["geometry"][0]["boundaries"][0][0].__setitem__(
        0, [0, 1, 99]), ["CityObject 'house-1'", "vertex index outside 0 … 9"]),
    (lambda d: d.update(transform={"scale": [1, 1]}), ["'transform'", "3 numbers"]),
])
def test_bad_files_give_one_line_errors(tmp_path, change, words):
    document = city_json("2.0", house_geometry("Solid", "2.2"))
    change(document)
    with pytest.raises(InputError) as err:
        read_citymodel(write(tmp_path, document))
    one_line(err, "house.city.json", *words)


def test_not_json_and_missing_file(tmp_path):
    bad = tmp_path / "broken.json"
    bad.write_text('{"type": "CityJSON", ')
    with pytest.raises(InputError) as err:
        read_citymodel(bad)
    one_line(err, "broken.json", "not a JSON file", "line 1")
    with pytest.raises(InputError) as err:
        read_citymodel(tmp_path / "absent.json")
    one_line(err, "absent.json", "not found")


# ---------------------------------------------------------------- end to end: pcassoc.link

def test_scatterers_on_the_walls_link_to_their_wall(tmp_path):
    path = write(tmp_path, city_json("2.0", house_geometry("Solid", "2.2")))
    model = read_citymodel(path)
    facets = model.facets
    candidates = candidates_from(facets=facets)
    # planted on the four walls, away from the edges: (wall facet row, local x, y, z)
    planted = [(1, 3.0, 0.0, 2.0), (1, 7.5, 0.0, 4.5), (2, 10.0, 2.5, 3.0), (2, 10.0, 5.0, 6.5),
               (3, 5.0, 8.0, 1.5), (4, 0.0, 3.0, 2.0), (4, 0.0, 5.5, 4.0)]
    truth = np.array([p[0] for p in planted])
    true_xyz = np.array([p[1:] for p in planted]) + ORIGIN
    n = len(planted)
    jacobian = jacobian_from_angles(np.full(n, HEADING_DEG), np.full(n, INCIDENCE_DEG))
    # Sentinel-1-like PS precision: range 0.1 m, azimuth 0.5 m, cross range (height) 1 m
    cov = radar_covariance(0.1, 0.5, 1.0, jacobian)
    scatterers = Scatterers(tuple(f"PS{k}" for k in range(n)), true_xyz, cov, crs=facets.crs)
    links = link(scatterers, candidates)
    assert (links.status == "linked").all()
    assert links.facet_id.tolist() == truth.tolist()
    assert (links.surface == Surface.FACADE).all() and (links.object_id == 0).all()
    # displaced by their own error (seeded), most still land on their wall
    rng = np.random.default_rng(20240)
    trials = 40
    hits = 0
    for _ in range(trials):
        noise = np.einsum("nij,nj->ni", np.linalg.cholesky(cov), rng.normal(size=(n, 3)))
        noisy = Scatterers(scatterers.ids, true_xyz + noise, cov, crs=facets.crs)
        hits += int((link(noisy, candidates).facet_id == truth).sum())
    assert hits / (trials * n) > 0.8
