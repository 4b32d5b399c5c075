"""Maps of the links over the facets, and :func:`write_plots`, every picture of a run.

A map is a plan view (x east, y north, in the scene's CRS, metres): the facet outlines
filled light by surface kind (ground below roofs; facades, vertical, as lines), each
scatterer drawn at its linked point (filled) or, when unlinked, at its own position
(hollow), with a thin line from its own position to the linked point.  Scatterers are
coloured by object — the palette of :mod:`pcassoc.export.palette`, as in ``links.ply`` —
or by line-of-sight velocity (a diverging colour map centred on 0, colour bar in mm/yr,
positive towards the sensor).  The map frames the facets and the linked points;
scatterers outside it are counted in the title.
"""

from __future__ import annotations

import logging
import os
import re
from pathlib import Path

import numpy as np
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from ..constants import Surface
from ..errors import InputError
from ..export.palette import (GROUND_COLOUR, OBJECT_PALETTE, OTHER_COLOUR,
                              link_colours)
from .ellipsoid import ellipsoid_figure
from .figures import SURFACE_COLOURS, check_format, new_figure, save_figure
from .scene import Scene

__all__ = ["COLOUR_BY", "DEFAULT_ELLIPSOID_VIEWS", "link_map", "write_link_map",
           "write_plots"]

logger = logging.getLogger(__name__)

#: What :func:`link_map` can colour the scatterers by.
COLOUR_BY = ("object", "velocity")
#: Ellipsoid views :func:`write_plots` draws when no scatterer is named: the most
#: ambiguous linked ones (smallest margin between the runner-up and the link).
DEFAULT_ELLIPSOID_VIEWS = 4
#: Velocity colour map: red away from the sensor (subsidence), blue towards it.
_VELOCITY_CMAP = "RdBu"
_MM_PER_M = 1000.0
#: Facet fill order, bottom to top, and fill opacity.
_FILL_ORDER = ("ground", "other", "roof")
_FILL_ALPHA = 0.25


#: Objects named one by one in the map's key; the others by their ids on the map.
KEY_OBJECTS = 12


def _surface_codes(labels: np.ndarray) -> np.ndarray:
    codes = np.zeros(len(labels), dtype=np.uint8)
    for surface in Surface:
        codes[labels == surface.label] = int(surface)
    return codes


