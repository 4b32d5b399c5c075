"""The options of an association run (:func:`pcassoc.workflow.associate`, tiled runs,
pipelines): what is read, how the facets are made, how the scatterers are linked, what
is written.  Each checks its values when made: a bad option is refused in one line before
any file is read."""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from pathlib import Path

from .errors import InputError
from .facets import FacetParams
from .facets.surfaces import DEFAULT_MODEL_SIGMA_M, DEFAULT_SPACING_M
from .io.footprints import read_footprints
from .option_specs import DEFAULTS, OPTION_SPECS, spec_at, specs_of
from .types import Footprints

__all__ = ["AssociationOptions", "CityModel", "FootprintSource", "PsTable", "Truth"]


@dataclass(frozen=True)
class Truth:
    """Planted truth for scoring: a truth scene JSON and the PS table column holding each
    scatterer's true object id (``object_column``) or true facet id (``facet_column``);
    optionally the column naming each one's kind of phase centre (``kind_column``, e.g.
    dihedral, facade, curb), for shares per kind, and a table of the true objects' known
    motion (``motion``, :mod:`pcassoc.motion_truth`) to compare each object's east and up
    with."""

    scene: str | os.PathLike[str]
    object_column: str | None = None
    facet_column: str | None = None
    kind_column: str | None = None
    motion: str | os.PathLike[str] | None = None

    def __post_init__(self) -> None:
        if (self.object_column is None) == (self.facet_column is None):
            raise InputError("truth: name exactly one PS column: the true object's "
                             "(object_column) or the true facet's (facet_column)")


@dataclass(frozen=True)
class CityModel:
    """A city model as targets: a CityJSON file (1.0–2.0) or a mesh trimesh reads (OBJ,
    PLY, glTF/GLB, OFF, STL; by suffix).  ``crs``: needed when the file states none
    (meshes always), overrides it otherwise; ``lod``: e.g. ``"2.2"`` (CityJSON; default
    each object's highest); ``spacing_m``: grid of the sampled candidate points;
    ``sigma_m``: 1-sigma accuracy of the model's surfaces (see
    :mod:`pcassoc.facets.surfaces`)."""

    path: str | os.PathLike[str]
    crs: object = None
    lod: str | None = None
    spacing_m: float = DEFAULT_SPACING_M
    sigma_m: float = DEFAULT_MODEL_SIGMA_M

    def __post_init__(self) -> None:
        for option in specs_of("CityModel"):  # the numbers against their declarations
            if option.kind is float:
                option.check(getattr(self, option.field), f"citymodel {option.field}")


@dataclass(frozen=True)
class FootprintSource:
    """Building footprints to put the walls on (:func:`pcassoc.io.read_footprints`): a
    vector file (GeoPackage, GeoJSON, Shapefile, FlatGeobuf, … or CSV with a WKT column),
    its ``layer``, its ``crs`` (needed when the file states none, overrides it otherwise)
    and the column of the footprints' ids (``id_column``; default the first of the usual
    names, e.g. the BAG ``identificatie``)."""

    path: str | os.PathLike[str]
    layer: str | None = None
    crs: object = None
    id_column: str | None = None

    def read(self, target_crs: object) -> Footprints:
        """The footprints, in the horizontal CRS of ``target_crs`` (the LiDAR's)."""
        return read_footprints(self.path, layer=self.layer, crs=self.crs,
                               id_column=self.id_column, target_crs=target_crs)


@dataclass(frozen=True)
class PsTable:
    """One of several scatterer tables of a run, one per track
    (:mod:`pcassoc.io.ps_tracks`): its ``path``, its ``track`` name (default: the file's
    stem) and what it is read with where that differs from the run's options (None: the
    run's ``ps_format``, ``ps_crs``, ``look_angles_deg``, ``ps_options``)."""

    path: str | os.PathLike[str]
    track: str | None = None
    format: str | None = None
    crs: object = None
    look_angles_deg: tuple[float, float] | None = None
    options: dict | None = None

    @property
    def track_name(self) -> str:
        return self.track if self.track is not None else Path(self.path).stem

    def read_options(self, options: "AssociationOptions") -> "AssociationOptions":
        """``options`` with this table's own reading options in place of the run's."""
        given = {"ps_format": self.format, "ps_crs": self.crs,
                 "look_angles_deg": self.look_angles_deg, "ps_options": self.options}
        return dataclasses.replace(options, **{k: v for k, v in given.items()
                                               if v is not None})


