"""The headers of LAS/LAZ tiles: checked before any point is decoded, and indexed.

Every tile :func:`~pcassoc.io.lidar.read_lidar` reads first passes the checks here: the
fixed header fields against the file size (:mod:`pcassoc.io.las_raw_header`, so that a
corrupt count cannot make laspy or lazrs allocate without bound), the point count, and
one CRS for all tiles.  The same checks build a :class:`TileIndex`: one entry per file
with the bounds, point count and CRS its header declares, to pick the tiles a region
needs and the tile that owns each point, without decoding any point.

Headers are trusted for that selection, so :func:`~pcassoc.io.lidar.read_lidar` checks
every tile it decodes against its header's bounds and refuses a tile whose points lie
outside them.

Gotchas
-------
- Bounds and halos are in the units of the tiles' CRS (feet for a feet CRS).
- Header bounds are the writer's: most writers store the bounds of the data (AHN:
  ``119299.000 … 119350.999``), so neighbouring tiles can leave gaps or overlap by a
  scale step. :meth:`TileIndex.owner_of` gives every point one owner regardless.
"""

from __future__ import annotations

import glob
import logging
import operator
import os
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import laspy
import numpy as np
import pyproj
from laspy.vlrs.known import GeoKeyDirectoryVlr, WktCoordinateSystemVlr

from ..constants import RD_NAP_CRS
from ..errors import CrsError, InputError, LidarFileError
from ..geodesy import crs_from_user_input, require_projected
from ..parallel import on_one_core
from .las_raw_header import check_raw_header

__all__ = ["READ_ERRORS", "Tile", "TileIndex", "check_bbox", "expand_sources", "index_tiles",
           "inspect_all", "laz_backend"]

log = logging.getLogger(__name__)

#: What laspy and lazrs raise on a corrupt or truncated file (lazrs.LazrsError is a
#: RuntimeError; numpy raises ValueError on a partial record buffer).
READ_ERRORS = (
    laspy.errors.LaspyException, OSError, ValueError, RuntimeError, EOFError, struct.error,
    IndexError, KeyError,
)
_CRS_PARSE_ERRORS = (pyproj.exceptions.CRSError, *READ_ERRORS)
_CRS_HINT = (
    "pass the CRS the tile is in with --lidar-crs (Python: read_lidar(..., crs=...)), "
    f"e.g. --lidar-crs {RD_NAP_CRS} for AHN tiles (RD New + NAP)"
)


@dataclass(frozen=True)
class Tile:
    """What the header of one tile says, checked before any point is decoded."""

    path: Path
    point_count: int
    crs: pyproj.CRS
    #: (3,) x, y, z minima and maxima the header declares, in the CRS units
    mins: np.ndarray
    maxs: np.ndarray
    #: (3,) x, y, z scale and offset of the integer records
    scales: np.ndarray
    offsets: np.ndarray


def laz_backend() -> tuple[laspy.LazBackend, ...]:
    """The LAZ backends to try, fastest first (lazrs in parallel, then single-threaded);
    single-threaded only inside :func:`pcassoc.parallel.one_core` (a Dask worker's job,
    whose sibling workers have the other cores)."""
    available = laspy.LazBackend.detect_available()
    order = ((laspy.LazBackend.Lazrs,) if on_one_core()
             else (laspy.LazBackend.LazrsParallel, laspy.LazBackend.Lazrs))
    preferred = [b for b in order if b in available]
    return tuple(preferred) or tuple(available)




def _declared_crs(header: laspy.LasHeader, path: Path) -> tuple[pyproj.CRS | None, list[str]]:
    """The CRS the file declares (WKT preferred over GeoTIFF keys) and any problems.

    Each record is parsed on its own, so an unreadable WKT does not hide usable GeoTIFF
    keys.  Returns ``(None, problems)`` when no record gives a CRS.
    """
    records = [v for v in list(header.vlrs) + list(header.evlrs or [])
               if isinstance(v, (WktCoordinateSystemVlr, GeoKeyDirectoryVlr))]
    parsed: dict[type, pyproj.CRS] = {}
    problems = []
    for record in records:
        kind = "WKT" if isinstance(record, WktCoordinateSystemVlr) else "GeoTIFF keys"
        try:
            crs = record.parse_crs()
        except _CRS_PARSE_ERRORS as error:
            problems.append(f"its {kind} record cannot be read ({error})")
            continue
        if crs is None:
            problems.append(f"its {kind} record names no EPSG CRS (empty or user-defined)")
        else:
            parsed.setdefault(type(record), crs)
    crs = parsed.get(WktCoordinateSystemVlr, parsed.get(GeoKeyDirectoryVlr))
    if len(parsed) == 2 and not parsed[WktCoordinateSystemVlr].equals(
            parsed[GeoKeyDirectoryVlr], ignore_axis_order=True):
        log.warning("%s: WKT (%s) and GeoTIFF keys (%s) disagree; using the WKT", path,
                    parsed[WktCoordinateSystemVlr].name, parsed[GeoKeyDirectoryVlr].name)
    return crs, problems


