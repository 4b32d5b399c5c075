"""The Doppler of a Sentinel-1 product's targets from its annotation
(:mod:`pcassoc.sar.corrections.doppler`): ``dcEstimateList``, ``azimuthFmRateList``,
``azimuthSteeringRate`` and ``txPulseRampRate``.
"""

from __future__ import annotations

import logging

import numpy as np

from ..corrections.doppler import DopplerBurst, DopplerHistory, nearest_in_time
from .sentinel1_xml import XmlNode

__all__ = ["doppler_history"]

# The Sentinel-1 reader's logger: its messages are filtered and shown under that one name.
log = logging.getLogger("pcassoc.sar.products.sentinel1")


def _polynomial(node: XmlNode, name: str) -> tuple[float, ...]:
    """An annotated polynomial: ``<name count="3">c0 c1 c2</name>`` (IPF 2.4 on), or
    ``c0``, ``c1``, ``c2`` elements (earlier IPF versions, FM rate only)."""
    if node.has(name):
        text = node.text(name)
        try:
            return tuple(float(v) for v in text.split())
        except ValueError:
            raise node.error(name, f"expected numbers, got {text!r}") from None
    return tuple(node.float(k) for k in ("c0", "c1", "c2"))


def doppler_history(doc: XmlNode, bursts: dict | None, first_line_time: np.datetime64,
                    line_interval_s: float) -> DopplerHistory | None:
    """The Doppler of the product's targets (:mod:`pcassoc.sar.corrections.doppler`): per
    burst, the Doppler-centroid estimate (``dataDcPolynomial`` when ``dcMethod`` is
    "Data Analysis", else ``geometryDcPolynomial``) and the FM-rate estimate nearest its
    middle; the steering rate (deg/s annotated) and ``txPulseRampRate``.  None (logged at
    debug level) when the annotation lacks one of them.

    ``bursts`` is the burst table of an IW/EW SLC (``lines_per_burst`` and (B,)
    ``azimuth_time``, datetime64[ns] UTC) or None (StripMap: the image is one burst,
    starting at ``first_line_time``); ``line_interval_s`` is the azimuth time interval, s.
    """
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
