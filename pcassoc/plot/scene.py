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
even stride through the others, and the kept points stay in their input order.
"""

from __future__ import annotations

import csv
import logging
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyproj

from ..constants import DEFAULT_GATE_PROBABILITY, Surface
from ..errors import InputError
from ..types import COV6_TERMS, Facets, Links, Points

__all__ = ["LAS_CLASS_NAMES", "MAX_POINTS", "Scene", "read_facets_ply",
           "read_facet_points_ply"]

logger = logging.getLogger(__name__)

#: Default bound on the background points of a scene.
MAX_POINTS = 200_000
#: Gate probability assumed for the candidates' reach when the run does not say (the
#: default of ``pcassoc link``).
#: Names of the ASPRS LAS 1.4 standard classes (R15 table 17); other codes are "class N".
LAS_CLASS_NAMES = {
    0: "never classified", 1: "unclassified", 2: "ground", 3: "low vegetation",
    4: "medium vegetation", 5: "high vegetation", 6: "building", 7: "low point",
    8: "model key-point", 9: "water", 10: "rail", 11: "road surface", 12: "overlap",
    13: "wire guard", 14: "wire conductor", 15: "transmission tower",
    16: "wire-structure connector", 17: "bridge deck", 18: "high noise",
}
#: Per-scatterer deformation table another stage of a run may write.
DEFORMATION_CSV = "scatterers_deformation.csv"
#: Velocity columns accepted there (or in links.csv) and their factor to m/yr.
_VELOCITY_COLUMNS = {"velocity_m_per_yr": 1.0, "velocity_mm_per_yr": 1e-3}
_SURFACE_LABELS = np.array([s.label for s in Surface])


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
        surface = np.where(linked, _SURFACE_LABELS[codes], "").astype(str)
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
        xyz, label = _background(points, facets)
        keep = _thin(xyz, ps.xyz, ps.cov, links.gate_probability, max_points)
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
        None).  The CRS comes from the PLY headers, else from the LiDAR.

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
        table = _read_links_csv(folder / "links.csv")
        outline_file, members_file = folder / "facets.ply", folder / "facet_points.ply"
        outline = read_facets_ply(outline_file) if outline_file.exists() else None
        members = read_facet_points_ply(members_file) if members_file.exists() else None
        points = None
        if lidar is not None:
            from ..io import read_lidar  # here: the reader (laspy, numba) is heavy

            points = read_lidar(lidar if isinstance(lidar, list) else [lidar], crs=lidar_crs)
        crs = next((part["crs"] for part in (outline, members) if part and part["crs"]),
                   points.crs if points is not None else None)
        velocity = _read_velocity(folder, table)
        xyz, label = _background_from_files(points, members)
        keep = _thin(xyz, table["ps_xyz"], table["ps_cov"], gate_probability, max_points)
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
        )


# --------------------------------------------------------------------------- in memory


def _check_max_points(max_points: int) -> None:
    if not (isinstance(max_points, (int, np.integer)) and max_points >= 0):
        raise InputError(f"max_points: expected a count >= 0, got {max_points!r}")


def _fitted_velocity(series) -> np.ndarray | None:
    if len(series.dates) < 3:
        return None
    try:
        from ..deformation import fit_series
    except ImportError:  # a checkout without the deformation stage
        return None
    return np.asarray(fit_series(series).velocity_m_per_yr, dtype=np.float64)


def _facet_outlines(facets: Facets | None):
    if facets is None:
        return (), np.zeros(0, np.int64), np.zeros(0, str), np.zeros(0, np.int64)
    rows = [r for r, ring in enumerate(facets.outline) if len(ring)]
    rings = tuple(np.asarray(facets.outline[r], dtype=np.float64).reshape(-1, 3)
                  for r in rows)
    labels = facets.surface_labels()
    return (rings, facets.facet_id[rows].astype(np.int64), labels[rows].astype(str),
            facets.object_id[rows].astype(np.int64))


def _class_names(codes: np.ndarray) -> np.ndarray:
    names = np.array([LAS_CLASS_NAMES.get(c, f"class {c}") for c in range(256)])
    return names[np.asarray(codes, dtype=np.intp)]


def _background(points: Points | None, facets: Facets | None) -> tuple[np.ndarray, np.ndarray]:
    """(P, 3) background points and their labels, before thinning."""
    member_label = None
    if facets is not None:
        member_label = facets.surface_labels()[facets.point_facet].astype(str)
    if points is None:
        if facets is None:
            return np.zeros((0, 3)), np.zeros(0, str)
        return np.asarray(facets.point_xyz, dtype=np.float64), member_label
    label = _class_names(points.classification).astype(object)
    xyz = np.asarray(points.xyz, dtype=np.float64)
    if facets is None:
        return xyz, label.astype(str)
    scanned = facets.point_source >= 0
    # the first facet of a point that is a member of several wins (as in the file path)
    source = facets.point_source[scanned]
    first = np.unique(source, return_index=True)[1]
    label[source[first]] = member_label[scanned][first]
    sampled = ~scanned
    return (np.concatenate([xyz, facets.point_xyz[sampled]]),
            np.concatenate([label, member_label[sampled]]).astype(str))


def _reach_m(cov: np.ndarray, gate_probability: float) -> np.ndarray:
    """(N,) radius (m) of each scatterer's gate ellipsoid: √(χ²₃ quantile · λ_max(Q))."""
    from ..association.link import gate_chi2  # here: the link module loads its kernels

    if not len(cov):
        return np.zeros(0)
    largest = np.linalg.eigvalsh(0.5 * (cov + np.swapaxes(cov, 1, 2)))[:, -1]
    return np.sqrt(gate_chi2(gate_probability) * np.clip(np.nan_to_num(largest), 0, None))


