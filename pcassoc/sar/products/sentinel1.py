"""Sentinel-1 SLC products: the annotation XML (from a file, a SAFE folder or its .zip)
and Sentinel-1 orbit files (``.EOF``).

What is read
------------
- **annotation** (``annotation/s1?-<swath>-slc-<pol>-….xml``): orbit state vectors
  (``generalAnnotation/orbitList``, ECEF, "Earth Fixed"), timing
  (``imageAnnotation/imageInformation``: first line time, azimuth time interval,
  two-way slant range time of pixel 0, image size), sensor
  (``generalAnnotation/productInformation``: range sampling rate, radar frequency,
  platform heading, pass), the burst table (``swathTiming``), the geolocation grid
  (``geolocationGrid``) and what the Sentinel-1 bistatic correction needs
  (:mod:`pcassoc.sar.corrections.timing`): the raw data's ``rank`` and ``pri``
  (``downlinkInformation``), ``bistaticDelayCorrectionApplied`` and the mid-swath range
  time of the IPF's reference swath (IW2 for IW, EW3 for EW, the swath itself for SM/WV),
  taken for IW1/IW3 (EW1/2/4/5) from the reference swath's annotation of the same datatake
  in the same SAFE folder, zip or folder; the Doppler of the targets
  (:func:`_doppler_history`: ``dcEstimateList``, ``azimuthFmRateList``,
  ``azimuthSteeringRate``, ``txPulseRampRate``) as ``metadata["doppler"]``.
- **orbit file** (``S1?_OPER_AUX_POEORB/RESORB_….EOF``): ``Data_Block/List_of_OSVs/OSV``
  state vectors, times from the ``UTC=`` element; the header's ``Ref_Frame`` must be
  ``EARTH_FIXED``.

Every missing element, unparsable value, missing file, non-XML file or XML of another
kind raises one :class:`~pcassoc.errors.ProductError` (an ``InputError``/``ValueError``)
naming the file and the element path.

Gotchas
-------
- IW/EW SLC images are a stack of bursts that overlap in time: ``first_line_time`` is
  ``productFirstLineUtcTime`` (the first line of the first burst); burst ``k`` starts at
  line ``k · linesPerBurst`` at its own annotated time
  (``metadata["bursts"]["azimuth_time"][k]``), which :meth:`SarProduct.line_to_time`
  and the positioning chain use burst by burst (``t0 + line · Δt`` holds in the first
  burst only); lines where ``first_valid_sample`` is ``-1`` hold no valid data.  The geolocation grid carries its own azimuth times and is
  unaffected.
- Annotation times are UTC with microsecond digits; they are parsed exactly into
  ``datetime64[ns]`` (never through float seconds).
- Slant range times are two-way; :class:`GeolocationGrid` holds one-way slant range in
  metres (``c/2 · τ``).
- Orbit ``reference_time`` is the time of the first state vector kept.
"""

from __future__ import annotations

import logging
import re
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from ...constants import SPEED_OF_LIGHT_M_S
from ...errors import ProductError
from ..corrections.doppler import DopplerBurst, DopplerHistory, nearest_in_time
from ..orbit import Orbit
from ..product import GeolocationGrid, SarProduct

__all__ = ["read_eof_orbit", "read_sentinel1"]

log = logging.getLogger(__name__)

#: State vectors of an orbit file kept beyond each end of the acquisition.
EOF_MARGIN_VECTORS = 10

_ISO_UTC = re.compile(r"^\d{4}-\d{2}-\d{2}T\d{2}:\d{2}:\d{2}(\.\d{1,9})?$")
#: s1a-iw1-slc-vv-20220104t170558-20220104t170623-041314-04e951-004.xml
_ANNOTATION_NAME = re.compile(r"^s1[a-d]-([a-z0-9]+)-[a-z0-9]+-([a-z]{2})-.*\.xml$", re.IGNORECASE)


# ----------------------------------------------------------------------- XML access

