"""What the Sentinel-1 bistatic correction (:mod:`pcassoc.sar.corrections.timing`) needs
from an annotation: the raw data's ``rank`` and ``pri`` (``downlinkInformation``),
``bistaticDelayCorrectionApplied``, and the mid-swath range time of the IPF's reference
swath (IW2 for IW, EW3 for EW, the swath itself for SM/WV), taken for IW1/IW3 (EW1/2/4/5)
from the reference swath's annotation of the same datatake in the same SAFE folder, zip or
folder.
"""

from __future__ import annotations

import logging
from pathlib import Path

from .sentinel1_safe import annotation_key, find_annotation
from .sentinel1_xml import XmlNode, parse_xml

__all__ = ["BISTATIC_REFERENCE_SWATH", "bistatic_reference", "raw_timing"]

# The Sentinel-1 reader's logger: its messages are filtered and shown under that one name.
log = logging.getLogger("pcassoc.sar.products.sentinel1")

#: The swath whose mid-swath range time the IPF's bulk bistatic correction uses, by mode
#: (Gisinger et al. 2021; the S1-ETAD ATBD); other modes (SM, WV) use the swath itself.
BISTATIC_REFERENCE_SWATH = {"IW": "IW2", "EW": "EW3"}


def raw_timing(doc: XmlNode) -> dict:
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


def _mid_swath_range_time_s(doc: XmlNode) -> float:
    """Two-way slant range time (s) at the middle of an SLC annotation's swath."""
    image = doc.child("imageAnnotation/imageInformation")
    rate = doc.float("generalAnnotation/productInformation/rangeSamplingRate")
    return image.float("slantRangeTime") + 0.5 * image.int("numberOfSamples") / rate


def bistatic_reference(doc: XmlNode, path: Path, header: XmlNode) -> dict:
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
            keyed = sorted((annotation_key(Path(name).name) or ("", ""), name)
                           for name in names)
            found = [(pol != polarisation, name) for (sw, pol), name in keyed
                     if sw == reference.lower()]
            return min(found)[1] if found else None

        found = find_annotation(path, pick, beside=True)
        if found is None:
            log.debug("%s: no %s annotation beside it: the mid-swath range time of the "
                      "bistatic correction is unknown", doc.source, reference)
            return {}
        reference_doc = parse_xml(found[0], found[1], "product", "a Sentinel-1 annotation XML")
        other = reference_doc.child("adsHeader")
        same = [(header.text(k), other.text(k)) for k in ("missionId", "missionDataTakeId")
                if header.has(k) and other.has(k)]
        if other.text("swath").upper() != reference or any(a != b for a, b in same):
            log.debug("%s: %s is not the %s annotation of the same datatake; no mid-swath "
                      "range time", doc.source, found[1], reference)
            return {}
    return {"mid_swath_range_time_s": _mid_swath_range_time_s(reference_doc),
            "mid_swath_reference": f"{reference} {reference_doc.source}"}
