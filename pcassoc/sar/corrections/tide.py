"""Solid-earth tide: the target's tidal displacement and its shift in range and azimuth.

The solid earth deforms under the Moon's and the Sun's attraction by up to ≈ 0.3 m
vertically and a few centimetres horizontally, with diurnal and semi-diurnal periods.  A
radar measures the target where it is at the acquisition time, while the ground truth
(survey, LiDAR) is a tide-free position, so the difference enters the timing as τ_set,
t_set (docs/method.md §1).  Two steps, two functions:

- :func:`solid_earth_tide_enu_m`: east/north/up displacement of points at one UTC time,
  from the IERS Conventions (2010) model: degree 2 and 3 tides, latitude dependence and
  out-of-phase corrections, frequency-dependent Love numbers.  Two implementations
  (``model``): pyTMD's (``"pytmd"``, the default: MIT, pure Python with its own lunar and
  solar ephemerides, no model files, vectorised over points and times) and pysolid's
  (``"pysolid"``: Dehant's ``dehanttideinel`` in Dennis Milbert's Fortran ``solid.for``,
  what MintPy and the ISCE/OPERA workflows use; GPL-3.0, an optional extra).  They agree
  to ≤ 2 mm (``tests/sar/test_tide.py``).  The result is in the conventional tide-free
  system of ITRF (the permanent tide is included, not removed).
- :func:`tide_radar_shift_m`: that displacement projected on the range and azimuth
  directions of a Jacobian J = ∂(e, n, h)/∂(r, a, c) (:mod:`pcassoc.sar.covariance`).

The correction is switchable: these functions only compute.  The caller (a sensor profile
and the pipeline) decides whether to apply it, and whether in full or as the deviation of
the epoch from the mean tide (ASAR after the 2003-12-12 SWST update, where the mean is
already in the annotated timing).

The mean tide (:func:`mean_solid_earth_tide_enu_m`) is the average displacement over a
stack's acquisition times.  For a sun-synchronous satellite these all fall at one local
solar time, so the solar tides (S2, S1, K1's solar part, P1) alias to a constant and the
lunar ones average out: the stack mean is the permanent tide *plus* that aliased constant.
At Delft for the 10:00 UTC ASAR pass it is ≈ (+0.8, −2.8, −3.3) cm east/north/up over the
44 epochs of ``samples/asar_delft``, not the IERS permanent tide alone (−5.2 cm up, −2.4 cm
north at 52° N).  Without a stack, :func:`same_pass_epochs` gives the acquisition times of a
synthetic one: the epoch's UTC time of day every 5 days over a year centred on it
(73 epochs; 0.1 mm from daily sampling, within 3 mm of the 44-epoch stack mean there).

Why pyTMD by default: its solid-earth tide (``pyTMD.compute.SET_displacements`` with
``method="ephemerides"``) needs no tide-model files, only its built-in ephemerides, and it
is MIT like pcassoc.  Its north component is positive towards the colatitude (south), so
it is negated here.  pysolid's licence is GPL-3.0-or-later (package metadata): it is
imported only when asked for (``model="pysolid"``, ``pip install pcassoc[tide]``).

Cost: a pyTMD call costs ≈ 0.3 s whatever its size (xarray set-up), then ≈ 15 µs a
point; pysolid's point route makes one Fortran call per point (≈ 13 µs with the Python
loop).  So pyTMD always takes the grid route below, evaluates every epoch asked for at
once, and keeps each epoch's grid field (the last 4096): a stack's mean tide is computed
in one call, and each product's own epoch is then at hand.  pysolid takes the grid route
for more than :data:`GRID_ROUTE_MIN_POINTS` points.  On that route the tide is evaluated
on a regular lat/lon grid around the points (0.1° by default; the whole Netherlands is ≈ 1 200 nodes, ≈ 6 ms) and
interpolated bilinearly: the tide varies over thousands of kilometres (degree 2 and 3
harmonics), so the interpolation error at 0.1° is below a micrometre (measured: 0.1 µm
over the Netherlands; 40 µm for points spread over the globe, where the grid is
coarsened to 0.8°).  The model ignores the height of the point (it uses the ellipsoid
surface), which changes the result by far less than a millimetre.
"""

