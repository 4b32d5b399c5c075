"""Options of facet extraction and facade reconstruction, validated on construction.

Every length (``*_m``) must be finite and > 0 (``outline_simplify_m`` may be 0), every
angle (``*_deg``) in (0°, 90°], point counts at least 3 (a plane needs three points) and
the seed a non-negative integer; anything else is an :class:`~pcassoc.errors.InputError`
naming the field.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from ..constants import DEFAULT_LIDAR_SIGMA_M
from ..errors import InputError

__all__ = ["COVARIANCE_MODELS", "FACADE_SIDE_OFFSET_M", "FACADE_SIDE_RADIUS_M", "FacetParams",
           "FootprintParams", "WallParams"]

#: Member covariance models of :class:`FacetParams`.
COVARIANCE_MODELS = ("anisotropic", "isotropic")

#: A scanned facade is oriented by the roof heights this far to each side of its centroid,
#: metres, ...
FACADE_SIDE_OFFSET_M = 1.0
#: ... within this radius, metres.
FACADE_SIDE_RADIUS_M = 0.75

_MAY_BE_ZERO = {"outline_simplify_m", "simplify_m", "ground_voxel_m"}


def _check_fields(options: object) -> None:
    for field in dataclasses.fields(options):
        name, value = field.name, getattr(options, field.name)
        if name.endswith("_m"):
            ok = isinstance(value, (int, float)) and not isinstance(value, bool) and (
                math.isfinite(value) and (value > 0 or (name in _MAY_BE_ZERO and value == 0)))
            if not ok:
                bound = ">= 0" if name in _MAY_BE_ZERO else "> 0"
                raise InputError(f"{name}: expected a length {bound} m, got {value!r}")
        elif name.endswith("_deg"):
            if not (isinstance(value, (int, float)) and 0 < value <= 90):
                raise InputError(f"{name}: expected an angle in (0, 90] degrees, got {value!r}")
        elif name.endswith("_points"):
            if not (isinstance(value, int) and not isinstance(value, bool) and value >= 3):
                raise InputError(f"{name}: expected a whole number >= 3, got {value!r}")
        elif name == "seed":
            if not (isinstance(value, int) and not isinstance(value, bool) and value >= 0):
                raise InputError(f"seed: expected a whole number >= 0, got {value!r}")


@dataclass(frozen=True)
class WallParams:
    """Options of facade reconstruction (metres, degrees).

    The lower surface outside a roof edge is looked up ``probe_m`` outside it: roof (or
    other building) points within ``probe_radius_m``, else the median height of the ground
    points within ``ground_radius_m``, a radius doubled until ground is found or it passes
    ``ground_max_radius_m`` (no ground there: no wall).  ``lidar_sigma_m`` is the LiDAR
    precision used when the roofs carry none; :func:`~pcassoc.facets.extract_facets` gives
    every roof its points' own precision.

    Examples
    --------
    >>> walls = WallParams(min_wall_height_m=2.5)
    >>> walls.min_wall_height_m, walls.context_radius_m  # probe_m + ground_max_radius_m
    (2.5, 16.75)
    >>> WallParams(probe_m=-1.0)
    Traceback (most recent call last):
        ...
    pcassoc.errors.InputError: probe_m: expected a length > 0 m, got -1.0
    """

    min_wall_height_m: float = 1.5
    min_edge_m: float = 2.0
    outline_simplify_m: float = 0.3
    alpha_m: float = 1.5
    band_m: float = 0.5
    probe_m: float = 0.75
    probe_radius_m: float = 0.5
    ground_radius_m: float = 4.0
    ground_max_radius_m: float = 16.0
    merge_angle_deg: float = 10.0
    merge_offset_m: float = 0.5
    merge_gap_m: float = 1.0
    scanned_match_angle_deg: float = 10.0
    scanned_match_offset_m: float = 0.5
    sample_spacing_m: float = 0.5
    snap_tolerance_deg: float = 7.0
    lidar_sigma_m: float = DEFAULT_LIDAR_SIGMA_M

    def __post_init__(self) -> None:
        _check_fields(self)
        if self.ground_max_radius_m < self.ground_radius_m:
            raise InputError(
                f"ground_max_radius_m: expected at least ground_radius_m "
                f"({self.ground_radius_m!r} m), got {self.ground_max_radius_m!r}"
            )

    @property
    def context_radius_m(self) -> float:
        """How far outside a roof edge other points decide its wall, metres."""
        return self.probe_m + max(self.probe_radius_m, self.ground_max_radius_m)


@dataclass(frozen=True)
class FootprintParams:
    """Options of walls built on building footprints (metres).

    Attributes
    ----------
    sigma_m : float
        1-sigma horizontal accuracy of the footprint edges: the across-wall uncertainty of
        the walls built on them.  0.3 m is the accuracy the Dutch BGT requires of its
        building outlines (and the tolerance within which BAG and BGT outlines of one
        building are taken to agree); give the stated accuracy of other sources.
    overhang_m : float
        Building points up to this far outside a footprint belong to its building (the
        eaves overhang the wall the footprint traces); farther ones form LiDAR buildings
        of their own.
    simplify_m : float
        Footprint rings are simplified by this much first (0: not at all), so that nearly
        collinear vertices do not cut one wall into many.
    """

    sigma_m: float = 0.3
    overhang_m: float = 1.0
    simplify_m: float = 0.05

    def __post_init__(self) -> None:
        _check_fields(self)


@dataclass(frozen=True)
class FacetParams:
    """Options of :func:`extract_facets` (metres, degrees).

    Attributes
    ----------
    cluster_cell_m : float
        Plan-view raster cell for building clustering; gaps wider than ~2 cells split
        buildings.
    min_object_points : int
        Smallest building cluster kept.
    distance_m : float
        RANSAC inlier distance (about 2 sigma of the LiDAR noise).
    min_facet_points : int
        Smallest facet kept.
    normal_angle_deg : float
        Agreement needed between a point's local normal and its facet's normal.
    facade_max_tilt_deg : float
        A plane within this angle of vertical is a facade.
    roof_max_slope_deg : float
        A plane sloping at most this much is a roof (steeper non-facade planes: other).
    ground_cell_m : float
        Ground is segmented in square cells of this size.
    ground_voxel_m : float
        Ground planes are searched on one point per voxel of this edge and then take
        every point near them (:func:`~pcassoc.facets.segments.segment_ground`); 0:
        on every point.
    alpha_m : float
        Longest triangle edge of outline alpha shapes (at least 3 point spacings).
    reconstruct_facades : bool
        Build walls under roof edges where the scan has no facade.
    covariance : {"anisotropic", "isotropic"}
        Member-point covariance model (see :mod:`pcassoc.facets.covariance`).
    seed : int
        RANSAC seed; the same input and seed give the same facets.
    walls : WallParams
        Options of facade reconstruction.
    footprints : FootprintParams
        Options of the walls built on building footprints, when footprints are given.

    Notes
    -----
    The facets of a building depend only on its own points (in input order), the seed,
    and the input points within :attr:`context_radius_m` of its points' convex hull (plan
    view); those of a ground cell only on the cell's points.  A scene cut into tiles, each
    read with a halo, thus gives the facets of the whole scene for every building that
    lies, with that margin, inside its tile and halo.

    Examples
    --------
    >>> params = FacetParams(seed=1, walls=WallParams(min_wall_height_m=2.5))
    >>> params.distance_m, params.covariance, params.walls.min_wall_height_m
    (0.2, 'anisotropic', 2.5)
    >>> FacetParams(covariance="full")
    Traceback (most recent call last):
        ...
    pcassoc.errors.InputError: covariance: expected 'anisotropic' or 'isotropic', got 'full'
    """

    cluster_cell_m: float = 0.5
    min_object_points: int = 50
    distance_m: float = 0.2
    min_facet_points: int = 30
    normal_angle_deg: float = 25.0
    facade_max_tilt_deg: float = 10.0
    roof_max_slope_deg: float = 80.0
    ground_cell_m: float = 25.0
    ground_voxel_m: float = 0.5
    alpha_m: float = 1.5
    reconstruct_facades: bool = True
    covariance: str = "anisotropic"
    seed: int = 0
    walls: WallParams = WallParams()
    footprints: FootprintParams = FootprintParams()

    def __post_init__(self) -> None:
        if self.covariance not in COVARIANCE_MODELS:
            raise InputError(
                f"covariance: expected 'anisotropic' or 'isotropic', got {self.covariance!r}"
            )
        _check_fields(self)
        if not isinstance(self.walls, WallParams):
            raise InputError(f"walls: expected WallParams, got {type(self.walls).__name__}")
        if not isinstance(self.footprints, FootprintParams):
            raise InputError("footprints: expected FootprintParams, got "
                             f"{type(self.footprints).__name__}")

    @property
    def context_radius_m(self) -> float:
        """Reach (m) of the points around a building that influence its facets.

        The larger of the facade-orientation reach (:data:`FACADE_SIDE_OFFSET_M` +
        :data:`FACADE_SIDE_RADIUS_M` from a facade's centroid, which lies within
        ``distance_m`` of the building's points) and, when facades are reconstructed, the
        wall lookups (:attr:`WallParams.context_radius_m`, from roof outline edges):
        16.75 m by default.  A tile halo must cover a building's extent plus this radius
        for its facets to be exact.

        Examples
        --------
        >>> FacetParams().context_radius_m
        16.75
        """
        orient = FACADE_SIDE_OFFSET_M + FACADE_SIDE_RADIUS_M + self.distance_m
        return max(orient, self.walls.context_radius_m) if self.reconstruct_facades else orient
