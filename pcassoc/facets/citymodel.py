"""CityJSON city models (1.0, 1.1, 2.0) as association targets: facets with sampled points.

What is read:

- ``vertices`` with the ``transform`` (``scale``, ``translate``: real = int × scale +
  translate; 1.0 files may have no transform and plain coordinates), in float64;
- the CRS from ``metadata.referenceSystem`` (``urn:ogc:def:crs:EPSG::7415`` in 1.0/1.1,
  ``https://www.opengis.net/def/crs/EPSG/0/7415`` in 2.0; pyproj reads both).  A file
  without one needs the user's ``crs``; a user's ``crs`` overrides the file's (logged
  when they differ).  The CRS must be projected (metres);
- every CityObject's geometries of type MultiSurface, CompositeSurface, Solid, MultiSolid
  and CompositeSolid (only the exterior shell of a solid: interior shells are cavities);
  one geometry per object: the one at the requested ``lod`` or, by default, the object's
  highest LOD (the first of several at that LOD).  Geometry templates (GeometryInstance),
  points and lines are skipped, and counted;
- semantics → :class:`~pcassoc.constants.Surface` (:data:`SEMANTIC_SURFACE`): RoofSurface
  → roof, WallSurface → facade, GroundSurface → ground, OuterCeiling/OuterFloorSurface →
  other, Window and Door → by their normal; ClosureSurface (a virtual surface closing an
  open side) and interior surfaces are not physical targets a radar sees and are
  skipped.  Polygons without semantics (LOD1 solids, ``null`` values, extension types)
  are classified by their normal (:mod:`pcassoc.facets.surfaces`: the bottom face of an
  object is ground);
- objects of the terrain, transport, water and land-use modules (:data:`GROUND_OBJECTS`)
  give ground surfaces; vegetation gives surfaces of kind other;
- object ids: each polygon belongs to its CityObject's root (the chain of first
  ``parents``: a BuildingPart belongs to its Building); roots get integers
  ``first_object_id, first_object_id + 1, …`` in the order their first surface comes in
  the file, and
  ``ModelTargets.object_names`` maps them back to the CityJSON ids;
  ``ModelTargets.facet_object`` keeps each facet's own CityObject id (the part);
- polygons with holes: the exterior ring is the outline, holes are cut from the area and
  from the sampling.

Why hand-written.  The format is JSON with index arrays; what pcassoc needs from it (the
surfaces of one LOD with their semantics, flattened per geometry type) is a few dozen
lines of numpy.  cjio (the maintained CityJSON tool, on PyPI) is a CLI whose Python API
hands back the same nested lists, so it would add a dependency (and its pins) without
removing any of this code.

Among the facets (not in :mod:`pcassoc.io`): the reader does not stop at the file's
polygons, it builds the facet targets themselves (:mod:`pcassoc.facets.surfaces`).
"""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Iterator
from typing import NamedTuple

import numpy as np
import pyproj

from ..constants import Surface
from ..errors import CrsError, InputError
from ..geodesy import crs_from_user_input, require_projected
from .surfaces import (
    DEFAULT_MODEL_SIGMA_M,
    DEFAULT_SPACING_M,
    ModelSurface,
    ModelTargets,
    facets_from_surfaces,
)

__all__ = ["GROUND_OBJECTS", "SEMANTIC_SURFACE", "SUPPORTED_VERSIONS", "load_cityjson",
           "read_citymodel"]

# named in the input readers' family (pcassoc.io.*): the name users see and filter on
log = logging.getLogger("pcassoc.io.citymodel")

#: CityJSON versions read (major.minor).
SUPPORTED_VERSIONS = ("1.0", "1.1", "2.0")

#: Surface kind of each CityJSON semantic type: a code, None (classify by the normal) or
#: "skip" (not a target).  Types not listed (extensions, "+...") are classified by normal.
SEMANTIC_SURFACE: dict[str, int | None | str] = {
    "RoofSurface": int(Surface.ROOF),
    "WallSurface": int(Surface.FACADE),
    "GroundSurface": int(Surface.GROUND),
    "OuterCeilingSurface": int(Surface.OTHER),
    "OuterFloorSurface": int(Surface.OTHER),
    "Window": None,
    "Door": None,
    "ClosureSurface": "skip",
    "InteriorWallSurface": "skip",
    "CeilingSurface": "skip",
    "FloorSurface": "skip",
    "WaterClosureSurface": "skip",
    "WaterSurface": int(Surface.GROUND),
    "WaterGroundSurface": int(Surface.GROUND),
    "TrafficArea": int(Surface.GROUND),
    "AuxiliaryTrafficArea": int(Surface.GROUND),
    "TransportationMarking": int(Surface.GROUND),
    "TransportationHole": "skip",
}

