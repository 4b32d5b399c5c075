"""``view.html``: one self-contained, interactive 3-D page of an association run.

:func:`write_view` draws a :class:`~pcassoc.plot.scene.Scene` with plotly.js (inlined:
the page needs no network when opened): the background points coloured by label, the
facet outlines coloured by surface kind, the scatterers coloured like their links
(:func:`~pcassoc.export.palette.link_colours`, the colours of ``links.ply``), the link
lines scatterer → linked point, and the k-sigma error ellipsoids of the
:data:`DEFAULT_MAX_ELLIPSOIDS` most ambiguous scatterers (smallest margin first).
Clicking a scatterer, its link line or its ellipsoid fills a side panel with its id,
status, linked facet / object / surface, Bhattacharyya distance B, margin, velocity and
its displacement series (a small 2-D chart).  ``view.html#ps=PS1`` opens the panel of
scatterer ``PS1`` (a link to share); clicking updates the address the same way.

Coordinates are drawn in a *local* frame, x − x0, y − y0, z − z0, with the origin (the
centre of the scene rounded to a metre) shown on the page: WebGL draws in float32,
whose spacing is 3 cm at RD New's y ≈ 450 km.  The page is deterministic: the same
scene gives the same bytes (fixed element ids, no dates, arrays in a fixed order).

Size: the inlined plotly.js is ~4.8 MB; the scene adds about 120 bytes per scatterer
(its id is written twice), 16 bytes per background point, 5.4 bytes per displacement
value and 1.5 kB per ellipsoid (the Delft sample, 194 scatterers and 200 000 points:
8.4 MB).  Above :data:`DEFAULT_MAX_SCATTERERS` scatterers (or
:data:`DEFAULT_MAX_SERIES_VALUES` series values) only the most ambiguous ones are kept,
and the page says so.
"""

from __future__ import annotations

import html
import logging
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InputError
from ..export.atomic import atomic_write_text
from .view_encoding import b64, b64_ids, safe_json
from .view_figure import ELLIPSOID_VERTICES, page_figure
from .view_page import PAGE, SCRIPT, STYLE

if TYPE_CHECKING:
    from .scene import Scene

__all__ = [
    "DEFAULT_MAX_ELLIPSOIDS",
    "DEFAULT_MAX_SCATTERERS",
    "DEFAULT_MAX_SERIES_VALUES",
    "local_origin",
    "view_html",
    "write_view",
]

logger = logging.getLogger(__name__)

#: Error ellipsoids drawn (the most ambiguous scatterers); the others are markers only.
DEFAULT_MAX_ELLIPSOIDS = 200
#: Scatterers kept on the page (the most ambiguous first): ~6 MB of data at the limit.
DEFAULT_MAX_SCATTERERS = 50_000
#: Displacement values (scatterers × epochs) kept for the click panel: ~2.7 MB.
DEFAULT_MAX_SERIES_VALUES = 500_000


def local_origin(*arrays: np.ndarray) -> np.ndarray:
    """(3,) float64 origin of the page's local frame: the centre of the finite
    coordinates of ``arrays`` (each (K, 3), metres), rounded to a whole metre.

    Examples
    --------
    >>> local_origin(np.array([[84441.2, 447448.7, 44.8], [84500.9, 447500.1, np.nan]])).tolist()
    [84471.0, 447474.0, 45.0]
    """
    xyz = np.concatenate([np.asarray(a, dtype=np.float64).reshape(-1, 3) for a in arrays])
    finite = np.isfinite(xyz)
    low = np.min(np.where(finite, xyz, np.inf), axis=0, initial=np.inf)
    high = np.max(np.where(finite, xyz, -np.inf), axis=0, initial=-np.inf)
    origin = np.zeros(3)  # an axis with no finite value at all keeps 0
    ok = np.isfinite(low)
    origin[ok] = np.round(0.5 * (low[ok] + high[ok]))
    return origin


