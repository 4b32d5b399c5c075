"""RFC 7946 GeoJSON text: numbers, positions, Features and FeatureCollections.

The encoding only: positions arrive as WGS84 lon/lat (degrees) and ellipsoidal heights
(metres) already transformed by the caller, and leave rounded to :data:`LONLAT_DECIMALS`
and :data:`HEIGHT_DECIMALS`.  The text is compact (no spaces) and holds no NaN, which
JSON cannot: a non-finite number is written as ``null`` (:func:`json_number`), anything
else non-finite is refused by the encoder.  A collection is produced in chunks
(:func:`feature_collection_chunks`), so the text of millions of Features need never be
held whole.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator

import numpy as np

__all__ = [
    "HEIGHT_DECIMALS",
    "LONLAT_DECIMALS",
    "feature",
    "feature_collection_chunks",
    "feature_collection_text",
    "geojson_text",
    "json_number",
    "rounded_positions",
]

#: GeoJSON positions: 1e-8 degree (about 1 mm) and 1e-4 m in height.
LONLAT_DECIMALS = 8
HEIGHT_DECIMALS = 4


def json_number(value: float, decimals: int | None = None) -> float | None:
    """A JSON-safe float (``None`` for NaN/inf, which JSON cannot hold).

    Examples
    --------
    >>> json_number(1.23456789, 3), json_number(float("nan")), json_number(2)
    (1.235, None, 2.0)
    """
    value = float(value)
    if not np.isfinite(value):
        return None
    return round(value, decimals) if decimals is not None else value


def rounded_positions(lonlat: np.ndarray, height: np.ndarray | None) -> np.ndarray:
    """(N, 2) or (N, 3) GeoJSON positions: lon/lat to 1e-8 degree, heights to 1e-4 m.

    Examples
    --------
    >>> rounded_positions(np.array([[4.123456789, 52.0]]), np.array([43.21234])).tolist()
    [[4.12345679, 52.0, 43.2123]]
    """
    positions = np.round(lonlat, LONLAT_DECIMALS)
    if height is not None:
        positions = np.column_stack([positions, np.round(height, HEIGHT_DECIMALS)])
    return positions


def geojson_text(value: object) -> str:
    """Compact JSON text of ``value`` (no spaces); a NaN or infinity raises ValueError.

    Examples
    --------
    >>> geojson_text({"type": "Point", "coordinates": [4.5, 52.0]})
    '{"type":"Point","coordinates":[4.5,52.0]}'
    """
    return json.dumps(value, allow_nan=False, separators=(",", ":"))


def feature(feature_id: object, geometry: dict | None, properties: dict) -> dict:
    """One GeoJSON Feature with its ``id``, ``geometry`` (None: none) and properties.

    Examples
    --------
    >>> feature(7, None, {"a": 1})
    {'type': 'Feature', 'id': 7, 'geometry': None, 'properties': {'a': 1}}
    """
    return {"type": "Feature", "id": feature_id, "geometry": geometry,
            "properties": properties}


def feature_collection_chunks(members: dict, feature_lists: Iterable[list[dict]]
                              ) -> Iterator[str]:
    """The text of a FeatureCollection, a list of Features at a time, ending in a newline.

    The same bytes as :func:`geojson_text` of the whole collection plus ``"\\n"``: the
    collection's ``type`` and ``members`` (foreign members, ``bbox``), then the Features
    of every list of ``feature_lists`` in order (each list encoded in one call), each
    list taken only when the text before it has been consumed.

    Examples
    --------
    >>> features = [feature(1, None, {}), feature(2, None, {})]
    >>> text = "".join(feature_collection_chunks({"bbox": [0, 1, 2, 3]},
    ...                                          [features[:1], [], features[1:]]))
    >>> text[:58]
    '{"type":"FeatureCollection","bbox":[0,1,2,3],"features":[{'
    >>> text == geojson_text({"type": "FeatureCollection", "bbox": [0, 1, 2, 3],
    ...                       "features": features}) + "\\n"
    True
    """
    return feature_collection_text(
        members, (geojson_text(features)[1:-1] for features in feature_lists if features))


def feature_collection_text(members: dict, feature_texts: Iterable[str | bytes]
                            ) -> Iterator[str | bytes]:
    """The text of a FeatureCollection from the text of its Features, ending in a newline.

    Each item of ``feature_texts`` is the JSON text of one or more Features joined by
    commas (empty items are skipped); the collection's ``type`` and ``members`` come
    first, as in :func:`feature_collection_chunks`.

    Examples
    --------
    >>> "".join(feature_collection_text({}, ['{"a":1}', "", '{"b":2}']))
    '{"type":"FeatureCollection","features":[{"a":1},{"b":2}]}\\n'
    """
    head = geojson_text({"type": "FeatureCollection", **members, "features": []})
    yield head[:-2]  # without the empty list's "]" and the collection's "}"
    first = True
    for text in feature_texts:
        if not text:
            continue
        if not first:
            yield ","
        yield text
        first = False
    yield "]}\n"