#: CityObject types whose surfaces are all ground (terrain, transport, water, land use).
GROUND_OBJECTS = frozenset({"TINRelief", "Road", "Railway", "TransportSquare", "Waterway",
                            "WaterBody", "LandUse"})
#: CityObject types whose surfaces are all of kind other (vegetation: no stable scatterer).
OTHER_OBJECTS = frozenset({"PlantCover", "SolitaryVegetationObject"})

_SURFACE_TYPES = ("MultiSurface", "CompositeSurface")
_SOLID_TYPES = ("Solid",)
_MULTI_SOLID_TYPES = ("MultiSolid", "CompositeSolid")


def load_cityjson(path: str) -> dict:
    """The CityJSON document at ``path``, checked (type, version, CityObjects); an
    InputError naming the file otherwise."""
    try:
        with open(path, "rb") as handle:
            document = json.load(handle)
    except FileNotFoundError:
        raise InputError(f"{path}: city model not found") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a folder, expected a CityJSON file") from None
    except json.JSONDecodeError as error:
        raise InputError(f"{path}: not a JSON file (line {error.lineno}, column "
                         f"{error.colno}: {error.msg})") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a JSON file (not UTF-8 text)") from None
    if not isinstance(document, dict) or document.get("type") != "CityJSON":
        found = document.get("type") if isinstance(document, dict) else type(document).__name__
        raise InputError(f"{path}: not a CityJSON file (expected \"type\": \"CityJSON\", "
                         f"got {found!r})")
    version = str(document.get("version", ""))
    if ".".join(version.split(".")[:2]) not in SUPPORTED_VERSIONS:
        raise InputError(f"{path}: CityJSON version {version!r} is not supported (expected "
                         f"one of {', '.join(SUPPORTED_VERSIONS)})")
    if not isinstance(document.get("CityObjects"), dict):
        raise InputError(f"{path}: key 'CityObjects': expected an object of CityObjects")
    return document


def _vertices(document: dict, path: str) -> np.ndarray:
    try:
        vertices = np.asarray(document.get("vertices"), dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{path}: key 'vertices': expected a list of [x, y, z] numbers") from None
    if vertices.ndim != 2 or vertices.shape[1] != 3:
        raise InputError(f"{path}: key 'vertices': expected a list of [x, y, z] numbers, got "
                         f"an array of shape {vertices.shape}")
    transform = document.get("transform")
    if transform is not None:
        try:
            scale = np.asarray(transform["scale"], dtype=np.float64)
            translate = np.asarray(transform["translate"], dtype=np.float64)
        except (KeyError, TypeError, ValueError):
            raise InputError(f"{path}: key 'transform': expected 'scale' and 'translate', "
                             "3 numbers each") from None
        if scale.shape != (3,) or translate.shape != (3,):
            raise InputError(f"{path}: key 'transform': expected 'scale' and 'translate', "
                             "3 numbers each")
        vertices = vertices * scale + translate
    if not np.isfinite(vertices).all():
        row = int(np.flatnonzero(~np.isfinite(vertices).all(axis=1))[0])
        raise InputError(f"{path}: vertex {row} has a NaN or infinite coordinate")
    return vertices


def _crs(document: dict, path: str, crs: object | None) -> pyproj.CRS:
    metadata = document.get("metadata") if isinstance(document.get("metadata"), dict) else {}
    stated = metadata.get("referenceSystem")
    file_crs = None
    if stated:
        file_crs = crs_from_user_input(str(stated), f"{path}: metadata.referenceSystem")
    if crs is not None:
        chosen = crs_from_user_input(crs, f"{path}: the given CRS")
        if file_crs is not None and not file_crs.equals(chosen):
            log.warning("%s: the file states %s; using the given CRS %s instead", path,
                        file_crs.name, chosen.name)
    elif file_crs is not None:
        chosen = file_crs
    else:
        raise CrsError(f"{path}: the city model states no CRS (no metadata.referenceSystem); "
                       "give the CRS it is in (crs=..., CLI --citymodel-crs), e.g. EPSG:7415 "
                       "for RD New + NAP")
    require_projected(chosen, path)
    return chosen


def _lod_text(value: object) -> str:
    """'2.2' for 2.2 or "2.2", '2' for 2 or 2.0 (1.0 files store LODs as numbers)."""
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, (int, float)):
        return str(int(value)) if float(value).is_integer() else format(value, "g")
    return str(value).strip()