def _ranked_rows(scene: Scene) -> np.ndarray:
    """All scatterer rows, most ambiguous first: :meth:`Scene.most_ambiguous` (linked,
    smallest margin first, then those with no runner-up), then the unlinked in row order."""
    ambiguous = np.asarray(scene.most_ambiguous(len(scene.ps_id)), dtype=np.int64)
    rest = np.setdiff1d(np.arange(len(scene.ps_id)), ambiguous)
    return np.concatenate([ambiguous, rest])



def _crs_text(scene: Scene) -> str:
    crs = scene.crs
    if crs is None:
        return "CRS not recorded"
    authority = crs.to_authority()
    code = f"{authority[0]}:{authority[1]} " if authority else ""
    return f"{code}{crs.name}"


def _panel_data(scene: Scene, rows: np.ndarray, ranked: np.ndarray, origin: np.ndarray,
                ellipsoid_rows: np.ndarray, linked: np.ndarray, traces: dict[str, int],
                sigma: float, crs_text: str, title: str, max_series_values: int
                ) -> dict[str, Any]:
    """What the click panel shows, per kept scatterer (``rows``, in row order; ``ranked``:
    their positions in ``rows``, most ambiguous first)."""
    n_total = len(scene.ps_id)
    sigma_m = np.sqrt(np.clip(np.diagonal(np.asarray(scene.ps_cov)[rows], axis1=1, axis2=2),
                              0.0, None))
    surface = np.asarray(scene.surface)[rows].astype(str)
    surface_names = sorted(set(surface.tolist()))
    data: dict[str, Any] = {
        "title": title, "source": str(scene.source), "crs": crs_text,
        "origin_m": origin.tolist(), "sigma": sigma, "n_total": n_total,
        "n_linked_total": int(np.count_nonzero(np.asarray(scene.status) == "linked")),
        "traces": traces, "ellipsoid_vertices": ELLIPSOID_VERTICES,
        "ids": np.asarray(scene.ps_id)[rows].astype(str).tolist(),
        "linked": b64(np.asarray(scene.status)[rows] == "linked", "u1"),
        "sigma_m": b64(sigma_m, "f4"),
        "facet_id": b64_ids(np.asarray(scene.facet_id)[rows]),
        "object_id": b64_ids(np.asarray(scene.object_id)[rows]),
        "surface_names": surface_names,
        "surface": b64(np.searchsorted(surface_names, surface), "u1"),
        # float32: 7 significant digits, more than the panel's 3 decimals need
        "reason": np.asarray(scene.reason)[rows].astype(str).tolist(),
        "bhattacharyya": b64(np.asarray(scene.bhattacharyya)[rows], "f4"),
        "margin": b64(np.asarray(scene.margin)[rows], "f4"),
        "link_rows": b64(linked, "i4"), "ellipsoid_rows": b64(ellipsoid_rows, "i4"),
    }
    if scene.velocity_m_per_yr is not None:
        data["velocity_mm_per_yr"] = b64(1e3 * np.asarray(scene.velocity_m_per_yr)[rows], "f4")
    if scene.series_m is not None and scene.series_dates is not None:
        n_dates = len(scene.series_dates)
        keep = max_series_values // max(n_dates, 1)
        series_rows = np.sort(ranked[:keep])
        # −1: this scatterer's series was left out to bound the page
        series_slot = np.full(len(rows), -1, dtype=np.int64)
        series_slot[series_rows] = np.arange(len(series_rows))
        data["series_dates"] = np.datetime_as_string(
            np.asarray(scene.series_dates, dtype="datetime64[D]")).tolist()
        data["series_slot"] = b64(series_slot, "i4")
        data["series_mm"] = b64(1e3 * np.asarray(scene.series_m)[rows[series_rows]], "f4")
    return data