def _stride(rows: np.ndarray, budget: int) -> np.ndarray:
    """At most ``budget`` of ``rows``, evenly spread (first kept)."""
    if len(rows) <= budget:
        return rows
    if budget == 0:
        return rows[:0]
    return rows[np.floor(np.arange(budget) * (len(rows) / budget)).astype(np.int64)]


def _thin(xyz: np.ndarray, ps_xyz: np.ndarray, ps_cov: np.ndarray, gate_probability: float,
          max_points: int) -> np.ndarray:
    """Sorted rows of ``xyz`` to keep: those within gate reach of a scatterer first."""
    n = len(xyz)
    if n <= max_points:
        return np.arange(n)
    near = np.zeros(n, dtype=bool)
    finite = np.isfinite(ps_xyz).all(axis=1)
    if finite.any():
        from scipy.spatial import cKDTree

        from ..constants import KDTREE_OPTIONS

        # a 0.5 m allowance for the candidates' own precision (LiDAR σ is ~0.1 m)
        reach = _reach_m(ps_cov[finite], gate_probability) + 0.5
        tree = cKDTree(xyz, **KDTREE_OPTIONS)
        for hits in tree.query_ball_point(ps_xyz[finite], reach):
            near[hits] = True
    close = _stride(np.flatnonzero(near), max_points)
    far = _stride(np.flatnonzero(~near), max_points - len(close))
    return np.sort(np.concatenate([close, far]))


# --------------------------------------------------------------------------- files


def _ply_body(path: Path) -> tuple[list[str], bytes, int]:
    """Header lines, the raw bytes and the offset of the body of a binary PLY file."""
    try:
        raw = path.read_bytes()
    except OSError as error:
        raise InputError(f"{path}: cannot read ({error.strerror})") from None
    end = raw.find(b"end_header\n")
    if not raw.startswith(b"ply\n") or end < 0:
        raise InputError(f"{path}: not a PLY file (no 'ply' … 'end_header' header)")
    try:
        header = raw[:end].decode("ascii").splitlines()
    except UnicodeDecodeError:
        raise InputError(f"{path}: the PLY header is not ASCII text") from None
    if "format binary_little_endian 1.0" not in header:
        raise InputError(f"{path}: expected a binary little-endian PLY file")
    return header, raw, end + len(b"end_header\n")


def _ply_elements(path: Path, header: list[str]) -> dict[str, tuple[int, list[str]]]:
    elements: dict[str, tuple[int, list[str]]] = {}
    name = None
    for line in header:
        words = line.split()
        if words[:1] == ["element"] and len(words) == 3 and words[2].isdigit():
            name = words[1]
            elements[name] = (int(words[2]), [])
        elif words[:1] == ["property"] and name is not None:
            elements[name][1].append(" ".join(words))
    return elements


def _ply_crs(header: list[str]) -> pyproj.CRS | None:
    for line in header:
        if line.startswith("comment crs "):
            try:
                return pyproj.CRS.from_user_input(line[len("comment crs "):])
            except pyproj.exceptions.CRSError:
                return None
    return None


