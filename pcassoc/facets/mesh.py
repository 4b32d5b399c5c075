"""Triangle meshes (OBJ, PLY, glTF/GLB, anything trimesh loads) as association targets.

A mesh file states no CRS: the user gives it.  What is read:

- every triangle mesh of the file's scene, placed by its scene-graph transform (float64);
  ``origin_m`` is added afterwards, for meshes stored in local coordinates around a known
  origin.  glTF stores vertices as float32, which at national-grid coordinates (RD
  446 000 m) rounds them by up to 3 cm: such files should keep the offset in a node
  translation (float64 in glTF) or be given ``origin_m``.  glTF is y-up by its
  specification; ``up_axis="y"`` turns (x, y, z) into (x, -z, y) (east, north, up);
- objects: with several meshes in the scene, each mesh node is one object (named after
  the node); a file with a single mesh is split into connected components (one per
  building, named ``name#k``), unless ``objects="geometry"``;
- facets: coplanar adjacent triangles merged (trimesh's ``Trimesh.facets``: groups of
  parallel faces sharing edges; a triangle in no group is a facet of its own), computed
  on vertices centred on each object (the planarity test on float64 differences, not on
  6-digit coordinates); each facet's outline is the union of its triangles in its plane
  (holes where triangles leave one);
- surface kinds from the normals (:func:`pcassoc.facets.surfaces.surface_from_normal`:
  facades near-vertical, roofs facing up, the bottom of an object ground).  A closed mesh
  whose triangles wind inwards (negative volume) is inverted first; open meshes keep their
  winding, so their facade normals point wherever the file's winding says.  A terrain mesh
  would be read as roofs: give terrain as a city model, or use LiDAR ground.

Among the facets (not in :mod:`pcassoc.io`): the reader does not stop at the file's
triangles, it builds the facet targets themselves (planes, outlines, sampled members;
:mod:`pcassoc.facets.surfaces`).
"""

from __future__ import annotations

import logging
import os

import numpy as np
import shapely

from ..errors import InputError
from ..geodesy import crs_from_user_input, require_projected
from .planes import plane_basis
from .surfaces import (
    DEFAULT_MODEL_SIGMA_M,
    DEFAULT_SPACING_M,
    ModelSurface,
    ModelTargets,
    facets_from_surfaces,
)

__all__ = ["OBJECT_MODES", "read_mesh"]

# named in the input readers' family (pcassoc.io.*): the name users see and filter on
log = logging.getLogger("pcassoc.io.mesh")

#: How objects are told apart: "auto" (mesh nodes, or the components of a single mesh),
#: "geometry" (mesh nodes only), "components" (connected components of every mesh).
OBJECT_MODES = ("auto", "geometry", "components")