def view_html(scene: Scene, title: str | None = None, *, sigma: float = 2.0,
              max_ellipsoids: int = DEFAULT_MAX_ELLIPSOIDS,
              max_scatterers: int = DEFAULT_MAX_SCATTERERS,
              max_series_values: int = DEFAULT_MAX_SERIES_VALUES) -> str:
    """The text of the self-contained page of ``scene`` (see :func:`write_view`)."""
    import plotly.offline  # imported here: ~0.2 s, and only this page needs it

    n = len(scene.ps_id)
    if n == 0 and not len(scene.facet_outline):
        raise InputError(f"{scene.source}: the scene has no scatterers and no facets: "
                         "nothing to view")
    for name, value in (("max_ellipsoids", max_ellipsoids), ("max_scatterers", max_scatterers),
                        ("max_series_values", max_series_values)):
        if not isinstance(value, (int, np.integer)) or value < (1 if name == "max_scatterers"
                                                                 else 0):
            raise InputError(f"view {name}: expected a non-negative whole number, got "
                             f"{value!r}")
    title = title if title is not None else f"pcassoc: {scene.source}"
    ranked_all = _ranked_rows(scene)
    rows = np.sort(ranked_all[:max_scatterers])
    if len(rows) < n:
        logger.warning("view: %d scatterers, keeping the %d most ambiguous", n, len(rows))
    ranked = np.searchsorted(rows, ranked_all[:len(rows)])  # positions in rows
    origin = local_origin(np.asarray(scene.ps_xyz), np.asarray(scene.link_xyz),
                          np.asarray(scene.points_xyz), *scene.facet_outline)
    ellipsoid_rows = np.sort(ranked[:max_ellipsoids])
    crs_text = _crs_text(scene)
    figure, traces, linked = page_figure(scene, rows, origin, ellipsoid_rows, sigma, title)
    panel = _panel_data(scene, rows, ranked, origin, ellipsoid_rows, linked, traces, sigma, crs_text,
                        title, int(max_series_values))
    # one pass: the inserted texts (plotly.js above all) are never scanned for fields
    return PAGE.substitute(title=html.escape(title), style=STYLE,
                            plotly=plotly.offline.get_plotlyjs(), figure=safe_json(figure),
                            data=safe_json(panel), script=SCRIPT)


def write_view(scene: Scene, path: str | os.PathLike[str], title: str | None = None, *,
               sigma: float = 2.0, max_ellipsoids: int = DEFAULT_MAX_ELLIPSOIDS,
               max_scatterers: int = DEFAULT_MAX_SCATTERERS,
               max_series_values: int = DEFAULT_MAX_SERIES_VALUES) -> Path:
    """Write the interactive 3-D page of ``scene`` to ``path``, atomically.

    Parameters
    ----------
    scene : pcassoc.plot.scene.Scene
        The run to draw (projected CRS, metres).
    path : path-like
        The ``.html`` file to write; its folder must exist.
    title : str, optional
        The page title (default ``"pcassoc: <scene.source>"``).
    sigma : float
        The multiple k of the drawn k-sigma error ellipsoids.
    max_ellipsoids : int
        Ellipsoids drawn: those of the most ambiguous scatterers (smallest margin).
    max_scatterers : int
        Scatterers kept on the page (the most ambiguous first) when there are more.
    max_series_values : int
        Displacement values (scatterers × epochs) embedded for the click panel; beyond
        it the panel of the least ambiguous scatterers says their series is left out.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    InputError
        When the scene has no scatterers, a limit is not a whole number, a covariance
        is not positive semi-definite, or the file cannot be written.

    Examples
    --------
    The 3-D page of a run on the street sample:

    >>> import tempfile
    >>> from pcassoc import AssociationOptions, Scene, associate
    >>> run = associate(["samples/street/street_lidar.laz"], "samples/street/ps_street.csv",
    ...                 tempfile.mkdtemp(), AssociationOptions(facets=None, ellipsoids=False))
    >>> from pathlib import Path
    >>> from pcassoc import write_view
    >>> page = write_view(Scene.from_results(run.links), Path(tempfile.mkdtemp()) / "view.html")
    >>> page.name, page.read_text().startswith("<!DOCTYPE html>")
    ('view.html', True)
    """
    text = view_html(scene, title, sigma=sigma, max_ellipsoids=max_ellipsoids,
                     max_scatterers=max_scatterers, max_series_values=max_series_values)
    try:
        return atomic_write_text(path, text)
    except OSError as err:
        if err.strerror:  # from the OS: say which file
            raise InputError(f"cannot write the view {path}: {err.strerror}") from None
        # from atomic_path: its message names the file and the folder already
        raise InputError(f"view: {str(err).splitlines()[0]}") from None
