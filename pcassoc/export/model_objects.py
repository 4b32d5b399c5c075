"""Write the ids of a city model's objects: ``model_objects.csv``.

One row per object that a city model contributed to the candidates, ``object_id`` (the
integer in ``links.csv`` and ``facets.csv``) and ``model_object`` (the model's own id: a
CityJSON root object such as a Building, or a mesh's geometry name / component), with the
``source`` file; rows in object id order.  Written atomically.
"""

from __future__ import annotations

from pathlib import Path

from ..facets.surfaces import ModelTargets
from ..formats.csv_table import csv_text
from .atomic import atomic_write_text

__all__ = ["MODEL_OBJECTS_CSV", "write_model_objects"]

MODEL_OBJECTS_CSV = "model_objects.csv"


def write_model_objects(model: ModelTargets, out_dir: Path) -> Path:
    """Write ``out_dir/model_objects.csv`` (see the module doc); returns its path."""
    rows = ([object_id, model.object_names[object_id], model.source]
            for object_id in sorted(model.object_names))
    text = csv_text(rows, header=["object_id", "model_object", "source"])
    path = Path(out_dir) / MODEL_OBJECTS_CSV
    atomic_write_text(path, text)
    return path
