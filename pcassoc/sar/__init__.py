"""The radar side: orbits, products, range-Doppler geocoding, corrections, ellipsoids.

Product readers (ENVISAT, Sentinel-1, DORIS, pcassoc's TOML), orbit interpolation,
geocoding, the timing corrections (bistatic, LO drift, path delay, solid-earth tide, plate
motion), calibration on corner reflectors, cross range and covariance propagation, and
the positioning of scatterer tables (``pcassoc position``); see docs/method.md §1–3.
"""

from .orbit import Orbit
from .product import GeolocationGrid, SarProduct
from .sensors import SensorProfile, sensor_profile

__all__ = ["GeolocationGrid", "Orbit", "SarProduct", "SensorProfile", "sensor_profile"]
