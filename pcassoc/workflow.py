"""The association run that ``pcassoc link`` and pipelines share.

LiDAR tiles → (downsampling) → facets → candidates, and/or a city model's surfaces →
candidates; a scatterer table or PS product (pcassoc, DePSI, EGMS, mapped) → the
targets' CRS; the PS heights checked against the LiDAR (or model) surface; link; write
``links.csv``, ``links.geojson``, ``links.ply`` and ``ellipsoids.ply``; with
displacement series, the deformation per object (``objects.csv``, ``timeseries.csv``,
``scatterers_deformation.csv``); optionally pictures (``plots/``) and the 3-D page
(``view.html``), and the links (and baselines) scored against a planted truth.  Every
option and the inputs' headers are checked before the first tile is decoded.
"""

from __future__ import annotations

import dataclasses
import logging
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from .association.link import AMBIGUOUS_MARGIN
from .association.reach import check_targets_reach
from .chain import (baseline_links, footprints_meeting, link_candidates, link_scene,
                    linked_visibly, resolution_cell_m, with_visibility_decided)
from .errors import CrsError, InputError
from .evaluation import (FOOTPRINT_BUFFERS_M, LinkScore, TruthScene, footprint_rule,
                         load_truth_scene, score_links)
from .export.links import write_links
from .facets import voxel_downsample
from .facets.extract import start_processes
from .export.footprint_check import write_footprint_check
from .facets.surfaces import ModelTargets
from .export.atomic import check_output_dir
from .geodesy.crs import require_metric
from .io import lidar_crs, lidar_point_count, read_lidar
from .io.lidar import lidar_plan_extent
from .report import deformation_summary, kind_summary, links_summary, truth_summary
from .run_options import AssociationOptions, CityModel, FootprintSource, PsTable, Truth
from .sar.ps_products import read_ps_product
from .types import Candidates, Facets, Footprints, Links, Points, Scatterers

__all__ = ["AssociationOptions", "AssociationResult", "CityModel", "FootprintSource", "PsTable",
           "Truth",
           "associate", "associate_points", "check_extras_inputs", "check_model_crs",
           "footprints_meeting",
           "link_candidates", "linked_visibly", "read_city_model", "read_scatterers",
           "resolution_cell_m", "truth_report", "with_visibility_decided"]

#: Suffixes read as meshes (trimesh); every other city model file is read as CityJSON
MESH_SUFFIXES = (".obj", ".ply", ".glb", ".gltf", ".off", ".stl")

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class AssociationResult:
    """The links, the files written and a printable report."""

    links: Links
    outputs: dict[str, Path]
    report: str


def _true_objects(truth: Truth, scene: TruthScene, links: Links
                  ) -> tuple[np.ndarray, np.ndarray | None]:
    extra = links.scatterers.extra
    column = truth.object_column or truth.facet_column
    if column not in extra:
        raise InputError(f"{links.scatterers.source}: truth column {column!r} not found; "
                         f"columns carried along: {', '.join(extra) or 'none'}")
    try:
        values = np.array([int(v) for v in extra[column]], dtype=np.int64)
    except ValueError:
        raise InputError(f"{links.scatterers.source}: truth column {column!r} must hold "
                         "integer ids") from None
    if truth.object_column:
        return values, None
    return scene.object_of_facet(values), values


def truth_report(truth: Truth, by_method: dict[str, Links],
                 without_visibility: dict[str, Links] | None = None) -> str:
    """Share of scatterers linked to their true object (and facet) per method's links
    (all of the same scatterers, each method on the same candidates).

    ``without_visibility``: the same methods linked to every candidate, when
    ``by_method`` were linked under the visibility tests; both are reported, labelled.
    """
    scene = load_truth_scene(truth.scene)
    first = next(iter(by_method.values()))
    true_object, true_facet = _true_objects(truth, scene, first)

    def scored(links_by_method: dict[str, Links]) -> dict[str, LinkScore]:
        return {method: score_links(links, true_object, scene, true_facet)
                for method, links in links_by_method.items()}

    def shares(scores: dict[str, LinkScore]) -> dict[str, tuple[float, float]]:
        return {method: (score.share_right, score.share_right_facet
                         if true_facet is not None else float("nan"))
                for method, score in scores.items()}

    rules = {}  # the practitioners' 2-D rule, where the truth knows the footprints
    for buffer_m in FOOTPRINT_BUFFERS_M if scene.footprints else ():
        rules[f"footprint-{buffer_m:g}m"] = footprint_rule(
            first.scatterers.xyz[:, :2], scene.footprints, buffer_m)
    scores = scored(by_method)
    tables = {"with visibility" if without_visibility else "": shares(scores)}
    if without_visibility:
        tables["without visibility"] = shares(scored(without_visibility))
    for table in tables.values():
        table.update({name: (float(np.mean(found == true_object)), float("nan"))
                      for name, found in rules.items()})
    text = truth_summary(tables, len(first))
    if truth.kind_column:
        landed = {method: score.landed_object for method, score in scores.items()}
        text += "\n" + kind_summary(_truth_kinds(truth, first), true_object,
                                    {**landed, **rules})
    return text


