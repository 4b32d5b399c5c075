"""Visibility-aware linking: each scatterer linked only to candidates its radar can see.

The scatterers are grouped by line of sight (one group per track,
:func:`~pcassoc.association.visibility.los_groups`); per group the candidates facing the
sensor and not hidden from it (:func:`~pcassoc.association.visibility.visible_candidates`)
are the only ones gated and ranked (:func:`~pcassoc.association.link.link_masked`), and
the links are put back in the scatterers' order.  What visibility did is reported: the
candidates each test removed (per track), and per scatterer whether it decided the link
(``visibility_decided``: the candidate that wins without the tests was removed by them).
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass

import numpy as np

from ..constants import DEFAULT_GATE_PROBABILITY
from ..types import Candidates, Facets, Links, ObjectEvidence, Points, Scatterers
from .link import link_masked
from .visibility import (
    FacetVisibility,
    Occluders,
    Visibility,
    facet_visibility,
    line_of_sight,
    los_groups,
    visible_candidates,
)

__all__ = ["TrackVisibility", "VisibleLinks", "link_visible", "track_visibility"]

log = logging.getLogger(__name__)

#: Links columns that hold one value per scatterer (merged from the groups by row)
_PER_SCATTERER = ("status", "reason", "candidate", "runner_up", "xyz", "facet_id",
                  "object_id", "surface", "bhattacharyya", "mahalanobis2",
                  "runner_up_bhattacharyya", "n_candidates")


@dataclass(frozen=True)
class VisibleLinks:
    """Links under the visibility tests, and what the tests did.

    Attributes
    ----------
    links : Links
        In the scatterers' order.
    decided : (N,) bool
        The candidate that would win without the tests was removed by them (the link
        went to another candidate, or to none).
    counts : list of dict
        Per line-of-sight group: ``scatterers``, the candidate counts of
        :meth:`~pcassoc.association.visibility.Visibility.counts`, ``rays``, ``seconds``
        and ``u_to_sensor``.
    facets : list of FacetVisibility
        Per group, the observable share, shadow and layover of every facet.
    """

    links: Links
    decided: np.ndarray
    counts: list[dict]
    #: per line-of-sight group: what the track observes of each facet (shadow, layover),
    #: when facets and a resolution cell were given
    facets: list[FacetVisibility] = ()
    #: the tests behind these links, to link another method under the same visibility
    tracks: TrackVisibility | None = None

    def summary(self) -> str:
        """A few lines for the run's report."""
        lines = [f"visibility: {int(self.decided.sum())} of {len(self.decided)} links decided "
                 "by the line of sight (their best candidate without the tests was hidden "
                 "or faced away)"]
        for k, group in enumerate(self.counts):
            lines.append(
                f"  track {k + 1} ({group['scatterers']} scatterers): of "
                f"{group['candidates']:,} candidates {group['backfacing']:,} face away, "
                f"{group['occluded_by_mesh']:,} hidden by facets, "
                f"{group['occluded_by_raster']:,} hidden under the height raster; "
                f"{group['rays']:,} rays in {group['seconds']:.2f} s")
        return "\n".join(lines)


def _merged(scatterers: Scatterers, parts: list[tuple[np.ndarray, Links]]) -> Links:
    """One Links over all ``scatterers`` from per-group Links of ``scatterers.subset(rows)``."""
    if len(parts) == 1 and np.array_equal(parts[0][0], np.arange(len(scatterers))):
        links = parts[0][1]
        return Links(scatterers, links.method, links.gate_probability,
                     *(getattr(links, name) for name in _PER_SCATTERER), crs=links.crs,
                     objects=links.objects, decide=links.decide)
    first = parts[0][1]

    def merged(name: str, of=lambda links: links) -> np.ndarray:
        sample = getattr(of(first), name)
        out = np.empty((len(scatterers),) + sample.shape[1:], dtype=sample.dtype)
        for rows, links in parts:
            out[rows] = getattr(of(links), name)
        return out

    objects = None
    if first.objects is not None:
        objects = ObjectEvidence(**{field.name: merged(field.name, lambda k: k.objects)
                                    for field in dataclasses.fields(ObjectEvidence)})
    return Links(scatterers, first.method, first.gate_probability,
                 **{name: merged(name) for name in _PER_SCATTERER}, crs=first.crs,
                 objects=objects, decide=first.decide)


