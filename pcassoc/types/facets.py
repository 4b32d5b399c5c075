"""Planar facets and their member points: :class:`Facets`."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pyproj

from ..constants import Surface
from ..errors import InputError
from .validation import check_shape

__all__ = ["Facets"]


@dataclass(frozen=True)
class Facets:
    """Planar facets (roofs, facades, ground) with their member points.

    A facet's plane is ``normal · x + offset_m = 0`` in ``crs`` coordinates.

    Attributes
    ----------
    facet_id : (M,) int64
        Facet number (its row, 0 … M-1).
    object_id : (M,) int64
        Building (cluster) id; -1 for ground and unassigned facets.
    surface : (M,) uint8
        :class:`~pcassoc.constants.Surface` codes.
    normal : (M, 3) float64
        Unit normals; roofs and ground point up, facades point outwards (horizontal).
    offset_m : (M,) float64
        Plane offset d of ``n · x + d = 0``, metres (measured from the CRS origin).
    centroid : (M, 3) float64
        Area centroid of the outline, on the plane, metres.
    area_m2 : (M,) float64
        Area of the outline polygon, m², holes excluded.
    n_points : (M,) int64
        Number of member points (scanned or, for reconstructed facets, sampled).
    rmse_m : (M,) float64
        RMS point-to-plane distance of the scanned members; for reconstructed facets the
        1-sigma across-plane uncertainty of the reconstruction.
    reconstructed : (M,) bool
        True for facades built from roof outlines rather than scanned points.
    outline : tuple of M (K_i, 3) float64 arrays
        Exterior ring of each facet's outline, in its plane, metres (counter-clockwise
        seen from the normal side, first vertex not repeated; holes are not stored).
    point_xyz : (P, 3) float64
        Member points (scanned LiDAR points, or points sampled on reconstructed facets).
    point_facet : (P,) int64
        Row index (0 … M-1) of each member point's facet.
    point_cov : (P, 3, 3) float64
        Covariance of each member point, m².
    point_source : (P,) int64
        Index of the member in the input :class:`Points`, or -1 for sampled points.
    crs : pyproj.CRS or None
    params : dict
        The options the facets were made with.
    order_key : (M, 4) int64 or None
        Canonical key of each facet, independent of the extent of the cloud (so equal
        for the same facet of a tile and of the whole scene): rows (kind, ix, iy, index)
        with kind 0 a segmented building facet, 1 a ground facet, 2 a reconstructed
        facade; (ix, iy) the building's first raster cell (lexicographic minimum of its
        ``cluster_cell_m`` cells, anchored at the CRS origin) or the ground cell; index
        the facet's number within that building's or cell's facets of its kind.  A city
        model's surfaces: (3, row in the model, the model's object id, 0).
        :func:`~pcassoc.facets.extract_facets` emits facets sorted by it; None when not
        known (e.g. facets read from a file).

    Examples
    --------
    One flat 4 m × 3 m roof of building 0, 6 m up, with its four corners as members:

    >>> ring = np.array([[0.0, 0.0, 6.0], [4.0, 0.0, 6.0], [4.0, 3.0, 6.0], [0.0, 3.0, 6.0]])
    >>> facets = Facets(np.array([0]), np.array([0]), np.array([Surface.ROOF], np.uint8),
    ...                 np.array([[0.0, 0.0, 1.0]]), np.array([-6.0]),
    ...                 np.array([[2.0, 1.5, 6.0]]), np.array([12.0]), np.array([4]),
    ...                 np.array([0.05]), np.array([False]), (ring,), ring,
    ...                 np.zeros(4, np.int64), np.tile(np.eye(3) * 0.01, (4, 1, 1)),
    ...                 np.arange(4))
    >>> len(facets), facets.surface_labels().tolist(), facets.point_cov.shape
    (1, ['roof'], (4, 3, 3))
    """

    facet_id: np.ndarray
    object_id: np.ndarray
    surface: np.ndarray
    normal: np.ndarray
    offset_m: np.ndarray
    centroid: np.ndarray
    area_m2: np.ndarray
    n_points: np.ndarray
    rmse_m: np.ndarray
    reconstructed: np.ndarray
    outline: tuple[np.ndarray, ...]
    point_xyz: np.ndarray
    point_facet: np.ndarray
    point_cov: np.ndarray
    point_source: np.ndarray
    crs: pyproj.CRS | None = None
    params: dict = field(default_factory=dict, compare=False)
    order_key: np.ndarray | None = field(default=None, compare=False)
    #: object id → the footprint id (or other outside name) of the object, where known
    object_names: dict = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        m = len(self.facet_id)
        if self.order_key is not None:
            check_shape("Facets.order_key", self.order_key, (m, 4))
            if not np.issubdtype(self.order_key.dtype, np.integer):
                raise InputError(
                    f"Facets.order_key: expected integers, got {self.order_key.dtype}")
        for name in ("object_id", "surface", "offset_m", "area_m2", "n_points", "rmse_m",
                     "reconstructed"):
            check_shape(f"Facets.{name}", getattr(self, name), (m,))
        for name in ("normal", "centroid"):
            check_shape(f"Facets.{name}", getattr(self, name), (m, 3))
        if len(self.outline) != m:
            raise InputError(f"Facets.outline: expected {m} polygons, got {len(self.outline)}")
        p = len(self.point_xyz)
        check_shape("Facets.point_xyz", self.point_xyz, (p, 3))
        check_shape("Facets.point_facet", self.point_facet, (p,))
        check_shape("Facets.point_source", self.point_source, (p,))
        check_shape("Facets.point_cov", self.point_cov, (p, 3, 3))
        if p and (self.point_facet.min() < 0 or self.point_facet.max() >= m):
            raise InputError("Facets.point_facet: row indices must lie in 0 … M-1")
        if m and not np.allclose(np.linalg.norm(self.normal, axis=1), 1.0, atol=1e-9):
            raise InputError("Facets.normal: every normal must be a unit vector")

    def __len__(self) -> int:
        return len(self.facet_id)

    def surface_labels(self) -> np.ndarray:
        """(M,) str: 'roof', 'facade', 'ground' or 'other' per facet."""
        labels = np.array([s.label for s in Surface])
        return labels[self.surface]

    @classmethod
    def concatenate(cls, parts: "list[Facets]") -> "Facets":
        """One facet set from several in one CRS (e.g. LiDAR facets and a city model's),
        in order: each part's ``facet_id`` and ``point_facet`` are shifted by the facets
        before it; object ids are kept (give the parts disjoint ones, e.g. with
        ``read_citymodel(..., first_object_id=...)``); ``point_source`` is kept, so it
        indexes the points of the parts that were extracted from LiDAR; ``order_key`` is
        kept when every part has one (else None) and ``params`` are kept per part under
        ``"parts"``."""
        if not parts:
            raise InputError("Facets.concatenate: nothing to concatenate")
        crs = parts[0].crs
        for part in parts[1:]:
            if (part.crs is None) != (crs is None) or (crs is not None and not crs.equals(part.crs)):
                raise InputError("Facets.concatenate: the facet sets are in different CRSs "
                                 f"({crs.name if crs else None} and "
                                 f"{part.crs.name if part.crs else None})")
        starts = np.cumsum([0] + [len(p) for p in parts[:-1]])
        join = np.concatenate
        return cls(
            facet_id=join([p.facet_id + start for p, start in zip(parts, starts)]),
            object_id=join([p.object_id for p in parts]),
            surface=join([p.surface for p in parts]),
            normal=join([p.normal for p in parts]),
            offset_m=join([p.offset_m for p in parts]),
            centroid=join([p.centroid for p in parts]),
            area_m2=join([p.area_m2 for p in parts]),
            n_points=join([p.n_points for p in parts]),
            rmse_m=join([p.rmse_m for p in parts]),
            reconstructed=join([p.reconstructed for p in parts]),
            outline=tuple(ring for p in parts for ring in p.outline),
            point_xyz=join([p.point_xyz for p in parts]),
            point_facet=join([p.point_facet + start for p, start in zip(parts, starts)]),
            point_cov=join([p.point_cov for p in parts]),
            point_source=join([p.point_source for p in parts]),
            crs=crs, params={"parts": [p.params for p in parts]},
            order_key=(join([p.order_key for p in parts])
                       if all(p.order_key is not None for p in parts) else None),
            object_names={k: v for p in parts for k, v in p.object_names.items()})

    def select(self, rows: np.ndarray) -> "Facets":
        """The facets ``rows`` (sorted (m,) row indices, or an (M,) bool mask) with their
        member points, renumbered 0 … m-1 in order; object ids, ``params``, the order
        keys and ``object_names`` are kept."""
        rows = np.flatnonzero(rows) if np.asarray(rows).dtype == bool else np.asarray(rows)
        new_row = np.full(len(self), -1, dtype=np.int64)
        new_row[rows] = np.arange(len(rows))
        members = new_row[self.point_facet] >= 0
        return Facets(
            facet_id=np.arange(len(rows), dtype=self.facet_id.dtype),
            object_id=self.object_id[rows], surface=self.surface[rows],
            normal=self.normal[rows], offset_m=self.offset_m[rows],
            centroid=self.centroid[rows], area_m2=self.area_m2[rows],
            n_points=self.n_points[rows], rmse_m=self.rmse_m[rows],
            reconstructed=self.reconstructed[rows],
            outline=tuple(self.outline[k] for k in rows.tolist()),
            point_xyz=self.point_xyz[members], point_facet=new_row[self.point_facet[members]],
            point_cov=self.point_cov[members], point_source=self.point_source[members],
            crs=self.crs, params=self.params,
            order_key=None if self.order_key is None else self.order_key[rows],
            object_names=self.object_names)
