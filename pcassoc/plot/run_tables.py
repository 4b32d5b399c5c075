"""Reader of the CSV tables of a run's output folder that a scene draws: ``links.csv``
(:func:`pcassoc.export.links.write_links`, with the ``ps_cxx … ps_czz`` covariance
columns) and the per-scatterer velocities of ``scatterers_deformation.csv`` or of a
velocity column of ``links.csv``.

Coordinates are those of the table (the run's projected CRS, metres), covariances m²,
velocities m/yr.  A malformed table is an :class:`~pcassoc.errors.InputError` naming the
file, row (counted from 1, the header being row 1) and column.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError
from ..formats.csv_table import read_csv_records
from ..types import COV6_TERMS
from .point_labels import SURFACE_LABELS

__all__ = ["DEFORMATION_CSV", "deformation_velocity", "links_velocity", "no_links_table",
           "read_links_csv"]

#: Per-scatterer deformation table another stage of a run may write.
DEFORMATION_CSV = "scatterers_deformation.csv"
#: Velocity columns accepted there (or in links.csv) and their factor to m/yr.
_VELOCITY_COLUMNS = {"velocity_m_per_yr": 1.0, "velocity_mm_per_yr": 1e-3}

_LINK_COLUMNS = ("ps_id", "status", "reason", "x", "y", "z", "facet_id", "object_id",
                 "surface", "bhattacharyya", "margin", "ps_x", "ps_y", "ps_z",
                 "ps_cxx", "ps_cxy", "ps_cxz", "ps_cyy", "ps_cyz", "ps_czz")


def _numbers(path: Path, header: list[str], rows: list[list[str]], name: str,
             empty_ok: np.ndarray, integer: bool = False) -> np.ndarray:
    """Column ``name`` as float64 (NaN for empty cells where ``empty_ok``) or int64."""
    column = header.index(name)
    out = np.full(len(rows), np.nan)
    for k, row in enumerate(rows):
        text = row[column]
        if text == "" and empty_ok[k]:
            continue
        try:
            value = float(text)
            if integer and value != int(value):
                raise ValueError
        except ValueError:
            expected = "an integer" if integer else "a number"
            raise InputError(f"{path}: row {k + 2}, column {name!r}: expected {expected}, "
                             f"got {text!r}") from None
        out[k] = value
    if integer:
        return np.where(np.isnan(out), -1, out).astype(np.int64)
    return out


def _read_table(path: Path) -> tuple[list[str], list[list[str]]]:
    """The header and the rows (lists of cell texts) of the CSV table ``path``."""
    # every record kept, blank lines too: a table pcassoc wrote has none, so one is an error
    rows = read_csv_records(path, encoding="utf-8",
                            not_found="not found (expected the table of a pcassoc run)",
                            also_unreadable=(OSError,))
    if not rows:
        raise InputError(f"{path}: empty file; expected a header line")
    header, body = rows[0], rows[1:]
    for k, row in enumerate(body):
        if len(row) != len(header):
            raise InputError(f"{path}: row {k + 2}: {len(row)} cells; the header has "
                             f"{len(header)}")
    return header, body


def no_links_table() -> dict[str, np.ndarray]:
    """:func:`read_links_csv`'s columns for a run without links (``pcassoc facets``)."""
    text = np.zeros(0, dtype=str)
    return {"ps_id": text, "status": text, "reason": text, "surface": text,
            "link_xyz": np.zeros((0, 3)), "ps_xyz": np.zeros((0, 3)),
            "ps_cov": np.zeros((0, 3, 3)), "facet_id": np.zeros(0, np.int64),
            "object_id": np.zeros(0, np.int64), "bhattacharyya": np.zeros(0),
            "margin": np.zeros(0), "header": list(_LINK_COLUMNS), "rows": []}


