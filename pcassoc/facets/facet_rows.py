"""Facet rows: one facet of the LiDAR step with its member points, and the table made
from them.

A row holds a facet's plane, outline and kind with its member points and their
covariances; the segmented groups, the flat footprint roofs and the reconstructed walls
all become rows, which :func:`assemble` stacks into one :class:`~pcassoc.types.Facets`.
A scanned facet's members are rows of the input cloud: their coordinates and covariances
are written once, into the table, not copied per row first (on a 1 km² tile that was
two passes over a gigabyte of covariances, on one core).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .._numba import numba
from ..constants import Surface
from ..types import Facets, Points
from .covariance import distinct_values, isotropic_covariance, scanned_member_covariance
from .options import FacetParams
from .planes import plane_basis
from .segments import Segment

__all__ = ["FacetRow", "MemberCovariance", "assemble", "member_covariance", "rows_of",
           "sorted_rows", "surface_of"]


@dataclass(frozen=True)
class MemberCovariance:
    """The covariances of a scanned facet's members, made from their points' sigmas:
    anisotropic from the plane's ``basis`` (3, 3; rows u, v and the normal), its
    ``rmse_m`` and the members' ``spacing_m``
    (:func:`~pcassoc.facets.covariance.scanned_member_covariance`), or the points'
    σ² I when ``basis`` is None."""

    basis: np.ndarray | None
    rmse_m: float
    spacing_m: float

    def matrices(self, sigma_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The (U, 3, 3) m² covariances of members with the (S,) ``sigma_m``, one per
        distinct value, and (S,) int64 which one is each member's."""
        if self.basis is None:
            values, which = distinct_values(sigma_m)
            return isotropic_covariance(values), which
        return scanned_member_covariance(self.basis, self.rmse_m, self.spacing_m, sigma_m)


@dataclass
class FacetRow:
    """One facet before assembly, in the points' projected CRS, metres.

    Plane ``normal · x + offset_m = 0`` (unit ``normal`` (3,)), ``outline`` (K, 3) and
    area ``centroid`` (3,) on it; ``member_xyz`` (S, 3) and ``member_cov`` (S, 3, 3) m²
    the member points and their covariances, ``member_source`` (S,) their rows in the
    input cloud (-1: sampled on a reconstructed wall); ``order_key`` the facet's
    ``Facets.order_key``.  Scanned members (all sources ≥ 0) may leave ``member_xyz``
    None (the cloud's rows) and give ``member_cov`` as a :class:`MemberCovariance`.
    """

    object_id: int
    surface: Surface
    normal: np.ndarray
    offset_m: float
    outline: np.ndarray
    centroid: np.ndarray
    area_m2: float
    rmse_m: float
    reconstructed: bool
    member_xyz: np.ndarray | None
    member_cov: np.ndarray | MemberCovariance
    member_source: np.ndarray
    order_key: tuple[int, int, int, int] = (0, 0, 0, 0)

    def xyz(self, points: Points) -> np.ndarray:
        """(S, 3) the members' coordinates, metres (``points``: the input cloud)."""
        return points.xyz[self.member_source] if self.member_xyz is None else self.member_xyz


def surface_of(normal: np.ndarray, params: FacetParams) -> Surface:
    """Facade, roof or other, from the tilt of a unit ``normal`` (3,)."""
    nz = abs(float(normal[2]))
    if nz <= np.sin(np.radians(params.facade_max_tilt_deg)):
        return Surface.FACADE
    if nz >= np.cos(np.radians(params.roof_max_slope_deg)):
        return Surface.ROOF
    return Surface.OTHER


def member_covariance(n_members: int, normal: np.ndarray, rmse: float, area: float,
                      params: FacetParams) -> MemberCovariance:
    """How the covariances of a facet's ``n_members`` scanned members follow from the
    plane's ``rmse`` (m) and area (m²), or isotropic from the LiDAR precision."""
    if params.covariance == "isotropic":
        return MemberCovariance(None, 0.0, 0.0)
    basis = np.vstack([plane_basis(normal), normal])
    spacing = np.sqrt(area / n_members) if area > 0 else 0.0
    return MemberCovariance(basis, rmse, spacing)


def rows_of(points: Points, index: np.ndarray, object_id: int, segments: list[Segment],
            params: FacetParams, ground: bool) -> list[FacetRow]:
    """Facet rows of one group's segments (``index``: the group's points in ``points``)."""
    rows = []
    for segment in segments:
        members = index[segment.members]
        fit = segment.fit
        surface = surface_of(fit.normal, params)
        if ground:
            surface = Surface.GROUND if surface == Surface.ROOF else Surface.OTHER
        rows.append(
            FacetRow(
                object_id if not ground else -1,
                surface,
                fit.normal,
                fit.offset_m,
                segment.outline,
                segment.centroid,
                segment.area_m2,
                fit.rmse_m,
                False,
                None,
                member_covariance(len(members), fit.normal, fit.rmse_m, segment.area_m2,
                                  params),
                members,
            )
        )
    return rows


