"""The plotly figure of ``view.html``: traces of a :class:`~pcassoc.plot.scene.Scene`
drawn in the page's local frame (x − x0, y − y0, z − z0, metres; see
:func:`pcassoc.plot.html.local_origin`).

The background points coloured by label (pale tints), the facet outlines coloured by
surface kind (dark tones), the link lines scatterer → linked point and the scatterers
coloured like their links (:func:`~pcassoc.export.palette.link_colours`, the colours of
``links.ply``), the k-sigma error ellipsoids of the chosen scatterers, and an empty
trace the page's script moves onto the selected scatterer.  Arrays are float32 typed
arrays (:func:`~pcassoc.plot.view_encoding.b64`): WebGL draws in float32 anyway.
"""

from __future__ import annotations

import html
from typing import TYPE_CHECKING, Any

import numpy as np

from ..constants import Surface
from ..export.ellipsoids import ellipsoid_mesh
from ..export.palette import (
    GROUND_COLOUR,
    OBJECT_PALETTE,
    OTHER_COLOUR,
    UNLINKED_COLOUR,
    link_colours,
)
from .view_encoding import b64

if TYPE_CHECKING:
    from .scene import Scene

__all__ = ["ELLIPSOID_VERTICES", "page_figure"]

#: Icosphere subdivisions of a drawn ellipsoid: 42 vertices, 80 faces (smooth enough at
#: the size of a marker, 4× lighter than the 162 vertices of ``ellipsoids.ply``).
_ELLIPSOID_SUBDIVISIONS = 1
#: Vertices of one drawn ellipsoid (the page's script maps a clicked vertex to its row).
ELLIPSOID_VERTICES = 42

#: Background point colours: pale tints, so that the scatterers and links (the saturated
#: object palette of :mod:`pcassoc.export.palette`) stand out in front of them.
_POINT_COLOURS = {
    "roof": "#e3b5b5", "facade": "#b5c7dd", "ground": "#d6cdc4", "other": "#c8c8c8",
}
#: Facet outline colours: dark tones of the same hues.
_OUTLINE_COLOURS = {
    "roof": "#8b1a1a", "facade": "#1a3f8b", "ground": "#6b5444", "other": "#555555",
}
#: Colours of other point labels (LiDAR class names), in sorted label order: pale too.
_LABEL_COLOURS = ("#b9dcb0", "#d2c4e0", "#f0c6e0", "#e0e0a8", "#b0e0e6", "#f5d0a9",
                  "#c9d9ec", "#cfe8c5", "#ddd0ea", "#e6d3cf")
#: The link colour table: the object palette, then ground, other, unlinked.  A
#: scatterer's colour is an index into it, drawn through a stepwise colour scale (one
#: byte per scatterer instead of a colour string).
_LINK_TABLE = np.vstack([OBJECT_PALETTE, GROUND_COLOUR, OTHER_COLOUR, UNLINKED_COLOUR])


def _colour_index(scene: Scene, rows: np.ndarray) -> np.ndarray:
    """(K,) uint8 index into :data:`_LINK_TABLE` of the link colour of scatterer ``rows``."""
    surface_code = np.array(
        [Surface[s.upper()] if s.upper() in Surface.__members__ else Surface.OTHER
         for s in scene.surface[rows]], dtype=np.int64)
    rgb = link_colours(scene.object_id[rows], surface_code, scene.status[rows] == "linked")
    # link_colours keeps every colour in one place (links.ply, ellipsoids.ply); its RGB
    # is turned back into the table row here (the table's rows are distinct colours)
    table_key = (_LINK_TABLE.astype(np.int64) * [65536, 256, 1]).sum(axis=1)
    order = np.argsort(table_key)
    found = np.searchsorted(table_key[order], (rgb.astype(np.int64) * [65536, 256, 1]).sum(1))
    return order[found].astype(np.uint8)


def _colour_scale() -> list[list[Any]]:
    """A stepwise colour scale: value ``k`` (with cmin −0.5, cmax n − 0.5) is row k."""
    n = len(_LINK_TABLE)
    scale = []
    for k, (r, g, b) in enumerate(_LINK_TABLE.tolist()):
        scale += [[k / n, f"rgb({r},{g},{b})"], [(k + 1) / n, f"rgb({r},{g},{b})"]]
    return scale


def _coloured_by_index(index: np.ndarray) -> dict[str, Any]:
    return {"color": b64(index, "u1"), "colorscale": _colour_scale(), "cmin": -0.5,
            "cmax": len(_LINK_TABLE) - 0.5, "showscale": False}


