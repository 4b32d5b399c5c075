"""ENVISAT ASAR and ERS (Envisat format) Level-1 products: ``.N1``, ``.E1``, ``.E2``.

Layout from the ENVISAT product specification (PO-RS-MDA-GS-2009, vol. 8, ASAR):

* **MPH** — the first 1247 bytes, ASCII ``KEY=value`` lines (strings in quotes, numbers
  with units such as ``<s>`` or ``<10-6degN>``).
* **SPH** — ``SPH_SIZE`` bytes of ASCII lines, ending with ``NUM_DSD`` data set
  descriptors of ``DSD_SIZE`` bytes each (``DS_NAME``, ``DS_OFFSET``, ``DS_SIZE``,
  ``NUM_DSR``, ``DSR_SIZE``).
* **ADS** — big-endian binary records at ``DS_OFFSET``.  This reader uses the
  *MAIN PROCESSING PARAMS ADS* (timing, range sampling rate, radar frequency, average
  scene height, 5 orbit state vectors) and the *GEOLOCATION GRID ADS* (per granule the
  first and last line with 11 tie points each: sample number, two-way slant range time,
  incidence angle, latitude, longitude).

Only the records the geometry needs are read: the image (MDS) may be absent, as in
header-only test products.  Offsets are 0-based bytes within a record; times are MJD2000
(days int32, seconds uint32, microseconds uint32, UTC).
"""

from __future__ import annotations

import logging
import os
import re
from pathlib import Path
from typing import BinaryIO

import numpy as np

from ...constants import SPEED_OF_LIGHT_M_S
from ...errors import ProductError
from ...geodesy.ecef import ecef_to_geodetic, geodetic_to_ecef
from ..orbit import Orbit
from ..product import GeolocationGrid, SarProduct

__all__ = ["read_envisat"]

log = logging.getLogger(__name__)

#: Size of the Main Product Header, bytes (fixed for every Envisat product).
MPH_SIZE = 1247
#: Origin of MJD2000 times (UTC).
MJD2000_EPOCH = np.datetime64("2000-01-01T00:00:00", "ns")
#: Tie points per geolocation grid line.
N_TIE_POINTS = 11

MPP_ADS = "MAIN PROCESSING PARAMS ADS"
GEOLOCATION_ADS = "GEOLOCATION GRID ADS"

# --- binary layouts (big-endian; offset in the record -> field) -------------------------
_MJD = np.dtype([("days", ">i4"), ("seconds", ">u4"), ("microseconds", ">u4")])

_STATE_VECTOR = np.dtype([
    ("state_vect_time", _MJD),
    ("x_pos", ">i4"), ("y_pos", ">i4"), ("z_pos", ">i4"),  # 1e-2 m
    ("x_vel", ">i4"), ("y_vel", ">i4"), ("z_vel", ">i4"),  # 1e-5 m/s
])

_TIE_POINTS = np.dtype([
    ("samp_numbers", ">u4", N_TIE_POINTS),  # 1-based sample of each tie point
    ("slant_range_times", ">f4", N_TIE_POINTS),  # two-way, ns
    ("angles", ">f4", N_TIE_POINTS),  # incidence angle, degrees
    ("lats", ">i4", N_TIE_POINTS),  # 1e-6 degrees
    ("longs", ">i4", N_TIE_POINTS),  # 1e-6 degrees
])


def _layout(fields: list[tuple[str, object, int]], size: int) -> np.dtype:
    """A record dtype from (name, format, offset) rows; ``size`` = the layout's length."""
    names, formats, offsets = zip(*fields)
    return np.dtype({"names": list(names), "formats": list(formats),
                     "offsets": list(offsets), "itemsize": size})


