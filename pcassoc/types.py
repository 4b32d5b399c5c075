"""Data as columns of arrays: small frozen dataclasses validated on construction.

The last axis of every coordinate array holds x, y, z in the container's ``crs`` (metres
for every projected CRS pcassoc computes in; a feet CRS read from a file stays in feet
until reprojected, and facet extraction refuses it).  Arrays are not copied on construction; treat them as read-only.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pyproj
import shapely

from .constants import Surface
from .errors import InputError

__all__ = ["Candidates", "DisplacementSeries", "Facets", "Footprints", "Links", "ObjectEvidence",
           "Points", "Scatterers", "Walls"]

#: Order of the 6 distinct terms of a symmetric 3×3 covariance stored as a (N, 6) array.
COV6_TERMS = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))
#: Their column names in CSV tables (m²).
COV6_COLUMNS = ("cxx", "cxy", "cxz", "cyy", "cyz", "czz")


def _check_shape(name: str, array: np.ndarray, shape: tuple[int | None, ...]) -> None:
    if array.ndim != len(shape) or any(
        want is not None and got != want for got, want in zip(array.shape, shape)
    ):
        expected = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
        raise InputError(f"{name}: expected an array of shape {expected}, got {array.shape}")


@dataclass(frozen=True)
class Points:
    """A LiDAR point cloud in one projected CRS.

    Attributes
    ----------
    xyz : (N, 3) float64
        Coordinates in ``crs`` and its units (x east, y north, z height); metres for
        everything downstream of reading.
    classification : (N,) uint8
        ASPRS class codes (2 ground, 6 building, ...).
    sigma_m : (N,) float64
        Isotropic 1-sigma precision of each point, metres.
    tile : (N,) int32
        Index into ``tiles`` of the file each point came from.
    tiles : tuple of str
        Source file paths.
    crs : pyproj.CRS or None
        Horizontal + vertical CRS of ``xyz``.

    :func:`pcassoc.read_lidar` returns points in global 16 m block order (file order inside
    a block) unless asked for ``spatial_sort=False``.
    """

    xyz: np.ndarray
    classification: np.ndarray
    sigma_m: np.ndarray
    tile: np.ndarray
    tiles: tuple[str, ...] = ()
    crs: pyproj.CRS | None = None

    def __post_init__(self) -> None:
        _check_shape("Points.xyz", self.xyz, (None, 3))
        n = len(self.xyz)
        for name in ("classification", "sigma_m", "tile"):
            _check_shape(f"Points.{name}", getattr(self, name), (n,))
        if self.xyz.dtype != np.float64:
            raise InputError(f"Points.xyz: expected float64, got {self.xyz.dtype}")
        if self.classification.dtype != np.uint8:
            raise InputError(
                f"Points.classification: expected uint8 class codes, got {self.classification.dtype}"
            )
        if n and not np.isfinite(self.xyz).all():
            bad = int(np.flatnonzero(~np.isfinite(self.xyz).all(axis=1))[0])
            raise InputError(f"Points.xyz: point {bad} has a NaN or infinite coordinate")
        if n and not np.all(np.isfinite(self.sigma_m) & (self.sigma_m > 0)):
            raise InputError("Points.sigma_m: every precision must be > 0 m")

    def __len__(self) -> int:
        return len(self.xyz)

    def subset(self, selection: np.ndarray) -> "Points":
        """Points selected by a boolean mask or an index array (order kept)."""
        return Points(
            self.xyz[selection],
            self.classification[selection],
            self.sigma_m[selection],
            self.tile[selection],
            self.tiles,
            self.crs,
        )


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
        the facet's number within that building's or cell's facets of its kind.
        :func:`~pcassoc.facets.extract_facets` emits facets sorted by it; None when not
        known (e.g. facets read from a file).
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
            _check_shape("Facets.order_key", self.order_key, (m, 4))
            if not np.issubdtype(self.order_key.dtype, np.integer):
                raise InputError(
                    f"Facets.order_key: expected integers, got {self.order_key.dtype}")
        for name in ("object_id", "surface", "offset_m", "area_m2", "n_points", "rmse_m",
                     "reconstructed"):
            _check_shape(f"Facets.{name}", getattr(self, name), (m,))
        for name in ("normal", "centroid"):
            _check_shape(f"Facets.{name}", getattr(self, name), (m, 3))
        if len(self.outline) != m:
            raise InputError(f"Facets.outline: expected {m} polygons, got {len(self.outline)}")
        p = len(self.point_xyz)
        _check_shape("Facets.point_xyz", self.point_xyz, (p, 3))
        _check_shape("Facets.point_facet", self.point_facet, (p,))
        _check_shape("Facets.point_source", self.point_source, (p,))
        _check_shape("Facets.point_cov", self.point_cov, (p, 3, 3))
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
        dropped and ``params`` are kept per part under ``"parts"``."""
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
            object_names={k: v for p in parts for k, v in p.object_names.items()})