def _truth_kinds(truth: Truth, links: Links) -> np.ndarray:
    extra = links.scatterers.extra
    if truth.kind_column not in extra:
        raise InputError(f"{links.scatterers.source}: truth kind column "
                         f"{truth.kind_column!r} not found; columns carried along: "
                         f"{', '.join(extra) or 'none'}")
    return np.asarray([str(v) for v in extra[truth.kind_column]], dtype=object)


def _object_results(deformation, out_dir: Path, options: AssociationOptions,
                    footprints, model: ModelTargets | None) -> dict[str, Path]:
    """objects.gpkg (objects with a footprint) and objects.city.json (a CityJSON model)."""
    from .export.object_results import (OBJECTS_CITYJSON, OBJECTS_GPKG,
                                        write_cityjson_attributes, write_object_layer)

    outputs: dict[str, Path] = {}
    if footprints is not None:
        written = write_object_layer(deformation, footprints, out_dir / OBJECTS_GPKG)
        if written is not None:
            outputs["objects_gpkg"] = written
    if (model is not None and options.citymodel is not None
            and Path(options.citymodel.path).suffix.lower() not in MESH_SUFFIXES):
        try:
            outputs["objects_cityjson"] = write_cityjson_attributes(
                deformation, model.object_names, options.citymodel.path,
                out_dir / OBJECTS_CITYJSON)
        except InputError as error:  # the model was read at the start: it changed since
            log.warning("%s not written: %s", OBJECTS_CITYJSON, error)
    return outputs


def _motion_against_truth(truth: Truth, deformation) -> str:
    """The report of each object's east and up against ``truth.motion``."""
    from .motion_truth import motion_truth_report, read_motion_truth

    true_object, _ = _true_objects(truth, load_truth_scene(truth.scene), deformation.links)
    return motion_truth_report(deformation, true_object, read_motion_truth(truth.motion))


def read_city_model(model: CityModel) -> ModelTargets:
    """The targets of a city model file (CityJSON, or a mesh by its suffix)."""
    if Path(model.path).suffix.lower() in MESH_SUFFIXES:
        from .facets.mesh import read_mesh

        if model.crs is None:
            raise CrsError(f"{model.path}: a mesh carries no CRS; give the CRS of its "
                           "coordinates (--citymodel-crs, [citymodel] crs)")
        return read_mesh(model.path, model.crs, spacing_m=model.spacing_m,
                         sigma_m=model.sigma_m)
    from .facets.citymodel import read_citymodel

    return read_citymodel(model.path, model.crs, model.lod, spacing_m=model.spacing_m,
                          sigma_m=model.sigma_m)


def check_model_crs(model: ModelTargets, crs) -> None:
    """Refuse a city model in another CRS than the LiDAR's (``crs``)."""
    if not model.facets.crs.equals(crs):
        raise CrsError(f"{model.source}: the city model is in {model.facets.crs.name}, the "
                       f"LiDAR in {crs.name}; give both in one CRS")


