"""DORIS result files (``.res``): the metadata format of TU Delft's DORIS / DePSI chain.

A result file is plain text in sections ``*_Start_<name>:`` … ``* End_<name>:_NORMAL``.
Two are read:

- ``readfiles``: ``key: value`` lines — first-pixel azimuth time, azimuth time interval
  (or the computed PRF), two-way range time to the first pixel (ms), range sampling rate
  (MHz), wavelength, image size, sensor names;
- ``precise_orbits`` (or, without it, ``leader_datapoints``): ``NUMBER_OF_DATAPOINTS: K``
  then K lines ``t(s) X(m) Y(m) Z(m)``, ``t`` in seconds of the UTC day of the first
  pixel, positions ECEF.

Gotchas
-------
- DORIS lines and pixels count from 1; ``SarProduct`` counts from 0:
  pcassoc line = DORIS line − 1 (``First_pixel_azimuth_time`` is the time of DORIS
  line 1, i.e. pcassoc line 0).
- The orbit sections carry positions only.  Velocities are *derived*: the derivative of a
  cubic spline (:class:`scipy.interpolate.CubicSpline`, not-a-knot ends) through the
  positions; with 1 s spacing this is good to well below a mm/s inside the span, less
  accurate at the first and last points.  Where a section has 7 columns
  (``X_V(m/s)`` …), the annotated velocities are used instead.
- Times are UTC like ``2020-Mar-28 05:49:19.933511`` and are parsed exactly into
  ``datetime64[ns]``.  The orbit's ``reference_time`` is 00:00 UTC of that day, so
  ``orbit.time_s`` equals the file's ``t(s)`` column (shifted by whole days if the orbit
  crosses midnight).
- All DORIS-supported sensors here look right; ``look_side`` is "right".
"""

from __future__ import annotations

import logging
import re
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np
from scipy.interpolate import CubicSpline

from ...errors import ProductError
from ..orbit import Orbit
from ..product import SarProduct

__all__ = ["read_doris"]

log = logging.getLogger(__name__)

_START = re.compile(r"^\*_Start_(\w+?):?\s*$")
_END = re.compile(r"^\* End_(\w+?):?_NORMAL\s*$")
_TIME = re.compile(
    r"^(\d{4})-([A-Za-z]{3})-(\d{1,2})[ T](\d{1,2}):(\d{2}):(\d{2})(?:\.(\d{1,9}))?$"
)
_MONTHS = {m: i + 1 for i, m in enumerate(
    ("jan", "feb", "mar", "apr", "may", "jun", "jul", "aug", "sep", "oct", "nov", "dec"))}
_DAY_S = 86_400.0


class _Section:
    """The lines of one section, with their line numbers in the file."""

    def __init__(self, name: str, source: str, lines: list[tuple[int, str]]) -> None:
        self.name = name
        self.source = source
        self.lines = lines
        self.values: dict[str, tuple[int, str]] = {}
        for number, line in lines:
            key, sep, value = line.partition(":")
            if sep and key.strip():
                self.values.setdefault(" ".join(key.split()), (number, value.strip()))

    def error(self, key: str, problem: str, line: int | None = None) -> ProductError:
        at = f" (line {line})" if line is not None else ""
        return ProductError(f"{self.source}: {self.name}: {key!r}{at}: {problem}")

    def find(self, keys: Sequence[str], prefix: bool = False) -> tuple[str, int, str] | None:
        """The first of ``keys`` present (or, with ``prefix``, a key starting with one)."""
        for key in keys:
            if not prefix and key in self.values:
                return (key, *self.values[key])
            if prefix:
                for name, (number, value) in self.values.items():
                    if name.startswith(key):
                        return (name, number, value)
        return None

    def text(self, *keys: str, prefix: bool = False) -> tuple[str, int, str]:
        found = self.find(keys, prefix)
        if found is None:
            raise self.error(keys[0], "missing key" + (
                f" (nor {', '.join(repr(k) for k in keys[1:])})" if len(keys) > 1 else ""))
        if not found[2]:
            raise self.error(found[0], "empty value", found[1])
        return found

    def float(self, *keys: str, prefix: bool = False) -> float:
        key, number, value = self.text(*keys, prefix=prefix)
        try:
            return float(value.split()[0])
        except ValueError:
            raise self.error(key, f"expected a number, got {value!r}", number) from None

    def int(self, *keys: str) -> int:
        key, number, value = self.text(*keys)
        try:
            return int(value.split()[0])
        except ValueError:
            raise self.error(key, f"expected an integer, got {value!r}", number) from None

    def time(self, *keys: str) -> np.datetime64:
        key, number, value = self.text(*keys)
        parsed = _parse_time(value)
        if parsed is None:
            raise self.error(
                key, f"expected a UTC time like 2020-Mar-28 05:49:19.933511, got {value!r}",
                number,
            )
        return parsed