def _inspect(path: Path, user_crs: pyproj.CRS | None,
             backend: tuple[laspy.LazBackend, ...]) -> Tile:
    """Check one tile's file, header and CRS without decoding its points."""
    if not path.exists():
        raise LidarFileError(f"{path}: no such file (expected a LAS/LAZ file)")
    if not path.is_file():
        raise LidarFileError(f"{path}: not a regular file (expected a LAS/LAZ file)")
    try:
        compressed = check_raw_header(path)
        if compressed and not backend:
            raise LidarFileError(
                f"{path}: a LAZ file, but no LAZ backend is installed: install one with "
                "`pip install laspy[lazrs]`"
            )
        with laspy.open(os.fspath(path), laz_backend=backend) as reader:
            header = reader.header
            point_count = int(header.point_count)
            record_size = int(header.point_format.size)
            offset = int(header.offset_to_point_data)
            mins, maxs = np.array(header.mins, np.float64), np.array(header.maxs, np.float64)
            scales = np.array(header.scales, np.float64)
            offsets = np.array(header.offsets, np.float64)
            declared, problems = _declared_crs(header, path)
    except LidarFileError:
        raise
    except OSError as error:
        raise LidarFileError(f"{path}: cannot be read ({error})") from None
    except READ_ERRORS as error:
        raise LidarFileError(f"{path}: not a readable LAS/LAZ file ({error})") from None
    if point_count == 0:
        raise LidarFileError(f"{path}: the tile contains no points (its header counts 0)")
    # int32 records times the scale plus the offset must stay finite (float64)
    if not np.isfinite(np.abs(scales) * 2.0**31 + np.abs(offsets)).all():
        raise LidarFileError(
            f"{path}: corrupt header: scales {scales.tolist()} and offsets "
            f"{offsets.tolist()} do not give finite coordinates"
        )
    expected_end = offset + point_count * record_size
    if not compressed and path.stat().st_size < expected_end:
        raise LidarFileError(
            f"{path}: truncated: {point_count} points of {record_size} bytes need "
            f"{expected_end} bytes, the file has {path.stat().st_size}"
        )
    if user_crs is not None:
        if declared is not None and not declared.equals(user_crs, ignore_axis_order=True):
            log.warning("%s: the file declares %r; using the given CRS %r instead", path,
                        declared.name, user_crs.name)
        crs = user_crs
    elif declared is not None:
        crs = declared
    elif problems:
        raise CrsError(f"{path}: the tile's CRS is unreadable: {'; '.join(problems)}; "
                       f"{_CRS_HINT}")
    else:
        raise CrsError(f"{path}: the tile has no CRS record (WKT or GeoTIFF keys); "
                       f"{_CRS_HINT}")
    require_projected(crs, str(path))
    return Tile(path, point_count, crs, mins, maxs, scales, offsets)


def check_bbox(bbox: Sequence[float]) -> tuple[float, float, float, float]:
    """``(xmin, ymin, xmax, ymax)`` as floats, CRS units; finite, minima <= maxima."""
    try:
        xmin, ymin, xmax, ymax = (float(v) for v in bbox)
    except (TypeError, ValueError):
        raise InputError(f"bbox: expected (xmin, ymin, xmax, ymax), got {bbox!r}") from None
    if not (np.isfinite([xmin, ymin, xmax, ymax]).all() and xmin <= xmax and ymin <= ymax):
        raise InputError(f"bbox: expected finite xmin <= xmax and ymin <= ymax, got {bbox!r}")
    return xmin, ymin, xmax, ymax