_MPP_FIELDS = [
    ("first_zero_doppler_time", _MJD, 0),
    ("last_zero_doppler_time", _MJD, 13),
    ("swath_id", "S3", 41),
    ("range_spacing", ">f4", 44),  # m
    ("azimuth_spacing", ">f4", 48),  # m
    ("line_time_interval", ">f4", 52),  # s
    ("num_output_lines", ">u4", 56),
    ("num_samples_per_line", ">u4", 60),
    ("data_type", "S5", 64),
    ("prf_value", (">f4", 5), 703),  # Hz, per beam
    ("first_proc_range_samp", ">u4", 975),
    ("range_ref", ">f4", 979),  # m
    ("range_samp_rate", ">f4", 983),  # Hz
    ("radar_freq", ">f4", 987),  # Hz
    ("num_looks_range", ">u2", 991),
    ("num_look_az", ">u2", 1268),
    ("avg_scene_height_ellpsoid", ">f4", 1541),  # m, the terrain height used by the processor
    ("orbit_state_vectors", (_STATE_VECTOR, 5), 1765),
]
#: The main processing parameters record up to its state vectors (product versions
#: from software 6.02 on append more fields: 10069 bytes instead of 2009).
MPP_MIN_SIZE = 2009
_MPP = _layout(_MPP_FIELDS, MPP_MIN_SIZE)

_GEO_FIELDS = [
    ("first_zero_doppler_time", _MJD, 0),
    ("attach_flag", "u1", 12),
    ("line_num", ">u4", 13),  # 1-based line of the granule's first line
    ("num_lines", ">u4", 17),  # lines in the granule
    ("sub_sat_track", ">f4", 21),  # sub-satellite track heading, degrees from north
    ("first_line_tie_points", _TIE_POINTS, 25),
    ("last_zero_doppler_time", _MJD, 267),
    ("last_line_tie_points", _TIE_POINTS, 279),
]
GEOLOCATION_RECORD_SIZE = 521
_GEO = _layout(_GEO_FIELDS, GEOLOCATION_RECORD_SIZE)

_VALUE_WITH_UNIT = re.compile(r"^(?P<value>[^<]*)<(?P<unit>[^>]*)>$")


# --- public ------------------------------------------------------------------------------
def read_envisat(path: str | os.PathLike) -> SarProduct:
    """Read the geometry of an ENVISAT ASAR (``.N1``) or ERS (``.E1``/``.E2``) product.

    Parameters
    ----------
    path : str or path-like
        An Envisat-format Level-1 product (SLC or detected).  Only the headers and the
        annotation data sets are read; the image data may be absent.

    Returns
    -------
    SarProduct
        Orbit from the 5 annotated state vectors (ECEF, m and m/s, ``reference_time`` =
        first zero-Doppler time); first line time; line interval (s); near range time
        (two-way, s); range sampling rate (Hz); wavelength ``c / f`` (m); right-looking;
        heading (degrees clockwise from north, in (-180, 180], of the Earth-fixed
        velocity at mid-scene in the local horizontal plane of the scene centre);
        image size; the geolocation grid (first and last line of each granule × 11 tie
        points, one-way slant range in m, heights = the annotated average scene height);
        ``metadata`` with the MPH and SPH values (units in ``metadata["units"]``), the data
        set descriptors, the main processing parameters read, and ``pass``,
        ``absolute_orbit``, ``relative_orbit``, ``swath``, ``polarisation``,
        ``terrain_height_m``.

    Raises
    ------
    ProductError
        (an :class:`~pcassoc.errors.InputError`) for a missing file, a file that is not
        an Envisat product (the MPH must start with ``PRODUCT=``) or not a SAR product, a
        missing or empty data set descriptor, records shorter than the layout, or a
        truncated data set.

    Examples
    --------
    >>> read_envisat("missing.N1")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    pcassoc.errors.ProductError: missing.N1: file not found (expected an ENVISAT/ERS product, ...)
    """
    path = Path(path)
    where = str(path)
    if path.is_dir():
        raise ProductError(f"{where}: is a folder, expected an ENVISAT/ERS product file")
    if not path.is_file():
        raise ProductError(f"{where}: file not found (expected an ENVISAT/ERS product, "
                           f".N1/.E1/.E2)")
    try:
        return _read(path, where)
    except OSError as err:
        raise ProductError(f"{where}: cannot be read ({err.strerror or err})") from None


