"""Write :class:`~pcassoc.deformation.ObjectDeformation` as three CSV tables.

Every file is written atomically (see :mod:`pcassoc.export.atomic`), comma-separated
with a header row, rows in a fixed order; cells with no value are empty (never ``nan``).
Displacements, velocities, amplitudes and their errors are in metres (per year), with
6 decimals (1 µm); angles with 3 decimals; correlations with 4.  Displacements are along
the line of sight, positive towards the sensor; the model is the one of
:mod:`pcassoc.deformation` (linear + annual term; phases counted from 1 January).

``objects.csv`` — one row per object and surface (:data:`OBJECTS_CSV_COLUMNS`)
    Rows by ``object_id``; for each object first its ``surface = all`` row (every member
    of the object), then one row per surface it has (``ground``, ``roof``, ``facade``,
    ``other``, in that code order).  ``object_id -1`` gathers the scatterers linked to
    the ground or to points on no building.  Filter ``surface == "all"`` for one row per
    object; join to ``facets.csv`` / ``facets.geojson`` on ``object_id``, or load it in
    QGIS as a point layer from ``x, y`` (CRS of the links).

    ==================================  ======================================================
    ``object_id``                       building id (-1: ground / no building)
    ``surface``                         ``all``, ``ground``, ``roof``, ``facade``, ``other``
    ``n_scatterers``                    members: linked scatterers with ≥ 1 finite epoch
    ``n_fitted``                        members whose own series has a model
    ``x``, ``y``, ``z``                 mean position of the members' linked points, m
    ``member_velocity_m_per_yr``        mean of the members' fitted velocities, m/yr
    ``member_velocity_se_m_per_yr``     its standard error, std / sqrt(n_fitted), m/yr
    ``member_velocity_std_m_per_yr``    spread (std, ddof 1) of the members' velocities
    ``model``                           model of the mean series: ``linear+seasonal``,
                                        ``linear`` (too short for the annual term) or
                                        ``none``
    ``n_epochs``                        epochs of the mean series (≥ 1 member has a value)
    ``velocity_m_per_yr``               velocity of the mean series, m/yr, and
    ``velocity_se_m_per_yr``            its LS standard error
    ``amplitude_m``                     annual amplitude of the mean series, m, and
    ``amplitude_se_m``                  its standard error (empty for ``linear``)
    ``phase_deg``                       phase of the annual maximum after 1 January,
    ``phase_se_deg``                    degrees in [0, 360), and its standard error
    ``peak_day_of_year``                day of year of the annual maximum (1 = 1 Jan)
    ``residual_rms_m``                  RMS of the mean series' residuals, m
    ``temperature_correlation``         Pearson r of the detrended mean series with the
                                        temperature (empty without a temperature)
    ``temperature_n_epochs``            epochs used for it
    ``n_tracks``                        tracks seeing the object and surface (with a fitted
                                        velocity and a line of sight)
    ``up_velocity_m_per_yr``,           up and east velocity of the object and surface from
    ``east_velocity_m_per_yr``          its tracks (north taken as zero), m/yr, and
    ``*_se_m_per_yr``                   their standard errors (empty: fewer than 2 tracks)
    ``up_amplitude_m``, ``_se_m``,      the annual term of up and of east (amplitude, m,
    ``up_peak_day_of_year``, ``east_…`` its error and the day of its maximum): the
                                        tracks' annual terms decomposed as the velocities
    ``motion_condition_number``         of the (east, up) lines-of-sight design
    ``north_shift_east``, ``_up``       shift of east and up per 1 m/yr of north motion
    ``tracks_chi2``, ``tracks_p_value`` the tracks' residual chi² and its upper tail (3+
                                        tracks)
    ``tracks_disagree``                 ``yes`` / ``no`` (empty: not testable)
    ``motion_note``                     why there is no east and up (empty: there is)
    ==================================  ======================================================

    With several tracks (a ``track`` column in the scatterers: :mod:`pcassoc.io.ps_tracks`)
    a ``track`` column follows ``surface``, and every object and surface has one row per
    track; the motion columns are the same on the rows of one object and surface
    (:mod:`pcassoc.deformation.object_motion`).

``timeseries.csv`` — long format (:data:`TIMESERIES_CSV_COLUMNS`, and ``track`` after
``surface`` with several tracks)
    One row per group of ``objects.csv`` and epoch (its mean series), in the order of
    ``objects.csv`` and then by date; with ``scatterer_rows=True`` the members' own
    series follow their (object, surface) group's rows, one scatterer after the other
    (link order), by date.  ``ps_id`` is empty on the mean rows.  ``date`` is ISO
    ``YYYY-MM-DD``; ``n_scatterers`` the members averaged at that epoch (empty on
    scatterer rows); ``displacement_m`` the mean (or the scatterer's) displacement, m,
    empty where missing; ``model_m`` the fitted model at the epoch, m; ``temperature``
    the temperature interpolated at the epoch, in the unit of its file.  pandas:
    ``pd.read_csv(path, parse_dates=["date"], dtype={"ps_id": str})``, then
    ``df[df.ps_id.isna()].pivot_table(index="date", columns=["object_id", "surface"],
    values="displacement_m")``.

``scatterers_deformation.csv`` — one row per scatterer, in link order
    ``ps_id``, ``status``, ``object_id`` and ``surface`` (empty when unlinked), then the
    fit of the scatterer's own series: the columns of :data:`SCATTERER_COLUMNS`
    (meaning and units as in ``objects.csv``, ``temperature_*`` of its own detrended
    series).  Join to ``links.csv`` on ``ps_id``, or add :func:`scatterer_columns` to
    its extra columns.
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ..constants import Surface
from ..deformation import ObjectDeformation, SeriesFit
from ..errors import InputError
from ..formats import text_columns as tc
from ..formats.csv_table import csv_text
from .atomic import atomic_path
from .formats import write_text_chunks

__all__ = [
    "OBJECTS_CSV",
    "MOTION_COLUMNS",
    "OBJECTS_CSV_COLUMNS",
    "SCATTERERS_DEFORMATION_CSV",
    "SCATTERER_COLUMNS",
    "TIMESERIES_CSV",
    "TIMESERIES_CSV_COLUMNS",
    "motion_table",
    "scatterer_columns",
    "write_deformation",
    "write_objects_csv",
    "write_scatterers_deformation_csv",
    "write_timeseries_csv",
]

logger = logging.getLogger(__name__)

#: File names written by :func:`write_deformation`.
OBJECTS_CSV = "objects.csv"
TIMESERIES_CSV = "timeseries.csv"
SCATTERERS_DEFORMATION_CSV = "scatterers_deformation.csv"

#: The columns of one fitted series (objects.csv after the member statistics, and the
#: per-scatterer table after its link columns).
SCATTERER_COLUMNS = (
    "model", "n_epochs", "velocity_m_per_yr", "velocity_se_m_per_yr", "amplitude_m",
    "amplitude_se_m", "phase_deg", "phase_se_deg", "peak_day_of_year", "residual_rms_m",
    "temperature_correlation", "temperature_n_epochs",
)
#: The columns of the east and up decomposition (:mod:`pcassoc.deformation.object_motion`).
MOTION_COLUMNS = (
    "n_tracks", "up_velocity_m_per_yr", "up_velocity_se_m_per_yr", "east_velocity_m_per_yr",
    "east_velocity_se_m_per_yr", "up_amplitude_m", "up_amplitude_se_m",
    "up_peak_day_of_year", "east_amplitude_m", "east_amplitude_se_m", "east_peak_day_of_year",
    "motion_condition_number", "north_shift_east", "north_shift_up", "tracks_chi2",
    "tracks_p_value", "tracks_disagree", "motion_note",
)
OBJECTS_CSV_COLUMNS = (
    "object_id", "surface", "n_scatterers", "n_fitted", "x", "y", "z",
    "member_velocity_m_per_yr", "member_velocity_se_m_per_yr",
    "member_velocity_std_m_per_yr", *SCATTERER_COLUMNS, *MOTION_COLUMNS,
)
TIMESERIES_CSV_COLUMNS = ("object_id", "surface", "ps_id", "date", "n_scatterers",
                          "displacement_m", "model_m", "temperature")
_SCATTERERS_CSV_COLUMNS = ("ps_id", "status", "object_id", "surface", *SCATTERER_COLUMNS)

#: Decimals of the float columns; every other column is an integer or a label.
_DECIMALS = {
    **dict.fromkeys(("x", "y", "z"), 3),
    **dict.fromkeys(("member_velocity_m_per_yr", "member_velocity_se_m_per_yr",
                     "member_velocity_std_m_per_yr", "velocity_m_per_yr",
                     "velocity_se_m_per_yr", "amplitude_m", "amplitude_se_m",
                     "residual_rms_m", "displacement_m", "model_m", "up_velocity_m_per_yr",
                     "up_velocity_se_m_per_yr", "east_velocity_m_per_yr",
                     "east_velocity_se_m_per_yr", "up_amplitude_m", "up_amplitude_se_m",
                     "east_amplitude_m", "east_amplitude_se_m"), 6),
    **dict.fromkeys(("up_peak_day_of_year", "east_peak_day_of_year"), 3),
    **dict.fromkeys(("motion_condition_number", "tracks_chi2", "north_shift_east",
                     "north_shift_up"), 3),
    "tracks_p_value": 4,
    **dict.fromkeys(("phase_deg", "phase_se_deg", "peak_day_of_year"), 3),
    "temperature_correlation": 4, "temperature": 4,
}
#: Rows formatted at a time: the text of millions of rows is streamed, never held whole.
_ROWS_PER_CHUNK = 65_536


def _number_cells(name: str, values: np.ndarray) -> np.ndarray | None:
    """(K,) values as CSV cells when they are numbers: fixed decimals for the float
    columns ('' for NaN, rounded by NumPy, a rounded tiny negative written without its
    sign), integers as they are; None for a column of strings."""
    values = np.asarray(values)
    if name in _DECIMALS:
        with np.errstate(over="ignore", invalid="ignore"):
            # + 0.0 turns the -0.0 of a rounded tiny negative into 0.0
            rounded = np.round(values.astype(np.float64), _DECIMALS[name]) + 0.0
        return tc.fixed_cells(rounded, _DECIMALS[name], exact=True, infinity=True)
    if values.dtype.kind in "iu":
        return tc.int_cells(values)
    return None


def _strings(values: np.ndarray) -> list[str]:
    texts = np.asarray(values).tolist()
    return texts if all(type(v) is str for v in texts) else [str(v) for v in texts]


def _cells(name: str, values: np.ndarray) -> np.ndarray:
    """(K,) values as CSV cells (strings quoted as the csv module quotes them)."""
    cells = _number_cells(name, values)
    return cells if cells is not None else tc.csv_string_cells(_strings(values))


def _lines(names: list[str], cells: list[np.ndarray], header: bool) -> bytes:
    """CSV lines of the cell matrices (the header line of ``names`` first when
    ``header``)."""
    head = csv_text([], header=names).encode() if header else b""
    return head + (tc.csv_rows(cells) if len(cells[0]) else b"")


def _rows(table: dict[str, np.ndarray], header: bool) -> bytes:
    """CSV lines of the columns of ``table`` (the header line first when ``header``)."""
    return _lines(list(table), [_cells(name, values) for name, values in table.items()],
                  header)


def _fit_table(fit: SeriesFit, rows: slice | np.ndarray, correlation: np.ndarray,
               correlation_n: np.ndarray, has_temperature: bool) -> dict[str, np.ndarray]:
    """The :data:`SCATTERER_COLUMNS` of ``rows`` of a fit, as arrays ('' where empty)."""
    n = np.asarray(fit.n_epochs[rows])
    return {
        "model": fit.model[rows], "n_epochs": n,
        "velocity_m_per_yr": fit.velocity_m_per_yr[rows],
        "velocity_se_m_per_yr": fit.velocity_se_m_per_yr[rows],
        "amplitude_m": fit.amplitude_m[rows], "amplitude_se_m": fit.amplitude_se_m[rows],
        "phase_deg": fit.phase_deg[rows], "phase_se_deg": fit.phase_se_deg[rows],
        "peak_day_of_year": fit.peak_day_of_year[rows],
        "residual_rms_m": fit.residual_rms_m[rows],
        "temperature_correlation": correlation[rows],
        "temperature_n_epochs": (np.asarray(correlation_n[rows]).astype(str)
                                 if has_temperature else np.full(len(n), "")),
    }


def scatterer_columns(result: ObjectDeformation) -> dict[str, np.ndarray]:
    """The per-scatterer fit as (N,) str arrays named by :data:`SCATTERER_COLUMNS`, in
    link order, formatted as in the CSV files (for the extra columns of ``links.csv``).

    None of the names is a ``links.csv`` column, so none is renamed there.
    """
    table = _fit_table(result.scatterer_fit, slice(None), result.scatterer_correlation,
                       result.scatterer_correlation_n, result.temperature is not None)
    out = {}
    for name, values in table.items():
        cells = _number_cells(name, values)
        out[name] = (tc.strings(cells) if cells is not None
                     else np.array(_strings(values), dtype=object))
    return out


def _mean_positions(result: ObjectDeformation) -> np.ndarray:
    """(G, 3) mean linked-point position of each group's members, metres."""
    out = np.full((len(result), 3), np.nan)
    xyz = np.asarray(result.links.xyz, dtype=np.float64)
    for group in (result.surface_group, result.object_group):
        member = group >= 0
        n = np.bincount(group[member], minlength=len(result))
        for axis in range(3):
            total = np.bincount(group[member], weights=xyz[member, axis],
                                minlength=len(result))
            out[n > 0, axis] = total[n > 0] / n[n > 0]
    return out


