"""Data as columns of arrays: small frozen dataclasses validated on construction.

The last axis of every coordinate array holds x, y, z in the container's ``crs`` (metres
for every projected CRS pcassoc computes in; a feet CRS read from a file stays in feet
until reprojected, and facet extraction refuses it).  Arrays are not copied on construction; treat them as read-only.

- :mod:`.points` — :class:`Points`, a LiDAR point cloud;
- :mod:`.facets` — :class:`Facets`, planar facets and their member points;
- :mod:`.footprints` — :class:`Footprints`, building outlines in plan view;
- :mod:`.covariance` — the (N, 6) storage of symmetric 3×3 covariances;
- :mod:`.series` — :class:`DisplacementSeries`, the scatterers' time series;
- :mod:`.scatterers` — :class:`Scatterers`, radar scatterers as Gaussians N(μ, Q);
- :mod:`.candidates` — :class:`Candidates` and their :class:`Walls`;
- :mod:`.links` — :class:`Links` and their :class:`ObjectEvidence`;
- :mod:`.validation` — the shape checks every container runs.
"""

from __future__ import annotations

from ..constants import Surface
from ..errors import InputError
from .candidates import Candidates, Walls
from .covariance import COV6_COLUMNS, COV6_TERMS, cov6_from_matrix, matrix_from_cov6
from .facets import Facets
from .footprints import MULTIPOLYGON as _MULTIPOLYGON
from .footprints import POLYGON as _POLYGON
from .footprints import Footprints
from .footprints import object_array as _object_array
from .links import Links, ObjectEvidence
from .points import Points
from .scatterers import Scatterers
from .series import DisplacementSeries
from .validation import check_shape as _check_shape

__all__ = ["Candidates", "DisplacementSeries", "Facets", "Footprints", "Links", "ObjectEvidence",
           "Points", "Scatterers", "Walls"]
