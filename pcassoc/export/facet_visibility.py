"""Write what each track observes of each facet: ``facet_visibility.csv``.

One row per (track, facet), tracks numbered from 1 in the order of the run's report,
facets in ``facets.csv`` order.  Columns: ``track``, ``u_east, u_north, u_up`` (the unit
direction from the facets to the sensor), ``facet_id``, ``object_id``, ``surface``,
``facing`` (1: the normal faces the sensor), ``n_points`` (member points), ``n_visible``
(members facing the sensor and not hidden from it), ``observable_share``
(``n_visible / n_points``; empty for a facet without members), ``in_shadow`` (1: no
member is visible), ``n_layover`` (visible members sharing a resolution cell with
another facet's visible members at another cross-range position), ``layover_share``
(``n_layover / n_visible``; empty where nothing is visible).  For planning which
facades a track can monitor.  Written atomically.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..association.visibility import FacetVisibility
from ..formats.csv_table import csv_text
from ..types import Facets
from .atomic import atomic_write_text

__all__ = ["FACET_VISIBILITY_CSV", "write_facet_visibility"]

FACET_VISIBILITY_CSV = "facet_visibility.csv"
_COLUMNS = ("track", "u_east", "u_north", "u_up", "facet_id", "object_id", "surface",
            "facing", "n_points", "n_visible", "observable_share", "in_shadow", "n_layover",
            "layover_share")


def _share(value: float) -> str:
    return "" if not np.isfinite(value) else f"{value:.4f}"


def write_facet_visibility(facets: Facets, tracks: list[tuple[np.ndarray, FacetVisibility]],
                           out_dir: Path) -> Path:
    """Write ``out_dir/facet_visibility.csv`` for ``tracks`` ((3,) unit direction to the
    sensor, its FacetVisibility) of ``facets``; returns the path."""
    labels = facets.surface_labels()
    rows = ([number, *(f"{v:.6f}" for v in u), int(facets.facet_id[row]),
             int(facets.object_id[row]), labels[row], int(seen.facing[row]),
             int(seen.n_points[row]), int(seen.n_visible[row]),
             _share(seen.observable_share[row]), int(seen.in_shadow[row]),
             int(seen.n_layover[row]), _share(seen.layover_share[row])]
            for number, (u, seen) in enumerate(tracks, start=1) for row in range(len(facets)))
    text = csv_text(rows, header=_COLUMNS)
    path = Path(out_dir) / FACET_VISIBILITY_CSV
    atomic_write_text(path, text)
    return path
