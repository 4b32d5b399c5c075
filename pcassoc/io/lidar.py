"""Read LAS/LAZ tiles into :class:`~pcassoc.types.Points`.

laspy does the decoding (LAS 1.0-1.4, point formats 0-10; LAZ through the lazrs
backend, in parallel; COPC files are valid LAZ and read as such).  This module adds what
pcassoc needs around it: a CRS for every tile (from the file's WKT or GeoTIFF records, or
the user's), one CRS for all tiles, coordinates in float64 from the integer records and
their scale and offset, bounds computed from the data (headers can be wrong), and one
clear :class:`~pcassoc.errors.LidarFileError` per unreadable file.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import laspy
import numpy as np
import pyproj
from tqdm import tqdm

from ..constants import DEFAULT_LIDAR_SIGMA_M
from ..errors import CrsError, InputError, LidarFileError
from ..geodesy import crs_from_user_input, require_projected
from ..types import Points

__all__ = ["read_lidar"]

log = logging.getLogger(__name__)

#: LAS point record sizes start at 20 bytes; the header is at least 227 bytes.
_LAS_SIGNATURE = b"LASF"


def _laz_backend() -> tuple[laspy.LazBackend, ...]:
    available = laspy.LazBackend.detect_available()
    for backend in (laspy.LazBackend.LazrsParallel, laspy.LazBackend.Lazrs):
        if backend in available:
            return (backend,)
    return tuple(available)


def _file_crs(header: laspy.LasHeader, path: Path) -> pyproj.CRS | None:
    """The CRS a file declares, None if it has none; CrsError if it is unreadable."""
    try:
        crs = header.parse_crs()
    except (pyproj.exceptions.CRSError, ValueError, laspy.errors.LaspyException) as error:
        raise CrsError(
            f"{path}: the file's coordinate system record cannot be read ({error}); "
            "pass the CRS the data are in with --lidar-crs (Python: crs=...)"
        ) from None
    return crs


def _read_one(
    path: Path,
    user_crs: pyproj.CRS | None,
    classes: np.ndarray | None,
    bbox: tuple[float, float, float, float] | None,
) -> tuple[np.ndarray, np.ndarray, pyproj.CRS]:
    if not path.exists():
        raise LidarFileError(f"{path}: no such file")
    if path.is_dir():
        raise LidarFileError(f"{path}: is a folder, expected a LAS/LAZ file")
    with open(path, "rb") as handle:
        signature = handle.read(4)
    if signature != _LAS_SIGNATURE:
        raise LidarFileError(
            f"{path}: not a LAS/LAZ file (it does not start with 'LASF', got {signature!r})"
        )
    try:
        with laspy.open(path, laz_backend=_laz_backend()) as reader:
            header = reader.header
            file_crs = _file_crs(header, path) if user_crs is None else None
            if header.point_count == 0:
                raise LidarFileError(f"{path}: the tile contains no points")
            record = reader.read_points(header.point_count)
    except LidarFileError:
        raise
    except CrsError:
        raise
    except (laspy.errors.LaspyException, OSError, ValueError, RuntimeError, EOFError) as error:
        raise LidarFileError(f"{path}: cannot read the LAS/LAZ data ({error})") from None
    if len(record) != header.point_count:
        raise LidarFileError(
            f"{path}: truncated: the header announces {header.point_count} points, "
            f"the file holds {len(record)}"
        )
    crs = user_crs if user_crs is not None else file_crs
    if crs is None:
        raise CrsError(
            f"{path}: the tile has no coordinate system record; pass the CRS it is in "
            "with --lidar-crs (Python: crs=...), e.g. EPSG:7415 for AHN tiles (RD New + NAP)"
        )
    require_projected(crs, str(path))
    # scale and offset applied in float64: no precision lost at national-grid coordinates
    xyz = np.column_stack([
        record.X * header.scales[0] + header.offsets[0],
        record.Y * header.scales[1] + header.offsets[1],
        record.Z * header.scales[2] + header.offsets[2],
    ]).astype(np.float64, copy=False)
    classification = np.asarray(record.classification, dtype=np.uint8)
    keep = np.ones(len(xyz), dtype=bool)
    if classes is not None:
        keep &= np.isin(classification, classes)
    if bbox is not None:
        xmin, ymin, xmax, ymax = bbox
        keep &= (xyz[:, 0] >= xmin) & (xyz[:, 0] <= xmax) & (xyz[:, 1] >= ymin) & (
            xyz[:, 1] <= ymax
        )
    if not np.isfinite(xyz).all():
        raise LidarFileError(f"{path}: coordinates contain NaN or infinity")
    return xyz[keep], classification[keep], crs


def read_lidar(
    paths: str | Path | Sequence[str | Path],
    crs: object | None = None,
    classes: Iterable[int] | None = None,
    bbox: tuple[float, float, float, float] | None = None,
    sigma_m: float = DEFAULT_LIDAR_SIGMA_M,
    sigma_by_class: Mapping[int, float] | None = None,
    progress: bool = False,
) -> Points:
    """Read one or more LAS/LAZ tiles into one :class:`Points`.

    Parameters
    ----------
    paths : path or sequence of paths
        LAS or LAZ files (LAS 1.0-1.4, point formats 0-10, COPC read as LAZ).
    crs : CRS-like, optional
        The CRS of the tiles (anything pyproj accepts, e.g. ``"EPSG:7415"``); overrides
        what the files declare.  Needed for tiles without a CRS record (AHN).
    classes : iterable of int, optional
        ASPRS classes to keep (e.g. ``[2, 6]``); all by default.
    bbox : (xmin, ymin, xmax, ymax), optional
        Keep points inside this box, in the tiles' CRS (metres).
    sigma_m : float
        1-sigma precision of every point, metres (the paper: 0.1 m).
    sigma_by_class : mapping of int to float, optional
        Per-class precision overriding ``sigma_m``.
    progress : bool
        Progress bar over tiles on stderr.

    Returns
    -------
    Points
        (N, 3) float64 coordinates in the tiles' CRS, classes, sigmas, tile index.

    Raises
    ------
    LidarFileError
        A file is missing, not LAS/LAZ, truncated, corrupt or empty.
    CrsError
        A tile has no or an unreadable CRS and none was given, is geographic, or the tiles
        are in different CRSs.
    InputError
        No point is left after the class and bbox filters.

    Examples
    --------
    >>> points = read_lidar(["ahn_2386_9702.laz"], crs="EPSG:7415")  # doctest: +SKIP
    >>> points.xyz.shape  # doctest: +SKIP
    (43536, 3)
    """
    if isinstance(paths, (str, Path)):
        paths = [paths]
    paths = [Path(p) for p in paths]
    if not paths:
        raise InputError("read_lidar: no LiDAR file given")
    if not (sigma_m > 0 and np.isfinite(sigma_m)):
        raise InputError(f"sigma_m: expected a precision > 0 m, got {sigma_m}")
    user_crs = crs_from_user_input(crs, "--lidar-crs") if crs is not None else None
    wanted = np.asarray(sorted(set(int(c) for c in classes)), dtype=np.uint8) if classes else None
    xyz_parts, class_parts, tile_parts = [], [], []
    tiles_crs: pyproj.CRS | None = None
    first_path: Path | None = None
    for number, path in enumerate(tqdm(paths, desc="reading tiles", unit="tile",
                                       disable=not progress or len(paths) < 2)):
        xyz, classification, tile_crs = _read_one(path, user_crs, wanted, bbox)
        if tiles_crs is None:
            tiles_crs, first_path = tile_crs, path
        elif not tile_crs.equals(tiles_crs, ignore_axis_order=True):
            raise CrsError(
                f"tiles in different CRSs: {first_path} is in {tiles_crs.name!r}, {path} in "
                f"{tile_crs.name!r}; reproject them to one CRS first"
            )
        log.info("%s: %d points", path, len(xyz))
        xyz_parts.append(xyz)
        class_parts.append(classification)
        tile_parts.append(np.full(len(xyz), number, dtype=np.int32))
    xyz = np.concatenate(xyz_parts)
    if len(xyz) == 0:
        raise InputError(
            f"no points left in {', '.join(map(str, paths))} after the class/bbox filters"
        )
    classification = np.concatenate(class_parts)
    sigma = np.full(len(xyz), float(sigma_m))
    for code, value in (sigma_by_class or {}).items():
        if not (value > 0 and np.isfinite(value)):
            raise InputError(f"sigma for class {code}: expected a precision > 0 m, got {value}")
        sigma[classification == int(code)] = float(value)
    return Points(xyz, classification, sigma, np.concatenate(tile_parts),
                  tuple(str(p) for p in paths), tiles_crs)