_POLYGON, _MULTIPOLYGON = 3, 6


def _object_array(geometry) -> np.ndarray:
    """A 1-D object array of shapely geometries."""
    out = np.empty(len(geometry), dtype=object)
    out[:] = list(geometry)
    return out


@dataclass(frozen=True, eq=False)
class Footprints:
    """Building footprints in one horizontal CRS.

    Attributes
    ----------
    footprint_id : (F,) object array of str
        Unique ids (the file's id column, or the feature number).
    geometry : tuple of F shapely Polygon or MultiPolygon
        2-D outlines, holes kept, valid, in the units of ``crs`` (metres for RD New).
    crs : pyproj.CRS or None
        The horizontal CRS of ``geometry``.
    source : str
        The file the footprints were read from, for messages.

    Examples
    --------
    >>> import shapely
    >>> fp = Footprints(np.array(["a", "b"], dtype=object),
    ...                 (shapely.box(0, 0, 2, 1), shapely.box(5, 5, 6, 8)), None, "demo")
    >>> len(fp), fp.bounds()[1].tolist()
    (2, [5.0, 5.0, 6.0, 8.0])
    >>> fp.subset([1]).footprint_id.tolist()
    ['b']
    """

    footprint_id: np.ndarray
    geometry: tuple
    crs: pyproj.CRS | None
    source: str

    def __post_init__(self) -> None:
        ids = np.asarray(self.footprint_id, dtype=object)
        geometry = tuple(self.geometry)
        where = f"Footprints ({self.source})"
        if ids.ndim != 1:
            raise InputError(f"{where}: footprint_id must be 1-D, got shape {ids.shape}")
        if len(geometry) != len(ids):
            raise InputError(f"{where}: {len(ids)} ids but {len(geometry)} geometries")
        for k, value in enumerate(ids):
            if not isinstance(value, str):
                raise InputError(f"{where}: footprint_id[{k}] is {value!r}, expected a str")
        counts = Counter(ids.tolist())
        if len(counts) != len(ids):
            twice = next(value for value, count in counts.items() if count > 1)
            raise InputError(f"{where}: the id {twice!r} appears more than once; footprint "
                             "ids must be unique")
        kinds = shapely.get_type_id(_object_array(geometry))
        bad = np.flatnonzero((kinds != _POLYGON) & (kinds != _MULTIPOLYGON))
        if bad.size:
            k = int(bad[0])
            raise InputError(f"{where}: geometry[{k}] (id {ids[k]!r}) is "
                             f"{type(geometry[k]).__name__}, expected a Polygon or MultiPolygon")
        object.__setattr__(self, "footprint_id", ids)
        object.__setattr__(self, "geometry", geometry)

    def __len__(self) -> int:
        return len(self.footprint_id)

    def bounds(self) -> np.ndarray:
        """(F, 4) float64: xmin, ymin, xmax, ymax of each footprint, in ``crs`` units."""
        return shapely.bounds(_object_array(self.geometry)).reshape(-1, 4)

    def meeting(self, xmin: float, ymin: float, xmax: float, ymax: float) -> "Footprints":
        """The footprints that meet the box (plan view, ``crs`` units)."""
        box = shapely.box(xmin, ymin, xmax, ymax)
        return self.subset(shapely.intersects(_object_array(self.geometry), box))

    def subset(self, mask_or_index: np.ndarray | Sequence[int] | slice) -> "Footprints":
        """The footprints selected by a boolean mask of length F, an index array or a
        slice (order kept)."""
        selection = mask_or_index
        if not isinstance(selection, slice):
            selection = np.atleast_1d(selection)
            if selection.dtype == bool and selection.shape != (len(self),):
                raise InputError(f"Footprints ({self.source}): a mask of shape "
                                 f"{selection.shape} for {len(self)} footprints")
            if selection.dtype != bool and selection.size == 0:
                selection = selection.astype(np.intp)
        try:
            ids = self.footprint_id[selection]
        except IndexError as error:
            raise InputError(f"Footprints ({self.source}): {error}") from None
        geometry = tuple(_object_array(self.geometry)[selection])
        return Footprints(ids, geometry, self.crs, self.source)


