"""Short human-readable summaries of results (used by the CLI and pipelines)."""

from __future__ import annotations

import numpy as np

from .constants import Surface
from .types import Facets

__all__ = ["facets_summary"]


def facets_summary(facets: Facets) -> str:
    """A few lines: facet counts per surface kind, reconstructed facades, objects, points."""
    lines = []
    n_objects = len(np.unique(facets.object_id[facets.object_id >= 0]))
    lines.append(f"{len(facets)} facets on {n_objects} buildings, {len(facets.point_xyz)} member points")
    for surface in Surface:
        mask = facets.surface == surface
        if not mask.any():
            continue
        recon = int((mask & facets.reconstructed).sum())
        extra = f" ({recon} reconstructed from roof outlines)" if recon else ""
        area = float(facets.area_m2[mask].sum())
        lines.append(f"  {surface.label:<7} {int(mask.sum()):>5} facets, {area:>10.1f} m²{extra}")
    return "\n".join(lines)