@dataclass(frozen=True)
class AssociationOptions:
    """Options of :func:`pcassoc.associate` (see ``pcassoc link --help`` for their meaning).

    ``ps_format`` and ``ps_options`` say how the scatterers are read
    (:func:`pcassoc.read_ps_product`: ``incidence_deg``, ``heading_deg``, ``sensor``,
    ``quality``, …); ``vertical_check`` refuses PS heights in another vertical datum
    than the targets' (:func:`pcassoc.check_vertical`);
    ``temperature`` a ``date,value`` CSV to correlate the displacement series with;
    ``plots`` the picture formats (``("png",)``; empty: none) and ``plot_ps`` the
    scatterers drawn in ellipsoid views (default the most ambiguous); ``view`` writes
    ``view.html``.

    Examples
    --------
    >>> options = AssociationOptions(gate_probability=0.99, facets=None)  # points only
    >>> options.method, options.gate_probability, options.decide
    ('bhattacharyya', 0.99, 'candidate')
    >>> AssociationOptions(gate_probability=1.5)
    Traceback (most recent call last):
        ...
    pcassoc.errors.InputError: gate: expected a probability in (0, 1), got 1.5
    """

    lidar_crs: object = DEFAULTS["lidar_crs"]
    target_crs: object = DEFAULTS["target_crs"]
    ps_crs: object = DEFAULTS["ps_crs"]
    voxel_m: float = DEFAULTS["voxel_m"]
    sigma_lidar_m: float = DEFAULTS["sigma_lidar_m"]
    facets: FacetParams | None = field(default_factory=FacetParams)
    method: str = DEFAULTS["method"]
    gate_probability: float = DEFAULTS["gate_probability"]
    compare: tuple[str, ...] = DEFAULTS["compare"]
    ellipsoid_sigma: float = DEFAULTS["ellipsoid_sigma"]
    truth: Truth | None = None
    #: False: no ellipsoids.ply (about 10 KB per scatterer)
    ellipsoids: bool = DEFAULTS["ellipsoids"]
    #: only the first this many scatterers get an ellipsoid in ellipsoids.ply (0: all)
    ellipsoid_limit: int = DEFAULTS["ellipsoid_limit"]
    #: the formats the links are written in (pcassoc.export.links.write_links; None or
    #: empty: the default ones); ellipsoids=False drops "ellipsoids"
    formats: tuple[str, ...] = DEFAULTS["formats"]
    ps_format: str = DEFAULTS["ps_format"]
    ps_options: dict = field(default_factory=dict)
    vertical_check: bool = DEFAULTS["vertical_check"]
    vertical_tolerance_m: float = DEFAULTS["vertical_tolerance_m"]
    citymodel: CityModel | None = None
    #: building footprints: walls on their edges (pcassoc.facets.footprint_walls)
    footprints: FootprintSource | None = None
    temperature: str | os.PathLike[str] | None = DEFAULTS["temperature"]
    seasonal: bool = DEFAULTS["seasonal"]
    #: 1-sigma of the north motion in the east/up errors of several tracks, m/yr
    #: (pcassoc.deformation.object_motion)
    north_sigma_m_per_yr: float = DEFAULTS["north_sigma_m_per_yr"]
    plots: tuple[str, ...] = DEFAULTS["plots"]
    plot_ps: tuple[str, ...] | None = DEFAULTS["plot_ps"]
    view: bool = DEFAULTS["view"]
    #: also write the facets (facets.csv, .geojson, .ply, facet_points.ply), so that
    #: `pcassoc plot` / `pcassoc view` of the output folder can draw them
    write_facets: bool = DEFAULTS["write_facets"]
    #: link only to candidates the radar can see (pcassoc.association.visible_link)
    visibility: bool = DEFAULTS["visibility"]
    #: (incidence_deg, heading_deg) of the track, for tables without a line of sight
    #: (DePSI, pcassoc tables without angle columns); right-looking
    look_angles_deg: tuple[float, float] | None = None
    #: what a link decides first: 'object' (the gate's most probable object, then its
    #: best candidate) or 'candidate' (pcassoc.association.link)
    decide: str = DEFAULTS["decide"]
    #: label the ground at the foot of steps (curbs) ``curb`` (pcassoc.association.curbs)
    curbs: bool = DEFAULTS["curbs"]
    #: the object decision's prior over surfaces: "area" (every square metre alike) or
    #: "estimated" (each surface kind's scatterer density, from the scatterers:
    #: pcassoc.association.surface_prior)
    surface_prior: str = DEFAULTS["surface_prior"]

    def __post_init__(self) -> None:
        # a list from a pipeline file, nothing from a command line that does not give it:
        # the default formats (a run writes its links in some format)
        formats = (self.formats,) if isinstance(self.formats, str) else self.formats
        formats = formats or DEFAULTS["formats"]
        object.__setattr__(self, "formats", tuple(formats))
        for option in OPTION_SPECS:  # each value against its declaration
            option.check(getattr(self, option.field))
        spec_at("link", "compare").check(self.compare)
        if self.surface_prior == "estimated" and self.decide != "object":
            raise InputError("surface-prior: 'estimated' weighs the object decision; give "
                             "decide 'object' too (--decide object)")
        # the writers' own rule (any case, "SVG" too), not the declared choices: matplotlib
        # (0.5 s) only for runs that draw, not on every worker
        if self.plots:
            from .plot.figures import check_format

            for name in self.plots:
                check_format(name)
        if self.plot_ps and not self.plots:
            raise InputError("plot-ps: ellipsoid views are pictures; give their format too "
                             "(--plot png, [plots] formats)")
