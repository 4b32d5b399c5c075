"""Several scatterer tables, one per track, as one table with a ``track`` column.

A building is usually seen from more than one track (ascending and descending, or
overlapping relative orbits).  Each table keeps its own line of sight per scatterer
(``Scatterers.look``) and its own displacement dates.  Merged:

- every scatterer carries its table's track name in the extra column ``track`` (a table
  that has a ``track`` column of its own keeps it);
- ids stay unique: an id found in more than one table becomes ``TRACK:ID`` in each of
  them (said once, in a warning); other ids are kept as they are;
- the displacement series are put on the union of the tables' dates, NaN where a track
  has no acquisition.  Nothing is interpolated: each scatterer's model is fitted to its
  own epochs (:mod:`pcassoc.deformation` skips NaN epochs), and a table without series
  gives NaN rows.
"""

from __future__ import annotations

import dataclasses
import logging
from collections import Counter
from typing import Sequence

import numpy as np

from ..errors import InputError
from ..types import DisplacementSeries, Scatterers

__all__ = ["TRACK_COLUMN", "merge_tracks", "track_codes"]

log = logging.getLogger(__name__)

#: The extra column naming each scatterer's track.
TRACK_COLUMN = "track"


def _unique_ids(parts: Sequence[Scatterers], names: Sequence[str]) -> list[tuple[str, ...]]:
    """Each part's ids, those found in more than one part prefixed with the track."""
    counts = Counter(i for part in parts for i in set(part.ids))
    shared = {i for i, n in counts.items() if n > 1}
    if not shared:
        return [part.ids for part in parts]
    renamed = [tuple(f"{name}:{i}" if i in shared else i for i in part.ids)
               for part, name in zip(parts, names)]
    clash = next((i for i, n in Counter(i for ids in renamed for i in ids).items() if n > 1),
                 None)
    if clash is not None:
        raise InputError(f"scatterer id {clash!r}: a table holds it, and it is also what an "
                         "id shared by several tables becomes (TRACK:ID); rename one of them")
    log.warning("%d scatterer id(s) appear in more than one table (e.g. %r); they are "
                "written as TRACK:ID", len(shared), sorted(shared)[0])
    return renamed


def _on_dates(part: Scatterers, dates: np.ndarray) -> DisplacementSeries:
    """The part's series on ``dates`` (a superset of its own), NaN elsewhere."""
    values = np.full((len(part), len(dates)), np.nan)
    if part.series is not None:
        columns = np.searchsorted(dates, part.series.dates)
        values[:, columns] = part.series.displacement_m
        return DisplacementSeries(dates, values, part.series.source)
    return DisplacementSeries(dates, values, f"{part.source} (no series)")


def merge_tracks(parts: Sequence[Scatterers], names: Sequence[str]) -> Scatterers:
    """One Scatterers of the tables ``parts``, the tracks ``names`` (one each, distinct),
    in order (see the module doc).  All parts must be in one CRS and, when there are
    several, have their line of sight; a table's own track column may not name another
    table's track.

    Examples
    --------
    >>> cov, down = np.eye(3)[None], np.array([[0.0, 0.0, -1.0]])  # looking straight down
    >>> a = Scatterers(("P1",), np.zeros((1, 3)), cov, down, source="asc.csv")
    >>> d = Scatterers(("P1",), np.ones((1, 3)), cov, down, source="desc.csv")
    >>> merged = merge_tracks([a, d], ["asc", "desc"])
    >>> merged.ids, merged.extra["track"].tolist()
    (('asc:P1', 'desc:P1'), ['asc', 'desc'])
    """
    if len(parts) != len(names):
        raise InputError(f"merge_tracks: {len(parts)} tables but {len(names)} track names")
    names = [str(name) for name in names]
    if any(not name for name in names) or len(set(names)) != len(names):
        raise InputError(f"track names: expected one distinct, non-empty name per table (by "
                         f"default its file's stem; name each with [[ps]] track), got "
                         f"{', '.join(map(repr, names))}")
    with_series = [p.series.dates for p in parts if p.series is not None]
    dates = np.unique(np.concatenate(with_series)) if with_series else None
    for part, name in zip(parts, names):
        if part.look is None and len(parts) > 1:
            raise InputError(f"{part.source}: no line of sight, which combining tracks "
                             "needs: incidence_deg and heading_deg columns (or EGMS los_*), "
                             "or the track's --look-incidence/--look-heading")
        own = (set(np.asarray(part.extra[TRACK_COLUMN]).astype(str))
               if TRACK_COLUMN in part.extra else set())
        other = own & (set(names) - {name})
        if other:
            raise InputError(f"{part.source}: its track column names {sorted(other)[0]!r}, "
                             "another table's track; rename the track or the table")
    merged = []
    for part, name, ids in zip(parts, names, _unique_ids(parts, names)):
        extra = dict(part.extra)
        if TRACK_COLUMN not in extra:
            extra[TRACK_COLUMN] = np.full(len(part), name, dtype=object)
        merged.append(dataclasses.replace(
            part, ids=ids, extra=extra,
            series=None if dates is None else _on_dates(part, dates)))
    return Scatterers.concatenate(merged)


def track_codes(scatterers: Scatterers) -> tuple[np.ndarray, tuple[str, ...]]:
    """(N,) int64 track code of each scatterer and the (K,) track names, in order of
    first appearance; one unnamed track (code 0, name '') without a ``track`` column."""
    if TRACK_COLUMN not in scatterers.extra:
        return np.zeros(len(scatterers), dtype=np.int64), ("",)
    labels = np.asarray(scatterers.extra[TRACK_COLUMN]).astype(str)
    names, first, codes = np.unique(labels, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")
    rank = np.empty(len(order), dtype=np.int64)
    rank[order] = np.arange(len(order))
    return rank[codes.ravel()].astype(np.int64), tuple(str(n) for n in names[order])
