"""Declarative TOML pipelines, executed by ``pcassoc run``.

A pipeline file names its inputs and the options of each stage; paths are relative to
the file.  Every key is validated before anything runs: an unknown section or key, a
missing key or a wrong type is one :class:`~pcassoc.errors.ConfigError` naming the key and
the file.

Stages, in the order they run (sections in brackets; ``[output]`` and one of
``[lidar]``, ``[citymodel]`` are required)::

    [lidar]          paths (list), crs, classes, sigma_m,      read the tiles
                     footprints, footprints_layer, footprints_crs, footprints_id
                                                                walls on building footprints
    [downsample]     voxel_m                                    0: off
    [facets]         any FacetParams field (seed, covariance, …)
    [walls]          any WallParams field
    [footprints]     any FootprintParams field (sigma_m, overhang_m, simplify_m)
    [citymodel]      path, crs, lod, spacing_m, sigma_m         a city model as targets
    [calibration]    reflectors, peaks, frame, solid_earth_tide, tide_model, zenith_delays,
                     tec_table, ionex (list)
                                                                estimate a_cal, r_cal
    [radar]          product, ps (list), reference_height_m, frame, corrections, tide_model,
                     zenith_delays, tec_table, ionex (list), track
                     position radar-coordinate PS tables (with the calibration above)
    [ps]             path, track, crs, format, incidence_deg, heading_deg, look_side, sensor,
                     quality, height, keep_ds, columns (table), series, series_unit
                                                                and/or: a table or PS product
    [[ps]]           the keys of [ps], one table per track      or several
    [link]           method, gate, compare (list), decide, curbs (bool), surface_prior,
                     ellipsoid_sigma, ellipsoids (bool), ellipsoid_limit,
                     vertical_check (bool), vertical_tolerance_m, visibility (bool)
    [deformation]    temperature, seasonal (bool), north_sigma_m_per_yr
                                                                with displacement series
    [plots]          formats (list of png, svg), ps (list)      pictures in <dir>/plots
    [view]           enabled (bool)                             <dir>/view.html
    [truth]          scene, object_column | facet_column, kind_column, motion
                                                               score against planted truth
    [output]         dir, facets (bool: also write the facets of a link run),
                     formats (list of csv, geojson, parquet, gpkg, ply, ellipsoids)

Without ``[radar]`` or ``[ps]`` the pipeline stops after the facets (and writes them).
``[radar]`` beside ``[ps]`` or ``[[ps]]``, or several ``[[ps]]`` tables, are one track each
(:mod:`pcassoc.io.ps_tracks`; ``track`` names it, by default the file's stem); one table
alone gets a ``track`` column only when its ``track`` is given.
``[radar].corrections`` is a table of booleans: ``lo_drift``, ``bistatic``,
``doppler_range``, ``fm_rate_mismatch``, ``troposphere``, ``ionosphere``,
``solid_earth_tide``, ``calibration``.

The sample (``pipelines/delft_sample.toml``, what ``make demo`` runs) uses every stage.
"""

from __future__ import annotations

import dataclasses
import logging
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .option_specs import DEFAULTS, LINK_SPECS, OPTION_SPECS, spec_at, specs_of
from .sar.corrections.tide import DEFAULT_TIDE_MODEL, TIDE_MODELS
from .errors import ConfigError, InputError
from .export import write_facets
from .facets import FacetParams, WallParams, extract_facets, voxel_downsample
from .facets.options import FootprintParams
from .facets.extract import start_processes
from .export.atomic import check_output_dir
from .geodesy.crs import require_metric
from .io import lidar_crs, lidar_point_count, read_lidar
from .report import facets_summary, footprints_summary
from .run_options import PsTable

__all__ = ["PipelineResult", "load_pipeline", "run_pipeline"]

log = logging.getLogger(__name__)

_NUMBER = (int, float)
_CORRECTIONS = ("lo_drift", "bistatic", "doppler_range", "fm_rate_mismatch", "troposphere",
                "ionosphere", "solid_earth_tide", "calibration")

