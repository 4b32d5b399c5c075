"""The ``pcassoc`` command: thin typer wrappers over the library.

Each command parses its options, calls one library function, writes its outputs and
prints a short report.  A :class:`~pcassoc.errors.PcassocError` (or an OS error such as a
missing file) becomes one line on stderr and exit code 1; usage errors exit with 2.
``--debug`` shows the full traceback instead.
"""

from __future__ import annotations

import logging
import sys
from enum import Enum
from pathlib import Path
from typing import Annotated, Optional

import typer

from . import __version__
from .constants import DEFAULT_LIDAR_SIGMA_M
from .errors import InputError, PcassocError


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
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)

_state = {"debug": False, "quiet": False}


def _version(value: bool) -> None:
    if value:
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
    _state["debug"] = debug
    _state["quiet"] = quiet
    level = logging.WARNING - 10 * verbose if not quiet else logging.ERROR
    logging.basicConfig(level=max(level, logging.DEBUG), stream=sys.stderr,
                        format="%(levelname)s %(name)s: %(message)s")


def _say(text: str) -> None:
    if not _state["quiet"]:
        typer.echo(text)


# options shared by the LiDAR commands
LidarTiles = Annotated[list[Path], typer.Option("--lidar", help="LAS/LAZ tile(s); repeat for "
                                                "several tiles.", show_default=False)]
OutDir = Annotated[Path, typer.Option("--out", help="Output folder.")]
LidarCrs = Annotated[Optional[str], typer.Option(
    "--lidar-crs", help="CRS of the tiles, overriding theirs (e.g. EPSG:7415 for AHN, whose "
    "tiles carry none).")]
VoxelM = Annotated[float, typer.Option("--voxel", help="Voxel downsampling edge, metres "
                                       "(0: off).")]
SigmaLidarM = Annotated[float, typer.Option("--sigma-lidar", help="1-sigma LiDAR point "
                                            "precision, metres.")]
Seed = Annotated[int, typer.Option("--seed", help="RANSAC seed of the facet step.")]
# options of the tiled runs (pcassoc.tiling)
Workers = Annotated[Optional[int], typer.Option(
    "--workers", help="Run the tiles on N local worker processes (Dask LocalCluster).")]
Scheduler = Annotated[Optional[str], typer.Option(
    "--scheduler", help="Run the tiles on a running dask.distributed scheduler "
    "(e.g. tcp://host:8786).")]
KeepGoing = Annotated[bool, typer.Option(
    "--keep-going", help="Report a failed tile and go on with the others (its scatterers "
    "are unlinked, reason tile_failed).")]


def _tiled(lidar: list[Path], workers: int | None, scheduler: str | None) -> bool:
    """Tile by tile (pcassoc.tiling) unless one plain file and no scheduler are given."""
    return (len(lidar) > 1 or workers is not None or scheduler is not None
            or not lidar[0].is_file())


