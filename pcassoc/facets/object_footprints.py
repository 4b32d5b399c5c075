"""Each object's footprint in plan view, from its facets.

An object's footprint is the union of its roof facets' outlines seen from above (the
building's outline as a roof plan shows it), gaps between them up to 1 m closed; an object without a roof facet (walls only,
a model object of facades) takes the convex hull of all its facets' outline vertices.
Ground and object-less facets (object_id < 0) have none.  Shapely (GEOS) does the
geometry; outlines that cross themselves are made valid first.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..constants import Surface
from ..types import Facets

__all__ = ["CLOSING_M", "ObjectFootprints", "object_footprints"]

#: gaps up to twice this between an object's roof outlines are closed (a morphological
#: closing, metres): the alpha outlines of two roof planes stop short of their shared
#: ridge by about a point spacing
CLOSING_M = 0.5


@dataclass(frozen=True)
class ObjectFootprints:
    """``object_id`` (K,) int64 in increasing order and ``geometry`` (K,) shapely
    MultiPolygons in plan view (x, y of the facets' CRS, metres); ``crs`` theirs."""

    object_id: np.ndarray
    geometry: np.ndarray
    crs: object = None

    def __len__(self) -> int:
        return len(self.object_id)


def object_footprints(facets: Facets) -> ObjectFootprints:
    """The footprint of every object of ``facets`` (see the module doc)."""
    import shapely

    objects = np.asarray(facets.object_id, dtype=np.int64)
    surface = np.asarray(facets.surface)
    ids, geometries = [], []
    owned = np.flatnonzero(objects >= 0)
    owned = owned[np.argsort(objects[owned], kind="stable")]
    starts = np.flatnonzero(np.r_[True, np.diff(objects[owned]) != 0]) if len(owned) else []
    for rows in np.split(owned, starts[1:]) if len(owned) else []:
        obj = objects[rows[0]]
        roofs = [facets.outline[r][:, :2] for r in rows if surface[r] == Surface.ROOF
                 and len(facets.outline[r]) >= 3]
        if roofs:
            shape = shapely.union_all(shapely.make_valid([shapely.Polygon(r) for r in roofs]))
            # the roof planes' outlines stop short of their ridges and valleys: closed
            shape = shape.buffer(CLOSING_M, join_style="mitre").buffer(-CLOSING_M,
                                                                     join_style="mitre")
        else:
            vertices = np.concatenate([facets.outline[r][:, :2] for r in rows])
            shape = shapely.convex_hull(shapely.multipoints(vertices))
        polygons = [g for g in shapely.get_parts(shape)
                    if g.geom_type == "Polygon" and g.area > 0]
        if polygons:
            ids.append(int(obj))
            geometries.append(shapely.multipolygons(polygons))
    return ObjectFootprints(np.array(ids, dtype=np.int64),
                            np.array(geometries, dtype=object), facets.crs)