#: section -> key -> (accepted types, required)
_SCHEMA: dict[str, dict[str, tuple[tuple[type, ...], bool]]] = {
    # the declared keys (pcassoc.option_specs) are added below
    "lidar": {},
    "downsample": {},
    "facets": {
        f.name: ((bool,) if f.type in ("bool", bool) else (str,) if f.type in ("str", str)
                 else (int,) if f.type in ("int", int) else _NUMBER, False)
        for f in dataclasses.fields(FacetParams) if f.name not in ("walls", "footprints")
    },
    "footprints": {f.name: (_NUMBER, False) for f in dataclasses.fields(FootprintParams)},
    # lidar_sigma_m is derived from the points' own precision ([lidar] sigma_m)
    "walls": {f.name: (_NUMBER, False) for f in dataclasses.fields(WallParams)
              if f.name != "lidar_sigma_m"},
    "calibration": {
        "reflectors": ((str,), True),
        "peaks": ((str,), True),
        "frame": ((str,), False),
        "solid_earth_tide": ((bool,), False),
        "tide_model": ((str,), False),
        "zenith_delays": ((str,), False),
        "tec_table": ((str,), False),
        "ionex": ((list,), False),
    },
    "radar": {
        "product": ((str,), True),
        "ps": ((list,), True),
        "reference_height_m": (_NUMBER, False),
        "frame": ((str,), False),
        "corrections": ((dict,), False),
        "tide_model": ((str,), False),
        "zenith_delays": ((str,), False),
        "tec_table": ((str,), False),
        "ionex": ((list,), False),
        "track": ((str,), False),
    },
    "ps": {},
    "citymodel": {},
    "link": {},
    "deformation": {},
    "plots": {},
    "view": {},
    "truth": {
        "scene": ((str,), True),
        "object_column": ((str,), False),
        "facet_column": ((str,), False),
        "kind_column": ((str,), False),
        "motion": ((str,), False),
    },
    "output": {},
}
_DECLARED = tuple(s for s in (*LINK_SPECS, *OPTION_SPECS) if s.section is not None)
# each declared option under its key, in declaration order (which errors list)
for _option in _DECLARED:
    _SCHEMA[_option.section][_option.key] = (_option.toml_types,
                                             _option.required or _option.required_key)
#: a [ps] table (or each of [[ps]]) is one table of one track: one path and one pair of
#: angles, which the command line repeats for several tracks
PS_TABLE_SCALARS = {"path": (str,), "incidence_deg": _NUMBER, "heading_deg": _NUMBER}
for _key, _types in PS_TABLE_SCALARS.items():
    _SCHEMA["ps"][_key] = (_types, _SCHEMA["ps"][_key][1])
_SCHEMA["ps"]["track"] = ((str,), False)
_REQUIRED_SECTIONS = ("output",)
#: keys holding a path (or a list of paths) resolved relative to the pipeline file
_PATH_KEYS = {("calibration", "reflectors"), ("calibration", "peaks"), ("radar", "product"),
              ("radar", "ps"), ("truth", "scene"), ("truth", "motion"),
              *((s.section, s.key) for s in _DECLARED if s.kind is Path),
              *((section, key) for section in ("radar", "calibration")
                for key in ("zenith_delays", "tec_table", "ionex"))}
#: [ps] options passed to pcassoc.read_ps_product as they are (the table of columns is
#: made strings; series and series_unit make one SeriesColumns)
_PS_OPTIONS = tuple(s for s in specs_of("read_ps_product") if s.kind is not dict)
#: list options checked item by item as declared (the others, where their objects are
#: made: CityModel, read_ps_product, with the errors those give)
_CHECKED_LISTS = (spec_at("link", "compare"), spec_at("plots", "formats"))


@dataclass(frozen=True)
class PipelineResult:
    """What a pipeline run produced: output files and a printable report."""

    outputs: dict[str, Path]
    report: str


def _check_types(path: Path, config: dict[str, Any]) -> None:
    for section in config:
        if section not in _SCHEMA:
            raise ConfigError(
                f"{path}: unknown section [{section}]; expected one of {', '.join(_SCHEMA)}"
            )
    for section in _REQUIRED_SECTIONS:
        if section not in config:
            raise ConfigError(f"{path}: missing section [{section}]")
    for section, values in config.items():
        if section == "ps" and isinstance(values, list) and values \
                and all(isinstance(v, dict) for v in values):
            for k, table in enumerate(values):  # [[ps]]: one table per track
                _check_table(path, f"ps[{k}]", table, _SCHEMA["ps"])
            continue
        if not isinstance(values, dict):
            raise ConfigError(f"{path}: {section} must be a [section] table"
                              + (" or [[ps]] tables" if section == "ps" else ""))
        _check_table(path, section, values, _SCHEMA[section])