def inspect_all(paths: str | os.PathLike | Sequence[str | os.PathLike], crs: object | None,
                backend: tuple[laspy.LazBackend, ...], caller: str = "read_lidar",
                ) -> tuple[list[Path], list[Tile]]:
    """Check every tile's file, header and CRS (one CRS for all) without decoding points."""
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    files = [Path(p) for p in paths]
    if not files:
        raise InputError(f"{caller}: expected at least one LAS/LAZ file, got none")
    seen: dict[Path, Path] = {}
    for path in files:
        key = path.resolve()
        if key in seen:
            raise InputError(f"{path}: listed twice (also as {seen[key]}); each tile once")
        seen[key] = path
    user_crs = None if crs is None else crs_from_user_input(crs, "--lidar-crs / crs")
    tiles = [_inspect(path, user_crs, backend) for path in files]
    first = tiles[0]
    for tile in tiles[1:]:
        if not tile.crs.equals(first.crs, ignore_axis_order=True):
            raise CrsError(
                f"tiles in different CRSs: {first.path} is in {first.crs.name!r}, "
                f"{tile.path} is in {tile.crs.name!r}; reproject them to one CRS first, or "
                "pass the CRS they are all really in with --lidar-crs (Python: crs=...)"
            )
    return files, tiles


# also importable under their private names
_READ_ERRORS, _Tile, _laz_backend = READ_ERRORS, Tile, laz_backend
_check_bbox, _inspect_all = check_bbox, inspect_all


# --- the index ------------------------------------------------------------------------

#: Suffixes of the files a folder source contributes (compared in lower case).
_LIDAR_SUFFIXES = (".las", ".laz")
#: Points whose nearest tile is looked up at once (the candidates' memory).
_NEAREST_BATCH = 65_536
#: Grid cells per tile at most in the lookup of the tile holding each point.
_CELLS_PER_TILE = 4


def expand_sources(sources: str | os.PathLike | Sequence[str | os.PathLike]) -> list[Path]:
    """Files of a list mixing files, folders (their LAS/LAZ files) and glob patterns."""
    if isinstance(sources, (str, os.PathLike)):
        sources = [sources]
    files: list[Path] = []
    for source in sources:
        path = Path(source)
        if path.is_dir():
            found = sorted(p for p in path.iterdir()
                           if p.suffix.lower() in _LIDAR_SUFFIXES and p.is_file())
            if not found:
                raise InputError(f"{path}: a folder without any *.las or *.laz file")
            files.extend(found)
        elif not path.exists() and glob.has_magic(os.fspath(source)):
            found = sorted(Path(p) for p in glob.glob(os.fspath(source), recursive=True)
                           if Path(p).is_file())
            if not found:
                raise InputError(f"{source}: the pattern matches no file")
            files.extend(found)
        else:  # a file; a missing one is reported by the header check
            files.append(path)
    return files


