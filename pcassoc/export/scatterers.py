"""Write positioned scatterers as the CSV table ``pcassoc link`` reads
(:func:`pcassoc.sar.ps_table.read_ps_table`)."""

from __future__ import annotations

import os
from pathlib import Path

from ..formats.csv_table import csv_text
from ..types import COV6_COLUMNS, COV6_TERMS
from .atomic import atomic_write_text

__all__ = ["GEOMETRY_COLUMNS", "SCATTERER_COLUMNS", "write_scatterers_csv"]

#: Leading columns: id, position (m, output CRS) and the 6 distinct covariance terms (m²,
#: axes of the output CRS).
SCATTERER_COLUMNS = ("id", "x", "y", "z", *COV6_COLUMNS)
#: Viewing geometry at each target, next: incidence and heading (degrees; heading from
#: true north, not grid north) and the look side, the arguments of
#: :func:`pcassoc.sar.covariance.jacobian_from_angles` that rebuild the line of sight.
GEOMETRY_COLUMNS = ("incidence_deg", "heading_deg", "look")


def write_scatterers_csv(result, path: str | os.PathLike[str]) -> Path:
    """Write a :class:`~pcassoc.sar.position_table.PositionedScatterers` atomically.

    Columns: :data:`SCATTERER_COLUMNS`, then :data:`GEOMETRY_COLUMNS` (left out when the
    result carries no geometry), then the radar columns (input line/pixel, corrected
    azimuth time and slant range, the range/azimuth shift of each applied correction in
    metres) and any extra input columns, carried along; last, when the chain could not
    apply a correction the sensor needs, ``skipped_corrections`` (``name: reason``, the
    same on every row: the file says it, not only the log); and ``troposphere_model``,
    ``ionosphere_model`` for the path delays applied: what each was computed from.

    Examples
    --------
    >>> import tempfile, pyproj
    >>> from pcassoc import (Corrections, open_product, position_scatterers,
    ...                      read_ps_table, read_radar_ps)
    >>> product = open_product("samples/asar_delft/products/asar_20070221.toml")
    >>> table = read_radar_ps("samples/asar_delft/ps_master_radar.csv")
    >>> positioned = position_scatterers(product, table, pyproj.CRS("EPSG:7415"),
    ...                                  corrections=Corrections(solid_earth_tide=False))
    >>> path = write_scatterers_csv(positioned, Path(tempfile.mkdtemp()) / "church.csv")
    >>> path.read_text().split(",")[:4]
    ['id', 'x', 'y', 'z']
    >>> ps = read_ps_table(path, crs="EPSG:7415")  # as ``pcassoc link`` reads it
    >>> len(ps), ps.series.displacement_m.shape  # 6 PS, 44 epochs
    (6, (6, 44))
    """
    geometry = result.incidence_deg is not None
    shifts = [(f"range_{k}_m", v) for k, v in result.range_shift_m.items()] + [
        (f"azimuth_{k}_m", v) for k, v in result.azimuth_shift_m.items()]
    header = list(SCATTERER_COLUMNS) + (list(GEOMETRY_COLUMNS) if geometry else [])
    header += ["line", "pixel", "azimuth_time", "slant_range_m"]
    header += [name for name, _ in shifts] + list(result.extra)
    skipped = "; ".join(f"{k}: {v}" for k, v in result.skipped.items())
    header += ["skipped_corrections"] if skipped else []
    models = result.models
    header += [f"{k}_model" for k in models]

    def rows():
        for i, ps_id in enumerate(result.ids):
            row = [ps_id, *(f"{v:.4f}" for v in result.xyz[i])]
            row += [f"{result.cov[i, a, b]:.8g}" for a, b in COV6_TERMS]
            if geometry:
                row += [f"{result.incidence_deg[i]:.6f}", f"{result.heading_deg[i]:.6f}",
                        result.look_side]
            row += [f"{result.line[i]:.4f}", f"{result.pixel[i]:.4f}",
                    str(result.azimuth_time[i]), f"{result.slant_range_m[i]:.4f}"]
            row += [f"{values[i]:.4f}" for _, values in shifts]
            row += [result.extra[name][i] for name in result.extra]
            row += [skipped] if skipped else []
            row += list(models.values())
            yield row

    text = csv_text(rows(), header=header)
    path = Path(path)
    atomic_write_text(path, text)
    return path