from __future__ import annotations

import datetime as _dt
import logging
from collections.abc import Callable

import numpy as np

from ...errors import InputError, MissingDependencyError

__all__ = [
    "DEFAULT_TIDE_MODEL",
    "GRID_ROUTE_MIN_POINTS",
    "TIDE_MODELS",
    "mean_solid_earth_tide_enu_m",
    "same_pass_epochs",
    "solid_earth_tide_enu_m",
    "solid_earth_tide_series_enu_m",
    "tide_radar_shift_m",
]

logger = logging.getLogger(__name__)

#: The two implementations of the IERS model (module doc), and the one used by default.
TIDE_MODELS = ("pytmd", "pysolid")
DEFAULT_TIDE_MODEL = "pytmd"
#: Above this many points, ``method="auto"`` evaluates on a grid and interpolates.
GRID_ROUTE_MIN_POINTS = 100
#: Default grid spacing of the grid route, degrees.
DEFAULT_GRID_STEP_DEG = 0.1
# grids are coarsened beyond this many nodes (a scene spanning continents); even 1° keeps
# the bilinear error below 0.1 mm
_MAX_GRID_NODES = 250_000
# solid.for accepts years 1901-2099 and returns nothing (silently) outside
_YEAR_RANGE = (1901, 2099)
#: Synthetic stack of :func:`same_pass_epochs`: its span and its step, days.  A year
#: covers the annual alias of K1 and P1 at a fixed solar time; 5 days samples the
#: fortnightly aliases of M2, O1 and N2 without locking onto them.
SAME_PASS_SPAN_DAYS = 365
SAME_PASS_STEP_DAYS = 5


def solid_earth_tide_enu_m(lon_deg: np.ndarray, lat_deg: np.ndarray, epoch: object, *,
                           method: str = "auto",
                           grid_step_deg: float = DEFAULT_GRID_STEP_DEG,
                           model: str = DEFAULT_TIDE_MODEL) -> np.ndarray:
    """Solid-earth tide displacement (east, north, up; m) of points at one UTC time.

    Parameters
    ----------
    lon_deg, lat_deg : array_like
        Geodetic longitude and latitude, degrees; shape (N,) or scalars (broadcast).
    epoch : datetime64, datetime.datetime or ISO string
        The acquisition time, UTC (an aware ``datetime`` is converted to UTC).  It is
        rounded to the second, as pysolid takes whole seconds (≤ 0.03 mm error).
    method : {"auto", "points", "grid"}
        ``"points"``: one model evaluation per point.  ``"grid"``: evaluate on a regular
        grid of ``grid_step_deg`` around the points and interpolate bilinearly.
        ``"auto"``: grid for more than :data:`GRID_ROUTE_MIN_POINTS` points.
    grid_step_deg : float
        Grid spacing of the grid route, degrees (coarsened automatically when the points
        span so much that the grid would exceed 250 000 nodes).
    model : {"pytmd", "pysolid"}
        The implementation (module doc).

    Returns
    -------
    (N, 3) float64
        Displacement in the local east, north, up frame of each point, metres.

    Raises
    ------
    InputError
        Latitudes outside [−90, 90], non-finite coordinates, an unknown method or model,
        or an epoch outside 1901–2099.

    Examples
    --------
    >>> d = solid_earth_tide_enu_m(4.36, 52.01, np.datetime64("2007-02-21T10:00:00"))
    >>> d.shape
    (1, 3)
    >>> bool(np.abs(d[0, 2]) < 0.4 and np.abs(d[0, :2]).max() < 0.15)
    True
    """
    return _tides(lon_deg, lat_deg, [epoch], method, grid_step_deg, model)[0]


