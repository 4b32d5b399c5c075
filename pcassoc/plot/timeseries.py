"""Time-series picture of the deformation per object: members, mean and fitted model.

One panel per object (or per object surface), stacked on a shared date axis: the
members' own series as thin grey lines, the object's mean series as dots, its fitted
linear + annual model (:mod:`pcassoc.deformation`) as a line, and the temperature on a
second axis when the result has one.  Displacements are drawn in millimetres along the
line of sight, positive towards the sensor.  PNG or SVG by the suffix, written with
:func:`~pcassoc.plot.figures.save_figure` (atomic, reproducible).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..constants import Surface
from ..deformation import SURFACE_ALL, ObjectDeformation
from ..errors import InputError
from .figures import check_format, new_figure, save_figure

__all__ = ["object_timeseries_figure", "plot_object_timeseries"]

#: Points of the model curve across the epochs (smooth at a year per ~90 points).
_MODEL_POINTS = 600
_MM_PER_M = 1000.0
_MEMBER_COLOUR, _MEAN_COLOUR, _MODEL_COLOUR, _TEMPERATURE_COLOUR = (
    "0.6", "#1f4e9a", "#d1495b", "#e8a33d")


def _select(result: ObjectDeformation, object_ids, max_objects: int, surface: str
            ) -> np.ndarray:
    """Group rows to draw: the given objects, or the ``max_objects`` with most members."""
    known = [SURFACE_ALL] + [s.label for s in Surface]
    if surface not in known:
        raise InputError(f"plot: surface: expected one of {', '.join(known)}, got {surface!r}")
    rows = np.flatnonzero(result.surface == surface)
    if object_ids is not None:
        wanted = np.asarray(list(object_ids), dtype=np.int64)
        found: dict[int, list[int]] = {}  # an object's rows: one per track
        for r in rows:
            found.setdefault(int(result.object_id[r]), []).append(int(r))
        missing = [int(i) for i in wanted if int(i) not in found]
        if missing:
            raise InputError(f"plot: object(s) {missing} have no {surface!r} row with linked "
                             f"scatterers; objects with one: {sorted(found)[:20]}")
        return np.array([r for i in wanted for r in found[int(i)]], dtype=np.int64)
    if max_objects < 1:
        raise InputError(f"plot: max_objects must be ≥ 1, got {max_objects}")
    # most members first, ties by object id: the same picture on every run
    order = np.lexsort((result.object_id[rows], -result.n_scatterers[rows]))
    return rows[order[:max_objects]]


def _title(result: ObjectDeformation, g: int, shown: int) -> str:
    name = ("ground / no object" if result.object_id[g] < 0
            else f"object {result.object_id[g]}")
    members = (f"{result.n_scatterers[g]} scatterers" if shown == result.n_scatterers[g]
               else f"{shown} of {result.n_scatterers[g]} scatterers shown")
    fit = result.mean_fit
    track = f", track {result.track[g]}" if result.has_tracks else ""
    parts = [f"{name} ({result.surface[g]}{track}, {members})",
             f"v = {fit.velocity_m_per_yr[g] * _MM_PER_M:.2f} mm/yr"]
    if np.isfinite(fit.amplitude_m[g]):
        parts.append(f"A = {fit.amplitude_m[g] * _MM_PER_M:.2f} mm, "
                     f"peak day {fit.peak_day_of_year[g]:.0f}")
    if np.isfinite(result.correlation[g]):
        parts.append(f"r(T) = {result.correlation[g]:.2f}")
    return "; ".join(parts)


def object_timeseries_figure(
    result: ObjectDeformation, *, object_ids=None, max_objects: int = 6,
    surface: str = SURFACE_ALL, max_members: int = 100, temperature: bool = True,
) -> Figure:
    """The figure :func:`plot_object_timeseries` writes (same parameters, no path)."""
    rows = _select(result, object_ids, max_objects, surface)
    if not len(rows):
        raise InputError(f"plot: nothing to draw: no object has linked scatterers with a "
                         f"displacement series (surface {surface!r})")
    group = result.object_group if surface == SURFACE_ALL else result.surface_group
    dates = np.asarray(result.dates, dtype="datetime64[D]")
    step = max(1, int((dates[-1] - dates[0]).astype(np.int64)) // _MODEL_POINTS)
    dense = np.arange(dates[0], dates[-1] + 1, step)
    model = result.mean_fit.model_m(dense, rows) * _MM_PER_M
    series = result.links.scatterers.series.displacement_m
    figure = new_figure(9.0, 0.6 + 2.4 * len(rows))
    axes = figure.subplots(len(rows), 1, sharex=True, squeeze=False)[:, 0]
    draw_temperature = temperature and result.temperature is not None
    for k, (ax, g) in enumerate(zip(axes, rows)):
        members = np.flatnonzero(group == g)[:max(0, max_members)]
        for member in members:  # its own epochs: a track's series has no other
            finite = np.isfinite(series[member])
            ax.plot(dates[finite], series[member, finite] * _MM_PER_M, color=_MEMBER_COLOUR,
                    linewidth=0.5, alpha=0.5)
        if len(members):
            ax.plot([], [], color=_MEMBER_COLOUR, linewidth=0.5, label="scatterers")
        ax.plot(dates, result.mean_series_m[g] * _MM_PER_M, "o", color=_MEAN_COLOUR,
                markersize=2.5, label="object mean")
        ax.plot(dense, model[k], color=_MODEL_COLOUR, linewidth=1.5,
                label=f"model ({result.mean_fit.model[g]})")
        ax.set_ylabel("LOS displacement (mm)")
        ax.set_title(_title(result, g, len(members)), fontsize=8, loc="left")
        ax.grid(True, linewidth=0.3, alpha=0.5)
        handles, labels = ax.get_legend_handles_labels()
        if draw_temperature:
            twin = ax.twinx()
            within = ((result.temperature.dates >= dates[0])
                      & (result.temperature.dates <= dates[-1]))
            line = twin.plot(result.temperature.dates[within],
                             result.temperature.value[within], color=_TEMPERATURE_COLOUR,
                             linewidth=0.7, alpha=0.8, label="temperature")
            twin.set_ylabel("temperature (°C)", color=_TEMPERATURE_COLOUR)
            # the displacements over the temperature curve, not under it
            ax.set_zorder(twin.get_zorder() + 1)
            ax.patch.set_visible(False)
            handles, labels = handles + line, labels + ["temperature"]
        if k == 0:
            figure.legend(handles, labels, fontsize=7, loc="outside upper center",
                          ncols=len(labels), frameon=False)
    axes[-1].set_xlabel("date")
    return figure


def plot_object_timeseries(
    result: ObjectDeformation, path: str | os.PathLike[str], *,
    object_ids=None, max_objects: int = 6, surface: str = SURFACE_ALL,
    max_members: int = 100, temperature: bool = True,
) -> Path:
    """Draw the deformation time series of objects and write them to ``path``.

    Parameters
    ----------
    result : ObjectDeformation
        From :func:`~pcassoc.deformation.object_deformation`.
    path : path-like
        ``.png`` or ``.svg``; its folder must exist.
    object_ids : iterable of int, optional
        The objects to draw, in this order; by default the ``max_objects`` objects with
        most members (ties by id).
    max_objects : int
        Panels when ``object_ids`` is not given.
    surface : str
        Which row of each object: ``'all'`` (every member) or a surface label.
    max_members : int
        Member series drawn per panel (the first in link order); the title says when
        some are left out.
    temperature : bool
        Draw the temperature (when the result has one) on a second axis.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    InputError
        For an unknown suffix, an object without such a row, or nothing to draw.
    """
    final = Path(path)
    check_format(final.suffix)  # before any work
    figure = object_timeseries_figure(result, object_ids=object_ids, max_objects=max_objects,
                                      surface=surface, max_members=max_members,
                                      temperature=temperature)
    return save_figure(figure, final)
