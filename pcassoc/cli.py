"""The ``pcassoc`` command: thin typer wrappers over the library.

Each command parses its options, calls one library function, writes its outputs and
prints a short report.  A :class:`~pcassoc.errors.PcassocError` (or an OS error such as a
missing file) becomes one line on stderr and exit code 1; usage errors exit with 2.
``--debug`` shows the full traceback instead.
"""

from __future__ import annotations

import os
import sys
from enum import Enum
from pathlib import Path
from typing import Annotated, Optional

import typer

from .cli_argv import spread_tile_lists
from .cli_help import set_metavars
from .cli_link_options import (FOOTPRINT_OPTIONS, LINK_OPTIONS, TILE_OPTIONS, PlotFormat,
    footprint_source, look_angles, ps_reader_options, tiled)
from .cli_run_options import with_declared_options, with_run_options
from .errors import InputError, PcassocError
from .option_specs import flag_spec, spec


class PlateFrame(str, Enum):
    """Plate frame of positioned scatterers (see pcassoc.geodesy.frames)."""

    auto = "auto"
    etrf2000 = "ETRF2000"
    itrf = "ITRF"


class Covariance(str, Enum):
    """Member covariance models (see pcassoc.facets.covariance)."""

    anisotropic = "anisotropic"
    isotropic = "isotropic"


app = typer.Typer(
    name="pcassoc",
    help="Link radar persistent scatterers to the LiDAR points and building facets they "
    "come from.",
    add_completion=False,
    # plain help, as Unix tools print it: rich's boxes cost ~0.12 s of every --help
    rich_markup_mode=None,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)

_state = {"debug": False, "quiet": False}


def _version(value: bool) -> None:
    if value:
        from . import __version__

        typer.echo(f"pcassoc {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    verbose: Annotated[int, typer.Option("-v", "--verbose", count=True,
                                         help="More log output (-vv for debug logs).")] = 0,
    quiet: Annotated[bool, typer.Option("--quiet", "-q",
                                        help="No progress bars or reports.")] = False,
    debug: Annotated[bool, typer.Option("--debug",
                                        help="Show tracebacks on errors.")] = False,
    version: Annotated[Optional[bool], typer.Option("--version", callback=_version,
                                                    is_eager=True,
                                                    help="Print the version and exit.")] = None,
) -> None:
    """pcassoc: which real-world object does each radar scatterer come from?"""
    import logging

    _state["debug"] = debug
    _state["quiet"] = quiet
    level = logging.WARNING - 10 * verbose if not quiet else logging.ERROR
    logging.basicConfig(level=max(level, logging.DEBUG), stream=sys.stderr,
                        format="%(levelname)s %(name)s: %(message)s")
    # dask.distributed sets its own loggers' level (INFO) when first imported, after this,
    # and they log through this handler: the command's level holds for them too, in this
    # process and in the workers it starts (unless the user set it)
    os.environ.setdefault("DASK_LOGGING__DISTRIBUTED",
                          logging.getLevelName(max(level, logging.WARNING)).lower())


def _say(text: str) -> None:
    if not _state["quiet"]:
        typer.echo(text)


def _announce_compiles(lidar: bool, facets: bool, linking: bool) -> None:
    """Say now which of the run's kernels compile (a first run), before any step starts:
    the processes it starts (the facet pool, Dask workers) then say nothing again."""
    from .compile_notice import announce

    announce(*[name for name, used in (("LiDAR reading", lidar), ("facet", lidar and facets),
                                       ("linking", linking)) if used])


# options shared by the LiDAR commands, beside the declared ones (pcassoc.option_specs)
LidarTiles = Annotated[list[Path], typer.Option(
    "--lidar", help="LAS/LAZ tiles: files, folders or quoted glob patterns; repeat the "
    "option or give several files after it.", show_default=False)]
# a FacetParams field: declared there ([facets] seed in pipelines)
Seed = Annotated[int, typer.Option("--seed", help="RANSAC seed of the facet step.")]
_OUT, _LIDAR_CRS = flag_spec("--out"), flag_spec("--lidar-crs")

