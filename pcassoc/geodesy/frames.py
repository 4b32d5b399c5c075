"""Positions and covariances from the orbit's ECEF frame to a user's CRS.

Orbits are in ITRF at the acquisition epoch.  A CRS on a European datum (ETRS89, and RD New
+ NAP, which PROJ reaches through ETRS89) is fixed to the Eurasian plate, which moves
≈ 2.5 cm/yr in ITRF: positions first go ITRF2014 → ETRF2000 at the epoch (time-dependent
Helmert, :mod:`pcassoc.geodesy.plate`), then from ETRS89 geocentric to the CRS.  Other CRSs
are reached from WGS84 ECEF (EPSG:4978, ≈ ITRF).  A covariance moves with the Jacobian of
the whole transformation, taken by central differences (±1 m: the maps are smooth on
that scale).
"""

from __future__ import annotations

import numpy as np
import pyproj

from ..constants import ECEF_CRS
from ..errors import CrsError
from .crs import horizontal_unit_m, transformer, vertical_unit_m
from .plate import itrf_to_etrf

__all__ = ["ecef_to_crs", "is_plate_fixed_european"]

_ETRS89_GEOCENTRIC = "EPSG:4936"
_STEP_M = 1.0


def is_plate_fixed_european(crs: pyproj.CRS) -> bool:
    """Whether ``crs`` is realised on the Eurasian plate (ETRS89, or RD via ETRS89).

    Known limitation: decided from datum names; national European datums PROJ reaches
    through other routes (BD72, DHDN, ...) are not recognised and get no plate motion.
    """
    names = " ".join(
        (sub.datum.name if sub.datum is not None else "")
        for sub in (crs.sub_crs_list or [crs])
    ).lower()
    return any(key in names for key in ("etrs89", "european terrestrial", "amersfoort"))


def ecef_to_crs(
    xyz_ecef: np.ndarray,
    covariance_ecef: np.ndarray,
    crs: pyproj.CRS,
    epoch_year: float,
    plate_frame: str = "auto",
) -> tuple[np.ndarray, np.ndarray]:
    """Positions (N, 3) and covariances (N, 3, 3) in ``crs`` (projected in metres, or ECEF)
    of ITRF points at ``epoch_year`` (decimal year).  A 2-D projected CRS gets ellipsoidal
    heights as z.

    ``plate_frame``: ``"auto"`` (ETRF2000 for CRSs recognised as European, see
    :func:`is_plate_fixed_european`), ``"ETRF2000"`` (always move to the Eurasian plate
    first) or ``"ITRF"`` (never).

    Raises
    ------
    CrsError
        For a geographic or non-metric CRS, or one without an accurate route.
    """
    xyz = np.atleast_2d(np.asarray(xyz_ecef, dtype=np.float64))
    if not crs.is_geographic and vertical_unit_m(crs) is None:
        ellipsoid = crs.ellipsoid
        if ellipsoid is None or abs(ellipsoid.semi_major_metre - 6_378_137.0) > 1.0:
            raise CrsError(
                f"output CRS {crs.name!r} has no vertical axis and its ellipsoid is not "
                "GRS80/WGS84: heights would be on its own ellipsoid; give a compound CRS with "
                "a vertical datum"
            )
        crs = crs.to_3d()  # a 2-D projected CRS on GRS80/WGS84: z is the ellipsoidal height
    if crs.is_geographic or horizontal_unit_m(crs) != 1.0 or vertical_unit_m(crs) not in (1.0,):
        raise CrsError(
            f"output CRS {crs.name!r}: expected a projected CRS in metres with a vertical axis "
            "(e.g. EPSG:7415) or ECEF (EPSG:4978)"
        )
    if plate_frame not in ("auto", "ETRF2000", "ITRF"):
        raise CrsError(f"plate frame: expected auto, ETRF2000 or ITRF, got {plate_frame!r}")
    european = is_plate_fixed_european(crs) if plate_frame == "auto" else plate_frame == "ETRF2000"
    if european:
        def move(points: np.ndarray) -> np.ndarray:
            etrf = itrf_to_etrf(points, epoch_year)
            x, y, z = transformer(pyproj.CRS(_ETRS89_GEOCENTRIC), crs).transform(*etrf.T)
            return np.column_stack([x, y, z])
    else:
        def move(points: np.ndarray) -> np.ndarray:
            x, y, z = transformer(pyproj.CRS(ECEF_CRS), crs).transform(*points.T)
            return np.column_stack([x, y, z])
    out = move(xyz)
    jacobian = np.empty((len(xyz), 3, 3))
    for axis in range(3):
        step = np.zeros(3)
        step[axis] = _STEP_M
        jacobian[:, :, axis] = (move(xyz + step) - move(xyz - step)) / (2 * _STEP_M)
    cov = jacobian @ np.asarray(covariance_ecef) @ np.swapaxes(jacobian, 1, 2)
    return out, 0.5 * (cov + np.swapaxes(cov, 1, 2))
