"""Write the ids of a city model's objects: ``model_objects.csv``.

One row per object that a city model contributed to the candidates, ``object_id`` (the
integer in ``links.csv`` and ``facets.csv``) and ``model_object`` (the model's own id: a
CityJSON root object such as a Building, or a mesh's geometry name / component), with the
``source`` file; rows in object id order, quoted as the csv module quotes them.  Written
atomically, from columns.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..facets.surfaces import ModelTargets
from ..formats import text_columns as tc
from ..formats.csv_table import csv_text
from .atomic import atomic_path
from .formats import write_text_chunks

__all__ = ["MODEL_OBJECTS_CSV", "write_model_objects"]

MODEL_OBJECTS_CSV = "model_objects.csv"


def _text(value: object) -> str:
    """A cell as the csv module writes it before quoting (None: empty)."""
    return "" if value is None else str(value)


def write_model_objects(model: ModelTargets, out_dir: Path) -> Path:
    """Write ``out_dir/model_objects.csv`` (see the module doc); returns its path."""
    ids = sorted(model.object_names)
    chunks = [csv_text([], header=["object_id", "model_object", "source"])]
    if ids:
        source = tc.csv_string_cells([_text(model.source)])
        chunks.append(tc.csv_rows([
            tc.int_cells(np.array(ids, dtype=np.int64)),
            tc.csv_string_cells([_text(model.object_names[i]) for i in ids]),
            np.broadcast_to(source, (len(ids), source.shape[1]))]))
    path = Path(out_dir) / MODEL_OBJECTS_CSV
    with atomic_path(path) as tmp:
        write_text_chunks(chunks, tmp)
    return path
