"""Every option of an association run, declared once.

Each :class:`OptionSpec` names where its value goes (``owner``: the
:class:`~pcassoc.run_options.AssociationOptions` field, a :class:`~pcassoc.run_options.CityModel`
field, a keyword of :func:`pcassoc.read_ps_product`, …), its type, default, unit, help
text and valid values, the command-line flag and the pipeline key.  From these tables:

* ``AssociationOptions``, ``CityModel`` and ``FootprintSource`` take their defaults and
  check their values;
* the command line (:mod:`pcassoc.cli`) makes its ``--flag`` options, help and defaults
  (:mod:`pcassoc.cli_run_options`);
* the pipeline (:mod:`pcassoc.pipeline`) makes its schema entries (type, required, paths
  resolved against the file) and checks the values under the key's name (``link.gate``).

:data:`OPTION_SPECS` are the scalar run options, each an ``AssociationOptions`` field of
its own: adding one is one entry there and the field that uses it (its default taken from
:data:`DEFAULTS`); the command line and pipelines have it then.  :data:`LINK_SPECS` are the
other options of ``pcassoc link`` and of pipelines: inputs, the PS reader, the city model,
the footprints, pictures, baselines and tiles, which the command and the pipeline turn
into their objects themselves.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .constants import (DEFAULT_GATE_PROBABILITY, DEFAULT_LIDAR_SIGMA_M,
                        DEFAULT_MODEL_SIGMA_M, DEFAULT_MODEL_SPACING_M, LINK_DECISIONS,
                        DEFAULT_LINK_FORMATS, LINK_FORMATS, LINK_METHODS, PLOT_FORMATS,
                        PS_FORMATS, SURFACE_PRIORS)
from .errors import InputError

__all__ = ["DEFAULTS", "DEFAULT_LINK_FORMATS", "LINK_FORMATS", "LINK_SPECS", "OPTION_SPECS",
           "OptionSpec", "flag_spec", "spec", "spec_at", "specs_of"]

#: TOML value types of a declared kind (a path is a string)
_TOML_TYPES: dict[type, tuple[type, ...]] = {bool: (bool,), float: (int, float), int: (int,),
                                             dict: (dict,), str: (str,), Path: (str,)}


@dataclass(frozen=True)
class OptionSpec:
    """One option.

    ``field`` the name of the value where it goes: the attribute or keyword of ``owner``
    (``"AssociationOptions"``, ``"CityModel"``, ``"FootprintSource"``, ``"read_ps_product"``,
    ``"SeriesColumns"``, ``"read_lidar"``, ``"associate"``, ``"associate_tiles"``);
    ``kind`` ``float``, ``int``, ``bool``, ``str``, ``Path`` or ``dict``; ``default`` its
    value when not given (None: not given; the owner's own default applies);
    ``flag`` the command-line option (a ``--no-…`` flag with ``negated``: given, it sets
    the field False; None: pipelines only); ``section``/``key`` its place in a pipeline
    file (None: the command line only); ``multiple`` a repeatable flag and a TOML list of
    ``kind``; ``required`` needed on the command line and in its section, ``required_key``
    in its section only (the section's subject, e.g. ``[citymodel] path``); ``choices``
    the accepted strings; ``minimum``/``maximum`` (with ``open_low``/``open_high`` for
    strict bounds) the accepted range of a number, and ``expected`` its wording in errors
    (``"a probability in (0, 1)"``; for choices, instead of ``"one of …"``); ``unit`` of a
    number (``"m"``, ``"deg"``, or ``""``).
    """

    field: str
    kind: type
    default: object
    help: str
    flag: str | None
    section: str | None
    key: str | None
    negated: bool = False
    choices: tuple[str, ...] = ()
    minimum: float | None = None
    maximum: float | None = None
    open_low: bool = False
    open_high: bool = False
    expected: str = ""
    unit: str = ""
    owner: str = "AssociationOptions"
    multiple: bool = False
    required: bool = False
    required_key: bool = False

    @property
    def label(self) -> str:
        """The name errors use for a value from the command line or Python: the flag
        without dashes (``gate``, ``lidar-sigma``; ``ellipsoids`` for ``--no-ellipsoids``),
        or the field of a pipeline-only option (``compare``)."""
        if self.flag is None:
            return self.field
        name = self.flag.lstrip("-")
        return name[3:] if self.negated else name

    @property
    def parameter(self) -> str | None:
        """The command-line function's parameter name (``no_ellipsoids``)."""
        return None if self.flag is None else self.flag.lstrip("-").replace("-", "_")

    @property
    def toml_types(self) -> tuple[type, ...]:
        """The TOML value types its key accepts (a list for ``multiple``)."""
        return (list,) if self.multiple else _TOML_TYPES[self.kind]

    def check(self, value: object, label: str | None = None) -> None:
        """Raise :class:`InputError` ``"<label>: expected …, got …"`` unless ``value`` (each
        of its items, for ``multiple``) is valid (``label`` defaults to :attr:`label`)."""
        label = label or self.label
        for item in (value if self.multiple else (value,)):
            self._check_one(item, label)

    def _check_one(self, value: object, label: str) -> None:
        if self.kind is bool:
            if not isinstance(value, (bool, np.bool_)):
                raise InputError(f"{label}: expected true or false, got {value!r}")
            return
        if self.choices:
            if value not in self.choices:
                expected = self.expected or f"one of {', '.join(self.choices)}"
                raise InputError(f"{label}: expected {expected}, got {value!r}")
            return
        if self.kind not in (float, int):  # strings, paths and tables: their readers check
            return
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
            raise InputError(f"{label}: expected a number, got {value!r}")
        low_ok = (self.minimum is None
                  or (value > self.minimum if self.open_low else value >= self.minimum))
        high_ok = (self.maximum is None
                   or (value < self.maximum if self.open_high else value <= self.maximum))
        if not (math.isfinite(value) and low_ok and high_ok):
            raise InputError(f"{label}: expected {self.expected}, got {value}")

#: every scalar run option, in the order of ``pcassoc link --help``
OPTION_SPECS: tuple[OptionSpec, ...] = (
    OptionSpec("voxel_m", float, 0.0, "Voxel downsampling edge, metres (0: off).",
               "--voxel", "downsample", "voxel_m", minimum=0.0,
               expected="a voxel size >= 0 m", unit="m"),
    OptionSpec("sigma_lidar_m", float, DEFAULT_LIDAR_SIGMA_M,
               "1-sigma LiDAR point precision, metres.", "--lidar-sigma", "lidar", "sigma_m",
               minimum=0.0, open_low=True, expected="a precision > 0 m", unit="m"),
    OptionSpec("gate_probability", float, DEFAULT_GATE_PROBABILITY,
               "Chi-squared (3 dof) probability of the Mahalanobis gate.", "--gate", "link",
               "gate", minimum=0.0, maximum=1.0, open_low=True, open_high=True,
               expected="a probability in (0, 1)"),
    OptionSpec("method", str, "bhattacharyya", "Ranking of the gated candidates.",
               "--method", "link", "method", choices=LINK_METHODS),
    OptionSpec("decide", str, "candidate",
               "candidate: link the best-ranked candidate; object: first the most probable "
               "object of the gate (building or street, weighed over all its candidates), "
               "then its best-ranked candidate.", "--decide", "link", "decide",
               choices=LINK_DECISIONS),
    OptionSpec("curbs", bool, False,
               "Label the ground at the foot of steps in the ground (curbs) 'curb', the "
               "street's.", "--curbs", "link", "curbs"),
    OptionSpec("surface_prior", str, "area",
               "With --decide object: weigh the candidates by area alone, or by each surface "
               "kind's scatterer density estimated from the scatterers.", "--surface-prior",
               "link", "surface_prior", choices=SURFACE_PRIORS),
    OptionSpec("vertical_check", bool, True,
               "Do not refuse PS heights far above or below the targets' surface (a "
               "vertical datum mix-up).", "--no-vertical-check", "link", "vertical_check",
               negated=True),
    OptionSpec("vertical_tolerance_m", float, 10.0,
               "Accepted offset of the median PS height outside the targets' local height "
               "range, metres.", "--vertical-tolerance", "link", "vertical_tolerance_m",
               minimum=0.0, open_low=True, expected="a length > 0 m", unit="m"),
    OptionSpec("seasonal", bool, True, "Fit linear models only (no annual term).",
               "--no-seasonal", "deformation", "seasonal", negated=True),
    OptionSpec("north_sigma_m_per_yr", float, 0.0,
               "With several tracks: 1-sigma of the north motion allowed for in each "
               "object's east and up errors, m/yr (0: north taken as zero; its shift is "
               "reported either way).", "--north-sigma", "deformation",
               "north_sigma_m_per_yr", minimum=0.0, expected="a velocity >= 0 m/yr"),
    OptionSpec("ellipsoid_sigma", float, 2.0,
               "Scale k of the k-sigma ellipsoids (ellipsoids.ply, the pictures' ellipses, "
               "the 3-D page).", "--ellipsoid-sigma",
               "link", "ellipsoid_sigma", minimum=0.0, open_low=True,
               expected="a scale > 0"),
    OptionSpec("ellipsoids", bool, True,
               "Do not write ellipsoids.ply (about 10 KB per scatterer: for tables of "
               "millions of PS).", "--no-ellipsoids", "link", "ellipsoids", negated=True),
    OptionSpec("ellipsoid_limit", int, 10_000,
               "Write the ellipsoids of the first N scatterers only (a viewer shows no more); "
               "0: all of them.", "--ellipsoid-limit", "link", "ellipsoid_limit",
               minimum=0, expected="a count >= 0 (0: all)"),
    OptionSpec("visibility", bool, False,
               "Link only to candidates the radar can see: on surfaces facing the sensor and "
               "not hidden from it (needs the line of sight: angle columns or "
               "--look-incidence/--look-heading).", "--visibility", "link", "visibility"),
    OptionSpec("write_facets", bool, False,
               "Also write the facets (facets.csv, .geojson, .ply, facet_points.ply), for "
               "`pcassoc plot` / `view` of OUT later.", "--write-facets", "output", "facets"),
    OptionSpec("formats", str, DEFAULT_LINK_FORMATS,
               "Write the links in this format; repeat for several (default: csv, geojson, "
               "parquet, ply, ellipsoids). --no-ellipsoids drops ellipsoids.", "--formats",
               "output", "formats", choices=LINK_FORMATS, multiple=True,
               expected="csv, geojson, parquet, gpkg, ply or ellipsoids"),
)

#: the other options of ``pcassoc link`` and of pipelines, in the order of their pipeline
#: sections and keys (which the pipeline's schema and its errors list in this order)
LINK_SPECS: tuple[OptionSpec, ...] = (
    # [lidar]: the tiles and the building footprints their walls stand on
    OptionSpec("lidar", Path, None, "LAS/LAZ tiles: files, folders or quoted glob patterns; "
               "repeat the option or give several files after it. Optional with --citymodel.",
               "--lidar", "lidar", "paths", owner="associate", multiple=True,
               required_key=True),
    OptionSpec("lidar_crs", str, None, "CRS of the tiles, overriding theirs (e.g. EPSG:7415 "
               "for AHN, whose tiles carry none).", "--lidar-crs", "lidar", "crs"),
    OptionSpec("target_crs", str, None, "Metric projected CRS the tiles are reprojected to "
               "as they are read (tiles in feet or another non-metric CRS; e.g. EPSG:26910): "
               "the run, its scatterers and outputs are in it.", "--target-crs", "lidar",
               "target_crs"),
    OptionSpec("classes", int, None, "ASPRS class codes of the points to read (default: "
               "all).", None, "lidar", "classes", owner="read_lidar", multiple=True),
    OptionSpec("path", Path, None, "Building footprints (BAG, BGT, OSM): GeoPackage, GeoJSON, "
               "Shapefile, FlatGeobuf or CSV with a WKT column; walls stand on their edges.",
               "--footprints", "lidar", "footprints", owner="FootprintSource"),
    OptionSpec("layer", str, None, "Layer of the footprints file (default: its first).",
               "--footprints-layer", "lidar", "footprints_layer", owner="FootprintSource"),
    OptionSpec("crs", str, None, "CRS of the footprints (needed when the file states none, "
               "e.g. CSV; overrides it otherwise).", "--footprints-crs", "lidar",
               "footprints_crs", owner="FootprintSource"),
    OptionSpec("id_column", str, None, "Column of the footprints' ids (default: "
               "identificatie, id, fid, … whichever is there).", "--footprints-id", "lidar",
               "footprints_id", owner="FootprintSource"),
    # [ps]: the scatterers and how they are read
    OptionSpec("ps", Path, None, "Scatterers: a pcassoc table (CSV or Parquet: id, x,y,z or "
               "lon,lat,h, and cxx..czz or sigma_r,sigma_a,sigma_c with "
               "incidence_deg,heading_deg; what `pcassoc position` writes), a DePSI export or "
               "an EGMS L2a/L2b CSV. Repeat for several tracks, one table each.", "--ps",
               "ps", "path", owner="associate", required=True, multiple=True),
    OptionSpec("ps_crs", str, None, "CRS of the PS coordinates (default: the LiDAR CRS; "
               "EPSG:4979 for lon,lat,h and DePSI; the EGMS columns' own).", "--ps-crs", "ps",
               "crs"),
    OptionSpec("ps_format", str, "auto", "Format of --ps (auto: from its header).",
               "--ps-format", "ps", "format",
               choices=PS_FORMATS),
    # the two make AssociationOptions.look_angles_deg, both or neither
    OptionSpec("incidence_deg", float, None, "Incidence angle of the track, degrees, for "
               "tables without angles (DePSI; pcassoc tables with cxx..czz, for "
               "--visibility); once for every --ps, or once per --ps in their order.",
               "--look-incidence", "ps", "incidence_deg", unit="deg",
               owner="AssociationOptions.look_angles_deg", multiple=True),
    OptionSpec("heading_deg", float, None, "Heading of the track, degrees clockwise from "
               "north, for tables without angles (right-looking); as --look-incidence.",
               "--look-heading", "ps", "heading_deg", unit="deg",
               owner="AssociationOptions.look_angles_deg", multiple=True),
    OptionSpec("look_side", str, None, "right (default) or left-looking sensor (DePSI).",
               "--look-side", "ps", "look_side", choices=("right", "left"),
               owner="read_ps_product"),
    OptionSpec("sensor", str, None, "Sensor of the precision model of products without "
               "covariances.", "--sensor", "ps", "sensor",
               choices=("sentinel-1", "envisat", "ers"), owner="read_ps_product"),
    OptionSpec("quality", str, None, "Which quality column of a DePSI or EGMS table models "
               "the sigmas.", "--ps-quality", "ps", "quality",
               choices=("coherence", "amplitude_dispersion"), owner="read_ps_product"),
    OptionSpec("height", str, None, "EGMS height column: height_wgs84 (default, ellipsoidal) "
               "or height (EGM2008; needs the EGM2008 grid).", "--egms-height", "ps",
               "height", choices=("height_wgs84", "height"), owner="read_ps_product"),
    OptionSpec("keep_ds", bool, False, "EGMS: keep distributed scatterers (mp_type > 0).",
               "--keep-ds", "ps", "keep_ds", owner="read_ps_product"),
    # a TOML table; on the command line repeated KEY=COLUMN strings (cli_link_options)
    OptionSpec("columns", dict, None, "Mapped tables (--ps-format mapped): KEY=COLUMN, e.g. "
               "id=PS_ID, lat=LAT, lon=LON, h=HEIGHT, coherence=COH, incidence_deg=INC, "
               "heading_deg=HDG; repeat.", "--ps-column", "ps", "columns",
               owner="read_ps_product"),
    OptionSpec("pattern", str, None, r"Mapped tables: regular expression of the displacement "
               r"columns whose first group is the YYYYMMDD date, e.g. 'D(\d{8})'.",
               "--ps-series", "ps", "series", owner="SeriesColumns"),
    OptionSpec("unit", str, "mm", "Mapped tables: unit of the displacement columns.",
               "--ps-series-unit", "ps", "series_unit", choices=("mm", "m"),
               owner="SeriesColumns"),
    # [citymodel]: a city model as targets
    OptionSpec("path", Path, None, "City model as targets, beside or instead of the LiDAR: "
               "CityJSON 1.0-2.0, or a mesh (OBJ, PLY, glTF/GLB, OFF, STL).", "--citymodel",
               "citymodel", "path", owner="CityModel", required_key=True),
    OptionSpec("crs", str, None, "CRS of the city model (needed when the file states none; "
               "meshes always).", "--citymodel-crs", "citymodel", "crs", owner="CityModel"),
    OptionSpec("lod", str, None, "CityJSON LOD to use, e.g. 2.2 (default: each object's "
               "highest).", "--lod", "citymodel", "lod", owner="CityModel"),
    OptionSpec("spacing_m", float, DEFAULT_MODEL_SPACING_M, "Spacing of the "
               "candidate points sampled on the model's surfaces, metres.", "--model-spacing",
               "citymodel", "spacing_m", minimum=0.0, open_low=True,
               expected="a length > 0 m", unit="m", owner="CityModel"),
    OptionSpec("sigma_m", float, DEFAULT_MODEL_SIGMA_M, "1-sigma "
               "accuracy of the model's surfaces, metres.", "--model-sigma", "citymodel",
               "sigma_m", minimum=0.0, open_low=True, expected="a length > 0 m", unit="m",
               owner="CityModel"),
    # [link]: baselines, pipelines only (the command line links with one --method)
    OptionSpec("compare", str, (), "Baseline rankings, also linked and scored against the "
               "truth.", None, "link", "compare", choices=LINK_METHODS, multiple=True),
    # [deformation]
    OptionSpec("temperature", Path, None, "Temperature series (CSV date,value; °C) to correlate "
               "the displacement series with.", "--temperature", "deformation",
               "temperature"),
    # [plots], [view]: pictures (a section given has defaults of its own: pcassoc.pipeline)
    OptionSpec("plots", str, (), "Picture format (png or svg); repeat for both. link: also "
               "draw the pictures, into OUT/plots/; plot: png when not given.", "--plot", "plots", "formats",
               choices=PLOT_FORMATS, expected="png or svg",
               multiple=True),
    OptionSpec("plot_ps", str, None, "Scatterer id to draw an ellipsoid view of; repeat "
               "(default: the most ambiguous links).", "--plot-ps", "plots", "ps",
               multiple=True),
    OptionSpec("view", bool, False, "Also write OUT/view.html, the interactive 3-D page.",
               "--view", "view", "enabled"),
    # [output]
    OptionSpec("out_dir", Path, None, "Output folder.", "--out", "output", "dir",
               owner="associate", required=True),
    # the command line only: no facets (a pipeline's facets are its [facets] section)...
    OptionSpec("facets", bool, True, "Link to the LiDAR points only (no facets, no "
               "reconstructed facades).", "--no-facets", None, None, negated=True,
               owner="AssociationOptions.facets"),
    # ... and the tiles' scheduling, which `pcassoc run` takes beside its pipeline file
    OptionSpec("workers", int, None, "Run the tiles on N local worker processes (Dask "
               "LocalCluster).", "--workers", None, None, owner="associate_tiles"),
    OptionSpec("scheduler", str, None, "Run the tiles on a running dask.distributed "
               "scheduler (e.g. tcp://host:8786).", "--scheduler", None, None,
               owner="associate_tiles"),
    OptionSpec("keep_going", bool, False, "Report a failed tile and go on with the others (its "
               "scatterers are unlinked, reason tile_failed).", "--keep-going", None, None,
               owner="associate_tiles"),
)

#: AssociationOptions field → default, for the dataclass
DEFAULTS: dict[str, object] = {s.field: s.default for s in (*OPTION_SPECS, *LINK_SPECS)
                               if s.owner == "AssociationOptions"}
_BY_FIELD = {s.field: s for s in OPTION_SPECS}
_BY_KEY = {(s.section, s.key): s for s in (*LINK_SPECS, *OPTION_SPECS) if s.section}
_BY_FLAG = {s.flag: s for s in (*LINK_SPECS, *OPTION_SPECS) if s.flag}


def spec(field: str) -> OptionSpec:
    """The spec of the scalar run option ``field`` (an ``AssociationOptions`` field)."""
    return _BY_FIELD[field]


def spec_at(section: str, key: str) -> OptionSpec:
    """The spec of the pipeline key ``section.key``."""
    return _BY_KEY[section, key]


def specs_of(owner: str) -> tuple[OptionSpec, ...]:
    """The specs whose values go to ``owner`` (``"CityModel"``), in declaration order."""
    return tuple(s for s in (*LINK_SPECS, *OPTION_SPECS) if s.owner == owner)


def flag_spec(flag: str) -> OptionSpec:
    """The spec of the command-line option ``flag`` (``"--model-spacing"``)."""
    return _BY_FLAG[flag]