class _Node:
    """An XML element with its file and path, so that every lookup error names both."""

    __slots__ = ("elem", "source", "path")

    def __init__(self, elem: ET.Element, source: str, path: str) -> None:
        self.elem = elem
        self.source = source
        self.path = path

    def _where(self, key: str) -> str:
        return f"{self.path}/{key}" if self.path else key

    def error(self, key: str, problem: str) -> ProductError:
        return ProductError(f"{self.source}: {self._where(key)}: {problem}")

    def child(self, key: str) -> _Node:
        elem = self.elem.find(key)
        if elem is None:
            raise self.error(key, "missing element")
        return _Node(elem, self.source, self._where(key))

    def children(self, key: str) -> list[_Node]:
        return [_Node(e, self.source, self._where(key)) for e in self.elem.findall(key)]

    def has(self, key: str) -> bool:
        return self.elem.find(key) is not None

    def text(self, key: str) -> str:
        text = (self.child(key).elem.text or "").strip()
        if not text:
            raise self.error(key, "empty element")
        return text

    def float(self, key: str) -> float:
        text = self.text(key)
        try:
            return float(text)
        except ValueError:
            raise self.error(key, f"expected a number, got {text!r}") from None

    def int(self, key: str) -> int:
        text = self.text(key)
        try:
            return int(text)
        except ValueError:
            raise self.error(key, f"expected an integer, got {text!r}") from None

    def time(self, key: str, prefix: str = "") -> np.datetime64:
        text = self.text(key)
        value = text[len(prefix):] if prefix and text.startswith(prefix) else text
        if value.endswith("Z"):
            value = value[:-1]
        if not _ISO_UTC.match(value):
            raise self.error(
                key, f"expected a UTC time like {prefix}2022-01-04T17:05:58.215093, got {text!r}"
            )
        try:
            return np.datetime64(value, "ns")
        except ValueError:
            raise self.error(key, f"invalid UTC time {text!r}") from None

    def ints(self, key: str) -> np.ndarray:
        text = self.child(key).elem.text or ""
        try:
            return np.array([int(v) for v in text.split()], dtype=np.int64)
        except ValueError:
            raise self.error(key, "expected whitespace-separated integers") from None


def _strip_namespaces(root: ET.Element) -> None:
    for elem in root.iter():
        if isinstance(elem.tag, str) and elem.tag.startswith("{"):
            elem.tag = elem.tag.split("}", 1)[1]


def _parse_xml(data: bytes, source: str, root_tag: str, what: str) -> _Node:
    """Parse ``data``; ProductError unless it is XML with root element ``root_tag``."""
    try:
        root = ET.fromstring(data)
    except ET.ParseError as err:
        raise ProductError(f"{source}: not an XML file ({err}); expected {what}") from None
    _strip_namespaces(root)
    if root.tag != root_tag:
        raise ProductError(
            f"{source}: root element <{root.tag}>, expected <{root_tag}> ({what})"
        )
    return _Node(root, source, "")


def _read_bytes(path: Path) -> bytes:
    if not path.exists():
        raise ProductError(f"{path}: no such file")
    if path.is_dir():
        raise ProductError(f"{path}: is a folder, expected a file")
    try:
        return path.read_bytes()
    except OSError as err:
        raise ProductError(f"{path}: cannot be read ({err.strerror or err})") from None


def _seconds(times: np.ndarray, reference: np.datetime64) -> np.ndarray:
    return (times - reference).astype("timedelta64[ns]").astype(np.int64) * 1e-9


# ----------------------------------------------------------------------- orbit files

