"""The declared options of ``pcassoc link`` other than the run options
(:mod:`pcassoc.option_specs`: inputs, readers, city model, footprints, pictures, tiles), as
the commands take them, and how their values become the library's objects."""

from __future__ import annotations

from pathlib import Path

from .cli_run_options import choice_type
from .errors import InputError
from .option_specs import LINK_SPECS, flag_spec, specs_of

__all__ = ["FOOTPRINT_OPTIONS", "LINK_OPTIONS", "PlotFormat", "TILE_OPTIONS", "column_mapping",
           "footprint_source", "look_angles", "ps_reader_options", "tiled"]

#: every declared option of ``pcassoc link`` beside the run options
LINK_OPTIONS = tuple(s for s in LINK_SPECS if s.flag is not None)
#: --footprints, --footprints-layer, --footprints-crs, --footprints-id
FOOTPRINT_OPTIONS = specs_of("FootprintSource")
#: --workers, --scheduler, --keep-going
TILE_OPTIONS = specs_of("associate_tiles")
#: picture formats of `pcassoc plot --format` and `pcassoc link --plot`
PlotFormat = choice_type(flag_spec("--plot"))


def footprint_source(path: Path | None, layer: str | None, crs: str | None,
                     id_column: str | None):
    """The footprint options as a FootprintSource, or None (refusing orphan options)."""
    from .workflow import FootprintSource

    if path is None:
        if layer or crs or id_column:
            raise InputError("--footprints-layer/--footprints-crs/--footprints-id: give the "
                             "footprints (--footprints FILE)")
        return None
    return FootprintSource(path, layer, crs, id_column)


def tiled(lidar: list[Path], workers: int | None, scheduler: str | None) -> bool:
    """Tile by tile (pcassoc.tiling) unless one plain file and no scheduler are given."""
    return (len(lidar) > 1 or workers is not None or scheduler is not None
            or not lidar[0].is_file())


def column_mapping(pairs: list[str] | None) -> dict[str, str] | None:
    """``KEY=COLUMN`` options as a mapping (None when none were given): the command
    line's form of a pipeline's ``[ps] columns`` table."""
    if not pairs:
        return None
    mapping = {}
    for pair in pairs:
        key, sep, column = pair.partition("=")
        if not sep or not key.strip() or not column.strip():
            raise InputError(f"--ps-column: expected KEY=COLUMN (e.g. id=PS_ID), got {pair!r}")
        mapping[key.strip()] = column.strip()
    return mapping


def look_angles(incidence: list[float] | None, heading: list[float] | None, n_tables: int
                ) -> list[tuple[float, float] | None]:
    """(incidence, heading) of each of ``n_tables`` tracks (None: not given): both or
    neither, given once for every table or once per table."""
    incidence, heading = list(incidence or ()), list(heading or ())
    if len(incidence) != len(heading):
        raise InputError("--look-incidence and --look-heading: give both (the track's "
                         "incidence and heading, degrees), as many of one as of the other")
    if not incidence:
        return [None] * n_tables
    if len(incidence) == 1:
        return [(float(incidence[0]), float(heading[0]))] * n_tables
    if len(incidence) != n_tables:
        raise InputError(f"--look-incidence/--look-heading: given {len(incidence)} times for "
                         f"{n_tables} --ps tables; give them once for all, or once per table")
    return [(float(i), float(h)) for i, h in zip(incidence, heading)]


def ps_reader_options(**given: object) -> dict:
    """The reader options that were given, from the command's values by parameter name
    (``ps_quality=…``; read_ps_product refuses one that does not apply to the table's
    format, by name)."""
    from .io.series_columns import SeriesColumns

    options = {s.field: given[s.parameter] for s in specs_of("read_ps_product")
               if s.kind is not dict}
    options["keep_ds"] = True if options["keep_ds"] else None  # the flag: given or not
    options["columns"] = column_mapping(given["ps_column"])
    series = {s.field: given[s.parameter] for s in specs_of("SeriesColumns")}
    options["series"] = None if series["pattern"] is None else SeriesColumns(**series)
    return {name: value for name, value in options.items() if value is not None}
