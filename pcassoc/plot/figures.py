"""Figure conventions of :mod:`pcassoc.plot`: saving and the colours of surface kinds.

Saving matplotlib figures: atomically, by suffix, and byte-for-byte reproducibly.

Every picture of :mod:`pcassoc.plot` is a :class:`matplotlib.figure.Figure` made with
:func:`new_figure` (no pyplot state, so nothing depends on the interactive backend or on
figures left open by a caller) and written with :func:`save_figure`: PNG or SVG by the
file's suffix, through a temporary file renamed into place
(:func:`pcassoc.export.atomic.atomic_path`), with no date in the metadata and a fixed
SVG hash salt and id, so the same input gives the same bytes on every run (of one
matplotlib version: the ``Software`` / ``Creator`` entry names it).

Colours: :data:`SURFACE_COLOURS` per surface label (the ground colour is the one of
:mod:`pcassoc.export.palette`, so pictures and PLY files agree); anything else (a LiDAR
class name) is :data:`BACKGROUND_COLOUR`.
"""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib
from matplotlib.figure import Figure

import numpy as np

from ..constants import PLOT_FORMATS
from ..errors import InputError
from ..export.atomic import atomic_path
from ..export.palette import GROUND_COLOUR, OTHER_COLOUR

__all__ = ["BACKGROUND_COLOUR", "DPI", "PLOT_FORMATS", "SURFACE_COLOURS", "check_format",
           "label_colours", "new_figure", "save_figure"]

#: Raster resolution of PNG files, dots per inch.
DPI = 150
#: rcParams that make SVG output reproducible: matplotlib otherwise salts the ids of
#: clip paths and glyphs with a random UUID per file.
_REPRODUCIBLE_RC = {"svg.hashsalt": "pcassoc", "svg.id": "pcassoc", "svg.fonttype": "path"}
#: Metadata without dates (PNG has none by default; SVG writes one unless told not to).
_METADATA = {"png": {}, "svg": {"Date": None}}
#: Colour of each surface label (hex RGB): roofs red, facades blue, dihedrals purple,
#: curbs orange, ground brown.
SURFACE_COLOURS = {
    "roof": "#d62728", "facade": "#1f77b4", "dihedral": "#9467bd", "curb": "#ff7f0e",
    "ground": "#{:02x}{:02x}{:02x}".format(*GROUND_COLOUR.tolist()),
    "other": "#{:02x}{:02x}{:02x}".format(*OTHER_COLOUR.tolist()),
}
#: Colour of points that are on no facet (labelled by their LiDAR class).
BACKGROUND_COLOUR = "#b0b0b0"


def label_colours(labels: np.ndarray) -> np.ndarray:
    """(P,) hex colours of point labels: :data:`SURFACE_COLOURS`, else the background.

    Examples
    --------
    >>> label_colours(np.array(["roof", "high vegetation"])).tolist()
    ['#d62728', '#b0b0b0']
    """
    labels = np.asarray(labels, dtype=str)
    out = np.full(labels.shape, BACKGROUND_COLOUR, dtype=object)
    for label, colour in SURFACE_COLOURS.items():
        out[labels == label] = colour
    return out.astype(str)


def check_format(name: str) -> str:
    """The lower-case format name if pcassoc can write it, else an :class:`InputError`.

    Examples
    --------
    >>> check_format("SVG")
    'svg'
    """
    fmt = str(name).lower().lstrip(".")
    if fmt not in PLOT_FORMATS:
        raise InputError(f"plot format: expected one of {', '.join(PLOT_FORMATS)}, "
                         f"got {name!r}")
    return fmt


def new_figure(width_in: float, height_in: float) -> Figure:
    """A figure of ``width_in`` × ``height_in`` inches with a constrained layout, not
    registered with pyplot (so it is freed with its last reference)."""
    return Figure(figsize=(width_in, height_in), dpi=DPI, layout="constrained")


def save_figure(figure: Figure, path: str | os.PathLike[str]) -> Path:
    """Write ``figure`` to ``path`` (``.png`` or ``.svg``), atomically and reproducibly.

    Parameters
    ----------
    figure : matplotlib.figure.Figure
    path : path-like
        Target file; its folder must exist.  The suffix picks the format.

    Returns
    -------
    pathlib.Path
        ``path``.  The figure's layout is frozen by the first save (later saves give
        the same geometry).

    Raises
    ------
    InputError
        When the suffix is not ``.png`` or ``.svg``.

    Examples
    --------
    >>> import tempfile
    >>> fig = new_figure(2, 2)
    >>> _ = fig.add_subplot().plot([0, 1], [1, 0])
    >>> folder = Path(tempfile.mkdtemp())
    >>> a = save_figure(fig, folder / "a.svg").read_bytes()
    >>> a == save_figure(fig, folder / "b.svg").read_bytes()
    True
    """
    final = Path(path)
    fmt = check_format(final.suffix)
    if figure.get_layout_engine() is not None:
        # constrained layout refines the axes on every draw: lay out once, then freeze,
        # so saving the figure again (or in another format) gives the same geometry
        figure.draw_without_rendering()
        figure.set_layout_engine("none")
    with matplotlib.rc_context(_REPRODUCIBLE_RC), atomic_path(final) as tmp:
        # the temporary name has no image suffix: the format is given explicitly
        figure.savefig(tmp, format=fmt, dpi=DPI, metadata=_METADATA[fmt])
    return final