def _check_table(path: Path, section: str, values: dict[str, Any],
                 schema: dict[str, tuple[tuple[type, ...], bool]]) -> None:
    """The keys of one section (``section`` names it in errors) against its schema."""
    for key, value in values.items():
        if key not in schema:
            raise ConfigError(
                f"{path}: unknown key {section}.{key}; expected one of {', '.join(schema)}"
            )
        types, _ = schema[key]
        if isinstance(value, bool) and bool not in types or not isinstance(value, types):
            names = " or ".join(t.__name__ for t in types)
            raise ConfigError(
                f"{path}: {section}.{key} must be {names}, got {type(value).__name__} "
                f"{value!r}"
            )
    for key, (_, required) in schema.items():
        if required and key not in values:
            raise ConfigError(f"{path}: missing key {section}.{key}")


def _check_declared(path: Path, config: dict[str, Any], specs) -> None:
    """Each given value of ``specs`` against its declaration, named ``section.key``."""
    for option in specs:
        if option.key in config.get(option.section, {}):
            try:
                option.check(config[option.section][option.key],
                             f"{option.section}.{option.key}")
            except InputError as error:
                raise ConfigError(f"{path}: {error}") from None


def _check_values(path: Path, config: dict[str, Any]) -> None:
    def paths_list(section: str, key: str) -> None:
        value = config[section][key]
        if not value or not all(isinstance(p, str) for p in value):
            raise ConfigError(f"{path}: {section}.{key} must be a non-empty list of file paths")

    if "lidar" not in config and "citymodel" not in config:
        raise ConfigError(f"{path}: give the targets: a [lidar] section, a [citymodel] "
                          "section or both")
    if "lidar" not in config:
        for section in ("downsample", "facets", "walls", "footprints"):
            if section in config:
                raise ConfigError(f"{path}: [{section}] needs a [lidar] section")
    if "lidar" in config:
        paths_list("lidar", "paths")
    _check_declared(path, config, OPTION_SPECS)
    classes = config.get("lidar", {}).get("classes", [])
    if not all(isinstance(c, int) and not isinstance(c, bool) and 0 <= c <= 255
               for c in classes):
        raise ConfigError(f"{path}: lidar.classes must be ASPRS class codes 0-255, got {classes}")
    if "radar" in config:
        paths_list("radar", "ps")
        for key, value in config["radar"].get("corrections", {}).items():
            if key not in _CORRECTIONS:
                raise ConfigError(f"{path}: unknown key radar.corrections.{key}; expected one "
                                  f"of {', '.join(_CORRECTIONS)}")
            if not isinstance(value, bool):
                raise ConfigError(f"{path}: radar.corrections.{key} must be true or false, "
                                  f"got {value!r}")
    for section in ("radar", "calibration"):
        model = config.get(section, {}).get("tide_model", DEFAULT_TIDE_MODEL)
        if model not in TIDE_MODELS:
            raise ConfigError(f"{path}: {section}.tide_model: expected one of "
                              f"{', '.join(TIDE_MODELS)}, got {model!r}")
    if "calibration" in config and "radar" not in config:
        raise ConfigError(f"{path}: [calibration] needs a [radar] section to apply it to")
    _check_declared(path, config, _CHECKED_LISTS)
    for table in _tables(config.get("ps", {})):
        try:
            _look_angles(table)
        except InputError as error:
            raise ConfigError(f"{path}: {error}") from None
    if not all(isinstance(ps, str) for ps in config.get("plots", {}).get("ps", [])):
        raise ConfigError(f"{path}: plots.ps must be a list of scatterer ids")
    truth = config.get("truth")
    if truth is not None and ("object_column" in truth) == ("facet_column" in truth):
        raise ConfigError(f"{path}: [truth] needs exactly one of object_column, facet_column")
    # without scatterers the pipeline only writes facets: these would be left out unsaid
    needing = [s for s in ("citymodel", "link", "deformation", "plots", "view", "truth")
               if s in config]
    if needing and not ("radar" in config or "ps" in config):
        raise ConfigError(f"{path}: {'/'.join(f'[{s}]' for s in needing)} need "
                          "scatterers: a [radar] or [ps] section")


