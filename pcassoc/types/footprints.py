"""Building footprints (2-D outlines): :class:`Footprints`."""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pyproj
import shapely

from ..errors import InputError

__all__ = ["MULTIPOLYGON", "POLYGON", "Footprints", "object_array"]

#: shapely geometry type ids of the kinds a footprint may be
POLYGON, MULTIPOLYGON = 3, 6


def object_array(geometry) -> np.ndarray:
    """A 1-D object array of shapely geometries."""
    out = np.empty(len(geometry), dtype=object)
    out[:] = list(geometry)
    return out


@dataclass(frozen=True, eq=False)
class Footprints:
    """Building footprints in one horizontal CRS.

    Attributes
    ----------
    footprint_id : (F,) object array of str
        Unique ids (the file's id column, or the feature number).
    geometry : tuple of F shapely Polygon or MultiPolygon
        2-D outlines, holes kept, valid, in the units of ``crs`` (metres for RD New).
    crs : pyproj.CRS or None
        The horizontal CRS of ``geometry``.
    source : str
        The file the footprints were read from, for messages.

    Examples
    --------
    >>> import shapely
    >>> fp = Footprints(np.array(["a", "b"], dtype=object),
    ...                 (shapely.box(0, 0, 2, 1), shapely.box(5, 5, 6, 8)), None, "demo")
    >>> len(fp), fp.bounds()[1].tolist()
    (2, [5.0, 5.0, 6.0, 8.0])
    >>> fp.subset([1]).footprint_id.tolist()
    ['b']
    """

    footprint_id: np.ndarray
    geometry: tuple
    crs: pyproj.CRS | None
    source: str

    def __post_init__(self) -> None:
        ids = np.asarray(self.footprint_id, dtype=object)
        geometry = tuple(self.geometry)
        where = f"Footprints ({self.source})"
        if ids.ndim != 1:
            raise InputError(f"{where}: footprint_id must be 1-D, got shape {ids.shape}")
        if len(geometry) != len(ids):
            raise InputError(f"{where}: {len(ids)} ids but {len(geometry)} geometries")
        for k, value in enumerate(ids):
            if not isinstance(value, str):
                raise InputError(f"{where}: footprint_id[{k}] is {value!r}, expected a str")
        counts = Counter(ids.tolist())
        if len(counts) != len(ids):
            twice = next(value for value, count in counts.items() if count > 1)
            raise InputError(f"{where}: the id {twice!r} appears more than once; footprint "
                             "ids must be unique")
        kinds = shapely.get_type_id(object_array(geometry))
        bad = np.flatnonzero((kinds != POLYGON) & (kinds != MULTIPOLYGON))
        if bad.size:
            k = int(bad[0])
            raise InputError(f"{where}: geometry[{k}] (id {ids[k]!r}) is "
                             f"{type(geometry[k]).__name__}, expected a Polygon or MultiPolygon")
        object.__setattr__(self, "footprint_id", ids)
        object.__setattr__(self, "geometry", geometry)

    def __len__(self) -> int:
        return len(self.footprint_id)

    def bounds(self) -> np.ndarray:
        """(F, 4) float64: xmin, ymin, xmax, ymax of each footprint, in ``crs`` units."""
        return shapely.bounds(object_array(self.geometry)).reshape(-1, 4)

    def meeting(self, xmin: float, ymin: float, xmax: float, ymax: float) -> "Footprints":
        """The footprints that meet the box (plan view, ``crs`` units)."""
        box = shapely.box(xmin, ymin, xmax, ymax)
        return self.subset(shapely.intersects(object_array(self.geometry), box))

    def subset(self, mask_or_index: np.ndarray | Sequence[int] | slice) -> "Footprints":
        """The footprints selected by a boolean mask of length F, an index array or a
        slice (order kept)."""
        selection = mask_or_index
        if not isinstance(selection, slice):
            selection = np.atleast_1d(selection)
            if selection.dtype == bool and selection.shape != (len(self),):
                raise InputError(f"Footprints ({self.source}): a mask of shape "
                                 f"{selection.shape} for {len(self)} footprints")
            if selection.dtype != bool and selection.size == 0:
                selection = selection.astype(np.intp)
        try:
            ids = self.footprint_id[selection]
        except IndexError as error:
            raise InputError(f"Footprints ({self.source}): {error}") from None
        geometry = tuple(object_array(self.geometry)[selection])
        return Footprints(ids, geometry, self.crs, self.source)
