"""The resumable tile cache: each finished tile's outcome as data, with what it was made from.

A tiled run (:mod:`pcassoc.tiling`) keeps every finished tile's :class:`TileOutcome` in
``OUT/.pcassoc-tiles/tile-<number>-<key>.npz``: numpy's zip of ``.npy`` arrays, read with
``allow_pickle=False``, so a cache file holds numbers and text only and loading it runs
nothing (an output folder someone else can write is no way into the process).  Its
``meta`` entry (UTF-8 JSON) records the cache format, the pcassoc version, the options,
each input file's path, size and modification time, and a hash of the tile's scatterers;
:func:`load` returns an outcome only when all of these equal the current run's, so a cache
written with other options, other inputs or by another pcassoc version is recomputed, not
trusted.  Storing a tile's outcome removes that tile's files made from anything else.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .export.atomic import atomic_path

__all__ = ["CACHE_DIR", "CacheKey", "TileOutcome", "cache_key", "load", "store"]

log = logging.getLogger(__name__)

#: the cache's folder inside the output folder
CACHE_DIR = ".pcassoc-tiles"
#: version of the file layout below; a file of another layout is recomputed
_FORMAT = "pcassoc tile cache"
_FORMAT_VERSION = 7


@dataclass(frozen=True)
class TileOutcome:
    """What a tile job returns.

    ``rows`` (n,) the scatterer rows; ``columns`` per-scatterer link columns (numeric or
    boolean arrays, :mod:`pcassoc.tile_columns`) with ``facet_key`` (n, 4) and
    ``object_key`` (n, 3) canonical keys; ``owned_facet_keys`` (F, 4) and
    ``owned_object_keys`` (K, 3): the LiDAR facets and objects whose canonical cell lies in
    this tile; ``error``: the one-line message of a failed tile (then the columns are
    empty).
    """

    number: int
    tile: str
    rows: np.ndarray
    columns: dict = field(default_factory=dict)
    owned_facet_keys: np.ndarray = field(default_factory=lambda: np.zeros((0, 4), np.int64))
    owned_object_keys: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.int64))
    error: str | None = None


@dataclass(frozen=True)
class CacheKey:
    """What a tile's outcome is made from: ``meta`` (JSON-ready) and its short ``digest``."""

    number: int
    meta: dict
    digest: str

    @property
    def file_name(self) -> str:
        return f"tile-{self.number}-{self.digest}.npz"


def _pcassoc_version() -> str:
    from . import __version__

    return __version__


def cache_key(number: int, bbox: tuple[float, ...], read_paths: list[str], options: object,
              scatterer_arrays: tuple[np.ndarray, ...]) -> CacheKey:
    """The key of tile ``number``'s outcome: the tile's read box ``bbox`` (m), every input
    file in ``read_paths`` (absolute path, size in bytes, modification time in ns), the
    options (their ``repr``: every field) and the tile's scatterers (a SHA-256 of
    ``scatterer_arrays``, e.g. positions (n, 3) and covariances (n, 3, 3))."""
    scatterers = hashlib.sha256()
    for array in scatterer_arrays:
        scatterers.update(np.ascontiguousarray(array).tobytes())
    inputs = []
    for path in read_paths:
        stat = os.stat(path)
        inputs.append([os.path.abspath(path), stat.st_size, stat.st_mtime_ns])
    meta = {"format": _FORMAT, "format_version": _FORMAT_VERSION,
            "pcassoc": _pcassoc_version(), "tile_number": int(number),
            "bbox": [float(v) for v in bbox], "options": repr(options), "inputs": inputs,
            "scatterers_sha256": scatterers.hexdigest()}
    text = json.dumps(meta, sort_keys=True)
    return CacheKey(int(number), meta, hashlib.sha256(text.encode()).hexdigest()[:24])


def _arrays(outcome: TileOutcome, key: CacheKey) -> dict[str, np.ndarray]:
    meta = dict(key.meta, tile=outcome.tile, error=outcome.error,
                columns=sorted(outcome.columns))
    arrays = {"meta": np.frombuffer(json.dumps(meta, sort_keys=True).encode(), np.uint8),
              "rows": np.asarray(outcome.rows),
              "owned_facet_keys": np.asarray(outcome.owned_facet_keys),
              "owned_object_keys": np.asarray(outcome.owned_object_keys)}
    for name, values in outcome.columns.items():
        arrays[f"column.{name}"] = np.asarray(values)
    return arrays


def store(cache_dir: Path, key: CacheKey, outcome: TileOutcome) -> Path:
    """Write ``outcome`` under ``key`` into ``cache_dir`` (atomically) and remove the files
    of the same tile made from anything else; returns the file."""
    cache_dir.mkdir(parents=True, exist_ok=True)
    path = cache_dir / key.file_name
    with atomic_path(path, durable=False) as temp:
        with open(temp, "wb") as handle:
            np.savez(handle, allow_pickle=False, **_arrays(outcome, key))
    for other in cache_dir.glob(f"tile-{key.number}-*.npz"):
        if other != path:
            other.unlink(missing_ok=True)
    return path


def load(cache_dir: Path, key: CacheKey) -> TileOutcome | None:
    """The outcome stored under ``key``, or None when there is none or the file does not
    hold exactly what ``key`` describes (then it is recomputed; a log line says why)."""
    path = cache_dir / key.file_name
    if not path.exists():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(data["meta"].tobytes().decode())
            mismatch = [name for name, value in key.meta.items() if meta.get(name) != value]
            if mismatch:
                log.info("%s: its %s differ from this run's; recomputing", path,
                         ", ".join(mismatch))
                return None
            columns = {name: data[f"column.{name}"] for name in meta["columns"]}
            return TileOutcome(int(meta["tile_number"]), str(meta["tile"]), data["rows"],
                               columns, data["owned_facet_keys"], data["owned_object_keys"],
                               meta["error"])
    except (OSError, ValueError, KeyError, TypeError, zipfile.BadZipFile,
            UnicodeDecodeError) as error:
        log.warning("%s: unreadable cached tile result (%s); recomputing", path, error)
        return None
