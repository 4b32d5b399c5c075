"""Write calibration results: the per-peak differences and the per-epoch correction table."""

from __future__ import annotations

import os
from pathlib import Path

from ..formats.csv_table import csv_text
from .atomic import atomic_write_text

__all__ = ["write_calibration_differences", "write_epoch_table"]


def write_calibration_differences(result, path: str | os.PathLike[str]) -> Path:
    """CSV ``epoch,cr_id,azimuth_difference_m,range_difference_m,sensor,troposphere_model,
    ionosphere_model`` (m) of a :class:`~pcassoc.sar.calibration.CalibrationResult`, one
    row per peak, atomically (``sensor``: the product's platform, e.g. SENTINEL-1A, for
    per-platform offsets; the models: what the epoch's path delays came from)."""
    names = ("epoch", "cr_id", "azimuth_difference_m", "range_difference_m", "sensor",
             "troposphere_model", "ionosphere_model")
    table = result.table
    rows = ([epoch, cr, f"{da:.4f}", f"{dr:.4f}", sensor, tropo, iono]
            for epoch, cr, da, dr, sensor, tropo, iono in zip(*(table[k] for k in names)))
    text = csv_text(rows, header=names)
    path = Path(path)
    atomic_write_text(path, text)
    return path


def write_epoch_table(table, path: str | os.PathLike[str]) -> Path:
    """CSV of a :class:`~pcassoc.sar.calibration.EpochCorrectionTable` (its columns, metres
    to 0.1 mm), atomically."""
    columns = table.columns
    names = list(columns)
    rows = [",".join(names)]
    for values in zip(*(columns[k] for k in names)):
        rows.append(",".join(f"{v:.4f}" if isinstance(v, float) else str(v) for v in values))
    path = Path(path)
    atomic_write_text(path, "\n".join(rows) + "\n")
    return path
