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
  (:func:`~pcassoc.sar.products.sentinel1_doppler.doppler_history`: ``dcEstimateList``,
  ``azimuthFmRateList``, ``azimuthSteeringRate``, ``txPulseRampRate``) as
  ``metadata["doppler"]``.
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
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ...constants import SPEED_OF_LIGHT_M_S
from ...errors import ProductError
from ..orbit import Orbit
from ..product import GeolocationGrid, SarProduct
# BISTATIC_REFERENCE_SWATH, EOF_MARGIN_VECTORS and read_eof_orbit are part of this
# module's face too: the reader's documentation and its callers name them here.
from .sentinel1_bistatic_timing import BISTATIC_REFERENCE_SWATH, bistatic_reference, raw_timing
from .sentinel1_doppler import doppler_history
from .sentinel1_orbit import (
    EOF_MARGIN_VECTORS,
    orbit_from_annotation,
    read_eof,
    read_eof_orbit,
    trim_orbit,
)
from .sentinel1_safe import annotation_bytes
from .sentinel1_xml import XmlNode, parse_xml

__all__ = ["read_eof_orbit", "read_sentinel1"]

log = logging.getLogger(__name__)


# ----------------------------------------------------------------------- the annotation

class _Annotation(NamedTuple):
    """An annotation XML, its sections the reader takes values from, and its timing."""

    doc: XmlNode  # <product>
    header: XmlNode  # adsHeader
    info: XmlNode  # generalAnnotation/productInformation
    image: XmlNode  # imageAnnotation/imageInformation
    mission: str  # adsHeader/missionId, e.g. "S1A"
    first_line_time: np.datetime64  # productFirstLineUtcTime, UTC, datetime64[ns]
    last_line_time: np.datetime64  # productLastLineUtcTime, UTC, datetime64[ns]
    radar_frequency_hz: float  # radarFrequency, > 0


def _read_annotation(path: Path, swath: str | None, polarisation: str | None) -> _Annotation:
    """The annotation chosen by ``swath`` and ``polarisation`` at ``path`` (a file, SAFE
    folder, manifest or zip), checked against them, with its acquisition timing."""
    data, source = annotation_bytes(path, swath, polarisation)
    doc = parse_xml(data, source, "product", "a Sentinel-1 annotation XML")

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
    return _Annotation(doc, header, info, image, mission, first_line_time, last_line_time,
                       radar_frequency_hz)


def _product_orbit(annotation: _Annotation, orbit_file: str | Path | None
                   ) -> tuple[Orbit, str]:
    """The product's orbit (ECEF, EPSG:4978) and where it came from: the annotation's
    state vectors (``"annotation"``), or those of ``orbit_file`` (its path) covering the
    acquisition plus :data:`EOF_MARGIN_VECTORS` on each side."""
    orbit = orbit_from_annotation(annotation.doc)
    if orbit_file is None:
        return orbit, "annotation"
    source, mission = annotation.doc.source, annotation.mission
    eof_orbit, eof_mission = read_eof(orbit_file)
    if eof_mission is not None and _sensor_name(eof_mission) != _sensor_name(mission):
        raise ProductError(
            f"{orbit_file}: orbit file for {eof_mission}, but {source} is {mission}"
        )
    orbit = trim_orbit(eof_orbit, annotation.first_line_time, annotation.last_line_time)
    log.info("%s: orbit from %s (%d state vectors)", source, orbit_file, len(orbit.time_s))
    return orbit, str(orbit_file)


def _metadata(annotation: _Annotation, path: Path, orbit: Orbit, orbit_source: str) -> dict:
    """``SarProduct.metadata`` of the annotation (the keys :func:`read_sentinel1` lists):
    header values, the burst table, the raw-data timing and bistatic reference, and the
    targets' Doppler."""
    doc, header, info, image = annotation.doc, annotation.header, annotation.info, annotation.image
    metadata: dict = {"orbit_source": orbit_source, "orbit_velocities": orbit.velocities,
                      "productLastLineUtcTime": annotation.last_line_time}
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
    metadata.update(raw_timing(doc))
    metadata.update(bistatic_reference(doc, path, header))
    doppler = doppler_history(doc, bursts, annotation.first_line_time,
                              image.float("azimuthTimeInterval"))
    if doppler is not None:
        metadata["doppler"] = doppler
    return metadata


def _geolocation_grid(doc: XmlNode) -> GeolocationGrid:
    """The G annotated tie points (``geolocationGrid``) as (G,) columns: UTC azimuth
    times, one-way slant range (c/2 · the two-way ``slantRangeTime``, m), WGS84 latitude
    and longitude (degrees), ellipsoidal height (m), line and pixel."""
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


def _bursts(doc: XmlNode) -> dict | None:
    """The burst table of an IW/EW SLC as columns (B bursts of L lines: (B,)
    ``azimuth_time`` datetime64[ns] UTC and ``first_line``, (B, L) valid-sample bounds);
    None when there are no bursts."""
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
    annotation = _read_annotation(path, swath, polarisation)
    orbit, orbit_source = _product_orbit(annotation, orbit_file)
    metadata = _metadata(annotation, path, orbit, orbit_source)
    info, image = annotation.info, annotation.image
    return SarProduct(
        sensor=_sensor_name(annotation.mission),
        orbit=orbit,
        first_line_time=annotation.first_line_time,
        line_interval_s=image.float("azimuthTimeInterval"),
        near_range_time_s=image.float("slantRangeTime"),
        range_sampling_rate_hz=info.float("rangeSamplingRate"),
        wavelength_m=SPEED_OF_LIGHT_M_S / annotation.radar_frequency_hz,
        look_side="right",
        heading_deg=info.float("platformHeading"),
        n_lines=image.int("numberOfLines"),
        n_pixels=image.int("numberOfSamples"),
        geolocation=_geolocation_grid(annotation.doc),
        source=annotation.doc.source,
        metadata=metadata,
    )
