"""The fixed fields of a LAS/LAZ header, checked against the file's size before laspy
reads the file.

laspy trusts the counts and offsets of the header and of the variable-length records, and
lazrs sizes its buffers from the LAZ records and chunk table (aborting the whole process
when an allocation fails), so a corrupt number there must become a
:class:`~pcassoc.errors.LidarFileError` before either sees it.
"""

from __future__ import annotations

import struct
from pathlib import Path

from ..errors import LidarFileError

__all__ = ["check_raw_header"]

#: Sizes fixed by the LAS specification (1.0-1.4), bytes.
_MIN_HEADER_SIZE = 227
_LAS14_HEADER_SIZE = 375
_VLR_HEADER_SIZE = 54
_EVLR_HEADER_SIZE = 60
#: Largest fixed LAZ chunk accepted beyond the file's point count (laszip writes 50 000).
_MAX_CHUNK_POINTS = 10_000_000


def check_raw_header(path: Path) -> bool:
    """Validate the fixed LAS header fields laspy trusts; return True for LAZ.

    laspy reads the variable-length records before any check, so a corrupt count there
    could make it loop or allocate without bound (lazrs even aborts the process); these
    few checks against the file size turn that into a :class:`LidarFileError`.
    """
    size = path.stat().st_size
    with open(path, "rb") as handle:
        head = handle.read(_LAS14_HEADER_SIZE)
    if head[:4] != b"LASF":
        raise LidarFileError(
            f"{path}: not a LAS/LAZ file: expected the signature 'LASF' at the start, "
            f"found {head[:4]!r}"
        )
    if len(head) < _MIN_HEADER_SIZE:
        raise LidarFileError(
            f"{path}: truncated: the file has {size} bytes, a LAS header alone needs "
            f"{_MIN_HEADER_SIZE}"
        )
    major, minor = head[24], head[25]
    if major != 1 or minor > 4:
        raise LidarFileError(f"{path}: LAS version {major}.{minor}: expected 1.0 … 1.4")
    header_size, offset, n_vlrs = struct.unpack_from("<HII", head, 94)
    point_format = head[104] & 0x3F
    if point_format > 10:
        raise LidarFileError(f"{path}: point format {point_format}: expected 0 … 10")
    if not _MIN_HEADER_SIZE <= header_size <= offset <= size:
        raise LidarFileError(
            f"{path}: corrupt or truncated header: header size {header_size} and point "
            f"data offset {offset} do not fit a file of {size} bytes"
        )
    if n_vlrs * _VLR_HEADER_SIZE > offset - header_size:
        raise LidarFileError(
            f"{path}: corrupt header: {n_vlrs} variable-length records cannot fit in the "
            f"{offset - header_size} bytes before the point data"
        )
    if minor >= 4 and header_size >= _LAS14_HEADER_SIZE and len(head) >= _LAS14_HEADER_SIZE:
        evlr_start, n_evlrs = struct.unpack_from("<QI", head, 235)
        if n_evlrs:
            _check_evlrs(path, evlr_start, n_evlrs, size)
    # LAZ sets bit 7 of the point format (old writers bit 6)
    compressed = bool(head[104] & 0xC0)
    if compressed:
        point_count = struct.unpack_from("<I", head, 107)[0]
        if minor >= 4 and len(head) >= _LAS14_HEADER_SIZE:
            point_count = max(point_count, struct.unpack_from("<Q", head, 247)[0])
        _check_laszip_record(path, header_size, n_vlrs, offset, point_count)
        _check_chunk_table(path, offset, size)
    return compressed


def _check_evlrs(path: Path, start: int, count: int, size: int) -> None:
    """Check that the extended records (LAS 1.4) lie inside the file."""
    if start > size or count * _EVLR_HEADER_SIZE > size - start:
        raise LidarFileError(
            f"{path}: corrupt or truncated: {count} extended records announced at byte "
            f"{start}, the file has {size} bytes"
        )
    position = start
    with open(path, "rb") as handle:
        for number in range(count):
            handle.seek(position + 20)
            (length,) = struct.unpack("<Q", handle.read(8))
            position += _EVLR_HEADER_SIZE + length
            if position > size:
                raise LidarFileError(
                    f"{path}: corrupt or truncated: extended record {number + 1} of {count} "
                    f"ends at byte {position}, the file has {size} bytes"
                )


def _check_laszip_record(path: Path, header_size: int, n_vlrs: int, offset: int,
                         point_count: int) -> None:
    """Find the laszip VLR and check its chunk size (lazrs allocates from it)."""
    with open(path, "rb") as handle:
        handle.seek(header_size)
        vlrs = handle.read(offset - header_size)
    position = 0
    for _ in range(n_vlrs):
        if position + _VLR_HEADER_SIZE > len(vlrs):
            break
        user_id, record_id, length = struct.unpack_from("<16sHH", vlrs, position + 2)
        data = position + _VLR_HEADER_SIZE
        if user_id.rstrip(b"\0") == b"laszip encoded" and record_id == 22204:
            if data + 16 > len(vlrs):
                break
            (chunk_size,) = struct.unpack_from("<I", vlrs, data + 12)
            # 0xFFFFFFFF: variable-size chunks (COPC); a fixed chunk larger than the
            # whole file and than any writer's choice is corrupt
            if chunk_size != 0xFFFFFFFF and chunk_size > max(point_count, _MAX_CHUNK_POINTS):
                raise LidarFileError(
                    f"{path}: corrupt LAZ file: chunks of {chunk_size} points announced "
                    f"for {point_count} points"
                )
            return
        position = data + length
    raise LidarFileError(
        f"{path}: corrupt LAZ file: the point format is compressed but no complete "
        "'laszip encoded' record precedes the point data"
    )


def _check_chunk_table(path: Path, offset: int, size: int) -> None:
    """Check the LAZ chunk table's position and chunk count against the file size.

    lazrs sizes its buffers from these numbers and aborts the whole process when an
    allocation fails, so a corrupt table must be caught before lazrs sees it.
    """
    with open(path, "rb") as handle:
        handle.seek(offset)
        raw = handle.read(8)
        if len(raw) < 8:
            raise LidarFileError(f"{path}: truncated: the LAZ point data is missing")
        (table,) = struct.unpack("<q", raw)
        if table == -1:  # written by a non-seeking writer; the position is at the end
            return
        if not offset + 8 <= table <= size - 8:
            raise LidarFileError(
                f"{path}: corrupt or truncated LAZ file: its chunk table is announced at "
                f"byte {table}, the point data spans bytes {offset} … {size}"
            )
        handle.seek(table)
        _version, n_chunks = struct.unpack("<II", handle.read(8))
    # every chunk holds at least one compressed byte
    if n_chunks > size - offset:
        raise LidarFileError(
            f"{path}: corrupt LAZ file: its chunk table announces {n_chunks} chunks in "
            f"{size - offset} bytes of point data"
        )
