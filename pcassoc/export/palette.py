"""Display colours of links: one per building, one for the ground, one for the rest.

A fixed palette indexed by ``object_id % len(OBJECT_PALETTE)`` (deterministic across runs
and machines, no hashing), one fixed colour for the ground, one for linked points on no
building and grey for unlinked scatterers.  Used by ``links.ply`` and ``ellipsoids.ply``.
"""

from __future__ import annotations

import numpy as np

from ..constants import Surface

__all__ = [
    "GROUND_COLOUR",
    "OBJECT_PALETTE",
    "OTHER_COLOUR",
    "UNLINKED_COLOUR",
    "link_colours",
    "palette_comment",
]

#: Object colours (RGB): Tableau 20 without its greys and browns, which are kept for
#: :data:`UNLINKED_COLOUR` / :data:`OTHER_COLOUR` and :data:`GROUND_COLOUR`.
OBJECT_PALETTE = np.array([
    [31, 119, 180], [255, 127, 14], [44, 160, 44], [214, 39, 40], [148, 103, 189],
    [227, 119, 194], [188, 189, 34], [23, 190, 207], [174, 199, 232], [255, 187, 120],
    [152, 223, 138], [255, 152, 150], [197, 176, 213], [247, 182, 210], [219, 219, 141],
    [158, 218, 229],
], dtype=np.uint8)
#: Linked to a point with no building whose surface is ground.
GROUND_COLOUR = np.array([140, 86, 75], dtype=np.uint8)
#: Linked to a point with no building and not on the ground (trees, cars, street).
OTHER_COLOUR = np.array([64, 64, 64], dtype=np.uint8)
#: Not linked.
UNLINKED_COLOUR = np.array([170, 170, 170], dtype=np.uint8)


def link_colours(object_id: np.ndarray, surface: np.ndarray, linked: np.ndarray) -> np.ndarray:
    """Deterministic display colour of each scatterer's link.

    Parameters
    ----------
    object_id : (N,) int
        Building id of the linked point (-1: none).
    surface : (N,) int
        :class:`~pcassoc.constants.Surface` code of the linked point.
    linked : (N,) bool
        Whether the scatterer is linked.

    Returns
    -------
    (N, 3) uint8
        RGB: ``OBJECT_PALETTE[object_id % 16]`` for a building, :data:`GROUND_COLOUR` for
        ground, :data:`OTHER_COLOUR` for anything else linked, :data:`UNLINKED_COLOUR`.

    Examples
    --------
    >>> link_colours(np.array([0, 16, -1, -1, 3]), np.array([2, 3, 1, 0, 2]),
    ...              np.array([True, True, True, True, False])).tolist()
    [[31, 119, 180], [31, 119, 180], [140, 86, 75], [64, 64, 64], [170, 170, 170]]
    """
    object_id = np.asarray(object_id, dtype=np.int64)
    rgb = np.where(
        np.isin(surface, (Surface.GROUND, Surface.CURB))[:, None], GROUND_COLOUR, OTHER_COLOUR
    ).astype(np.uint8)
    building = object_id >= 0
    rgb[building] = OBJECT_PALETTE[object_id[building] % len(OBJECT_PALETTE)]
    rgb[~np.asarray(linked, dtype=bool)] = UNLINKED_COLOUR
    return rgb


def palette_comment() -> str:
    """A PLY header comment describing the colours.

    Examples
    --------
    >>> palette_comment()[:40]
    'colour: object palette by object_id mod '
    """
    return ("colour: object palette by object_id mod "
            f"{len(OBJECT_PALETTE)}, ground {GROUND_COLOUR.tolist()}, other "
            f"{OTHER_COLOUR.tolist()}, unlinked {UNLINKED_COLOUR.tolist()}")
