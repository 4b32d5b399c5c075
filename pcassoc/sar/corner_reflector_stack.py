"""A corner-reflector stack for calibration: the surveyed reflectors, the measured peaks,
and the products they were measured in, opened.

The tables are parsed by :mod:`pcassoc.io.corner_reflectors`; opening the products is the
radar side's (:func:`pcassoc.sar.products.open_product`), hence this module here.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

from ..io.corner_reflectors import read_cr_peaks, read_reflectors

__all__ = ["CornerReflectorStack", "load_cr_stack"]


@dataclass(frozen=True)
class CornerReflectorStack:
    """What calibration needs: the products of the peak table (sorted by path), the
    surveyed reflectors, and the peaks as (product index, cr_id, line, pixel)."""

    products: list
    reflectors: dict[str, tuple[float, float, float]]
    peaks: list[tuple[int, str, float, float]]


def load_cr_stack(reflectors: str | os.PathLike[str],
                  peaks: str | os.PathLike[str]) -> CornerReflectorStack:
    """Read the reflector and peak tables and open every product the peaks name."""
    from .products import open_product

    surveyed = read_reflectors(reflectors)
    measured = read_cr_peaks(peaks)
    paths = sorted({p for p, _, _, _ in measured})
    index = {p: i for i, p in enumerate(paths)}
    return CornerReflectorStack(
        products=[open_product(p) for p in paths], reflectors=surveyed,
        peaks=[(index[p], cr, line, pixel) for p, cr, line, pixel in measured])