@app.command()
def facets(
    lidar: LidarTiles,
    out: OutDir,
    lidar_crs: LidarCrs = None,
    voxel: VoxelM = 0.0,
    sigma_lidar: SigmaLidarM = DEFAULT_LIDAR_SIGMA_M,
    covariance: Annotated[Covariance, typer.Option("--covariance", help="Member covariance "
                                                   "model.")] = Covariance.anisotropic,
    no_reconstruct: Annotated[bool, typer.Option("--no-reconstruct", help="Do not build "
                                                 "facades from roof outlines.")] = False,
    seed: Seed = 0,
) -> None:
    """Extract building and ground facets from LiDAR tiles.

    Writes OUT/facets.csv, OUT/facets.geojson (RFC 7946) and OUT/facet_points.ply.
    """
    from .export import write_facets
    from .facets import FacetParams, extract_facets, voxel_downsample
    from .facets.extract import start_processes
    from .io import lidar_point_count, read_lidar
    from .report import facets_summary

    progress = not _state["quiet"]
    # options first: a bad value fails before any tile is read
    params = FacetParams(covariance=covariance.value, reconstruct_facades=not no_reconstruct,
                         seed=seed)
    if not voxel >= 0:
        raise InputError(f"--voxel: expected a voxel size >= 0 m, got {voxel}")
    start_processes(lidar_point_count(lidar, lidar_crs))  # they start while reading
    points = voxel_downsample(read_lidar(lidar, crs=lidar_crs, sigma_m=sigma_lidar,
                                         progress=progress), voxel)
    result = extract_facets(points, params, progress=progress)
    outputs = write_facets(result, out)
    _say(facets_summary(result))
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
    no_lo_drift: Annotated[bool, typer.Option("--no-lo-drift")] = False,
    no_bistatic: Annotated[bool, typer.Option("--no-bistatic")] = False,
    no_troposphere: Annotated[bool, typer.Option("--no-troposphere")] = False,
    no_ionosphere: Annotated[bool, typer.Option("--no-ionosphere")] = False,
    no_tide: Annotated[bool, typer.Option("--no-tide", help="No solid-earth tide.")] = False,
    no_calibration: Annotated[bool, typer.Option("--no-calibration")] = False,
) -> None:
    """Position scatterers in 3-D with their error ellipsoids (the radar side).

    Applies the timing corrections of the sensor profile, geocodes with cross range,
    propagates the radar precision to a covariance and writes it in the output CRS.
    """
    from .export.scatterers import write_scatterers_csv
    from .geodesy import crs_from_user_input
    from .io.radar_ps import read_radar_ps
    from .sar.position_table import position_scatterers
    from .sar.positioning import Corrections
    from .sar.products import open_product

    target = crs_from_user_input(crs, "--crs")
    corrections = Corrections(
        lo_drift=not no_lo_drift, bistatic=not no_bistatic, troposphere=not no_troposphere,
        ionosphere=not no_ionosphere, solid_earth_tide=not no_tide,
        calibration=not no_calibration,
    )
    sar = open_product(product, orbit)
    table = read_radar_ps(ps)
    result = position_scatterers(sar, table, target, reference_height, corrections, frame.value)
    path = write_scatterers_csv(result, out)
    _say(f"positioned {len(result.ids)} scatterers from {sar.sensor} {sar.first_line_time}")
    _say(f"wrote {path}")


@app.command()
def calibrate(
    reflectors: Annotated[Path, typer.Option("--reflectors", help="Surveyed corner "
                                             "reflectors (CSV: cr_id, lon, lat, h; ETRF2000).")],
    peaks: Annotated[Path, typer.Option("--peaks", help="Measured peaks (CSV: product, cr_id, "
                                        "line, pixel; product paths relative to the table).")],
    out: Annotated[Path, typer.Option("--out", help="Per-peak differences (CSV).")],
    frame: Annotated[str, typer.Option("--frame", help="Frame of the surveyed coordinates.")] =
        "ETRF2000",
    no_tide: Annotated[bool, typer.Option("--no-tide", help="No solid-earth tide.")] = False,
    epoch_table: Annotated[Optional[Path], typer.Option(
        "--epoch-table", help="Also write the per-epoch correction table (CSV: the shift "
        "of each correction and the CR residuals with each one left out) and print its "
        "summary; about seven times the work.")] = None,
) -> None:
    """Estimate the calibration offsets a_cal, r_cal from corner reflectors (eqs. 3-6)."""
    from .export.calibration import write_calibration_differences, write_epoch_table
    from .io.corner_reflectors import load_cr_stack
    from .sar.calibration import correction_epoch_table, estimate_calibration
    from .sar.positioning import Corrections

    stack = load_cr_stack(reflectors, peaks)
    corrections = Corrections(solid_earth_tide=not no_tide)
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


class Method(str, Enum):
    """Ranking of gated candidates (see pcassoc.association.link)."""

    bhattacharyya = "bhattacharyya"
    mahalanobis = "mahalanobis"
    euclidean = "euclidean"
    look = "look"


