"""Deformation per linked object and per surface: group tables, member statistics and
the model of each group's mean series (see :mod:`pcassoc.deformation`, Per object)."""

from __future__ import annotations

import dataclasses
import logging
import os
from dataclasses import dataclass

import numpy as np

from ..constants import Surface
from ..errors import InputError
from ..io.ps_tracks import track_codes
from ..types import Links
from .chunks import row_chunks
from .correlation import detrended_correlation
from .fit import fit_displacement, fit_series
from .member_statistics import SURFACE_ALL, velocity_statistics
from .model import SeriesFit
from .object_motion import ObjectMotion, object_motion
from .temperature import TemperatureSeries, read_temperature_csv, temperature_at_epochs

__all__ = ["SURFACE_ALL", "ObjectDeformation", "group_sums", "groups", "object_deformation",
           "velocity_statistics"]

# the package's logger, not this module's: every log line of the step keeps one name
logger = logging.getLogger(__package__)



@dataclass(frozen=True)
class ObjectDeformation:
    """Deformation of the linked objects, their surfaces and their scatterers.

    G groups, in order of object_id, each object's ``'all'`` row first and then one row
    per surface (by :class:`~pcassoc.constants.Surface` code); N scatterers in link order.

    Attributes
    ----------
    links : Links
        The links the result is of (their scatterers carry the series).
    dates : (T,) datetime64[D]
        Epochs.
    scatterer_fit : SeriesFit
        The model of each of the N scatterers' own series (linked or not).
    scatterer_correlation, scatterer_correlation_n : (N,) float64, (N,) int64
        Each scatterer's detrended series against the temperature, and the epochs used
        (NaN and 0 without a temperature).
    surface_group, object_group : (N,) int64
        Row of each scatterer's (object, surface) and (object, 'all') group; -1 for
        scatterers that are unlinked or have no finite epoch (not members).
    object_id : (G,) int64
        Object of each group (-1: ground and points on no building).
    surface : (G,) str
        'all', 'roof', 'facade', 'ground' or 'other'.
    n_scatterers : (G,) int64
        Members (linked scatterers with at least one finite epoch).
    n_fitted : (G,) int64
        Members whose own series has a model (they make the velocity statistics).
    member_velocity_m_per_yr, member_velocity_std_m_per_yr : (G,) float64
        Mean and standard deviation (ddof 1) of the members' fitted velocities, m/yr.
    member_velocity_se_m_per_yr : (G,) float64
        Standard error of that mean, std / sqrt(n_fitted), m/yr (NaN for n_fitted < 2).
    mean_series_m : (G, T) float64
        Per-epoch mean of the members' finite displacements, metres (NaN: no member).
    mean_count : (G, T) int64
        Members averaged at each epoch.
    mean_fit : SeriesFit
        The model of each group's mean series.
    correlation, correlation_n : (G,) float64, (G,) int64
        The detrended mean series against the temperature, and the epochs used.
    temperature : TemperatureSeries or None
    temperature_at_epochs : (T,) float64 or None
        The temperature interpolated at ``dates``.
    track : (G,) str
        The track of each group ('' when the scatterers name no track).
    motion : ObjectMotion or None
        East and up of each group's (object, surface) from its tracks
        (:mod:`pcassoc.deformation.object_motion`).
    """

    links: Links
    dates: np.ndarray
    scatterer_fit: SeriesFit
    scatterer_correlation: np.ndarray
    scatterer_correlation_n: np.ndarray
    surface_group: np.ndarray
    object_group: np.ndarray
    object_id: np.ndarray
    surface: np.ndarray
    n_scatterers: np.ndarray
    n_fitted: np.ndarray
    member_velocity_m_per_yr: np.ndarray
    member_velocity_std_m_per_yr: np.ndarray
    member_velocity_se_m_per_yr: np.ndarray
    mean_series_m: np.ndarray
    mean_count: np.ndarray
    mean_fit: SeriesFit
    correlation: np.ndarray
    correlation_n: np.ndarray
    temperature: TemperatureSeries | None = None
    temperature_at_epochs: np.ndarray | None = None
    track: np.ndarray | None = None
    motion: ObjectMotion | None = None

    def __len__(self) -> int:
        return len(self.object_id)

    def object_rows(self) -> np.ndarray:
        """(K,) the first 'all' row of each of the K objects (and the ground, -1), in
        object order: one row per object, which carries its motion."""
        first = np.r_[True, self.object_id[1:] != self.object_id[:-1]] if len(self) else \
            np.zeros(0, bool)
        return np.flatnonzero(first & (self.surface == SURFACE_ALL))

    @property
    def has_tracks(self) -> bool:
        """Whether the scatterers name their tracks (a ``track`` column)."""
        return self.track is not None and any(self.track)


