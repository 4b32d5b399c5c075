"""The error ellipsoids of PS product rows, and the Scatterers they make.

The steps the product readers (:mod:`pcassoc.sar.ps_products`) share: the line of sight
of each row (the track's angles, angle columns, or a LOS vector pointing to the
sensor), its 1-σ slant range, azimuth and cross range (measured columns, or
:mod:`pcassoc.sar.precision` from a quality: amplitude dispersion, coherence or SCR), and
the Scatterers in the target CRS, with ``Q = J diag(σ_r², σ_a², σ_c²) Jᵀ`` in local
east, north, up moved as :func:`~pcassoc.io.ps_frames.to_target` does and the sigmas
carried as :data:`SIGMA_COLUMNS`.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..io.ps_frames import check_geographic, delivery_frames, to_target
from ..io.table_files import Table
from ..types import DisplacementSeries, Scatterers
from .covariance import jacobian_from_angles, radar_covariance
from .cross_range import scr_from_db
from .precision import (modelled_sigmas, scr_from_amplitude_dispersion, scr_from_coherence,
                        sensor_precision)

__all__ = ["SIGMA_COLUMNS", "Geometry", "Sigmas", "assemble_scatterers", "column_geometry",
           "los_geometry", "measured_sigmas", "quality_sigmas", "scr_from_quality",
           "user_geometry"]

# the readers' logger: their messages keep the name users see and filter on
log = logging.getLogger("pcassoc.io.ps_products")

#: the columns the readers add
SIGMA_COLUMNS = ("sigma_r_m", "sigma_a_m", "sigma_c_m", "sigma_source")


@dataclass(frozen=True)
class Geometry:
    """The line of sight of each row: heading and incidence (N,) degrees, the side the
    sensor looks to, and the columns they came from."""

    heading_deg: np.ndarray
    incidence_deg: np.ndarray
    look_side: str
    used: frozenset


@dataclass(frozen=True)
class Sigmas:
    """1-σ slant range, azimuth and cross range (N,) m of each row, and where each row's
    come from (a ``sigma_source`` value)."""

    r_m: np.ndarray
    a_m: np.ndarray
    c_m: np.ndarray
    source: np.ndarray  # (N,) str


def user_geometry(table: Table, incidence_deg: object, heading_deg: object,
                  look_side: str, n: int) -> Geometry:
    """The track's incidence and heading (degrees, scalars or (n,)) given by the user, for
    all ``n`` rows of a product without a line of sight."""
    if incidence_deg is None or heading_deg is None:
        raise InputError(f"{table.path}: the product gives no line of sight; give the "
                         "incidence and heading of its track (incidence_deg, heading_deg; "
                         "CLI --look-incidence, --look-heading)")
    incidence = np.broadcast_to(np.asarray(incidence_deg, dtype=np.float64), (n,))
    heading = np.broadcast_to(np.asarray(heading_deg, dtype=np.float64), (n,))
    if not (np.isfinite(incidence).all() and ((incidence > 0) & (incidence < 90)).all()):
        raise InputError(f"incidence_deg: expected an incidence in (0, 90) degrees, got "
                         f"{incidence_deg!r}")
    if not np.isfinite(heading).all():
        raise InputError(f"heading_deg: expected a finite heading in degrees, got "
                         f"{heading_deg!r}")
    return Geometry(heading.copy(), incidence.copy(), look_side, frozenset())


def column_geometry(table: Table, incidence: str, heading: str, look_side: str) -> Geometry:
    """Incidence and heading from the table's angle columns ``incidence``, ``heading``
    (degrees; heading clockwise from north)."""
    incidence_deg = table.numbers(incidence)
    bad = ~((incidence_deg > 0) & (incidence_deg < 90))
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise InputError(f"{table.where(row, incidence)}: expected an incidence in (0, 90) "
                         f"degrees, got {incidence_deg[row]:g}")
    return Geometry(table.numbers(heading), incidence_deg, look_side,
                    frozenset({incidence, heading}))


#: a LOS unit vector from 3-decimal direction cosines is within this of norm 1
_LOS_NORM_TOLERANCE = 0.01
#: largest accepted difference between the LOS's incidence and the product's, degrees
_LOS_INCIDENCE_TOLERANCE_DEG = 1.0


def los_geometry(table: Table, los: Sequence[str], incidence: str | None,
                 look_side: str) -> Geometry:
    """Heading and incidence from a unit LOS vector pointing to the sensor (columns
    ``los``: east, north, up direction cosines), checked against the ``incidence`` column
    (degrees) when there is one."""
    east, north, up = (table.numbers(name) for name in los)
    norm = np.sqrt(east**2 + north**2 + up**2)
    bad = np.abs(norm - 1.0) > _LOS_NORM_TOLERANCE
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise InputError(f"{table.where(row, ', '.join(los))}: expected a unit vector, got "
                         f"norm {norm[row]:.4f}")
    bad = up <= 0
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise InputError(f"{table.where(row, los[2])}: expected the line of sight pointing "
                         f"up to the sensor ({los[2]} > 0), got {up[row]:g}")
    los_incidence_deg = np.degrees(np.arccos(np.clip(up / norm, -1.0, 1.0)))
    used = set(los)
    if incidence is not None:
        incidence_deg = table.numbers(incidence)
        off = np.abs(incidence_deg - los_incidence_deg) > _LOS_INCIDENCE_TOLERANCE_DEG
        if off.any():
            row = int(np.flatnonzero(off)[0])
            raise InputError(
                f"{table.where(row, incidence)}: incidence {incidence_deg[row]:g}° disagrees "
                f"with the LOS vector's {los_incidence_deg[row]:.2f}° (arccos {los[2]}); is "
                "the LOS pointing to the sensor?")
        used.add(incidence)
    else:
        incidence_deg = los_incidence_deg
    # the range column of jacobian_from_angles, (cos α sin θ, −sin α sin θ, −cos θ) for a
    # right-looking sensor, is minus the LOS to the sensor; a left one mirrors east, north
    side = 1.0 if look_side == "right" else -1.0
    heading_deg = np.degrees(np.arctan2(side * north, -side * east)) % 360.0
    return Geometry(heading_deg, incidence_deg, look_side, frozenset(used))


def measured_sigmas(table: Table, names: Sequence[str]) -> Sigmas:
    """The measured 1-σ range, azimuth and cross range of columns ``names`` (m, > 0)."""
    values = []
    for name in names:
        sigma = table.numbers(name)
        if (sigma <= 0).any():
            row = int(np.flatnonzero(sigma <= 0)[0])
            raise InputError(f"{table.where(row, name)}: expected a precision > 0 m, got "
                             f"{sigma[row]:g}")
        values.append(sigma)
    return Sigmas(*values, np.full(len(table), "measured", dtype=object))


def quality_sigmas(table: Table, quality: str, scr: np.ndarray, geometry: Geometry,
                   sensor: str | None, n_interferograms: int | None,
                   height_sigma_m: np.ndarray | None, options: Mapping) -> Sigmas:
    """The sigmas :func:`~pcassoc.sar.precision.modelled_sigmas` gives the rows' linear
    SCR (N,) from ``quality`` at their incidence, for ``sensor``; ``options`` go to the
    model (``baseline_spread_m``, ``reference_height_sigma_m``)."""
    if sensor is None:
        raise InputError(f"{table.path}: the ellipsoids are modelled from the {quality}, "
                         "which needs the sensor (sensor='sentinel-1', 'envisat' or 'ers'; "
                         "CLI --sensor)")
    try:
        sigmas = modelled_sigmas(scr, sensor_precision(sensor), geometry.incidence_deg,
                                 n_interferograms, height_sigma_m=height_sigma_m, **options)
    except InputError as error:
        raise InputError(f"{table.path}: {error}") from None
    label = f"modelled:{quality}"
    if sigmas.cross_range_source == "height_sigma":
        label += ";sigma_c:height_sigma"
    source = np.full(len(scr), label, dtype=object)
    source[sigmas.floored] = label + ";scr_floor"
    if sigmas.floored.any():
        log.info("%s: %d of %d scatterers have an SCR below the model's floor; their "
                 "ellipsoids are the widest the model gives", table.path,
                 int(sigmas.floored.sum()), len(scr))
    return Sigmas(sigmas.sigma_r_m, sigmas.sigma_a_m, sigmas.sigma_c_m, source)


def assemble_scatterers(table: Table, rows: np.ndarray, ids: tuple[str, ...],
                        position: Sequence[str], geographic: bool, crs: object,
                        target_crs: object, geometry: Geometry, sigmas: Sigmas,
                        series: DisplacementSeries | None, used: set[str],
                        carried: Callable[[str], bool]) -> Scatterers:
    """Scatterers of table ``rows`` in the target CRS (the product readers' common end)."""
    source, target = delivery_frames(crs, target_crs, geographic, table.path)
    xyz_in = np.column_stack([table.numbers(name) for name in position])[rows]
    if source is not None and source.is_geographic:
        check_geographic(table, xyz_in[:, 0], xyz_in[:, 1], position, source)
    jacobian = jacobian_from_angles(geometry.heading_deg[rows], geometry.incidence_deg[rows],
                                    geometry.look_side)
    cov_enu = radar_covariance(sigmas.r_m[rows], sigmas.a_m[rows], sigmas.c_m[rows], jacobian)
    look_enu = jacobian[:, :, 0].copy()
    if target is None:
        xyz, cov, look = xyz_in, cov_enu, look_enu
    else:
        xyz, cov, look = to_target(table, position, xyz_in, cov_enu, True, look_enu, source,
                                   target)
    used = used | set(position) | geometry.used
    extra = {name: table.texts(name)[rows] for name in table.names
             if name not in used and carried(name)}
    clash = sorted(set(extra) & set(SIGMA_COLUMNS))
    if clash:
        raise InputError(f"{table.path}: column(s) {', '.join(clash)} would be overwritten by "
                         "the ellipsoids' sigmas; rename them or map them as sigma_*")
    for name, values in zip(SIGMA_COLUMNS[:3], (sigmas.r_m, sigmas.a_m, sigmas.c_m)):
        extra[name] = np.char.mod("%.6g", values[rows]).astype(object)
    extra["sigma_source"] = np.asarray(sigmas.source[rows], dtype=object)
    log.info("%s: %d scatterers%s", table.path, len(ids),
             f" in {target.name}" if target is not None else "")
    return Scatterers(ids=tuple(ids[r] for r in rows), xyz=xyz, cov=cov, look=look,
                      extra=extra, crs=target, source=str(table.path), series=series)


#: largest coherence used: a rounded 1.00 (see :func:`scr_from_quality`)
_COHERENCE_CAP = 0.995


def scr_from_quality(table: Table, quality: str, values: np.ndarray, column: str
                     ) -> np.ndarray:
    """Linear SCR from a quality column (errors name the row of ``column``)."""
    if quality == "coherence":
        # products round coherence (EGMS: 2 decimals), so 1.00 means >= 0.995: taken as
        # 0.995 rather than an infinite SCR
        values = np.where((values > _COHERENCE_CAP) & (values <= 1.0), _COHERENCE_CAP, values)
    convert = {"amplitude_dispersion": scr_from_amplitude_dispersion,
               "coherence": scr_from_coherence, "scr_db": scr_from_db,
               "scr": lambda v: np.asarray(v, dtype=np.float64)}[quality]
    try:
        scr = convert(values)
    except InputError as error:
        row = re.search(r"row (\d+)", str(error))
        where = table.where(int(row.group(1)), column) if row else f"{table.path}: {column}"
        raise InputError(f"{where}: {str(error).split(': ', 2)[-1]}") from None
    if quality == "scr" and (scr <= 0).any():
        row = int(np.flatnonzero(scr <= 0)[0])
        raise InputError(f"{table.where(row, column)}: expected a linear SCR > 0, got "
                         f"{scr[row]:g}")
    return scr
