"""Every scalar option of an association run, declared once.

Each :class:`OptionSpec` names the :class:`~pcassoc.run_options.AssociationOptions` field,
its type, default, unit, help text and valid values, the command-line flag and the
pipeline key.  From this table:

* ``AssociationOptions`` takes its defaults and checks its values;
* the command line (:mod:`pcassoc.cli`) makes its ``--flag`` options, help and defaults;
* the pipeline (:mod:`pcassoc.pipeline`) makes its schema entries and checks the values
  under the key's name (``link.gate``).

Adding an option is one entry here and the field in ``AssociationOptions`` that uses it
(its default taken from :data:`DEFAULTS`); the command line and pipelines have it then.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

from .constants import (DEFAULT_GATE_PROBABILITY, DEFAULT_LIDAR_SIGMA_M, LINK_DECISIONS,
                        LINK_METHODS, SURFACE_PRIORS)
from .errors import InputError

__all__ = ["DEFAULTS", "OPTION_SPECS", "OptionSpec", "spec"]


@dataclass(frozen=True)
class OptionSpec:
    """One run option.

    ``field`` the ``AssociationOptions`` attribute; ``kind`` ``float``, ``bool`` or ``str``;
    ``default`` its value when not given; ``flag`` the command-line option (a ``--no-…``
    flag with ``negated``: given, it sets the field False); ``section``/``key`` its place in
    a pipeline file; ``choices`` the accepted strings; ``minimum``/``maximum`` (with
    ``open_low``/``open_high`` for strict bounds) the accepted range of a number, and
    ``expected`` its wording in errors (``"a probability in (0, 1)"``); ``unit`` of a
    number (``"m"``, or ``""``).
    """

    field: str
    kind: type
    default: object
    help: str
    flag: str
    section: str
    key: str
    negated: bool = False
    choices: tuple[str, ...] = ()
    minimum: float | None = None
    maximum: float | None = None
    open_low: bool = False
    open_high: bool = False
    expected: str = ""
    unit: str = ""

    @property
    def label(self) -> str:
        """The name errors use for a value from the command line or Python: the flag
        without dashes (``gate``, ``sigma-lidar``; ``ellipsoids`` for ``--no-ellipsoids``)."""
        name = self.flag.lstrip("-")
        return name[3:] if self.negated else name

    @property
    def parameter(self) -> str:
        """The command-line function's parameter name (``no_ellipsoids``)."""
        return self.flag.lstrip("-").replace("-", "_")

    def check(self, value: object, label: str | None = None) -> None:
        """Raise :class:`InputError` ``"<label>: expected …, got …"`` unless ``value`` is
        valid (``label`` defaults to :attr:`label`)."""
        label = label or self.label
        if self.kind is bool:
            if not isinstance(value, (bool, np.bool_)):
                raise InputError(f"{label}: expected true or false, got {value!r}")
            return
        if self.choices:
            if value not in self.choices:
                raise InputError(f"{label}: expected one of {', '.join(self.choices)}, got "
                                 f"{value!r}")
            return
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
            raise InputError(f"{label}: expected a number, got {value!r}")
        low_ok = (self.minimum is None
                  or (value > self.minimum if self.open_low else value >= self.minimum))
        high_ok = (self.maximum is None
                   or (value < self.maximum if self.open_high else value <= self.maximum))
        if not (math.isfinite(value) and low_ok and high_ok):
            raise InputError(f"{label}: expected {self.expected}, got {value}")


#: every scalar run option, in the order of ``pcassoc link --help``
OPTION_SPECS: tuple[OptionSpec, ...] = (
    OptionSpec("voxel_m", float, 0.0, "Voxel downsampling edge, metres (0: off).",
               "--voxel", "downsample", "voxel_m", minimum=0.0,
               expected="a voxel size >= 0 m", unit="m"),
    OptionSpec("sigma_lidar_m", float, DEFAULT_LIDAR_SIGMA_M,
               "1-sigma LiDAR point precision, metres.", "--sigma-lidar", "lidar", "sigma_m",
               minimum=0.0, open_low=True, expected="a precision > 0 m", unit="m"),
    OptionSpec("gate_probability", float, DEFAULT_GATE_PROBABILITY,
               "Chi-squared (3 dof) probability of the Mahalanobis gate.", "--gate", "link",
               "gate", minimum=0.0, maximum=1.0, open_low=True, open_high=True,
               expected="a probability in (0, 1)"),
    OptionSpec("method", str, "bhattacharyya", "Ranking of the gated candidates.",
               "--method", "link", "method", choices=LINK_METHODS),
    OptionSpec("decide", str, "candidate",
               "candidate: link the best-ranked candidate; object: first the most probable "
               "object of the gate (building or street, weighed over all its candidates), "
               "then its best-ranked candidate.", "--decide", "link", "decide",
               choices=LINK_DECISIONS),
    OptionSpec("curbs", bool, False,
               "Label the ground at the foot of steps in the ground (curbs) 'curb', the "
               "street's.", "--curbs", "link", "curbs"),
    OptionSpec("surface_prior", str, "area",
               "With --decide object: weigh the candidates by area alone, or by each surface "
               "kind's scatterer density estimated from the scatterers.", "--surface-prior",
               "link", "surface_prior", choices=SURFACE_PRIORS),
    OptionSpec("vertical_check", bool, True,
               "Do not refuse PS heights far above or below the targets' surface (a "
               "vertical datum mix-up).", "--no-vertical-check", "link", "vertical_check",
               negated=True),
    OptionSpec("vertical_tolerance_m", float, 10.0,
               "Accepted offset of the median PS height outside the targets' local height "
               "range, metres.", "--vertical-tolerance", "link", "vertical_tolerance_m",
               minimum=0.0, open_low=True, expected="a length > 0 m", unit="m"),
    OptionSpec("seasonal", bool, True, "Fit linear models only (no annual term).",
               "--no-seasonal", "deformation", "seasonal", negated=True),
    OptionSpec("ellipsoid_sigma", float, 2.0,
               "Scale k of the k-sigma ellipsoids in ellipsoids.ply.", "--ellipsoid-sigma",
               "link", "ellipsoid_sigma", minimum=0.0, open_low=True,
               expected="a scale > 0"),
    OptionSpec("ellipsoids", bool, True,
               "Do not write ellipsoids.ply (about 10 KB per scatterer: for tables of "
               "millions of PS).", "--no-ellipsoids", "link", "ellipsoids", negated=True),
    OptionSpec("visibility", bool, False,
               "Link only to candidates the radar can see: on surfaces facing the sensor and "
               "not hidden from it (needs the line of sight: angle columns or "
               "--look-incidence/--look-heading).", "--visibility", "link", "visibility"),
    OptionSpec("write_facets", bool, False,
               "Also write the facets (facets.csv, .geojson, .ply, facet_points.ply), for "
               "`pcassoc plot` / `view` of OUT later.", "--write-facets", "output", "facets"),
)

#: field → default, for the dataclass
DEFAULTS: dict[str, object] = {s.field: s.default for s in OPTION_SPECS}
_BY_FIELD = {s.field: s for s in OPTION_SPECS}


def spec(field: str) -> OptionSpec:
    """The spec of the ``AssociationOptions`` field ``field``."""
    return _BY_FIELD[field]
