"""IONEX global ionosphere maps (vertical TEC), read and interpolated (docs/radar.md).

IONEX 1.0 (Schaer, Gurtner & Feltens 1998) is the exchange format of the IGS analysis
centres' global TEC maps (e.g. CODE's ``CODG``, the IGS's ``IGSG``; one file per day, maps
every 1–2 h on a 2.5° × 5° grid).  No maintained Python reader is on the package index
(georinex reads RINEX observation and navigation files only), hence this one.

What is read: the header's ``EXPONENT``, ``HGT1 / HGT2 / DHGT`` (the thin shell's height)
and ``BASE RADIUS``, and every ``START OF TEC MAP`` … ``END OF TEC MAP`` block with its
``EPOCH OF CURRENT MAP`` and ``LAT/LON1/LON2/DLON/H`` rows (values in units of
10^EXPONENT TECU; 9999 is no value).  RMS and height maps are skipped.

The maps are returned as :class:`pcassoc.sar.corrections.tec_maps.TecMaps`, which
interpolates them; the reader sits beside that model, on the radar side, because it
returns it.
"""

from __future__ import annotations

import gzip
import os
from pathlib import Path

import numpy as np

from ...errors import InputError
from .tec_maps import TecMaps

__all__ = ["read_ionex"]

_NO_VALUE = 9999


def _lines(path: Path) -> list[str]:
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise InputError(f"{path}: IONEX file not found") from None
    except OSError as error:
        raise InputError(f"{path}: cannot read ({error.strerror})") from None
    if raw[:2] == b"\x1f\x8b":
        raw = gzip.decompress(raw)
    return raw.decode("ascii", errors="replace").splitlines()


def _read_one(path: Path) -> tuple[list, np.ndarray, np.ndarray, list, float, float]:
    lines = _lines(path)
    exponent, height_m, radius_m = -1, None, 6371e3
    n = 0
    try:
        while n < len(lines):
            line = lines[n]
            label = line[60:].strip()
            n += 1
            if label == "EXPONENT":
                exponent = int(line[:6])
            elif label == "HGT1 / HGT2 / DHGT":
                height_m = float(line[2:8]) * 1e3
            elif label == "BASE RADIUS":
                radius_m = float(line[2:8]) * 1e3
            elif label == "END OF HEADER":
                break
        else:
            raise InputError(f"{path}: not an IONEX file (no END OF HEADER)")
        if height_m is None:
            raise InputError(f"{path}: IONEX header without HGT1 / HGT2 / DHGT")
        epochs, maps, lats, lons = [], [], None, None
        while n < len(lines):
            label = lines[n][60:].strip()
            if label != "START OF TEC MAP":
                n += 1
                continue
            n += 1
            epoch_line = lines[n]
            if epoch_line[60:].strip() != "EPOCH OF CURRENT MAP":
                raise InputError(f"{path}: line {n + 1}: expected EPOCH OF CURRENT MAP")
            y, mo, d, h, mi, s = (int(v) for v in epoch_line[:36].split())
            epochs.append(np.datetime64(f"{y:04d}-{mo:02d}-{d:02d}T{h:02d}:{mi:02d}:{s:02d}",
                                        "ns"))
            n += 1
            rows, row_lats = [], []
            while lines[n][60:].strip() != "END OF TEC MAP":
                head = lines[n]
                if head[60:].strip() != "LAT/LON1/LON2/DLON/H":
                    raise InputError(f"{path}: line {n + 1}: expected LAT/LON1/LON2/DLON/H")
                lat, lon1, lon2, dlon = (float(head[2 + 6 * k:8 + 6 * k]) for k in range(4))
                count = int(round((lon2 - lon1) / dlon)) + 1
                values: list[int] = []
                n += 1
                while len(values) < count:
                    values += [int(v) for v in lines[n].split()]
                    n += 1
                rows.append(values[:count])
                row_lats.append(lat)
                if lons is None:
                    lons = lon1 + dlon * np.arange(count)
            n += 1
            grid = np.array(rows, dtype=np.float64)
            grid[grid == _NO_VALUE] = np.nan
            grid *= 10.0 ** exponent
            order = np.argsort(row_lats)
            lats = np.array(row_lats)[order]
            maps.append(grid[order])
    except InputError:
        raise
    except (ValueError, IndexError):
        raise InputError(f"{path}: malformed IONEX near line {n + 1}") from None
    if not maps:
        raise InputError(f"{path}: no TEC map in the file")
    if lons[0] > lons[-1]:
        lons = lons[::-1]
        maps = [m[:, ::-1] for m in maps]
    return epochs, lats, lons, maps, height_m, radius_m


def read_ionex(paths: str | os.PathLike[str] | list) -> TecMaps:
    """Read one or more IONEX files (``.YYi``, ``.INX``, gzipped or not) of one grid.

    Maps of several files (consecutive days) are merged in time; a map epoch present in two
    files (a day's last and the next day's first) is kept once.
    """
    paths = [Path(p) for p in (paths if isinstance(paths, (list, tuple)) else [paths])]
    if not paths:
        raise InputError("ionex: give at least one IONEX file")
    epochs, maps, grid = [], [], None
    for path in paths:
        e, lats, lons, m, height, radius = _read_one(path)
        if grid is None:
            grid = (lats, lons, height, radius)
        elif not (np.array_equal(grid[0], lats) and np.array_equal(grid[1], lons)
                  and grid[2] == height):
            raise InputError(f"{path}: its grid differs from {paths[0]}'s")
        epochs += e
        maps += m
    times = np.array(epochs, dtype="datetime64[ns]")
    times, first = np.unique(times, return_index=True)
    tec = np.stack([maps[k] for k in first])
    return TecMaps(times, grid[0], grid[1], tec, grid[2], grid[3],
                     ", ".join(str(p) for p in paths))