def sorted_rows(rows: list[FacetRow]) -> list[FacetRow]:
    """The rows sorted by their ``order_key``."""
    keys = np.array([r.order_key for r in rows], dtype=np.int64).reshape(-1, 4)
    return [rows[i] for i in np.lexsort(keys.T[::-1])]


def assemble(rows: list[FacetRow], points: Points, params: FacetParams,
             object_names: dict[int, str]) -> Facets:
    """The :class:`~pcassoc.types.Facets` of ``rows``, in their order.

    Scanned members' coordinates and covariances are written straight into the table;
    each row's own copies (sampled walls) are released as soon as they are in it.
    """
    m = len(rows)
    n_members = np.array([len(r.member_source) for r in rows], dtype=np.int64)
    ends = np.cumsum(n_members)
    point_xyz = np.empty((int(ends[-1]) if m else 0, 3))
    point_cov = np.empty((len(point_xyz), 3, 3))
    point_source = np.empty(len(point_xyz), dtype=np.int64)
    point_facet = np.repeat(np.arange(m, dtype=np.int64), n_members)
    # the scanned members' coordinates and covariances (one matrix per distinct sigma of
    # a facet) are written by one parallel pass over the members below
    from_cloud = np.zeros(m, dtype=bool)
    member_matrix = np.full(len(point_xyz), -1, dtype=np.int64)
    matrices = []
    n_matrices = 0
    for k, (row, end, n) in enumerate(zip(rows, ends, n_members)):
        members = slice(end - n, end)
        point_source[members] = row.member_source
        if row.member_xyz is None:
            from_cloud[k] = True
        else:
            point_xyz[members] = row.member_xyz
        if isinstance(row.member_cov, MemberCovariance):
            table, which = row.member_cov.matrices(points.sigma_m[row.member_source])
            np.add(which, n_matrices, out=member_matrix[members])
            matrices.append(table)
            n_matrices += len(table)
        else:
            point_cov[members] = row.member_cov
        # each row's copies go as soon as they are in the arrays: the members are not
        # held twice (at 20 M points that is a gigabyte of covariances)
        row.member_xyz = row.member_cov = row.member_source = None
    _fill_members(np.ascontiguousarray(points.xyz, dtype=np.float64), point_source,
                  point_facet, from_cloud, member_matrix,
                  np.concatenate(matrices) if matrices else np.zeros((0, 3, 3)),
                  point_xyz, point_cov)

    def stack(values, shape):
        return np.array(values, dtype=np.float64).reshape(shape)

    return Facets(
        facet_id=np.arange(m, dtype=np.int64),
        object_id=np.array([r.object_id for r in rows], dtype=np.int64),
        surface=np.array([int(r.surface) for r in rows], dtype=np.uint8),
        normal=stack([r.normal for r in rows], (m, 3)),
        offset_m=stack([r.offset_m for r in rows], (m,)),
        centroid=stack([r.centroid for r in rows], (m, 3)),
        area_m2=stack([r.area_m2 for r in rows], (m,)),
        n_points=n_members,
        rmse_m=stack([r.rmse_m for r in rows], (m,)),
        reconstructed=np.array([r.reconstructed for r in rows], dtype=bool),
        outline=tuple(r.outline for r in rows),
        point_xyz=point_xyz,
        point_facet=point_facet,
        point_cov=point_cov,
        point_source=point_source,
        crs=points.crs,
        params=asdict(params),
        order_key=np.array([r.order_key for r in rows], dtype=np.int64).reshape(m, 4),
        object_names=object_names,
    )


@numba.njit(cache=True, nogil=True, parallel=True)
def _fill_members(xyz, source, facet, from_cloud, member_matrix, matrices, point_xyz,
                  point_cov):
    """Each member's coordinates ``xyz[source]`` where its facet is ``from_cloud``, and
    its covariance ``matrices[member_matrix]`` (3, 3) where that is ≥ 0, in place."""
    for i in numba.prange(len(source)):
        if from_cloud[facet[i]]:
            for a in range(3):
                point_xyz[i, a] = xyz[source[i], a]
        k = member_matrix[i]
        if k >= 0:
            for a in range(3):
                for b in range(3):
                    point_cov[i, a, b] = matrices[k, a, b]
