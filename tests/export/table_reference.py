"""facets.csv / facets.geojson, the three deformation tables and model_objects.csv written
cell by cell, a Python string per cell and a row at a time: the reference the columnar
writers of pcassoc.export must match byte for byte.

Facets: ``str.format`` of each NumPy scalar (``{:.12f}`` / ``{:.6f}``, ``{}``) joined with
commas; GeoJSON properties rounded with Python's ``round`` and Features encoded by
``json.dumps``.  Deformation: each value rounded with NumPy (``+ 0.0`` dropping the sign of
a rounded tiny negative), ``str.format``-ed or ``str``-ed and written by the csv module.
The tables' values themselves (fits, mean positions) come from the library: only how they
become text is the reference's own.
"""

from __future__ import annotations

import numpy as np

from pcassoc.constants import Surface
from pcassoc.export import deformation as deformation_module
from pcassoc.export import facets as facets_module
from pcassoc.export.deformation import TIMESERIES_CSV_COLUMNS
from pcassoc.export.facets import CSV_COLUMNS
from pcassoc.export.formats import height_members, wgs84_positions
from pcassoc.formats.csv_table import csv_text
from pcassoc.formats.geojson import (
    feature, feature_collection_chunks, json_number, rounded_positions)

_FACET_DECIMALS = {"nx": 12, "ny": 12, "nz": 12, "d": 6, "cx": 6, "cy": 6, "cz": 6,
                   "area_m2": 6, "rmse_m": 6, "z_min_m": 6, "z_max_m": 6}


# --------------------------------------------------------------------------- facets


def facets_csv(facets) -> str:
    """facets.csv as the row writer made it."""
    facets_module._check_surface_codes(facets)
    columns = facets_module._columns(facets)
    lines = [",".join(CSV_COLUMNS)]
    formats = {name: (f"{{:.{_FACET_DECIMALS[name]}f}}" if name in _FACET_DECIMALS else "{}")
               for name in CSV_COLUMNS}
    for row in range(len(facets)):
        lines.append(",".join(formats[name].format(columns[name][row]) for name in CSV_COLUMNS))
    return "\n".join(lines) + "\n"


def _is_degenerate(outline_xy) -> bool:
    """Fewer than three distinct corners seen from above, or thinner than 1 cm."""
    distinct = np.unique(outline_xy, axis=0)
    if len(distinct) < 3:
        return True
    extent = float(np.linalg.norm(distinct.max(axis=0) - distinct.min(axis=0)))
    if extent == 0.0:
        return True
    closed = facets_module._closed(outline_xy)
    return abs(facets_module._signed_area(closed)) / extent < facets_module._MIN_POLYGON_WIDTH_M


def _geometry(outline, lonlat, height):
    if len(outline) == 0:
        return None
    positions = rounded_positions(lonlat, height)
    if len(outline) == 1:
        return {"type": "Point", "coordinates": positions[0].tolist()}
    if np.array_equal(outline[0], outline[-1]):
        ring = positions
    else:
        ring = np.concatenate([positions, positions[:1]])
    if _is_degenerate(outline[:, :2]):
        return {"type": "LineString", "coordinates": ring.tolist()}
    if facets_module._signed_area(ring[:, :2]) < 0:
        ring = ring[::-1]
    return {"type": "Polygon", "coordinates": [ring.tolist()]}


def _z_range(facets, row, members):
    outline = facets.outline[row]
    z = outline[:, 2] if len(outline) else facets.point_xyz[members, 2]
    if len(z) == 0:
        return float("nan"), float("nan")
    return float(np.min(z)), float(np.max(z))


def _facet_properties(columns, row, z_range, datum) -> dict:
    properties: dict[str, object] = {}
    for name in CSV_COLUMNS:
        value = columns[name][row]
        if name == "surface":
            properties[name] = str(value)
        elif name in _FACET_DECIMALS:
            properties[name] = json_number(value, _FACET_DECIMALS[name])
        else:
            properties[name] = int(value)
    properties["z_min_m"] = json_number(z_range[0], _FACET_DECIMALS["z_min_m"])
    properties["z_max_m"] = json_number(z_range[1], _FACET_DECIMALS["z_max_m"])
    properties["height_datum"] = datum
    return properties


def facets_geojson(facets) -> str:
    """facets.geojson as the row writer made it (json.dumps of every Feature's dict)."""
    crs = facets_module._require_crs(facets)
    facets_module._check_surface_codes(facets)
    outlines = [np.asarray(o, dtype=np.float64).reshape(-1, 3) for o in facets.outline]
    counts = np.array([len(o) for o in outlines], dtype=np.int64)
    vertices = np.concatenate(outlines) if counts.sum() else np.zeros((0, 3))
    lonlat, height, bad = wgs84_positions(vertices, crs)
    assert not bad.any()
    height_info = height_members(crs, height is not None)
    starts = np.concatenate([[0], np.cumsum(counts)])
    member_rows = np.argsort(facets.point_facet, kind="stable")
    member_starts = np.searchsorted(facets.point_facet[member_rows], np.arange(len(facets) + 1))
    columns = facets_module._columns(facets)
    features = []
    for row in range(len(facets)):
        span = slice(starts[row], starts[row + 1])
        members = member_rows[member_starts[row]:member_starts[row + 1]]
        properties = _facet_properties(columns, row, _z_range(facets, row, members),
                                       height_info["height_datum"])
        features.append(feature(
            int(columns["facet_id"][row]),
            _geometry(outlines[row], lonlat[span], None if height is None else height[span]),
            properties))
    return "".join(feature_collection_chunks(height_info, [features]))