# the solid-earth tide's implementation (pcassoc.sar.corrections.tide)
class TideModel(str, Enum):
    pytmd = "pytmd"
    pysolid = "pysolid"


TideModelOption = Annotated[TideModel, typer.Option(
    "--tide-model", help="Implementation of the IERS 2010 solid-earth tide: pyTMD (MIT, "
    "default) or pysolid (GPL-3.0: pip install pcassoc[tide]).")]


# per-epoch atmosphere (pcassoc.sar.corrections.atmosphere_inputs)
ZenithDelaysOption = Annotated[Optional[Path], typer.Option(
    "--zenith-delays", help="Measured zenith total delays per date (CSV date,value, "
    "metres; GNSS or a weather model): replace the standard atmosphere on those dates.")]
TecTableOption = Annotated[Optional[Path], typer.Option(
    "--tec-table", help="Vertical TEC per date (CSV date,value, TECU) instead of 10 TECU.")]
IonexOption = Annotated[Optional[list[Path]], typer.Option(
    "--ionex", help="IONEX TEC maps covering the acquisitions (repeat for several days): "
    "the TEC at each line of sight's pierce point.")]


@app.command()
@with_run_options("voxel_m", "sigma_lidar_m")
@with_declared_options(_OUT, _LIDAR_CRS, flag_spec("--target-crs"), *FOOTPRINT_OPTIONS)
def facets(
    *,
    lidar: LidarTiles,
    out,
    lidar_crs,
    target_crs,
    covariance: Annotated[Covariance, typer.Option("--covariance", help="Member covariance "
                                                   "model.")] = Covariance.anisotropic,
    no_reconstruct: Annotated[bool, typer.Option("--no-reconstruct", help="Do not build "
                                                 "facades from roof outlines.")] = False,
    seed: Seed = 0,
    footprints,
    footprints_layer,
    footprints_crs,
    footprints_id,
    run_options: Optional[dict] = None,
) -> None:
    """Extract building and ground facets from LiDAR tiles.

    Writes OUT/facets.csv, OUT/facets.geojson (RFC 7946), OUT/facet_points.ply and
    OUT/facets.ply.
    """
    from .export import write_facets
    from .export.atomic import check_output_dir
    from .facets import FacetParams, extract_facets, voxel_downsample
    from .facets.extract import start_processes
    from .geodesy.crs import require_metric
    from .io import lidar_crs as _lidar_crs, lidar_point_count, read_lidar
    from .io.tile_index import expand_sources
    from .report import facets_summary, footprints_summary

    progress = not _state["quiet"]
    # options first: a bad value fails before any tile is read
    check_output_dir(out)
    params = FacetParams(covariance=covariance.value, reconstruct_facades=not no_reconstruct,
                         seed=seed)
    source = footprint_source(footprints, footprints_layer, footprints_crs, footprints_id)
    for field, value in run_options.items():
        spec(field).check(value)
    voxel, sigma_lidar = run_options["voxel_m"], run_options["sigma_lidar_m"]
    lidar = expand_sources(lidar)  # folders and quoted glob patterns, as link takes them
    _announce_compiles(lidar=True, facets=True, linking=False)
    crs = _lidar_crs(lidar, lidar_crs, target_crs)  # the header checks, and the CRS
    require_metric(crs)
    shapes = source.read(crs) if source is not None else None
    start_processes(lidar_point_count(lidar, lidar_crs))  # they start while reading
    points = voxel_downsample(read_lidar(lidar, crs=lidar_crs, sigma_m=sigma_lidar,
                                         progress=progress, target_crs=target_crs), voxel)
    if shapes is not None:
        from .workflow import footprints_meeting

        shapes = footprints_meeting(shapes, points)
    result = extract_facets(points, params, progress=progress, footprints=shapes)
    outputs = write_facets(result, out)
    _say(facets_summary(result, points.classification))
    if shapes is not None:
        from .export.footprint_check import write_footprint_check
        from .facets.footprint_walls import footprint_check

        check = footprint_check(result, shapes)
        outputs["footprints"] = write_footprint_check(check, out)
        _say(footprints_summary(check))
    for path in outputs.values():
        _say(f"wrote {path}")