def read_scatterers(ps: str | os.PathLike[str] | Scatterers | PsTable
                    | Sequence[str | os.PathLike[str] | Scatterers | PsTable],
                    options: AssociationOptions, crs: object) -> Scatterers:
    """The scatterers of ``ps`` (a table or product, read as ``options`` say, or
    Scatterers already read) in ``crs``; refuses a temperature without series.

    A sequence of several tables is one table per track, merged with a ``track`` column
    (:func:`pcassoc.io.ps_tracks.merge_tracks`; a :class:`PsTable` names its track and
    its own reading options); a sequence of one is that table alone (with its track
    column when its PsTable names a track)."""
    if isinstance(ps, (list, tuple)):
        if not ps:
            raise InputError("--ps: give at least one scatterer table")
        tables = [t if isinstance(t, (Scatterers, PsTable)) else PsTable(t) for t in ps]
        named = isinstance(tables[0], PsTable) and tables[0].track is not None
        if len(tables) == 1 and not named:
            scatterers = _read_one(tables[0], options, crs)
        else:
            from .io.ps_tracks import merge_tracks

            names = [t.track_name if isinstance(t, PsTable) else Path(t.source).stem
                     for t in tables]
            scatterers = merge_tracks([_read_one(t, options, crs) for t in tables], names)
    else:
        scatterers = _read_one(ps, options, crs)
    check_extras_inputs(scatterers, options)
    return scatterers


def _read_one(ps: str | os.PathLike[str] | Scatterers | PsTable, options: AssociationOptions,
              crs: object) -> Scatterers:
    """One table of :func:`read_scatterers`, with its line of sight."""
    if isinstance(ps, PsTable):
        options, ps = ps.read_options(options), ps.path
    if isinstance(ps, Scatterers):
        scatterers = ps
        if (scatterers.crs is not None and crs is not None
                and not scatterers.crs.equals(crs)):
            raise InputError(f"{scatterers.source}: scatterers are in {scatterers.crs.name}, "
                             f"the targets in {crs.name}")
    else:
        scatterers = _read_product(ps, options, crs)
    if options.look_angles_deg is not None and scatterers.look is None:
        from .association.visibility import line_of_sight

        incidence, heading = options.look_angles_deg
        scatterers = dataclasses.replace(
            scatterers, look=line_of_sight(scatterers, incidence, heading))
    if options.visibility and scatterers.look is None:
        raise InputError(f"{scatterers.source}: visibility needs the line of sight: "
                         "incidence_deg and heading_deg columns, or the track's angles "
                         "(--look-incidence DEG --look-heading DEG)")
    return scatterers


def _read_product(ps: str | os.PathLike[str], options: AssociationOptions,
                  crs: object) -> Scatterers:
    """read_ps_product, given the track's angles when the format takes them (DePSI,
    mapped tables); a table with its own line of sight refuses them."""
    from .sar.ps_products import detect_format

    reader = dict(options.ps_options)
    angles = options.look_angles_deg
    fmt = detect_format(ps) if options.ps_format == "auto" else options.ps_format
    if angles is not None and fmt in ("depsi", "mapped"):
        reader.update(incidence_deg=angles[0], heading_deg=angles[1])
    scatterers = read_ps_product(ps, fmt, crs=options.ps_crs, target_crs=crs, **reader)
    if angles is not None and fmt not in ("depsi", "mapped") and scatterers.look is not None:
        own = "EGMS los_* columns" if fmt == "egms" else "incidence_deg, heading_deg columns"
        raise InputError(f"{scatterers.source}: the table gives its own line of sight "
                         f"({own}); leave out --look-incidence/--look-heading")
    return scatterers


def check_extras_inputs(scatterers: Scatterers, options: AssociationOptions) -> None:
    """Refuse, before any LiDAR is read or output written, what the steps after the
    links would: a temperature series without displacement series, unreadable or covering
    none of the epochs (or with too few epochs to fit), and ``plot_ps`` ids that are not
    among the scatterers."""
    series = scatterers.series
    if options.temperature is not None:
        from .deformation import MIN_EPOCHS, read_temperature_csv, temperature_at_epochs

        if series is None:
            raise InputError(f"{scatterers.source}: a temperature series was given, but the "
                             "scatterers have no displacement series to correlate it with")
        if len(series.dates) < MIN_EPOCHS:
            raise InputError(f"{scatterers.source}: a temperature series was given, but the "
                             f"displacement series have {len(series.dates)} epoch(s); a fit "
                             f"needs at least {MIN_EPOCHS}")
        temperature_at_epochs(read_temperature_csv(options.temperature), series.dates)
    if options.truth is not None and options.truth.motion is not None:
        from .motion_truth import read_motion_truth

        read_motion_truth(options.truth.motion)  # a bad table fails before any work
    if options.plot_ps:
        known = set(scatterers.ids)
        unknown = [ps_id for ps_id in options.plot_ps if ps_id not in known]
        if unknown:
            names = ", ".join(map(repr, unknown))
            raise InputError(f"--plot-ps / [plots] ps: no scatterer {names} in "
                             f"{scatterers.source} (of {len(scatterers)})")