def solid_earth_tide_series_enu_m(lon_deg: np.ndarray, lat_deg: np.ndarray, epochs: object,
                                  *, method: str = "auto", model: str = DEFAULT_TIDE_MODEL
                                  ) -> np.ndarray:
    """(E, N, 3) :func:`solid_earth_tide_enu_m` of the points at each of ``epochs`` (a
    sequence of UTC times), in one evaluation (pyTMD: one call for all).

    >>> t = np.datetime64("2007-02-21T10:00:00") + np.arange(3) * np.timedelta64(1, "h")
    >>> solid_earth_tide_series_enu_m([4.36, 5.0], [52.01, 52.5], t).shape
    (3, 2, 3)
    """
    times = list(np.atleast_1d(np.asarray(epochs)))
    return _tides(lon_deg, lat_deg, times, method, DEFAULT_GRID_STEP_DEG, model)


def _tides(lon_deg, lat_deg, epochs: list, method: str, grid_step_deg: float,
           model: str) -> np.ndarray:
    """(E, N, 3) the tide of the points at each of ``epochs`` (checks as documented in
    :func:`solid_earth_tide_enu_m`)."""
    lon, lat = np.broadcast_arrays(np.atleast_1d(np.asarray(lon_deg, dtype=np.float64)),
                                   np.atleast_1d(np.asarray(lat_deg, dtype=np.float64)))
    lon, lat = lon.ravel(), lat.ravel()
    if not (np.isfinite(lon).all() and np.isfinite(lat).all()):
        raise InputError("lon_deg, lat_deg: contain non-finite values")
    if (np.abs(lat) > 90.0).any():
        raise InputError(f"lat_deg: expected degrees in [-90, 90], got values up to "
                         f"{np.abs(lat).max():.6g}")
    if method not in ("auto", "points", "grid"):
        raise InputError(f"method: expected 'auto', 'points' or 'grid', got {method!r}")
    if model not in TIDE_MODELS:
        raise InputError(f"tide model: expected one of {', '.join(TIDE_MODELS)}, got {model!r}")
    if not grid_step_deg > 0.0:
        raise InputError(f"grid_step_deg: expected a positive step, got {grid_step_deg!r}")
    civil = [_civil_time(epoch) for epoch in epochs]
    lon = (lon + 180.0) % 360.0 - 180.0
    if lon.size == 0:
        return np.zeros((len(epochs), 0, 3))
    evaluate = _pytmd_points if model == "pytmd" else _pysolid_points
    # pyTMD always on the grid (within a micrometre): a call costs ≈ 0.3 s whatever its
    # size, and a grid's fields can be kept and shared by the epochs of a stack
    if method == "grid" or (method == "auto" and (model == "pytmd"
                                                  or lon.size > GRID_ROUTE_MIN_POINTS)):
        return _tide_on_grid(evaluate, civil, lon, lat, grid_step_deg,
                             cache=model == "pytmd")
    return evaluate(civil, lon, lat)


def _pysolid_points(civil: list, lon: np.ndarray, lat: np.ndarray) -> np.ndarray:
    """(E, N, 3) pysolid's tide at each point and civil time, one call each."""
    solid_grid = _solid_grid()
    out = np.empty((len(civil), lon.size, 3))
    for k, time in enumerate(civil):
        for i, (lo, la) in enumerate(zip(lon, lat, strict=True)):
            e, n, u = solid_grid(*time, la, 1.0, 1, lo, 1.0, 1)
            out[k, i] = e[0, 0], n[0, 0], u[0, 0]
    return out


#: pyTMD grid fields kept by :func:`_grid_fields`: (civil time, grid) → (n_lat, n_lon, 3).
_CACHED_FIELDS = 4096
_FIELD_CACHE: dict = {}