def _lod_rank(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return -np.inf


def _root(name: str, objects: dict) -> str:
    """The CityObject at the top of ``name``'s chain of first parents (cycles stop)."""
    seen = {name}
    while True:
        parents = objects.get(name, {}).get("parents") or []
        if not parents or parents[0] not in objects or parents[0] in seen:
            return name
        name = parents[0]
        seen.add(name)


def _surfaces_of(geometry: dict) -> Iterator[tuple[list, object]]:
    """(rings, semantic value) of each surface of the geometry's exterior shells."""
    kind = geometry["type"]
    boundaries = geometry["boundaries"]
    semantics = geometry.get("semantics") or {}
    values = semantics.get("values")
    if kind in _SURFACE_TYPES:
        for k, rings in enumerate(boundaries):
            yield rings, values[k] if values is not None else None
    elif kind in _SOLID_TYPES:
        shell_values = values[0] if values is not None else None
        for k, rings in enumerate(boundaries[0] if boundaries else []):
            yield rings, shell_values[k] if shell_values is not None else None
    else:  # MultiSolid, CompositeSolid
        for s, solid in enumerate(boundaries):
            shell_values = values[s][0] if values is not None and values[s] is not None else None
            for k, rings in enumerate(solid[0] if solid else []):
                yield rings, shell_values[k] if shell_values is not None else None


def _pick_geometry(geometries: list, lod: str | None) -> dict | None:
    usable = [g for g in geometries if isinstance(g, dict)
              and g.get("type") in _SURFACE_TYPES + _SOLID_TYPES + _MULTI_SOLID_TYPES]
    if lod is not None:
        return next((g for g in usable if _lod_text(g.get("lod")) == lod), None)
    if not usable:
        return None
    best = max(_lod_rank(_lod_text(g.get("lod"))) for g in usable)
    return next(g for g in usable if _lod_rank(_lod_text(g.get("lod"))) == best)


class _FoundSurfaces(NamedTuple):
    """What :func:`_collect_surfaces` found in a model's CityObjects."""

    #: the surfaces of every object's chosen geometry, in file order, vertices in metres
    surfaces: list[ModelSurface]
    #: root CityObject id → its integer object id, in the order of their first surface
    roots: dict[str, int]
    #: surfaces and geometries left out: ``closure_or_interior``, ``other_geometry``
    skipped: dict[str, int]
    #: every LOD of the file's geometries, as :func:`_lod_text` writes them
    lods_seen: set[str]


def _collect_surfaces(objects: dict, vertices: np.ndarray, wanted: str | None,
                      first_object_id: int, path: str) -> _FoundSurfaces:
    """The surfaces of each CityObject's geometry at LOD ``wanted`` (None: its highest).

    ``vertices`` (V, 3) float64 are the model's real coordinates (CRS metres); object ids
    are numbered from ``first_object_id`` by root object.
    """
    surfaces: list[ModelSurface] = []
    roots: dict[str, int] = {}
    skipped = {"closure_or_interior": 0, "other_geometry": 0}
    lods_seen: set[str] = set()
    for name, city_object in objects.items():
        if not isinstance(city_object, dict):
            raise InputError(f"{path}: CityObject {name!r}: expected an object")
        geometries = city_object.get("geometry") or []
        for g in geometries:
            if isinstance(g, dict) and "lod" in g:
                lods_seen.add(_lod_text(g["lod"]))
        skipped["other_geometry"] += sum(
            1 for g in geometries if not isinstance(g, dict) or g.get("type") not in
            _SURFACE_TYPES + _SOLID_TYPES + _MULTI_SOLID_TYPES)
        geometry = _pick_geometry(geometries, wanted)
        if geometry is None:
            continue
        kind_of_object = city_object.get("type", "")
        semantic_surfaces = (geometry.get("semantics") or {}).get("surfaces") or []
        root = _root(name, objects)
        object_id = roots.setdefault(root, first_object_id + len(roots))
        try:
            for rings, value in _surfaces_of(geometry):
                semantic = ""
                if value is not None:
                    semantic = str(semantic_surfaces[value].get("type", ""))
                code = SEMANTIC_SURFACE.get(semantic)
                if code == "skip":
                    skipped["closure_or_interior"] += 1
                    continue
                if kind_of_object in GROUND_OBJECTS:
                    code = int(Surface.GROUND)
                elif kind_of_object in OTHER_OBJECTS:
                    code = int(Surface.OTHER)
                if not rings or min(min(r) for r in rings if r) < 0:
                    raise IndexError
                exterior = vertices[np.asarray(rings[0], dtype=np.int64)]
                holes = tuple(vertices[np.asarray(r, dtype=np.int64)] for r in rings[1:])
                surfaces.append(ModelSurface(exterior, holes, object_id, code, name, semantic))
        except (IndexError, KeyError, TypeError, ValueError, AttributeError):
            raise InputError(
                f"{path}: CityObject {name!r}: its {geometry.get('type')} geometry (LOD "
                f"{_lod_text(geometry.get('lod'))}) has boundaries or semantics that are not "
                f"nested as CityJSON requires, or a vertex index outside 0 … "
                f"{len(vertices) - 1}") from None
    return _FoundSurfaces(surfaces, roots, skipped, lods_seen)


def read_citymodel(
    path: str | os.PathLike,
    crs: object | None = None,
    lod: str | float | None = None,
    *,
    spacing_m: float = DEFAULT_SPACING_M,
    sigma_m: float = DEFAULT_MODEL_SIGMA_M,
    first_object_id: int = 0,
) -> ModelTargets:
    """Surfaces of a CityJSON file as facets with sampled member points (see the module doc).

    Parameters
    ----------
    path : str or PathLike
        A CityJSON file (``.city.json`` / ``.json``), version 1.0, 1.1 or 2.0.
    crs : CRS-like, optional
        The CRS of the coordinates; needed when the file states none, overrides it
        otherwise.  Must be projected (metres).
    lod : str or float, optional
        The LOD to use ('1.2', '2.2', '2'; matched exactly); objects without a geometry at
        that LOD are left out.  Default: each object's highest LOD.
    spacing_m : float
        Grid spacing of the member points on each surface, metres.
    sigma_m : float
        1-sigma accuracy of the model's surfaces, metres (see
        :mod:`pcassoc.facets.surfaces`).
    first_object_id : int
        Integer id of the first root object (use it to keep ids apart from another
        source's, e.g. the LiDAR buildings').

    Returns
    -------
    ModelTargets
        ``facets`` in ``crs`` (metres), ``object_names`` the CityJSON id of each object id.

    Raises
    ------
    InputError
        Not a CityJSON file, an unsupported version, malformed vertices, boundaries or
        vertex indices, no surface at the requested LOD, or no usable surface at all.
    CrsError
        No CRS in the file and none given, or a CRS that is not projected.

    Examples
    --------
    >>> import json, tempfile, pathlib
    >>> box = [[0, 0, 0], [10, 0, 0], [10, 8, 0], [0, 8, 0],
    ...        [0, 0, 6], [10, 0, 6], [10, 8, 6], [0, 8, 6]]
    >>> faces = [[[0, 3, 2, 1]], [[4, 5, 6, 7]], [[0, 1, 5, 4]], [[1, 2, 6, 5]],
    ...          [[2, 3, 7, 6]], [[3, 0, 4, 7]]]
    >>> doc = {"type": "CityJSON", "version": "2.0", "vertices": box,
    ...        "transform": {"scale": [1, 1, 1], "translate": [85000, 446000, 0]},
    ...        "CityObjects": {"house": {"type": "Building", "geometry": [
    ...            {"type": "Solid", "lod": "1.2", "boundaries": [faces]}]}}}
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "house.city.json"
    >>> _ = path.write_text(json.dumps(doc))
    >>> model = read_citymodel(path, crs="EPSG:7415")
    >>> model.facets.surface_labels().tolist(), model.object_names
    (['ground', 'roof', 'facade', 'facade', 'facade', 'facade'], {0: 'house'})
    """
    path = os.fspath(path)
    document = load_cityjson(path)
    vertices = _vertices(document, path)
    chosen_crs = _crs(document, path, crs)
    if isinstance(first_object_id, bool) or not isinstance(first_object_id, (int, np.integer)):
        raise InputError(f"first_object_id: expected a whole number, got {first_object_id!r}")
    wanted = None if lod is None else _lod_text(lod)
    found = _collect_surfaces(document["CityObjects"], vertices, wanted, int(first_object_id),
                              path)
    surfaces, roots = found.surfaces, found.roots
    if wanted is not None and not surfaces:
        available = ", ".join(sorted(found.lods_seen, key=_lod_rank)) or "none"
        raise InputError(f"{path}: no surface geometry at LOD {wanted} (the file has LOD "
                         f"{available})")
    if not surfaces:
        raise InputError(f"{path}: no surfaces to use (no MultiSurface, CompositeSurface or "
                         "solid geometry in any CityObject)")
    skipped = {k: v for k, v in found.skipped.items() if v}
    if skipped:
        log.info("%s: skipped %s", path, ", ".join(f"{v} {k.replace('_', ' ')}"
                                                     for k, v in skipped.items()))
    targets = facets_from_surfaces(
        surfaces, spacing_m=spacing_m, sigma_m=sigma_m, crs=chosen_crs,
        object_names={i: n for n, i in roots.items()}, source=path,
        params={"origin": "citymodel", "lod": wanted or "highest",
                "version": str(document.get("version"))})
    return ModelTargets(targets.facets, targets.object_names, targets.facet_object,
                        targets.facet_semantic, path, {**skipped, **targets.skipped})
