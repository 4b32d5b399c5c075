"""Persistent scatterers as 3-D Gaussians: :class:`Scatterers`."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pyproj

from ..errors import InputError
from .series import DisplacementSeries
from .validation import check_shape

__all__ = ["Scatterers"]


@dataclass(frozen=True)
class Scatterers:
    """Persistent scatterers as 3-D Gaussians N(μ, Q) in one projected CRS.

    Attributes
    ----------
    ids : tuple of N str
        Scatterer ids, in input order.
    xyz : (N, 3) float64
        Positions μ, metres in ``crs`` (x east, y north, z height).
    cov : (N, 3, 3) float64
        Covariances Q, m², symmetric positive definite (checked by the readers).
    look : (N, 3) float64 or None
        Unit line-of-sight vectors from the sensor towards each scatterer, in the local
        (east, north, up) axes of ``crs``; None when the table gives no geometry.
    extra : dict of str → (N,) str arrays
        Input columns carried along to the outputs.
    crs : pyproj.CRS or None
    source : str
        Where the table came from (file name), for messages.
    series : DisplacementSeries or None
        The scatterers' displacement time series (row i is scatterer i), when the input
        product has one.

    Examples
    --------
    >>> xyz = np.array([[85000.0, 446000.0, 9.0], [85010.0, 446004.0, 2.0]])
    >>> ps = Scatterers(("PS1", "PS2"), xyz, np.stack([np.diag([2.0, 0.3, 0.8])] * 2),
    ...                 crs=pyproj.CRS("EPSG:7415"))
    >>> len(ps), ps.subset([1]).ids, np.sqrt(ps.cov[0].diagonal()).round(2).tolist()
    (2, ('PS2',), [1.41, 0.55, 0.89])
    """

    ids: tuple[str, ...]
    xyz: np.ndarray
    cov: np.ndarray
    look: np.ndarray | None = None
    extra: dict = field(default_factory=dict)
    crs: pyproj.CRS | None = None
    source: str = "scatterers"
    series: DisplacementSeries | None = None

    def __post_init__(self) -> None:
        n = len(self.ids)
        check_shape("Scatterers.xyz", self.xyz, (n, 3))
        check_shape("Scatterers.cov", self.cov, (n, 3, 3))
        if self.look is not None:
            check_shape("Scatterers.look", self.look, (n, 3))
        for name, values in self.extra.items():
            if len(values) != n:
                raise InputError(f"Scatterers.extra[{name!r}]: expected {n} values, got {len(values)}")
        if self.series is not None and len(self.series) != n:
            raise InputError(f"{self.source}: Scatterers.series: expected {n} series, got "
                             f"{len(self.series)}")

    def __len__(self) -> int:
        return len(self.ids)

    def subset(self, rows: np.ndarray) -> "Scatterers":
        """The scatterers of ``rows`` ((K,) indices), in that order, with every column."""
        rows = np.asarray(rows, dtype=np.int64)
        return Scatterers(tuple(self.ids[r] for r in rows), self.xyz[rows], self.cov[rows],
                          None if self.look is None else self.look[rows],
                          {k: np.asarray(v, dtype=object)[rows] for k, v in self.extra.items()},
                          self.crs, self.source,
                          None if self.series is None else self.series.subset(rows))

    @classmethod
    def concatenate(cls, parts: "list[Scatterers]") -> "Scatterers":
        """One table from several in one CRS, in order; ids must stay unique; an extra
        column missing from a part is empty ('') there; ``look`` is kept only if every
        part has it."""
        if not parts:
            raise InputError("Scatterers.concatenate: nothing to concatenate")
        crs = parts[0].crs
        for part in parts[1:]:
            if (part.crs is None) != (crs is None) or (crs is not None and not crs.equals(part.crs)):
                raise InputError(f"{part.source}: not in the CRS of {parts[0].source}")
        ids = tuple(i for part in parts for i in part.ids)
        if len(set(ids)) != len(ids):
            seen: set[str] = set()
            duplicate = next(i for i in ids if i in seen or seen.add(i))
            raise InputError(f"scatterer id {duplicate!r} appears in more than one of "
                             f"{', '.join(p.source for p in parts)}")
        names = list(dict.fromkeys(name for part in parts for name in part.extra))
        extra = {name: np.concatenate([np.asarray(part.extra[name], dtype=object)
                                       if name in part.extra
                                       else np.full(len(part), "", dtype=object)
                                       for part in parts]) for name in names}
        look = (np.concatenate([p.look for p in parts])
                if all(p.look is not None for p in parts) else None)
        series = None
        if any(p.series is not None for p in parts):
            first = next(p for p in parts if p.series is not None)
            for part in parts:
                if part.series is None or not np.array_equal(part.series.dates,
                                                              first.series.dates):
                    raise InputError(f"{part.source}: its displacement series do not have "
                                     f"the epochs of {first.source}'s; merge tables of one "
                                     "product (same dates), or drop the series")
            series = DisplacementSeries(first.series.dates,
                                        np.concatenate([p.series.displacement_m
                                                        for p in parts]),
                                        " + ".join(p.series.source for p in parts))
        return cls(ids, np.concatenate([p.xyz for p in parts]),
                   np.concatenate([p.cov for p in parts]), look, extra, crs,
                   " + ".join(p.source for p in parts), series)
