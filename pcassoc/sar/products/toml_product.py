"""A human-writable TOML product description, so any sensor can be used.

Example::

    sensor = "GENERIC"                             # or a known profile: ENVISAT-ASAR, ...
    first_line_time = "2007-02-21T21:23:45.123456" # UTC, azimuth time of line 0
    line_interval_s = 6.0517e-4                    # azimuth time between lines
    near_range_time_s = 5.526e-3                   # two-way range time of pixel 0
    range_sampling_rate_hz = 19.20768e6
    wavelength_m = 0.056236
    look_side = "right"                            # optional, default right
    heading_deg = 196.2                            # optional
    n_lines = 30000                                # optional
    n_pixels = 5177                                # optional
    orbit_velocities = "hermite"                   # optional: or "separate" (velocities
                                                   # not the positions' derivative, e.g.
                                                   # a Sentinel-1 downlink orbit)
    # Sentinel-1 (the bistatic azimuth term; all four, or the term is not applied and
    # every output says so): from the annotation's downlinkInformation and the IW2/EW3
    # swath's mid range time
    bistatic_delay_applied = true                  # bistaticDelayCorrectionApplied
    rank = 9
    pri_s = 5.8237e-4
    mid_swath_range_time_s = 5.84e-3

    [doppler]                                      # Sentinel-1: the targets' Doppler
    steering_rate_rad_s = 0.01710                  # azimuthSteeringRate (0: StripMap)
    chirp_rate_hz_s = 7.7928e11                    # txPulseRampRate
    first_range_time_s = 5.6463e-3                 # two-way range time of pixel 0
    [[doppler.bursts]]                             # one per burst, in time order
    mid_time = "2020-02-24T16:34:57.456"           # zero-Doppler time of its middle line
    dc_t0_s = 5.3520e-3                            # Doppler centroid: Σ c_k (τ − t0)^k, Hz
    dc_coefficients = [19.8, 782.8, -1.125e7]
    fm_t0_s = 5.6463e-3                            # azimuth FM rate, Hz/s
    fm_coefficients = [-2190.2, 401910.7, -6.535e7]

    [[state_vectors]]                              # at least 2, ECEF (EPSG:4978)
    time = "2007-02-21T21:23:40"
    position_m = [4683933.9, 990943.3, 5001234.5]
    velocity_m_s = [-1234.5, 456.7, 7345.6]

Every key is checked: an unknown key, a missing one or a wrong type is one
:class:`~pcassoc.errors.ProductError` naming the key and the file.
"""

from __future__ import annotations

import os
import tomllib
from pathlib import Path

import numpy as np

from ...errors import ProductError
from ..constellation import named_unit
from ..corrections.doppler import DopplerHistory
from ..orbit import Orbit
from ..product import SarProduct

__all__ = ["read_toml_product"]

_NUMBER = (int, float)
_REQUIRED = {
    "sensor": (str,),
    "first_line_time": (str,),
    "line_interval_s": _NUMBER,
    "near_range_time_s": _NUMBER,
    "range_sampling_rate_hz": _NUMBER,
    "wavelength_m": _NUMBER,
    "state_vectors": (list,),
}
_OPTIONAL = {"look_side": (str,), "heading_deg": _NUMBER, "n_lines": (int,), "n_pixels": (int,),
             "orbit_velocities": (str,), "bistatic_delay_applied": (bool,), "rank": (int,),
             "pri_s": _NUMBER, "mid_swath_range_time_s": _NUMBER, "doppler": (dict,)}
#: TOML keys → the product metadata keys the Sentinel-1 chain reads (as the annotation
#: reader names them)
_METADATA = {"bistatic_delay_applied": "bistaticDelayCorrectionApplied", "rank": "rank",
             "pri_s": "pri", "mid_swath_range_time_s": "mid_swath_range_time_s"}
_VECTOR_KEYS = {"time", "position_m", "velocity_m_s"}


def _time(value: object, where: str) -> np.datetime64:
    try:
        return np.datetime64(str(value).rstrip("Z"), "ns")
    except ValueError:
        raise ProductError(f"{where}: expected an ISO UTC time like 2007-02-21T21:23:45.1, "
                           f"got {value!r}") from None


def read_toml_product(path: str | os.PathLike[str]) -> SarProduct:
    """Read a TOML product description (see the module doc for the format)."""
    path = Path(path)
    try:
        config = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ProductError(f"{path}: no such file") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise ProductError(f"{path}: not valid TOML ({error})") from None
    for key in config:
        if key not in _REQUIRED and key not in _OPTIONAL:
            raise ProductError(f"{path}: unknown key {key!r}; expected "
                               f"{', '.join(list(_REQUIRED) + list(_OPTIONAL))}")
    for key, types in {**_REQUIRED, **_OPTIONAL}.items():
        if key not in config:
            if key in _REQUIRED:
                raise ProductError(f"{path}: missing key {key!r}")
            continue
        value = config[key]
        if isinstance(value, bool) != (bool in types) or not isinstance(value, types):
            raise ProductError(f"{path}: {key} must be {' or '.join(t.__name__ for t in types)}, "
                               f"got {value!r}")
    times, positions, velocities = [], [], []
    for number, vector in enumerate(config["state_vectors"]):
        where = f"{path}: state_vectors[{number}]"
        if not isinstance(vector, dict) or set(vector) != _VECTOR_KEYS:
            raise ProductError(f"{where}: expected exactly the keys time, position_m, velocity_m_s")
        times.append(_time(vector["time"], f"{where}.time"))
        for key, target in (("position_m", positions), ("velocity_m_s", velocities)):
            value = vector[key]
            if not (isinstance(value, list) and len(value) == 3
                    and all(isinstance(v, _NUMBER) and not isinstance(v, bool) for v in value)):
                raise ProductError(f"{where}.{key}: expected three numbers (ECEF), got {value!r}")
            target.append([float(v) for v in value])
    if len(times) < 2:
        raise ProductError(f"{path}: state_vectors: at least 2 are needed, got {len(times)}")
    time_array = np.array(times, dtype="datetime64[ns]")
    reference = time_array[0]
    try:
        orbit = Orbit(reference, (time_array - reference).astype(np.int64) * 1e-9,
                      np.array(positions), np.array(velocities), str(path),
                      velocities=config.get("orbit_velocities", "hermite"))
    except ValueError as error:  # one line naming the file
        raise ProductError(str(error)) from None
    try:
        return SarProduct(
            sensor=named_unit(config["sensor"], orbit),
            orbit=orbit,
            first_line_time=_time(config["first_line_time"], f"{path}: first_line_time"),
            line_interval_s=float(config["line_interval_s"]),
            near_range_time_s=float(config["near_range_time_s"]),
            range_sampling_rate_hz=float(config["range_sampling_rate_hz"]),
            wavelength_m=float(config["wavelength_m"]),
            look_side=config.get("look_side", "right"),
            heading_deg=config.get("heading_deg"),
            n_lines=config.get("n_lines"),
            n_pixels=config.get("n_pixels"),
            source=str(path),
            metadata={**{target: config[key] for key, target in _METADATA.items()
                         if key in config},
                      **({"doppler": DopplerHistory.from_mapping(config["doppler"],
                                                                 f"{path}: doppler")}
                         if "doppler" in config else {})},
        )
    except ProductError:
        raise
    except ValueError as error:  # InputError from the containers names the key
        raise ProductError(str(error)) from None