def _parse_time(text: str) -> np.datetime64 | None:
    """``2020-Mar-28 05:49:19.933511`` -> datetime64[ns], exactly; None if unparsable.

    >>> _parse_time("2020-Mar-28 05:49:19.933511")
    np.datetime64('2020-03-28T05:49:19.933511000')
    """
    match = _TIME.match(text.strip())
    if not match or match.group(2).lower() not in _MONTHS:
        return None
    year, _, day, hour, minute, second, fraction = match.groups()
    iso = (f"{year}-{_MONTHS[match.group(2).lower()]:02d}-{int(day):02d}"
           f"T{int(hour):02d}:{minute}:{second}" + (f".{fraction}" if fraction else ""))
    try:
        return np.datetime64(iso, "ns")
    except ValueError:
        return None


def _sections(path: Path) -> dict[str, _Section]:
    source = str(path)
    if not path.exists():
        raise ProductError(f"{path}: no such file")
    if path.is_dir():
        raise ProductError(f"{path}: is a folder, expected a DORIS result file (.res)")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise ProductError(
            f"{path}: not a text file; expected a DORIS result file (.res)"
        ) from None
    except OSError as err:
        raise ProductError(f"{path}: cannot be read ({err.strerror or err})") from None
    sections: dict[str, _Section] = {}
    name: str | None = None
    start = 0
    lines: list[tuple[int, str]] = []
    for number, line in enumerate(text.splitlines(), start=1):
        if (match := _START.match(line.strip())) is not None:
            if name is not None:
                raise ProductError(
                    f"{source}: section {name!r} (line {start}) has no '* End_{name}' line "
                    f"before section {match.group(1)!r} (line {number})"
                )
            name, start, lines = match.group(1), number, []
        elif (match := _END.match(line.strip())) is not None:
            if name is None or match.group(1) != name:
                raise ProductError(
                    f"{source}: line {number}: end of section {match.group(1)!r} without "
                    "its *_Start_ line"
                )
            sections.setdefault(name, _Section(name, source, lines))
            name = None
        elif name is not None and not line.lstrip().startswith("*"):
            lines.append((number, line))
    if name is not None:
        raise ProductError(f"{source}: section {name!r} (line {start}) has no '* End_{name}' line")
    return sections


