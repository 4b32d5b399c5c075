"""Write how the footprints matched the LiDAR buildings: ``footprints.csv``.

One row per footprint read (those meeting the cloud's extent), in the file's order:
``footprint_id`` (the file's id, e.g. the BAG ``identificatie``), ``object_id`` (the
integer of ``links.csv``, ``facets.csv`` and ``objects.csv``; -1 for none) and ``status``:
``walls`` (a building object with walls on its edges) or ``no_lidar_points`` (demolished,
or the scan is older); then one row per LiDAR building outside every footprint
(``footprint_id`` empty, status ``lidar_building_without_footprint``: new, or not in the
register), with the ``source`` file on every row.  Written atomically.
"""

from __future__ import annotations

from pathlib import Path

from ..facets.footprint_walls import FootprintCheck
from ..formats.csv_table import csv_text
from .atomic import atomic_write_text

__all__ = ["FOOTPRINTS_CSV", "write_footprint_check"]

FOOTPRINTS_CSV = "footprints.csv"


def write_footprint_check(check: FootprintCheck, out_dir: str | Path) -> Path:
    """Write ``out_dir/footprints.csv`` (see the module doc); returns its path."""
    rows = ([name, object_id, status, check.source]
            for name, object_id, status in zip(check.footprint_id.tolist(),
                                               check.object_id.tolist(), check.status.tolist()))
    text = csv_text(rows, header=["footprint_id", "object_id", "status", "source"])
    path = Path(out_dir) / FOOTPRINTS_CSV
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, text)
    return path