def _frame(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """(2,) low and high corners of the map: facets and linked points, 5 % margin."""
    parts = [ring[:, :2] for ring in scene.facet_outline]
    parts.append(scene.link_xyz[scene.linked, :2])
    xy = np.concatenate(parts) if parts else np.zeros((0, 2))
    if not len(xy):  # nothing linked, no facets: frame the scatterers
        xy = scene.ps_xyz[:, :2][np.isfinite(scene.ps_xyz[:, :2]).all(axis=1)]
    if not len(xy):
        return np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    low, high = xy.min(axis=0), xy.max(axis=0)
    pad = 0.05 * max(float((high - low).max()), 10.0)
    return low - pad, high + pad


def _draw_facets(ax, scene: Scene) -> None:
    for label in _FILL_ORDER:
        rings = [ring[:, :2] for ring, kind in zip(scene.facet_outline, scene.facet_surface)
                 if kind == label and len(ring) >= 3]
        if rings:
            ax.add_collection(PolyCollection(
                rings, facecolors=SURFACE_COLOURS[label], edgecolors=SURFACE_COLOURS[label],
                alpha=_FILL_ALPHA, linewidths=0.4, zorder=1 + _FILL_ORDER.index(label)))
    walls = [ring[:, :2] for ring, kind in zip(scene.facet_outline, scene.facet_surface)
             if kind == "facade" and len(ring) >= 2]
    if walls:
        ax.add_collection(LineCollection(walls, colors=SURFACE_COLOURS["facade"],
                                         linewidths=1.2, alpha=0.8, zorder=4))


def link_map(scene: Scene, *, colour_by: str = "object") -> Figure:
    """The map of the scene's links over its facets.

    Parameters
    ----------
    scene : Scene
    colour_by : {'object', 'velocity'}
        Colour scatterers by linked object, or by ``scene.velocity_m_per_yr``.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    InputError
        For an unknown ``colour_by``, or 'velocity' when the scene has no velocities.
    """
    if colour_by not in COLOUR_BY:
        raise InputError(f"map colour: expected one of {', '.join(COLOUR_BY)}, got "
                         f"{colour_by!r}")
    if colour_by == "velocity" and scene.velocity_m_per_yr is None:
        raise InputError(f"{scene.source}: no velocities to colour the map by (the run had "
                         "no displacement series)")
    linked = scene.linked
    position = np.where(linked[:, None], scene.link_xyz, scene.ps_xyz)[:, :2]
    low, high = _frame(scene)
    inside = ((position >= low) & (position <= high)).all(axis=1)
    figure = new_figure(11.0, 8.0)
    ax = figure.add_subplot()
    _draw_facets(ax, scene)
    moved = linked & inside
    ax.add_collection(LineCollection(
        np.stack([scene.ps_xyz[moved, :2], position[moved]], axis=1), colors="0.35",
        linewidths=0.5, zorder=5))
    if colour_by == "object":
        rgb = link_colours(scene.object_id, _surface_codes(scene.surface), linked) / 255.0
        colours, norm = rgb, None
    else:
        velocity_mm = scene.velocity_m_per_yr * _MM_PER_M
        finite = np.isfinite(velocity_mm)
        vmax = float(np.abs(velocity_mm[finite]).max()) if finite.any() else 1.0
        norm = Normalize(-max(vmax, 1e-3), max(vmax, 1e-3))
        colours = np.where(finite, velocity_mm, 0.0)
    for filled in (True, False):
        rows = np.flatnonzero(inside & (linked == filled))
        if colour_by == "velocity":
            rows_c = colours[rows]
            no_value = ~np.isfinite(scene.velocity_m_per_yr[rows])
            kwargs = dict(c=rows_c, cmap=_VELOCITY_CMAP, norm=norm)
        else:
            no_value = np.zeros(len(rows), bool)
            kwargs = dict(c=colours[rows])
        if filled:
            artist = ax.scatter(position[rows, 0], position[rows, 1], s=22, marker="o",
                                edgecolors="black", linewidths=0.5, zorder=7, **kwargs)
            if colour_by == "velocity":
                figure.colorbar(artist, ax=ax, shrink=0.8,
                                label="line-of-sight velocity (mm/yr, + towards the sensor)")
        else:
            ax.scatter(position[rows, 0], position[rows, 1], s=26, marker="o",
                       facecolors="none", edgecolors="0.3", linewidths=1.0, zorder=6)
        if no_value.any():
            ax.scatter(position[rows[no_value], 0], position[rows[no_value], 1], s=22,
                       marker="o", facecolors="white", edgecolors="0.5", linewidths=0.8,
                       zorder=8)
    ax.set_xlim(low[0], high[0])
    ax.set_ylim(low[1], high[1])
    ax.set_aspect("equal", adjustable="box")
    ax.ticklabel_format(useOffset=False, style="plain")
    ax.tick_params(labelsize=7)
    crs = scene.crs.name if scene.crs is not None else "CRS unknown"
    ax.set_xlabel(f"x east (m, {crs})", fontsize=8)
    ax.set_ylabel("y north (m)", fontsize=8)
    outside = int(np.count_nonzero(~inside))
    title = (f"{int(linked.sum())} of {len(scene)} scatterers linked"
             + (f"; {outside} outside the map" if outside else "")
             + f" — coloured by {colour_by}")
    ax.set_title(f"{Path(scene.source).name or scene.source}: {title}", fontsize=9)
    handles = [Patch(facecolor=SURFACE_COLOURS[label], alpha=_FILL_ALPHA + 0.15,
                     label=label) for label in ("roof", "ground")]
    handles += [Line2D([], [], color=SURFACE_COLOURS["facade"], label="facade"),
                Line2D([], [], marker="o", mfc="0.6", mec="black", ls="none",
                       label="linked scatterer (at its point)"),
                Line2D([], [], marker="o", mfc="none", mec="0.3", ls="none",
                       label="unlinked scatterer"),
                Line2D([], [], color="0.35", lw=0.5, label="scatterer → linked point")]
    if colour_by == "object":
        handles += _object_key(ax, scene, position, linked & inside)
    # beside the map, not over it: no scatterer hides behind the key
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0),
              borderaxespad=0.0, fontsize=7, framealpha=0.85)
    return figure


def _object_key(ax, scene: Scene, position: np.ndarray, shown: np.ndarray) -> list:
    """The key of the object colours: a legend entry for each of the first
    :data:`KEY_OBJECTS` objects (then a count of the others), the ground and other linked
    points; and each object's id written on the map at the median of its scatterers."""
    object_id = np.asarray(scene.object_id, dtype=np.int64)
    ids = np.unique(object_id[shown & (object_id >= 0)])
    handles = []
    for k, oid in enumerate(ids):
        rows = shown & (object_id == oid)
        x, y = np.median(position[rows], axis=0)
        ax.annotate(str(int(oid)), (x, y), fontsize=6, ha="center", va="center", zorder=9,
                    xytext=(0, 9), textcoords="offset points",
                    bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.8))
        if k < KEY_OBJECTS:
            handles.append(_key_marker(OBJECT_PALETTE[oid % len(OBJECT_PALETTE)],
                                       f"object {int(oid)}"))
    if len(ids) > KEY_OBJECTS:
        handles.append(Line2D([], [], ls="none",
                              label=f"… {len(ids) - KEY_OBJECTS} more objects (ids on the map)"))
    surface = _surface_codes(scene.surface)
    no_object = shown & (object_id < 0)
    if (no_object & (surface == Surface.GROUND)).any():
        handles.append(_key_marker(GROUND_COLOUR, "ground (no object)"))
    if (no_object & (surface != Surface.GROUND)).any():
        handles.append(_key_marker(OTHER_COLOUR, "other, no object (trees, cars, street)"))
    return handles


