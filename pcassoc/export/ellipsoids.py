"""The k-sigma error ellipsoids of scatterers: triangle meshes and ``ellipsoids.ply``.

Each ellipsoid is a trimesh icosphere mapped onto the ``sigma``-level surface of the
scatterer's covariance (:func:`ellipsoid_mesh`); :func:`write_ellipsoids_ply` writes all of
them as one binary little-endian PLY mesh, coloured like the links
(:func:`~pcassoc.export.palette.link_colours`).  The file is written with NumPy, not
trimesh: trimesh's PLY exporter stores vertices as float32, whose spacing is 3 cm at RD
New's y ≈ 450 km and 0.5 m at UTM northings of 5 700 km; here every coordinate is a
little-endian double.
"""

from __future__ import annotations

import functools
import logging
import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..formats.ply import PlyElement, write_ply
from ..types import Links
from .atomic import atomic_path
from .link_checks import check_links, links_crs
from .palette import link_colours, palette_comment

__all__ = [
    "DEFAULT_ELLIPSOID_LIMIT",
    "ELLIPSOID_FACE_DTYPE",
    "ELLIPSOID_VERTEX_DTYPE",
    "check_ellipsoids",
    "ellipsoid_count",
    "ellipsoid_mesh",
    "note_ellipsoid_limit",
    "stream_ellipsoids_ply",
    "write_ellipsoids_ply",
]

logger = logging.getLogger(__name__)

#: Scatterers given an ellipsoid in ``ellipsoids.ply`` by default: the first this many
#: (about 100 MB of mesh; a viewer shows no more at once).  0: all.
DEFAULT_ELLIPSOID_LIMIT = 10_000

#: One ``ellipsoids.ply`` vertex.
ELLIPSOID_VERTEX_DTYPE = np.dtype([
    ("x", "<f8"), ("y", "<f8"), ("z", "<f8"),
    ("red", "u1"), ("green", "u1"), ("blue", "u1"), ("ps_index", "<i4"),
])
#: One ``ellipsoids.ply`` face: ``list uchar int vertex_indices`` with 3 entries.
ELLIPSOID_FACE_DTYPE = np.dtype([
    ("n", "u1"), ("vertex_indices", "<i4", (3,)), ("ps_index", "<i4"),
])
#: Scatterers whose ellipsoids are built and written at once: bounds the working memory
#: to ~150 MB at 162 vertices per ellipsoid, whatever N.
_ELLIPSOID_CHUNK = 8192
_INT32_MAX = np.iinfo(np.int32).max