def _read_records(path: Path, expected: list[tuple[str, list[str], np.dtype]]
                  ) -> tuple[dict[str, np.ndarray], pyproj.CRS | None]:
    """The elements of a pcassoc PLY, checked against their (name, properties, dtype)."""
    header, raw, offset = _ply_body(path)
    elements = _ply_elements(path, header)
    names = [name for name, _, _ in expected]
    if list(elements) != names:
        raise InputError(f"{path}: PLY elements {list(elements)}; expected {names} "
                         "(not written by pcassoc?)")
    out = {}
    for name, properties, dtype in expected:
        count, found = elements[name]
        if found != properties:
            raise InputError(f"{path}: element {name} has properties "
                             f"{', '.join(p.split()[-1] for p in found)}; expected "
                             f"{', '.join(p.split()[-1] for p in properties)}")
        if offset + count * dtype.itemsize > len(raw):
            raise InputError(f"{path}: truncated: the header announces {count} {name} "
                             f"records, the file ends before them")
        out[name] = np.frombuffer(raw, dtype=dtype, count=count, offset=offset)
        offset += count * dtype.itemsize
    if offset != len(raw):
        raise InputError(f"{path}: {len(raw) - offset} bytes after the last element")
    return out, _ply_crs(header)


def _surface_labels(codes: np.ndarray, path: Path) -> np.ndarray:
    codes = np.asarray(codes)
    if len(codes) and codes.max() >= len(_SURFACE_LABELS):
        row = int(np.flatnonzero(codes >= len(_SURFACE_LABELS))[0])
        raise InputError(f"{path}: record {row}: unknown surface code {int(codes[row])}")
    return _SURFACE_LABELS[codes.astype(np.intp)].astype(str)


def read_facets_ply(path: str | os.PathLike[str]) -> dict:
    """Read the outline rings of a ``facets.ply``
    (:func:`pcassoc.export.facets.write_facets_ply`).

    Returns
    -------
    dict
        ``rings`` (tuple of M (K_i, 3) float64, in file order), ``facet_id``,
        ``object_id`` ((M,) int64), ``surface`` ((M,) str labels), ``crs``
        (pyproj.CRS or None), ``triangles`` ((F, 3) int64 vertex rows) and
        ``vertices`` ((V, 3) float64).

    Raises
    ------
    InputError
        When the file is missing, not a PLY or not laid out as pcassoc writes it.
    """
    from ..export.facets import FACETS_PLY_FACE_DTYPE, FACETS_PLY_VERTEX_DTYPE
    from ..export.formats import ply_properties

    path = Path(path)
    face_properties = ["property list uchar int vertex_indices", "property int facet_id",
                       "property int object_id", "property uchar surface"]
    records, crs = _read_records(path, [
        ("vertex", ply_properties(FACETS_PLY_VERTEX_DTYPE), FACETS_PLY_VERTEX_DTYPE),
        ("face", face_properties, FACETS_PLY_FACE_DTYPE)])
    vertices, faces = records["vertex"], records["face"]
    if len(faces) and not (faces["n"] == 3).all():
        row = int(np.flatnonzero(faces["n"] != 3)[0])
        raise InputError(f"{path}: face {row} has {int(faces['n'][row])} corners; expected 3")
    triangles = faces["vertex_indices"].astype(np.int64)
    if len(triangles) and (triangles.min() < 0 or triangles.max() >= len(vertices)):
        raise InputError(f"{path}: a face refers to a vertex beyond the {len(vertices)} "
                         "vertices")
    row = vertices["facet_row"].astype(np.int64)
    if len(row) and (np.diff(row) < 0).any():
        raise InputError(f"{path}: vertex {int(np.flatnonzero(np.diff(row) < 0)[0]) + 1}: "
                         "facet_row goes back; expected each ring's corners together")
    xyz = np.column_stack([vertices[c] for c in "xyz"]).astype(np.float64)
    starts = np.flatnonzero(np.r_[True, np.diff(row) != 0]) if len(row) else np.zeros(0, int)
    rings = tuple(np.split(xyz, starts[1:])) if len(row) else ()
    return {"rings": rings, "facet_id": vertices["facet_id"][starts].astype(np.int64),
            "object_id": vertices["object_id"][starts].astype(np.int64),
            "surface": _surface_labels(vertices["surface"][starts], path),
            "crs": crs, "triangles": triangles, "vertices": xyz}


