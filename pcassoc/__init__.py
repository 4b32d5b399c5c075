"""pcassoc: which real-world object does each radar scatterer come from?"""

from __future__ import annotations

from .constants import Surface
from .errors import (
    ConfigError,
    ConvergenceError,
    CrsError,
    InputError,
    LidarFileError,
    PcassocError,
)
from .types import Facets, Points

__version__ = "0.1.0"

__all__ = [
    "ConfigError",
    "ConvergenceError",
    "CrsError",
    "Facets",
    "InputError",
    "LidarFileError",
    "PcassocError",
    "Points",
    "Surface",
    "__version__",
]
