"""The radar side: orbits, products, range-Doppler geocoding, corrections, ellipsoids.

Work in progress (issue 3): readers, geocoding, timing/path corrections and covariance
propagation stand; solid-earth tide, plate motion, calibration, cross range and
``pcassoc position`` are next.
"""

from .orbit import Orbit
from .product import GeolocationGrid, SarProduct
from .sensors import SensorProfile, sensor_profile

__all__ = ["GeolocationGrid", "Orbit", "SarProduct", "SensorProfile", "sensor_profile"]