def groups(object_id: np.ndarray, surface: np.ndarray, member: np.ndarray,
           track: np.ndarray | None = None
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Group table (object_id (G,), surface code (G,), -1 for 'all', track code (G,))
    and each scatterer's surface and object group rows (-1 for non-members).

    Groups are sorted by object, then surface ('all' first), then track: the rows of one
    (object, surface) seen from several tracks are next to each other."""
    code = surface.astype(np.int64)
    track = np.zeros(len(code), dtype=np.int64) if track is None else track.astype(np.int64)
    n_tracks = int(track.max()) + 1 if len(track) else 1
    m = int(member.sum())
    keys = np.unique(np.concatenate([
        np.column_stack([object_id[member], code[member], track[member]]),
        np.column_stack([object_id[member], np.full(m, -1), track[member]])]), axis=0)
    keys = keys.reshape(-1, 3)
    # np.unique sorts rows lexicographically: by object, 'all' (-1) first, then codes,
    # then tracks; the flat key below keeps that order
    n_surface = len(Surface) + 1

    def flat(obj: np.ndarray, column: np.ndarray, tracks: np.ndarray) -> np.ndarray:
        return (obj * n_surface + column + 1) * n_tracks + tracks

    sorted_keys = flat(keys[:, 0], keys[:, 1], keys[:, 2])

    def rows(column: np.ndarray) -> np.ndarray:
        out = np.full(len(object_id), -1, dtype=np.int64)
        out[member] = np.searchsorted(sorted_keys, flat(object_id[member], column[member],
                                                        track[member]))
        return out

    return keys[:, 0], keys[:, 1], keys[:, 2], rows(code), rows(np.full(len(code), -1))


def group_sums(values: np.ndarray, group: np.ndarray, n_groups: int
               ) -> tuple[np.ndarray, np.ndarray]:
    """(G, T) sums of the finite values of each group's rows and their counts."""
    sums = np.zeros((n_groups, values.shape[1]))
    counts = np.zeros((n_groups, values.shape[1]), dtype=np.int64)
    for rows in row_chunks(len(values), values.shape[1]):
        g = group[rows]
        keep = np.flatnonzero(g >= 0)
        if not len(keep):
            continue
        order = keep[np.argsort(g[keep], kind="stable")]
        block = values[rows][order]
        finite = np.isfinite(block)
        sorted_groups = g[order]
        starts = np.flatnonzero(np.r_[True, sorted_groups[1:] != sorted_groups[:-1]])
        targets = sorted_groups[starts]
        sums[targets] += np.add.reduceat(np.where(finite, block, 0.0), starts, axis=0)
        counts[targets] += np.add.reduceat(finite.astype(np.int64), starts, axis=0)
    return sums, counts


def _correlation(fit: SeriesFit, dates: np.ndarray, values: np.ndarray,
                 temperature_at: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """(K,) the detrended series' correlation with the temperature and the epochs used
    (NaN and 0 without a temperature)."""
    if temperature_at is None:
        return np.full(len(values), np.nan), np.zeros(len(values), dtype=np.int64)
    return detrended_correlation(fit, dates, values, temperature_at)


def _mean_series(values: np.ndarray, surface_group: np.ndarray, code: np.ndarray,
                 owner_key: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(G, T) per-epoch mean of each group's members' finite ``values`` (N, T) and their
    counts: the surface groups from their members (``surface_group`` (N,)), each 'all'
    group (``code`` -1) from the surface groups of the same ``owner_key`` (G,) (object
    and track)."""
    sums, counts = group_sums(values, surface_group, len(code))
    # each member is in one surface group
    is_surface = code >= 0
    owner = np.flatnonzero(~is_surface)[
        np.searchsorted(owner_key[~is_surface], owner_key[is_surface])]
    np.add.at(sums, owner, sums[is_surface])
    np.add.at(counts, owner, counts[is_surface])
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(counts > 0, sums / counts, np.nan), counts


def object_deformation(links: Links,
                       temperature: TemperatureSeries | str | os.PathLike[str] | None = None,
                       *, seasonal: bool = True,
                       north_sigma_m_per_yr: float = 0.0) -> ObjectDeformation:
    """Fit every scatterer's series and each linked object's (and surface's) mean series.

    Parameters
    ----------
    links : Links
        Links whose ``scatterers.series`` is set.
    temperature : TemperatureSeries, path or None
        A temperature series (or a ``date,value`` CSV, :func:`read_temperature_csv`) to
        correlate the detrended series with.
    seasonal : bool
        False: linear models only.
    north_sigma_m_per_yr : float
        With several tracks, the north motion allowed for in each object's east and up
        errors (:func:`~pcassoc.deformation.object_motion.object_motion`).

    Returns
    -------
    ObjectDeformation

    Raises
    ------
    InputError
        When the scatterers have no series, there are fewer than 3 epochs, a linked
        surface code is unknown, or the temperature covers none of the epochs.

    Examples
    --------
    Two PS with displacement columns (metres, along the line of sight), on one roof:

    >>> import tempfile, pathlib
    >>> from pcassoc import Candidates, link, read_ps_table
    >>> table = pathlib.Path(tempfile.mkdtemp()) / "ps.csv"
    >>> _ = table.write_text("id,x,y,z,cxx,cxy,cxz,cyy,cyz,czz,d_20200101,d_20200401,"
    ...                      "d_20200701,d_20201001,d_20210101\\n"
    ...                      "PS1,0.2,0.1,6.4,1,0,0,0.25,0,0.5,0,-5e-4,-1e-3,-1.5e-3,-2e-3\\n"
    ...                      "PS2,0.9,0.2,6.3,1,0,0,0.25,0,0.5,0,-4e-4,-1.1e-3,-1.4e-3,-2.1e-3\\n")
    >>> roof = Candidates(np.array([[0.0, 0.0, 6.0], [1.0, 0.0, 6.0]]),
    ...                   np.tile([0.01, 0.0, 0.0, 0.01, 0.0, 0.01], (2, 1)),
    ...                   np.zeros(2, np.int64), np.zeros(2, np.int64),
    ...                   np.full(2, Surface.ROOF, np.uint8), np.arange(2))
    >>> links = link(read_ps_table(table), roof)  # both PS on the roof of building 0
    >>> result = object_deformation(links)
    >>> result.object_id.tolist(), result.surface.tolist(), result.n_scatterers.tolist()
    ([0, 0], ['all', 'roof'], [2, 2])
    >>> result.mean_fit.model.tolist(), (result.mean_fit.velocity_m_per_yr * 1e3).round(2)
    (['linear+seasonal', 'linear+seasonal'], array([-2.05, -2.05]))
    """
    series = links.scatterers.series
    if series is None:
        raise InputError(f"{links.scatterers.source}: the scatterers have no displacement "
                         "series; deformation per object needs a product with time series "
                         "(DePSI, EGMS)")
    if isinstance(temperature, (str, os.PathLike)):
        temperature = read_temperature_csv(temperature)
    dates, values = series.dates, series.displacement_m
    scatterer_fit = fit_series(series, seasonal=seasonal)
    temperature_at = (temperature_at_epochs(temperature, dates) if temperature is not None
                      else None)
    r_ps, n_ps = _correlation(scatterer_fit, dates, values, temperature_at)
    member = (np.asarray(links.status).astype(str) == "linked") & (scatterer_fit.n_epochs > 0)
    unknown = member & ~np.isin(links.surface, [int(s) for s in Surface])
    if unknown.any():
        row = int(np.flatnonzero(unknown)[0])
        raise InputError(f"Links.surface: unknown code {int(links.surface[row])} for "
                         f"scatterer {links.scatterers.ids[row]!r}")
    track_code, track_names = track_codes(links.scatterers)
    object_id, code, group_track, surface_group, object_group = groups(
        np.asarray(links.object_id, dtype=np.int64), np.asarray(links.surface), member,
        track_code)
    n_groups = len(object_id)
    mean_series, counts = _mean_series(values, surface_group, code,
                                       object_id * len(track_names) + group_track)
    n_scatterers = np.bincount(surface_group[member], minlength=n_groups)
    n_scatterers += np.bincount(object_group[member], minlength=n_groups)
    velocity = scatterer_fit.velocity_m_per_yr
    stats = [np.where(code >= 0, a, b) for a, b in zip(
        velocity_statistics(velocity, surface_group, n_groups),
        velocity_statistics(velocity, object_group, n_groups))]
    mean_fit = fit_displacement(dates, mean_series, seasonal=seasonal,
                                source=f"{series.source}: object mean series")
    r, r_n = _correlation(mean_fit, dates, mean_series, temperature_at)
    # code -1 ('all') indexes the last label
    labels = np.array([s.label for s in Surface] + [SURFACE_ALL])
    logger.info("deformation of %d scatterers (%d linked members) in %d objects, %d "
                "track(s)", len(values), int(member.sum()), len(np.unique(object_id)),
                len(track_names))
    result = ObjectDeformation(
        links, dates, scatterer_fit, r_ps, n_ps, surface_group, object_group, object_id,
        labels[code], n_scatterers.astype(np.int64), stats[0], stats[1], stats[2], stats[3],
        mean_series, counts, mean_fit, r, r_n, temperature, temperature_at,
        np.asarray(track_names, dtype=object)[group_track])
    return dataclasses.replace(result, motion=object_motion(
        result, north_sigma_m_per_yr=north_sigma_m_per_yr))