@dataclass(frozen=True)
class TileIndex:
    """The tiles of a survey as their headers describe them, one row per file.

    Built by :func:`index_tiles`.  Bounds are the headers' (trusted here, checked against
    the data when a tile is read), in the tiles' CRS and its units.

    Attributes
    ----------
    paths : tuple of str
        The files, in index order.
    header_bounds : (T, 6) float64
        ``xmin, ymin, zmin, xmax, ymax, zmax`` of each tile from its header, CRS units.
    point_count : (T,) int64
        Points each header announces.
    crs : pyproj.CRS
        The CRS all tiles share (the given one, or the one the files declare).

    Examples
    --------
    >>> index = TileIndex(("a.las", "b.las"),
    ...                   np.array([[0, 0, 0, 50, 50, 9], [50, 0, 0, 100, 50, 9.0]]),
    ...                   np.array([10, 12]), pyproj.CRS("EPSG:28992"))
    >>> index.bounds.tolist()
    [[0.0, 0.0, 50.0, 50.0], [50.0, 0.0, 100.0, 50.0]]
    >>> index.owner_of([[49.9, 1.0], [50.0, 1.0], [100.0, 1.0], [-3.0, 60.0]]).tolist()
    [0, 1, 1, 0]
    >>> index.tiles_intersecting((10, 10, 20, 20)).tolist(), index.neighbours(0, 5.0).tolist()
    ([0], [0, 1])
    """

    paths: tuple[str, ...]
    header_bounds: np.ndarray
    point_count: np.ndarray
    crs: pyproj.CRS

    def __post_init__(self) -> None:
        bounds = np.asarray(self.header_bounds, dtype=np.float64)
        n = len(self.paths)
        if n == 0:
            raise InputError("TileIndex: expected at least one tile, got none")
        if bounds.shape != (n, 6):
            raise InputError(f"TileIndex.header_bounds: expected an array of shape ({n}, 6), "
                             f"got {bounds.shape}")
        if not (np.isfinite(bounds).all() and (bounds[:, :3] <= bounds[:, 3:]).all()):
            bad = int(np.flatnonzero(~(np.isfinite(bounds).all(axis=1)
                                       & (bounds[:, :3] <= bounds[:, 3:]).all(axis=1)))[0])
            raise InputError(f"TileIndex.header_bounds: tile {bad} ({self.paths[bad]}): "
                             f"expected finite minima <= maxima, got {bounds[bad].tolist()}")
        count = np.asarray(self.point_count)
        if count.shape != (n,) or not np.issubdtype(count.dtype, np.integer):
            raise InputError(f"TileIndex.point_count: expected ({n},) integers, got "
                             f"{count.dtype} {count.shape}")
        object.__setattr__(self, "paths", tuple(str(p) for p in self.paths))
        object.__setattr__(self, "header_bounds", bounds)
        object.__setattr__(self, "point_count", count.astype(np.int64))

    def __len__(self) -> int:
        return len(self.paths)

    @property
    def bounds(self) -> np.ndarray:
        """(T, 4) float64 ``xmin, ymin, xmax, ymax`` of each tile, CRS units."""
        return self.header_bounds[:, [0, 1, 3, 4]]

    def tiles_intersecting(self, bbox: Sequence[float]) -> np.ndarray:
        """Indices (K,) int64, ascending, of the tiles whose bounds meet ``bbox``.

        ``bbox`` is ``(xmin, ymin, xmax, ymax)`` in CRS units.  Bounds are closed, as
        :func:`~pcassoc.io.lidar.read_lidar`'s ``bbox`` is: a tile that only touches the
        box is included, since its points on that edge are inside the box.
        """
        xmin, ymin, xmax, ymax = check_bbox(bbox)
        b = self.bounds
        return np.flatnonzero((b[:, 0] <= xmax) & (b[:, 2] >= xmin)
                              & (b[:, 1] <= ymax) & (b[:, 3] >= ymin)).astype(np.int64)

    def halo_bbox(self, i: int, halo_m: float) -> tuple[float, float, float, float]:
        """Tile ``i``'s bounds grown by ``halo_m`` (CRS units) on every side, as a bbox."""
        i = self._tile_number(i)
        try:
            halo = float(halo_m)
        except (TypeError, ValueError):
            raise InputError(f"halo_m: expected a distance in CRS units, got {halo_m!r}") from None
        if not (np.isfinite(halo) and halo >= 0):
            raise InputError(f"halo_m: expected a finite distance >= 0, got {halo_m!r}")
        xmin, ymin, xmax, ymax = self.bounds[i].tolist()
        return xmin - halo, ymin - halo, xmax + halo, ymax + halo

    def neighbours(self, i: int, halo_m: float) -> np.ndarray:
        """Indices (K,) int64, ascending, of the tiles meeting tile ``i`` grown by ``halo_m``.

        Tile ``i`` is among them: read these tiles with ``bbox=index.halo_bbox(i, halo_m)``
        to get tile ``i`` with its halo.
        """
        return self.tiles_intersecting(self.halo_bbox(i, halo_m))

    def owner_of(self, xy: np.ndarray) -> np.ndarray | int:
        """The tile that owns each point: one owner per point, whatever the bounds.

        A tile owns the points in ``[xmin, xmax) × [ymin, ymax)``.  Where tiles overlap,
        the lowest index wins; a point in no tile (in a gap, outside the survey, or on
        its outer top or right edge) goes to the nearest tile by distance to its bounds,
        again the lowest index on a tie.

        Parameters
        ----------
        xy : (N, 2) or (N, 3) array, or one (2,) or (3,) point
            Coordinates in the index's CRS units; a z column is ignored.

        Returns
        -------
        (N,) int64 array of tile indices, or an int for one point.
        """
        points = np.asarray(xy, dtype=np.float64)
        single = points.ndim == 1
        points = np.atleast_2d(points)
        if points.ndim != 2 or points.shape[1] not in (2, 3):
            raise InputError(f"owner_of: expected xy of shape (N, 2) or (N, 3), got "
                             f"{np.shape(xy)}")
        x, y = points[:, 0], points[:, 1]
        if not (np.isfinite(x).all() and np.isfinite(y).all()):
            raise InputError("owner_of: xy contains NaN or infinity")
        owner = np.full(len(points), -1, dtype=np.int64)
        if len(points):
            near = self.tiles_intersecting((x.min(), y.min(), x.max(), y.max()))
            found = _containing(self.bounds[near], x, y)
            owner[found >= 0] = near[found[found >= 0]]
        outside = np.flatnonzero(owner < 0)
        if len(outside):
            owner[outside] = _nearest(self.bounds, x[outside], y[outside])
        return int(owner[0]) if single else owner

    def _tile_number(self, i: int) -> int:
        try:
            number = operator.index(i)
        except TypeError:
            raise InputError(f"tile: expected a tile index, got {i!r}") from None
        if not 0 <= number < len(self):
            raise InputError(f"tile: expected an index 0 … {len(self) - 1}, got {number}")
        return number