def _pytmd_points(civil: list, lon: np.ndarray, lat: np.ndarray) -> np.ndarray:
    """(E, N, 3) pyTMD's tide at each point and civil time, in one call."""
    try:
        from pyTMD.compute import SET_displacements
    except ImportError as error:  # a core dependency: a broken installation
        raise MissingDependencyError(f"the solid-earth tide needs pyTMD ({error})") from None
    times = np.array([np.datetime64(_dt.datetime(*c), "ns") for c in civil])
    n = lon.size
    tide = SET_displacements(np.tile(lon, len(civil)), np.tile(lat, len(civil)),
                             np.repeat(times, n), method="ephemerides", crs=4326,
                             type="trajectory", standard="datetime", tide_system="tide_free",
                             variable=["N", "E", "R"])
    # pyTMD's N points to the colatitude (south): north is its negative
    enu = np.stack([np.asarray(tide["E"]).ravel(), -np.asarray(tide["N"]).ravel(),
                    np.asarray(tide["R"]).ravel()], axis=-1)
    return enu.reshape(len(civil), n, 3)


def tide_radar_shift_m(displacement_enu: np.ndarray, jacobian: np.ndarray) -> np.ndarray:
    """Range and azimuth shift (m) of targets displaced by ``displacement_enu``.

    ``shift_r = d · J[:, :, 0]`` and ``shift_a = d · J[:, :, 1]``: the components of the
    displacement along the ENU directions of increasing range and azimuth.

    Sign: a positive range shift means the target moved **away from the sensor**, so its
    measured range is longer by that amount than its tide-free range; a positive azimuth
    shift means it moved along the flight direction (it appears at a later azimuth time).
    Subtract the shifts from measured radar coordinates to reduce them to the tide-free
    position, or add them to the radar-coded coordinates of a tide-free (surveyed) point
    to predict where it is seen.  In time units (paper eq. 1): τ_set = 2 · shift_r / c
    (two-way), t_set = shift_a / v_fp.

    Parameters
    ----------
    displacement_enu : (N, 3) or (3,) array_like
        East, north, up displacement, metres (:func:`solid_earth_tide_enu_m`).
    jacobian : (N, 3, 3) or (3, 3) array_like
        J = ∂(e, n, h)/∂(r, a, c); columns are the ENU directions of range, azimuth and
        cross range (:func:`pcassoc.sar.covariance.jacobian_from_geometry` or
        ``jacobian_from_angles``).  One Jacobian is broadcast to all points.

    Returns
    -------
    (N, 2) float64
        Range shift and azimuth shift, metres.

    Examples
    --------
    >>> from pcassoc.sar.covariance import jacobian_from_angles
    >>> J = jacobian_from_angles(196.2, 24.2)       # paper's ASAR track: 24.2° incidence
    >>> tide_radar_shift_m([0.0, 0.0, 0.1], J).round(4).tolist()  # 10 cm uplift
    [[-0.0912, 0.0]]
    """
    d = np.atleast_2d(np.asarray(displacement_enu, dtype=np.float64))
    jac = np.asarray(jacobian, dtype=np.float64)
    if jac.ndim == 2:
        jac = jac[None]
    if d.ndim != 2 or d.shape[1] != 3:
        raise InputError(f"displacement_enu: expected shape (N, 3), got "
                         f"{np.shape(displacement_enu)}")
    if jac.ndim != 3 or jac.shape[1:] != (3, 3):
        raise InputError(f"jacobian: expected shape (N, 3, 3), got {np.shape(jacobian)}")
    if jac.shape[0] not in (1, d.shape[0]) and d.shape[0] != 1:
        raise InputError(f"jacobian: {jac.shape[0]} Jacobians for {d.shape[0]} "
                         "displacements; expected one, or one per displacement")
    return np.einsum("ni,nij->nj", d, jac[:, :, :2])