def _read(path: Path, where: str) -> SarProduct:
    with path.open("rb") as f:
        file_size = os.fstat(f.fileno()).st_size
        mph_bytes = f.read(MPH_SIZE)
        if not mph_bytes.startswith(b"PRODUCT="):
            raise ProductError(f"{where}: not an Envisat product (expected the MPH to start "
                               f"with 'PRODUCT=', got {mph_bytes[:20]!r})")
        if len(mph_bytes) < MPH_SIZE:
            raise ProductError(f"{where}: truncated main product header (expected {MPH_SIZE} "
                               f"bytes, got {len(mph_bytes)})")
        units: dict[str, str] = {}
        mph = _parse_header(mph_bytes, where, "MPH", units)
        sph_size = _header_int(mph, "SPH_SIZE", where, "MPH")
        num_dsd = _header_int(mph, "NUM_DSD", where, "MPH")
        dsd_size = _header_int(mph, "DSD_SIZE", where, "MPH")
        sph_bytes = f.read(sph_size)
        if len(sph_bytes) < sph_size:
            raise ProductError(f"{where}: truncated specific product header (expected "
                               f"{sph_size} bytes from SPH_SIZE, got {len(sph_bytes)})")
        body_size = sph_size - num_dsd * dsd_size
        if body_size < 0:
            raise ProductError(f"{where}: {num_dsd} DSDs of {dsd_size} bytes do not fit in "
                               f"SPH_SIZE={sph_size}")
        sph = _parse_header(sph_bytes[:body_size], where, "SPH", units)
        dsds = _parse_dsds(sph_bytes[body_size:], num_dsd, dsd_size, where)

        sensor = _sensor(str(mph.get("PRODUCT", "")), where)
        mpp = _read_dataset(f, file_size, dsds, MPP_ADS, _MPP, where)[0]
        geo = _read_dataset(f, file_size, dsds, GEOLOCATION_ADS, _GEO, where)

    first_line_time = _mjd_to_datetime(mpp["first_zero_doppler_time"])
    last_line_time = _mjd_to_datetime(mpp["last_zero_doppler_time"])
    orbit = _orbit(mpp["orbit_state_vectors"], first_line_time, where,
                   _header_velocities(sensor))
    terrain_height_m = float(mpp["avg_scene_height_ellpsoid"])
    if not np.isfinite(terrain_height_m):
        raise ProductError(f"{where}: {MPP_ADS}: avg_scene_height_ellpsoid is not a number")
    range_sampling_rate_hz = float(mpp["range_samp_rate"])
    radar_frequency_hz = float(mpp["radar_freq"])
    if not (np.isfinite(radar_frequency_hz) and radar_frequency_hz > 0):
        raise ProductError(f"{where}: {MPP_ADS}: radar_freq: expected a frequency > 0 Hz, "
                           f"got {radar_frequency_hz!r}")
    # The SPH gives the line time interval in ASCII with more digits than the float32.
    line_interval_s = sph.get("LINE_TIME_INTERVAL")
    if not isinstance(line_interval_s, float):
        line_interval_s = float(mpp["line_time_interval"])

    grid = _geolocation_grid(geo, terrain_height_m)
    near_range_time_s = _near_range_time_s(geo[0], range_sampling_rate_hz, where)
    mid_time_s = 0.5 * orbit.seconds(last_line_time)
    heading_deg = _heading_deg(orbit, mid_time_s, grid.lat, grid.lon)

    metadata = {**mph, **sph, "units": units, "DSD": dsds,
                MPP_ADS: _record_to_dict(mpp, exclude=("orbit_state_vectors",)),
                "SUB_SAT_TRACK_DEG": geo["sub_sat_track"].astype(np.float64),
                "pass": str(sph.get("PASS", "")).strip(),
                "absolute_orbit": mph.get("ABS_ORBIT"),
                "relative_orbit": mph.get("REL_ORBIT"),
                "cycle": mph.get("CYCLE"),
                "swath": str(sph.get("SWATH", mpp["swath_id"].decode("ascii", "replace"))).strip(),
                "polarisation": str(sph.get("MDS1_TX_RX_POLAR", "")).strip(),
                "terrain_height_m": terrain_height_m,
                "radar_frequency_hz": radar_frequency_hz,
                "prf_hz": float(mpp["prf_value"][0]),
                "last_line_time": last_line_time}
    log.debug("%s: %s, %d x %d, %d tie points", where, sensor, int(mpp["num_output_lines"]),
              int(mpp["num_samples_per_line"]), len(grid))
    return SarProduct(
        sensor=sensor,
        orbit=orbit,
        first_line_time=first_line_time,
        line_interval_s=float(line_interval_s),
        near_range_time_s=near_range_time_s,
        range_sampling_rate_hz=range_sampling_rate_hz,
        wavelength_m=SPEED_OF_LIGHT_M_S / radar_frequency_hz,
        look_side="right",
        heading_deg=heading_deg,
        n_lines=int(mpp["num_output_lines"]),
        n_pixels=int(mpp["num_samples_per_line"]),
        geolocation=grid,
        source=where,
        metadata=metadata,
    )