@dataclass(frozen=True)
class TrackVisibility:
    """What each line of sight can see, computed once and shared by every method linked
    under it (so that methods compared under visibility get the same candidates).

    Attributes
    ----------
    groups : list of (rows, Visibility)
        Per line-of-sight group: (M,) int rows of the scatterers, and the candidates
        that group's sensor can see.
    facets : list of FacetVisibility
        Per group, the observable share, shadow and layover of every facet (empty when
        no resolution cell or no facets were given).
    """

    groups: list[tuple[np.ndarray, Visibility]]
    facets: list[FacetVisibility] = ()


def track_visibility(scatterers: Scatterers, candidates: Candidates, facets: Facets | None,
                     points: Points | None = None, *, incidence_deg: float | None = None,
                     heading_deg: float | None = None,
                     resolution_cell_m: tuple[float, float] | None = None
                     ) -> TrackVisibility:
    """The visibility tests of every line-of-sight group of ``scatterers`` (parameters as
    :func:`link_visible`), without linking."""
    los = line_of_sight(scatterers, incidence_deg, heading_deg)
    occluders = Occluders.from_facets(facets, points)
    groups, per_facet = [], []
    for rows, unit in los_groups(los):
        visibility = visible_candidates(candidates, facets, -unit, occluders)
        groups.append((rows, visibility))
        if resolution_cell_m is not None and facets is not None and len(facets):
            per_facet.append(facet_visibility(facets, -unit, occluders,
                                              range_cell_m=resolution_cell_m[0],
                                              azimuth_cell_m=resolution_cell_m[1]))
        log.info("visibility, track of %d scatterers: %s", len(rows), visibility.counts())
    return TrackVisibility(groups, per_facet)


def link_visible(scatterers: Scatterers, candidates: Candidates, facets: Facets | None,
                 points: Points | None = None, *, incidence_deg: float | None = None,
                 heading_deg: float | None = None, method: str = "bhattacharyya",
                 gate_probability: float = DEFAULT_GATE_PROBABILITY, progress: bool = False,
                 resolution_cell_m: tuple[float, float] | None = None,
                 tracks: TrackVisibility | None = None,
                 decide: str = "candidate") -> VisibleLinks:
    """Link ``scatterers`` to the ``candidates`` their radar can see (see the module doc).

    Parameters
    ----------
    scatterers : Scatterers
        With ``look`` (from the product or its angle columns), or give the track's
        ``incidence_deg`` and ``heading_deg`` (right-looking).
    candidates : Candidates
        Made by :func:`~pcassoc.association.candidates_from` from ``points`` and
        ``facets``.
    facets : Facets or None
        The candidates' facets: their normals (backface test) and their outlines (the
        occluding mesh).  None: only the height-raster rule applies.
    points : Points, optional
        The LiDAR, for the height raster of candidates on no facet.
    method, gate_probability, progress, decide
        As :func:`~pcassoc.association.link.link`.
    resolution_cell_m : (range, azimuth) metres, optional
        The sensor's resolution cell: also compute each facet's shadow and layover per
        track (:func:`~pcassoc.association.visibility.facet_visibility`).
    tracks : TrackVisibility, optional
        The tests already run for these scatterers and candidates
        (:func:`track_visibility`, or ``VisibleLinks.tracks`` of an earlier call): link
        another method under the same visibility without running them again.
    """
    if tracks is None:
        tracks = track_visibility(scatterers, candidates, facets, points,
                                  incidence_deg=incidence_deg, heading_deg=heading_deg,
                                  resolution_cell_m=resolution_cell_m)
    parts, decided, counts = [], np.zeros(len(scatterers), dtype=bool), []
    for rows, visibility in tracks.groups:
        found = link_masked(scatterers.subset(rows), candidates, visibility.usable,
                            method=method, gate_probability=gate_probability,
                            progress=progress, decide=decide)
        parts.append((rows, found.links))
        decided[rows] = found.winner_changed
        counts.append({"scatterers": len(rows), **visibility.counts(),
                       "rays": visibility.rays_cast + visibility.raster_rays,
                       "seconds": visibility.seconds, "u_to_sensor": visibility.u_to_sensor})
    return VisibleLinks(_merged(scatterers, parts), decided, counts, tracks.facets, tracks)
