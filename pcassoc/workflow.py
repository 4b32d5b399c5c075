"""The association run that ``pcassoc link`` and pipelines share.

LiDAR tiles → (downsampling) → facets → candidates; a positioned scatterer table → the
LiDAR CRS; link; write ``links.csv``, ``links.geojson``, ``links.ply`` and
``ellipsoids.ply``; optionally score the links (and baselines) against a planted truth.
Every option is checked before the first tile is read.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from .association import METHODS, candidates_from, link
from .association.link import AMBIGUOUS_MARGIN
from .constants import DEFAULT_LIDAR_SIGMA_M
from .errors import InputError
from .evaluation import TruthScene, load_truth_scene, score_links
from .export.links import write_links
from .facets import FacetParams, extract_facets, voxel_downsample
from .facets.extract import start_processes
from .export.atomic import check_output_dir
from .io import lidar_crs, lidar_point_count, read_lidar
from .io.ps_table import read_ps_table
from .report import facets_summary, links_summary, truth_summary
from .types import Candidates, Links, Points, Scatterers

__all__ = ["AssociationOptions", "AssociationResult", "Truth", "associate", "associate_points",
           "truth_report"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Truth:
    """Planted truth for scoring: a truth scene JSON and the PS table column holding each
    scatterer's true object id (``object_column``) or true facet id (``facet_column``)."""

    scene: str | os.PathLike[str]
    object_column: str | None = None
    facet_column: str | None = None

    def __post_init__(self) -> None:
        if (self.object_column is None) == (self.facet_column is None):
            raise InputError("truth: name exactly one PS column: the true object's "
                             "(object_column) or the true facet's (facet_column)")


@dataclass(frozen=True)
class AssociationOptions:
    """Options of :func:`associate` (see ``pcassoc link --help`` for their meaning)."""

    lidar_crs: object = None
    ps_crs: object = None
    voxel_m: float = 0.0
    sigma_lidar_m: float = DEFAULT_LIDAR_SIGMA_M
    facets: FacetParams | None = field(default_factory=FacetParams)
    method: str = "bhattacharyya"
    gate_probability: float = 0.999
    compare: tuple[str, ...] = ()
    ellipsoid_sigma: float = 2.0
    truth: Truth | None = None
    #: False: no ellipsoids.ply (about 10 KB per scatterer)
    ellipsoids: bool = True

    def __post_init__(self) -> None:
        for method in (self.method, *self.compare):
            if method not in METHODS:
                raise InputError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
        if not 0.0 < self.gate_probability < 1.0:
            raise InputError(f"gate: expected a probability in (0, 1), got {self.gate_probability}")
        if not (np.isfinite(self.voxel_m) and self.voxel_m >= 0):
            raise InputError(f"voxel: expected a voxel size >= 0 m, got {self.voxel_m}")
        if not (np.isfinite(self.sigma_lidar_m) and self.sigma_lidar_m > 0):
            raise InputError(f"sigma-lidar: expected a precision > 0 m, got {self.sigma_lidar_m}")
        if not (np.isfinite(self.ellipsoid_sigma) and self.ellipsoid_sigma > 0):
            raise InputError(f"ellipsoid-sigma: expected a scale > 0, got {self.ellipsoid_sigma}")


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


def truth_report(truth: Truth, by_method: dict[str, Links]) -> str:
    """Share of scatterers linked to their true object (and facet) per method's links
    (all of the same scatterers)."""
    scene = load_truth_scene(truth.scene)
    true_object, true_facet = _true_objects(truth, scene, next(iter(by_method.values())))
    shares = {}
    for method, links in by_method.items():
        score = score_links(links, true_object, scene, true_facet)
        shares[method] = (score.share_right, score.share_right_facet
                          if true_facet is not None else float("nan"))
    return truth_summary(shares, len(next(iter(by_method.values()))))


def associate(lidar: Sequence[str | os.PathLike[str]], ps: str | os.PathLike[str],
              out_dir: str | os.PathLike[str], options: AssociationOptions = AssociationOptions(),
              *, progress: bool = False) -> AssociationResult:
    """Link the scatterers of table ``ps`` to the LiDAR tiles ``lidar``; write to ``out_dir``.

    The table is read with :func:`pcassoc.io.read_ps_table` in ``options.ps_crs`` (default:
    the LiDAR CRS) and moved to the LiDAR CRS; candidates are the facet members plus the
    remaining points (``options.facets`` None: the points only).
    """
    if not lidar:
        raise InputError("lidar: give at least one LAS/LAZ tile")
    check_output_dir(out_dir)
    # headers and the PS table first: a bad input fails before the tiles are decoded
    crs = lidar_crs(list(lidar), options.lidar_crs)
    scatterers = read_ps_table(ps, crs=options.ps_crs, target_crs=crs)
    if options.facets is not None:  # the facet step's processes start while reading
        start_processes(lidar_point_count(list(lidar), options.lidar_crs))
    # the full-density cloud is a temporary: only the downsampled one stays in memory
    points = voxel_downsample(read_lidar(list(lidar), crs=options.lidar_crs,
                                         sigma_m=options.sigma_lidar_m, progress=progress),
                              options.voxel_m)
    return _associate_downsampled(points, scatterers, out_dir, options, progress)


def associate_points(points: Points, scatterers: Scatterers, out_dir: str | os.PathLike[str],
                     options: AssociationOptions = AssociationOptions(), *,
                     progress: bool = False) -> AssociationResult:
    """:func:`associate` on LiDAR points and scatterers already read (same CRS)."""
    check_output_dir(out_dir)
    return _associate_downsampled(voxel_downsample(points, options.voxel_m), scatterers,
                                  out_dir, options, progress)


def _candidates(points: Points, options: AssociationOptions, progress: bool,
                report: list[str]) -> Candidates:
    """Facets (summarised into ``report``) and the candidates from them and ``points``.

    The facets are dropped on return: the candidates hold copies of their member points,
    and the link's search grid needs the memory (gigabytes on a 20 M-point tile).
    """
    facets = None
    if options.facets is not None:
        facets = extract_facets(points, options.facets, progress=progress)
        report.append(facets_summary(facets))
    return candidates_from(points, facets)


def _associate_downsampled(points: Points, scatterers: Scatterers,
                           out_dir: str | os.PathLike[str], options: AssociationOptions,
                           progress: bool) -> AssociationResult:
    report = []
    candidates = _candidates(points, options, progress, report)
    links = link(scatterers, candidates, method=options.method,
                 gate_probability=options.gate_probability, progress=progress)
    report.append(links_summary(links, AMBIGUOUS_MARGIN))
    outside = links.reason == "outside_candidate_extent"
    if len(links) and outside.all():
        log.warning("%s: no scatterer lies within reach of the LiDAR extent; are the PS "
                    "coordinates in %s (--ps-crs)?", scatterers.source,
                    options.ps_crs or points.crs.name)
    if options.truth is not None:
        by_method = {method: links if method == options.method else link(
            scatterers, candidates, method=method, gate_probability=options.gate_probability)
            for method in (options.method, *options.compare)}
        report.append(truth_report(options.truth, by_method))
    outputs = write_links(links, out_dir, ellipsoid_sigma=options.ellipsoid_sigma,
                          ellipsoids=options.ellipsoids)
    return AssociationResult(links, outputs, "\n".join(report))