# --- ASCII headers ------------------------------------------------------------------------
def _parse_value(raw: str) -> tuple[str | int | float, str | None]:
    """A header value and its unit: quoted -> str, ``+0042<m>`` -> (42, "m"), else as is."""
    raw = raw.strip()
    if raw.startswith('"'):
        return raw.strip('"').strip(), None
    unit = None
    match = _VALUE_WITH_UNIT.match(raw)
    if match:
        raw, unit = match["value"], match["unit"]
    for kind in (int, float):
        try:
            return kind(raw), unit
        except ValueError:
            pass
    return raw, unit


def _parse_header(block: bytes, where: str, what: str, units: dict[str, str]) -> dict:
    """``KEY=value`` lines of an MPH, SPH or DSD block; blank (spare) lines are skipped."""
    try:
        text = block.decode("ascii")
    except UnicodeDecodeError as err:
        raise ProductError(f"{where}: {what} is not ASCII text (byte {err.start})") from None
    values: dict = {}
    for line in text.split("\n"):
        if not line.strip():
            continue
        key, sep, raw = line.partition("=")
        if not sep:
            raise ProductError(f"{where}: {what}: expected KEY=value lines, got {line[:40]!r}")
        value, unit = _parse_value(raw)
        values[key.strip()] = value
        if unit is not None:
            units[key.strip()] = unit
    return values


def _header_int(header: dict, key: str, where: str, what: str) -> int:
    value = header.get(key)
    if not isinstance(value, int) or value < 0:
        raise ProductError(f"{where}: {what}: expected an integer {key}, got {value!r}")
    return value


def _parse_dsds(block: bytes, num_dsd: int, dsd_size: int, where: str) -> dict[str, dict]:
    """Data set descriptors by ``DS_NAME`` (the first of duplicate names is kept)."""
    dsds: dict[str, dict] = {}
    for k in range(num_dsd):
        chunk = block[k * dsd_size:(k + 1) * dsd_size]
        if not chunk.startswith(b"DS_NAME="):
            raise ProductError(f"{where}: DSD {k + 1} of {num_dsd}: expected it to start "
                               f"with 'DS_NAME=', got {chunk[:20]!r}")
        dsd = _parse_header(chunk, where, f"DSD {k + 1}", {})
        dsds.setdefault(str(dsd["DS_NAME"]), dsd)
    return dsds