def _read_eof(path: str | Path) -> tuple[Orbit, str | None]:
    """The orbit of an EOF file and its ``Mission`` (e.g. "Sentinel-1A"), if stated."""
    path = Path(path)
    source = str(path)
    doc = _parse_xml(
        _read_bytes(path), source, "Earth_Explorer_File", "a Sentinel-1 orbit file (.EOF)"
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
        time_s=_seconds(times, times[0]),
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
    return _read_eof(path)[0]


def _trim_orbit(orbit: Orbit, start: np.datetime64, stop: np.datetime64,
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
        time_s=_seconds(times, times[0]),
        position_m=orbit.position_m[first:last + 1].copy(),
        velocity_m_s=orbit.velocity_m_s[first:last + 1].copy(),
        source=orbit.source,
    )


# ----------------------------------------------------------------------- finding the annotation

def _annotation_key(name: str) -> tuple[str, str] | None:
    """(swath, polarisation) in lower case from an annotation file name, else None."""
    match = _ANNOTATION_NAME.match(name)
    return (match.group(1).lower(), match.group(2).lower()) if match else None


def _choose(candidates: Sequence[str], container: str, swath: str | None,
            polarisation: str | None) -> str:
    """Pick one annotation (by file name) among ``candidates``; log the choice."""
    named = sorted((name for name in candidates if _annotation_key(Path(name).name)),
                   key=lambda name: Path(name).name)
    if not named:
        raise ProductError(
            f"{container}: no annotation XML (annotation/s1?-<swath>-<type>-<pol>-….xml) found"
        )
    keys = {name: _annotation_key(Path(name).name) for name in named}
    matching = [
        name for name in named
        if (swath is None or keys[name][0] == swath.lower())
        and (polarisation is None or keys[name][1] == polarisation.lower())
    ]
    available = ", ".join(f"{s.upper()}/{p.upper()}" for s, p in dict.fromkeys(keys.values()))
    if not matching:
        raise ProductError(
            f"{container}: no annotation for swath={swath!r} polarisation={polarisation!r}; "
            f"available swath/polarisation: {available}"
        )
    if len(matching) > 1:
        log.info(
            "%s: %d annotations (%s); using %s — pass swath= and polarisation= to choose",
            container, len(matching), available, Path(matching[0]).name,
        )
    return matching[0]


def _find_annotation(path: Path, pick: Callable[[list[str], str], str | None],
                     beside: bool = False) -> tuple[bytes, str] | None:
    """Bytes and source name of the annotation ``pick(names, container)`` chooses among
    those of a SAFE folder (or its manifest) or zip; with ``beside``, a lone annotation
    file's folder counts as such a container.  None for a lone file otherwise, or when
    ``pick`` returns None."""
    if path.is_file() and path.name == "manifest.safe":
        path = path.parent
    if path.is_dir() or (beside and path.is_file() and path.suffix.lower() != ".zip"):
        folder = path / "annotation" if path.is_dir() else path.parent
        if not folder.is_dir():
            raise ProductError(f"{path}: no annotation/ folder (expected a Sentinel-1 SAFE folder)")
        name = pick([p.name for p in folder.iterdir() if p.is_file()], str(path))
        return None if name is None else (_read_bytes(folder / name), str(folder / name))
    if path.suffix.lower() == ".zip":
        if not path.exists():
            raise ProductError(f"{path}: no such file")
        try:
            with zipfile.ZipFile(path) as archive:
                members = [
                    info.filename for info in archive.infolist()
                    if not info.is_dir() and Path(info.filename).parent.name == "annotation"
                ]
                member = pick(members, str(path))
                return None if member is None else (archive.read(member), f"{path}!{member}")
        except (zipfile.BadZipFile, OSError) as err:
            raise ProductError(f"{path}: not a readable zip archive ({err})") from None
    return None


def _annotation_bytes(path: Path, swath: str | None,
                      polarisation: str | None) -> tuple[bytes, str]:
    """The annotation XML's bytes and a source name for messages."""
    found = _find_annotation(
        path, lambda names, container: _choose(names, container, swath, polarisation))
    return found if found is not None else (_read_bytes(path), str(path))


# ----------------------------------------------------------------------- the annotation

def _orbit_from_annotation(doc: _Node) -> Orbit:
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
        time_s=_seconds(times, times[0]),
        position_m=position,
        velocity_m_s=velocity,
        source=doc.source,
        velocities=_annotated_velocities(doc),
    )


def _annotated_velocities(doc: _Node) -> str:
    """How the annotation's velocities are interpolated (pcassoc.sar.orbit): on their own
    for a product processed with the downlink orbit (``orbitSource`` Downlink: its
    velocities are not its positions' derivative, and the processor used them), tied to
    the positions otherwise (Auxiliary: restituted or precise orbits, consistent)."""
    key = "imageAnnotation/processingInformation/orbitSource"
    source = doc.text(key).strip() if doc.has(key) else ""
    return "separate" if source.lower() == "downlink" else "hermite"


