"""Facet rows: one facet of the LiDAR step with its member points, and the table made
from them.

A row holds a facet's plane, outline and kind with copies of its member points and their
covariances; the segmented groups, the flat footprint roofs and the reconstructed walls
all become rows, which :func:`assemble` stacks into one :class:`~pcassoc.types.Facets`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..constants import Surface
from ..types import Facets, Points
from .covariance import isotropic_covariance, scanned_member_covariance
from .options import FacetParams
from .planes import plane_basis
from .segments import Segment

__all__ = ["FacetRow", "assemble", "member_covariance", "rows_of", "sorted_rows",
           "surface_of"]


@dataclass
class FacetRow:
    """One facet before assembly, in the points' projected CRS, metres.

    Plane ``normal · x + offset_m = 0`` (unit ``normal`` (3,)), ``outline`` (K, 3) and
    area ``centroid`` (3,) on it; ``member_xyz`` (S, 3) and ``member_cov`` (S, 3, 3) m²
    the member points and their covariances, ``member_source`` (S,) their rows in the
    input cloud (-1: sampled on a reconstructed wall); ``order_key`` the facet's
    ``Facets.order_key``.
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
    member_xyz: np.ndarray
    member_cov: np.ndarray
    member_source: np.ndarray
    order_key: tuple[int, int, int, int] = (0, 0, 0, 0)


def surface_of(normal: np.ndarray, params: FacetParams) -> Surface:
    """Facade, roof or other, from the tilt of a unit ``normal`` (3,)."""
    nz = abs(float(normal[2]))
    if nz <= np.sin(np.radians(params.facade_max_tilt_deg)):
        return Surface.FACADE
    if nz >= np.cos(np.radians(params.roof_max_slope_deg)):
        return Surface.ROOF
    return Surface.OTHER


def member_covariance(points: Points, members: np.ndarray, normal: np.ndarray, rmse: float,
                      area: float, params: FacetParams) -> np.ndarray:
    """(S, 3, 3) m² covariances of a facet's members (rows ``members`` of ``points``),
    from the plane's ``rmse`` (m) and area (m²), or isotropic from the LiDAR precision."""
    if params.covariance == "isotropic":
        return isotropic_covariance(points.sigma_m[members])
    basis = np.vstack([plane_basis(normal), normal])
    spacing = np.sqrt(area / len(members)) if area > 0 else 0.0
    return scanned_member_covariance(basis, rmse, spacing, points.sigma_m[members])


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
                points.xyz[members],
                member_covariance(points, members, fit.normal, fit.rmse_m, segment.area_m2,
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

    Each row's member copies are released as soon as they are in the table.
    """
    m = len(rows)
    n_members = np.array([len(r.member_xyz) for r in rows], dtype=np.int64)
    ends = np.cumsum(n_members)
    point_xyz = np.empty((int(ends[-1]) if m else 0, 3))
    point_cov = np.empty((len(point_xyz), 3, 3))
    point_source = np.empty(len(point_xyz), dtype=np.int64)
    for row, end, n in zip(rows, ends, n_members):
        point_xyz[end - n:end] = row.member_xyz
        point_cov[end - n:end] = row.member_cov
        point_source[end - n:end] = row.member_source
        # each row's copies go as soon as they are in the arrays: the members are not
        # held twice (at 20 M points that is a gigabyte of covariances)
        row.member_xyz = row.member_cov = row.member_source = None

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
        point_facet=np.repeat(np.arange(m, dtype=np.int64), n_members),
        point_cov=point_cov,
        point_source=point_source,
        crs=points.crs,
        params=asdict(params),
        order_key=np.array([r.order_key for r in rows], dtype=np.int64).reshape(m, 4),
        object_names=object_names,
    )