def _sensor(product: str, where: str) -> str:
    """Sensor name from the MPH ``PRODUCT`` (``ASA_…N1``, ``SAR_…E1``/``…E2``)."""
    if product.startswith("ASA_"):
        return "ENVISAT-ASAR"
    if product.startswith("SAR_"):
        suffix = product.rsplit(".", 1)[-1].upper()
        if suffix in ("E1", "E2"):
            return f"ERS-{suffix[1]}"
        return "ERS"
    raise ProductError(f"{where}: not an ENVISAT ASAR or ERS SAR product (expected PRODUCT "
                       f"to start with 'ASA_' or 'SAR_', got {product[:20]!r})")


# --- binary data sets ---------------------------------------------------------------------
def _read_dataset(f: BinaryIO, file_size: int, dsds: dict, name: str, layout: np.dtype,
                  where: str) -> np.ndarray:
    """All records of an annotation data set, parsed with ``layout``."""
    dsd = dsds.get(name)
    if dsd is None:
        raise ProductError(f"{where}: no '{name}' data set descriptor in the SPH "
                           f"(an ENVISAT/ERS Level-1 SAR product has one)")
    offset, num, size = (dsd.get(key) for key in ("DS_OFFSET", "NUM_DSR", "DSR_SIZE"))
    if not all(isinstance(v, int) for v in (offset, num, size)) or num < 1 or offset < 1:
        raise ProductError(f"{where}: the '{name}' data set is empty or not in the file "
                           f"(DS_OFFSET={offset!r}, NUM_DSR={num!r})")
    if size < layout.itemsize:
        raise ProductError(f"{where}: '{name}': expected records of at least {layout.itemsize} "
                           f"bytes, DSR_SIZE is {size}")
    end = offset + num * size
    if file_size < end:
        raise ProductError(f"{where}: truncated '{name}' (expected {num} records of {size} "
                           f"bytes at offset {offset}, the file ends at byte {file_size})")
    f.seek(offset)
    data = f.read(num * size)
    record = np.dtype({"names": layout.names,
                       "formats": [layout.fields[n][0] for n in layout.names],
                       "offsets": [layout.fields[n][1] for n in layout.names],
                       "itemsize": size})
    return np.frombuffer(data, dtype=record, count=num)


def _mjd_to_datetime(mjd: np.ndarray) -> np.ndarray:
    """``datetime64[ns]`` (UTC) of MJD2000 (days, seconds, microseconds) records."""
    ns = (mjd["days"].astype(np.int64) * 86_400 + mjd["seconds"].astype(np.int64)) * 10**9 \
        + mjd["microseconds"].astype(np.int64) * 1_000
    return MJD2000_EPOCH + ns.astype("timedelta64[ns]")


def _record_to_dict(record: np.void, exclude: tuple[str, ...] = ()) -> dict:
    """Plain Python values of a parsed record (times as datetime64, text as str)."""
    out = {}
    for name in record.dtype.names:
        if name in exclude:
            continue
        value = record[name]
        if record.dtype.fields[name][0] == _MJD:
            out[name] = _mjd_to_datetime(value)
        elif isinstance(value, bytes):
            out[name] = value.decode("ascii", "replace").strip()
        elif np.ndim(value):
            out[name] = np.asarray(value).astype(np.float64).tolist()
        else:
            out[name] = value.item()
    return out


def _header_velocities(sensor: str) -> str:
    """How a product's header state vectors are interpolated (pcassoc.sar.orbit).

    ENVISAT ASAR: the velocities on their own.  Against the header's own geolocation grid
    (the pyroSAR test product, 5 vectors 4.6 s apart) the tie points' zero-Doppler
    offsets are −12…+4 µs so, against −22…+34 µs with velocities tied to the positions
    (whose 1 cm rounding the Hermite polynomial turns into mm/s of velocity).  ERS (5
    vectors 4.3 s apart, float32 range times, the processor's own orbit between vectors):
    the cubic Hermite fits its grids best."""
    return "hermite" if sensor.startswith("ERS") else "separate"