def read_facet_points_ply(path: str | os.PathLike[str]) -> dict:
    """Read a ``facet_points.ply`` (:func:`pcassoc.export.facets.write_facet_points_ply`).

    Returns
    -------
    dict
        ``xyz`` ((P, 3) float64), ``facet_id`` ((P,) int64), ``surface`` ((P,) str
        labels), ``reconstructed`` ((P,) bool), ``crs``.
    """
    from ..export.facets import PLY_VERTEX_DTYPE
    from ..export.formats import ply_properties

    path = Path(path)
    records, crs = _read_records(path, [("vertex", ply_properties(PLY_VERTEX_DTYPE),
                                         PLY_VERTEX_DTYPE)])
    vertices = records["vertex"]
    return {"xyz": np.column_stack([vertices[c] for c in "xyz"]).astype(np.float64),
            "facet_id": vertices["facet_id"].astype(np.int64),
            "surface": _surface_labels(vertices["surface"], path),
            "reconstructed": vertices["reconstructed"].astype(bool), "crs": crs}


def _background_from_files(points: Points | None, members: dict | None
                           ) -> tuple[np.ndarray, np.ndarray]:
    """As :func:`_background`, with members matched to tile points by coordinates."""
    if points is None:
        if members is None:
            return np.zeros((0, 3)), np.zeros(0, str)
        return members["xyz"], members["surface"]
    xyz = np.asarray(points.xyz, dtype=np.float64)
    label = _class_names(points.classification).astype(object)
    if members is None:
        return xyz, label.astype(str)
    # exact float64 coordinates identify a scanned member with its tile point
    key = np.ascontiguousarray(xyz).view(np.dtype((np.void, 24))).ravel()
    member_key = np.ascontiguousarray(members["xyz"]).view(np.dtype((np.void, 24))).ravel()
    order = np.argsort(key, kind="stable")
    at = np.searchsorted(key[order], member_key)
    at = np.minimum(at, max(len(key) - 1, 0))
    found = (key[order][at] == member_key) if len(key) else np.zeros(len(member_key), bool)
    rows = order[at[found]]
    first = np.unique(rows, return_index=True)[1]
    label[rows[first]] = members["surface"][found][first]
    return (np.concatenate([xyz, members["xyz"][~found]]),
            np.concatenate([label, members["surface"][~found]]).astype(str))


_LINK_COLUMNS = ("ps_id", "status", "reason", "x", "y", "z", "facet_id", "object_id",
                 "surface", "bhattacharyya", "margin", "ps_x", "ps_y", "ps_z",
                 "ps_cxx", "ps_cxy", "ps_cxz", "ps_cyy", "ps_cyz", "ps_czz")


def _numbers(path: Path, header: list[str], rows: list[list[str]], name: str,
             empty_ok: np.ndarray, integer: bool = False) -> np.ndarray:
    """Column ``name`` as float64 (NaN for empty cells where ``empty_ok``) or int64."""
    column = header.index(name)
    out = np.full(len(rows), np.nan)
    for k, row in enumerate(rows):
        text = row[column]
        if text == "" and empty_ok[k]:
            continue
        try:
            value = float(text)
            if integer and value != int(value):
                raise ValueError
        except ValueError:
            expected = "an integer" if integer else "a number"
            raise InputError(f"{path}: row {k + 2}, column {name!r}: expected {expected}, "
                             f"got {text!r}") from None
        out[k] = value
    if integer:
        return np.where(np.isnan(out), -1, out).astype(np.int64)
    return out


def _read_table(path: Path) -> tuple[list[str], list[list[str]]]:
    try:
        with open(path, newline="", encoding="utf-8") as handle:
            rows = list(csv.reader(handle))
    except FileNotFoundError:
        raise InputError(f"{path}: not found (expected the table of a pcassoc run)") from None
    except (OSError, UnicodeDecodeError, csv.Error) as error:
        raise InputError(f"{path}: not a readable CSV table ({error})") from None
    if not rows:
        raise InputError(f"{path}: empty file; expected a header line")
    header, body = rows[0], rows[1:]
    for k, row in enumerate(body):
        if len(row) != len(header):
            raise InputError(f"{path}: row {k + 2}: {len(row)} cells; the header has "
                             f"{len(header)}")
    return header, body


