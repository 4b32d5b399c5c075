"""Atomic file writes: a file appears complete at its final path, or not at all.

Everything pcassoc writes goes through :func:`atomic_path`: the content is written to a
hidden temporary file in the *same directory* as the target (so the final rename never
crosses a file system), flushed to disk, and moved over the target with
:func:`os.replace`, which is atomic on POSIX and Windows.  A reader therefore sees either
the old file or the new one, never a half-written one; when writing fails, the temporary
file is removed and the target is left as it was.
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import os
from collections.abc import Iterator
from pathlib import Path

from ..errors import InputError

__all__ = ["atomic_path", "atomic_write_text", "check_output_dir", "check_output_file",
           "temp_path_for"]

logger = logging.getLogger(__name__)

# Distinguishes two temporary files for the same target within one process (threads).
_sequence = itertools.count()


def temp_path_for(final_path: str | os.PathLike[str]) -> Path:
    """The temporary path :func:`atomic_path` uses for ``final_path``.

    ``.{name}.tmp-{pid}-{n}`` in the directory of ``final_path``: hidden, tied to this
    process id (so a left-over file after a crash names the process that left it) and to a
    per-process counter ``n`` (so two threads writing the same target do not collide).

    Examples
    --------
    >>> temp_path_for("/data/out/facets.csv").name.startswith(".facets.csv.tmp-")
    True
    """
    final = Path(final_path)
    return final.with_name(f".{final.name}.tmp-{os.getpid()}-{next(_sequence)}")


def _fsync_file(path: Path) -> None:
    with open(path, "rb") as handle:
        os.fsync(handle.fileno())


def _fsync_directory(directory: Path) -> None:
    # Makes the rename itself durable; not possible on every platform (Windows), where a
    # failure here costs only durability across a power cut, never atomicity.
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(final_path: str | os.PathLike[str], *, durable: bool = True) -> Iterator[Path]:
    """Yield a temporary path to write; move it to ``final_path`` on success.

    Parameters
    ----------
    final_path : path-like
        Where the file should end up.  Its directory must exist.
    durable : bool
        Flush the temporary file (and, after the rename, its directory) to disk, so the
        new content survives a power cut.  ``False`` skips the ``fsync`` calls.

    Yields
    ------
    pathlib.Path
        A path in the same directory as ``final_path`` (see :func:`temp_path_for`).  The
        body of the ``with`` block must create a file there.

    Raises
    ------
    FileNotFoundError
        When the directory of ``final_path`` does not exist, or the block finished
        without creating the temporary file.

    Notes
    -----
    When the block raises, the temporary file is deleted, ``final_path`` is untouched
    (an existing file keeps its old content) and the exception propagates.

    Examples
    --------
    >>> import tempfile
    >>> folder = Path(tempfile.mkdtemp())
    >>> with atomic_path(folder / "a.txt") as tmp:
    ...     _ = tmp.write_text("hello")
    >>> (folder / "a.txt").read_text()
    'hello'
    >>> sorted(p.name for p in folder.iterdir())
    ['a.txt']
    """
    final = Path(final_path)
    if not final.parent.is_dir():
        raise FileNotFoundError(
            f"cannot write {final}: its folder {final.parent} does not exist"
        )
    tmp = temp_path_for(final)
    try:
        yield tmp
        if not tmp.is_file():
            raise FileNotFoundError(
                f"cannot write {final}: the writer did not create the temporary file {tmp}"
            )
        if durable:
            _fsync_file(tmp)
        os.replace(tmp, final)
    except BaseException:
        # Also on KeyboardInterrupt: never leave a temporary file behind.
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)
        raise
    if durable:
        _fsync_directory(final.parent)
    logger.debug("wrote %s", final)


def atomic_write_text(
    path: str | os.PathLike[str], text: str, *, encoding: str = "utf-8", durable: bool = True
) -> Path:
    """Write ``text`` to ``path`` atomically, verbatim (no newline translation).

    Returns
    -------
    pathlib.Path
        ``path``.

    Examples
    --------
    >>> import tempfile
    >>> target = Path(tempfile.mkdtemp()) / "note.txt"
    >>> atomic_write_text(target, "a\\nb\\n").read_text()
    'a\\nb\\n'
    """
    final = Path(path)
    with atomic_path(final, durable=durable) as tmp:
        with open(tmp, "w", encoding=encoding, newline="") as handle:
            handle.write(text)
    return final


def _nearest_existing(path: Path) -> Path:
    for candidate in (path, *path.absolute().parents):
        if candidate.exists():
            return candidate
    return Path("/")


def check_output_dir(path: str | os.PathLike[str]) -> Path:
    """Refuse, before any work, an output folder that could not be written: a path that
    exists and is not a folder, a folder this process may not write in, or a new folder
    under one it may not create it in (nothing is created here: a run refused later
    leaves no empty folder behind)."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise InputError(f"{path}: the output folder (--out) exists and is not a folder")
    base = _nearest_existing(path)
    if not base.is_dir():
        raise InputError(f"{path}: the output folder (--out) cannot be made: {base} is "
                         "not a folder")
    if not os.access(base, os.W_OK | os.X_OK):
        what = "folder" if base == path else f"folder cannot be made in {base}, which"
        raise InputError(f"{path}: the output {what} is not writable (--out)")
    return path


def check_output_file(path: str | os.PathLike[str]) -> Path:
    """Refuse, before any work, an output file (--out) that could not be written: a
    folder, or a file in a folder that cannot be written or made."""
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{path}: the output file (--out) is a folder")
    if path.exists() and not os.access(path, os.W_OK):
        raise InputError(f"{path}: the output file (--out) is not writable")
    base = _nearest_existing(path.parent if str(path.parent) else Path("."))
    if not base.is_dir() or not os.access(base, os.W_OK | os.X_OK):
        raise InputError(f"{path}: the output file (--out) cannot be written in {base}")
    return path