def _scene_meshes(path: str, up_axis: str) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(name, vertices (V, 3) float64 placed in the scene, faces (F, 3)) of each mesh node."""
    import trimesh

    if not os.path.isfile(path):
        raise InputError(f"{path}: mesh not found")
    try:
        scene = trimesh.load(path, force="scene")
    except Exception as error:  # trimesh raises many kinds on a bad file
        raise InputError(f"{path}: not a mesh trimesh can read ({type(error).__name__}: "
                         f"{str(error).splitlines()[0] if str(error) else 'no detail'})") from None
    meshes = []
    for node in sorted(scene.graph.nodes_geometry):
        transform, geometry_name = scene.graph[node]
        geometry = scene.geometry[geometry_name]
        if not isinstance(geometry, trimesh.Trimesh) or len(geometry.faces) == 0:
            continue  # point clouds and paths carry no surfaces
        vertices = np.asarray(geometry.vertices, dtype=np.float64)
        vertices = vertices @ np.asarray(transform[:3, :3], dtype=np.float64).T \
            + np.asarray(transform[:3, 3], dtype=np.float64)
        if up_axis == "y":
            vertices = np.column_stack([vertices[:, 0], -vertices[:, 2], vertices[:, 1]])
        meshes.append((str(node), vertices, np.asarray(geometry.faces, dtype=np.int64)))
    if not meshes:
        raise InputError(f"{path}: no triangle mesh in the file")
    return meshes


def _objects(meshes: list[tuple[str, np.ndarray, np.ndarray]], mode: str
             ) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """The meshes, each split into connected components where ``mode`` asks."""
    import trimesh

    split = mode == "components" or (mode == "auto" and len(meshes) == 1)
    if not split:
        return meshes
    out = []
    for name, vertices, faces in meshes:
        mesh = trimesh.Trimesh(vertices, faces, process=True)
        labels = trimesh.graph.connected_component_labels(mesh.face_adjacency,
                                                          node_count=len(mesh.faces))
        parts = np.unique(labels)
        for k in parts:
            keep = np.flatnonzero(labels == k)
            out.append((f"{name}#{k}" if len(parts) > 1 else name, mesh.vertices,
                        mesh.faces[keep]))
    return out


def _facet_polygons(mesh, group: np.ndarray, origin: np.ndarray) -> list[tuple[np.ndarray, tuple]]:
    """(exterior (K, 3), holes) in the CRS of the union of the triangles ``group``."""
    normal = mesh.face_normals[group].sum(axis=0)  # area-free mean of parallel normals
    normal /= np.linalg.norm(normal)
    basis = plane_basis(normal)
    corners = mesh.vertices[mesh.faces[group]]  # (G, 3, 3), centred
    centre = corners.reshape(-1, 3).mean(axis=0)
    uv = (corners - centre) @ basis.T
    triangles = shapely.polygons(uv)
    union = shapely.union_all(triangles[shapely.area(triangles) > 0])
    rings = []
    for part in shapely.get_parts(union):
        if not isinstance(part, shapely.Polygon) or part.is_empty:
            continue
        part = shapely.geometry.polygon.orient(part, 1.0)

        def lift(ring) -> np.ndarray:
            flat = np.asarray(ring.coords)[:-1]
            # onto the facet plane through the mean of its corners
            return origin + centre + flat @ basis

        rings.append((lift(part.exterior), tuple(lift(h) for h in part.interiors)))
    return rings


def read_mesh(
    path: str | os.PathLike,
    crs: object,
    *,
    origin_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
    up_axis: str = "z",
    objects: str = "auto",
    spacing_m: float = DEFAULT_SPACING_M,
    sigma_m: float = DEFAULT_MODEL_SIGMA_M,
    first_object_id: int = 0,
) -> ModelTargets:
    """Planar facets of a triangle mesh, with sampled member points (see the module doc).

    Parameters
    ----------
    path : str or PathLike
        OBJ, PLY, glTF/GLB, OFF, STL … (what ``trimesh.load`` reads).
    crs : CRS-like
        The projected CRS of the (placed) coordinates; mesh files state none.
    origin_m : (3,) float
        Added to every vertex, metres in ``crs`` (for meshes in local coordinates).
    up_axis : {"z", "y"}
        The file's up axis ("y" for glTF as specified).
    objects : {"auto", "geometry", "components"}
        How objects are told apart (:data:`OBJECT_MODES`).
    spacing_m, sigma_m : float
        Member point spacing and model accuracy, metres (:mod:`pcassoc.facets.surfaces`).
    first_object_id : int
        Integer id of the first object.

    Returns
    -------
    ModelTargets
        ``object_names`` the node (or node#component) name of each object id.
    """
    import trimesh

    path = os.fspath(path)
    if crs is None:
        raise InputError(f"{path}: a mesh states no CRS; give the CRS its coordinates are in "
                         "(crs=..., e.g. EPSG:7415 for RD New + NAP)")
    chosen_crs = crs_from_user_input(crs, f"{path}: the given CRS")
    require_projected(chosen_crs, path)
    if up_axis not in ("z", "y"):
        raise InputError(f"up_axis: expected 'z' or 'y', got {up_axis!r}")
    if objects not in OBJECT_MODES:
        raise InputError(f"objects: expected one of {', '.join(OBJECT_MODES)}, got {objects!r}")
    offset = np.asarray(origin_m, dtype=np.float64)
    if offset.shape != (3,) or not np.isfinite(offset).all():
        raise InputError(f"origin_m: expected 3 finite numbers (x, y, z metres), got {origin_m!r}")
    surfaces: list[ModelSurface] = []
    names: dict[int, str] = {}
    for number, (name, vertices, faces) in enumerate(
            _objects(_scene_meshes(path, up_axis), objects)):
        object_id = int(first_object_id) + number
        names[object_id] = name
        used = np.unique(faces)
        origin = vertices[used].mean(axis=0)
        mesh = trimesh.Trimesh(vertices - origin, faces, process=True)
        if mesh.is_watertight and mesh.volume < 0:
            mesh.invert()  # wound inwards: normals would point into the building
        grouped = list(mesh.facets)
        alone = np.setdiff1d(np.arange(len(mesh.faces)),
                             np.concatenate(grouped) if grouped else np.zeros(0, np.int64))
        groups = sorted(grouped + [np.array([f]) for f in alone], key=lambda g: int(g.min()))
        for group in groups:
            for exterior, holes in _facet_polygons(mesh, group, origin + offset):
                surfaces.append(ModelSurface(exterior, holes, object_id, None, name, ""))
    return facets_from_surfaces(surfaces, spacing_m=spacing_m, sigma_m=sigma_m, crs=chosen_crs,
                                object_names=names, source=path,
                                params={"origin": "mesh", "up_axis": up_axis})