def mean_solid_earth_tide_enu_m(lon_deg: np.ndarray, lat_deg: np.ndarray,
                                epochs: object, *, method: str = "auto",
                                model: str = DEFAULT_TIDE_MODEL) -> np.ndarray:
    """Mean solid-earth tide displacement (east, north, up; m) of points over epochs.

    The part of the tide that is constant over a stack: for ASAR products in "deviation"
    mode the annotated timing already holds it, so only ``tide(epoch) − mean`` is removed.

    Parameters
    ----------
    lon_deg, lat_deg : array_like
        Geodetic longitude and latitude, degrees; shape (N,) or scalars.
    epochs : sequence of datetime64 (or anything :func:`solid_earth_tide_enu_m` takes)
        The acquisition times, UTC; at least one.
    method : {"auto", "points", "grid"}
        As in :func:`solid_earth_tide_enu_m`.
    model : {"pytmd", "pysolid"}
        As in :func:`solid_earth_tide_enu_m`.

    Returns
    -------
    (N, 3) float64
        Mean displacement in the local east, north, up frame of each point, metres.

    Raises
    ------
    InputError
        No epochs, or any input :func:`solid_earth_tide_enu_m` refuses.

    Examples
    --------
    >>> days = same_pass_epochs(np.datetime64("2007-02-21T10:00:00"))
    >>> mean = mean_solid_earth_tide_enu_m(4.36, 52.01, days)
    >>> bool(-0.05 < mean[0, 2] < -0.02)                  # ≈ −3.3 cm up at this pass time
    True
    """
    times = list(np.atleast_1d(np.asarray(epochs)))
    if not times:
        raise InputError("epochs: the mean tide needs at least one acquisition time")
    return _tides(lon_deg, lat_deg, times, method, DEFAULT_GRID_STEP_DEG, model).mean(axis=0)