def _geolocation_grid(doc: _Node) -> GeolocationGrid:
    grid_list = doc.child("geolocationGrid/geolocationGridPointList")
    points = grid_list.children("geolocationGridPoint")
    if not points:
        raise grid_list.error("geolocationGridPoint", "no tie points")
    columns = {key: np.array([p.float(key) for p in points])
               for key in ("slantRangeTime", "line", "pixel", "latitude", "longitude", "height")}
    return GeolocationGrid(
        azimuth_time=np.array([p.time("azimuthTime") for p in points], dtype="datetime64[ns]"),
        slant_range=0.5 * SPEED_OF_LIGHT_M_S * columns["slantRangeTime"],
        lat=columns["latitude"],
        lon=columns["longitude"],
        height=columns["height"],
        line=columns["line"],
        pixel=columns["pixel"],
    )


def _bursts(doc: _Node) -> dict | None:
    """The burst table of an IW/EW SLC as columns; None when there are no bursts."""
    if not doc.has("swathTiming"):
        return None
    timing = doc.child("swathTiming")
    bursts = timing.children("burstList/burst")
    if not bursts:
        return None
    lines = timing.int("linesPerBurst")
    table: dict = {
        "lines_per_burst": lines,
        "samples_per_burst": timing.int("samplesPerBurst"),
        "azimuth_time": np.array([b.time("azimuthTime") for b in bursts], dtype="datetime64[ns]"),
        "first_line": np.arange(len(bursts), dtype=np.int64) * lines,
    }
    for key, column in (("firstValidSample", "first_valid_sample"),
                        ("lastValidSample", "last_valid_sample")):
        rows = [b.ints(key) for b in bursts]
        for b, row in zip(bursts, rows):
            if len(row) != lines:
                raise b.error(key, f"{len(row)} values, expected linesPerBurst = {lines}")
        table[column] = np.array(rows, dtype=np.int64).reshape(len(bursts), lines)
    return table


#: The swath whose mid-swath range time the IPF's bulk bistatic correction uses, by mode
#: (Gisinger et al. 2021; the S1-ETAD ATBD); other modes (SM, WV) use the swath itself.
BISTATIC_REFERENCE_SWATH = {"IW": "IW2", "EW": "EW3"}


def _raw_timing(doc: _Node) -> dict:
    """``rank`` and ``pri`` (s) of the swath's raw data, and the IPF's
    ``bistaticDelayCorrectionApplied`` flag, as far as the annotation states them."""
    timing: dict = {}
    key = "imageAnnotation/processingInformation/bistaticDelayCorrectionApplied"
    if doc.has(key):
        flag = doc.text(key).lower()
        if flag not in ("true", "false"):
            raise doc.error(key, f"expected true or false, got {doc.text(key)!r}")
        timing["bistaticDelayCorrectionApplied"] = flag == "true"
    values = set()
    for entry in doc.children("generalAnnotation/downlinkInformationList/downlinkInformation"):
        if not entry.has("downlinkValues/rank"):
            return timing
        pri = (entry.float("downlinkValues/pri") if entry.has("downlinkValues/pri")
               else 1.0 / entry.float("prf"))
        if not pri > 0:
            raise entry.error("downlinkValues/pri", f"expected a time > 0 s, got {pri}")
        values.add((entry.int("downlinkValues/rank"), pri))
    if len(values) == 1:
        timing["rank"], timing["pri"] = values.pop()
    elif values:
        log.debug("%s: rank/PRI change along the product (%s); not exposed", doc.source,
                  sorted(values))
    return timing


def _polynomial(node: _Node, name: str) -> tuple[float, ...]:
    """An annotated polynomial: ``<name count="3">c0 c1 c2</name>`` (IPF 2.4 on), or
    ``c0``, ``c1``, ``c2`` elements (earlier IPF versions, FM rate only)."""
    if node.has(name):
        text = node.text(name)
        try:
            return tuple(float(v) for v in text.split())
        except ValueError:
            raise node.error(name, f"expected numbers, got {text!r}") from None
    return tuple(node.float(k) for k in ("c0", "c1", "c2"))


