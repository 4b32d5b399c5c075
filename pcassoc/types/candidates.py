"""What a scatterer may be linked to: :class:`Candidates` and their :class:`Walls`."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pyproj

from ..errors import InputError
from .validation import check_shape

__all__ = ["Candidates", "Walls"]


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

    Examples
    --------
    A ground point on no facet and a roof point of building 3, 1σ = 0.1 m each:

    >>> from pcassoc import Surface
    >>> candidates = Candidates(np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 6.0]]),
    ...                         np.tile([0.01, 0.0, 0.0, 0.01, 0.0, 0.01], (2, 1)),
    ...                         np.array([-1, 7]), np.array([-1, 3]),
    ...                         np.array([Surface.GROUND, Surface.ROOF], np.uint8),
    ...                         np.array([0, 1]))
    >>> len(candidates), candidates.area_m2.tolist()  # 1 m² each when not given
    (2, [1.0, 1.0])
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
    #: (K,) those densities given (a tiled run's, estimated once for the whole scene):
    #: used instead of estimating them from the scatterers linked
    surface_density: np.ndarray | None = field(default=None, repr=False, compare=False)
    #: search structures built by pcassoc.link, cached per grid cell size (not data)
    index: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        check_shape("Candidates.xyz", self.xyz, (None, 3))
        p = len(self.xyz)
        check_shape("Candidates.cov6", self.cov6, (p, 6))
        for name in ("facet_id", "object_id", "surface", "source"):
            check_shape(f"Candidates.{name}", getattr(self, name), (p,))
        if self.area_m2 is None:
            object.__setattr__(self, "area_m2", np.ones(p))
        check_shape("Candidates.area_m2", self.area_m2, (p,))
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
