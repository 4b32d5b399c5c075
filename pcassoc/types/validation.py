"""Shape checks of the containers' arrays, with the one-line error every container gives."""

from __future__ import annotations

import numpy as np

from ..errors import InputError

__all__ = ["check_shape"]


def check_shape(name: str, array: np.ndarray, shape: tuple[int | None, ...]) -> None:
    """An :class:`InputError` naming ``name`` unless ``array`` has ``shape`` (None: any
    length on that axis)."""
    if array.ndim != len(shape) or any(
        want is not None and got != want for got, want in zip(array.shape, shape)
    ):
        expected = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
        raise InputError(f"{name}: expected an array of shape {expected}, got {array.shape}")