@app.command()
def position(
    product: Annotated[Path, typer.Option("--product", help="SAR product: ENVISAT .N1, "
                                          "Sentinel-1 annotation/SAFE/zip, DORIS .res or a "
                                          "TOML description.")],
    ps: Annotated[Path, typer.Option("--ps", help="Scatterers in radar coordinates (CSV: "
                                     "id, line, pixel, cross_range_m or height_m, sigma_r_m, "
                                     "sigma_a_m, sigma_c_m).")],
    out: Annotated[Path, typer.Option("--out", help="Output CSV (id,x,y,z,cxx..czz + radar "
                                      "columns).")],
    crs: Annotated[str, typer.Option("--crs", help="Output CRS (projected, metres).")] =
        "EPSG:7415",
    orbit: Annotated[Optional[Path], typer.Option("--orbit", help="Sentinel-1 .EOF orbit "
                                                  "file.")] = None,
    reference_height: Annotated[Optional[float], typer.Option(
        "--reference-height", help="Ellipsoidal height (m, orbit frame: ITRF) of the "
        "cross-range reference point; a reference_height_m column overrides it.")] = None,
    frame: Annotated[PlateFrame, typer.Option(
        "--frame", help="Plate frame of the output: auto (ETRF2000 for European CRSs "
        "recognised by datum name), ETRF2000 or ITRF.")] = PlateFrame.auto,
    no_lo_drift: Annotated[bool, typer.Option(
        "--no-lo-drift", help="No local-oscillator drift correction (ENVISAT).")] = False,
    no_bistatic: Annotated[bool, typer.Option(
        "--no-bistatic", help="No bistatic azimuth correction.")] = False,
    no_doppler_range: Annotated[bool, typer.Option(
        "--no-doppler-range", help="No range-Doppler coupling correction (Sentinel-1).")
    ] = False,
    no_fm_rate_mismatch: Annotated[bool, typer.Option(
        "--no-fm-rate-mismatch", help="No azimuth FM-rate mismatch correction "
        "(Sentinel-1).")] = False,
    no_troposphere: Annotated[bool, typer.Option(
        "--no-troposphere", help="No tropospheric path delay.")] = False,
    no_ionosphere: Annotated[bool, typer.Option(
        "--no-ionosphere", help="No ionospheric path delay.")] = False,
    no_tide: Annotated[bool, typer.Option("--no-tide", help="No solid-earth tide.")] = False,
    tide_model: TideModelOption = TideModel.pytmd,
    zenith_delays: ZenithDelaysOption = None,
    tec_table: TecTableOption = None,
    ionex: IonexOption = None,
    no_calibration: Annotated[bool, typer.Option(
        "--no-calibration", help="Do not add the profile's calibration offsets.")] = False,
) -> None:
    """Position scatterers in 3-D with their error ellipsoids (the radar side).

    Applies the timing corrections of the sensor profile, geocodes with cross range,
    propagates the radar precision to a covariance and writes it in the output CRS.
    """
    from .export.atomic import check_output_file
    from .export.scatterers import write_scatterers_csv
    from .geodesy import crs_from_user_input
    from .io.radar_ps import read_radar_ps
    from .sar.corrections.atmosphere_inputs import atmosphere_inputs
    from .sar.position_table import position_scatterers
    from .sar.positioning import Corrections
    from .sar.products import open_product

    check_output_file(out)
    target = crs_from_user_input(crs, "--crs")
    corrections = Corrections(
        lo_drift=not no_lo_drift, bistatic=not no_bistatic,
        doppler_range=not no_doppler_range, fm_rate_mismatch=not no_fm_rate_mismatch,
        troposphere=not no_troposphere, ionosphere=not no_ionosphere,
        solid_earth_tide=not no_tide,
        calibration=not no_calibration, tide_model=tide_model.value,
        **atmosphere_inputs(zenith_delays, tec_table, ionex or ()),
    )
    sar = open_product(product, orbit)
    table = read_radar_ps(ps)
    result = position_scatterers(sar, table, target, reference_height, corrections, frame.value)
    path = write_scatterers_csv(result, out)
    _say(f"positioned {len(result.ids)} scatterers from {sar.sensor} {sar.first_line_time}")
    _say(f"wrote {path}")