def load_pipeline(path: str | Path) -> dict[str, Any]:
    """Read and validate a pipeline file; paths are resolved relative to it."""
    path = Path(path)
    try:
        with open(path, "rb") as handle:
            config = tomllib.load(handle)
    except FileNotFoundError:
        raise ConfigError(f"{path}: pipeline file not found") from None
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{path}: not valid TOML ({error})") from None
    _check_types(path, config)
    _check_values(path, config)
    base = path.resolve().parent
    for section, key in _PATH_KEYS:
        for table in _tables(config.get(section, {})):
            if key in table:
                value = table[key]
                table[key] = ([str((base / p).resolve()) for p in value]
                              if isinstance(value, list) else str((base / value).resolve()))
    return config


def _tables(section: dict[str, Any] | list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The tables of a section: itself, or each of an array of tables ([[ps]])."""
    return section if isinstance(section, list) else [section]


def _atmosphere(section: dict[str, Any]) -> dict:
    """The per-epoch atmosphere inputs of a [radar] or [calibration] section."""
    from .sar.corrections.atmosphere_inputs import atmosphere_inputs

    return atmosphere_inputs(section.get("zenith_delays"), section.get("tec_table"),
                             section.get("ionex", ()))


def _look_angles(ps: dict[str, Any]) -> tuple[float, float] | None:
    """[ps] incidence_deg and heading_deg (the track's, for tables without angles): both
    or neither."""
    given = [key for key in ("incidence_deg", "heading_deg") if key in ps]
    if len(given) == 1:
        # an InputError: the caller prefixes the pipeline file, as for the other options
        raise InputError(f"[ps] {given[0]} needs its pair: give incidence_deg and "
                         "heading_deg together")
    return (float(ps["incidence_deg"]), float(ps["heading_deg"])) if given else None


def _ps_tables(path: Path, config: dict[str, Any]) -> list:
    """The [ps] table, or the [[ps]] tables each with its own keys, as PsTables."""
    entries = config.get("ps")
    if entries is None:
        return []
    if isinstance(entries, dict):  # one table: read with the run's options
        return [PsTable(entries["path"], track=entries.get("track"))]
    try:
        return [PsTable(e["path"], e.get("track"), e.get("format"), e.get("crs"),
                        _look_angles(e), _ps_reader_options(e)) for e in entries]
    except InputError as error:
        raise ConfigError(f"{path}: {error}") from None


def _ps_reader_options(ps: dict[str, Any]) -> dict[str, Any]:
    """The keys of a [ps] section that go to pcassoc.read_ps_product (a mapped table's
    ``columns`` and ``series`` / ``series_unit`` included), by its keywords."""
    from .io.series_columns import SeriesColumns

    config = {"ps": ps}
    options = _declared_values(config, _PS_OPTIONS)
    if "columns" in ps:
        options["columns"] = {str(k): str(v) for k, v in ps["columns"].items()}
    if "series" in ps:
        options["series"] = SeriesColumns(**_declared_values(config, specs_of("SeriesColumns")))
    return options


def _declared_values(config: dict[str, Any], specs) -> dict[str, object]:
    """The values of ``specs`` a pipeline file gives, by field (numbers as floats)."""
    given = [(s, config[s.section][s.key]) for s in specs if s.key in config.get(s.section, {})]
    return {s.field: float(value) if s.kind is float else value for s, value in given}


def _facet_params(path: Path, config: dict[str, Any]) -> FacetParams:
    try:
        return FacetParams(**config.get("facets", {}),
                           walls=WallParams(**config.get("walls", {})),
                           footprints=FootprintParams(**config.get("footprints", {})))
    except (ValueError, TypeError) as error:
        raise ConfigError(f"{path}: [facets]/[walls]/[footprints]: {error}") from None


def _footprint_source(config: dict[str, Any]):
    """[lidar] footprints (with its layer, CRS and id column), or None."""
    from .workflow import FootprintSource

    lidar = config.get("lidar", {})
    if "footprints" not in lidar:
        return None
    return FootprintSource(**_declared_values(config, specs_of("FootprintSource")))


def _positioned_scatterers(config: dict[str, Any], crs, out_dir: Path, report: list[str],
                           outputs: dict[str, Path]):
    """[calibration] + [radar]: calibrate, position each PS table, write it as the CSV
    ``pcassoc position`` writes, and read it back as ``pcassoc link`` would."""
    from .export.calibration import write_calibration_differences
    from .export.scatterers import write_scatterers_csv
    from .io.radar_ps import read_radar_ps
    from .sar.corner_reflector_stack import load_cr_stack
    from .sar.ps_table import read_ps_table
    from .sar.calibration import estimate_calibration
    from .sar.position_table import position_scatterers
    from .sar.positioning import Corrections
    from .sar.products import open_product
    from .sar.sensors import sensor_profile
    from .types import Scatterers

    radar = config["radar"]
    product = open_product(radar["product"])
    profile = sensor_profile(product.sensor)
    switches = radar.get("corrections", {})
    stack_epochs: tuple = ()
    if "calibration" in config:
        calibration = config["calibration"]
        stack = load_cr_stack(calibration["reflectors"], calibration["peaks"])
        result = estimate_calibration(
            stack.products, stack.reflectors, stack.peaks,
            Corrections(solid_earth_tide=calibration.get("solid_earth_tide", True),
                        tide_model=calibration.get("tide_model", DEFAULT_TIDE_MODEL),
                        **_atmosphere(calibration)),
            calibration.get("frame", "ETRF2000"))
        report.append("calibration: " + result.summary())
        outputs["calibration"] = write_calibration_differences(result,
                                                               out_dir / "calibration.csv")
        profile = result.profile(profile)
        stack_epochs = tuple(p.first_line_time for p in stack.products)
    corrections = Corrections(**switches, tide_mean_epochs=stack_epochs,
                              tide_model=radar.get("tide_model", DEFAULT_TIDE_MODEL),
                              **_atmosphere(radar))
    parts = []
    for ps_path in radar["ps"]:
        table = read_radar_ps(ps_path)
        positioned = position_scatterers(product, table, crs, radar.get("reference_height_m"),
                                         corrections, radar.get("frame", "auto"), profile)
        name = f"positioned_{Path(ps_path).stem}"
        written = write_scatterers_csv(positioned, out_dir / f"{name}.csv")
        outputs[name] = written
        parts.append(read_ps_table(written, target_crs=crs))
    scatterers = Scatterers.concatenate(parts)
    report.append(f"positioned {len(scatterers)} scatterers ({product.sensor}, "
                  f"{str(product.first_line_time)[:10]})")
    return scatterers


def run_option_values(config: dict[str, Any]) -> dict[str, object]:
    """The declared run options (:mod:`pcassoc.option_specs`) a pipeline file gives, by
    field (numbers as floats); the others are left to their defaults."""
    return _declared_values(config, OPTION_SPECS)


def _association_options(path: Path, config: dict[str, Any], params: FacetParams | None,
                         footprints=None):
    """The run's :class:`~pcassoc.workflow.AssociationOptions` from a checked pipeline
    file (``footprints`` replaces its ``[lidar] footprints``); a bad value is refused in
    one line naming the file, before any file is read."""
    from .workflow import AssociationOptions, CityModel, Truth

    link, truth, ps = config.get("link", {}), config.get("truth"), config.get("ps", {})
    if isinstance(ps, list):  # [[ps]]: each table reads with its own keys (_ps_tables)
        ps = {}
    model_section, plots = config.get("citymodel"), config.get("plots", {})
    try:
        return AssociationOptions(
            facets=params, compare=tuple(link.get("compare", ())),
            truth=Truth(truth["scene"], truth.get("object_column"), truth.get("facet_column"),
                        truth.get("kind_column"), truth.get("motion"))
            if truth else None,
            ps_crs=ps.get("crs"), ps_format=ps.get("format", DEFAULTS["ps_format"]),
            ps_options=_ps_reader_options(ps),
            citymodel=None if model_section is None else CityModel(
                **_declared_values(config, specs_of("CityModel"))),
            temperature=config.get("deformation", {}).get("temperature"),
            # a [plots] section draws png unless it names its formats, a [view] section
            # writes the page unless disabled: a section's defaults, not the options'
            plots=tuple(plots.get("formats", ["png"])) if "plots" in config else (),
            plot_ps=tuple(plots["ps"]) if plots.get("ps") else None,
            view=config.get("view", {}).get("enabled", "view" in config),
            look_angles_deg=_look_angles(ps),
            footprints=footprints if footprints is not None else _footprint_source(config),
            **run_option_values(config),
        )
    except InputError as error:
        raise ConfigError(f"{path}: {error}") from None


def run_pipeline(path: str | Path, *, progress: bool = False, workers: int | None = None,
                 scheduler: str | None = None, keep_going: bool = False,
                 footprints=None) -> PipelineResult:
    """Run a pipeline file end to end; see the module doc for its format.

    ``footprints`` (a :class:`~pcassoc.workflow.FootprintSource`) replaces the file's
    ``[lidar] footprints``.

    With several tiles, ``workers`` or ``scheduler``, the association runs tile by tile
    (:func:`pcassoc.tiling.associate_tiles`, on Dask when asked).
    """
    from .workflow import associate_points, footprints_meeting, read_city_model, read_scatterers

    path = Path(path)
    config = load_pipeline(path)
    params = _facet_params(path, config)
    options = _association_options(path, config, params, footprints)
    lidar = config.get("lidar")
    out_dir = Path(config["output"]["dir"])
    tiled = lidar is not None and (len(lidar["paths"]) > 1 or workers is not None
                                   or scheduler is not None)

    def points():
        if options.facets is not None:  # the facet step's processes start while reading
            start_processes(lidar_point_count(lidar["paths"], lidar.get("crs")))
        return read_lidar(lidar["paths"], crs=lidar.get("crs"), classes=lidar.get("classes"),
                          sigma_m=options.sigma_lidar_m, progress=progress,
                          target_crs=lidar.get("target_crs"))

    if "radar" not in config and "ps" not in config:
        footprints = (options.footprints.read(lidar_crs(lidar["paths"], lidar.get("crs"),
                                                        lidar.get("target_crs")))
                      if options.footprints is not None else None)
        cloud = voxel_downsample(points(), options.voxel_m)
        if footprints is not None:
            footprints = footprints_meeting(footprints, cloud)
        facets = extract_facets(cloud, params, progress=progress, footprints=footprints)
        summary = facets_summary(facets, cloud.classification)
        written = write_facets(facets, out_dir)
        if footprints is not None:
            from .export.footprint_check import write_footprint_check
            from .facets.footprint_walls import footprint_check

            check = footprint_check(facets, footprints)
            written["footprints"] = write_footprint_check(check, out_dir)
            summary += "\n" + footprints_summary(check)
        return PipelineResult(written, summary)
    if tiled and lidar.get("classes"):
        raise ConfigError(f"{path}: lidar.classes is not supported on tiled runs")
    if options.citymodel is not None and not lidar and (workers is not None
                                                        or scheduler is not None):
        # without LiDAR nothing would be tiled: the option would be silently ignored
        raise ConfigError(f"{path}: --workers/--scheduler run LiDAR tiles; a [citymodel] "
                          "without [lidar] is linked in one run: leave them out")
    # headers and the city model first: bad inputs fail before tiles are decoded
    model = read_city_model(options.citymodel) if options.citymodel is not None else None
    crs = (lidar_crs(lidar["paths"], lidar.get("crs"), lidar.get("target_crs")) if lidar
           else model.facets.crs)
    # a tiled run refuses --target-crs (pcassoc.tiling), and its tile jobs refuse tiles
    # not in metres in the facet step
    if lidar and not tiled:
        require_metric(crs)
    # tiled runs read them once, in pcassoc.tiling
    footprints = (options.footprints.read(crs)
                  if lidar and not tiled and options.footprints is not None else None)
    check_output_dir(out_dir)
    report: list[str] = []
    outputs: dict[str, Path] = {}
    tables = _ps_tables(path, config)
    if "radar" in config:
        out_dir.mkdir(parents=True, exist_ok=True)  # the positioned tables go there first
        positioned = _positioned_scatterers(config, crs, out_dir, report, outputs)
        tables.insert(0, PsTable(positioned, track=config["radar"].get(
            "track", Path(config["radar"]["product"]).stem)))
    scatterers = read_scatterers(tables, options, crs)
    if tiled:
        from .tiling import associate_tiles

        result = associate_tiles(lidar["paths"], scatterers, out_dir,
                                 dataclasses.replace(options, lidar_crs=lidar.get("crs"),
                                                     target_crs=lidar.get("target_crs")),
                                 workers=workers, scheduler=scheduler, keep_going=keep_going,
                                 progress=progress)
    else:
        # downsampled here, so the full-density cloud is not held through the run
        cloud = voxel_downsample(points(), options.voxel_m) if lidar else None
        result = associate_points(cloud, scatterers, out_dir,
                                  dataclasses.replace(options, voxel_m=0.0), progress=progress,
                                  model=model, footprints=footprints)
    report.append(result.report)
    return PipelineResult({**outputs, **result.outputs}, "\n".join(report))
