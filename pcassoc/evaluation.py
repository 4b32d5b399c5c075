"""Score links against a planted-truth scene (the samples, and tests).

A truth scene is the JSON that ``samples/make_delft.py`` writes: ``facets`` with a
``facet_id``, an ``object_id`` (-1 for ground), a ``surface`` label and a ``polygon``
(K, 3) exterior ring in the scene CRS (metres), optional ``holes``; optionally
``footprints``, each an ``object_id`` and a 2-D ``polygon`` (the wall outline), for the
practitioners' 2-D rule (:func:`footprint_rule`).  A link is right when the truth facet nearest to the linked point belongs to the scatterer's true object: this
judges the link by where it lands on the real scene, independently of how pcassoc's own
facet extraction numbered or split the objects.  A link to a ``dihedral`` candidate (the
ground at a wall's foot, reported as the wall's building) lands on the nearest truth wall.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import shapely

from .constants import Surface
from .errors import InputError
from .types import Links

__all__ = ["FOOTPRINT_BUFFERS_M", "TruthScene", "LinkScore", "footprint_rule",
           "load_truth_scene", "score_links"]

#: buffers of the 2-D nearest-footprint rule the reports score, metres (practice: 1–3 m)
FOOTPRINT_BUFFERS_M = (1.0, 2.0, 3.0)


@dataclass(frozen=True)
class TruthScene:
    """Planar truth facets: ``facet_id`` (F,), ``object_id`` (F,), ``surface`` (F,) labels,
    ``polygons`` tuple of (K, 3) rings (m), ``holes`` tuple of lists of (K, 3) rings."""

    facet_id: np.ndarray
    object_id: np.ndarray
    surface: np.ndarray
    polygons: tuple
    holes: tuple
    #: (object_id, (K, 2) ring) per building footprint, or empty
    footprints: tuple = ()

    def object_of_facet(self, facet_ids: np.ndarray) -> np.ndarray:
        """(N,) true object id of truth facet ids (KeyError-free: unknown ids are refused)."""
        lookup = dict(zip(self.facet_id.tolist(), self.object_id.tolist()))
        missing = [f for f in np.unique(facet_ids).tolist() if f not in lookup]
        if missing:
            raise InputError(f"truth: facet ids {missing[:5]} are not in the truth scene")
        return np.array([lookup[f] for f in np.asarray(facet_ids).tolist()], dtype=np.int64)

    def distance_m(self, xyz: np.ndarray) -> np.ndarray:
        """(N, F) 3-D distance from each point (N, 3) m to each truth facet polygon."""
        out = np.empty((len(xyz), len(self.polygons)))
        for k, (ring, holes) in enumerate(zip(self.polygons, self.holes)):
            out[:, k] = _polygon_distance_m(xyz, ring, holes)
        return out


def _polygon_distance_m(xyz: np.ndarray, ring: np.ndarray, holes: list) -> np.ndarray:
    """Distance from points to a planar 3-D polygon: in-plane part by shapely, plus the
    out-of-plane offset."""
    origin = ring.mean(axis=0)
    _, _, vt = np.linalg.svd(ring - origin)
    axes = vt  # rows: two in-plane axes, then the normal
    local = (xyz - origin) @ axes.T
    polygon = shapely.Polygon(((ring - origin) @ axes[:2].T),
                              [((h - origin) @ axes[:2].T) for h in holes])
    in_plane = shapely.distance(polygon, shapely.points(local[:, :2]))
    return np.hypot(in_plane, local[:, 2])


def load_truth_scene(path: str | os.PathLike[str]) -> TruthScene:
    """Read a truth scene JSON (see the module doc)."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        facets = data["facets"]
        return TruthScene(
            facet_id=np.array([f["facet_id"] for f in facets], dtype=np.int64),
            object_id=np.array([f["object_id"] for f in facets], dtype=np.int64),
            surface=np.array([f["surface"] for f in facets], dtype=object),
            polygons=tuple(np.asarray(f["polygon"], dtype=np.float64) for f in facets),
            holes=tuple([np.asarray(h, dtype=np.float64) for h in f.get("holes", [])]
                        for f in facets),
            footprints=_footprints(path, data.get("footprints", [])),
        )
    except FileNotFoundError:
        raise InputError(f"{path}: truth scene not found") from None
    except InputError:
        raise  # already one line naming the file
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as error:
        raise InputError(f"{path}: not a truth scene (facets with facet_id, object_id, "
                         f"surface, polygon): {error}") from None


