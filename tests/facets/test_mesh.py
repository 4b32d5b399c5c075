"""Triangle meshes (OBJ, PLY, GLB) read as facets with trimesh."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from conftest import one_line
from pcassoc.association import candidates_from
from pcassoc.errors import CrsError, InputError
from pcassoc.facets.citymodel import read_citymodel
from pcassoc.facets.mesh import read_mesh
from test_citymodel import (
    HOUSE,
    HOUSE_FACES,
    ORIGIN,
    assert_on_planes_and_inside,
    city_json,
    house_geometry,
    write,
)

#: a 10 m × 8 m × 6 m box standing on z = 0, local coordinates
BOX = trimesh.creation.box(extents=[10, 8, 6], transform=trimesh.transformations.translation_matrix([5, 4, 3]))
#: area and kind of each face, sorted by kind then area
BOX_TRUTH = sorted([("facade", 48.0), ("facade", 48.0), ("facade", 60.0), ("facade", 60.0),
                    ("ground", 80.0), ("roof", 80.0)])


def kinds_and_areas(facets):
    return sorted(zip(facets.surface_labels().tolist(), facets.area_m2.round(9).tolist()))


@pytest.mark.parametrize("suffix", ["obj", "ply", "glb"])
def test_a_box_reads_back_as_six_facets(tmp_path, suffix):
    path = tmp_path / f"box.{suffix}"
    BOX.export(path)
    model = read_mesh(path, "EPSG:7415", origin_m=tuple(ORIGIN))
    facets = model.facets
    assert len(facets) == 6
    assert kinds_and_areas(facets) == BOX_TRUTH
    assert facets.crs.to_epsg() == 7415
    assert facets.params["origin"] == "mesh"
    # normals: facades outward, roof and ground up
    outward = facets.centroid - (ORIGIN + [5, 4, 3])
    labels = facets.surface_labels()
    facades = labels == "facade"
    assert (np.einsum("ij,ij->i", facets.normal[facades], outward[facades]) > 0).all()
    assert np.allclose(facets.normal[~facades], [0, 0, 1])
    # float64 throughout: the roof centroid is at the origin plus (5, 4, 6) to the µm
    assert np.allclose(facets.centroid[labels == "roof"][0], ORIGIN + [5, 4, 6], atol=1e-6)
    assert model.object_names == {0: next(iter(model.object_names.values()))}
    assert_on_planes_and_inside(facets)
    assert len(candidates_from(facets=facets)) == facets.n_points.sum()


def test_scene_nodes_are_objects_and_a_single_mesh_splits_into_components(tmp_path):
    shed = trimesh.creation.box(extents=[4, 4, 4],
                                transform=trimesh.transformations.translation_matrix([20, 2, 2]))
    scene = trimesh.Scene()
    scene.add_geometry(BOX, node_name="house", geom_name="house")
    scene.add_geometry(shed, node_name="shed", geom_name="shed")
    scene.export(tmp_path / "two.glb")
    model = read_mesh(tmp_path / "two.glb", "EPSG:7415", first_object_id=10)
    assert model.object_names == {10: "house", 11: "shed"}
    assert np.bincount(model.facets.object_id - 10).tolist() == [6, 6]
    trimesh.util.concatenate([BOX, shed]).export(tmp_path / "one.ply")
    model = read_mesh(tmp_path / "one.ply", "EPSG:7415")
    assert sorted(model.object_names.values()) == ["one.ply#0", "one.ply#1"]
    assert np.bincount(model.facets.object_id).tolist() == [6, 6]
    whole = read_mesh(tmp_path / "one.ply", "EPSG:7415", objects="geometry")
    assert set(whole.facets.object_id.tolist()) == {0}


def test_a_box_wound_inwards_still_faces_outwards(tmp_path):
    inverted = BOX.copy()
    inverted.invert()
    inverted.export(tmp_path / "inside_out.ply")
    facets = read_mesh(tmp_path / "inside_out.ply", "EPSG:7415").facets
    assert kinds_and_areas(facets) == BOX_TRUTH
    roof = facets.surface_labels() == "roof"
    assert facets.centroid[roof][0, 2] == pytest.approx(6.0)


def test_y_up_files_are_turned_to_z_up(tmp_path):
    y_up = BOX.copy()
    # (x, y, z) east-north-up → (x, z, -y), the glTF convention
    y_up.vertices = np.column_stack([BOX.vertices[:, 0], BOX.vertices[:, 2], -BOX.vertices[:, 1]])
    y_up.export(tmp_path / "y_up.glb")
    facets = read_mesh(tmp_path / "y_up.glb", "EPSG:7415", up_axis="y").facets
    assert kinds_and_areas(facets) == BOX_TRUTH
    as_is = read_mesh(tmp_path / "y_up.glb", "EPSG:7415").facets
    assert kinds_and_areas(as_is) != BOX_TRUTH  # read as z-up, the box lies on its side


def test_a_triangulated_house_gives_the_city_models_facets(tmp_path):
    # fan triangles of each (convex) face of the generated LOD2 house
    triangles = [[f[0], f[k], f[k + 1]] for _, f in HOUSE_FACES for k in range(1, len(f) - 1)]
    trimesh.Trimesh(HOUSE, triangles, process=False).export(tmp_path / "house.obj")
    from_mesh = read_mesh(tmp_path / "house.obj", "EPSG:7415", origin_m=tuple(ORIGIN)).facets
    from_city = read_citymodel(
        write(tmp_path, city_json("2.0", house_geometry("Solid", "2.2")))).facets
    assert kinds_and_areas(from_mesh) == kinds_and_areas(from_city)
    order_mesh = np.lexsort(from_mesh.centroid.T)
    order_city = np.lexsort(from_city.centroid.T)
    assert np.allclose(from_mesh.normal[order_mesh], from_city.normal[order_city], atol=1e-9)
    assert np.allclose(from_mesh.centroid[order_mesh], from_city.centroid[order_city], atol=1e-6)
    assert from_mesh.n_points.sum() == from_city.n_points.sum()


def test_mesh_errors_are_one_line(tmp_path):
    BOX.export(tmp_path / "box.obj")
    with pytest.raises(InputError) as err:
        read_mesh(tmp_path / "box.obj", None)
    one_line(err, "box.obj", "states no CRS", "give the CRS")
    with pytest.raises(CrsError) as err:
        read_mesh(tmp_path / "box.obj", "EPSG:4326")
    one_line(err, "box.obj", "geographic")
    with pytest.raises(InputError) as err:
        read_mesh(tmp_path / "box.obj", "EPSG:7415", up_axis="x")
    one_line(err, "up_axis", "'z' or 'y'")
    (tmp_path / "junk.ply").write_bytes(b"ply\nformat nonsense\n")
    with pytest.raises(InputError) as err:
        read_mesh(tmp_path / "junk.ply", "EPSG:7415")
    one_line(err, "junk.ply", "not a mesh trimesh can read")
    with pytest.raises(InputError) as err:
        read_mesh(tmp_path / "absent.obj", "EPSG:7415")
    one_line(err, "absent.obj", "mesh not found")