def read_links_csv(path: Path) -> dict[str, np.ndarray]:
    """The columns a scene takes from the ``links.csv`` at ``path``.

    Returns
    -------
    dict
        ``ps_id``, ``status``, ``reason``, ``surface`` ((N,) str; ``surface`` '' when
        unlinked), ``ps_xyz``, ``link_xyz`` ((N, 3) float64, m; ``link_xyz`` NaN when
        unlinked), ``ps_cov`` ((N, 3, 3) float64, m²), ``facet_id``, ``object_id``
        ((N,) int64, -1 when unlinked), ``bhattacharyya``, ``margin`` ((N,) float64,
        NaN when none), ``track`` ((N,) str, or None without a track column), and the
        table itself as ``header`` and ``rows``.
    """
    header, rows = _read_table(path)
    missing = [c for c in _LINK_COLUMNS if c not in header]
    if missing:
        raise InputError(f"{path}: missing column(s) {', '.join(missing)} (a links.csv of "
                         "an older pcassoc has no ps_c.. covariance columns: run link again)")

    def text(name):
        column = header.index(name)
        return np.array([row[column] for row in rows], dtype=str).reshape(len(rows))

    status = text("status")
    bad = ~np.isin(status, ("linked", "unlinked"))
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise InputError(f"{path}: row {row + 2}, column 'status': expected 'linked' or "
                         f"'unlinked', got {status[row]!r}")
    linked = status == "linked"
    never, unlinked = np.zeros(len(rows), bool), ~linked
    surface = text("surface")
    bad = linked & ~np.isin(surface, SURFACE_LABELS)
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise InputError(f"{path}: row {row + 2}, column 'surface': expected one of "
                         f"{', '.join(SURFACE_LABELS)}, got {surface[row]!r}")
    link_xyz = np.column_stack([_numbers(path, header, rows, c, unlinked) for c in "xyz"])
    link_xyz[unlinked] = np.nan
    ps_xyz = np.column_stack([_numbers(path, header, rows, f"ps_{c}", never) for c in "xyz"])
    cov6 = np.column_stack([_numbers(path, header, rows, c, never)
                            for c in _LINK_COLUMNS[-6:]])
    cov = np.empty((len(rows), 3, 3))
    for k, (i, j) in enumerate(COV6_TERMS):
        cov[:, i, j] = cov[:, j, i] = cov6[:, k]
    return {
        "ps_id": text("ps_id"), "status": status, "reason": text("reason"),
        "link_xyz": link_xyz.reshape(len(rows), 3), "ps_xyz": ps_xyz.reshape(len(rows), 3),
        "ps_cov": cov,
        "facet_id": np.where(linked, _numbers(path, header, rows, "facet_id", unlinked,
                                              True), -1),
        "object_id": np.where(linked, _numbers(path, header, rows, "object_id", unlinked,
                                               True), -1),
        "surface": np.where(linked, surface, ""),
        "bhattacharyya": _numbers(path, header, rows, "bhattacharyya", unlinked),
        "margin": _numbers(path, header, rows, "margin", np.ones(len(rows), bool)),
        "track": text("track") if "track" in header else None,
        "header": header, "rows": rows,
    }


def _velocity_column(path: Path, header: list[str]) -> tuple[str, float] | None:
    """The velocity column of ``header`` and its factor to m/yr; None when none."""
    found = [(name, factor) for name, factor in _VELOCITY_COLUMNS.items() if name in header]
    if len(found) > 1:
        raise InputError(f"{path}: both {found[0][0]!r} and {found[1][0]!r}; expected one "
                         "velocity column")
    return found[0] if found else None


def deformation_velocity(path: Path, ids: np.ndarray) -> np.ndarray:
    """(N,) velocity, m/yr, of scatterers ``ids`` ((N,) str) in the deformation table
    ``path`` (columns ``ps_id`` or ``id`` and one velocity column); NaN where absent."""
    header, rows = _read_table(path)
    id_column = next((c for c in ("ps_id", "id") if c in header), None)
    velocity = _velocity_column(path, header)
    if id_column is None or velocity is None:
        raise InputError(f"{path}: expected a 'ps_id' column and one of "
                         f"{', '.join(_VELOCITY_COLUMNS)}; got {', '.join(header)}")
    name, factor = velocity
    values = _numbers(path, header, rows, name, np.ones(len(rows), bool)) * factor
    column = header.index(id_column)
    row_of = {}
    for k, row in enumerate(rows):
        if row[column] in row_of:
            raise InputError(f"{path}: row {k + 2}: scatterer {row[column]!r} appears "
                             "twice")
        row_of[row[column]] = k
    out = np.full(len(ids), np.nan)
    for i, ps_id in enumerate(ids.tolist()):
        if ps_id in row_of:
            out[i] = values[row_of[ps_id]]
    return out


def links_velocity(path: Path, links: dict) -> np.ndarray | None:
    """(N,) velocity, m/yr, of a velocity column of the links table ``path`` (as read by
    :func:`read_links_csv`), else None."""
    velocity = _velocity_column(path, links["header"])
    if velocity is None:
        return None
    name, factor = velocity
    return _numbers(path, links["header"], links["rows"], name,
                    np.ones(len(links["ps_id"]), bool)) * factor
