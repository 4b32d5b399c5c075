"""What a failed tile job is: the one error policy of tiled runs, whatever the scheduler
(the "Errors" of :mod:`pcassoc.tiling`).

A tile's bad inputs (a :class:`~pcassoc.errors.PcassocError` or an :class:`OSError`), a
job out of memory and a Dask worker that died fail that tile; a lost Dask cluster stops
the run; anything else is a bug and is raised.
"""

from __future__ import annotations

import sys

from .errors import PcassocError
from .tile_cache import TileOutcome

__all__ = ["tile_failure"]


#: What a tile's bad inputs raise (module doc): that tile failed.
_INPUT_ERRORS = (PcassocError, OSError)


def _first_line(error: BaseException) -> str:
    text = str(error).splitlines()
    return text[0] if text and text[0] else type(error).__name__


def _detail(error: BaseException) -> str:
    """The error's type and the first line of its message (if any)."""
    return ": ".join([type(error).__name__, *str(error).splitlines()[:1]])


def _dask_errors() -> tuple[tuple[type, ...], tuple[type, ...]]:
    """Dask's exceptions for (a worker that died, the cluster lost); none before
    dask.distributed is imported (nothing can raise them then)."""
    if "distributed" not in sys.modules:
        return (), ()
    from distributed import KilledWorker
    from distributed.client import FutureCancelledError
    from distributed.comm import CommClosedError

    return (KilledWorker,), (FutureCancelledError, CommClosedError)


def tile_failure(job, error: Exception) -> TileOutcome | None:
    """The failed outcome of ``job`` (a :class:`pcassoc.tiling.TileJob`) whose run raised
    ``error``, or None when ``error`` is a bug (the caller re-raises it); the one error
    policy of every scheduler (module doc).

    Raises
    ------
    PcassocError
        When ``error`` says the Dask cluster is lost.
    """
    died, lost = _dask_errors()
    # first: a closed connection is an OSError too, but it is not the tile's
    if isinstance(error, lost):
        raise PcassocError(
            f"{job.tile}: the Dask cluster was lost while the tile ran ({_detail(error)}); "
            "no tile can run: a re-run computes the unfinished tiles") from error
    if isinstance(error, died):
        message = f"the worker running it died ({_detail(error)})"
    elif isinstance(error, MemoryError):
        message = f"out of memory ({_first_line(error)})"
    elif isinstance(error, _INPUT_ERRORS):  # the tile's name once (its report names it)
        message = _first_line(error).removeprefix(f"{job.tile}: ")
    else:
        return None
    return TileOutcome(job.number, job.tile, job.rows, error=message)