def _footprints(path: Path, items: list) -> tuple:
    """(object_id, (K, 2) ring) per footprint of a truth scene; refuses a ring of fewer
    than three xy points, naming it."""
    out = []
    for k, item in enumerate(items):
        ring = np.asarray(item["polygon"], dtype=np.float64)
        if ring.ndim != 2 or ring.shape[1] < 2 or len(ring) < 3 or not np.isfinite(ring).all():
            raise InputError(f"{path}: footprint {k} (object {item.get('object_id')}): "
                             "expected a polygon of at least three finite (x, y) points")
        out.append((int(item["object_id"]), ring[:, :2]))
    return tuple(out)


def footprint_rule(xy: np.ndarray, footprints: tuple, buffer_m: float) -> np.ndarray:
    """The practitioners' 2-D rule: (N,) the object of the footprint nearest to each
    scatterer's horizontal position (N, 2) m (inside one: distance 0) when it lies within
    ``buffer_m``, else -1 (the street).  ``footprints``: (object_id, (K, 2) ring) pairs."""
    out = np.full(len(xy), -1, dtype=np.int64)
    if not footprints or not len(xy):
        return out
    points = shapely.points(np.asarray(xy, dtype=np.float64))
    distance = np.column_stack([shapely.distance(shapely.Polygon(ring), points)
                                for _, ring in footprints])
    nearest = distance.argmin(axis=1)
    close = distance[np.arange(len(xy)), nearest] <= buffer_m
    ids = np.array([obj for obj, _ in footprints], dtype=np.int64)
    out[close] = ids[nearest[close]]
    return out


#: a link lands on a facet when it lies within this distance of it, metres (a few LiDAR
#: sigmas: reconstructed walls and noisy points sit that far off the true plane)
ON_FACET_TOLERANCE_M = 0.5


@dataclass(frozen=True)
class LinkScore:
    """Per scatterer (unlinked ones count as wrong):

    ``right`` (N,) bool — linked to the true object (the truth facet nearest to the linked
    point belongs to it); ``right_facet`` (N,) bool — the linked point lies within
    :data:`ON_FACET_TOLERANCE_M` of the true facet (all False when no true facets were
    given); ``landed_object`` (N,) object of the nearest truth facet (-2 when unlinked);
    ``landed_distance_m`` (N,) distance to it.
    """

    right: np.ndarray
    right_facet: np.ndarray
    landed_object: np.ndarray
    landed_distance_m: np.ndarray

    @property
    def share_right(self) -> float:
        """Share of scatterers linked to their true object."""
        return float(self.right.mean()) if len(self.right) else float("nan")

    @property
    def share_right_facet(self) -> float:
        """Share of scatterers linked to a point on their true facet."""
        return float(self.right_facet.mean()) if len(self.right) else float("nan")


def score_links(links: Links, true_object: np.ndarray, scene: TruthScene,
                true_facet: np.ndarray | None = None) -> LinkScore:
    """Judge each link against ``true_object`` (N,) and optionally ``true_facet`` (N,)
    truth facet ids (see the module doc)."""
    true_object = np.asarray(true_object, dtype=np.int64)
    if len(true_object) != len(links):
        raise InputError(f"truth: expected {len(links)} true objects, got {len(true_object)}")
    linked = np.isfinite(links.xyz).all(axis=1)
    landed = np.full(len(links), -2, dtype=np.int64)
    distance = np.full(len(links), np.nan)
    right_facet = np.zeros(len(links), dtype=bool)
    if linked.any():
        d = scene.distance_m(links.xyz[linked])
        # a dihedral link reports the wall's building: it lands on the nearest truth wall
        dihedral = links.surface[linked] == Surface.DIHEDRAL
        walls = scene.surface == Surface.FACADE.label
        if dihedral.any() and walls.any():
            d[np.ix_(dihedral, ~walls)] = np.inf
        nearest = d.argmin(axis=1)
        landed[linked] = scene.object_id[nearest]
        distance[linked] = d[np.arange(len(nearest)), nearest]
        if true_facet is not None:
            column = {f: k for k, f in enumerate(scene.facet_id.tolist())}
            wanted = np.asarray(true_facet, dtype=np.int64)[linked]
            missing = [f for f in np.unique(wanted).tolist() if f not in column]
            if missing:
                raise InputError(f"truth: facet ids {missing[:5]} are not in the truth scene")
            k = np.array([column[f] for f in wanted.tolist()], dtype=np.int64)
            right_facet[linked] = d[np.arange(len(k)), k] <= ON_FACET_TOLERANCE_M
    return LinkScore(linked & (landed == true_object), right_facet, landed, distance)
