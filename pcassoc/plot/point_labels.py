"""The text labels a :class:`~pcassoc.plot.scene.Scene` gives its points and facets: the
surface kind of a facet (``roof``, ``facade``, ``ground``, ``other``) and, for LiDAR
points that are no facet member, the name of their ASPRS LAS class."""

from __future__ import annotations

import numpy as np

from ..constants import Surface

__all__ = ["LAS_CLASS_NAMES", "SURFACE_LABELS", "class_names"]

#: Names of the ASPRS LAS 1.4 standard classes (R15 table 17); other codes are "class N".
LAS_CLASS_NAMES = {
    0: "never classified", 1: "unclassified", 2: "ground", 3: "low vegetation",
    4: "medium vegetation", 5: "high vegetation", 6: "building", 7: "low point",
    8: "model key-point", 9: "water", 10: "rail", 11: "road surface", 12: "overlap",
    13: "wire guard", 14: "wire conductor", 15: "transmission tower",
    16: "wire-structure connector", 17: "bridge deck", 18: "high noise",
}
#: (4,) str: the label of each :class:`~pcassoc.constants.Surface` code, by code.
SURFACE_LABELS = np.array([s.label for s in Surface])


def class_names(codes: np.ndarray) -> np.ndarray:
    """(P,) str LAS class name of each (P,) class code (0 … 255)."""
    names = np.array([LAS_CLASS_NAMES.get(c, f"class {c}") for c in range(256)])
    return names[np.asarray(codes, dtype=np.intp)]
