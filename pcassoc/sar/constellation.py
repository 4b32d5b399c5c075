"""Which Sentinel-1 unit flew an acquisition, from its orbit alone (docs/radar.md).

Sentinel-1A and its twin (Sentinel-1B until its failure on 2021-12-23, Sentinel-1C from
its launch on 2024-12-05) share one reference orbit of exactly 175 revolutions in 12 days,
half a revolution apart: over the same track the twin passes 6 days before or after 1A.
Products and annotation files name their unit, but some inputs do not (a gecoris station
log, a TOML description): the calibration offsets differ by decimetres between units, so
the unit is worth finding.

The test here is the orbital phase.  From a state vector (ECEF, with the Earth's rotation
added to the velocity) the argument of latitude u gives the time since the last
ascending-node crossing (ANX), τ = u / (2π) · P, P = 12 d / 175; the ANX times of 1A are
those of :data:`S1A_ANX_UTC` plus whole revolutions.  An ANX within :data:`PHASE_TOLERANCE`
revolutions of 1A's is 1A, one half a revolution away is the twin (1B or 1C by the date);
anything else is refused.  Orbit maintenance keeps the real ANX within seconds of the
reference (a revolution is 5 924.6 s), and the near-circular orbit (e ≈ 1e-4) makes u → τ
good to a fraction of a second: the margin is three orders of magnitude.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .orbit import Orbit

__all__ = ["PHASE_TOLERANCE", "S1A_ANX_UTC", "SENTINEL1_NODAL_PERIOD_S", "named_unit",
           "sentinel1_unit"]

#: The reference orbit's revolution: 175 in 12 days, seconds.
SENTINEL1_NODAL_PERIOD_S = 12 * 86400.0 / 175
#: An ascending-node crossing of Sentinel-1A, UTC: where z changes sign upwards between
#: two state vectors of the restituted orbit file
#: S1A_OPER_AUX_RESORB_OPOD_20230823T162050_V20230823T123139_20230823T154909 (ESA,
#: 10 s vectors; the crossing interpolated linearly in z, good to a millisecond).
S1A_ANX_UTC = np.datetime64("2023-08-23T12:31:44.378", "ns")
#: Accepted distance of an ANX from 1A's lattice (or the twin's, half a revolution
#: away), in revolutions: 0.05 is 5 minutes.
PHASE_TOLERANCE = 0.05
#: The twin's service: Sentinel-1B's last acquisition, Sentinel-1C's launch.
_S1B_END = np.datetime64("2021-12-24", "D")
_S1C_START = np.datetime64("2024-12-05", "D")
#: Earth rotation rate (IERS), rad/s.
_EARTH_ROTATION_RAD_S = 7.2921151467e-5


def _phase(time_utc: np.datetime64, position_m: np.ndarray, velocity_m_s: np.ndarray
           ) -> float:
    """Revolutions from 1A's ANX lattice to this pass's ANX, in [-0.5, 0.5)."""
    r = np.asarray(position_m, dtype=np.float64)
    v = np.asarray(velocity_m_s, dtype=np.float64) + np.cross(
        [0.0, 0.0, _EARTH_ROTATION_RAD_S], r)  # inertial velocity at this instant
    h = np.cross(r, v)
    node = np.cross([0.0, 0.0, 1.0], h)
    if np.linalg.norm(node) < 1e-6 * np.linalg.norm(h):
        raise InputError("sentinel1_unit: an equatorial orbit has no ascending node")
    node /= np.linalg.norm(node)
    ahead = np.cross(h / np.linalg.norm(h), node)  # in the plane, 90° past the node
    u = np.arctan2(r @ ahead, r @ node) % (2 * np.pi)
    since_anx_s = u / (2 * np.pi) * SENTINEL1_NODAL_PERIOD_S
    elapsed_s = (np.datetime64(time_utc, "ns") - S1A_ANX_UTC) / np.timedelta64(1, "s")
    revolutions = (elapsed_s - since_anx_s) / SENTINEL1_NODAL_PERIOD_S
    return float((revolutions + 0.5) % 1.0 - 0.5)


def sentinel1_unit(time_utc: np.datetime64, position_m: np.ndarray,
                   velocity_m_s: np.ndarray) -> str:
    """The Sentinel-1 unit at one state vector: ``"SENTINEL-1A"``, ``"SENTINEL-1B"`` or
    ``"SENTINEL-1C"``.

    Parameters
    ----------
    time_utc : numpy.datetime64
        Time of the state vector, UTC.
    position_m, velocity_m_s : (3,) float64
        ECEF (EPSG:4978) position, metres, and velocity, m/s.

    Raises
    ------
    InputError
        When the pass's node lies on neither unit's lattice (not a Sentinel-1 orbit, or a
        wrong time), or the twin's slot is empty on that date.
    """
    phase = _phase(time_utc, position_m, velocity_m_s)
    when = np.datetime64(time_utc, "D")
    if abs(phase) <= PHASE_TOLERANCE:
        return "SENTINEL-1A"
    if abs(abs(phase) - 0.5) <= PHASE_TOLERANCE:
        if when < _S1B_END:
            return "SENTINEL-1B"
        if when >= _S1C_START:
            return "SENTINEL-1C"
        raise InputError(f"sentinel1_unit: a pass on {when} in the twin's slot, which "
                         "was empty from 2021-12-24 to 2024-12-04")
    raise InputError(f"sentinel1_unit: the pass on {when} has its node {phase:+.3f} "
                     "revolutions from Sentinel-1A's (0 for 1A, ±0.5 for its twin): not "
                     "a Sentinel-1 orbit, or a wrong time")


def named_unit(sensor: str, orbit: Orbit) -> str:
    """``sensor``, or for a Sentinel-1 product that does not name its unit
    (``"SENTINEL-1"``) the unit of its orbit (its middle state vector,
    :func:`sentinel1_unit`)."""
    if sensor.strip().upper() != "SENTINEL-1":
        return sensor
    k = len(orbit.time_s) // 2
    time = orbit.reference_time + np.timedelta64(int(round(orbit.time_s[k] * 1e9)), "ns")
    try:
        return sentinel1_unit(time, orbit.position_m[k], orbit.velocity_m_s[k])
    except InputError as error:
        raise InputError(f"{orbit.source}: {error}") from None