def associate(lidar: Sequence[str | os.PathLike[str]] | None, ps: str | os.PathLike[str],
              out_dir: str | os.PathLike[str], options: AssociationOptions = AssociationOptions(),
              *, progress: bool = False) -> AssociationResult:
    """Link the scatterers of ``ps`` to the LiDAR tiles ``lidar`` and/or the city model
    of ``options.citymodel``; write to ``out_dir``.

    The table or product is read with :func:`pcassoc.read_ps_product` in
    ``options.ps_crs`` (default: the targets' CRS) and moved to the targets' CRS (the
    LiDAR's; the city model's without LiDAR); candidates are the facet members plus the
    remaining points (``options.facets`` None: the points only), plus the points sampled
    on the city model's surfaces.

    Examples
    --------
    The street sample, linked to its LiDAR points (no facets here, for speed):

    >>> import tempfile
    >>> result = associate(["samples/street/street_lidar.laz"], "samples/street/ps_street.csv",
    ...                    tempfile.mkdtemp(), AssociationOptions(facets=None, ellipsoids=False))
    >>> len(result.links), sorted(result.outputs)
    (438, ['csv', 'geojson', 'parquet', 'ply'])
    >>> print(result.report.splitlines()[1])
    400 of 438 scatterers linked (bhattacharyya, gate 0.999, 48254 gated candidates)
    """
    lidar = list(lidar or [])
    if not lidar and options.citymodel is None:
        raise InputError("lidar: give at least one LAS/LAZ tile, or a city model")
    check_output_dir(out_dir)
    # headers, the model and the PS table first: a bad input fails before tiles are decoded
    model = read_city_model(options.citymodel) if options.citymodel is not None else None
    crs = lidar_crs(lidar, options.lidar_crs, options.target_crs) if lidar else model.facets.crs
    if lidar:
        require_metric(crs)
    if model is not None:
        check_model_crs(model, crs)
    scatterers = read_scatterers(ps, options, crs)
    check_targets_reach(scatterers, options.gate_probability,
                        lidar_plan_extent(lidar, options.lidar_crs, options.target_crs)
                        if lidar else None,
                        model.facets.point_xyz if model is not None else None, crs.name)
    footprints = (options.footprints.read(crs)
                  if lidar and options.footprints is not None else None)
    points = None
    if lidar:
        if options.facets is not None:  # the facet step's processes start while reading
            start_processes(lidar_point_count(lidar, options.lidar_crs))
        # the full-density cloud is a temporary: only the downsampled one stays in memory
        points = voxel_downsample(read_lidar(lidar, crs=options.lidar_crs,
                                             sigma_m=options.sigma_lidar_m, progress=progress,
                                             target_crs=options.target_crs),
                                  options.voxel_m)
    return _associate_downsampled(points, scatterers, out_dir, options, progress, model,
                                  footprints)


def associate_points(points: Points | None, scatterers: Scatterers,
                     out_dir: str | os.PathLike[str],
                     options: AssociationOptions = AssociationOptions(), *,
                     progress: bool = False, model: ModelTargets | None = None,
                     footprints: Footprints | None = None) -> AssociationResult:
    """:func:`associate` on LiDAR points (or None) and scatterers already read (same CRS),
    and optionally a city model's targets already read (:func:`read_city_model`) and the
    footprints of ``options.footprints`` already read in the points' CRS."""
    if points is None and model is None:
        raise InputError("associate_points: give LiDAR points, a city model or both")
    check_output_dir(out_dir)
    check_extras_inputs(scatterers, options)
    if points is not None:
        points = voxel_downsample(points, options.voxel_m)
        if footprints is None and options.footprints is not None:
            footprints = options.footprints.read(points.crs)
    return _associate_downsampled(points, scatterers, out_dir, options, progress, model,
                                  footprints)