def _label_colours(labels: list[str], known: dict[str, str]) -> dict[str, str]:
    others = [label for label in labels if label not in known]
    colours = {label: known[label] for label in labels if label in known}
    for k, label in enumerate(others):
        colours[label] = _LABEL_COLOURS[k % len(_LABEL_COLOURS)]
    return colours


def _point_traces(scene: Scene, origin: np.ndarray) -> list[dict[str, Any]]:
    """One marker trace per point label (a legend entry each, toggled by a click)."""
    labels = np.asarray(scene.points_label).astype(str)
    names = sorted(set(labels.tolist()))
    colours = _label_colours(names, _POINT_COLOURS)
    traces = []
    for label in names:
        xyz = np.asarray(scene.points_xyz, dtype=np.float64)[labels == label] - origin
        traces.append({
            "type": "scatter3d", "mode": "markers", "name": f"{label or 'unlabelled'} points",
            "x": b64(xyz[:, 0], "f4"), "y": b64(xyz[:, 1], "f4"), "z": b64(xyz[:, 2], "f4"),
            "marker": {"size": 1.5, "color": colours[label], "opacity": 0.6},
            "hoverinfo": "skip", "legendgroup": "points",
        })
    return traces


def _rings_xyz(rings: list[np.ndarray], origin: np.ndarray) -> np.ndarray:
    """Closed rings one after another, each followed by a NaN row (a gap in the line)."""
    parts = []
    for ring in rings:
        ring = np.asarray(ring, dtype=np.float64) - origin
        parts += [ring, ring[:1], np.full((1, 3), np.nan)]
    return np.concatenate(parts) if parts else np.empty((0, 3))


def _outline_traces(scene: Scene, origin: np.ndarray) -> list[dict[str, Any]]:
    """One line trace per surface kind: the facet outlines as closed loops."""
    surfaces = np.asarray(scene.facet_surface).astype(str)
    colours = _label_colours(sorted(set(surfaces.tolist())), _OUTLINE_COLOURS)
    traces = []
    for label in sorted(colours):
        rings = [scene.facet_outline[m] for m in np.flatnonzero(surfaces == label)]
        xyz = _rings_xyz(rings, origin)
        traces.append({
            "type": "scatter3d", "mode": "lines", "name": f"{label or 'unlabelled'} facets",
            "x": b64(xyz[:, 0], "f4"), "y": b64(xyz[:, 1], "f4"), "z": b64(xyz[:, 2], "f4"),
            "line": {"color": colours[label], "width": 2}, "connectgaps": False,
            "hoverinfo": "skip", "legendgroup": "facets",
        })
    return traces


#: marker symbols of the tracks, in order of first appearance (plotly's 3-D symbols)
_TRACK_SYMBOLS = ("circle", "diamond", "square", "cross", "x", "circle-open",
                  "diamond-open", "square-open")


def _track_symbols(scene: Scene) -> dict[str, str]:
    """Track name → marker symbol (empty for a run of one table; symbols repeat past
    eight tracks)."""
    if scene.track is None:
        return {}
    names = list(dict.fromkeys(np.asarray(scene.track).tolist()))
    return {name: _TRACK_SYMBOLS[k % len(_TRACK_SYMBOLS)] for k, name in enumerate(names)}


