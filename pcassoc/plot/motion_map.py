"""The map of each object's motion from several tracks: vertical velocity and the
horizontal (east) motion.

Plan view (x east, y north, the run's CRS, metres): each object's footprint
(:mod:`pcassoc.facets.object_footprints`) filled by its up velocity (a diverging colour
map centred on 0: red down, blue up; colour bar in mm/yr), an arrow from its centroid for
its east velocity (north is taken as zero, so the arrows run east or west; a key arrow
gives the scale), and its id.  Objects without a decomposition (one track, or lines of
sight too alike) are drawn hatched, without colour.  The title gives the ground's
(object −1) up and east when it has them.
"""

from __future__ import annotations

import numpy as np
from matplotlib.collections import PolyCollection
from matplotlib.colors import TwoSlopeNorm
from matplotlib.figure import Figure

from .figures import new_figure

__all__ = ["motion_map"]

_MM_PER_M = 1000.0
_CMAP = "RdBu"


def _rings(geometry) -> list[np.ndarray]:
    """The exterior rings (K, 2) of a MultiPolygon."""
    return [np.asarray(part.exterior.coords)[:, :2] for part in geometry.geoms]


def _ground_text(result) -> str:
    rows = np.flatnonzero((result.object_id == -1) & (result.surface == "all"))
    motion = result.motion
    if not len(rows) or not np.isfinite(motion.up_m_per_yr[rows[0]]):
        return ""
    g = rows[0]
    return (f"\nground: up {_MM_PER_M * motion.up_m_per_yr[g]:+.2f} ± "
            f"{_MM_PER_M * motion.up_se_m_per_yr[g]:.2f}, east "
            f"{_MM_PER_M * motion.east_m_per_yr[g]:+.2f} ± "
            f"{_MM_PER_M * motion.east_se_m_per_yr[g]:.2f} mm/yr")


def motion_map(result, footprints) -> Figure:
    """The map of ``result`` (an ObjectDeformation with its motion) on ``footprints``
    (an ObjectFootprints); see the module doc."""
    import shapely

    from ..export.object_results import object_values

    values = object_values(result)
    keep = np.isin(values["object_id"], footprints.object_id)
    ids = values["object_id"][keep]
    up = values["up_velocity_m_per_yr"][keep] * _MM_PER_M
    east = values["east_velocity_m_per_yr"][keep] * _MM_PER_M
    shapes = footprints.geometry[np.searchsorted(footprints.object_id, ids)]
    figure = new_figure(8.0, 7.0)
    ax = figure.add_subplot(1, 1, 1)
    done = np.isfinite(up)
    limit = max(float(np.abs(up[done]).max()) if done.any() else 1.0, 0.1)
    norm = TwoSlopeNorm(vcenter=0.0, vmin=-limit, vmax=limit)
    rings, colours = [], []
    for shape, value in zip(shapes, up):
        for ring in _rings(shape):
            rings.append(ring)
            colours.append(value)
    colours = np.array(colours)
    filled = PolyCollection([r for r, c in zip(rings, colours) if np.isfinite(c)],
                            array=colours[np.isfinite(colours)], cmap=_CMAP, norm=norm,
                            edgecolors="0.2", linewidths=0.6)
    ax.add_collection(filled)
    ax.add_collection(PolyCollection([r for r, c in zip(rings, colours) if not np.isfinite(c)],
                                     facecolors="none", edgecolors="0.5", hatch="///",
                                     linewidths=0.6))
    centre = (shapely.get_coordinates(shapely.centroid(shapes)) if len(shapes)
              else np.zeros((0, 2)))
    if done.any():
        span = float(np.ptp(np.concatenate(rings), axis=0).max()) if rings else 1.0
        largest = max(float(np.abs(east[done]).max()), 1e-6)
        scale = largest / (0.08 * span)  # the largest arrow: 8 % of the map's width
        arrows = ax.quiver(centre[done, 0], centre[done, 1], east[done], np.zeros(done.sum()),
                           angles="xy", scale_units="xy", scale=scale, width=0.004,
                           color="black", zorder=5)
        ax.quiverkey(arrows, 0.82, 0.04, largest, f"east {largest:.1f} mm/yr",
                     labelpos="W", coordinates="axes")
        figure.colorbar(filled, ax=ax, shrink=0.8, label="up velocity (mm/yr)")
    for (x, y), obj in zip(centre, ids):
        ax.annotate(str(obj), (x, y), xytext=(3, 3), textcoords="offset points", fontsize=7)
    if rings:
        xy = np.concatenate(rings)
        pad = 0.08 * float(np.ptp(xy, axis=0).max() or 10.0)
        ax.set_xlim(xy[:, 0].min() - pad, xy[:, 0].max() + pad)
        ax.set_ylim(xy[:, 1].min() - pad, xy[:, 1].max() + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    tracks = sorted({t for t in (result.track if result.track is not None else []) if t})
    ax.set_title(f"up (colour) and east (arrows) per object from {len(tracks)} tracks "
                 f"({', '.join(tracks)}); hatched: none{_ground_text(result)}", fontsize=9)
    return figure