def _tracks(result: ObjectDeformation) -> dict[str, np.ndarray]:
    """The ``track`` column of the groups, when the scatterers name their tracks."""
    return {"track": result.track} if result.has_tracks else {}


def motion_table(result: ObjectDeformation) -> dict[str, np.ndarray]:
    """The (G,) :data:`MOTION_COLUMNS` of objects.csv."""
    motion = result.motion
    if motion is None:
        nan, empty = np.full(len(result), np.nan), np.full(len(result), "", dtype=object)
        return {name: np.zeros(len(result), np.int64) if name == "n_tracks"
                else empty if name in ("tracks_disagree", "motion_note") else nan
                for name in MOTION_COLUMNS}
    return {
        "n_tracks": motion.n_tracks, "up_velocity_m_per_yr": motion.up_m_per_yr,
        "up_velocity_se_m_per_yr": motion.up_se_m_per_yr,
        "east_velocity_m_per_yr": motion.east_m_per_yr,
        "east_velocity_se_m_per_yr": motion.east_se_m_per_yr,
        **{f"{axis}_{name}": getattr(getattr(motion, f"{axis}_annual"), name)
           for axis in ("up", "east")
           for name in ("amplitude_m", "amplitude_se_m", "peak_day_of_year")},
        "motion_condition_number": motion.condition,
        "north_shift_east": motion.north_sensitivity[:, 0],
        "north_shift_up": motion.north_sensitivity[:, 1],
        "tracks_chi2": motion.chi2, "tracks_p_value": motion.p_value,
        "tracks_disagree": motion.tracks_disagree, "motion_note": motion.note,
    }


