"""gecoris station logs as corner-reflector stacks for :func:`pcassoc.sar.calibration.estimate_calibration`.

gecoris (Czikhardt et al., the Geodetic Corner Reflector (In)SAR Toolbox) keeps, per
reflector, a JSON log (often gzipped): the reflector's coordinates for the ascending and
descending geometry (longitude and latitude in radians, ellipsoidal height, its frame and
epoch), and per stack the measured peak of every epoch with a good flag and, per epoch,
the acquisition metadata gecoris used.  Its own encodings: ``{"__ndarray__": true,
"array": [...]}`` (and ``__stackType__`` tables), ``{"__complex__": true, "real": .., "imag": ..}``, ``{"__datetime__":
true, "str": ..}``.

What is read, per epoch the log marks good (``stacks[k].data.array`` rows: date, time,
good, RCS, complex peak, peak azimuth, peak range (pixels), gecoris's ALE azimuth and
range (m), …):

- the orbit: gecoris's fit, Chebyshev series in (t − t0) of positions and velocities
  (``orbitFit``: ``t0`` and ``cX``…``cVZ``, t in seconds of the day), sampled every second
  over the acquisition into state vectors;
- the timing: line 0 at ``azimuth0time`` (seconds of the day), lines ``1/PRF`` apart;
  ``range0time`` is a *one-way* range time and ``RSR`` the matching sampling rate, so the
  two-way near range time is ``2 · range0time`` and the two-way sampling rate ``RSR / 2``;
- the Sentinel-1 bistatic inputs: ``rank``, ``PRI``, and (the stacks are IW2, the IPF's
  reference swath) the swath's own mid range time;
- the Doppler: the Doppler-centroid and azimuth FM-rate polynomials nearest the burst's
  middle (``dcPolyArray``, ``azFmRateArray``; their times in seconds since 2000-01-01),
  ``steeringRate`` (rad/s) and ``chirpRate``;
- the peak (azimuth, range) as the (line, pixel) of the epoch.

The log does not name the unit of an epoch (Sentinel-1A or 1B): it is found from the
orbit's phase (:func:`pcassoc.sar.constellation.sentinel1_unit`), so that a stack of both
units is calibrated per unit as well.

On the radar side (not in :mod:`pcassoc.io`): the log is read into the radar's own types,
:class:`~pcassoc.sar.product.SarProduct`, :class:`~pcassoc.sar.orbit.Orbit` and Doppler
histories, with the unit found from the orbit.
"""

from __future__ import annotations

import gzip
import json
import math
import os
from pathlib import Path

import numpy as np

from ..errors import InputError
from .constellation import named_unit
from .corner_reflector_stack import CornerReflectorStack
from .corrections.doppler import DopplerBurst, DopplerHistory, nearest_in_time
from .orbit import Orbit
from .product import SarProduct

__all__ = ["read_gecoris_station"]

#: State vectors sampled from gecoris's orbit fit: every second, this far beyond the
#: acquisition on each side (the fit is made over the acquisition and a margin).
_ORBIT_STEP_S = 1.0
_ORBIT_MARGIN_S = 10.0
#: Columns of a stack's data rows.
_DATE, _GOOD, _AZIMUTH, _RANGE = 0, 2, 5, 6