def cov6_from_matrix(cov: np.ndarray) -> np.ndarray:
    """(N, 3, 3) symmetric covariances → (N, 6) in :data:`COV6_TERMS` order."""
    return np.stack([cov[:, i, j] for i, j in COV6_TERMS], axis=-1)


def matrix_from_cov6(cov6: np.ndarray) -> np.ndarray:
    """(N, 6) covariances in :data:`COV6_TERMS` order → (N, 3, 3) symmetric matrices."""
    out = np.empty((len(cov6), 3, 3))
    for k, (i, j) in enumerate(COV6_TERMS):
        out[:, i, j] = cov6[:, k]
        out[:, j, i] = cov6[:, k]
    return out


@dataclass(frozen=True)
class DisplacementSeries:
    """Line-of-sight displacement time series of N scatterers at T epochs.

    Attributes
    ----------
    dates : (T,) datetime64[D]
        Acquisition dates, strictly increasing.
    displacement_m : (N, T) float64
        Displacement along the line of sight at each epoch, metres, relative to the
        product's reference epoch; positive towards the sensor (the PSI convention of
        DePSI and EGMS); NaN where the product has no value.
    source : str
        What the series came from (file and columns), for messages and outputs.
    """

    dates: np.ndarray
    displacement_m: np.ndarray
    source: str = "series"

    def __post_init__(self) -> None:
        if self.dates.ndim != 1 or not np.issubdtype(self.dates.dtype, np.datetime64):
            raise InputError(f"{self.source}: DisplacementSeries.dates: expected (T,) "
                             f"datetime64, got {self.dates.dtype} of shape {self.dates.shape}")
        if len(self.dates) > 1 and not (np.diff(self.dates) > np.timedelta64(0)).all():
            raise InputError(f"{self.source}: DisplacementSeries.dates: expected strictly "
                             "increasing dates")
        _check_shape("DisplacementSeries.displacement_m", self.displacement_m,
                     (None, len(self.dates)))

    def __len__(self) -> int:
        return len(self.displacement_m)

    def subset(self, rows: np.ndarray) -> "DisplacementSeries":
        """The series of ``rows`` (indices or a boolean mask), in that order."""
        return DisplacementSeries(self.dates, self.displacement_m[rows], self.source)


