"""Sentinel-1 state vectors: from an annotation's ``orbitList`` or from an orbit file
(``S1?_OPER_AUX_POEORB/RESORB_….EOF``), and an orbit file trimmed to an acquisition.

An orbit file's ``Data_Block/List_of_OSVs/OSV`` state vectors take their times from the
``UTC=`` element; the header's ``Ref_Frame`` must be ``EARTH_FIXED``.  An orbit's
``reference_time`` is the time of the first state vector kept.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from ...errors import ProductError
from ..orbit import Orbit
from .sentinel1_xml import XmlNode, parse_xml, read_bytes, seconds_since

__all__ = ["EOF_MARGIN_VECTORS", "orbit_from_annotation", "read_eof", "read_eof_orbit",
           "trim_orbit"]

# The Sentinel-1 reader's logger: its messages are filtered and shown under that one name.
log = logging.getLogger("pcassoc.sar.products.sentinel1")

#: State vectors of an orbit file kept beyond each end of the acquisition.
EOF_MARGIN_VECTORS = 10


def read_eof(path: str | Path) -> tuple[Orbit, str | None]:
    """The orbit of an EOF file and its ``Mission`` (e.g. "Sentinel-1A"), if stated."""
    path = Path(path)
    source = str(path)
    doc = parse_xml(
        read_bytes(path), source, "Earth_Explorer_File", "a Sentinel-1 orbit file (.EOF)"
    )
    header = doc.child("Earth_Explorer_Header")
    frame = header.text("Variable_Header/Ref_Frame")
    if frame != "EARTH_FIXED":
        raise header.error(
            "Variable_Header/Ref_Frame",
            f"expected EARTH_FIXED (ECEF) state vectors, got {frame!r}",
        )
    if header.has("Variable_Header/Time_Reference"):
        # The UTC= element is read whatever the header's time reference; just report it.
        log.debug("%s: Time_Reference %s", source, header.text("Variable_Header/Time_Reference"))
    mission = (
        header.text("Fixed_Header/Mission") if header.has("Fixed_Header/Mission") else None
    )

    osv_list = doc.child("Data_Block/List_of_OSVs")
    osvs = osv_list.children("OSV")
    if not osvs:
        raise osv_list.error("OSV", "no state vectors")
    count = osv_list.elem.get("count")
    if count is not None and count.strip().isdigit() and int(count) != len(osvs):
        raise ProductError(
            f"{source}: Data_Block/List_of_OSVs: count=\"{count}\" but {len(osvs)} <OSV> "
            "elements (a truncated file?)"
        )
    times = np.array([osv.time("UTC", prefix="UTC=") for osv in osvs], dtype="datetime64[ns]")
    position = np.array([[osv.float(k) for k in ("X", "Y", "Z")] for osv in osvs])
    velocity = np.array([[osv.float(k) for k in ("VX", "VY", "VZ")] for osv in osvs])
    orbit = Orbit(
        reference_time=times[0],
        time_s=seconds_since(times, times[0]),
        position_m=position,
        velocity_m_s=velocity,
        source=source,
    )
    return orbit, mission


def read_eof_orbit(path: str | Path) -> Orbit:
    """Read the state vectors of a Sentinel-1 orbit file (``.EOF``, POEORB or RESORB).

    Parameters
    ----------
    path : str or Path
        An ``Earth_Explorer_File`` XML whose header ``Ref_Frame`` is ``EARTH_FIXED``.

    Returns
    -------
    Orbit
        All K state vectors: ``reference_time`` is the first ``UTC=`` time,
        ``position_m`` (K, 3) and ``velocity_m_s`` (K, 3) ECEF (EPSG:4978), m and m/s.

    Raises
    ------
    ProductError
        Missing file, not XML, another root element, a frame other than EARTH_FIXED, a
        missing or unparsable element (named with its path), a wrong OSV count.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> osv = ('<OSV><UTC>UTC=2023-08-23T12:31:{s}.035127</UTC><X>{x}</X><Y>7016372.5</Y>'
    ...        '<Z>0</Z><VX>1574.3</VX><VY>-174.1</VY><VZ>7430.1</VZ></OSV>')
    >>> eof = ('<Earth_Explorer_File><Earth_Explorer_Header><Variable_Header>'
    ...        '<Ref_Frame>EARTH_FIXED</Ref_Frame></Variable_Header></Earth_Explorer_Header>'
    ...        '<Data_Block><List_of_OSVs count="2">' + osv.format(s=39, x=923782.3)
    ...        + osv.format(s=49, x=939471.9) + '</List_of_OSVs></Data_Block>'
    ...        '</Earth_Explorer_File>')
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = pathlib.Path(folder) / "orbit.EOF"
    ...     _ = path.write_text(eof)
    ...     orbit = read_eof_orbit(path)
    >>> orbit.reference_time, orbit.time_s.tolist()
    (np.datetime64('2023-08-23T12:31:39.035127000'), [0.0, 10.0])
    """
    return read_eof(path)[0]


def trim_orbit(orbit: Orbit, start: np.datetime64, stop: np.datetime64,
               margin: int = EOF_MARGIN_VECTORS) -> Orbit:
    """The state vectors covering ``start`` … ``stop`` plus ``margin`` on each side."""
    t0, t1 = orbit.seconds(start), orbit.seconds(stop)
    if t0 < orbit.start_s or t1 > orbit.stop_s:
        raise ProductError(
            f"{orbit.source}: state vectors {orbit.datetimes(orbit.start_s)} … "
            f"{orbit.datetimes(orbit.stop_s)} do not cover the acquisition {start} … {stop}"
        )
    first = max(int(np.searchsorted(orbit.time_s, t0, side="right")) - 1 - margin, 0)
    last = min(int(np.searchsorted(orbit.time_s, t1, side="left")) + margin, len(orbit.time_s) - 1)
    times = orbit.datetimes(orbit.time_s[first:last + 1])
    return Orbit(
        reference_time=times[0],
        time_s=seconds_since(times, times[0]),
        position_m=orbit.position_m[first:last + 1].copy(),
        velocity_m_s=orbit.velocity_m_s[first:last + 1].copy(),
        source=orbit.source,
    )


def orbit_from_annotation(doc: XmlNode) -> Orbit:
    """The K state vectors of an annotation's ``generalAnnotation/orbitList``: ECEF
    (EPSG:4978, "Earth Fixed") ``position_m`` and ``velocity_m_s`` (K, 3), m and m/s,
    ``reference_time`` the first vector's time."""
    orbit_list = doc.child("generalAnnotation/orbitList")
    vectors = orbit_list.children("orbit")
    if not vectors:
        raise orbit_list.error("orbit", "no state vectors")
    for vector in vectors:
        if vector.has("frame") and vector.text("frame") != "Earth Fixed":
            raise vector.error("frame", f"expected 'Earth Fixed', got {vector.text('frame')!r}")
    times = np.array([v.time("time") for v in vectors], dtype="datetime64[ns]")
    position = np.array([[v.float(f"position/{k}") for k in "xyz"] for v in vectors])
    velocity = np.array([[v.float(f"velocity/{k}") for k in "xyz"] for v in vectors])
    return Orbit(
        reference_time=times[0],
        time_s=seconds_since(times, times[0]),
        position_m=position,
        velocity_m_s=velocity,
        source=doc.source,
        velocities=_annotated_velocities(doc),
    )


def _annotated_velocities(doc: XmlNode) -> str:
    """How the annotation's velocities are interpolated (pcassoc.sar.orbit): on their own
    for a product processed with the downlink orbit (``orbitSource`` Downlink: its
    velocities are not its positions' derivative, and the processor used them), tied to
    the positions otherwise (Auxiliary: restituted or precise orbits, consistent)."""
    key = "imageAnnotation/processingInformation/orbitSource"
    source = doc.text(key).strip() if doc.has(key) else ""
    return "separate" if source.lower() == "downlink" else "hermite"