def same_pass_epochs(epoch: object, span_days: int = SAME_PASS_SPAN_DAYS,
                     step_days: int = SAME_PASS_STEP_DAYS) -> np.ndarray:
    """Acquisition times of a synthetic sun-synchronous stack around ``epoch`` (UTC).

    The epoch's time of day every ``step_days`` over ``span_days`` centred on it: a
    stand-in for the stack whose mean tide the annotation absorbed, when none is known.

    Returns
    -------
    (M,) datetime64[ns]
        ``span_days // step_days`` times (73 by default), ``epoch`` in the middle.

    Examples
    --------
    >>> t = same_pass_epochs(np.datetime64("2007-02-21T10:00:00"))
    >>> len(t), str(t[0]), str(t[-1])
    (73, '2006-08-25T10:00:00.000000000', '2007-08-20T10:00:00.000000000')
    """
    if not (span_days > 0 and step_days > 0):
        raise InputError(f"span_days, step_days: expected positive days, got {span_days}, "
                         f"{step_days}")
    count = max(1, span_days // step_days)
    offsets_days = (np.arange(count) - count // 2) * step_days
    return _utc_datetime64(epoch) + offsets_days.astype("timedelta64[D]")


def _solid_grid() -> Callable[..., tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """pysolid's compiled ``solid_grid`` (imported on first use: pysolid is GPL-3.0+)."""
    try:
        from pysolid.solid import solid_grid
    except ImportError as error:
        raise MissingDependencyError(
            "the solid-earth tide model pysolid (GPL-3.0-or-later) is not installed: "
            "install it with `pip install pcassoc[tide]`, or use the default model "
            f"(--tide-model pytmd) ({error})"
        ) from None
    return solid_grid


def _utc_datetime64(epoch: object) -> np.datetime64:
    """One acquisition time as datetime64[ns] (UTC; an aware datetime is converted)."""
    if isinstance(epoch, _dt.datetime) and epoch.tzinfo is not None:
        epoch = epoch.astimezone(_dt.timezone.utc).replace(tzinfo=None)
    try:
        t = np.asarray(epoch, dtype="datetime64[ns]")
    except (TypeError, ValueError) as error:
        raise InputError(f"epoch: expected a UTC datetime64, datetime or ISO string, got "
                         f"{epoch!r} ({error})") from None
    if t.ndim != 0 or np.isnat(t):
        raise InputError(f"epoch: expected one acquisition time, got {epoch!r}")
    return t[()]


def _civil_time(epoch: object) -> tuple[int, int, int, int, int, int]:
    """(year, month, day, hour, minute, second) in UTC, rounded to the second."""
    t = _utc_datetime64(epoch)
    # round half up to whole seconds, then decompose exactly
    seconds = (t + np.timedelta64(500_000_000, "ns")).astype("datetime64[s]")
    civil = seconds.item()
    if not _YEAR_RANGE[0] <= civil.year <= _YEAR_RANGE[1]:
        raise InputError(f"epoch: the tide model covers years {_YEAR_RANGE[0]}–"
                         f"{_YEAR_RANGE[1]}, got {civil.isoformat()}")
    return civil.year, civil.month, civil.day, civil.hour, civil.minute, civil.second


def _tide_on_grid(evaluate: Callable[..., np.ndarray], civil: list, lon: np.ndarray,
                  lat: np.ndarray, step_deg: float, cache: bool = False) -> np.ndarray:
    """(E, N, 3): the tide evaluated (``evaluate(civil, lon, lat)``) on a lat/lon grid
    around the points, at every civil time, and interpolated bilinearly; with ``cache``
    the grid's field at each civil time is kept (the last :data:`_CACHED_FIELDS`), and
    those not kept are evaluated together."""
    lat_lo, lat_hi = float(lat.min()), float(lat.max())
    lon_lo, lon_hi = float(lon.min()), float(lon.max())
    step = float(step_deg)
    while True:
        lat0 = max(-90.0, np.floor(lat_lo / step) * step)
        lon0 = np.floor(lon_lo / step) * step
        n_lat = int(np.ceil((lat_hi - lat0) / step + 1e-9)) + 1
        n_lon = int(np.ceil((lon_hi - lon0) / step + 1e-9)) + 1
        n_lat, n_lon = max(n_lat, 2), max(n_lon, 2)
        if n_lat * n_lon <= _MAX_GRID_NODES:
            break
        step *= 2.0
    if step != step_deg:
        logger.info("solid-earth tide grid coarsened to %.3g° for a %dx%d grid",
                    step, n_lat, n_lon)
    # a node a step past the pole (points at ±90°) is evaluated but gets zero weight below
    node_lat, node_lon = np.meshgrid(lat0 + step * np.arange(n_lat),
                                     lon0 + step * np.arange(n_lon), indexing="ij")
    node_lon = (node_lon + 180.0) % 360.0 - 180.0
    nodes = (node_lon.ravel(), np.minimum(node_lat.ravel(), 90.0))
    if not cache:
        fields = evaluate(civil, *nodes).reshape(len(civil), n_lat, n_lon, 3)
    else:
        grid = (lat0, lon0, n_lat, n_lon, step)
        missing = list(dict.fromkeys(c for c in civil if (c, grid) not in _FIELD_CACHE))
        if missing:
            for c, field in zip(missing, evaluate(missing, *nodes).reshape(
                    len(missing), n_lat, n_lon, 3)):
                if len(_FIELD_CACHE) >= _CACHED_FIELDS:
                    _FIELD_CACHE.pop(next(iter(_FIELD_CACHE)))
                _FIELD_CACHE[(c, grid)] = field
        fields = np.stack([_FIELD_CACHE[(c, grid)] for c in civil])
    fi = np.clip((lat - lat0) / step, 0.0, n_lat - 1 - 1e-12)
    fj = np.clip((lon - lon0) / step, 0.0, n_lon - 1 - 1e-12)
    i, j = np.floor(fi).astype(np.intp), np.floor(fj).astype(np.intp)
    wi, wj = (fi - i)[:, None], (fj - j)[:, None]
    return ((1 - wi) * (1 - wj) * fields[:, i, j] + (1 - wi) * wj * fields[:, i, j + 1]
            + wi * (1 - wj) * fields[:, i + 1, j] + wi * wj * fields[:, i + 1, j + 1])
