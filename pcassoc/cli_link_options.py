"""The options of ``pcassoc link`` other than the declared run options
(:mod:`pcassoc.cli_run_options`): inputs, readers, city model, footprints, pictures, tiles.
Kept apart so the command's signature reads as a list."""

from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import Annotated, Optional

import typer

__all__ = ["CitymodelCrsOption", "CitymodelOption", "EgmsHeightOption", "KeepDsOption",
    "LidarOption", "LodOption", "LookHeadingOption", "LookIncidenceOption",
    "LookSide", "LookSideOption", "ModelSigmaOption", "ModelSpacingOption",
    "NoFacetsOption", "PlotFormat", "PlotOption", "PlotPsOption",
    "PsColumnOption", "PsCrsOption", "PsFormat", "PsFormatOption", "PsOption",
    "PsQualityOption", "PsSeriesOption", "PsSeriesUnitOption", "SensorOption",
    "TemperatureOption", "ViewOption"]


class PsFormat(str, Enum):
    """Formats of scatterer tables and PS products (see pcassoc.sar.ps_products)."""

    auto = "auto"
    pcassoc = "pcassoc"
    depsi = "depsi"
    egms = "egms"
    mapped = "mapped"


class LookSide(str, Enum):
    """Side the sensor looks to (see pcassoc.sar.ps_products.read_depsi)."""

    right = "right"
    left = "left"


class PlotFormat(str, Enum):
    """Picture formats of `pcassoc plot` and `pcassoc link --plot`."""

    png = "png"
    svg = "svg"


PsOption = Annotated[Path, typer.Option("--ps", help="Scatterers: a pcassoc table (CSV or "
    "Parquet: id, x,y,z or lon,lat,h, and cxx..czz or "
    "sigma_r,sigma_a,sigma_c with incidence_deg,heading_deg; "
    "what `pcassoc position` writes), a DePSI export or an "
    "EGMS L2a/L2b CSV.")]
LidarOption = Annotated[Optional[list[Path]], typer.Option(
    "--lidar", help="LAS/LAZ tile(s); repeat for several tiles. Optional with "
    "--citymodel.", show_default=False)]
CitymodelOption = Annotated[Optional[Path], typer.Option(
    "--citymodel", help="City model as targets, beside or instead of the LiDAR: "
    "CityJSON 1.0-2.0, or a mesh (OBJ, PLY, glTF/GLB, OFF, STL).")]
CitymodelCrsOption = Annotated[Optional[str], typer.Option(
    "--citymodel-crs", help="CRS of the city model (needed when the file states none; "
    "meshes always).")]
LodOption = Annotated[Optional[str], typer.Option(
    "--lod", help="CityJSON LOD to use, e.g. 2.2 (default: each object's highest).")]
ModelSpacingOption = Annotated[float, typer.Option(
    "--model-spacing", help="Spacing of the candidate points sampled on the model's "
    "surfaces, metres.")]
ModelSigmaOption = Annotated[float, typer.Option(
    "--model-sigma", help="1-sigma accuracy of the model's surfaces, metres.")]
PsCrsOption = Annotated[Optional[str], typer.Option(
    "--ps-crs", help="CRS of the PS coordinates (default: the LiDAR CRS; EPSG:4979 for "
    "lon,lat,h and DePSI; the EGMS columns' own).")]
PsFormatOption = Annotated[PsFormat, typer.Option(
    "--ps-format", help="Format of --ps (auto: from its header).")]
LookIncidenceOption = Annotated[Optional[float], typer.Option(
    "--look-incidence", help="Incidence angle of the track, degrees, for tables "
    "without angles (DePSI; pcassoc tables with cxx..czz, for --visibility).")]
LookHeadingOption = Annotated[Optional[float], typer.Option(
    "--look-heading", help="Heading of the track, degrees clockwise from north, for "
    "tables without angles (right-looking).")]
LookSideOption = Annotated[Optional[LookSide], typer.Option(
    "--look-side", help="right (default) or left-looking sensor (DePSI).")]
SensorOption = Annotated[Optional[str], typer.Option(
    "--sensor", help="Sensor of the precision model of products without covariances: "
    "sentinel-1, envisat, ers.")]
PsQualityOption = Annotated[Optional[str], typer.Option(
    "--ps-quality", help="Which quality column models the sigmas: coherence or "
    "amplitude_dispersion.")]
EgmsHeightOption = Annotated[Optional[str], typer.Option(
    "--egms-height", help="EGMS height column: height_wgs84 (default, ellipsoidal) or "
    "height (EGM2008; needs the EGM2008 grid).")]
KeepDsOption = Annotated[bool, typer.Option(
    "--keep-ds", help="EGMS: keep distributed scatterers (mp_type > 0).")]
PsColumnOption = Annotated[Optional[list[str]], typer.Option(
    "--ps-column", help="Mapped tables (--ps-format mapped): KEY=COLUMN, e.g. id=PS_ID, "
    "lat=LAT, lon=LON, h=HEIGHT, coherence=COH, incidence_deg=INC, heading_deg=HDG; "
    "repeat.")]
PsSeriesOption = Annotated[Optional[str], typer.Option(
    "--ps-series", help=r"Mapped tables: regular expression of the displacement columns "
    r"whose first group is the YYYYMMDD date, e.g. 'D(\d{8})'.")]
PsSeriesUnitOption = Annotated[str, typer.Option(
    "--ps-series-unit", help="Mapped tables: unit of the displacement columns, mm or "
    "m.")]
NoFacetsOption = Annotated[bool, typer.Option("--no-facets", help="Link to the LiDAR points "
    "only (no facets, no reconstructed facades).")]
TemperatureOption = Annotated[Optional[Path], typer.Option(
    "--temperature", help="Temperature series (CSV date,value) to correlate the "
    "displacement series with.")]
PlotOption = Annotated[Optional[list[PlotFormat]], typer.Option(
    "--plot", help="Also write the pictures (OUT/plots/) in this format; repeat for "
    "both.")]
PlotPsOption = Annotated[Optional[list[str]], typer.Option(
    "--plot-ps", help="Scatterer id to draw an ellipsoid view of; repeat (default: the "
    "most ambiguous links).")]
ViewOption = Annotated[bool, typer.Option("--view", help="Also write OUT/view.html, the "
    "interactive 3-D page.")]