def _grid_cells(b: np.ndarray):
    """A grid over boxes ``b`` (T, 4): about one cell per typical box, at most
    ``_CELLS_PER_TILE`` cells per box; ``cell(x, y)`` (N,) the flat cell of each point and
    (C + 1,) offsets into the (R,) boxes registered in each cell, ascending in each.

    A box is registered in every cell from its minima's to its maxima's; the cell of a
    coordinate is monotone in it, so a point inside a box falls in one of its cells."""
    lo, span = b[:, :2].min(axis=0), b[:, 2:].max(axis=0) - b[:, :2].min(axis=0)
    size = np.median(b[:, 2:] - b[:, :2], axis=0)
    n = np.where(size > 0, np.ceil(span / np.where(size > 0, size, 1.0)), 1.0).clip(1.0)
    if n.prod() > _CELLS_PER_TILE * len(b):
        n = np.floor(n * np.sqrt(_CELLS_PER_TILE * len(b) / n.prod())).clip(1.0)
    step = np.where(span / n > 0, span / n, 1.0)
    n = n.astype(np.int64)

    def cell(v: np.ndarray, axis: int) -> np.ndarray:
        return np.clip(np.floor((v - lo[axis]) / step[axis]), 0, n[axis] - 1).astype(np.int64)

    ix0, ix1, iy0, iy1 = cell(b[:, 0], 0), cell(b[:, 2], 0), cell(b[:, 1], 1), cell(b[:, 3], 1)
    wide = ix1 - ix0 + 1
    per = wide * (iy1 - iy0 + 1)
    box = np.repeat(np.arange(len(b)), per)
    k = np.arange(len(box)) - np.repeat(np.cumsum(per) - per, per)
    flat = ((np.repeat(iy0, per) + k // np.repeat(wide, per)) * n[0]
            + np.repeat(ix0, per) + k % np.repeat(wide, per))
    order = np.lexsort((box, flat))
    offsets = np.searchsorted(flat[order], np.arange(n[0] * n[1] + 1))
    return (lambda x, y: cell(y, 1) * n[0] + cell(x, 0)), offsets, box[order]


def _containing(b: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(N,) the lowest row of ``b`` (T, 4) whose box ``[xmin, xmax) × [ymin, ymax)`` holds
    each point (x, y), −1 for none: one pass over the points, a few boxes each."""
    owner = np.full(len(x), -1, dtype=np.int64)
    if not (len(x) and len(b)):
        return owner
    cell, offsets, boxes = _grid_cells(b)
    c = cell(x, y)
    first, count = offsets[c], offsets[c + 1] - offsets[c]
    todo, j = np.flatnonzero(count > 0), 0
    while len(todo):  # the j-th box of each point's cell, lowest rows first
        t = boxes[first[todo] + j]
        px, py = x[todo], y[todo]
        hit = (px >= b[t, 0]) & (px < b[t, 2]) & (py >= b[t, 1]) & (py < b[t, 3])
        owner[todo[hit]] = t[hit]
        j += 1
        todo = todo[~hit & (count[todo] > j)]
    return owner


def _nearest(b: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(N,) the row of ``b`` (T, 4) nearest each point (x, y) by distance to its closed
    box, the lowest row on a tie.

    The box of the nearest centre bounds the distance D; every box within D has its centre
    within D + the largest half-diagonal (with a margin for rounding), so the exact
    distances of those candidates decide, as over all boxes."""
    from scipy.spatial import cKDTree

    centre = (b[:, :2] + b[:, 2:]) / 2
    reach = float(np.hypot(*(b[:, 2:] - b[:, :2]).T).max()) / 2
    margin = 1e-6 * (1.0 + float(np.abs(b).max()) + float(np.abs([x, y]).max()))
    tree = cKDTree(centre)
    owner = np.empty(len(x), dtype=np.int64)

    def squared(t: np.ndarray, px: np.ndarray, py: np.ndarray) -> np.ndarray:
        dx = np.maximum(np.maximum(b[t, 0] - px, px - b[t, 2]), 0.0)
        dy = np.maximum(np.maximum(b[t, 1] - py, py - b[t, 3]), 0.0)
        return dx * dx + dy * dy

    for start in range(0, len(x), _NEAREST_BATCH):
        px, py = x[start:start + _NEAREST_BATCH], y[start:start + _NEAREST_BATCH]
        points = np.column_stack([px, py])
        bound = np.sqrt(squared(tree.query(points)[1], px, py))
        found = tree.query_ball_point(points, (bound + reach) * (1 + 1e-9) + margin)
        row = np.repeat(np.arange(len(px)), [len(f) for f in found])
        t = np.concatenate([np.asarray(f, dtype=np.int64) for f in found])
        order = np.lexsort((t, squared(t, px[row], py[row]), row))
        first = np.searchsorted(row[order], np.arange(len(px)))
        owner[start:start + len(px)] = t[order[first]]
    return owner


def index_tiles(sources: str | os.PathLike | Sequence[str | os.PathLike],
                crs: object | None = None) -> TileIndex:
    """Index LAS/LAZ tiles from their headers, without decoding any point.

    Runs the header checks of :func:`~pcassoc.io.lidar.read_lidar` (file, point count,
    one projected CRS for all), so a bad tile fails here, before any work is planned.

    Parameters
    ----------
    sources : path, folder, glob pattern, or a sequence of them
        Files; folders (their ``*.las`` and ``*.laz`` files, sorted by name); glob
        patterns (``"tiles/*.laz"``, ``"**"`` recursive; matches sorted by path).  The
        files are indexed in that order; each may appear once.
    crs : CRS-like, optional
        The tiles' CRS, overriding what the files declare (as in ``read_lidar``).

    Returns
    -------
    TileIndex

    Raises
    ------
    LidarFileError
        A file is missing, unreadable or empty, or its header bounds are not finite
        minima <= maxima.
    CrsError
        As in ``read_lidar``: no usable CRS, a geographic one, or tiles in different CRSs.
    InputError
        No file, a folder without LAS/LAZ files, a pattern matching nothing, a file twice.

    Examples
    --------
    >>> import tempfile, laspy
    >>> folder = Path(tempfile.mkdtemp())
    >>> for number, x0 in enumerate([85000.0, 85050.0]):
    ...     header = laspy.LasHeader(point_format=3, version="1.2")
    ...     header.add_crs(pyproj.CRS("EPSG:28992"))
    ...     las = laspy.LasData(header)
    ...     las.x, las.y, las.z = [x0, x0 + 49.99], [446000.0, 446049.99], [0.0, 9.0]
    ...     las.write(folder / f"tile_{number}.las")
    >>> index = index_tiles(folder)
    >>> [Path(p).name for p in index.paths], index.point_count.tolist()
    (['tile_0.las', 'tile_1.las'], [2, 2])
    >>> index.header_bounds[1].tolist()  # xmin, ymin, zmin, xmax, ymax, zmax
    [85050.0, 446000.0, 0.0, 85099.99, 446049.99, 9.0]
    >>> index.owner_of([[85049.992, 446010.0], [85060.0, 446010.0]]).tolist()  # in the gap: nearest
    [0, 1]
    """
    files, tiles = inspect_all(expand_sources(sources), crs, laz_backend(),
                                caller="index_tiles")
    bounds = np.array([np.concatenate([t.mins, t.maxs]) for t in tiles])
    for tile, row in zip(tiles, bounds):
        if not (np.isfinite(row).all() and (row[:3] <= row[3:]).all()):
            raise LidarFileError(
                f"{tile.path}: its header bounds (xmin, ymin, zmin, xmax, ymax, zmax) = "
                f"{row.tolist()} are not finite minima <= maxima; the tile cannot be "
                "indexed (rewrite its header, e.g. with PDAL or lasinfo -repair_bb)"
            )
    return TileIndex(tuple(str(p) for p in files), bounds,
                     np.array([t.point_count for t in tiles], dtype=np.int64), tiles[0].crs)
