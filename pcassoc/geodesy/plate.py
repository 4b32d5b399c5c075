"""Plate motion: time-dependent transformations between ITRF and plate-fixed frames.

Orbits (and so geocoded scatterers) are in an ITRF realisation *at the acquisition epoch*;
ground truth in Europe is usually in ETRS89, realised as ETRF2000 in the Netherlands
(RDNAPTRANS2018 works in ETRF2000).  ETRS89 is fixed to the stable part of the Eurasian
plate, which moves in ITRF by ≈ 2.5 cm/yr in the Netherlands (docs/method.md §1, τ_tect /
t_tect), so the two frames drift apart by decimetres over decades.  Comparing a scatterer
with LiDAR or a surveyed corner reflector therefore needs the frame *and* epoch change.

This module applies it as PROJ's 14-parameter (time-dependent) Helmert transformation
between the EPSG geocentric CRSs, through :func:`pcassoc.geodesy.crs.transformer` (cached,
``always_xy``, ballpark operations refused).  The epoch goes in as PROJ's fourth
coordinate, in decimal years (:func:`epoch_year`).  Each source/target pair is checked once
for a real time dependence: an operation that ignores the epoch (e.g. PROJ's "ballpark"
no-op from ITRF2014 to the ETRS89 *ensemble*) is refused with a :class:`CrsError`, since it
would silently leave decimetres in.  Datum ensembles (``ETRS89``, EPSG:4936) are refused for
the same reason: name a realisation (``ETRF2000``).

Definition notes (numbers at Delft, ITRF2014 → ETRF2000): ETRFyy coincides with ITRFyy
at epoch **1989.0** (not 2000.0), up to the translation of ≈ (54, 51, −48) mm that EUREF
gave ETRF2000 with respect to ITRF2000; the shift is ≈ 8 cm at 1989.0, ≈ 0.29 m at 2000.0,
≈ 0.45 m at 2007.0 and grows by ≈ 2.4 cm/yr, north-east.  The Helmert rates are constant,
so the shift is linear in time.

Examples
--------
>>> from pcassoc.geodesy.ecef import geodetic_to_ecef
>>> xyz = geodetic_to_ecef(4.36, 52.01, 0.0)              # Delft, ITRF2014 at 2007.0
>>> shift = itrf_to_etrf(xyz, 2007.0) - xyz
>>> round(float(np.linalg.norm(shift)), 2)
0.45
"""

from __future__ import annotations

import datetime as _dt
import functools

import numpy as np
import pyproj

from ..errors import CrsError, InputError
from .crs import crs_from_user_input, transformer
from .ecef import geodetic_to_ecef
from .enu import enu_rotation

__all__ = [
    "GEOCENTRIC_FRAME_EPSG",
    "epoch_year",
    "itrf_to_etrf",
    "plate_velocity_enu_m_per_yr",
]

#: EPSG codes of the geocentric CRSs of named terrestrial reference frames (verified with
#: pyproj 3.7 / PROJ 9.5).  Any other geocentric CRS may be passed as ``"EPSG:nnnn"``.
GEOCENTRIC_FRAME_EPSG: dict[str, int] = {
    "ITRF2000": 4919,
    "ITRF2005": 4896,
    "ITRF2008": 5332,
    "ITRF2014": 7789,
    "ITRF2020": 9988,
    "ETRF89": 7914,
    "ETRF2000": 7930,
    "ETRF2005": 8397,
    "ETRF2014": 8401,
    "ETRF2020": 10569,
}

# epochs PROJ is asked about are checked against this range: a value outside is almost
# certainly seconds, a datetime or a two-digit year, not a decimal year
_EPOCH_RANGE_YEAR = (1900.0, 2100.0)
# the time-dependence probe: points on the three ECEF axes, ten years apart; any Helmert
# with a non-zero rate moves at least one of them by far more than this
_PROBE_SPAN_YEAR = 10.0
_PROBE_MIN_CHANGE_M = 1e-6


