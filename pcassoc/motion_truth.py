"""Each object's east and up from its tracks, against a known motion (planted in a
simulation, or measured by levelling or GNSS).

The known motion is a CSV table ``object_id, east_m_per_yr, up_m_per_yr`` (other columns,
e.g. ``north_m_per_yr`` or ``kind``, are ignored) of the *true* objects: the ids of the
truth scene the run is scored against.  Each object pcassoc found is compared with the
true object most of its linked scatterers come from; the ground (object −1) with the
true ground (−1).  The report gives, per object, the estimate ± its standard error, the
known value and the normalised error z = (estimate − known) / standard error, and how many
objects are within three standard errors.
"""

from __future__ import annotations

import os

import numpy as np

from .errors import InputError
from .formats.csv_table import finite_cell, read_csv_dicts

__all__ = ["MOTION_TRUTH_COLUMNS", "motion_truth_report", "read_motion_truth"]

MOTION_TRUTH_COLUMNS = ("object_id", "east_m_per_yr", "up_m_per_yr")


def read_motion_truth(path: str | os.PathLike[str]) -> dict[int, tuple[float, float]]:
    """True object id → (east, up) m/yr from the CSV ``path`` (see the module doc)."""
    header, rows = read_csv_dicts(path)
    missing = [c for c in MOTION_TRUTH_COLUMNS if c not in header]
    if missing:
        raise InputError(f"{path}: missing column(s) {', '.join(missing)}; expected "
                         f"{', '.join(MOTION_TRUTH_COLUMNS)}")
    motion = {}
    for k, row in enumerate(rows, start=2):
        try:
            object_id = int(str(row["object_id"]).strip())
        except ValueError:
            raise InputError(f"{path}: row {k}, column object_id: expected an integer id, "
                             f"got {row['object_id']!r}") from None
        if object_id in motion:
            raise InputError(f"{path}: row {k}: object {object_id} appears twice")
        motion[object_id] = (finite_cell(path, k, "east_m_per_yr", row["east_m_per_yr"]),
                             finite_cell(path, k, "up_m_per_yr", row["up_m_per_yr"]))
    return motion


def _true_object_of(result, true_object: np.ndarray) -> dict[int, int]:
    """pcassoc object id → the true object most of its members come from."""
    member = result.object_group >= 0
    found = np.asarray(result.links.object_id, dtype=np.int64)[member]
    true = np.asarray(true_object, dtype=np.int64)[member]
    out = {}
    for obj in np.unique(found):
        values, counts = np.unique(true[found == obj], return_counts=True)
        out[int(obj)] = int(values[np.argmax(counts)])  # ties: the lowest id
    return out


def motion_truth_report(result, true_object: np.ndarray,
                        known: dict[int, tuple[float, float]]) -> str:
    """Lines comparing the east and up of ``result`` (an ObjectDeformation with its
    motion) with ``known`` motion of true objects; ``true_object`` (N,) the true object
    of each scatterer, in link order."""
    motion = result.motion
    rows = [g for g in result.object_rows() if np.isfinite(motion.up_m_per_yr[g])]
    if not rows:
        return "east and up against the known motion: no object has two tracks"
    true_of = _true_object_of(result, true_object)
    lines = ["east and up (mm/yr) against the known motion, z = (estimate - known) / "
             "standard error:",
             f"    {'object':<14} {'true':>5}   {'up ± se (known)':<21} {'z':>5}   "
             f"{'east ± se (known)':<21} {'z':>5}"]
    within = {"up": 0, "east": 0}
    compared = 0
    for g in rows:
        obj = int(result.object_id[g])
        true = true_of.get(obj)
        if true not in known:
            continue
        compared += 1
        name = f"object {obj}" if obj >= 0 else "no object"
        cells = []
        for axis, (estimate, se) in enumerate(
                ((motion.up_m_per_yr[g], motion.up_se_m_per_yr[g]),
                 (motion.east_m_per_yr[g], motion.east_se_m_per_yr[g]))):
            value = known[true][1 - axis]  # known is (east, up)
            z = (estimate - value) / se
            within["up" if axis == 0 else "east"] += int(abs(z) <= 3.0)
            cells.append(f"{1e3 * estimate:+6.2f} ± {1e3 * se:4.2f} ({1e3 * value:+5.2f})"
                         f" {z:+5.1f}")
        lines.append(f"    {name:<14} {true:>5}   {cells[0]}   {cells[1]}")
    lines.append(f"  within 3 standard errors: up {within['up']} of {compared}, east "
                 f"{within['east']} of {compared}")
    return "\n".join(lines)
