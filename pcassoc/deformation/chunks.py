"""Row chunks of the (N, T) series matrices: memory grows with the chunk, not with N."""

from __future__ import annotations

__all__ = ["CELLS_PER_CHUNK", "row_chunks"]

#: Matrix cells (rows × epochs) processed at a time.
CELLS_PER_CHUNK = 4_000_000


def row_chunks(n_rows: int, n_epochs: int) -> list[slice]:
    """Consecutive row slices covering 0 … n_rows, each of at most :data:`CELLS_PER_CHUNK`
    cells of a (n_rows, n_epochs) matrix (at least one row each)."""
    step = max(1, CELLS_PER_CHUNK // max(1, n_epochs))
    return [slice(start, min(start + step, n_rows)) for start in range(0, n_rows, step)]