@app.command()
def calibrate(
    out: Annotated[Path, typer.Option("--out", help="Per-peak differences (CSV).")],
    reflectors: Annotated[Optional[Path], typer.Option(
        "--reflectors", help="Surveyed corner reflectors (CSV: cr_id, lon, lat, h; "
        "ETRF2000); with --peaks.")] = None,
    peaks: Annotated[Optional[Path], typer.Option(
        "--peaks", help="Measured peaks (CSV: product, cr_id, line, pixel; product paths "
        "relative to the table); with --reflectors.")] = None,
    station: Annotated[Optional[Path], typer.Option(
        "--station", help="A gecoris station log (JSON, .json.gz) instead of --reflectors "
        "and --peaks: its good epochs, orbits, timing and peaks.")] = None,
    stack_id: Annotated[Optional[str], typer.Option(
        "--stack", help="The stack of the station log (its id, e.g. s1_asc175), when it "
        "holds several.")] = None,
    frame: Annotated[str, typer.Option(
        "--survey-frame", help="Frame of the surveyed coordinates: ETRF2000, ITRF2014, … or "
        "EPSG:nnnn of a geocentric CRS.")] = "ETRF2000",
    no_tide: Annotated[bool, typer.Option("--no-tide", help="No solid-earth tide.")] = False,
    tide_model: TideModelOption = TideModel.pytmd,
    zenith_delays: ZenithDelaysOption = None,
    tec_table: TecTableOption = None,
    ionex: IonexOption = None,
    epoch_table: Annotated[Optional[Path], typer.Option(
        "--epoch-table", help="Also write the per-epoch correction table (CSV: the shift "
        "of each correction and the CR residuals with each one left out) and print its "
        "summary; about seven times the work.")] = None,
) -> None:
    """Estimate the calibration offsets a_cal, r_cal from corner reflectors (eqs. 3-6)."""
    from .export.atomic import check_output_file
    from .export.calibration import write_calibration_differences, write_epoch_table
    from .sar.corner_reflector_stack import load_cr_stack
    from .sar.corrections.atmosphere_inputs import atmosphere_inputs
    from .sar.calibration import correction_epoch_table, estimate_calibration
    from .sar.positioning import Corrections

    check_output_file(out)
    if epoch_table is not None:
        check_output_file(epoch_table)
    if station is not None:
        if reflectors is not None or peaks is not None:
            raise InputError("--station: give a station log or --reflectors with --peaks, "
                             "not both")
        from .sar.gecoris import read_gecoris_station

        stack = read_gecoris_station(station, stack_id)
    elif reflectors is None or peaks is None:
        raise InputError("calibrate: give --reflectors and --peaks, or --station")
    elif stack_id is not None:
        raise InputError("--stack: names a stack of a station log (--station)")
    else:
        stack = load_cr_stack(reflectors, peaks)
    corrections = Corrections(solid_earth_tide=not no_tide, tide_model=tide_model.value,
                              **atmosphere_inputs(zenith_delays, tec_table, ionex or ()))
    result = estimate_calibration(stack.products, stack.reflectors, stack.peaks, corrections,
                                  frame)
    write_calibration_differences(result, out)
    _say(result.summary())
    _say(f"wrote {out}")
    if epoch_table is not None:
        table = correction_epoch_table(stack.products, stack.reflectors, stack.peaks,
                                       corrections, frame, result)
        write_epoch_table(table, epoch_table)
        _say(table.summary())
        _say(f"wrote {epoch_table}")