def _doppler_history(doc: _Node, bursts: dict | None, first_line_time: np.datetime64,
                     line_interval_s: float) -> DopplerHistory | None:
    """The Doppler of the product's targets (:mod:`pcassoc.sar.corrections.doppler`): per
    burst, the Doppler-centroid estimate (``dataDcPolynomial`` when ``dcMethod`` is
    "Data Analysis", else ``geometryDcPolynomial``) and the FM-rate estimate nearest its
    middle; the steering rate (deg/s annotated) and ``txPulseRampRate``.  None (logged at
    debug level) when the annotation lacks one of them."""
    dc_list = doc.children("dopplerCentroid/dcEstimateList/dcEstimate")
    fm_list = doc.children("generalAnnotation/azimuthFmRateList/azimuthFmRate")
    ramp = "generalAnnotation/downlinkInformationList/downlinkInformation/downlinkValues/" \
           "txPulseRampRate"
    if not (dc_list and fm_list and doc.has(ramp)):
        log.debug("%s: no Doppler-centroid, FM-rate or chirp-rate annotation", doc.source)
        return None
    method = "imageAnnotation/processingInformation/dcMethod"
    data = doc.has(method) and doc.text(method).strip().lower() == "data analysis"
    dc_key = "dataDcPolynomial" if data else "geometryDcPolynomial"
    dc_times = np.array([e.time("azimuthTime") for e in dc_list], dtype="datetime64[ns]")
    fm_times = np.array([e.time("azimuthTime") for e in fm_list], dtype="datetime64[ns]")
    info = doc.child("generalAnnotation/productInformation")
    steering = (np.radians(info.float("azimuthSteeringRate"))
                if info.has("azimuthSteeringRate") else 0.0)
    image = doc.child("imageAnnotation/imageInformation")
    if bursts is not None:
        half = np.timedelta64(int(round(bursts["lines_per_burst"] / 2 * line_interval_s * 1e9)),
                              "ns")
        mids = bursts["azimuth_time"] + half
    else:  # StripMap: one burst, the image
        mids = np.array([first_line_time + np.timedelta64(int(round(
            image.int("numberOfLines") / 2 * line_interval_s * 1e9)), "ns")])
    out = []
    for mid, k_dc, k_fm in zip(mids, nearest_in_time(dc_times, mids),
                               nearest_in_time(fm_times, mids)):
        dc, fm = dc_list[k_dc], fm_list[k_fm]
        out.append(DopplerBurst(mid, dc.float("t0"), _polynomial(dc, dc_key), fm.float("t0"),
                                _polynomial(fm, "azimuthFmRatePolynomial")))
    return DopplerHistory(tuple(out), float(steering), doc.float(ramp),
                          image.float("slantRangeTime"))


def _mid_swath_range_time_s(doc: _Node) -> float:
    """Two-way slant range time (s) at the middle of an SLC annotation's swath."""
    image = doc.child("imageAnnotation/imageInformation")
    rate = doc.float("generalAnnotation/productInformation/rangeSamplingRate")
    return image.float("slantRangeTime") + 0.5 * image.int("numberOfSamples") / rate


def _bistatic_reference(doc: _Node, path: Path, header: _Node) -> dict:
    """``mid_swath_range_time_s`` of the IPF's bistatic reference swath and where it came
    from (``mid_swath_reference``), read from this annotation or, for IW1/IW3 and EW1/2/4/5,
    from the reference swath's annotation of the same datatake beside it; {} (logged at
    debug level) when that is not at hand or the product is not an SLC."""
    swath, polarisation = header.text("swath").upper(), header.text("polarisation").lower()
    if not (header.has("productType") and header.text("productType") == "SLC"):
        log.debug("%s: not an SLC: no mid-swath range time for the bistatic correction",
                  doc.source)
        return {}
    mode = header.text("mode").upper() if header.has("mode") else ""
    reference = BISTATIC_REFERENCE_SWATH.get(mode, swath)
    reference_doc = doc
    if reference != swath:
        def pick(names: list[str], container: str) -> str | None:
            keyed = sorted((_annotation_key(Path(name).name) or ("", ""), name)
                           for name in names)
            found = [(pol != polarisation, name) for (sw, pol), name in keyed
                     if sw == reference.lower()]
            return min(found)[1] if found else None

        found = _find_annotation(path, pick, beside=True)
        if found is None:
            log.debug("%s: no %s annotation beside it: the mid-swath range time of the "
                      "bistatic correction is unknown", doc.source, reference)
            return {}
        reference_doc = _parse_xml(found[0], found[1], "product", "a Sentinel-1 annotation XML")
        other = reference_doc.child("adsHeader")
        same = [(header.text(k), other.text(k)) for k in ("missionId", "missionDataTakeId")
                if header.has(k) and other.has(k)]
        if other.text("swath").upper() != reference or any(a != b for a, b in same):
            log.debug("%s: %s is not the %s annotation of the same datatake; no mid-swath "
                      "range time", doc.source, found[1], reference)
            return {}
    return {"mid_swath_range_time_s": _mid_swath_range_time_s(reference_doc),
            "mid_swath_reference": f"{reference} {reference_doc.source}"}


