"""Monte-Carlo on the sample's two tracks: the per-object east and up standard errors that
pcassoc reports are the spread of its estimates over noise realisations (as its
estimator of a track's error expects when the members differ by noise alone).

The sample's scatterers (samples/asar_delft: the descending scene and church PS, the
ascending table), each on its true object and surface, with the tracks' lines of sight
and dates; the series are drawn again for every realisation with the generator's model
(samples/ascending_track.py) and the planted motion (object_motion.csv).  Only the noise
changes between realisations: the spread of the estimates around the planted motion is
what the standard errors should be."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from conftest import REPO
from pcassoc.association.sensor_direction import line_of_sight
from pcassoc.constants import Surface
from pcassoc.deformation import object_deformation
from pcassoc.types import DisplacementSeries, Links, Scatterers

SAMPLE = REPO / "samples" / "asar_delft"
REALISATIONS = 120


def _rows(name: str) -> list[dict[str, str]]:
    with open(SAMPLE / name, newline="") as handle:
        return list(csv.DictReader(handle))


def _tracks():
    """Per track: rows (with truth_object, truth_surface), (incidence, heading), dates."""
    truth = json.loads((SAMPLE / "truth.json").read_text())
    geometry = truth["geometry"]
    church = [{**r, "truth_object": "0", "truth_surface": "roof"} for r in
              _rows("ps_master_radar.csv")]
    descending = church + _rows("ps_scene_radar.csv")
    dates = [e["date"] for e in truth["epochs"]]
    master = truth["deformation"]["reference_epoch"]
    ascending = _rows("ps_ascending.csv")
    asc = truth["deformation"]["ascending"]
    return {"descending": (descending, (geometry["scene_centre_incidence_deg"],
                                        geometry["scene_centre_heading_deg"]), dates, master),
            "ascending": (ascending, (asc["incidence_deg"], asc["heading_deg"]),
                          asc["epochs"], asc["reference_epoch"])}


def _inflation(dof: int) -> float:
    """E[max(X / dof, 1)], X ~ χ²(dof): the mean of max(s², σ²) / σ² for a sample variance
    s² of dof degrees of freedom (1 for dof 0: a lone member's own error)."""
    from scipy import integrate, stats

    if dof == 0:
        return 1.0
    chi2 = stats.chi2(dof)
    tail = integrate.quad(lambda x: x / dof * chi2.pdf(x), dof, np.inf)[0]
    return float(chi2.cdf(dof) + tail)


def _links(tracks, motion, rng) -> Links:
    """The scatterers of every track with series drawn from ``rng``, each linked to its
    true object and surface."""
    import ascending_track

    all_dates = np.unique(np.concatenate([np.array(t[2], dtype="datetime64[D]")
                                          for t in tracks.values()]))
    ids, look, values, obj, surface, track = [], [], [], [], [], []
    for name, (rows, (incidence, heading), dates, reference) in tracks.items():
        rows = [dict(r) for r in rows]
        columns = ascending_track.los_series(
            rows, lambda r: int(r["truth_object"]),
            ascending_track.to_sensor(incidence, heading), motion, lambda o: 0.0, dates,
            reference, np.zeros(len(dates)), 0.001, rng)
        at = np.searchsorted(all_dates, np.array(dates, dtype="datetime64[D]"))
        block = np.full((len(rows), len(all_dates)), np.nan)
        block[:, at] = [[r[c] for c in columns] for r in rows]
        values.append(block)
        one = Scatterers(tuple(f"{name}:{r['id']}" for r in rows), np.zeros((len(rows), 3)),
                         np.tile(np.eye(3), (len(rows), 1, 1)))
        look.append(line_of_sight(one, incidence, heading))
        ids += one.ids
        obj += [int(r["truth_object"]) for r in rows]
        surface += [int(Surface[r["truth_surface"].upper()]) for r in rows]
        track += [name] * len(rows)
    n = len(ids)
    scatterers = Scatterers(tuple(ids), np.zeros((n, 3)), np.tile(np.eye(3), (n, 1, 1)),
                            np.concatenate(look), {"track": np.array(track, dtype=object)},
                            series=DisplacementSeries(all_dates, np.concatenate(values)))
    zeros, minus = np.zeros(n), np.full(n, -1, dtype=np.int64)
    return Links(scatterers, "truth", 0.999, np.full(n, "linked"), np.full(n, ""), minus,
                 minus, np.zeros((n, 3)), minus, np.array(obj, dtype=np.int64),
                 np.array(surface, dtype=np.uint8), zeros, zeros, np.full(n, np.nan),
                 np.ones(n, dtype=np.int64))


def test_the_reported_errors_are_the_spread_over_noise_realisations():
    import sys
    sys.path.insert(0, str(REPO / "samples"))
    motion = {int(r["object_id"]): (float(r["east_m_per_yr"]), float(r["north_m_per_yr"]),
                                    float(r["up_m_per_yr"])) for r in _rows("object_motion.csv")}
    tracks = _tracks()
    rng = np.random.default_rng(2026)
    errors, variances = [], []
    for _ in range(REALISATIONS):
        result = object_deformation(_links(tracks, motion, rng))
        m = result.motion
        first = np.flatnonzero(result.surface == "all")[::2]  # one row per object
        assert (result.object_id[first] == sorted(motion)).all()
        planted = np.array([motion[int(o)] for o in result.object_id[first]])
        errors.append(np.column_stack([m.east_m_per_yr[first] - planted[:, 0],
                                       m.up_m_per_yr[first] - planted[:, 2]]))
        variances.append(np.column_stack([m.east_se_m_per_yr[first],
                                          m.up_se_m_per_yr[first]]) ** 2)
    errors, variances = np.array(errors), np.array(variances)  # (R, objects, 2)
    ratio = np.sqrt(variances.mean(axis=0)) / np.sqrt((errors ** 2).mean(axis=0))
    # the members here differ by noise alone, so a track's error is max(s², σ²)/n of its
    # n members; its mean exceeds σ²/n by E[max(χ²_(n-1)/(n-1), 1)], computed here from
    # each object's tracks' member counts: the ratio lies between the smallest and the
    # largest of those factors' square roots (per object ±9 % from 120 realisations)
    links = _links(tracks, motion, rng)
    low, high = [], []
    for obj in sorted(motion):
        counts = [int(np.sum((links.object_id == obj) & (links.scatterers.extra["track"] == t)))
                  for t in tracks]
        factors = [np.sqrt(_inflation(n - 1)) for n in counts]
        low.append(min(factors)), high.append(max(factors))
    low, high = np.array(low)[:, None], np.array(high)[:, None]
    assert ((ratio > 0.75 * low) & (ratio < 1.25 * high)).all(), (ratio, low, high)
    # pooled over 9 objects, ±3 %
    assert (ratio / low).mean() > 0.95 and (ratio / high).mean() < 1.05, (ratio, low, high)
    # and unbiased
    z = errors.mean(axis=0) / (np.sqrt((errors ** 2).mean(axis=0)) / np.sqrt(REALISATIONS))
    assert (np.abs(z) < 4).all(), z
