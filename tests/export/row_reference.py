"""The link table written cell by cell with Python's csv and json modules: the reference
the columnar writers of pcassoc.export.links must match byte for byte.

Each cell is a Python object (a str, an int, a float rounded with NumPy, or None for an
empty cell), formatted with ``str.format`` for the CSV and encoded by ``json.dumps`` for
the GeoJSON, one row at a time.
"""

from __future__ import annotations

import csv
import io
import json

import numpy as np

from pcassoc.constants import Surface
from pcassoc.export.links import LINKS_CSV_COLUMNS, PS_COV_COLUMNS, extra_column_names
from pcassoc.export.link_checks import check_links
from pcassoc.types import COV6_TERMS

_DECIMALS = dict.fromkeys(
    ("x", "y", "z", "ps_x", "ps_y", "ps_z", "bhattacharyya", "mahalanobis2",
     "runner_up_bhattacharyya", "margin", "object_probability",
     "competing_object_probability"), 6)
_SIGNIFICANT = dict.fromkeys(PS_COV_COLUMNS, 10)
_LINK_ONLY = ("x", "y", "z", "facet_id", "object_id", "surface", "bhattacharyya",
              "mahalanobis2", "runner_up_bhattacharyya", "margin")


def _cells(values, empty, decimals=None, significant=None):
    values = np.asarray(values)
    if decimals is not None:
        values = np.round(values.astype(np.float64), decimals)
        empty = empty | ~np.isfinite(values)
    out = values.tolist()
    if significant is not None:
        empty = empty | ~np.isfinite(values.astype(np.float64))
        out = [float(f"{v:.{significant}g}") if np.isfinite(v) else v for v in out]
    for row in np.flatnonzero(empty):
        out[row] = None
    return out


def _evidence(links, n):
    evidence = links.objects
    if evidence is None:
        return {"object_probability": np.full(n, np.nan),
                "competing_object_id": np.full(n, -2), "competing_object_probability":
                np.full(n, np.nan), "object_ambiguous": np.full(n, -2)}
    known = np.isfinite(evidence.probability)
    return {"object_probability": evidence.probability,
            "competing_object_id": np.asarray(evidence.competing_object_id, np.int64),
            "competing_object_probability": evidence.competing_probability,
            "object_ambiguous": np.where(known, evidence.ambiguous.astype(np.int64), -2)}


def table(links) -> dict[str, list]:
    """Every column as a list of Python cells (None: empty)."""
    linked = check_links(links)
    n = len(linked)
    labels = np.array([s.label for s in Surface])
    raw = {"ps_id": np.array(links.scatterers.ids, dtype=str),
           "status": np.asarray(links.status).astype(str),
           "reason": np.asarray(links.reason).astype(str),
           "x": links.xyz[:, 0], "y": links.xyz[:, 1], "z": links.xyz[:, 2],
           "facet_id": np.asarray(links.facet_id, np.int64),
           "object_id": np.asarray(links.object_id, np.int64),
           "surface": labels[np.where(linked, links.surface, 0).astype(np.intp)],
           "bhattacharyya": links.bhattacharyya, "mahalanobis2": links.mahalanobis2,
           "n_candidates": np.asarray(links.n_candidates, np.int64),
           "runner_up_bhattacharyya": links.runner_up_bhattacharyya, "margin": links.margin,
           **_evidence(links, n),
           "ps_x": links.scatterers.xyz[:, 0], "ps_y": links.scatterers.xyz[:, 1],
           "ps_z": links.scatterers.xyz[:, 2]}
    for name, (i, j) in zip(PS_COV_COLUMNS, COV6_TERMS):
        raw[name] = links.scatterers.cov[:, i, j]
    out = {}
    for name in LINKS_CSV_COLUMNS:
        empty = ~linked if name in _LINK_ONLY else np.zeros(n, bool)
        if name == "reason":
            empty = raw[name] == ""
        if name in ("competing_object_id", "object_ambiguous"):
            empty = raw[name] < -1
        out[name] = _cells(raw[name], empty, _DECIMALS.get(name), _SIGNIFICANT.get(name))
    renamed = extra_column_names(links.scatterers.extra)
    for name, values in links.scatterers.extra.items():
        out[renamed[name]] = [str(v) for v in values]
    return out


def csv_text(links) -> str:
    """links.csv as the row writer made it."""
    columns = table(links)
    formats = {name: f"{{:.{d}f}}" for name, d in _DECIMALS.items()}
    formats.update({name: f"{{:.{p}g}}" for name, p in _SIGNIFICANT.items()})
    rows = zip(*(["" if v is None else formats[name].format(v) if name in formats else str(v)
                  for v in values] for name, values in columns.items()))
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(list(columns))
    writer.writerows(rows)
    return buffer.getvalue()


_NO_VALUE = {"", "nan", "-nan", "NaN", "inf", "-inf", "Infinity", "-Infinity"}


def json_numbers(texts: list[str]) -> list:
    """An extra column's texts as the numbers the json module reads from them (None where
    a text stands for no value), when each one is a JSON number; else the texts."""
    values = []
    for text in texts:
        if text in _NO_VALUE:
            values.append(None)
            continue
        try:
            value = json.loads(text)
        except ValueError:
            return texts
        if text != text.strip() or type(value) not in (int, float):
            return texts
        values.append(value)
    if all(v is None for v in values):
        return texts
    if any(type(v) is float for v in values):
        values = [None if v is None else float(v) for v in values]
    return values


def geojson_features(links, geometry, ps_lonlat, ps_h) -> list[dict]:
    """The Features as dicts: ``geometry`` (N, 2|3) rounded positions, ``ps_lonlat``
    (N, 2) rounded, ``ps_h`` (N,) heights (NaN: none)."""
    columns = table(links)
    renamed = extra_column_names(links.scatterers.extra)
    for name in links.scatterers.extra:
        columns[renamed[name]] = json_numbers(columns[renamed[name]])
    ps_h = _cells(ps_h, np.zeros(len(ps_h), bool), 4)
    features = []
    for row, position in enumerate(np.asarray(geometry).tolist()):
        properties = {name: values[row] for name, values in columns.items()}
        properties["ps_lon"], properties["ps_lat"] = np.asarray(ps_lonlat)[row].tolist()
        properties["ps_h"] = ps_h[row]
        features.append({"type": "Feature", "id": links.scatterers.ids[row],
                         "geometry": {"type": "Point", "coordinates": position},
                         "properties": properties})
    return features


def features_text(features: list[dict]) -> str:
    """The Features' JSON text joined by commas, as json.dumps writes the list."""
    return json.dumps(features, allow_nan=False, separators=(",", ":"))[1:-1]
