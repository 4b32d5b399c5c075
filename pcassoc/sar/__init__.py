"""The radar side: orbits, products, range-Doppler geocoding (work in progress, issue 3)."""

from .orbit import Orbit

__all__ = ["Orbit"]