def epoch_year(epoch: object) -> float | np.ndarray:
    """Decimal year of UTC calendar times: year + elapsed fraction of that year.

    The fraction uses the actual length of the year (365 or 366 days), the usual
    convention for Helmert epochs; at the mm/yr rates involved the choice of convention
    is below a micrometre.

    Parameters
    ----------
    epoch : datetime64, datetime.datetime, str or array_like of them
        UTC time(s).  A timezone-aware ``datetime`` is converted to UTC first.

    Returns
    -------
    float or ndarray
        A float for a scalar input, an array of the input's shape otherwise.

    Examples
    --------
    >>> epoch_year(np.datetime64("2007-01-01"))
    2007.0
    >>> round(epoch_year(np.datetime64("2008-07-02T00:00")), 4)  # 2008 has 366 days
    2008.5
    """
    times = _as_datetime64_ns(epoch)
    year = times.astype("datetime64[Y]")
    start = year.astype("datetime64[ns]")
    length = (year + 1).astype("datetime64[ns]") - start
    fraction = (times - start) / length
    decimal = year.astype(np.int64) + 1970 + fraction
    return float(decimal) if np.ndim(decimal) == 0 else decimal


def itrf_to_etrf(xyz_ecef: np.ndarray, epoch_year: float | np.ndarray,
                 source: str = "ITRF2014", target: str = "ETRF2000") -> np.ndarray:
    """Transform geocentric coordinates between frames at an epoch (time-dependent Helmert).

    Parameters
    ----------
    xyz_ecef : (N, 3) or (3,) array_like
        Geocentric Cartesian coordinates in ``source``, metres.
    epoch_year : float or (N,) array_like
        Epoch of the coordinates, decimal years (see :func:`epoch_year`), one for all
        points or one per point.
    source, target : str
        Frame names from :data:`GEOCENTRIC_FRAME_EPSG` (``"ITRF2014"``, ``"ETRF2000"``,
        ...) or any geocentric CRS pyproj accepts (``"EPSG:7789"``).  Swap them for the
        inverse transformation (the round trip closes to well below a millimetre).

    Returns
    -------
    (N, 3) float64
        Geocentric coordinates in ``target`` at the same epoch, metres.

    Raises
    ------
    CrsError
        A frame that is not geocentric, is a datum ensemble, or a pair for which PROJ has
        no accurate time-dependent operation offline.
    InputError
        Wrong shapes, non-finite values, or an epoch that is not a decimal year.

    Examples
    --------
    >>> xyz = np.array([[3922698.5, 299080.6, 5003488.3]])      # near Delft
    >>> back = itrf_to_etrf(itrf_to_etrf(xyz, 2007.0), 2007.0, "ETRF2000", "ITRF2014")
    >>> bool(np.abs(back - xyz).max() < 1e-6)
    True
    """
    xyz = np.atleast_2d(np.asarray(xyz_ecef, dtype=np.float64))
    if xyz.ndim != 2 or xyz.shape[1] != 3:
        raise InputError(f"xyz_ecef: expected shape (N, 3), got {np.shape(xyz_ecef)}")
    epochs = np.asarray(epoch_year, dtype=np.float64)
    if epochs.ndim > 1 or (epochs.ndim == 1 and epochs.shape[0] != xyz.shape[0]):
        raise InputError(f"epoch_year: expected a scalar or shape ({xyz.shape[0]},), "
                         f"got shape {epochs.shape}")
    if not np.isfinite(xyz).all():
        raise InputError("xyz_ecef: contains non-finite coordinates")
    low, high = _EPOCH_RANGE_YEAR
    if not (np.isfinite(epochs).all() and ((epochs >= low) & (epochs <= high)).all()):
        raise InputError(f"epoch_year: expected decimal years in [{low:.0f}, {high:.0f}], got "
                         f"{epochs!r}; convert calendar times with epoch_year()")
    epochs = np.broadcast_to(epochs, (xyz.shape[0],))
    t = _time_dependent_transformer(_frame_wkt(source, "source"), _frame_wkt(target, "target"))
    x, y, z, _ = t.transform(xyz[:, 0], xyz[:, 1], xyz[:, 2], epochs)
    return np.column_stack([x, y, z])


