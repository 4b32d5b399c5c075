"""Read LAS/LAZ tiles into :class:`~pcassoc.types.Points`.

laspy does the decoding (LAS 1.0-1.4, point formats 0-10; LAZ through the lazrs backend,
in parallel where available; COPC files are valid LAZ and are read as such).  This module
adds what pcassoc needs around it:

- every header checked first (:mod:`pcassoc.io.tile_index`): one CRS for every tile,
  from the file's WKT or GeoTIFF record or the user's ``crs`` (which overrides the
  file); all tiles must share it;
- only x, y, z and the classification decoded, in chunks of bounded size: on LAZ point
  formats 6-10 the other layers (intensity, GPS time, colours, extra bytes, ...) are
  skipped by lazrs without being decompressed;
- coordinates in float64 from the integer records and their scale and offset, never
  truncated, and checked against the header's bounds (tiles are selected by their
  headers, so a wrong header must not pass silently);
- points sorted into spatial blocks (:data:`SORT_BLOCK`), so that neighbours in space
  are neighbours in memory for the KD-trees and normals downstream;
- one clear :class:`~pcassoc.errors.LidarFileError` (or
  :class:`~pcassoc.errors.CrsError`) per unusable file, naming the file and what was
  expected, instead of a traceback from laspy or lazrs.

Gotchas
-------
- Coordinates stay in the units of the tile's CRS.  A tile in a feet CRS (e.g.
  EPSG:2992, international foot) gives feet; reproject with
  :func:`pcassoc.geodesy.reproject.reproject_points` to get metres.
- A 2-D CRS says nothing about heights; by the LAS convention z is then in the horizontal
  unit (feet in a feet CRS).
- Real AHN tiles carry no CRS record: pass ``crs="EPSG:7415"`` (RD New + NAP).
- Points are not in file order by default (``spatial_sort=False`` keeps it).
"""

from __future__ import annotations

import logging
import math
import operator
import os
import sys
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import laspy
import numpy as np
import pyproj
from tqdm import tqdm

from .._numba import numba
from ..compile_notice import announce
from ..constants import DEFAULT_LIDAR_SIGMA_M
from ..errors import InputError, LidarFileError
from ..geodesy.crs import horizontal_crs, metric_target, transformer
from ..geodesy.reproject import reproject_points
from ..sorting import ranked_counting_order
from ..types import Points
from .tile_index import READ_ERRORS, Tile, check_bbox, inspect_all, laz_backend

__all__ = ["SORT_BLOCK", "lidar_crs", "lidar_plan_extent", "lidar_point_count", "read_lidar"]

log = logging.getLogger(__name__)

#: Points decoded at a time: bounds the memory a tile needs beyond its kept points, and
#: a wrong point count in a header cannot make the reader allocate terabytes.
_CHUNK_POINTS = 2_000_000
#: Most points per byte of file believed before decoding (LAZ stores 2-5 bytes a point;
#: a LAS file's size already bounds its count): beyond it a header's count is not used
#: to allocate.
_MAX_POINTS_PER_BYTE = 64
#: The fields decoded: x, y (always, with the return numbers and the channel), z and the
#: classification.  lazrs honours it on LAZ point formats 6-10, whose fields are layers
#: compressed apart; formats 0-5 and LAS files decode whole records.
_FIELDS = laspy.DecompressionSelection.base().decompress_z().decompress_classification()
#: Side of the square blocks of the spatial sort, in the CRS units (metres for a metric
#: CRS), anchored at multiples of itself: block (floor(x / 16), floor(y / 16)).
SORT_BLOCK = 16.0
#: Shift making block numbers non-negative before their bits are interleaved; the same
#: for every read, so the order of the blocks is global.
_BLOCK_BIAS = 2**31