def _associate_downsampled(points: Points | None, scatterers: Scatterers,
                           out_dir: str | os.PathLike[str], options: AssociationOptions,
                           progress: bool, model: ModelTargets | None = None,
                           footprints: Footprints | None = None) -> AssociationResult:
    keep = bool(options.plots) or options.view or options.write_facets
    scene = link_scene(points, scatterers, options, model=model, footprints=footprints,
                       keep_facets=keep, progress=progress)
    links, candidates, facets, model = scene.links, scene.candidates, scene.facets, scene.model
    check, seen, report = scene.footprint_check, scene.visibility, scene.report
    report.append(links_summary(links, AMBIGUOUS_MARGIN))
    outside = links.reason == "outside_candidate_extent"
    if len(links) and outside.all():
        log.warning("%s: no scatterer lies within reach of the targets' extent; are the PS "
                    "coordinates in %s (--ps-crs)?", scatterers.source,
                    options.ps_crs or candidates.crs.name)
    if options.truth is not None:
        report.append(truth_report(options.truth, *baseline_links(
            scatterers, candidates, facets, points, options, links, seen)))
    # no link follows: the search grid kept with the candidates (1.7 GiB on a 1 km² tile)
    # goes before the writers
    candidates.index.clear()
    outputs = write_links(links, out_dir, ellipsoid_sigma=options.ellipsoid_sigma,
                          ellipsoids=options.ellipsoids, formats=options.formats,
                          ellipsoid_limit=options.ellipsoid_limit)
    if check is not None:
        outputs["footprints"] = write_footprint_check(check, out_dir)
    if model is not None:
        from .export.model_objects import write_model_objects

        outputs["model_objects"] = write_model_objects(model, Path(out_dir))
    if options.write_facets and facets is not None:
        from .export import write_facets

        outputs.update({f"facets_{key}": path
                        for key, path in write_facets(facets, out_dir).items()})
    if seen is not None and seen.facets:
        from .export.facet_visibility import write_facet_visibility

        outputs["facet_visibility"] = write_facet_visibility(
            facets, [(c["u_to_sensor"], f) for c, f in zip(seen.counts, seen.facets)],
            Path(out_dir))
    outputs.update(write_results_extras(links, out_dir, options, report, facets, points,
                                        candidates, object_footprints=scene.object_footprints,
                                        model=model))
    return AssociationResult(links, outputs, "\n".join(report))


def write_results_extras(links: Links, out_dir: str | os.PathLike[str],
                         options: AssociationOptions, report: list[str],
                         facets: Facets | None = None, points: Points | None = None,
                         candidates: Candidates | None = None, *, object_footprints=None,
                         model: ModelTargets | None = None) -> dict[str, Path]:
    """After the links: the deformation tables (when the scatterers have series) and the
    per-object results on the objects (``objects.gpkg`` of the ``object_footprints``,
    ``objects.city.json`` of a CityJSON ``model``), the pictures and the 3-D page (as
    ``options`` ask); a line each into ``report``."""
    outputs: dict[str, Path] = {}
    deformation = None
    series = links.scatterers.series
    if series is not None:
        from .deformation import MIN_EPOCHS, object_deformation
        from .export.deformation import write_deformation

        if len(series.dates) < MIN_EPOCHS:  # the links are still worth having
            report.append(f"deformation: {len(series.dates)} epoch(s); no models fitted "
                          f"(at least {MIN_EPOCHS} needed)")
        else:
            deformation = object_deformation(
                links, options.temperature, seasonal=options.seasonal,
                north_sigma_m_per_yr=options.north_sigma_m_per_yr)
            outputs.update(write_deformation(deformation, out_dir))
            report.append(deformation_summary(deformation))
            if options.truth is not None and options.truth.motion is not None:
                report.append(_motion_against_truth(options.truth, deformation))
            outputs.update(_object_results(deformation, Path(out_dir), options,
                                           object_footprints, model))
    if options.plots or options.view:
        from .plot.scene import Scene

        velocity = (None if deformation is None
                    else deformation.scatterer_fit.velocity_m_per_yr)
        scene = Scene.from_results(links, facets, points, candidates=candidates,
                                   velocity_m_per_yr=velocity, source=str(out_dir))
        if options.plots:
            from .plot.maps import write_plots

            written = write_plots(scene, Path(out_dir) / "plots", options.plot_ps,
                                  options.plots, sigma=options.ellipsoid_sigma,
                                  deformation=deformation, footprints=object_footprints)
            outputs.update({f"plot_{path.stem}_{path.suffix[1:]}": path for path in written})
            report.append(f"pictures: {len(written)} files in {Path(out_dir) / 'plots'}")
        if options.view:
            from .plot.html import write_view

            outputs["view"] = write_view(scene, Path(out_dir) / "view.html",
                                         sigma=options.ellipsoid_sigma)
    return outputs
