"""Per-epoch atmosphere inputs from files, as :class:`~pcassoc.sar.positioning.Corrections`
arguments: measured zenith delays and TEC per date (``date,value`` CSV tables) and IONEX
TEC maps.

On the radar side (not in :mod:`pcassoc.io`) because it hands on the corrections' own
types: IONEX files become :class:`~pcassoc.sar.corrections.tec_maps.TecMaps`.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

from ...io.date_values import read_date_values
from .ionex import read_ionex

__all__ = ["atmosphere_inputs"]


def atmosphere_inputs(zenith_delays: str | os.PathLike[str] | None = None,
                      tec_table: str | os.PathLike[str] | None = None,
                      ionex: Sequence[str | os.PathLike[str]] = ()) -> dict:
    """``zenith_delay_m``, ``tec_tecu`` and ``tec_maps`` for the files given (the others
    left out, so the defaults hold).

    ``zenith_delays``: CSV ``date,value``, the zenith total delay at the targets per
    acquisition date, metres; ``tec_table``: CSV ``date,value``, vertical TEC per date,
    TECU; ``ionex``: IONEX files covering the acquisitions (they replace ``tec_table``).
    """
    out: dict = {}
    if zenith_delays is not None:
        dates, values = read_date_values(zenith_delays, "zenith delay")
        out["zenith_delay_m"] = {str(d): float(v) for d, v in zip(dates, values)}
    if tec_table is not None:
        dates, values = read_date_values(tec_table, "TEC")
        out["tec_tecu"] = {str(d): float(v) for d, v in zip(dates, values)}
    if ionex:
        out["tec_maps"] = read_ionex(list(ionex))
    return out
