"""Write positioned scatterers as the CSV table ``pcassoc link`` reads."""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path

from .atomic import atomic_write_text

__all__ = ["SCATTERER_COLUMNS", "write_scatterers_csv"]

#: Leading columns: id, position (m, output CRS) and the 6 distinct covariance terms (m²).
SCATTERER_COLUMNS = ("id", "x", "y", "z", "cxx", "cxy", "cxz", "cyy", "cyz", "czz")
_TERMS = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


def write_scatterers_csv(result, path: str | os.PathLike[str]) -> Path:
    """Write a :class:`~pcassoc.sar.position_table.PositionedScatterers` atomically.

    After the leading columns come the radar columns (input line/pixel, corrected
    azimuth time and slant range, the range/azimuth shift of each applied correction in
    metres) and any extra input columns, carried along.
    """
    shifts = [(f"range_{k}_m", v) for k, v in result.range_shift_m.items()] + [
        (f"azimuth_{k}_m", v) for k, v in result.azimuth_shift_m.items()]
    header = list(SCATTERER_COLUMNS) + ["line", "pixel", "azimuth_time", "slant_range_m"]
    header += [name for name, _ in shifts] + list(result.extra)
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    for i, ps_id in enumerate(result.ids):
        row = [ps_id, *(f"{v:.4f}" for v in result.xyz[i])]
        row += [f"{result.cov[i, a, b]:.8g}" for a, b in _TERMS]
        row += [f"{result.line[i]:.4f}", f"{result.pixel[i]:.4f}", str(result.azimuth_time[i]),
                f"{result.slant_range_m[i]:.4f}"]
        row += [f"{values[i]:.4f}" for _, values in shifts]
        row += [result.extra[name][i] for name in result.extra]
        writer.writerow(row)
    path = Path(path)
    atomic_write_text(path, buffer.getvalue())
    return path