def _orbit(section: _Section, day: np.datetime64, first_s: float) -> tuple[Orbit, bool]:
    """State vectors of a precise_orbits / leader_datapoints section; True if the file
    gave velocities."""
    key, number, _ = section.text("NUMBER_OF_DATAPOINTS")
    count = section.int("NUMBER_OF_DATAPOINTS")
    rows: list[list[float]] = []
    for line_number, line in section.lines:
        if line_number <= number or not line.strip():
            continue
        try:
            values = [float(v) for v in line.split()]
        except ValueError:
            raise section.error(key, f"expected 't(s) X(m) Y(m) Z(m)', got {line.strip()!r}",
                                line_number) from None
        if len(values) not in (4, 7):
            raise section.error(
                key, f"expected 4 columns (t X Y Z) or 7 (with velocities), got {len(values)}",
                line_number,
            )
        if rows and len(values) != len(rows[0]):
            raise section.error(key, "rows of different lengths", line_number)
        rows.append(values)
    if len(rows) != count:
        raise section.error(key, f"says {count} data points, the section has {len(rows)}", number)
    if count < 4:
        raise section.error(key, f"{count} data points; at least 4 are needed", number)
    table = np.array(rows)
    # Seconds of day, moved by whole days to lie within half a day of the first pixel.
    time_s = table[:, 0] - _DAY_S * np.round((table[:, 0] - first_s) / _DAY_S)
    position = table[:, 1:4]
    if table.shape[1] == 7:
        velocity = table[:, 4:7]
    else:
        if not np.all(np.diff(time_s) > 0):
            raise section.error(key, "state vector times must be strictly increasing", number)
        velocity = CubicSpline(time_s, position, axis=0).derivative()(time_s)
    orbit = Orbit(reference_time=day, time_s=time_s, position_m=position,
                  velocity_m_s=velocity, source=f"{section.source}: {section.name}")
    return orbit, table.shape[1] == 7


def _sensor(readfiles: _Section) -> str:
    """SENTINEL-1B for S1B; otherwise the mission / product name, upper case."""
    _, _, value = readfiles.text(
        "Sensor platform mission identifer",  # sic: DORIS spells it so
        "Sensor platform mission identifier",
        "Product type specifier",
        "SAR_PROCESSOR",
    )
    value = value.strip().upper()
    match = re.fullmatch(r"(?:S|SENTINEL-)1([A-D])", value)
    return f"SENTINEL-1{match.group(1)}" if match else value


def _line_interval_s(readfiles: _Section) -> float:
    """Azimuth time between lines, s: ``Azimuth_time_interval (s)``, else
    1 / ``Pulse_Repetition_Frequency (computed, Hz)``."""
    if readfiles.find(["Azimuth_time_interval (s)"]) is not None:
        return readfiles.float("Azimuth_time_interval (s)")
    prf_hz = readfiles.float("Pulse_Repetition_Frequency (computed", prefix=True)
    if not prf_hz > 0:
        raise readfiles.error("Pulse_Repetition_Frequency (computed, Hz)",
                              f"expected a PRF > 0, got {prf_hz}")
    return 1.0 / prf_hz


class _ImageOrbit(NamedTuple):
    """The orbit of an image and the section it came from."""

    orbit: Orbit  # ECEF (EPSG:4978), reference_time 00:00 UTC of the first pixel's day
    section: str  # "precise_orbits" or "leader_datapoints"
    annotated_velocity: bool  # True: the section's velocity columns; False: spline-derived


def _orbit_of_first_line(sections: dict[str, _Section], first_line_time: np.datetime64,
                         source: str) -> _ImageOrbit:
    """The orbit of the ``precise_orbits`` (preferred) or ``leader_datapoints`` section,
    its times in seconds of the UTC day of ``first_line_time`` (datetime64[ns]); it must
    cover that first line."""
    orbit_name = next((n for n in ("precise_orbits", "leader_datapoints") if n in sections), None)
    if orbit_name is None:
        raise ProductError(
            f"{source}: no orbit section ('*_Start_precise_orbits:' or "
            "'*_Start_leader_datapoints')"
        )
    day = first_line_time.astype("datetime64[D]").astype("datetime64[ns]")
    first_s = float((first_line_time - day).astype(np.int64) * 1e-9)
    orbit, annotated_velocity = _orbit(sections[orbit_name], day, first_s)
    if not orbit.start_s <= first_s <= orbit.stop_s:
        raise ProductError(
            f"{source}: {orbit_name}: state vectors {orbit.datetimes(orbit.start_s)} … "
            f"{orbit.datetimes(orbit.stop_s)} do not cover the first line {first_line_time}"
        )
    return _ImageOrbit(orbit, orbit_name, annotated_velocity)