def _sensor_name(mission: str) -> str:
    """'S1A' or 'Sentinel-1A' -> 'SENTINEL-1A'."""
    m = re.fullmatch(r"(?:S|SENTINEL-)1([A-D])", mission.strip().upper())
    return f"SENTINEL-1{m.group(1)}" if m else mission.strip().upper()


def read_sentinel1(
    path: str | Path,
    orbit_file: str | Path | None = None,
    *,
    swath: str | None = None,
    polarisation: str | None = None,
) -> SarProduct:
    """Read the geometry of a Sentinel-1 SLC from its annotation XML.

    Parameters
    ----------
    path : str or Path
        An annotation XML (``…/annotation/s1a-iw1-slc-vv-….xml``), a SAFE folder (or its
        ``manifest.safe``) or a SAFE ``.zip``.  A folder or zip may hold several
        annotations (swaths × polarisations): ``swath`` and ``polarisation`` choose one;
        without them the first in sorted file-name order is used (and logged).
    orbit_file : str or Path, optional
        A Sentinel-1 ``.EOF`` orbit file replacing the annotation's state vectors.  Only
        the vectors covering the acquisition (``productFirstLineUtcTime`` …
        ``productLastLineUtcTime``) plus :data:`EOF_MARGIN_VECTORS` on each side are
        kept; the file must cover the acquisition and be for the same mission.
    swath : str, optional
        E.g. ``"IW2"`` (case-insensitive).
    polarisation : str, optional
        E.g. ``"VH"`` (case-insensitive).

    Returns
    -------
    SarProduct
        ``orbit`` ECEF (EPSG:4978); ``first_line_time`` = ``productFirstLineUtcTime``;
        ``line_interval_s`` = ``azimuthTimeInterval``; ``near_range_time_s`` = two-way
        ``slantRangeTime`` of pixel 0; ``wavelength_m`` = c / ``radarFrequency``;
        ``look_side`` "right"; ``heading_deg`` = ``platformHeading``;
        ``geolocation`` the annotated tie points (one-way slant range, m).
        ``metadata`` holds ``missionId``, ``productType``, ``mode``, ``swath``,
        ``polarisation``, ``pass``, ``absoluteOrbitNumber``, ``startTime``, ``stopTime``,
        ``productLastLineUtcTime``, ``rangePixelSpacing``, ``azimuthPixelSpacing``,
        ``incidenceAngleMidSwath``, ``azimuthSteeringRate`` (as annotated, where present),
        ``orbit_source`` (``"annotation"`` or the EOF path), for IW/EW SLCs
        ``bursts``: a dict of ``lines_per_burst``, ``samples_per_burst`` and columns
        (B,) ``azimuth_time`` (datetime64[ns]), (B,) ``first_line``, (B, L)
        ``first_valid_sample`` and ``last_valid_sample`` (-1 = invalid line), and, where
        the annotation states them, ``rank`` (int), ``pri`` (raw-data PRI, s),
        ``bistaticDelayCorrectionApplied`` (bool), ``mid_swath_range_time_s`` (two-way
        slant range time at the middle of the IPF's bistatic reference swath, s: its
        ``slantRangeTime`` + ``numberOfSamples`` / 2 / ``rangeSamplingRate``) and
        ``mid_swath_reference`` (that swath and its annotation file).  An IW1/IW3 (EW
        non-middle) annotation read alone, without the IW2 (EW3) one beside it, has no
        ``mid_swath_range_time_s`` (logged at debug level).

    Raises
    ------
    ProductError
        A missing file, not XML, XML of another kind, a missing or unparsable element
        (named with its path), no matching annotation in a SAFE, or an orbit file that
        does not cover the acquisition.

    Notes
    -----
    For TOPS (IW/EW) SLCs, lines map to time burst by burst; see the module's Gotchas.

    Examples
    --------
    >>> product = read_sentinel1("S1A_IW_SLC__1SDV_….SAFE", swath="IW1",
    ...                          polarisation="VV")  # doctest: +SKIP
    >>> product.sensor, len(product.geolocation)  # doctest: +SKIP
    ('SENTINEL-1A', 210)
    """
    path = Path(path)
    data, source = _annotation_bytes(path, swath, polarisation)
    doc = _parse_xml(data, source, "product", "a Sentinel-1 annotation XML")

    header = doc.child("adsHeader")
    mission = header.text("missionId")
    file_swath, file_pol = header.text("swath"), header.text("polarisation")
    if swath is not None and file_swath.upper() != swath.upper():
        raise header.error("swath", f"is {file_swath!r}, but swath={swath!r} was asked for")
    if polarisation is not None and file_pol.upper() != polarisation.upper():
        raise header.error(
            "polarisation", f"is {file_pol!r}, but polarisation={polarisation!r} was asked for"
        )

    info = doc.child("generalAnnotation/productInformation")
    image = doc.child("imageAnnotation/imageInformation")
    first_line_time = image.time("productFirstLineUtcTime")
    last_line_time = image.time("productLastLineUtcTime")
    radar_frequency_hz = info.float("radarFrequency")
    if not radar_frequency_hz > 0:
        raise info.error("radarFrequency", f"expected a frequency > 0 Hz, got {radar_frequency_hz}")

    orbit = _orbit_from_annotation(doc)
    orbit_source = "annotation"
    if orbit_file is not None:
        eof_orbit, eof_mission = _read_eof(orbit_file)
        if eof_mission is not None and _sensor_name(eof_mission) != _sensor_name(mission):
            raise ProductError(
                f"{orbit_file}: orbit file for {eof_mission}, but {source} is {mission}"
            )
        orbit = _trim_orbit(eof_orbit, first_line_time, last_line_time)
        orbit_source = str(orbit_file)
        log.info("%s: orbit from %s (%d state vectors)", source, orbit_file, len(orbit.time_s))

    metadata: dict = {"orbit_source": orbit_source, "orbit_velocities": orbit.velocities,
                      "productLastLineUtcTime": last_line_time}
    for node, key in ((header, "missionId"), (header, "productType"), (header, "mode"),
                      (header, "swath"), (header, "polarisation"), (info, "pass"),
                      (header, "startTime"), (header, "stopTime")):
        if node.has(key):
            metadata[key] = node.text(key)
    if header.has("absoluteOrbitNumber"):
        metadata["absoluteOrbitNumber"] = header.int("absoluteOrbitNumber")
    for node, key in ((image, "rangePixelSpacing"), (image, "azimuthPixelSpacing"),
                      (image, "incidenceAngleMidSwath"), (info, "azimuthSteeringRate")):
        if node.has(key):
            metadata[key] = node.float(key)
    bursts = _bursts(doc)
    if bursts is not None:
        metadata["bursts"] = bursts
    metadata.update(_raw_timing(doc))
    metadata.update(_bistatic_reference(doc, path, header))
    doppler = _doppler_history(doc, bursts, first_line_time, image.float("azimuthTimeInterval"))
    if doppler is not None:
        metadata["doppler"] = doppler

    return SarProduct(
        sensor=_sensor_name(mission),
        orbit=orbit,
        first_line_time=first_line_time,
        line_interval_s=image.float("azimuthTimeInterval"),
        near_range_time_s=image.float("slantRangeTime"),
        range_sampling_rate_hz=info.float("rangeSamplingRate"),
        wavelength_m=SPEED_OF_LIGHT_M_S / radar_frequency_hz,
        look_side="right",
        heading_deg=info.float("platformHeading"),
        n_lines=image.int("numberOfLines"),
        n_pixels=image.int("numberOfSamples"),
        geolocation=_geolocation_grid(doc),
        source=source,
        metadata=metadata,
    )