def _objects_table(result: ObjectDeformation) -> dict[str, np.ndarray]:
    """The (G,) columns of objects.csv."""
    xyz = _mean_positions(result)
    return {
        "object_id": result.object_id, "surface": result.surface, **_tracks(result),
        "n_scatterers": result.n_scatterers, "n_fitted": result.n_fitted,
        "x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2],
        "member_velocity_m_per_yr": result.member_velocity_m_per_yr,
        "member_velocity_se_m_per_yr": result.member_velocity_se_m_per_yr,
        "member_velocity_std_m_per_yr": result.member_velocity_std_m_per_yr,
        **_fit_table(result.mean_fit, slice(None), result.correlation, result.correlation_n,
                     result.temperature is not None),
        **motion_table(result),
    }


def _objects_text(result: ObjectDeformation) -> bytes:
    return _rows(_objects_table(result), header=True)


class _Epochs:
    """The per-epoch cells of timeseries.csv, formatted once and repeated for every series:
    the dates (T,), the temperature at each (T,) and the model of each group's mean."""

    def __init__(self, result: ObjectDeformation) -> None:
        self.dates = result.dates
        self.t = len(self.dates)
        self.date = tc.csv_string_cells(
            np.asarray(self.dates, dtype="datetime64[D]").astype(str))
        at_epochs = result.temperature_at_epochs
        self.temperature = _cells("temperature", at_epochs if at_epochs is not None
                                  else np.full(self.t, np.nan))
        self.mean_model = result.mean_fit.model_m(self.dates)

    def rows(self, object_id: np.ndarray, surface: np.ndarray, track: np.ndarray | None,
             ps_id: np.ndarray | None, n_scatterers: np.ndarray | None,
             displacement: np.ndarray, model: np.ndarray) -> bytes:
        """The lines of K series (``object_id surface`` (K,), ``track`` (K,) or None
        without tracks, ``ps_id`` (K,) or None on mean rows, ``n_scatterers`` (K, T) or
        None on scatterer rows, ``displacement`` and ``model`` (K, T) metres), each
        series' T epochs in date order."""
        k, t = len(object_id), self.t
        series = np.repeat(np.arange(k), t)
        cells = [tc.int_cells(object_id)[series], _cells("surface", surface)[series],
                 *([] if track is None else [_cells("track", track)[series]]),
                 tc.literal_cells("", k * t) if ps_id is None else _cells("ps_id", ps_id)[series],
                 np.tile(self.date, (k, 1)),
                 (tc.literal_cells("", k * t) if n_scatterers is None
                  else tc.int_cells(np.ravel(n_scatterers))),
                 _cells("displacement_m", np.ravel(displacement)),
                 _cells("model_m", np.ravel(model)), np.tile(self.temperature, (k, 1))]
        return tc.csv_rows(cells)


