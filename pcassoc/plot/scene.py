"""What a picture needs of one association run: :class:`Scene`.

A scene holds, in the run's projected CRS (metres; x east, y north, z height), the
scatterers with their error covariances and links, the facet outlines and a bounded set
of background points (LiDAR points or facet members).  It is built either from the
in-memory results (:meth:`Scene.from_results`) or from a run's output folder
(:meth:`Scene.from_output_dir`: ``links.csv``, ``facets.ply``, ``facet_points.ply``,
optionally the LiDAR tiles and ``scatterers_deformation.csv``), and both give the same
scene for the same run.  Every picture of :mod:`pcassoc.plot` (and the HTML view) reads
only its fields.

Background points are thinned deterministically to at most ``max_points``: every point
within the gate reach of a scatterer is kept first (the candidates the ellipsoid views
show; an even stride through them if there are too many), the rest of the budget is an
even stride through the others, and the kept points stay in their input order
(:mod:`pcassoc.plot.background_points`).
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyproj

from ..constants import DEFAULT_GATE_PROBABILITY
from ..errors import InputError
from ..types import Facets, Links, Points
from .background_points import background_from_files, background_from_results, thin
from .facet_ply_reader import ply_header_crs, read_facet_points_ply, read_facets_ply
from .point_labels import LAS_CLASS_NAMES, SURFACE_LABELS
from .run_tables import (DEFORMATION_CSV, deformation_velocity, links_velocity, no_links_table,
                         read_links_csv)

__all__ = ["LAS_CLASS_NAMES", "MAX_POINTS", "Scene", "read_facets_ply",
           "read_facet_points_ply"]

logger = logging.getLogger(__name__)

#: Default bound on the background points of a scene.
MAX_POINTS = 200_000


# --------------------------------------------------------------------------- the scene


@dataclass(frozen=True)
class Scene:
    """One association run, ready to draw.  All coordinates in ``crs``, metres.

    Attributes
    ----------
    crs : pyproj.CRS or None
    ps_id : (N,) str
        Scatterer ids, in input order.
    ps_xyz : (N, 3) float64
        Scatterer positions μ.
    ps_cov : (N, 3, 3) float64
        Their covariances Q, m².
    status : (N,) str
        'linked' or 'unlinked'.
    link_xyz : (N, 3) float64
        The linked point (NaN when unlinked).
    facet_id, object_id : (N,) int64
        Of the linked point, -1 when none (or unlinked).
    surface : (N,) str
        Surface label of the linked point ('roof', 'facade', 'ground', 'other'; '' when
        unlinked).
    bhattacharyya, margin : (N,) float64
        B of the link and runner-up B minus B (NaN when none).
    velocity_m_per_yr : (N,) float64 or None
        Fitted line-of-sight velocity, m/yr (positive towards the sensor), when known.
    series_dates : (T,) datetime64[D] or None
    series_m : (N, T) float64 or None
        Line-of-sight displacement, metres (NaN where missing).
    facet_outline : tuple of M (K_i, 3) float64
        Outline rings (first corner not repeated); facets without an outline are left out.
    facet_id_of_outline, facet_object : (M,) int64
    facet_surface : (M,) str
    points_xyz : (P, 3) float64
        Background / candidate points, thinned to a bounded count.
    points_label : (P,) str
        The facet's surface label for a facet member, else the LiDAR class name.
    source : str
        The run folder, or "in memory".
    reason : (N,) str
        Why a scatterer is unlinked ('' when linked).  Added to the shared contract.
    runner_up_xyz : (N, 3) float64
        Position of the runner-up candidate (NaN when none or not known: only
        :meth:`from_results` given the candidates knows it).  Added to the contract.
    gate_probability : float
        Probability of the run's Mahalanobis gate (the default 0.999 when the output
        folder does not say).  Added to the contract.

    Examples
    --------
    The scene of a run on the street sample (linked to its LiDAR points):

    >>> import tempfile
    >>> from pcassoc import AssociationOptions, Scene, associate
    >>> run = associate(["samples/street/street_lidar.laz"], "samples/street/ps_street.csv",
    ...                 tempfile.mkdtemp(), AssociationOptions(facets=None, ellipsoids=False))
    >>> scene = Scene.from_results(run.links)
    >>> len(scene), int(scene.linked.sum()), scene.crs.to_epsg()
    (438, 400, 7415)
    """

    crs: pyproj.CRS | None
    ps_id: np.ndarray
    ps_xyz: np.ndarray
    ps_cov: np.ndarray
    status: np.ndarray
    link_xyz: np.ndarray
    facet_id: np.ndarray
    object_id: np.ndarray
    surface: np.ndarray
    bhattacharyya: np.ndarray
    margin: np.ndarray
    velocity_m_per_yr: np.ndarray | None
    series_dates: np.ndarray | None
    series_m: np.ndarray | None
    facet_outline: tuple[np.ndarray, ...]
    facet_id_of_outline: np.ndarray
    facet_surface: np.ndarray
    facet_object: np.ndarray
    points_xyz: np.ndarray
    points_label: np.ndarray
    source: str = "in memory"
    reason: np.ndarray | None = None
    runner_up_xyz: np.ndarray | None = None
    gate_probability: float = DEFAULT_GATE_PROBABILITY
    #: (N,) each scatterer's track, or None for a run of one table
    track: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = len(self.ps_id)
        shapes = {"ps_xyz": (n, 3), "ps_cov": (n, 3, 3), "status": (n,), "link_xyz": (n, 3),
                  "facet_id": (n,), "object_id": (n,), "surface": (n,),
                  "bhattacharyya": (n,), "margin": (n,)}
        m = len(self.facet_outline)
        shapes.update({"facet_id_of_outline": (m,), "facet_surface": (m,),
                       "facet_object": (m,), "points_label": (len(self.points_xyz),),
                       "points_xyz": (len(self.points_xyz), 3)})
        if self.velocity_m_per_yr is not None:
            shapes["velocity_m_per_yr"] = (n,)
        if (self.series_dates is None) != (self.series_m is None):
            raise InputError(f"{self.source}: Scene.series_dates and series_m go together")
        if self.series_m is not None:
            shapes["series_m"] = (n, len(self.series_dates))
        if self.reason is None:
            object.__setattr__(self, "reason", np.full(n, "", dtype=object).astype(str))
        if self.runner_up_xyz is None:
            object.__setattr__(self, "runner_up_xyz", np.full((n, 3), np.nan))
        shapes.update({"reason": (n,), "runner_up_xyz": (n, 3)})
        if self.track is not None:
            shapes["track"] = (n,)
        for name, shape in shapes.items():
            got = np.shape(getattr(self, name))
            if got != shape:
                raise InputError(f"{self.source}: Scene.{name}: expected shape {shape}, "
                                 f"got {got}")

    def __len__(self) -> int:
        return len(self.ps_id)

    @property
    def linked(self) -> np.ndarray:
        """(N,) bool: the scatterer is linked."""
        return self.status == "linked"

    def row_of(self, ps_id: str) -> int:
        """Row of scatterer ``ps_id``; an :class:`InputError` naming it when absent."""
        rows = np.flatnonzero(self.ps_id == str(ps_id))
        if not len(rows):
            raise InputError(f"{self.source}: no scatterer {ps_id!r} (of {len(self)})")
        return int(rows[0])

    def most_ambiguous(self, count: int) -> np.ndarray:
        """Rows of the ``count`` linked scatterers with the smallest margin (ties by
        row), then, if fewer have a runner-up, the linked ones with the largest B."""
        linked = np.flatnonzero(self.linked)
        with_margin = linked[np.isfinite(self.margin[linked])]
        order = with_margin[np.lexsort((with_margin, self.margin[with_margin]))]
        rest = np.setdiff1d(linked, with_margin)
        rest = rest[np.lexsort((rest, -np.nan_to_num(self.bhattacharyya[rest], nan=-1.0)))]
        return np.concatenate([order, rest])[:count].astype(np.int64)

    # ------------------------------------------------------------------ constructors

    @classmethod
    def from_results(cls, links: Links, facets: Facets | None = None,
                     points: Points | None = None, max_points: int = MAX_POINTS, *,
                     candidates=None, velocity_m_per_yr: np.ndarray | None = None,
                     source: str = "in memory") -> "Scene":
        """The scene of in-memory results.

        Parameters
        ----------
        links : Links
            N links with their scatterers (their ``series``, when present, gives the
            time series).
        facets : Facets, optional
            The facets the candidates came from: outlines, and member points as
            background when ``points`` is None.
        points : Points, optional
            The LiDAR points (same CRS); labelled by their facet's surface when a facet
            member (through ``facets.point_source``), else by LAS class name.  Facet
            points sampled on reconstructed facades are added.
        max_points : int
            Bound on the background points (see the module docstring).
        candidates : Candidates, optional
            The link's candidates: gives the runner-up positions.
        velocity_m_per_yr : (N,) float64, optional
            Velocities to show; by default fitted to ``links.scatterers.series`` with
            :func:`pcassoc.deformation.fit_series` when there is a series of at least
            3 epochs.
        source : str
            For titles and messages.
        """
        _check_max_points(max_points)
        ps = links.scatterers
        n = len(links)
        linked = np.asarray(links.status) == "linked"
        codes = np.where(linked, links.surface, 0).astype(np.intp)
        surface = np.where(linked, SURFACE_LABELS[codes], "").astype(str)
        link_xyz = np.where(linked[:, None], links.xyz, np.nan)
        runner_up_xyz = np.full((n, 3), np.nan)
        if candidates is not None:
            has = np.asarray(links.runner_up) >= 0
            runner_up_xyz[has] = candidates.xyz[links.runner_up[has]]
        series_dates = series_m = None
        if ps.series is not None:
            series_dates = ps.series.dates.astype("datetime64[D]")
            series_m = np.asarray(ps.series.displacement_m, dtype=np.float64)
            if velocity_m_per_yr is None:
                velocity_m_per_yr = _fitted_velocity(ps.series)
        outline, outline_id, outline_surface, outline_object = _facet_outlines(facets)
        xyz, label = background_from_results(points, facets)
        keep = thin(xyz, ps.xyz, ps.cov, links.gate_probability, max_points)
        return cls(
            crs=links.crs if links.crs is not None else ps.crs,
            ps_id=np.array(ps.ids, dtype=str).reshape(n),
            ps_xyz=np.asarray(ps.xyz, dtype=np.float64),
            ps_cov=np.asarray(ps.cov, dtype=np.float64),
            status=np.asarray(links.status).astype(str),
            link_xyz=link_xyz,
            facet_id=np.where(linked, links.facet_id, -1).astype(np.int64),
            object_id=np.where(linked, links.object_id, -1).astype(np.int64),
            surface=surface,
            bhattacharyya=np.where(linked, links.bhattacharyya, np.nan).astype(np.float64),
            margin=np.where(linked, links.margin, np.nan).astype(np.float64),
            velocity_m_per_yr=(None if velocity_m_per_yr is None
                               else np.asarray(velocity_m_per_yr, dtype=np.float64)),
            series_dates=series_dates, series_m=series_m,
            facet_outline=outline, facet_id_of_outline=outline_id,
            facet_surface=outline_surface, facet_object=outline_object,
            points_xyz=xyz[keep], points_label=label[keep], source=source,
            reason=np.asarray(links.reason).astype(str), runner_up_xyz=runner_up_xyz,
            gate_probability=float(links.gate_probability),
            track=(np.asarray(ps.extra["track"]).astype(str) if "track" in ps.extra
                   else None),
        )

    @classmethod
    def from_output_dir(cls, path: str | os.PathLike[str],
                        lidar: str | os.PathLike[str] | list | None = None,
                        max_points: int = MAX_POINTS, *, lidar_crs: object = None,
                        gate_probability: float = DEFAULT_GATE_PROBABILITY) -> "Scene":
        """The scene of a run's output folder.

        Reads ``links.csv`` (required; with the ``ps_cxx … ps_czz`` covariance columns),
        ``facets.ply`` (outlines) and ``facet_points.ply`` (member points) when present,
        the LiDAR tiles ``lidar`` when given (background points, labelled by surface
        where a tile point is a facet member — matched by its exact coordinates, so
        only for runs without voxel downsampling — else by LAS class name), and the
        velocities of ``scatterers_deformation.csv`` (columns ``ps_id`` and
        ``velocity_m_per_yr`` or ``velocity_mm_per_yr``) or of a velocity column of
        ``links.csv``, when present.  Time series are not read back (``series_m`` is
        None).  The CRS comes from the PLY headers (the facets', else ``links.ply``'s),
        else from the LiDAR.  A folder of ``pcassoc facets`` (facets.ply, no links.csv)
        gives a scene of its facets without scatterers.

        Raises
        ------
        InputError
            One line naming the file (and row, column) of a missing or malformed input.
        """
        _check_max_points(max_points)
        folder = Path(path)
        if not folder.is_dir():
            raise InputError(f"{folder}: not a folder (expected a pcassoc run's output "
                             "folder with links.csv)")
        outline_file, members_file = folder / "facets.ply", folder / "facet_points.ply"
        links_file = folder / "links.csv"
        # a facets-only run (pcassoc facets: facets.ply, no links.* at all) draws its
        # facets without scatterers; a link run's folder needs its links.csv
        facets_only = outline_file.exists() and not any(folder.glob("links.*"))
        table = no_links_table() if facets_only else read_links_csv(links_file)
        outline = read_facets_ply(outline_file) if outline_file.exists() else None
        members = read_facet_points_ply(members_file) if members_file.exists() else None
        points = None
        if lidar is not None:
            from ..io import read_lidar  # here: the reader (laspy, numba) is heavy

            points = read_lidar(lidar if isinstance(lidar, list) else [lidar], crs=lidar_crs)
        links_ply = folder / "links.ply"
        crs = next((part["crs"] for part in (outline, members) if part and part["crs"]),
                   None)
        if crs is None and links_ply.exists():
            crs = ply_header_crs(links_ply)
        if crs is None and points is not None:
            crs = points.crs
        velocity = _read_velocity(folder, table)
        xyz, label = background_from_files(points, members)
        keep = thin(xyz, table["ps_xyz"], table["ps_cov"], gate_probability, max_points)
        if outline is None:
            outline = {"rings": (), "facet_id": np.zeros(0, np.int64),
                       "object_id": np.zeros(0, np.int64), "surface": np.zeros(0, str)}
        return cls(
            crs=crs, ps_id=table["ps_id"], ps_xyz=table["ps_xyz"], ps_cov=table["ps_cov"],
            status=table["status"], link_xyz=table["link_xyz"], facet_id=table["facet_id"],
            object_id=table["object_id"], surface=table["surface"],
            bhattacharyya=table["bhattacharyya"], margin=table["margin"],
            velocity_m_per_yr=velocity, series_dates=None, series_m=None,
            facet_outline=outline["rings"], facet_id_of_outline=outline["facet_id"],
            facet_surface=outline["surface"], facet_object=outline["object_id"],
            points_xyz=xyz[keep], points_label=label[keep], source=str(folder),
            reason=table["reason"], gate_probability=float(gate_probability),
            track=table.get("track"),
        )


# --------------------------------------------------------------------------- in memory


def _check_max_points(max_points: int) -> None:
    """An :class:`InputError` unless ``max_points`` is a whole count >= 0."""
    if not (isinstance(max_points, (int, np.integer)) and max_points >= 0):
        raise InputError(f"max_points: expected a count >= 0, got {max_points!r}")


def _fitted_velocity(series) -> np.ndarray | None:
    """(N,) line-of-sight velocity, m/yr, fitted to a series of at least 3 epochs."""
    if len(series.dates) < 3:
        return None
    try:
        from ..deformation import fit_series
    except ImportError:  # a checkout without the deformation stage
        return None
    return np.asarray(fit_series(series).velocity_m_per_yr, dtype=np.float64)


def _facet_outlines(facets: Facets | None):
    """The M non-empty outline rings ((K_i, 3) float64, m) of ``facets`` and their
    (M,) facet ids, surface labels and object ids."""
    if facets is None:
        return (), np.zeros(0, np.int64), np.zeros(0, str), np.zeros(0, np.int64)
    rows = [r for r, ring in enumerate(facets.outline) if len(ring)]
    rings = tuple(np.asarray(facets.outline[r], dtype=np.float64).reshape(-1, 3)
                  for r in rows)
    labels = facets.surface_labels()
    return (rings, facets.facet_id[rows].astype(np.int64), labels[rows].astype(str),
            facets.object_id[rows].astype(np.int64))


# --------------------------------------------------------------------------- files


def _read_velocity(folder: Path, links: dict) -> np.ndarray | None:
    """(N,) velocity, m/yr, from scatterers_deformation.csv or links.csv, else None."""
    ids = links["ps_id"]
    path = folder / DEFORMATION_CSV
    if path.exists():
        out = deformation_velocity(path, ids)
        if np.isnan(out).all() and len(ids):
            logger.warning("%s: no velocity for any scatterer of links.csv", path)
        return out
    return links_velocity(folder / "links.csv", links)