def _orbit(vectors: np.ndarray, reference_time: np.datetime64, where: str,
           velocities: str = "hermite") -> Orbit:
    """The annotated state vectors (positions 1e-2 m, velocities 1e-5 m/s) as an Orbit."""
    times = _mjd_to_datetime(vectors["state_vect_time"])
    time_s = (times - reference_time).astype(np.int64) * 1e-9
    position = np.column_stack([vectors[k] for k in ("x_pos", "y_pos", "z_pos")]) * 1e-2
    velocity = np.column_stack([vectors[k] for k in ("x_vel", "y_vel", "z_vel")]) * 1e-5
    return Orbit(reference_time, time_s, position.astype(np.float64),
                 velocity.astype(np.float64), source=f"{where}: {MPP_ADS}",
                 velocities=velocities)


def _geolocation_grid(records: np.ndarray, height_m: float) -> GeolocationGrid:
    """Tie points of the first and last line of every granule, in line order."""
    times, lines, ties = [], [], []
    for which, line in (("first", records["line_num"].astype(np.int64) - 1),
                        ("last", records["line_num"].astype(np.int64)
                         + records["num_lines"].astype(np.int64) - 2)):
        times.append(_mjd_to_datetime(records[f"{which}_zero_doppler_time"]))
        lines.append(line)
        ties.append(records[f"{which}_line_tie_points"])
    # interleave: record k's first line, then its last line
    time = np.column_stack(times).ravel()
    line = np.column_stack(lines).ravel()
    tie = np.column_stack(ties).ravel()
    _, keep = np.unique(line, return_index=True)  # a last line repeated as the next first
    keep = np.sort(keep)
    time, line, tie = time[keep], line[keep], tie[keep]
    n = N_TIE_POINTS
    tau_s = tie["slant_range_times"].astype(np.float64).ravel() * 1e-9
    return GeolocationGrid(
        azimuth_time=np.repeat(time, n),
        slant_range=0.5 * SPEED_OF_LIGHT_M_S * tau_s,
        lat=tie["lats"].astype(np.float64).ravel() * 1e-6,
        lon=tie["longs"].astype(np.float64).ravel() * 1e-6,
        height=np.full(len(time) * n, height_m),
        line=np.repeat(line, n).astype(np.float64),
        pixel=tie["samp_numbers"].astype(np.float64).ravel() - 1.0,
    )


def _near_range_time_s(record: np.void, range_sampling_rate_hz: float, where: str) -> float:
    """Two-way slant range time of pixel 0 from the first grid line's first tie point."""
    ties = record["first_line_tie_points"]
    sample = int(ties["samp_numbers"][0])
    tau = float(ties["slant_range_times"][0]) * 1e-9 - (sample - 1) / range_sampling_rate_hz
    if not (np.isfinite(tau) and tau > 0):
        raise ProductError(f"{where}: {GEOLOCATION_ADS}: expected a slant range time > 0 at "
                           f"the first tie point, got {tau!r} s")
    return tau


def _heading_deg(orbit: Orbit, time_s: float, lat_deg: np.ndarray, lon_deg: np.ndarray) -> float:
    """Direction of the Earth-fixed velocity at ``time_s`` in the scene centre's horizontal.

    The scene centre is the mean (in ECEF) of the tie points; degrees clockwise from
    north in (-180, 180], the convention of the ``sub_sat_track`` annotation.
    """
    centre = geodetic_to_ecef(lon_deg, lat_deg, np.zeros_like(lat_deg)).mean(axis=0)
    lon_c, lat_c, _ = ecef_to_geodetic(centre)
    lat, lon = np.radians(lat_c[0]), np.radians(lon_c[0])
    north = np.array([-np.sin(lat) * np.cos(lon), -np.sin(lat) * np.sin(lon), np.cos(lat)])
    east = np.array([-np.sin(lon), np.cos(lon), 0.0])
    _, velocity = orbit.interpolate(np.array([time_s]))
    heading = float(np.degrees(np.arctan2(velocity[0] @ east, velocity[0] @ north)))
    return 180.0 if heading == -180.0 else heading
