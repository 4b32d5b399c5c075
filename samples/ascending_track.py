"""The planted motion of the Delft sample's objects, and a second, ascending track of it.

``samples/make_asar_experiment.py`` simulates the descending ENVISAT stack in radar
coordinates.  A building seen from two tracks moves one way in space; each track sees
that motion along its own line of sight.  This module plants the motion and simulates
the second track.

Planted motion
--------------
Per true object of ``samples/delft`` a velocity (east, north, up) in m/yr, drawn from
``numpy.random.default_rng([seed, 7])`` in object order: buildings east U(−1.5, 1.5) and
up U(−2.5, −0.5) mm/yr (rounded to 0.1 mm/yr); the church (object 0) a fixed east
+0.8, up −0.5 mm/yr (it leans east and hardly subsides); the ground (−1) up −2.2 mm/yr, no
east (the soft Holocene soil of Delft).  North is zero everywhere: the tracks cannot
see it, and the decomposition assumes it.  Each track's line-of-sight velocity is the
dot product of the motion with its unit vector target → sensor.

Ascending track
---------------
An ENVISAT ASAR IS2 ascending track, incidence 22.8°, heading 343.8° (right-looking: the
sensor is to the west-south-west), 35-day repeats from 12 days after the first
descending epoch over the same years, 10 % of them dropped at random, from
``default_rng([seed, 8])``.  It is delivered *positioned*, as a table that ``pcassoc
position`` (or a PSI processor) writes: ``id, x, y, z`` in RD New + NAP with
``sigma_r, sigma_a, sigma_c, incidence_deg, heading_deg`` (the reader makes the
covariance from them), plus ``truth_facet``, ``truth_object``, ``truth_surface``,
``scr_db`` and ``d_YYYYMMDD``.  The PS are placed as the descending scene PS are (on
facets facing this sensor and out of its radar shadow), ids ``A001…``; SCR uniform in
12–22 dB; σ_r, σ_a from the peak precision at that SCR and the ASAR pixel, σ_c from the
cross-range model (B⊥ 450 m) at 850 km slant range; each position is the true point plus
Gaussian noise of that covariance.  Its displacement series follows the descending
model: ``d = v_los · t + a_up α (T − T̄) + N(0, σ²)``, relative to its first epoch (the
thermal dilation α is vertical, ``a_up`` the up component of the track's unit vector
target → sensor).
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

import numpy as np

#: the ascending track's geometry at the scene, degrees
ASCENDING_INCIDENCE_DEG, ASCENDING_HEADING_DEG = 22.8, 343.8
ASCENDING_REPEAT_DAYS, ASCENDING_DROPPED = 35, 0.1
ASCENDING_SLANT_RANGE_M = 850_000.0
ASCENDING_COLUMNS = ("id", "x", "y", "z", "sigma_r", "sigma_a", "sigma_c", "incidence_deg",
                     "heading_deg", "truth_facet", "truth_object", "truth_surface", "scr_db")
#: the planted motion (m/yr): of the church, of the ground, and the buildings' ranges
CHURCH_MOTION = (0.0008, 0.0, -0.0005)
GROUND_MOTION = (0.0, 0.0, -0.0022)
BUILDING_EAST_RANGE, BUILDING_UP_RANGE = (-0.0015, 0.0015), (-0.0025, -0.0005)


def to_sensor(incidence_deg: float, heading_deg: float) -> np.ndarray:
    """(3,) unit vector target → sensor (east, north, up) of a right-looking SAR: the
    sensor looks 90° clockwise of its heading, at the incidence from the vertical."""
    theta, alpha = np.radians(incidence_deg), np.radians(heading_deg)
    return np.array([-np.sin(theta) * np.cos(alpha), np.sin(theta) * np.sin(alpha),
                     np.cos(theta)])


def planted_motion(seed: int, objects: dict[int, str]) -> dict[int, tuple[float, float, float]]:
    """Object id → (east, north, up) m/yr of the objects ``{id: kind}`` and the ground
    (−1); see the module doc."""
    rng = np.random.default_rng([seed, 7])
    motion = {-1: GROUND_MOTION}
    for object_id in sorted(objects):
        east = round(float(rng.uniform(*BUILDING_EAST_RANGE)), 4)
        up = round(float(rng.uniform(*BUILDING_UP_RANGE)), 4)
        motion[object_id] = CHURCH_MOTION if objects[object_id] == "church" else (east, 0.0, up)
    return motion


def motion_rows(motion: dict[int, tuple[float, float, float]], objects: dict[int, str]
                ) -> list[dict[str, Any]]:
    """Rows of ``object_motion.csv``: object_id, kind, east/north/up m/yr."""
    return [{"object_id": k, "kind": "ground" if k < 0 else objects[k],
             "east_m_per_yr": v[0], "north_m_per_yr": v[1], "up_m_per_yr": v[2]}
            for k, v in sorted(motion.items())]


def ascending_epochs(seed: int, first: str, last: str) -> list[str]:
    """The ascending acquisitions (YYYY-MM-DD) between the descending ``first`` and
    ``last`` dates (see the module doc)."""
    rng = np.random.default_rng([seed, 8])
    start = np.datetime64(first) + np.timedelta64(12, "D")
    days = np.arange(start, np.datetime64(last), np.timedelta64(ASCENDING_REPEAT_DAYS, "D"))
    keep = rng.uniform(size=len(days)) >= ASCENDING_DROPPED
    return [str(d) for d in days[keep]]


def los_series(rows: list[dict[str, Any]], object_of: Callable[[dict[str, Any]], int],
               toward: np.ndarray, motion: dict[int, tuple[float, float, float]],
               thermal: Callable[[int], float], epochs: Sequence[str], reference: str,
               temperature_at: np.ndarray, noise_m: float, rng: np.random.Generator
               ) -> tuple[str, ...]:
    """Add the ``d_YYYYMMDD`` columns (m) to ``rows`` in place: each row's object's
    motion along ``toward``, its vertical thermal term ``thermal(object) · (T − T̄)`` seen
    along ``toward`` and noise,
    relative to the ``reference`` epoch; returns the column names."""
    epoch_days = np.array(epochs, dtype="datetime64[D]")
    years = (epoch_days - np.datetime64(reference)).astype(np.float64) / 365.25
    columns = tuple(f"d_{day.replace('-', '')}" for day in epochs)
    for row in rows:
        obj = object_of(row)
        # the thermal dilation is vertical: each track sees its up component
        d = (float(toward @ np.asarray(motion[obj])) * years
             + toward[2] * thermal(obj) * (temperature_at - temperature_at.mean())
             + rng.normal(0.0, noise_m, len(epochs)))
        d -= d[list(epochs).index(reference)]  # relative to the reference, as PSI gives it
        for column, value in zip(columns, d):
            row[column] = round(float(value), 6)
    return columns


def ascending_rows(seed: int, scene_points: Callable[[np.ndarray, np.random.Generator, str], Any],
                   pixel: tuple[float, float], wavelength_m: float, baseline_m: float,
                   baseline_sigma_m: float, reference_height_sigma_m: float,
                   scr_db_range: tuple[float, float], ground_nap: Callable[[float, float], float]
                   ) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """The ascending table's rows (without series) and its design, from the generator's
    ``scene_points(toward, rng, id_prefix)`` and the ASAR ``pixel`` (range, azimuth) m."""
    from pcassoc.sar.covariance import jacobian_from_angles
    from pcassoc.sar.cross_range import cross_range_sigma_m, phase_sigma_rad, scr_from_db
    from pcassoc.sar.peak import peak_position_sigma_px

    rng = np.random.default_rng([seed, 9])
    toward = to_sensor(ASCENDING_INCIDENCE_DEG, ASCENDING_HEADING_DEG)
    scene = scene_points(toward, rng, "A")
    n = len(scene.ids)
    scr_db = np.round(rng.uniform(*scr_db_range, n), 2)
    sigma_px = np.asarray(peak_position_sigma_px(scr_db, 128))
    height = np.array([p[2] - ground_nap(p[0], p[1]) for p in scene.rd_nap])
    sigma_c = cross_range_sigma_m(
        height / np.sin(np.radians(ASCENDING_INCIDENCE_DEG)),  # along the cross range
        np.full(n, ASCENDING_SLANT_RANGE_M), baseline_m, wavelength_m,
        phase_sigma_rad(scr_from_db(scr_db)), baseline_sigma_m, reference_height_sigma_m,
        np.full(n, ASCENDING_INCIDENCE_DEG)).total_m
    sigmas = np.column_stack([sigma_px * pixel[0], sigma_px * pixel[1], sigma_c])
    sigmas = np.round(sigmas, 4)
    jacobian = jacobian_from_angles(ASCENDING_HEADING_DEG, ASCENDING_INCIDENCE_DEG)[0]
    noise = (rng.normal(0.0, 1.0, (n, 3)) * sigmas) @ jacobian.T
    xyz = scene.rd_nap + noise
    rows = [{"id": scene.ids[k], "x": round(float(xyz[k, 0]), 4),
             "y": round(float(xyz[k, 1]), 4), "z": round(float(xyz[k, 2]), 4),
             "sigma_r": float(sigmas[k, 0]), "sigma_a": float(sigmas[k, 1]),
             "sigma_c": float(sigmas[k, 2]), "incidence_deg": ASCENDING_INCIDENCE_DEG,
             "heading_deg": ASCENDING_HEADING_DEG, "truth_facet": int(scene.facet_ids[k]),
             "truth_object": int(scene.object_ids[k]), "truth_surface": scene.surfaces[k],
             "scr_db": float(scr_db[k])} for k in range(n)]
    design = {**scene.design, "rng": "numpy.random.default_rng([seed, 9])",
              "incidence_deg": ASCENDING_INCIDENCE_DEG, "heading_deg": ASCENDING_HEADING_DEG,
              "slant_range_m": ASCENDING_SLANT_RANGE_M,
              "position_noise": "true point + J diag(sigma_r, sigma_a, sigma_c) N(0, I), "
                                "J = pcassoc.sar.covariance.jacobian_from_angles"}
    return rows, design