@app.command("link")
def link_command(
    lidar: LidarTiles,
    ps: Annotated[Path, typer.Option("--ps", help="Scatterers (CSV or Parquet: id, x,y,z or "
                                     "lon,lat,h, and cxx..czz or sigma_r,sigma_a,sigma_c with "
                                     "incidence_deg,heading_deg); what `pcassoc position` "
                                     "writes.")],
    out: OutDir,
    lidar_crs: LidarCrs = None,
    ps_crs: Annotated[Optional[str], typer.Option(
        "--ps-crs", help="CRS of the PS coordinates (default: the LiDAR CRS; EPSG:4979 for "
        "lon,lat,h).")] = None,
    voxel: VoxelM = 0.0,
    sigma_lidar: SigmaLidarM = DEFAULT_LIDAR_SIGMA_M,
    gate: Annotated[float, typer.Option("--gate", help="Chi-squared (3 dof) probability of "
                                        "the Mahalanobis gate.")] = 0.999,
    method: Annotated[Method, typer.Option("--method", help="Ranking of the gated "
                                           "candidates.")] = Method.bhattacharyya,
    no_facets: Annotated[bool, typer.Option("--no-facets", help="Link to the LiDAR points "
                                            "only (no facets, no reconstructed facades).")]
        = False,
    ellipsoid_sigma: Annotated[float, typer.Option("--ellipsoid-sigma", help="Scale k of the "
                                                   "k-sigma ellipsoids in ellipsoids.ply.")]
        = 2.0,
    no_ellipsoids: Annotated[bool, typer.Option(
        "--no-ellipsoids", help="Do not write ellipsoids.ply (about 10 KB per scatterer: "
        "for tables of millions of PS).")] = False,
    seed: Seed = 0,
    workers: Workers = None,
    scheduler: Scheduler = None,
    keep_going: KeepGoing = False,
) -> None:
    """Link each scatterer to the most probable LiDAR point or facet (method.md section 4).

    Writes OUT/links.csv, OUT/links.geojson (RFC 7946), OUT/links.ply and
    OUT/ellipsoids.ply (unless --no-ellipsoids).  Unlinked scatterers stay in the outputs
    with their reason.
    Several tiles (files, folders, glob patterns) are processed tile by tile with a halo,
    in this process or on Dask (--workers, --scheduler), with the same outputs.
    """
    from .facets import FacetParams
    from .workflow import AssociationOptions, associate

    options = AssociationOptions(
        lidar_crs=lidar_crs, ps_crs=ps_crs, voxel_m=voxel, sigma_lidar_m=sigma_lidar,
        facets=None if no_facets else FacetParams(seed=seed), method=method.value,
        gate_probability=gate, ellipsoid_sigma=ellipsoid_sigma, ellipsoids=not no_ellipsoids,
    )
    progress = not _state["quiet"]
    if _tiled(lidar, workers, scheduler):
        from .tiling import associate_tiles

        result = associate_tiles(lidar, ps, out, options, workers=workers, scheduler=scheduler,
                                 keep_going=keep_going, progress=progress)
    else:
        result = associate(lidar, ps, out, options, progress=progress)
    _say(result.report)
    for path in result.outputs.values():
        _say(f"wrote {path}")


@app.command()
def run(
    pipeline: Annotated[Path, typer.Argument(help="Pipeline TOML file (see pipelines/).")],
    workers: Workers = None,
    scheduler: Scheduler = None,
    keep_going: KeepGoing = False,
) -> None:
    """Run a declarative pipeline file end to end."""
    from .pipeline import run_pipeline

    result = run_pipeline(pipeline, progress=not _state["quiet"], workers=workers,
                          scheduler=scheduler, keep_going=keep_going)
    _say(result.report)
    for path in result.outputs.values():
        _say(f"wrote {path}")
    _say(f"outputs are in {next(iter(result.outputs.values())).parent}")


def main() -> None:
    """Entry point of the ``pcassoc`` console script."""
    try:
        app()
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