@app.command("link")
@with_run_options()
@with_declared_options(*LINK_OPTIONS)
def link_command(
    *,
    ps,
    out,
    lidar,
    citymodel,
    citymodel_crs,
    lod,
    footprints,
    footprints_layer,
    footprints_crs,
    footprints_id,
    model_spacing,
    model_sigma,
    lidar_crs,
    target_crs,
    ps_crs,
    ps_format,
    look_incidence,
    look_heading,
    look_side,
    sensor,
    ps_quality,
    egms_height,
    keep_ds,
    ps_column,
    ps_series,
    ps_series_unit,
    no_facets,
    temperature,
    plot,
    plot_ps,
    view,
    seed: Seed = 0,
    workers,
    scheduler,
    keep_going,
    run_options: Optional[dict] = None,
) -> None:
    """Link each scatterer to the most probable LiDAR point or facet (docs/method.md section 4).

    Writes OUT/links.csv, OUT/links.geojson (RFC 7946), OUT/links.parquet (GeoParquet),
    OUT/links.ply and OUT/ellipsoids.ply (the first 10 000 scatterers'; --ellipsoid-limit),
    or the --formats named (also links.gpkg).  Unlinked scatterers stay in the outputs
    with their reason.  Products with displacement series (DePSI, EGMS) also give
    OUT/objects.csv, OUT/timeseries.csv and OUT/scatterers_deformation.csv.
    Several tiles (files, folders, glob patterns) are processed tile by tile with a halo,
    in this process or on Dask (--workers, --scheduler), with the same outputs.
    """
    from .facets import FacetParams
    from .workflow import AssociationOptions, CityModel, PsTable, associate

    lidar = lidar or []
    angles = look_angles(look_incidence, look_heading, len(ps))
    # one table is read as it is; several are one track each (pcassoc.io.ps_tracks)
    ps = ps[0] if len(ps) == 1 else [PsTable(path, look_angles_deg=a)
                                     for path, a in zip(ps, angles)]
    options = AssociationOptions(
        lidar_crs=lidar_crs, target_crs=target_crs, ps_crs=ps_crs,
        facets=None if no_facets else FacetParams(seed=seed),
        ps_format=ps_format,
        ps_options=ps_reader_options(
            look_side=look_side, sensor=sensor, ps_quality=ps_quality, egms_height=egms_height,
            keep_ds=keep_ds, ps_column=ps_column, ps_series=ps_series,
            ps_series_unit=ps_series_unit),
        look_angles_deg=angles[0] if len(angles) == 1 else None,
        citymodel=None if citymodel is None else CityModel(
            citymodel, citymodel_crs, lod, model_spacing, model_sigma),
        temperature=temperature,
        plots=tuple(plot or ()), plot_ps=tuple(plot_ps) if plot_ps else None,
        view=view,
        footprints=footprint_source(footprints, footprints_layer, footprints_crs,
                                    footprints_id),
        **run_options,
    )
    if citymodel is None and (citymodel_crs or lod):
        raise InputError("--citymodel-crs/--lod: give the city model (--citymodel FILE)")
    if not lidar and citymodel is None:
        raise InputError("--lidar: give at least one LAS/LAZ tile, or --citymodel FILE")
    if not lidar and (workers is not None or scheduler is not None):
        # without --lidar nothing would be tiled: the option would be silently ignored
        raise InputError("--workers/--scheduler: they run LiDAR tiles; a city model without "
                         "--lidar is linked in one run: leave them out")
    progress = not _state["quiet"]
    _announce_compiles(lidar=bool(lidar), facets=not no_facets, linking=True)
    if lidar and tiled(lidar, workers, scheduler):
        from .tiling import associate_tiles

        result = associate_tiles(lidar, ps, out, options, workers=workers, scheduler=scheduler,
                                 keep_going=keep_going, progress=progress)
    else:
        result = associate(lidar, ps, out, options, progress=progress)
    _say(result.report)
    for path in result.outputs.values():
        _say(f"wrote {path}")


# arguments of the commands that redraw a run's output folder
RunDir = Annotated[Path, typer.Argument(help="Output folder of a run (links.csv, and "
                                        "facets.ply / facet_points.ply when written).")]
BackgroundLidar = Annotated[Optional[list[Path]], typer.Option(
    "--lidar", help="LAS/LAZ tiles to draw as background points and candidates: files, "
    "folders or quoted glob patterns; repeat the option or give several files after it.",
    show_default=False)]


@app.command()
@with_declared_options(_LIDAR_CRS, flag_spec("--plot"), flag_spec("--plot-ps"),
                       flag_spec("--ellipsoid-sigma"))
