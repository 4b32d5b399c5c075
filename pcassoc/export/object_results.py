"""Per-object results on the objects themselves: a GeoPackage layer of their footprints,
and attributes of the city model's objects.

``objects.gpkg``, layer ``objects`` — one feature per object with deformation rows and a
footprint (:mod:`pcassoc.facets.object_footprints`), a 2-D MultiPolygon in the run's CRS:

======================================  =================================================
``object_id``                           as in ``objects.csv``
``n_scatterers``                        members over all tracks
``tracks``                              the tracks that see it, comma-separated
``TRACK_member_velocity_m_per_yr``     per track the members' mean line-of-sight
``TRACK_member_velocity_se_m_per_yr``   velocity and its standard error, as in
                                        ``objects.csv`` (without track names
                                        ``member_velocity_m_per_yr`` …)
``n_tracks`` … ``motion_note``          the east and up columns of ``objects.csv``
======================================  =================================================

``objects.city.json`` — with a CityJSON city model as targets, a copy of it whose
linked city objects carry the same values as attributes named ``pcassoc_…`` (numbers as
numbers, no attribute where there is no value; ``pcassoc_…`` attributes of an earlier
run are removed first); cjio and 3-D viewers open it.

Both are written atomically.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pyarrow as pa

from ..facets.object_footprints import ObjectFootprints
from ..formats.geopackage import write_geopackage
from .atomic import atomic_path
from .deformation import MOTION_COLUMNS, motion_table

__all__ = ["OBJECTS_CITYJSON", "OBJECTS_GPKG", "object_values", "write_cityjson_attributes",
           "write_object_layer"]

OBJECTS_GPKG = "objects.gpkg"
OBJECTS_CITYJSON = "objects.city.json"


def object_values(result) -> dict[str, np.ndarray]:
    """(K,) columns of the K objects (object_id ≥ 0) of an ObjectDeformation, in object
    order: see the module doc."""
    whole = np.flatnonzero((result.surface == "all") & (result.object_id >= 0))
    object_id = result.object_id[whole]
    first = result.object_rows()
    first = first[result.object_id[first] >= 0]
    objects = result.object_id[first]
    at = np.searchsorted(objects, object_id)
    tracks = result.track[whole] if result.track is not None else np.full(len(whole), "")
    columns: dict[str, np.ndarray] = {
        "object_id": objects,
        "n_scatterers": np.bincount(at, weights=result.n_scatterers[whole],
                                    minlength=len(objects)).astype(np.int64),
        "tracks": np.array([", ".join(str(t) for t in tracks[at == k] if t)
                            for k in range(len(objects))], dtype=object),
    }
    for name in dict.fromkeys(str(t) for t in tracks):
        prefix = f"{name}_" if name else ""
        for field, values in (("member_velocity_m_per_yr", result.member_velocity_m_per_yr),
                              ("member_velocity_se_m_per_yr",
                               result.member_velocity_se_m_per_yr)):
            column = np.full(len(objects), np.nan)
            mine = tracks == name
            column[at[mine]] = values[whole][mine]
            columns[prefix + field] = column
    motion = motion_table(result)
    columns.update({name: np.asarray(motion[name])[first] for name in MOTION_COLUMNS})
    return columns


def write_object_layer(result, footprints: ObjectFootprints, path: str | os.PathLike[str]
                       ) -> Path | None:
    """Write ``objects.gpkg`` (module doc) of ``result``'s objects that have a footprint
    to ``path``; None (nothing written) when none has."""
    import shapely

    values = object_values(result)
    have = np.isin(values["object_id"], footprints.object_id)
    if not have.any():
        return None
    shapes = footprints.geometry[np.searchsorted(footprints.object_id,
                                                 values["object_id"][have])]
    table = {name: column[have] for name, column in values.items()}
    arrays = {name: pa.array(column.tolist(), type=pa.string()) if column.dtype == object
              else pa.array(column) for name, column in table.items()}
    arrays["geometry"] = pa.array(shapely.to_wkb(shapes).tolist(), type=pa.binary())
    final = Path(path)
    with atomic_path(final) as tmp:
        write_geopackage(pa.table(arrays), tmp, "objects", "geometry", footprints.crs,
                         geometry_type="MultiPolygon")
    return final


def _attribute(value: object) -> object | None:
    """A JSON attribute value (None: leave the attribute out)."""
    if isinstance(value, (float, np.floating)):
        return None if not math.isfinite(float(value)) else float(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    return str(value) if str(value) else None


def write_cityjson_attributes(result, object_names: dict[int, str],
                              source: str | os.PathLike[str], path: str | os.PathLike[str]
                              ) -> Path:
    """Write ``objects.city.json``: the CityJSON ``source`` with the values of
    :func:`object_values` as ``pcassoc_…`` attributes of the city objects named by
    ``object_names`` (object_id → the model's id); returns ``path``."""
    from ..facets.citymodel import load_cityjson  # the reader's own checks

    document = load_cityjson(str(source))
    city_objects = document["CityObjects"]
    for city_object in city_objects.values():  # no value of an earlier run stays
        attributes = city_object.get("attributes") if isinstance(city_object, dict) else None
        if isinstance(attributes, dict):
            for key in [k for k in attributes if k.startswith("pcassoc_")]:
                del attributes[key]
    values = object_values(result)
    for k, obj in enumerate(values["object_id"]):
        name = object_names.get(int(obj))
        if name not in city_objects:
            continue
        attributes = city_objects[name].setdefault("attributes", {})
        for column, array in values.items():
            value = _attribute(array[k])
            if column != "object_id" and value is not None:
                attributes[f"pcassoc_{column}"] = value
        attributes["pcassoc_object_id"] = int(obj)
    final = Path(path)
    with atomic_path(final) as tmp:
        Path(tmp).write_text(json.dumps(document, separators=(",", ":")), encoding="utf-8")
    return final