# --------------------------------------------------------------------------- deformation


_DEFORMATION_DECIMALS = deformation_module._DECIMALS


def deformation_cells(name: str, values) -> list[str]:
    """(K,) values as the row writer's CSV cells: fixed decimals for the float columns
    (NumPy-rounded, '' for NaN), ``str`` of every other value."""
    values = np.asarray(values)
    if name in _DEFORMATION_DECIMALS:
        rounded = np.round(values.astype(np.float64), _DEFORMATION_DECIMALS[name]) + 0.0
        form = f"{{:.{_DEFORMATION_DECIMALS[name]}f}}"
        return ["" if v != v else form.format(v) for v in rounded.tolist()]
    return [str(v) for v in values.tolist()]


def _rows(table, header: bool) -> str:
    return csv_text(zip(*(deformation_cells(name, values) for name, values in table.items())),
                    header=list(table) if header else None)


def _fit(result, fit, rows, correlation, correlation_n):
    return deformation_module._fit_table(fit, rows, correlation, correlation_n,
                                         result.temperature is not None)


def objects_csv(result) -> str:
    """objects.csv as the row writer made it (the columns: the library's)."""
    return _rows(deformation_module._objects_table(result), header=True)


def timeseries_csv(result, scatterer_rows: bool) -> str:
    """timeseries.csv as the row writer made it (one group's members at a time)."""
    dates = result.dates
    t = len(dates)
    date_text = np.asarray(dates, dtype="datetime64[D]").astype(str)
    temperature = (result.temperature_at_epochs if result.temperature_at_epochs is not None
                   else np.full(t, np.nan))
    mean_model = result.mean_fit.model_m(dates)
    series = result.links.scatterers.series
    ids = np.array(result.links.scatterers.ids, dtype=object)
    members = np.flatnonzero(result.surface_group >= 0) if scatterer_rows else np.zeros(0, int)
    members = members[np.argsort(result.surface_group[members], kind="stable")]
    starts = np.searchsorted(result.surface_group[members], np.arange(len(result) + 1))
    out = [_rows(dict.fromkeys(TIMESERIES_CSV_COLUMNS, np.zeros(0)), header=True)]
    for g in range(len(result)):
        out.append(_rows({
            "object_id": np.full(t, result.object_id[g]),
            "surface": np.full(t, result.surface[g]), "ps_id": np.full(t, ""),
            "date": date_text, "n_scatterers": result.mean_count[g],
            "displacement_m": result.mean_series_m[g], "model_m": mean_model[g],
            "temperature": temperature}, header=False))
        block = members[starts[g]:starts[g + 1]]
        k = len(block)
        if k:
            out.append(_rows({
                "object_id": np.full(k * t, result.object_id[g]),
                "surface": np.full(k * t, result.surface[g]),
                "ps_id": np.repeat(ids[block], t), "date": np.tile(date_text, k),
                "n_scatterers": np.full(k * t, ""),
                "displacement_m": series.displacement_m[block].ravel(),
                "model_m": result.scatterer_fit.model_m(dates, block).ravel(),
                "temperature": np.tile(temperature, k)}, header=False))
    return "".join(out)


def scatterers_csv(result) -> str:
    """scatterers_deformation.csv as the row writer made it (all rows at once)."""
    links = result.links
    labels = np.array([s.label for s in Surface])
    linked = np.asarray(links.status).astype(str) == "linked"
    surface = labels[np.where(linked, links.surface, 0).astype(np.intp)]
    table = {
        "ps_id": np.array(links.scatterers.ids, dtype=object),
        "status": np.asarray(links.status).astype(str),
        "object_id": np.where(linked, np.asarray(links.object_id).astype(str), ""),
        "surface": np.where(linked, surface, ""),
        **_fit(result, result.scatterer_fit, slice(None), result.scatterer_correlation,
               result.scatterer_correlation_n),
    }
    return _rows(table, header=True)


def scatterer_columns(result) -> dict[str, list[str]]:
    """The per-scatterer fit columns as the row writer's cells."""
    table = _fit(result, result.scatterer_fit, slice(None), result.scatterer_correlation,
                 result.scatterer_correlation_n)
    return {name: deformation_cells(name, values) for name, values in table.items()}


# --------------------------------------------------------------------------- model


def model_objects_csv(model) -> str:
    """model_objects.csv as the row writer made it."""
    rows = ([object_id, model.object_names[object_id], model.source]
            for object_id in sorted(model.object_names))
    return csv_text(rows, header=["object_id", "model_object", "source"])