def plot(
    *,
    run_dir: RunDir,
    lidar: BackgroundLidar = None,
    lidar_crs,
    plot,
    plot_ps,
    out: Annotated[Optional[Path], typer.Option(
        "--out", help="Folder of the pictures (default RUN_DIR/plots).")] = None,
    ellipsoid_sigma,
) -> None:
    """Draw a run's pictures: the link map(s), ellipsoid views in plan and side views, and
    the per-object time series when the run had displacement series."""
    from .plot.maps import write_plots
    from .plot.scene import Scene

    scene = Scene.from_output_dir(run_dir, lidar or None, lidar_crs=lidar_crs)
    # the per-object time series figure needs the fitted series, which the run's tables
    # summarise but do not hold: `pcassoc link --plot` draws it (docs/limitations.md)
    spec("ellipsoid_sigma").check(ellipsoid_sigma)
    written = write_plots(scene, out or run_dir / "plots", plot_ps or None,
                          list(plot or [PlotFormat.png.value]), sigma=ellipsoid_sigma)
    for path in written:
        _say(f"wrote {path}")


@app.command()
@with_declared_options(_LIDAR_CRS, flag_spec("--ellipsoid-sigma"))
def view(
    *,
    run_dir: RunDir,
    lidar: BackgroundLidar = None,
    lidar_crs,
    out: Annotated[Optional[Path], typer.Option(
        "--out", help="The HTML file (default RUN_DIR/view.html).")] = None,
    ellipsoid_sigma,
) -> None:
    """Write one self-contained HTML page with the run in 3-D: points, facets, error
    ellipsoids and links; click a scatterer for its link, score and series."""
    from .plot.html import write_view
    from .plot.scene import Scene

    scene = Scene.from_output_dir(run_dir, lidar or None, lidar_crs=lidar_crs)
    spec("ellipsoid_sigma").check(ellipsoid_sigma)
    path = write_view(scene, out or run_dir / "view.html", sigma=ellipsoid_sigma)
    _say(f"wrote {path}")


@app.command()
@with_declared_options(*TILE_OPTIONS, *FOOTPRINT_OPTIONS)
def run(
    *,
    pipeline: Annotated[Path, typer.Argument(help="Pipeline TOML file (see pipelines/).")],
    workers,
    scheduler,
    keep_going,
    footprints,
    footprints_layer,
    footprints_crs,
    footprints_id,
) -> None:
    """Run a declarative pipeline file end to end (--footprints replaces the pipeline's
    [lidar] footprints)."""
    from .pipeline import load_pipeline, run_pipeline

    source = footprint_source(footprints, footprints_layer, footprints_crs, footprints_id)
    config = load_pipeline(pipeline)  # the checks run_pipeline starts with, as it makes them
    _announce_compiles(lidar=config.get("lidar") is not None, facets=True,
                       linking="radar" in config or "ps" in config)
    result = run_pipeline(pipeline, progress=not _state["quiet"], workers=workers,
                          scheduler=scheduler, keep_going=keep_going, footprints=source)
    _say(result.report)
    for path in result.outputs.values():
        _say(f"wrote {path}")
    _say(f"outputs are in {next(iter(result.outputs.values())).parent}")


def main() -> None:
    """Entry point of the ``pcassoc`` console script."""
    try:
        command = set_metavars(typer.main.get_command(app))
        command.main(args=spread_tile_lists(sys.argv[1:]), prog_name="pcassoc")
    except (PcassocError, OSError) as error:
        if _state["debug"]:
            raise
        message = str(error).splitlines()[0] if str(error) else type(error).__name__
        typer.echo(f"pcassoc: error: {message}", err=True)
        sys.exit(1)
    except KeyboardInterrupt:
        typer.echo("pcassoc: interrupted", err=True)
        sys.exit(130)
    except Exception as error:  # a bug or an unforeseen input: still one line, no traceback
        if _state["debug"]:
            raise
        typer.echo(f"pcassoc: internal error: {type(error).__name__}: "
                   f"{str(error).splitlines()[0] if str(error) else ''} "
                   "(rerun with --debug for the traceback)", err=True)
        sys.exit(1)