@functools.cache
def _unit_sphere(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    """(V, 3) float64 vertices on the unit sphere and (F, 3) int32 faces (outward)."""
    import trimesh  # imported here: ~0.3 s, and only the ellipsoid writer needs it

    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    vertices = np.asarray(sphere.vertices, dtype=np.float64)
    vertices /= np.linalg.norm(vertices, axis=1, keepdims=True)  # exactly on the sphere
    vertices.setflags(write=False)
    faces = np.asarray(sphere.faces, dtype=np.int32)
    faces.setflags(write=False)
    return vertices, faces


def _ellipsoid_axes(cov: np.ndarray, sigma: float, ids: tuple[str, ...]) -> np.ndarray:
    """(N, 3, 3) matrices A = k U Λ^½ mapping the unit sphere onto the k-sigma surface.

    U is made a rotation (det > 0): a reflection would turn the sphere's outward faces
    inwards.
    """
    cov = np.asarray(cov, dtype=np.float64)
    if len(cov) and not np.isfinite(cov).all():
        row = int(np.flatnonzero(~np.isfinite(cov).all(axis=(1, 2)))[0])
        raise InputError(f"Scatterers.cov: scatterer {ids[row]!r} has a NaN or infinite term")
    eigenvalues, eigenvectors = np.linalg.eigh(0.5 * (cov + np.swapaxes(cov, 1, 2)))
    if len(cov):
        # rounding may leave a tiny negative eigenvalue on a (near-)flat ellipsoid
        tolerance = -1e-12 * np.maximum(np.abs(eigenvalues).max(axis=1), 1e-300)
        bad = eigenvalues.min(axis=1) < tolerance
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            raise InputError(
                f"Scatterers.cov: the covariance of scatterer {ids[row]!r} is not positive "
                f"semi-definite (eigenvalues {eigenvalues[row].tolist()} m²)"
            )
    eigenvectors[np.linalg.det(eigenvectors) < 0, :, 0] *= -1.0
    return sigma * eigenvectors * np.sqrt(np.clip(eigenvalues, 0.0, None))[:, None, :]


def _ellipsoid_vertices(xyz: np.ndarray, axes: np.ndarray, unit: np.ndarray) -> np.ndarray:
    """(N, V, 3) vertices μ + A s of N ellipsoids from (V, 3) unit-sphere vertices s."""
    # (V, 3) @ (N, 3, 3)ᵀ → (N, V, 3): matmul is ~10× faster than the equivalent einsum
    return np.asarray(xyz, dtype=np.float64)[:, None, :] + unit @ np.swapaxes(axes, 1, 2)


def _check_sigma(sigma: float) -> None:
    if not (isinstance(sigma, (int, float, np.number)) and np.isfinite(sigma) and sigma > 0):
        raise InputError(f"ellipsoid sigma: expected a positive number, got {sigma!r}")


def check_ellipsoids(links: Links, sigma: float, limit: int | None = None) -> None:
    """Raise :class:`InputError` for a bad ``sigma`` or ``limit``, or a bad covariance
    among the scatterers that get an ellipsoid (:func:`ellipsoid_count`; checked at
    once)."""
    _check_sigma(sigma)
    n = ellipsoid_count(len(links.scatterers), limit)
    _ellipsoid_axes(links.scatterers.cov[:n], float(sigma), links.scatterers.ids[:n])


def ellipsoid_mesh(
    xyz: np.ndarray, cov: np.ndarray, *, sigma: float = 2.0, subdivisions: int = 2,
    ids: tuple[str, ...] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Triangle meshes of the ``sigma``-level error ellipsoids, merged into one.

    Each ellipsoid is a trimesh icosphere (``subdivisions`` 2: V = 162 vertices, F = 320
    faces) mapped by μ + k U Λ^½ s, with Q = U Λ Uᵀ: every vertex v then lies on the
    surface (v − μ)ᵀ Q⁻¹ (v − μ) = k², and (for subdivisions ≥ 1) the ends of the three
    principal axes are vertices.  All ellipsoids are built at once with NumPy.

    Parameters
    ----------
    xyz : (N, 3) float64
        Centres μ, metres in any projected CRS.
    cov : (N, 3, 3) float64
        Covariances Q, m² (symmetric positive semi-definite).
    sigma : float
        The multiple k of the standard deviation (2: the 2-sigma surface).
    subdivisions : int
        Icosphere subdivisions (0: 12 vertices, 1: 42, 2: 162, 3: 642).
    ids : tuple of str, optional
        Scatterer ids, for error messages.

    Returns
    -------
    vertices : (N·V, 3) float64
        Ellipsoid ``i`` owns rows ``i·V … (i+1)·V − 1``; metres in the CRS of ``xyz``.
    faces : (N·F, 3) int64
        Vertex rows of each triangle, counter-clockwise seen from outside.

    Raises
    ------
    InputError
        When a covariance has a non-finite term or is not positive semi-definite, or
        ``sigma`` is not a positive finite number.

    Examples
    --------
    >>> v, f = ellipsoid_mesh(np.array([[10.0, 20.0, 30.0]]), np.diag([4.0, 1.0, 0.25])[None],
    ...                       sigma=2.0, subdivisions=1)
    >>> v.shape, f.shape
    ((42, 3), (80, 3))
    >>> np.round(v.max(axis=0) - v.min(axis=0), 6).tolist()  # 2·k·σ per axis
    [8.0, 4.0, 2.0]
    """
    _check_sigma(sigma)
    ids = ids if ids is not None else tuple(str(i) for i in range(len(xyz)))
    unit_vertices, unit_faces = _unit_sphere(int(subdivisions))
    vertices = _ellipsoid_vertices(xyz, _ellipsoid_axes(cov, float(sigma), ids), unit_vertices)
    offsets = np.arange(len(xyz), dtype=np.int64)[:, None, None] * len(unit_vertices)
    faces = unit_faces[None].astype(np.int64) + offsets
    return vertices.reshape(-1, 3), faces.reshape(-1, 3)


def ellipsoid_count(n: int, limit: int | None) -> int:
    """How many of ``n`` scatterers get an ellipsoid: the first ``limit`` (0 or None: all).

    Examples
    --------
    >>> ellipsoid_count(25_000, 10_000), ellipsoid_count(25_000, 0), ellipsoid_count(5, 10)
    (10000, 25000, 5)
    """
    if limit is not None and (isinstance(limit, bool) or not isinstance(limit, (int, np.integer))
                              or limit < 0):
        raise InputError(f"ellipsoid-limit: expected a count >= 0 (0: all), got {limit!r}")
    return n if not limit else min(n, int(limit))


def note_ellipsoid_limit(links: Links, limit: int | None) -> int:
    """How many of the links' scatterers get an ellipsoid (see :func:`ellipsoid_count`),
    with a WARNING line saying how many of how many when that leaves some out."""
    n = ellipsoid_count(len(links.scatterers), limit)
    if n < len(links.scatterers):
        logger.warning("ellipsoids.ply: the ellipsoids of the first %d of %d scatterers (a "
                       "viewer shows no more); --ellipsoid-limit 0 ([link] ellipsoid_limit "
                       "= 0) writes all of them", n, len(links.scatterers))
    return n


def stream_ellipsoids_ply(links: Links, path: Path, sigma: float, subdivisions: int,
                          limit: int | None = None, *, note_limit: bool = True) -> None:
    """Write ``ellipsoids.ply`` straight to ``path``, not atomically, in chunks: the
    ellipsoids of the first ``limit`` scatterers (0 or None: all; with ``note_limit``, a
    WARNING line says how many of how many when that leaves some out).

    For callers that manage the temporary file themselves (as
    :func:`~pcassoc.export.links.write_links` does); otherwise use
    :func:`write_ellipsoids_ply`.
    """
    linked = check_links(links)
    n = (note_ellipsoid_limit(links, limit) if note_limit
         else ellipsoid_count(len(links.scatterers), limit))
    n_vertex, n_face = (len(a) for a in _unit_sphere(int(subdivisions)))
    if n * n_vertex > _INT32_MAX:
        raise InputError(
            f"{n} ellipsoids of {n_vertex} vertices exceed the 32-bit vertex indices of "
            "ellipsoids.ply; write fewer scatterers or lower the subdivisions"
        )
    check_ellipsoids(links, sigma, n)  # before anything is written
    colours = link_colours(np.where(linked, links.object_id, -1)[:n], links.surface[:n],
                           linked[:n])
    write_ply(
        path,
        [f"pcassoc scatterer error ellipsoids: {sigma:g}-sigma surfaces "
         "(v - mu)^T Q^-1 (v - mu) = k^2",
         f"{n_vertex} vertices and {n_face} faces per scatterer; ps_index = row in links.csv",
         palette_comment()],
        # the faces follow all vertices; they do not depend on the covariances
        [PlyElement("vertex", n * n_vertex, ELLIPSOID_VERTEX_DTYPE,
                    _vertex_chunks(links, colours, sigma, int(subdivisions), n)),
         PlyElement("face", n * n_face, ELLIPSOID_FACE_DTYPE,
                    _face_chunks(n, int(subdivisions)))],
        links_crs(links),
    )


def _vertex_chunks(links: Links, colours: np.ndarray, sigma: float, subdivisions: int,
                   n: int) -> Iterator[np.ndarray]:
    """``ellipsoids.ply`` vertex records of the first ``n`` scatterers,
    :data:`_ELLIPSOID_CHUNK` at a time: (K, V) records of :data:`ELLIPSOID_VERTEX_DTYPE`
    for K scatterers ((n, 3) uint8 ``colours``, metres in the scatterers' CRS)."""
    scatterers = links.scatterers
    unit_vertices, _ = _unit_sphere(subdivisions)
    for start in range(0, n, _ELLIPSOID_CHUNK):
        stop = min(start + _ELLIPSOID_CHUNK, n)
        axes = _ellipsoid_axes(scatterers.cov[start:stop], sigma, scatterers.ids[start:stop])
        vertices = _ellipsoid_vertices(scatterers.xyz[start:stop], axes, unit_vertices)
        records = np.empty((stop - start, len(unit_vertices)), dtype=ELLIPSOID_VERTEX_DTYPE)
        for axis, name in enumerate(("x", "y", "z")):
            records[name] = vertices[..., axis]
        for channel, name in enumerate(("red", "green", "blue")):
            records[name] = colours[start:stop, None, channel]
        records["ps_index"] = np.arange(start, stop)[:, None]
        yield records


def _face_chunks(n: int, subdivisions: int) -> Iterator[np.ndarray]:
    """``ellipsoids.ply`` face records of ``n`` ellipsoids, :data:`_ELLIPSOID_CHUNK` at a
    time: (K, F) records of :data:`ELLIPSOID_FACE_DTYPE`."""
    unit_vertices, unit_faces = _unit_sphere(subdivisions)
    n_vertex = len(unit_vertices)
    for start in range(0, n, _ELLIPSOID_CHUNK):
        stop = min(start + _ELLIPSOID_CHUNK, n)
        records = np.empty((stop - start, len(unit_faces)), dtype=ELLIPSOID_FACE_DTYPE)
        records["n"] = 3
        offsets = np.arange(start, stop, dtype=np.int32) * np.int32(n_vertex)
        records["vertex_indices"] = unit_faces[None] + offsets[:, None, None]
        records["ps_index"] = np.arange(start, stop)[:, None]
        yield records


def write_ellipsoids_ply(
    links: Links, path: str | os.PathLike[str], *, sigma: float = 2.0, subdivisions: int = 2,
    limit: int | None = None,
) -> Path:
    """Write the scatterers' ``sigma``-level error ellipsoids as one PLY mesh, atomically:
    every scatterer's, or the first ``limit`` (0 or None: all; see
    :func:`stream_ellipsoids_ply`).

    The ellipsoids of :func:`ellipsoid_mesh`, merged: ``element vertex`` with ``x y z``
    (double, metres in ``links.crs``), ``red green blue`` (uchar, the colour of the
    scatterer's link, :func:`~pcassoc.export.palette.link_colours`) and ``ps_index``
    (int, row in links.csv); ``element face`` with ``vertex_indices`` (list uchar int,
    3 entries) and ``ps_index``.  Ellipsoid ``i`` owns vertices ``i·V … (i+1)·V − 1``
    (V = 162 for subdivisions 2).  Built and written in chunks of 8192 scatterers, so
    memory stays bounded.

    Raises
    ------
    InputError
        As :func:`~pcassoc.export.links.write_links_csv`, or for a bad covariance or
        ``sigma`` (see :func:`ellipsoid_mesh`), or more than 2³¹ vertices.
    """
    with atomic_path(path) as tmp:
        stream_ellipsoids_ply(links, tmp, sigma, subdivisions, limit)
    return Path(path)