def _key_marker(rgb: np.ndarray, label: str) -> Line2D:
    return Line2D([], [], marker="o", mfc=np.asarray(rgb) / 255.0, mec="black", mew=0.5,
                  ls="none", label=label)


def write_link_map(scene: Scene, path: str | os.PathLike[str], *,
                   colour_by: str = "object") -> Path:
    """:func:`link_map` written to ``path`` (``.png`` or ``.svg``), atomically."""
    check_format(Path(path).suffix)
    return save_figure(link_map(scene, colour_by=colour_by), path)


def _file_name(ps_id: str) -> str:
    """A file-name-safe form of a scatterer id (other characters become ``_``)."""
    return re.sub(r"[^A-Za-z0-9._-]", "_", ps_id) or "_"


def write_plots(scene: Scene, out_dir: str | os.PathLike[str], ps_ids=None,
                formats=("png",), *, sigma: float = 2.0, deformation=None,
                footprints=None) -> list[Path]:
    """Write the pictures of a run into ``out_dir`` (created when missing).

    ``map_objects.<fmt>`` (:func:`link_map` by object); ``map_velocity.<fmt>`` when the
    scene has velocities; ``ellipsoid_<id>.<fmt>`` (:func:`ellipsoid_figure`) for each
    of ``ps_ids``, by default the :data:`DEFAULT_ELLIPSOID_VIEWS` most ambiguous linked
    scatterers (:meth:`Scene.most_ambiguous`); and ``timeseries.<fmt>``
    (:func:`pcassoc.plot.timeseries.plot_object_timeseries`) when ``deformation`` (an
    :class:`~pcassoc.deformation.ObjectDeformation`) is given; ``map_motion.<fmt>``
    (:func:`pcassoc.plot.motion_map.motion_map`) when it has an object seen by two or
    more tracks and the objects' ``footprints`` are given.

    Parameters
    ----------
    scene : Scene
    out_dir : path-like
    ps_ids : iterable of str, optional
        Scatterers to draw the ellipsoid views of (every id is checked first).
    formats : iterable of {'png', 'svg'}
    sigma : float
        k of the k-sigma ellipses.
    deformation : ObjectDeformation, optional
    footprints : ObjectFootprints, optional

    Returns
    -------
    list of pathlib.Path
        The files written, in the order above.

    Raises
    ------
    InputError
        For an unknown format or scatterer id, before anything is written.

    Examples
    --------
    The object map and one ellipsoid view of a run on the street sample:

    >>> import tempfile
    >>> from pcassoc import AssociationOptions, Scene, associate
    >>> run = associate(["samples/street/street_lidar.laz"], "samples/street/ps_street.csv",
    ...                 tempfile.mkdtemp(), AssociationOptions(facets=None, ellipsoids=False))
    >>> from pcassoc import write_plots
    >>> written = write_plots(Scene.from_results(run.links), tempfile.mkdtemp(),
    ...                       ps_ids=["S001"])
    >>> [path.name for path in written]
    ['map_objects.png', 'ellipsoid_S001.png']
    """
    formats = [check_format(f) for f in formats]
    if not formats:
        raise InputError("plot formats: expected at least one of png, svg")
    if ps_ids is None:
        rows = scene.most_ambiguous(DEFAULT_ELLIPSOID_VIEWS).tolist()
    else:
        rows = [scene.row_of(ps_id) for ps_id in ps_ids]
    folder = Path(out_dir)
    if folder.exists() and not folder.is_dir():
        raise InputError(f"{folder}: the plot folder exists and is not a folder")
    folder.mkdir(parents=True, exist_ok=True)
    figures: list[tuple[str, Figure]] = [("map_objects", link_map(scene))]
    if scene.velocity_m_per_yr is not None and np.isfinite(scene.velocity_m_per_yr).any():
        figures.append(("map_velocity", link_map(scene, colour_by="velocity")))
    names = set()
    for row in rows:
        name = f"ellipsoid_{_file_name(str(scene.ps_id[row]))}"
        while name in names:  # two ids that differ only in unsafe characters
            name += "_"
        names.add(name)
        figures.append((name, ellipsoid_figure(scene, row, sigma=sigma)))
    written = [save_figure(figure, folder / f"{name}.{fmt}")
               for name, figure in figures for fmt in formats]
    if deformation is not None:
        from .timeseries import plot_object_timeseries  # here: it loads the deformation stage

        written += [plot_object_timeseries(deformation, folder / f"timeseries.{fmt}")
                    for fmt in formats]
        motion = deformation.motion
        if footprints is not None and motion is not None \
                and np.isfinite(motion.up_m_per_yr).any():
            from .motion_map import motion_map

            figure = motion_map(deformation, footprints)
            written += [save_figure(figure, folder / f"map_motion.{fmt}") for fmt in formats]
    logger.info("wrote %d pictures to %s", len(written), folder)
    return written