@dataclass(frozen=True)
class Scatterers:
    """Persistent scatterers as 3-D Gaussians N(μ, Q) in one projected CRS.

    Attributes
    ----------
    ids : tuple of N str
        Scatterer ids, in input order.
    xyz : (N, 3) float64
        Positions μ, metres in ``crs`` (x east, y north, z height).
    cov : (N, 3, 3) float64
        Covariances Q, m², symmetric positive definite (checked by the readers).
    look : (N, 3) float64 or None
        Unit line-of-sight vectors from the sensor towards each scatterer, in the local
        (east, north, up) axes of ``crs``; None when the table gives no geometry.
    extra : dict of str → (N,) str arrays
        Input columns carried along to the outputs.
    crs : pyproj.CRS or None
    source : str
        Where the table came from (file name), for messages.
    series : DisplacementSeries or None
        The scatterers' displacement time series (row i is scatterer i), when the input
        product has one.
    """

    ids: tuple[str, ...]
    xyz: np.ndarray
    cov: np.ndarray
    look: np.ndarray | None = None
    extra: dict = field(default_factory=dict)
    crs: pyproj.CRS | None = None
    source: str = "scatterers"
    series: DisplacementSeries | None = None

    def __post_init__(self) -> None:
        n = len(self.ids)
        _check_shape("Scatterers.xyz", self.xyz, (n, 3))
        _check_shape("Scatterers.cov", self.cov, (n, 3, 3))
        if self.look is not None:
            _check_shape("Scatterers.look", self.look, (n, 3))
        for name, values in self.extra.items():
            if len(values) != n:
                raise InputError(f"Scatterers.extra[{name!r}]: expected {n} values, got {len(values)}")
        if self.series is not None and len(self.series) != n:
            raise InputError(f"{self.source}: Scatterers.series: expected {n} series, got "
                             f"{len(self.series)}")

    def __len__(self) -> int:
        return len(self.ids)

    def subset(self, rows: np.ndarray) -> "Scatterers":
        """The scatterers of ``rows`` ((K,) indices), in that order, with every column."""
        rows = np.asarray(rows, dtype=np.int64)
        return Scatterers(tuple(self.ids[r] for r in rows), self.xyz[rows], self.cov[rows],
                          None if self.look is None else self.look[rows],
                          {k: np.asarray(v, dtype=object)[rows] for k, v in self.extra.items()},
                          self.crs, self.source,
                          None if self.series is None else self.series.subset(rows))

    @classmethod
    def concatenate(cls, parts: "list[Scatterers]") -> "Scatterers":
        """One table from several in one CRS, in order; ids must stay unique; an extra
        column missing from a part is empty ('') there; ``look`` is kept only if every
        part has it."""
        if not parts:
            raise InputError("Scatterers.concatenate: nothing to concatenate")
        crs = parts[0].crs
        for part in parts[1:]:
            if (part.crs is None) != (crs is None) or (crs is not None and not crs.equals(part.crs)):
                raise InputError(f"{part.source}: not in the CRS of {parts[0].source}")
        ids = tuple(i for part in parts for i in part.ids)
        if len(set(ids)) != len(ids):
            seen: set[str] = set()
            duplicate = next(i for i in ids if i in seen or seen.add(i))
            raise InputError(f"scatterer id {duplicate!r} appears in more than one of "
                             f"{', '.join(p.source for p in parts)}")
        names = list(dict.fromkeys(name for part in parts for name in part.extra))
        extra = {name: np.concatenate([np.asarray(part.extra[name], dtype=object)
                                       if name in part.extra
                                       else np.full(len(part), "", dtype=object)
                                       for part in parts]) for name in names}
        look = (np.concatenate([p.look for p in parts])
                if all(p.look is not None for p in parts) else None)
        series = None
        if any(p.series is not None for p in parts):
            first = next(p for p in parts if p.series is not None)
            for part in parts:
                if part.series is None or not np.array_equal(part.series.dates,
                                                              first.series.dates):
                    raise InputError(f"{part.source}: its displacement series do not have "
                                     f"the epochs of {first.source}'s; merge tables of one "
                                     "product (same dates), or drop the series")
            series = DisplacementSeries(first.series.dates,
                                        np.concatenate([p.series.displacement_m
                                                        for p in parts]),
                                        " + ".join(p.series.source for p in parts))
        return cls(ids, np.concatenate([p.xyz for p in parts]),
                   np.concatenate([p.cov for p in parts]), look, extra, crs,
                   " + ".join(p.source for p in parts), series)


