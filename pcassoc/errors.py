"""The exception hierarchy of pcassoc.

Every error pcassoc raises on purpose derives from :class:`PcassocError`; each subclass
also derives from the matching builtin so callers can catch either.  Messages say what
was expected, what came, and where (file, row, key), so the CLI can print them as one
line.
"""

from __future__ import annotations


class PcassocError(Exception):
    """Root of all pcassoc errors."""


class InputError(PcassocError, ValueError):
    """An input file, table or argument is not what was expected."""


class LidarFileError(InputError):
    """A LAS/LAZ file cannot be read, or its content cannot be used."""


class CrsError(InputError):
    """A coordinate reference system is missing, unreadable, or the wrong kind."""


class ConfigError(InputError):
    """A pipeline file or option has an unknown key, a missing key or a wrong type."""


class ProductError(InputError):
    """A SAR product, annotation or orbit file is missing, unreadable or incomplete."""


class MissingDependencyError(PcassocError, ImportError):
    """An optional package a requested step needs is not installed (the message says how)."""


class ConvergenceError(PcassocError, ArithmeticError):
    """An iterative solver did not converge."""