def _chunks(
    tile: Tile, backend: tuple[laspy.LazBackend, ...]
) -> Iterator[laspy.ScaleAwarePointRecord]:
    """Decoded point records of a tile, at most ``_CHUNK_POINTS`` at a time."""
    try:
        with laspy.open(os.fspath(tile.path), laz_backend=backend,
                        decompression_selection=_FIELDS) as reader:
            yield from reader.chunk_iterator(_CHUNK_POINTS)
    except READ_ERRORS as error:
        raise LidarFileError(
            f"{tile.path}: corrupt or truncated point data ({type(error).__name__}: {error})"
        ) from None


def _check_header_bounds(tile: Tile, low: np.ndarray, high: np.ndarray) -> None:
    """Refuse a tile whose integer records reach beyond its header's bounds.

    ``low``/``high`` are the (3,) extreme X, Y, Z integers of all its records.  The
    tolerance is half a scale step, what rounding the bounds to the records can cost.
    """
    ends = np.stack([low * tile.scales + tile.offsets, high * tile.scales + tile.offsets])
    lowest, highest = ends.min(axis=0), ends.max(axis=0)  # a negative scale swaps them
    tolerance = np.abs(tile.scales) / 2
    # the decimals of a scale step, to print coordinates as the file stores them
    decimals = [min(12, max(0, -math.floor(math.log10(step)))) if step > 0 else 6
                for step in tolerance * 2]
    for axis, name in enumerate("xyz"):
        if lowest[axis] < tile.mins[axis] - tolerance[axis]:
            reach, bound, value = lowest[axis], f"{name}min", tile.mins[axis]
        elif highest[axis] > tile.maxs[axis] + tolerance[axis]:
            reach, bound, value = highest[axis], f"{name}max", tile.maxs[axis]
        else:
            continue
        raise LidarFileError(
            f"{tile.path}: the points reach {name} = {reach:.{decimals[axis]}f}, beyond the "
            f"header's {bound} = {value:.{decimals[axis]}f} (tolerance {tolerance[axis]:g}): "
            "the header's bounds are wrong, and tiles are selected by them; rewrite the "
            "header (e.g. with PDAL or lasinfo -repair_bb), or read it anyway (Python: "
            "read_lidar(..., check_header_bounds=False))"
        )