def _decoded(value):
    """gecoris's JSON encodings as Python values (arrays as lists)."""
    if isinstance(value, dict):
        # arrays: {"__ndarray__": true, "array": …}, and the stack tables likewise
        # ({"__stackType__": true, "array": …})
        if "array" in value and all(k == "array" or k.startswith("__") for k in value):
            return _decoded(value["array"])
        if value.get("__complex__"):
            return complex(value["real"], value["imag"])
        if value.get("__datetime__"):
            return value["str"]
        return {k: _decoded(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_decoded(v) for v in value]
    return value


def _load(path: Path) -> dict:
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise InputError(f"{path}: station log not found") from None
    try:
        text = gzip.decompress(raw) if raw[:2] == b"\x1f\x8b" else raw
        return _decoded(json.loads(text))
    except (OSError, EOFError, ValueError) as error:
        raise InputError(f"{path}: not a gecoris station log (JSON, optionally gzipped): "
                         f"{error}") from None


#: gecoris's burst polynomial times: seconds since 2000-01-01 UTC (SNAP's MJD × 86400).
_SNAP_EPOCH = np.datetime64("2000-01-01T00:00:00", "ns")


def _doppler(meta: dict, mid: np.datetime64, near_two_way_s: float) -> DopplerHistory:
    """The epoch's Doppler history: the Doppler-centroid and FM-rate estimates nearest the
    middle of its (single) burst, the steering rate (rad/s) and the chirp rate."""
    def nearest(estimates: list) -> dict:
        times = np.array([_SNAP_EPOCH + np.timedelta64(int(round(float(e["t"]) * 1e9)), "ns")
                          for e in estimates])
        return estimates[int(nearest_in_time(times, mid)[0])]

    dc, fm = nearest(meta["dcPolyArray"]), nearest(meta["azFmRateArray"])
    burst = DopplerBurst(mid, float(dc["t0"]), tuple(float(dc[k]) for k in ("c0", "c1", "c2")),
                         float(fm["t0"]), tuple(float(fm[k]) for k in ("c0", "c1", "c2")))
    return DopplerHistory((burst,), float(meta["steeringRate"]), float(meta["chirpRate"]),
                          near_two_way_s)


def _product(path: Path, date: str, meta: dict) -> SarProduct:
    """The epoch's acquisition as a SarProduct (see the module doc)."""
    where = f"{path}: stack metadata {date}"
    try:
        day = np.datetime64(f"{date[:4]}-{date[4:6]}-{date[6:8]}T00:00:00", "ns")
        fit = meta["orbitFit"]
        t0 = float(fit["t0"])
        start = float(meta["azimuth0time"])
        stop = start + float(meta["nAzimuth"]) / float(meta["PRF"])
        times = np.arange(start - _ORBIT_MARGIN_S, stop + _ORBIT_MARGIN_S + _ORBIT_STEP_S,
                          _ORBIT_STEP_S)

        def series(keys):
            return np.column_stack([np.polynomial.chebyshev.chebval(
                times - t0, np.asarray(fit[k], dtype=np.float64)) for k in keys])

        position, velocity = series(("cX", "cY", "cZ")), series(("cVX", "cVY", "cVZ"))
        reference = day + np.timedelta64(int(round(times[0] * 1e9)), "ns")
        orbit = Orbit(reference, times - times[0], position, velocity, where)
        rsr = float(meta["RSR"])  # one-way range times: pixel = RSR (t - range0time)
        near_two_way_s = 2.0 * float(meta["range0time"])
        mid = day + np.timedelta64(int(round((start + stop) / 2 * 1e9)), "ns")
        metadata = {"doppler": _doppler(meta, mid, near_two_way_s),
                    "bistaticDelayCorrectionApplied": True, "rank": int(meta["rank"]),
                    "pri": float(meta["PRI"]),
                    # IW2 is the IPF's reference swath: its own middle
                    "mid_swath_range_time_s": near_two_way_s + float(meta["nRange"]) / rsr,
                    "orbit_source": "gecoris orbitFit"}
        return SarProduct(
            sensor=named_unit("SENTINEL-1", orbit), orbit=orbit,
            first_line_time=day + np.timedelta64(int(round(start * 1e9)), "ns"),
            line_interval_s=1.0 / float(meta["PRF"]), near_range_time_s=near_two_way_s,
            range_sampling_rate_hz=rsr / 2.0, wavelength_m=float(meta["wavelength"]),
            look_side="right", n_lines=int(meta["nAzimuth"]), n_pixels=int(meta["nRange"]),
            source=f"{path}#{date}", metadata=metadata)
    except KeyError as error:
        raise InputError(f"{where}: missing {error}") from None
    except (TypeError, ValueError) as error:
        raise InputError(f"{where}: {error}") from None


def read_gecoris_station(path: str | os.PathLike[str], stack: str | None = None
                         ) -> CornerReflectorStack:
    """The good epochs of one stack of a gecoris station log, as a corner-reflector stack.

    Parameters
    ----------
    path : str or path-like
        The log (``.json`` or ``.json.gz``).
    stack : str, optional
        The stack's ``id`` (e.g. ``"s1_asc175"``); needed when the log holds several.

    Returns
    -------
    CornerReflectorStack
        One product per good epoch, the reflector (its id; longitude and latitude in
        degrees, ellipsoidal height, in the log's frame, e.g. ETRF2000) and one peak per
        product (line, pixel).

    Raises
    ------
    InputError
        For a missing or unreadable file, an unknown or ambiguous stack, missing keys
        (naming the epoch), or no good epoch.

    Examples
    --------
    A log of one Sentinel-1 epoch (its orbit fit cut to two terms):

    >>> import tempfile
    >>> fit = {"t0": 59696.9, "cX": [4652972.2, -4883.58], "cY": [1027487.8, -3058.25],
    ...        "cZ": [5221549.1, 4941.22], "cVX": [-4883.58], "cVY": [-3058.25],
    ...        "cVZ": [4941.22]}
    >>> poly = [{"t": 635877305.7, "t0": 0.0056, "c0": 0.0, "c1": 0.0, "c2": 0.0}]
    >>> meta = {"orbitFit": fit, "azimuth0time": 59695.9, "nAzimuth": 1513, "PRF": 486.486,
    ...         "range0time": 0.0028232, "RSR": 128690476.25, "nRange": 26722,
    ...         "wavelength": 0.05546576, "rank": 8, "PRI": 0.000688882,
    ...         "dcPolyArray": poly, "azFmRateArray": poly, "steeringRate": 0.0171,
    ...         "chirpRate": 7.79e11}
    >>> epoch = ["20200224", "T16:34:57", True, 33.1, 0, 797.88, 6458.95]
    >>> log = {"id": "CR1", "ascending": {"longitude": 0.32588, "latitude": 0.85097,
    ...        "elevation": 460.2}, "stacks": [{"id": "s1_asc175", "data": [epoch],
    ...        "stack": {"orbit": "ASCENDING", "metadata": {"20200224": meta}}}]}
    >>> path = Path(tempfile.mkdtemp()) / "CR1.json"
    >>> _ = path.write_text(json.dumps(log))
    >>> stack = read_gecoris_station(path)
    >>> stack.products[0].sensor, stack.peaks  # (product, reflector, line, pixel)
    ('SENTINEL-1A', [(0, 'CR1', 797.88, 6458.95)])
    >>> [round(v, 4) for v in stack.reflectors["CR1"]]  # lon, lat (deg), height (m)
    [18.6715, 48.757, 460.2]
    """
    path = Path(path)
    log = _load(path)
    stacks = log.get("stacks") or []
    ids = [s.get("id") for s in stacks]
    if stack is None:
        if len(stacks) != 1:
            raise InputError(f"{path}: {len(stacks)} stacks ({', '.join(map(str, ids))}); "
                             "name one (--stack)")
        chosen = stacks[0]
    elif stack in ids:
        chosen = stacks[ids.index(stack)]
    else:
        raise InputError(f"{path}: no stack {stack!r}; the log has {', '.join(map(str, ids))}")
    try:
        geometry = log[chosen["stack"]["orbit"].lower()]
        reflector = (math.degrees(float(geometry["longitude"])),
                     math.degrees(float(geometry["latitude"])), float(geometry["elevation"]))
        rows = chosen["data"]
        metadata = chosen["stack"]["metadata"]
        name = str(log["id"])
    except (KeyError, TypeError, ValueError) as error:
        raise InputError(f"{path}: not a gecoris station log ({error!r} missing or "
                         "malformed)") from None
    products, peaks = [], []
    for number, row in enumerate(rows):
        try:
            good, date = row[_GOOD], str(row[_DATE])
            peak = (float(row[_AZIMUTH]), float(row[_RANGE])) if good else None
        except (IndexError, KeyError, TypeError, ValueError):
            raise InputError(f"{path}: stack {chosen.get('id')!r} row {number}: expected "
                             "date, time, good flag, RCS, peak, azimuth, range, …") from None
        if not good:
            continue
        if date not in metadata:
            raise InputError(f"{path}: epoch {date} has a peak but no stack metadata")
        products.append(_product(path, date, metadata[date]))
        peaks.append((len(products) - 1, name, *peak))
    if not products:
        raise InputError(f"{path}: stack {chosen.get('id')!r} has no epoch marked good")
    return CornerReflectorStack(products=products, reflectors={name: reflector}, peaks=peaks)