def _timeseries_chunks(result: ObjectDeformation, scatterer_rows: bool
                       ) -> Iterator[str | bytes]:
    epochs = _Epochs(result)
    t = epochs.t
    series = result.links.scatterers.series
    ids = np.array(result.links.scatterers.ids, dtype=object)
    members = np.flatnonzero(result.surface_group >= 0) if scatterer_rows else np.zeros(0, int)
    members = members[np.argsort(result.surface_group[members], kind="stable")]
    starts = np.searchsorted(result.surface_group[members], np.arange(len(result) + 1))
    tracks = _tracks(result).get("track")
    header = list(TIMESERIES_CSV_COLUMNS)
    if tracks is not None:
        header.insert(2, "track")
    yield csv_text([], header=header)
    per_chunk = max(1, _ROWS_PER_CHUNK // max(t, 1))
    # the group means a chunk of groups at a time; each group's members after its means
    step = 1 if scatterer_rows else per_chunk
    for g in range(0, len(result) if t else 0, step):
        groups = slice(g, g + step)
        yield epochs.rows(result.object_id[groups], result.surface[groups],
                          None if tracks is None else tracks[groups], None,
                          result.mean_count[groups], result.mean_series_m[groups],
                          epochs.mean_model[groups])
        rows = members[starts[g]:starts[g + 1]] if scatterer_rows else members[:0]
        for start in range(0, len(rows), per_chunk):
            block = rows[start:start + per_chunk]
            k = len(block)
            yield epochs.rows(np.full(k, result.object_id[g]), np.full(k, result.surface[g]),
                              None if tracks is None else np.full(k, tracks[g]),
                              ids[block], None, series.displacement_m[block],
                              result.scatterer_fit.model_m(epochs.dates, block))


def _scatterers_chunks(result: ObjectDeformation) -> Iterator[str | bytes]:
    links = result.links
    labels = np.array([s.label for s in Surface])
    linked = np.asarray(links.status).astype(str) == "linked"
    n = len(linked)
    ids = np.array(links.scatterers.ids, dtype=object)
    for start in range(0, max(n, 1), _ROWS_PER_CHUNK):
        rows = slice(start, min(start + _ROWS_PER_CHUNK, n))
        unlinked = ~linked[rows]
        surface = labels[np.where(unlinked, 0, links.surface[rows]).astype(np.intp)]
        fit = _fit_table(result.scatterer_fit, rows, result.scatterer_correlation,
                         result.scatterer_correlation_n, result.temperature is not None)
        cells = [_cells("ps_id", ids[rows]),
                 _cells("status", np.asarray(links.status[rows]).astype(str)),
                 tc.int_cells(np.asarray(links.object_id[rows]), unlinked),
                 tc.csv_string_cells(surface, unlinked),
                 *(_cells(name, values) for name, values in fit.items())]
        yield _lines(list(_SCATTERERS_CSV_COLUMNS), cells, header=start == 0)


# --------------------------------------------------------------------------- public


def write_objects_csv(result: ObjectDeformation, path: str | os.PathLike[str]) -> Path:
    """Write ``objects.csv`` (module docstring) to ``path`` atomically; returns it."""
    final = Path(path)
    with atomic_path(final) as tmp:
        write_text_chunks([_objects_text(result)], tmp)
    return final


def write_timeseries_csv(result: ObjectDeformation, path: str | os.PathLike[str], *,
                         scatterer_rows: bool = False) -> Path:
    """Write ``timeseries.csv`` (module docstring) to ``path`` atomically; returns it.

    ``scatterer_rows`` adds every member's own series (members × epochs rows: for a
    city, hundreds of millions of rows; the group means alone are small).
    """
    final = Path(path)
    with atomic_path(final) as tmp:
        write_text_chunks(_timeseries_chunks(result, scatterer_rows), tmp)
    return final


def write_scatterers_deformation_csv(result: ObjectDeformation,
                                     path: str | os.PathLike[str]) -> Path:
    """Write ``scatterers_deformation.csv`` (module docstring) atomically; returns it."""
    final = Path(path)
    with atomic_path(final) as tmp:
        write_text_chunks(_scatterers_chunks(result), tmp)
    return final


def write_deformation(result: ObjectDeformation, out_dir: str | os.PathLike[str], *,
                      scatterer_rows: bool = False) -> dict[str, Path]:
    """Write ``objects.csv``, ``timeseries.csv`` and ``scatterers_deformation.csv``.

    The three files are written to temporary files and renamed into ``out_dir``
    (created when missing) only when all three are complete: a failure leaves no new,
    partial or temporary file.

    Parameters
    ----------
    result : ObjectDeformation
        From :func:`~pcassoc.deformation.object_deformation`.
    out_dir : path-like
        Output folder.
    scatterer_rows : bool
        Also write each member scatterer's series to ``timeseries.csv``.

    Returns
    -------
    dict
        ``{"objects": path, "timeseries": path, "scatterers": path}``.

    Examples
    --------
    One ground PS with three epochs of displacement (metres, along the line of sight):

    >>> import tempfile
    >>> from pcassoc import Points, candidates_from, link, object_deformation, read_ps_table
    >>> ground = Points(np.array([[0.0, 0.0, 0.1], [1.0, 0.0, 0.1]]), np.array([2, 2], np.uint8),
    ...                 np.full(2, 0.1), np.zeros(2, np.int32))
    >>> table = Path(tempfile.mkdtemp()) / "ps.csv"
    >>> _ = table.write_text("id,x,y,z,cxx,cxy,cxz,cyy,cyz,czz,d_20200101,d_20200601,"
    ...                      "d_20210101\\nG1,0.3,0.1,0.2,1,0,0,1,0,1,0,-0.002,-0.004\\n")
    >>> result = object_deformation(link(read_ps_table(table), candidates_from(ground)))
    >>> paths = write_deformation(result, tempfile.mkdtemp())
    >>> sorted(paths)
    ['objects', 'scatterers', 'timeseries']
    >>> paths["objects"].read_text().splitlines()[1].split(",")[:4]  # object -1: no building
    ['-1', 'all', '1', '1']
    """
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    paths = {"objects": folder / OBJECTS_CSV, "timeseries": folder / TIMESERIES_CSV,
             "scatterers": folder / SCATTERERS_DEFORMATION_CSV}
    for path in paths.values():
        if path.is_dir():
            raise InputError(f"cannot write {path}: a folder of that name is in the way")
    with contextlib.ExitStack() as stack:
        tmp = {key: stack.enter_context(atomic_path(path)) for key, path in paths.items()}
        write_text_chunks([_objects_text(result)], tmp["objects"])
        write_text_chunks(_timeseries_chunks(result, scatterer_rows), tmp["timeseries"])
        write_text_chunks(_scatterers_chunks(result), tmp["scatterers"])
    logger.info("wrote the deformation of %d groups (%d scatterers) to %s", len(result),
                len(result.links), folder)
    return paths