def _read_links_csv(path: Path) -> dict[str, np.ndarray]:
    header, rows = _read_table(path)
    missing = [c for c in _LINK_COLUMNS if c not in header]
    if missing:
        raise InputError(f"{path}: missing column(s) {', '.join(missing)} (a links.csv of "
                         "an older pcassoc has no ps_c.. covariance columns: run link again)")

    def text(name):
        column = header.index(name)
        return np.array([row[column] for row in rows], dtype=str).reshape(len(rows))

    status = text("status")
    bad = ~np.isin(status, ("linked", "unlinked"))
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise InputError(f"{path}: row {row + 2}, column 'status': expected 'linked' or "
                         f"'unlinked', got {status[row]!r}")
    linked = status == "linked"
    never, unlinked = np.zeros(len(rows), bool), ~linked
    surface = text("surface")
    bad = linked & ~np.isin(surface, _SURFACE_LABELS)
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise InputError(f"{path}: row {row + 2}, column 'surface': expected one of "
                         f"{', '.join(_SURFACE_LABELS)}, got {surface[row]!r}")
    link_xyz = np.column_stack([_numbers(path, header, rows, c, unlinked) for c in "xyz"])
    link_xyz[unlinked] = np.nan
    ps_xyz = np.column_stack([_numbers(path, header, rows, f"ps_{c}", never) for c in "xyz"])
    cov6 = np.column_stack([_numbers(path, header, rows, c, never)
                            for c in _LINK_COLUMNS[-6:]])
    cov = np.empty((len(rows), 3, 3))
    for k, (i, j) in enumerate(COV6_TERMS):
        cov[:, i, j] = cov[:, j, i] = cov6[:, k]
    return {
        "ps_id": text("ps_id"), "status": status, "reason": text("reason"),
        "link_xyz": link_xyz.reshape(len(rows), 3), "ps_xyz": ps_xyz.reshape(len(rows), 3),
        "ps_cov": cov,
        "facet_id": np.where(linked, _numbers(path, header, rows, "facet_id", unlinked,
                                              True), -1),
        "object_id": np.where(linked, _numbers(path, header, rows, "object_id", unlinked,
                                               True), -1),
        "surface": np.where(linked, surface, ""),
        "bhattacharyya": _numbers(path, header, rows, "bhattacharyya", unlinked),
        "margin": _numbers(path, header, rows, "margin", np.ones(len(rows), bool)),
        "header": header, "rows": rows,
    }


def _velocity_column(path: Path, header: list[str]) -> tuple[str, float] | None:
    found = [(name, factor) for name, factor in _VELOCITY_COLUMNS.items() if name in header]
    if len(found) > 1:
        raise InputError(f"{path}: both {found[0][0]!r} and {found[1][0]!r}; expected one "
                         "velocity column")
    return found[0] if found else None


def _read_velocity(folder: Path, links: dict) -> np.ndarray | None:
    """(N,) velocity, m/yr, from scatterers_deformation.csv or links.csv, else None."""
    ids = links["ps_id"]
    path = folder / DEFORMATION_CSV
    if path.exists():
        header, rows = _read_table(path)
        id_column = next((c for c in ("ps_id", "id") if c in header), None)
        velocity = _velocity_column(path, header)
        if id_column is None or velocity is None:
            raise InputError(f"{path}: expected a 'ps_id' column and one of "
                             f"{', '.join(_VELOCITY_COLUMNS)}; got {', '.join(header)}")
        name, factor = velocity
        values = _numbers(path, header, rows, name, np.ones(len(rows), bool)) * factor
        column = header.index(id_column)
        row_of = {}
        for k, row in enumerate(rows):
            if row[column] in row_of:
                raise InputError(f"{path}: row {k + 2}: scatterer {row[column]!r} appears "
                                 "twice")
            row_of[row[column]] = k
        out = np.full(len(ids), np.nan)
        for i, ps_id in enumerate(ids.tolist()):
            if ps_id in row_of:
                out[i] = values[row_of[ps_id]]
        if np.isnan(out).all() and len(ids):
            logger.warning("%s: no velocity for any scatterer of links.csv", path)
        return out
    velocity = _velocity_column(folder / "links.csv", links["header"])
    if velocity is None:
        return None
    name, factor = velocity
    return _numbers(folder / "links.csv", links["header"], links["rows"], name,
                    np.ones(len(ids), bool)) * factor
