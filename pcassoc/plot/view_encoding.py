"""How ``view.html`` carries its data: arrays as plotly.js typed arrays (base64 of the
little-endian bytes) and JSON that can sit inside a ``<script>`` element.  The page's
figure (:mod:`pcassoc.plot.view_figure`) and its click-panel data
(:mod:`pcassoc.plot.html`) are both written this way, and the page's script decodes them
(``decode``)."""

from __future__ import annotations

import base64
import json
from typing import Any

import numpy as np

__all__ = ["b64", "b64_ids", "safe_json"]


def b64(array: np.ndarray, dtype: str) -> dict[str, Any]:
    """plotly.js's typed-array form ``{"dtype", "bdata"}`` (little-endian, base64).

    Written here rather than taken from plotly.py, whose encoder is private; the same
    form is read back by the page's own script (``decode``) for the panel data.
    """
    data = np.ascontiguousarray(array, dtype=np.dtype(dtype).newbyteorder("<"))
    spec: dict[str, Any] = {"dtype": dtype, "bdata": base64.b64encode(data.tobytes()).decode()}
    if data.ndim > 1:
        spec["shape"] = list(data.shape)
    return spec


def b64_ids(ids: np.ndarray) -> dict[str, Any]:
    """Integer ids as int32 when they fit, else float64 (exact to 2⁵³; JavaScript has no
    int64 typed array short of BigInt)."""
    ids = np.asarray(ids, dtype=np.int64)
    fits = not len(ids) or (ids.min() >= -(2**31) and ids.max() < 2**31)
    return b64(ids, "i4" if fits else "f8")


def safe_json(value: Any) -> str:
    """JSON that can sit inside ``<script>``: ``<``, ``>``, ``&`` as ``\\u`` escapes
    (an id such as ``</script>`` cannot end the element)."""
    text = json.dumps(value, separators=(",", ":"), ensure_ascii=False, allow_nan=False)
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")