@dataclass(frozen=True)
class Candidates:
    """Real-world points a scatterer may be linked to: LiDAR points and facet samples.

    Attributes
    ----------
    xyz : (P, 3) float64
        Positions μ_i, metres in ``crs``.
    cov6 : (P, 6) float64
        Covariances Q_i, m², as the 6 distinct terms in :data:`COV6_TERMS` order (half
        the memory of (P, 3, 3) on tiles of tens of millions of points).
    facet_id : (P,) int64
        Facet row of each candidate, -1 for a LiDAR point on no facet.
    object_id : (P,) int64
        Building id, -1 for ground and points on no building.
    surface : (P,) uint8
        :class:`~pcassoc.constants.Surface` code.
    source : (P,) int64
        Index of the candidate in the input :class:`Points`, -1 for points sampled on
        reconstructed facets.
    crs : pyproj.CRS or None
    area_m2 : (P,) float64 or None
        The surface each candidate stands for, m² (its facet's area over its member
        count; for points on no facet the local density of the LiDAR's own points):
        weighs the objects of a gate by surface, not by point density.  None: 1 m² each.
    walls : Walls or None
        The facade facets the candidates were made with (unlinked scatterers whose gate
        reaches one get the reason ``wall_in_gate_without_candidates``).
    """

    xyz: np.ndarray
    cov6: np.ndarray
    facet_id: np.ndarray
    object_id: np.ndarray
    surface: np.ndarray
    source: np.ndarray
    crs: pyproj.CRS | None = None
    area_m2: np.ndarray | None = None
    walls: Walls | None = field(default=None, repr=False, compare=False)
    #: weigh the object decision by each surface kind's scatterer density, estimated at
    #: link time from the scatterers (pcassoc.association.surface_prior), not by area alone
    estimate_surface_density: bool = field(default=False, compare=False)
    #: search structures built by pcassoc.link, cached per grid cell size (not data)
    index: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        _check_shape("Candidates.xyz", self.xyz, (None, 3))
        p = len(self.xyz)
        _check_shape("Candidates.cov6", self.cov6, (p, 6))
        for name in ("facet_id", "object_id", "surface", "source"):
            _check_shape(f"Candidates.{name}", getattr(self, name), (p,))
        if self.area_m2 is None:
            object.__setattr__(self, "area_m2", np.ones(p))
        _check_shape("Candidates.area_m2", self.area_m2, (p,))
        bad = ~(np.isfinite(self.area_m2) & (self.area_m2 > 0))
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            raise InputError(f"Candidates.area_m2: expected areas > 0 m², got "
                             f"{float(self.area_m2[row])!r} for candidate {row}")

    def __len__(self) -> int:
        return len(self.xyz)


@dataclass(frozen=True)
class Walls:
    """The walls (facade facets) of a set of candidates: what tells a scatterer whose gate
    reaches a wall but none of its candidates.

    Attributes: ``facet_id`` (W,) int64, ``object_id`` (W,) int64, ``normal`` (W, 3) unit
    outward normals, ``offset_m`` (W,) plane offsets (n · x + d = 0), ``outline`` tuple of
    W (K, 3) rings, metres in the candidates' CRS.
    """

    facet_id: np.ndarray
    object_id: np.ndarray
    normal: np.ndarray
    offset_m: np.ndarray
    outline: tuple

    def __len__(self) -> int:
        return len(self.facet_id)