def read_doris(path: str | Path) -> SarProduct:
    """Read the geometry of one image from a DORIS result file (``.res``).

    Parameters
    ----------
    path : str or Path
        A DORIS master/slave result file with a ``readfiles`` section and a
        ``precise_orbits`` (preferred) or ``leader_datapoints`` section.

    Returns
    -------
    SarProduct
        ``first_line_time`` = ``First_pixel_azimuth_time (UTC)`` (DORIS line 1 = pcassoc
        line 0); ``line_interval_s`` = ``Azimuth_time_interval (s)``, else
        1 / ``Pulse_Repetition_Frequency (computed, …)``; ``near_range_time_s`` =
        ``Range_time_to_first_pixel (2way) (ms)`` · 1e-3; ``range_sampling_rate_hz`` =
        ``Range_sampling_rate (computed, MHz)`` · 1e6; ``wavelength_m`` =
        ``Radar_wavelength (m)``; ``n_lines`` / ``n_pixels`` =
        ``Number_of_lines_original`` / ``Number_of_pixels_original``; ``heading_deg`` =
        ``Scene_center_heading`` where present.  ``orbit``: positions ECEF from the file,
        velocities from the derivative of a cubic spline through them
        (:class:`scipy.interpolate.CubicSpline`) unless the file has velocity columns;
        ``reference_time`` 00:00 UTC of the first pixel's day.  ``metadata`` holds
        ``readfiles`` (every key and value, as text), ``orbit_section`` (which section
        gave the orbit), ``velocity`` ("cubic spline derivative" or "annotated") and,
        where present, ``SWATH``, ``PASS``, ``polarisation``.

    Raises
    ------
    ProductError
        A missing file, a binary file, no ``readfiles`` or orbit section, a missing key
        or unparsable value (named, with its line number), a data point count that does
        not match, an orbit that does not cover the first line.

    Examples
    --------
    >>> product = read_doris("master.res")  # doctest: +SKIP
    >>> product.near_range_time_s, product.range_sampling_rate_hz  # doctest: +SKIP
    (0.005641912410057507, 64345238.126)
    """
    path = Path(path)
    source = str(path)
    sections = _sections(path)
    readfiles = sections.get("readfiles")
    if readfiles is None:
        raise ProductError(
            f"{source}: no readfiles section ('*_Start_readfiles:'); expected a DORIS "
            "result file (.res)"
        )

    first_line_time = readfiles.time("First_pixel_azimuth_time (UTC)")
    line_interval_s = _line_interval_s(readfiles)
    orbit = _orbit_of_first_line(sections, first_line_time, source)

    metadata: dict = {
        "readfiles": {key: value for key, (_, value) in readfiles.values.items()},
        "orbit_section": orbit.section,
        "velocity": "annotated" if orbit.annotated_velocity else "cubic spline derivative",
    }
    for key in ("SWATH", "PASS", "polarisation", "IMAGE_MODE"):
        if readfiles.find([key]) is not None:
            metadata[key] = readfiles.text(key)[2]

    heading_deg = None
    if readfiles.find(["Scene_center_heading"]) is not None:
        heading_deg = readfiles.float("Scene_center_heading")

    return SarProduct(
        sensor=_sensor(readfiles),
        orbit=orbit.orbit,
        first_line_time=first_line_time,
        line_interval_s=line_interval_s,
        near_range_time_s=readfiles.float("Range_time_to_first_pixel (2way) (ms)") * 1e-3,
        range_sampling_rate_hz=readfiles.float("Range_sampling_rate (computed, MHz)") * 1e6,
        wavelength_m=readfiles.float("Radar_wavelength (m)"),
        look_side="right",
        heading_deg=heading_deg,
        n_lines=readfiles.int("Number_of_lines_original"),
        n_pixels=readfiles.int("Number_of_pixels_original"),
        geolocation=None,
        source=source,
        metadata=metadata,
    )