def page_figure(scene: Scene, rows: np.ndarray, origin: np.ndarray,
                ellipsoid_rows: np.ndarray, sigma: float, title: str
                ) -> tuple[dict[str, Any], dict[str, int], np.ndarray]:
    """The plotly figure (data, layout, config) and the index of each trace kind.

    ``rows`` ((K,) int) are the scatterer rows drawn, ``origin`` ((3,) m) the local
    frame's origin, ``ellipsoid_rows`` positions in ``rows`` of the scatterers whose
    ``sigma``-sigma ellipsoids are drawn.  Also returns the positions in ``rows`` of
    the linked scatterers, in the order of the link line segments.
    """
    ps_local = np.asarray(scene.ps_xyz, dtype=np.float64)[rows] - origin
    link_local = np.asarray(scene.link_xyz, dtype=np.float64)[rows] - origin
    colour = _colour_index(scene, rows)
    data = _point_traces(scene, origin) + _outline_traces(scene, origin)
    traces: dict[str, int] = {}

    linked = np.flatnonzero(np.isfinite(link_local).all(axis=1))
    segments = np.full((len(linked), 3, 3), np.nan)  # PS, linked point, gap
    segments[:, 0], segments[:, 1] = ps_local[linked], link_local[linked]
    segments = segments.reshape(-1, 3)
    traces["links"] = len(data)
    data.append({
        "type": "scatter3d", "mode": "lines", "name": "links",
        "x": b64(segments[:, 0], "f4"), "y": b64(segments[:, 1], "f4"),
        "z": b64(segments[:, 2], "f4"), "connectgaps": False,
        "line": {"width": 4, **_coloured_by_index(np.repeat(colour[linked], 3))},
        "hoverinfo": "none",
    })

    if len(ellipsoid_rows):
        vertices, faces = ellipsoid_mesh(
            np.asarray(scene.ps_xyz, dtype=np.float64)[rows[ellipsoid_rows]] - origin,
            np.asarray(scene.ps_cov, dtype=np.float64)[rows[ellipsoid_rows]],
            sigma=sigma, subdivisions=_ELLIPSOID_SUBDIVISIONS,
            ids=tuple(np.asarray(scene.ps_id)[rows[ellipsoid_rows]].tolist()))
        index_dtype = "u2" if len(vertices) <= 65536 else "i4"
        traces["ellipsoids"] = len(data)
        data.append({
            "type": "mesh3d", "name": f"{sigma:g}-sigma ellipsoids", "showlegend": True,
            "x": b64(vertices[:, 0], "f4"), "y": b64(vertices[:, 1], "f4"),
            "z": b64(vertices[:, 2], "f4"), "i": b64(faces[:, 0], index_dtype),
            "j": b64(faces[:, 1], index_dtype), "k": b64(faces[:, 2], index_dtype),
            "intensity": b64(np.repeat(colour[ellipsoid_rows], ELLIPSOID_VERTICES), "f4"),
            "intensitymode": "vertex", "colorscale": _colour_scale(), "cmin": -0.5,
            "cmax": len(_LINK_TABLE) - 0.5, "showscale": False, "opacity": 0.3,
            "flatshading": False, "hoverinfo": "none",
        })

    traces["ps"] = len(data)
    text = np.asarray(scene.ps_id)[rows].astype(object)
    marker = {"size": 4, "line": {"width": 0}, **_coloured_by_index(colour)}
    tracks = _track_symbols(scene)
    if tracks:  # one marker symbol per track, named in the legend below
        track = np.asarray(scene.track)[rows]
        marker["symbol"] = [tracks[t] for t in track.tolist()]
        text = text + " (" + track.astype(object) + ")"
    data.append({
        "type": "scatter3d", "mode": "markers", "name": "scatterers",
        "x": b64(ps_local[:, 0], "f4"), "y": b64(ps_local[:, 1], "f4"),
        "z": b64(ps_local[:, 2], "f4"), "text": text.tolist(),
        "hovertemplate": "%{text}<extra></extra>", "marker": marker,
    })
    traces["selected"] = len(data)
    data.append({
        "type": "scatter3d", "mode": "markers", "name": "selected", "x": [], "y": [],
        "z": [], "hoverinfo": "skip", "showlegend": False,
        "marker": {"size": 14, "symbol": "circle-open", "color": "#000000",
                   "line": {"width": 3, "color": "#000000"}},
    })

    for name, symbol in tracks.items():  # legend entries only: the key of the symbols
        data.append({"type": "scatter3d", "mode": "markers", "name": f"track {name}",
                     "x": [None], "y": [None], "z": [None], "hoverinfo": "skip",
                     "marker": {"size": 6, "symbol": symbol, "color": "#444444"}})

    def axis(name: str, value: float, direction: str) -> dict[str, Any]:
        return {"title": {"text": f"{name} − {value:.0f} m ({direction})"}}

    layout = {
        "title": {"text": html.escape(title), "x": 0.01, "font": {"size": 14}},
        "margin": {"l": 0, "r": 0, "t": 36, "b": 0},
        "legend": {"x": 0.0, "y": 0.95, "bgcolor": "rgba(255,255,255,0.7)"},
        "scene": {"aspectmode": "data", "xaxis": axis("x", origin[0], "east"),
                  "yaxis": axis("y", origin[1], "north"), "zaxis": axis("z", origin[2], "up")},
        "uirevision": "pcassoc", "font": {"family": "sans-serif"},
    }
    figure = {"data": data, "layout": layout,
              "config": {"responsive": True, "displaylogo": False}}
    return figure, traces, linked