@dataclass(frozen=True)
class ObjectEvidence:
    """Which object each scatterer belongs to, weighed over every candidate in its gate.

    Each gated candidate i gets the probabilistic-data-association weight
    w_i ∝ exp(−d_i²/2) / sqrt|Q + Q_i| (every gated candidate a priori equally likely to
    be the phase centre); an object's probability is the sum of its candidates' weights
    over the gate's (docs/method.md §4).  Object -1 is the street (ground and everything
    on no building).

    Attributes
    ----------
    object_id : (N,) int64
        The most probable object; -2 when the gate holds no candidate (or more than the
        search keeps apart, see :data:`pcassoc.association.kernel.MAX_GROUPS`).
    probability : (N,) float64
        Its probability (NaN without evidence).
    competing_object_id : (N,) int64
        The next most probable object, -2 for none.
    competing_probability : (N,) float64
        Its probability (NaN for none).
    candidate_winner : (N,) int64
        Row of the best-ranked candidate of any object (the link of ``decide='candidate'``),
        -1 for none.
    """

    object_id: np.ndarray
    probability: np.ndarray
    competing_object_id: np.ndarray
    competing_probability: np.ndarray
    candidate_winner: np.ndarray

    #: the decision is flagged ambiguous when the competing object is at least half as
    #: probable: the same factor 2 as the Bhattacharyya margin's ln 2
    AMBIGUOUS_RATIO = 2.0

    def __len__(self) -> int:
        return len(self.object_id)

    @property
    def ambiguous(self) -> np.ndarray:
        """(N,) bool: the competing object is at least half as probable as the chosen one."""
        with np.errstate(invalid="ignore"):
            return self.competing_probability * self.AMBIGUOUS_RATIO >= self.probability


@dataclass(frozen=True)
class Links:
    """One link (or its absence) per scatterer, in the scatterers' input order.

    Attributes
    ----------
    scatterers : Scatterers
        The linked scatterers (in the candidates' CRS).
    method : str
        'bhattacharyya', 'mahalanobis', 'euclidean' or 'look'.
    gate_probability : float
        Chi-squared (3 dof) probability of the Mahalanobis gate.
    status : (N,) str
        'linked' or 'unlinked'.
    reason : (N,) str
        Why a scatterer is unlinked ('' when linked): 'no_candidate_in_gate',
        'no_visible_candidate_in_gate' (its gate holds candidates, but none that the
        ``usable`` mask of :func:`pcassoc.link` allows, e.g. none the radar can see),
        'wall_in_gate_without_candidates' (its gate reaches a wall, but none of the
        wall's points) or 'outside_candidate_extent'.
    candidate : (N,) int64
        Row of the linked candidate in the :class:`Candidates`, -1 when unlinked.
    runner_up : (N,) int64
        Row of the best-ranked gated candidate on another object or surface kind than the
        linked one, -1 when there is none.
    xyz : (N, 3) float64
        The linked candidate's position (NaN when unlinked), metres in ``crs``.
    facet_id, object_id : (N,) int64
        Of the linked candidate (-1 when unlinked or not on a facet / building).
    surface : (N,) uint8
        :class:`~pcassoc.constants.Surface` code of the linked candidate.
    bhattacharyya, mahalanobis2 : (N,) float64
        B (eq. 18) and d² = (μ_i − μ)ᵀ (Q + Q_i)⁻¹ (μ_i − μ) of the linked candidate.
    runner_up_bhattacharyya : (N,) float64
        B of the runner-up (NaN when there is none).
    n_candidates : (N,) int64
        Candidates that passed the gate (only usable ones when the link had a mask).
    crs : pyproj.CRS or None
    objects : ObjectEvidence or None
        The object decision's evidence (Mahalanobis-gated methods), else None.
    decide : str
        'object' (the most probable object first, then its best-ranked candidate) or
        'candidate' (the best-ranked candidate of any object).
    """

    scatterers: Scatterers
    method: str
    gate_probability: float
    status: np.ndarray
    reason: np.ndarray
    candidate: np.ndarray
    runner_up: np.ndarray
    xyz: np.ndarray
    facet_id: np.ndarray
    object_id: np.ndarray
    surface: np.ndarray
    bhattacharyya: np.ndarray
    mahalanobis2: np.ndarray
    runner_up_bhattacharyya: np.ndarray
    n_candidates: np.ndarray
    crs: pyproj.CRS | None = None
    objects: ObjectEvidence | None = None
    decide: str = "candidate"

    def __len__(self) -> int:
        return len(self.status)

    @property
    def margin(self) -> np.ndarray:
        """(N,) runner-up B minus the linked B: small values flag ambiguous links."""
        return self.runner_up_bhattacharyya - self.bhattacharyya