def _read_points(
    tile: Tile,
    backend: tuple[laspy.LazBackend, ...],
    classes: np.ndarray | None,
    bbox: tuple[float, float, float, float] | None,
    check_header_bounds: bool = True,
    out: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(K, 3) float64 coordinates and (K,) uint8 classes of a tile's kept points.

    ``classes`` is a (256,) bool table of the codes to keep, or None for all.  Without
    filters, ``out`` ((point_count, 3) float64, (point_count,) uint8) is filled in place
    and returned, which saves joining the chunks.
    """
    xyz_parts, class_parts = [], []
    n_read = 0
    low = np.full(3, np.iinfo(np.int64).max)
    high = np.full(3, np.iinfo(np.int64).min)
    for chunk in _chunks(tile, backend):
        n = len(chunk)
        if n == 0:
            break
        if out is None:
            xyz, classification = np.empty((n, 3)), np.empty(n, dtype=np.uint8)
        else:  # laspy reads no more than the header's count, the size of ``out``
            xyz, classification = out[0][n_read:n_read + n], out[1][n_read:n_read + n]
        n_read += n
        records = chunk.array
        # X * scale + offset in float64, as laspy's chunk.x computes it, and the extreme
        # integers, in one compiled pass (NumPy: 4 passes an axis, strided writes)
        _scale_records(records["X"], records["Y"], records["Z"],
                       np.asarray(chunk.scales, dtype=np.float64),
                       np.asarray(chunk.offsets, dtype=np.float64), xyz, low, high)
        # formats 0-5: the 5-bit class field; 6-10: the full 8-bit classification.  A
        # copy, so that the kept classes do not hold the whole record buffer alive.
        classification[:] = chunk.classification
        if out is not None:
            continue
        keep = None
        if classes is not None:
            keep = classes[classification]
        if bbox is not None:
            xmin, ymin, xmax, ymax = bbox
            inside = ((xyz[:, 0] >= xmin) & (xyz[:, 0] <= xmax)
                      & (xyz[:, 1] >= ymin) & (xyz[:, 1] <= ymax))
            keep = inside if keep is None else keep & inside
        if keep is None:  # nothing filtered: no copy
            xyz_parts.append(xyz)
            class_parts.append(classification)
        else:
            xyz_parts.append(xyz[keep])
            class_parts.append(classification[keep])
    if n_read != tile.point_count:
        raise LidarFileError(
            f"{tile.path}: truncated: the header announces {tile.point_count} points, the "
            f"file holds {n_read}"
        )
    if check_header_bounds:
        _check_header_bounds(tile, low, high)
    if out is not None:
        log.info("%s: %d points read", tile.path, n_read)
        return out
    log.info("%s: %d points read, %d kept", tile.path, n_read,
             sum(len(part) for part in xyz_parts))
    return _joined(xyz_parts), _joined(class_parts)


#: Points per block of the compiled record scaling (blocks run on the cores in parallel)
_SCALE_BLOCK = 1 << 16


@numba.njit(cache=True, nogil=True, parallel=True)
def _scale_records(x_int, y_int, z_int, scales, offsets, xyz, low, high) -> None:
    """(n,) integer records → ``xyz`` (n, 3) float64; ``low``/``high`` (3,) int64 updated
    with the extreme integers.  Blocks of points in parallel, each with its own extremes,
    merged after: the same result on any number of threads."""
    n = len(x_int)
    n_blocks = (n + _SCALE_BLOCK - 1) // _SCALE_BLOCK
    block_low = np.empty((n_blocks, 3), dtype=np.int64)
    block_high = np.empty((n_blocks, 3), dtype=np.int64)
    for b in numba.prange(n_blocks):
        lo = np.full(3, np.iinfo(np.int64).max)
        hi = np.full(3, np.iinfo(np.int64).min)
        for i in range(b * _SCALE_BLOCK, min(n, (b + 1) * _SCALE_BLOCK)):
            x, y, z = np.int64(x_int[i]), np.int64(y_int[i]), np.int64(z_int[i])
            lo[0], hi[0] = min(lo[0], x), max(hi[0], x)
            lo[1], hi[1] = min(lo[1], y), max(hi[1], y)
            lo[2], hi[2] = min(lo[2], z), max(hi[2], z)
            xyz[i, 0] = x * scales[0] + offsets[0]
            xyz[i, 1] = y * scales[1] + offsets[1]
            xyz[i, 2] = z * scales[2] + offsets[2]
        block_low[b], block_high[b] = lo, hi
    for b in range(n_blocks):
        for axis in range(3):
            low[axis] = min(low[axis], block_low[b, axis])
            high[axis] = max(high[axis], block_high[b, axis])


def _joined(parts: list[np.ndarray]) -> np.ndarray:
    return parts[0] if len(parts) == 1 else np.concatenate(parts)


def _spread_bits(values: np.ndarray) -> np.ndarray:
    """The 32 low bits of each uint64 moved to the even bit positions (0, 2, 4, ...)."""
    v = values & np.uint64(0xFFFFFFFF)
    for shift, mask in ((16, 0x0000FFFF0000FFFF), (8, 0x00FF00FF00FF00FF),
                        (4, 0x0F0F0F0F0F0F0F0F), (2, 0x3333333333333333),
                        (1, 0x5555555555555555)):
        v = (v | (v << np.uint64(shift))) & np.uint64(mask)
    return v


def _block_order(xy: np.ndarray, block: float = SORT_BLOCK) -> np.ndarray:
    """The permutation (N,) that sorts points by block, stable inside a block.

    Blocks are the squares ``[i, i + 1) × [j, j + 1)`` times ``block`` in CRS
    coordinates, so a block's number does not depend on which points are read; blocks
    follow each other in Morton (Z) order of (i, j), and the points of one block keep
    their input order.  O(N): the occupied blocks are ranked, and the points placed by a
    compiled counting sort on their block's rank.
    """
    n = len(xy)
    if n < 2:
        return np.arange(n)
    # dense numbers of the blocks in the data's extent, only to find the occupied blocks
    # quickly; their order comes from their global numbers below
    cell, x0, y0, width, height = _block_cells(xy, float(block))
    cells = width * height
    if cells <= max(4 * n, 1 << 22):
        occupied = np.flatnonzero(np.bincount(cell, minlength=cells))
        slots = occupied  # a table over all cells of the extent
    else:  # a sparse extent (tiles far apart): number the occupied blocks by sorting
        occupied, cell = np.unique(cell, return_inverse=True)
        slots = np.arange(len(occupied))  # a table over the occupied cells
    gx = (occupied % width + int(x0) + _BLOCK_BIAS).astype(np.uint64)
    gy = (occupied // width + int(y0) + _BLOCK_BIAS).astype(np.uint64)
    morton = _spread_bits(gx) | (_spread_bits(gy) << np.uint64(1))
    table = np.empty(slots[-1] + 1, dtype=np.int64)
    table[slots[np.argsort(morton, kind="stable")]] = np.arange(len(occupied))
    return ranked_counting_order(cell, table, len(occupied))


@numba.njit(cache=True, nogil=True, parallel=True)
def _block_cells(xy, block):
    """Dense (N,) int64 numbers ``(j - j0) * width + (i - i0)`` of the points' blocks
    ``i = floor(x / block)``, ``j = floor(y / block)``, with i0, j0, width and height of
    the blocks' extent.  Parallel over fixed slices (extremes merged after)."""
    n = len(xy)
    cell = np.empty(n, dtype=np.int64)
    row = np.empty(n, dtype=np.int64)
    size = _SCALE_BLOCK
    n_slices = (n + size - 1) // size
    extremes = np.empty((n_slices, 4), dtype=np.int64)
    for s in numba.prange(n_slices):
        i0 = j0 = np.iinfo(np.int64).max
        i1 = j1 = np.iinfo(np.int64).min
        for p in range(s * size, min(n, (s + 1) * size)):
            i = np.int64(math.floor(xy[p, 0] / block))
            j = np.int64(math.floor(xy[p, 1] / block))
            cell[p], row[p] = i, j
            i0, i1, j0, j1 = min(i0, i), max(i1, i), min(j0, j), max(j1, j)
        extremes[s, 0], extremes[s, 1], extremes[s, 2], extremes[s, 3] = i0, i1, j0, j1
    i0, i1 = extremes[:, 0].min(), extremes[:, 1].max()
    j0, j1 = extremes[:, 2].min(), extremes[:, 3].max()
    width = i1 - i0 + 1
    for p in numba.prange(n):
        cell[p] = (row[p] - j0) * width + (cell[p] - i0)
    return cell, i0, j0, width, j1 - j0 + 1


@numba.njit(cache=True, nogil=True, parallel=True)
def _gathered(order, xyz, classification, tile):
    """The points' arrays in ``order``: one parallel pass for all three (NumPy's take:
    three single-threaded passes, the page faults of the new arrays on one core)."""
    n = len(order)
    xyz_out = np.empty((n, 3))
    class_out = np.empty(n, dtype=classification.dtype)
    tile_out = np.empty(n, dtype=tile.dtype)
    for i in numba.prange(n):
        k = order[i]
        xyz_out[i, 0], xyz_out[i, 1], xyz_out[i, 2] = xyz[k, 0], xyz[k, 1], xyz[k, 2]
        class_out[i] = classification[k]
        tile_out[i] = tile[k]
    return xyz_out, class_out, tile_out


def _class_codes(values: Iterable[int] | int, name: str) -> np.ndarray:
    codes = [values] if isinstance(values, (int, np.integer)) else list(values)
    out = []
    for code in codes:
        try:
            value = operator.index(code)
        except TypeError:
            raise InputError(f"{name}: expected ASPRS class codes (integers 0 … 255), got "
                             f"{code!r}") from None
        if not 0 <= value <= 255:
            raise InputError(f"{name}: expected ASPRS class codes 0 … 255, got {value}")
        out.append(value)
    return np.unique(np.asarray(out, dtype=np.uint8))


def _precision(value: object, name: str) -> float:
    try:
        sigma = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a precision in metres, got {value!r}") from None
    if not (np.isfinite(sigma) and sigma > 0):
        raise InputError(f"{name}: expected a finite precision > 0 m, got {value!r}")
    return sigma


def _names(files: Sequence[Path], most: int = 3) -> str:
    """The files for a message: all of a few, the first ``most`` of many."""
    if len(files) <= most:
        return ", ".join(map(str, files))
    return f"{len(files)} tiles ({', '.join(map(str, files[:most]))}, …)"


@dataclass(frozen=True)
class _PointFilters:
    """The checked class, box and precision arguments of :func:`read_lidar`."""

    #: (K,) uint8 class codes kept, ascending, or None for all
    classes: np.ndarray | None
    #: (256,) bool table of the kept codes (``classes``), or None for all
    class_table: np.ndarray | None
    #: ``(xmin, ymin, xmax, ymax)`` in the tiles' CRS units, or None for no box
    box: tuple[float, float, float, float] | None
    #: 1-sigma precision of a point of any class not in ``sigma_by_class``, metres
    sigma_m: float
    #: class code → 1-sigma precision, metres, in the order given
    sigma_by_class: dict[int, float]

    def point_sigmas(self, classification: np.ndarray) -> np.ndarray:
        """(N,) float64 precision in metres of points of ``classification`` (N,) uint8."""
        sigma = np.full(len(classification), self.sigma_m)
        for code, value in self.sigma_by_class.items():
            sigma[classification == code] = value
        return sigma


def _point_filters(classes: Iterable[int] | None, bbox: Sequence[float] | None,
                   sigma_m: object, sigma_by_class: Mapping[int, float] | None
                   ) -> _PointFilters:
    """:func:`read_lidar`'s filter and precision arguments, checked (before any file)."""
    default_sigma = _precision(sigma_m, "sigma_m")
    overrides = {
        int(_class_codes(code, "sigma_by_class")[0]):
            _precision(value, f"sigma_by_class: sigma for class {code}")
        for code, value in (sigma_by_class or {}).items()
    }
    wanted = None if classes is None else _class_codes(classes, "classes")
    table = None
    if wanted is not None:
        table = np.zeros(256, dtype=bool)
        table[wanted] = True
    box = None if bbox is None else check_bbox(bbox)
    return _PointFilters(wanted, table, box, default_sigma, overrides)


def _read_tiles(tiles: Sequence[Tile], backend: tuple[laspy.LazBackend, ...],
                filters: _PointFilters, check_header_bounds: bool, progress: bool
                ) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """The kept points of all tiles, tile after tile in file order: (N, 3) float64
    coordinates in the tiles' CRS units, (N,) uint8 classes, and the count kept of each
    tile; an :class:`InputError` when the filters leave none."""
    announce("LiDAR reading")  # after the headers were read: a bad one fails at once
    counts = [tile.point_count for tile in tiles]
    # without filters every point is kept: decode straight into the merged arrays, if
    # the headers' counts are plausible for the files' sizes (else chunk by chunk)
    merged = None
    if filters.class_table is None and filters.box is None and all(
            tile.point_count <= _MAX_POINTS_PER_BYTE * tile.path.stat().st_size
            for tile in tiles):
        merged = np.empty((sum(counts), 3)), np.empty(sum(counts), dtype=np.uint8)
    ends = np.cumsum(counts)
    xyz_parts, class_parts, kept = [], [], []
    bar = tqdm(tiles, desc="reading LiDAR", unit="tile", file=sys.stderr,
               disable=not progress)
    for number, tile in enumerate(bar):
        out = None
        if merged is not None:
            out = tuple(part[ends[number] - counts[number]:ends[number]] for part in merged)
        xyz, classification = _read_points(tile, backend, filters.class_table, filters.box,
                                           check_header_bounds, out)
        xyz_parts.append(xyz)
        class_parts.append(classification)
        kept.append(len(xyz))
    xyz = merged[0] if merged is not None else _joined(xyz_parts)
    if len(xyz) == 0:
        raise InputError(
            f"no points left in {_names([tile.path for tile in tiles])} after the filters "
            f"(classes={None if filters.classes is None else filters.classes.tolist()}, "
            f"bbox={filters.box}); check the class codes and that the box is in the tiles' "
            "CRS"
        )
    classification = merged[1] if merged is not None else _joined(class_parts)
    return xyz, classification, kept


def lidar_crs(paths: str | os.PathLike | Sequence[str | os.PathLike],
              crs: object | None = None, target_crs: object | None = None) -> pyproj.CRS:
    """The CRS :func:`read_lidar` would give these tiles, from their headers alone
    (``target_crs`` when given).

    Runs the same header checks (files, CRS records, one CRS for all), so a bad tile is
    reported before anything else is read.
    """
    _, tiles = inspect_all(paths, crs, laz_backend())
    return tiles[0].crs if target_crs is None else metric_target(target_crs)


def lidar_plan_extent(paths: str | os.PathLike | Sequence[str | os.PathLike],
                      crs: object | None = None, target_crs: object | None = None
                      ) -> tuple[float, float, float, float]:
    """(xmin, ymin, xmax, ymax) of the tiles together, from their headers alone (the same
    header checks as :func:`lidar_crs`): in the tiles' CRS units, or in ``target_crs``
    (the box of the reprojected edges of the headers' box, sampled every 1/16)."""
    _, tiles = inspect_all(paths, crs, laz_backend())
    low = np.min([tile.mins[:2] for tile in tiles], axis=0)
    high = np.max([tile.maxs[:2] for tile in tiles], axis=0)
    if target_crs is not None:
        t = np.linspace(0.0, 1.0, 17)
        edge_x = np.concatenate([low[0] + t * (high[0] - low[0]), np.full(17, high[0]),
                                 high[0] - t * (high[0] - low[0]), np.full(17, low[0])])
        edge_y = np.concatenate([np.full(17, low[1]), low[1] + t * (high[1] - low[1]),
                                 np.full(17, high[1]), high[1] - t * (high[1] - low[1])])
        x, y = transformer(horizontal_crs(tiles[0].crs), metric_target(target_crs)).transform(
            edge_x, edge_y)
        low, high = np.array([np.min(x), np.min(y)]), np.array([np.max(x), np.max(y)])
    return float(low[0]), float(low[1]), float(high[0]), float(high[1])


def lidar_point_count(paths: str | os.PathLike | Sequence[str | os.PathLike],
                      crs: object | None = None) -> int:
    """Points the tiles' headers announce, in all (the same header checks as
    :func:`lidar_crs`)."""
    _, tiles = inspect_all(paths, crs, laz_backend())
    return int(sum(tile.point_count for tile in tiles))


def read_lidar(paths: str | os.PathLike | Sequence[str | os.PathLike],
               crs: object | None = None, classes: Iterable[int] | None = None,
               bbox: Sequence[float] | None = None, sigma_m: float = DEFAULT_LIDAR_SIGMA_M,
               sigma_by_class: Mapping[int, float] | None = None, progress: bool = False,
               spatial_sort: bool = True, check_header_bounds: bool = True,
               target_crs: object | None = None) -> Points:
    """Read one or more LAS/LAZ tiles into one :class:`~pcassoc.types.Points`.

    Every header is checked (file, CRS, point count) before any point is decoded, so a
    bad tile late in a long list fails fast.  Points are then decoded in chunks (x, y, z
    and the classification only) and filtered as they come.

    Parameters
    ----------
    paths : path or sequence of paths
        LAS or LAZ files: LAS 1.0-1.4, point formats 0-10; COPC files are read as plain
        LAZ.  Several tiles are merged in the given order.  For folders and glob
        patterns, and to pick the tiles of a region, see
        :func:`~pcassoc.io.tile_index.index_tiles`.
    crs : CRS-like, optional
        The CRS of all tiles, anything pyproj accepts (``"EPSG:7415"``, WKT, a
        ``pyproj.CRS``).  Overrides what the files declare (a warning is logged when
        they differ); needed for tiles without a readable CRS record, such as AHN tiles.
        Must be projected; a compound CRS (horizontal + vertical) is kept as it is.
    classes : iterable of int, optional
        ASPRS classification codes to keep (e.g. ``[2, 6]``: ground, building); all by
        default.
    bbox : (xmin, ymin, xmax, ymax), optional
        Keep the points inside this box (bounds included), in the tiles' CRS and its
        units.
    sigma_m : float
        Isotropic 1-sigma precision of every point, metres (whatever the CRS unit).
    sigma_by_class : mapping of int to float, optional
        Per-class precision in metres overriding ``sigma_m``, e.g. ``{6: 0.05}``.
    progress : bool
        Show a progress bar over the tiles on stderr.
    spatial_sort : bool
        Order the points by square block of :data:`SORT_BLOCK` CRS units (16 m), blocks
        in Morton (Z) order, points of one block in file order (tile after tile).
        Blocks are anchored at multiples of the block size, so the order does not depend
        on what else is read (a tile read with a halo orders each of its blocks as a
        read of all tiles does).  False keeps the file order.
    check_header_bounds : bool
        Refuse a tile whose points lie outside its header's bounds by more than half a
        scale step (headers are trusted to select tiles).  False reads such a tile.
    target_crs : CRS-like, optional
        A metric CRS to reproject the points to (tiles in feet): ``reproject_points``.

    Returns
    -------
    Points
        ``xyz`` (N, 3) float64 in the tiles' CRS and its units (feet for a feet CRS), or
        in ``target_crs``; ``classification`` (N,) uint8; ``sigma_m`` (N,) float64 in
        metres; ``tile`` (N,) int32 index into ``tiles`` (the paths as given); ``crs``
        that CRS.  Points in spatial-block order, unless ``spatial_sort=False``.

    Raises
    ------
    LidarFileError
        A file is missing, is not LAS/LAZ, is corrupt or truncated, contains no points,
        or holds points outside its header's bounds.
    CrsError
        A tile has no CRS record or an unreadable one and ``crs`` is not given; the CRS
        is geographic; the tiles are in different CRSs; ``crs`` is not a CRS.
    InputError
        A bad argument, or no point is left in any tile after the class and box filters.

    Examples
    --------
    >>> import tempfile, laspy
    >>> header = laspy.LasHeader(point_format=3, version="1.2")
    >>> header.add_crs(pyproj.CRS("EPSG:28992"))
    >>> las = laspy.LasData(header)
    >>> las.x, las.y, las.z = [85000.0, 85001.5], [446000.0, 446002.0], [1.25, 9.5]
    >>> las.classification = [2, 6]
    >>> path = Path(tempfile.mkdtemp()) / "tile.las"
    >>> las.write(path)
    >>> points = read_lidar(path, sigma_by_class={6: 0.05})
    >>> points.xyz.tolist()  # (N, 3) metres in EPSG:28992
    [[85000.0, 446000.0, 1.25], [85001.5, 446002.0, 9.5]]
    >>> points.classification, points.sigma_m, points.crs.to_epsg()
    (array([2, 6], dtype=uint8), array([0.1 , 0.05]), 28992)
    >>> len(read_lidar(path, classes=[6]))
    1
    """
    filters = _point_filters(classes, bbox, sigma_m, sigma_by_class)
    backend = laz_backend()
    files, tiles = inspect_all(paths, crs, backend)
    xyz, classification, kept = _read_tiles(tiles, backend, filters, check_header_bounds,
                                            progress)
    tile_number = np.repeat(np.arange(len(tiles), dtype=np.int32), kept)
    if spatial_sort:
        xyz, classification, tile_number = _gathered(_block_order(xyz), xyz, classification,
                                                     tile_number)
    points = Points(xyz, classification, filters.point_sigmas(classification), tile_number,
                    tuple(str(p) for p in files), tiles[0].crs)
    if target_crs is not None:
        # the sigmas are metres already: only the coordinates move
        points = reproject_points(points, metric_target(target_crs))
    return points