def plate_velocity_enu_m_per_yr(lon_deg: np.ndarray, lat_deg: np.ndarray,
                                height_m: np.ndarray = 0.0, epoch_year: float = 2010.0,
                                source: str = "ITRF2014", target: str = "ETRF2000"
                                ) -> np.ndarray:
    """Velocity in ``source`` of points fixed in the plate frame ``target``, local ENU.

    A point with constant ``target`` (e.g. ETRF2000) coordinates moves in ``source``
    (ITRF) with the plate; its velocity is the difference of the inverse transformation
    of its ``target`` coordinates half a year either side of ``epoch_year``.  Intraplate
    motion (subsidence, local deformation) is not in it.

    Parameters
    ----------
    lon_deg, lat_deg : array_like
        Geodetic longitude and latitude (degrees) of the points, shape (N,) or scalars.
    height_m : array_like
        Ellipsoidal height (m); the velocity hardly depends on it.
    epoch_year : float
        Decimal year around which the velocity is taken (the Helmert rates are constant,
        so it barely matters).
    source, target : str
        As in :func:`itrf_to_etrf`.

    Returns
    -------
    (N, 3) float64
        East, north, up velocity, m/yr.

    Examples
    --------
    >>> v = plate_velocity_enu_m_per_yr(4.36, 52.01)[0]      # Delft, Eurasia in ITRF2014
    >>> (v * 1000).round(1).tolist()                           # mm/yr: north-east
    [17.9, 16.1, 0.8]
    """
    lon, lat, h = np.broadcast_arrays(np.atleast_1d(np.asarray(lon_deg, dtype=np.float64)),
                                      np.atleast_1d(np.asarray(lat_deg, dtype=np.float64)),
                                      np.atleast_1d(np.asarray(height_m, dtype=np.float64)))
    xyz_source = geodetic_to_ecef(lon, lat, h)
    xyz_plate = itrf_to_etrf(xyz_source, epoch_year, source, target)
    before = itrf_to_etrf(xyz_plate, epoch_year - 0.5, target, source)
    after = itrf_to_etrf(xyz_plate, epoch_year + 0.5, target, source)
    velocity_ecef = after - before
    return np.einsum("nij,nj->ni", enu_rotation(np.ravel(lon), np.ravel(lat)), velocity_ecef)


def _frame_wkt(frame: object, where: str) -> str:
    """WKT of a named frame or geocentric CRS, refusing ensembles and non-geocentric CRSs."""
    if isinstance(frame, str) and frame.upper() in GEOCENTRIC_FRAME_EPSG:
        crs = pyproj.CRS.from_epsg(GEOCENTRIC_FRAME_EPSG[frame.upper()])
    else:
        crs = crs_from_user_input(frame, where)
    if not crs.is_geocentric:
        raise CrsError(f"{where}: expected a geocentric CRS (X, Y, Z in metres), got "
                       f"{crs.name!r} ({crs.type_name}); convert to ECEF first")
    if crs.datum is not None and crs.datum.type_name == "Datum Ensemble":
        raise CrsError(f"{where}: {crs.name!r} is a datum ensemble, whose realisations "
                       "differ by decimetres; name a realisation instead (e.g. 'ETRF2000' "
                       "for ETRS89 in the Netherlands)")
    return crs.to_wkt()


@functools.lru_cache(maxsize=32)
def _time_dependent_transformer(source_wkt: str, target_wkt: str) -> pyproj.Transformer:
    """The cached accurate transformer, after checking that it really uses the epoch."""
    source = pyproj.CRS.from_wkt(source_wkt)
    target = pyproj.CRS.from_wkt(target_wkt)
    t = transformer(source, target)  # raises CrsError for ballpark-only pairs
    if source == target:
        return t
    probe = np.diag([6_378_137.0, 6_378_137.0, 6_356_752.0])
    early = np.column_stack(t.transform(probe[:, 0], probe[:, 1], probe[:, 2],
                                        np.full(3, 2000.0))[:3])
    late = np.column_stack(t.transform(probe[:, 0], probe[:, 1], probe[:, 2],
                                       np.full(3, 2000.0 + _PROBE_SPAN_YEAR))[:3])
    if not np.abs(late - early).max() > _PROBE_MIN_CHANGE_M:
        raise CrsError(
            f"PROJ's operation from {source.name!r} to {target.name!r} "
            f"({t.description!r}) ignores the epoch, so plate motion would be left out; "
            "pick frames with a time-dependent Helmert transformation (e.g. ITRF2014 → "
            "ETRF2000)"
        )
    return t


def _as_datetime64_ns(epoch: object) -> np.ndarray:
    """``datetime64[ns]`` (UTC) of datetime64 / datetime / ISO strings, aware ones converted."""
    if isinstance(epoch, _dt.datetime) and epoch.tzinfo is not None:
        epoch = epoch.astimezone(_dt.timezone.utc).replace(tzinfo=None)
    try:
        return np.asarray(epoch, dtype="datetime64[ns]")
    except (TypeError, ValueError) as error:
        raise InputError(f"epoch: expected UTC datetime64, datetime or ISO string, got "
                         f"{epoch!r} ({error})") from None
