"""Simulate the paper's ENVISAT ASAR experiment over the Delft sample scene.

Dheenathayalan, Small & Hanssen (2018) used 44 ASAR IMS IS2 descending images
(2003-11 … 2008-06, master 2007-02-21, incidence 24.2°, heading 196.2°), five trihedral
corner reflectors (CRs) with surveyed ETRS89 positions, and six persistent scatterers (PS)
on a church in Delft with SCR 13–19 dB.  This script builds a simulated version of it
over the sample scene of ``samples/make_delft.py`` (RD New + NAP, RD x 84 400–84 560,
y 447 350–447 510)::

    python samples/make_asar_experiment.py samples/asar_delft

writes

=============================  =========================================================
``products/asar_YYYYMMDD.toml`` 44 products in the TOML format of
                               :mod:`pcassoc.sar.products.toml_product`
``corner_reflectors.csv``      ``cr_id, lon, lat, h, frame`` (ETRS89 as ETRF2000)
``cr_peaks.csv``               ``epoch, product, cr_id, line, pixel`` (measured peaks)
``ps_master_radar.csv``        church PS in the master, format of :mod:`pcassoc.io.radar_ps`
                               plus ``truth_facet``, ``scr_db``, ``reference_height_m``
``ps_scene_radar.csv``         ~190 PS over the whole scene, same columns plus
                               ``truth_object`` (−1: ground) and ``truth_surface``
``truth.json``                 offsets, noise, delays, baselines, geometry, true values
``temperature.csv``            ``date, value``: daily mean air temperature (°C) over the
                               stack, for the deformation per object
=============================  =========================================================

Both PS tables also carry a simulated displacement series, ``d_YYYYMMDD`` per epoch
(see "Displacement series" below).

Import it (``samples/`` is on ``sys.path`` in the tests) for :func:`simulate_experiment`
and :func:`write_experiment`.  Everything is drawn from ``numpy.random.default_rng([seed,
k])`` streams, so one seed gives identical files.

Orbit
-----
Per epoch a circular Keplerian orbit (radius 7.16e6 m, GM 3.986004418e14 m³/s²) in
inertial space, turned into ECEF by the Earth's rotation (7.2921150e-5 rad/s), with state
vectors (ECEF position and velocity) every 5 s over ±80 s around the scene time.  The
master orbit is solved (inclination, node, argument of latitude) so that the scene centre
is seen right-looking at zero Doppler at the scene time with incidence 24.2° and heading
196.2°, both *at the target* as :func:`pcassoc.sar.covariance.look_angles` measures them.
That needs an inclination of ≈ 100.7°: with ENVISAT's real 98.55° the along-track
direction at the target points to ≈ 192.6° (meridian convergence over the ≈ 330 km
between nadir and target, plus Earth rotation), and 196.2° is then the heading at nadir.
Pass ``inclination_deg=98.55`` to get that variant (then only the incidence is solved
for).  Each other epoch's orbit is the master's shifted by a perpendicular baseline drawn
uniformly within ±600 m (a radial change of the orbit radius plus a tilt of the orbit plane
about the velocity), still an exact Keplerian orbit: no orbit error.

Measured peaks: the forward model of ``radar_to_ecef``
-------------------------------------------------------
For every CR and epoch (product P, epoch = ``P.first_line_time``, as ``radar_to_ecef``
uses it):

1. surveyed ETRF2000 (lon, lat, h) → ECEF → ITRF2014 at the epoch
   (:func:`pcassoc.sar.calibration.surveyed_to_orbit_frame`), which also gives the CR's
   ellipsoidal height in that frame (≈ 7 mm above the ETRF2000 one): the reference height
   of the forward model, as ``estimate_calibration`` passes it to ``radar_to_ecef``;
2. plus the solid-earth tide displacement *as the radar sees it*
   (``solid_earth_tide_enu_m``, ENU → ECEF with ``enu_rotation``): the full tide for
   "full"-mode epochs (before 2003-12-12); for "deviation"-mode epochs the annotated
   timing already holds the mean tide over the 44-epoch stack
   (``mean_solid_earth_tide_enu_m`` at the CR, ≈ (+0.8, −2.8, −3.3) cm east/north/up), so
   the radar sees ``tide − mean``;
3. ``geo2rdr`` → zero-Doppler time t_zd and range r_geo;
4. the inverse of each step of ``radar_to_ecef``, in reverse order:

   - calibration: r₁ = r_geo − r_cal, t₁ = t_zd − a_cal / v_ground, with v_ground and all
     other angles taken, as in ``radar_to_ecef``, at the *first position* (the point at
     cross range 0 on the reference height seen at (t₁, r₁)); a fixed-point iteration
     makes that exact;
   - the solid-earth tide is not inverted: step 2 put it into (t_zd, r_geo) physically,
     and ``radar_to_ecef`` removes it to first order (d · r̂, d · â / v_ground, with
     d = tide − mean tide in "deviation" mode when it is given the stack's epochs, as
     ``estimate_calibration`` does).  What remains: < 0.01 mm in range, and in azimuth
     −0.65 % of the tide's along-track shift (≤ 0.5 mm here), because the footprint speed
     |V| |X| / |S| that converts it to time is not exactly the zero-Doppler rate
     (|V|² − (X − S) · A) / |V| of geo2rdr;
   - path delay: r₁ += the epoch's tropospheric delay *deviation* (a zenith wet-delay
     variation, σ 2 cm, mapped by 1 / cos θ at the first position).  ``radar_to_ecef``
     removes it only when told (``Corrections.zenith_delay_deviation_m``, e.g. the
     ``zenith_delay_deviation_m`` of each epoch in ``truth.json``); by default it stays in
     the recovered ranges as epoch-to-epoch range scatter, as on real data without GNSS
     or weather-model delays.  For epochs before 2003-12-12 ("full" mode) the full
     Saastamoinen (standard atmosphere) + ionosphere (TEC 10 TECU) delay is added too,
     computed with the same functions and at the same first position as
     ``radar_to_ecef`` does, so it is removed exactly;
   - bistatic: t_annotated = t₁ + r₁ / c;
   - LO drift: pixel = range_to_pixel(r₁ / (1 + δ)), line = (t_annotated − t₀) /
     (Δt (1 + δ));

5. Gaussian peak noise, σ = 0.02 pixel in line and pixel.

So ``radar_to_ecef(P, line, pixel, 0, h_CR,ITRF, Corrections(tide_mean_epochs=stack))``
with all corrections recovers the tide-free ITRF position up to the noise and the delay
deviation, and with ``calibration=False`` the recovered (t, r) differ from geo2rdr of that
position by (−a_cal / v_ground, −r_cal) (+ the deviation in range).  ``truth.json``
records every noise draw and deviation.  Without the stack's epochs ``radar_to_ecef``
takes the mean tide over a synthetic same-pass stack (``same_pass_epochs``), 1–3 mm from
the 44-epoch mean here.

PS on the church
----------------
Six points on church facets of ``samples/delft/truth.json`` (RD New + NAP → ETRS89
EPSG:4937 with pyproj and the NSGI grids), SCR drawn in 13–19 dB, positioned in the
master only by the same forward model (tide as the radar sees it: ``tide − stack mean``,
the master being in "deviation" mode), with cross range relative to the ground height at
the church: NAP → ETRS89 ellipsoidal → ITRF2014 at the master epoch, the frame
``radar_to_ecef`` takes it in (the ``reference_height_m`` column; truth.json also gives
the ETRS89 value).  Line and pixel get noise of σ = ``peak_position_sigma_px`` (SCR).  The
cross range is what PSI measures for the peak where it is found: the true point's
look-angle offset from the reference surface seen at the *noisy* (corrected) t, r
(``cross_range_at_measured_peak_m`` in truth.json; the reference phase is removed at the
peak's pixel), plus noise of σ_c from ``cross_range_sigma_m`` (B⊥ 450 m, σ_ε⊥ 0.15 m,
σ_H,R 0.05 m).  So peak noise moves the positioned point along the line of sight and
the orbit, and the covariance ``pcassoc position`` computes
(:func:`pcassoc.sar.covariance.jacobian_from_geocoding`) is the one of the simulated
errors: their squared Mahalanobis distances equal the sums of the squared normalised
noise draws.

PS over the scene
-----------------
``ps_scene_radar.csv``: ≈ 190 PS in the master on every kind of surface of the sample
scene, for the demo pipeline (``pcassoc position``, then linking to LiDAR facets and
scoring the share linked to the right object).  Drawn from their own stream
``default_rng([seed, 5])`` (so the other files do not depend on them):

- only where the radar can see: the facet faces the sensor (normal · unit vector to the
  sensor > 0.05; the sensor is to the east-south-east, azimuth ≈ 107° in RD axes, 65.8°
  above the horizon, computed from the master orbit: heading 196.2° right-looking looks
  towards 286°) and no building of the scene stands on the ray from the point towards the
  sensor (radar shadow);
- ≈ 60 on roofs, ≈ 75 on facades, 45 on the ground; per facet in proportion to the area
  the radar sees (area · cos local incidence), at least 2 on every visible facade and 1
  on every visible roof, so the six visible facades that have *no LiDAR point*
  (facets 2, 16, 22, 41, 46, 49; docs/limitations.md) carry PS too; 0.3 m from the
  facet edges;
- SCR uniform in 12–22 dB, sigmas and noise as for the church PS, the same reference
  point; ids ``S001…`` in random order (the id says nothing about the surface);
- ``truth.json`` ``scene_ps``: per PS its object, facet, surface, true RD + NAP,
  ETRS89 and ITRF positions and noise draws; ``scene_ps_design``: the rules and counts.

Displacement series
-------------------
From their own stream ``default_rng([seed, 6])`` (the other files do not depend on it),
a De Bilt-like daily temperature ``T = 10.4 + 7.6 cos(2π (doy − 201) / 365.25) + N(0,
2²)`` °C, and for every PS a line-of-sight displacement (m, positive towards the sensor)
at each epoch, relative to the master::

    d = a · v_obj t + a_up α (T(epoch) − T̄) + N(0, σ²)

with a the unit vector target → sensor (a_up its up component), v_obj the planted motion
(east, north, up) of the PS's true object (:mod:`ascending_track`) and α the vertical
thermal dilation by the kind of that object (:data:`DEFORMATION_BY_KIND`): the
church expands with the temperature (thermal dilation of a tall masonry structure, α =
0.25 mm/°C, ≈ 1.9 mm annual amplitude, peak around 20 July) and hardly subsides; houses
and the block less; the ground subsides (−2.2 mm/yr, the soft Holocene soil of Delft)
without a seasonal term.  σ = 1 mm (atmospheric residuals).  The paper's finding, that
the church moves with the seasons and the ground less, is then what ``objects.csv``
shows.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # its sibling generators
import ascending_track  # noqa: E402
import make_delft  # noqa: E402
import radar_shadow  # noqa: E402

#: Seed of the committed sample: the master date.
DEFAULT_SEED = 20070221

# --- constants of the simulation ------------------------------------------------------
GM_M3_S2 = 3.986004418e14
EARTH_ROTATION_RAD_S = 7.2921150e-5
ORBIT_RADIUS_M = 7.16e6
INCIDENCE_DEG = 24.2
HEADING_DEG = 196.2
SENSOR = "ENVISAT-ASAR"
LINE_INTERVAL_S = 6.05174631e-4
RANGE_SAMPLING_RATE_HZ = 19.20768e6
WAVELENGTH_M = 0.056236
SCENE_LINE = 15000
SCENE_PIXEL = 2500
N_LINES = 30000
N_PIXELS = 5000
STATE_VECTOR_STEP_S = 5.0
STATE_VECTOR_HALF_SPAN_S = 80.0
#: Time of day (UTC) of the scene centre: a morning descending pass.
SCENE_TIME_OF_DAY = "10:00:40"
MASTER_DATE = "2007-02-21"
REPEAT_DAYS = 35
FIRST_DATE, LAST_DATE = "2003-11-01", "2008-06-30"
N_EPOCHS = 44
MAX_BASELINE_M = 600.0
CR_PEAK_NOISE_PX = 0.02
ZENITH_DELAY_DEVIATION_SIGMA_M = 0.02
ZENITH_DELAY_DEVIATION_MAX_M = 0.06
TEC_TECU = 10.0
PS_SCR_DB_RANGE = (13.0, 19.0)
#: Scene PS: SCR range (dB) and how many on roofs, facades and the ground.
SCENE_PS_SCR_DB_RANGE = (12.0, 22.0)
SCENE_PS_COUNTS = {"roof": 60, "facade": 75, "ground": 45}
#: PS keep this distance (m) from the edges of their facet.
SCENE_PS_EDGE_MARGIN_M = 0.3
#: Columns of the PS tables (``ps_scene_radar.csv`` adds ``truth_object``, ``truth_surface``).
PS_COLUMNS = ("id", "line", "pixel", "cross_range_m", "sigma_r_m", "sigma_a_m", "sigma_c_m",
              "truth_facet", "scr_db", "reference_height_m")
PS_BASELINE_M = 450.0
PS_BASELINE_SIGMA_M = 0.15
PS_REFERENCE_HEIGHT_SIGMA_M = 0.05
#: Scene centre, RD New + NAP (x, y, NAP height of the ground there).
SCENE_CENTRE_RD = (84480.0, 447430.0, 0.55)
#: Church centre (RD x, y) where the reference (ground) height is taken.
CHURCH_CENTRE_RD = (84462.5, 447449.0)

#: The corner reflectors: id, RD x, y (m), NAP height of the phase centre (m); 0.6–2.3 km
#: from the scene centre, on both sides in range and azimuth.
CORNER_REFLECTORS_RD = (
    ("CR1", 83620.0, 446910.0, 0.81),
    ("CR2", 85310.0, 447020.0, 0.64),
    ("CR3", 84150.0, 448290.0, 1.12),
    ("CR4", 85060.0, 448120.0, 0.93),
    ("CR5", 84930.0, 446380.0, 0.72),
)

#: The PS: id, facet id in samples/delft/truth.json, and the point (RD x, y; NAP z, or
#: None for a roof point, whose z follows from the facet's plane).
CHURCH_PS = (
    ("PS1", 13, (84442.1667, 447449.0, None)),   # tower roof, east face
    ("PS2", 9, (84444.0, 447449.0, 32.0)),       # tower east facade, above the nave roof
    ("PS3", 2, (84485.0, 447449.0, 12.0)),       # nave east gable wall
    ("PS4", 6, (84470.0, 447444.5, None)),       # nave roof, south side
    ("PS5", 1, (84462.0, 447440.0, 8.0)),        # nave south facade
    ("PS6", 7, (84465.0, 447453.5, None)),       # nave roof, north side
)

_DELFT_TRUTH = Path(__file__).resolve().parent / "delft" / "truth.json"

#: Simulated vertical thermal dilation α (m/°C) per kind of true object (the motion per
#: object is planted by ascending_track.planted_motion).  The church is object 0 of
#: samples/delft.
DEFORMATION_BY_KIND = {
    "church": {"thermal_m_per_degc": 0.00025},
    "building": {"thermal_m_per_degc": 0.00008},
    "ground": {"thermal_m_per_degc": 0.0},
}
DEFORMATION_NOISE_M = 0.001
#: The daily temperature model (°C): mean, annual amplitude, day of year of the maximum,
#: daily noise.
TEMPERATURE_MEAN_DEGC, TEMPERATURE_AMPLITUDE_DEGC = 10.4, 7.6
TEMPERATURE_PEAK_DAY, TEMPERATURE_NOISE_DEGC = 201.0, 2.0


@dataclass
class Experiment:
    """A simulated experiment: file contents plus the objects they describe.

    Attributes
    ----------
    seed : int
    products : dict of str to str
        TOML text of each product, keyed by its relative path ``products/asar_….toml``.
    sar_products : list of SarProduct
        The products as :func:`read_toml_product` reads those texts (epoch order).
    epochs : list of str
        Dates (YYYY-MM-DD), epoch order.
    reflectors : dict of str to (lon, lat, h)
        Surveyed CR positions, ETRF2000, degrees and ellipsoidal metres.
    cr_peaks : list of dict
        Rows of ``cr_peaks.csv`` (epoch, product, cr_id, line, pixel).
    ps_rows : list of dict
        Rows of ``ps_master_radar.csv``.
    scene_ps_rows : list of dict
        Rows of ``ps_scene_radar.csv``.
    truth : dict
        Content of ``truth.json``.
    """

    seed: int
    products: dict[str, str]
    sar_products: list[Any]
    epochs: list[str]
    reflectors: dict[str, tuple[float, float, float]]
    cr_peaks: list[dict[str, Any]]
    ps_rows: list[dict[str, Any]]
    scene_ps_rows: list[dict[str, Any]] = field(default_factory=list)
    #: ``date, value`` rows of temperature.csv
    temperature_rows: list[dict[str, Any]] = field(default_factory=list)
    #: the ``d_YYYYMMDD`` columns of both PS tables, in epoch order
    series_columns: tuple[str, ...] = ()
    #: rows of ps_ascending.csv and its ``d_YYYYMMDD`` columns (:mod:`ascending_track`)
    ascending_rows: list[dict[str, Any]] = field(default_factory=list)
    ascending_columns: tuple[str, ...] = ()
    #: rows of object_motion.csv: the planted velocity of every true object
    motion_rows: list[dict[str, Any]] = field(default_factory=list)
    truth: dict[str, Any] = field(default_factory=dict)


# --------------------------------------------------------------------------- orbit


@dataclass(frozen=True)
class CircularOrbit:
    """A circular Keplerian orbit; time in seconds from the scene time t_c, at which the
    inertial frame coincides with ECEF (the node longitude is the ECEF one at t_c)."""

    radius_m: float
    inclination_rad: float
    node_rad: float
    latitude_argument_rad: float  # at t = 0

    @property
    def mean_motion(self) -> float:
        return math.sqrt(GM_M3_S2 / self.radius_m**3)

    def plane(self) -> tuple[np.ndarray, np.ndarray]:
        i, node = self.inclination_rad, self.node_rad
        p = np.array([math.cos(node), math.sin(node), 0.0])
        q = np.array([-math.cos(i) * math.sin(node), math.cos(i) * math.cos(node), math.sin(i)])
        return p, q

    def inertial(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        p, q = self.plane()
        n = self.mean_motion
        u = self.latitude_argument_rad + n * t
        position = self.radius_m * (np.cos(u)[:, None] * p + np.sin(u)[:, None] * q)
        velocity = self.radius_m * n * (-np.sin(u)[:, None] * p + np.cos(u)[:, None] * q)
        return position, velocity

    def ecef(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """ECEF position and velocity (N, 3) at times t (s from t_c)."""
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        position, velocity = self.inertial(t)
        omega = np.array([0.0, 0.0, EARTH_ROTATION_RAD_S])
        relative = velocity - np.cross(omega, position)
        theta = EARTH_ROTATION_RAD_S * t
        c, s = np.cos(theta), np.sin(theta)

        def rotate(v: np.ndarray) -> np.ndarray:  # Rz(-theta): inertial -> ECEF
            return np.column_stack([c * v[:, 0] + s * v[:, 1], -s * v[:, 0] + c * v[:, 1],
                                    v[:, 2]])

        return rotate(position), rotate(relative)

    def with_baseline(self, radial_m: float, cross_track_m: float) -> CircularOrbit:
        """The orbit with its radius changed by ``radial_m`` and its plane tilted about the
        velocity at t = 0 so the satellite moves ``cross_track_m`` along the orbit normal."""
        p, q = self.plane()
        u0 = self.latitude_argument_rad
        s_hat = math.cos(u0) * p + math.sin(u0) * q
        v_hat = -math.sin(u0) * p + math.cos(u0) * q
        angle = -cross_track_m / self.radius_m  # v × s = −normal
        rot = _rotation_matrix(v_hat, angle)
        p2, q2 = rot @ p, rot @ q
        normal = np.cross(p2, q2)
        inclination = math.acos(max(-1.0, min(1.0, normal[2])))
        node = math.atan2(normal[0], -normal[1])
        p_node = np.array([math.cos(node), math.sin(node), 0.0])
        s2 = rot @ s_hat
        u2 = math.atan2(float(s2 @ np.cross(normal, p_node)), float(s2 @ p_node))
        return CircularOrbit(self.radius_m + radial_m, inclination, node, u2)


def _rotation_matrix(axis: np.ndarray, angle: float) -> np.ndarray:
    a = axis / np.linalg.norm(axis)
    k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


def _angles_at(target: np.ndarray, lon: float, lat: float, position: np.ndarray,
               velocity: np.ndarray) -> tuple[float, float, float, float]:
    """Heading, incidence (deg; as covariance.look_angles defines them), along-track
    distance to zero Doppler (m) and the right/left sign of a target seen from a state."""
    from pcassoc.geodesy.enu import enu_rotation

    los = target - position
    los = los / np.linalg.norm(los)
    along = velocity - (velocity @ los) * los
    along = along / np.linalg.norm(along)
    rotation = enu_rotation(lon, lat)[0]
    a, line = rotation @ along, rotation @ los
    heading = math.degrees(math.atan2(a[0], a[1])) % 360.0
    incidence = math.degrees(math.acos(max(-1.0, min(1.0, -line[2]))))
    doppler_m = float((target - position) @ velocity / np.linalg.norm(velocity))
    side = float(np.sign(np.cross(velocity, position) @ (target - position)))  # +1: right
    return heading, incidence, doppler_m, side


def design_master_orbit(target_ecef: np.ndarray, lon: float, lat: float,
                        inclination_deg: float | None = None) -> CircularOrbit:
    """The circular orbit that sees the target at t = 0, zero Doppler, right-looking,
    with incidence 24.2° and (when the inclination is free) heading 196.2° at the target."""
    from scipy.optimize import fsolve

    def orbit_of(params: np.ndarray) -> CircularOrbit:
        if inclination_deg is None:
            inc, node, u0 = np.radians(params)
        else:
            inc = math.radians(inclination_deg)
            node, u0 = np.radians(params)
        return CircularOrbit(ORBIT_RADIUS_M, float(inc), float(node), float(u0))

    def residual(params: np.ndarray) -> list[float]:
        position, velocity = orbit_of(params).ecef(0.0)
        heading, incidence, doppler_m, _ = _angles_at(target_ecef, lon, lat, position[0],
                                                      velocity[0])
        out = [incidence - INCIDENCE_DEG, doppler_m / 1000.0]
        if inclination_deg is None:
            out.insert(0, heading - HEADING_DEG)
        return out

    # start: the satellite ≈ 330 km east-south-east of the target on a descending pass
    start = [100.7, 175.2, 127.8] if inclination_deg is None else [178.1, 128.1]
    solution, info, status, message = fsolve(residual, start, xtol=1e-13, full_output=True)
    if status != 1 or max(abs(np.asarray(residual(solution)))) > 1e-9:
        raise RuntimeError(f"orbit design did not converge: {message}")
    orbit = orbit_of(solution)
    position, velocity = orbit.ecef(0.0)
    if _angles_at(target_ecef, lon, lat, position[0], velocity[0])[3] <= 0:
        raise RuntimeError("orbit design: the target is not on the right")
    if velocity[0][2] >= 0:
        raise RuntimeError("orbit design: not a descending pass")
    return orbit


# --------------------------------------------------------------------------- helpers


def _rd_to_etrs89(x: np.ndarray, y: np.ndarray, z: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """RD New + NAP (EPSG:7415) → ETRS89 geographic 3D (EPSG:4937), RDNAPTRANS grids."""
    import pyproj

    from pcassoc.geodesy.crs import transformer  # puts the NSGI grids on PROJ's path first

    t = transformer(pyproj.CRS.from_epsg(7415), pyproj.CRS.from_epsg(4937))
    lon, lat, h = t.transform(np.asarray(x, float), np.asarray(y, float), np.asarray(z, float))
    return np.atleast_1d(lon), np.atleast_1d(lat), np.atleast_1d(h)


def _epoch_dates(rng: np.random.Generator) -> list[np.datetime64]:
    master = np.datetime64(MASTER_DATE, "D")
    first, last = np.datetime64(FIRST_DATE, "D"), np.datetime64(LAST_DATE, "D")
    k_min = -int((master - first).astype(int) // REPEAT_DAYS)
    k_max = int((last - master).astype(int) // REPEAT_DAYS)
    slots = np.arange(k_min, k_max + 1)
    keep_always = {int(slots[0]), int(slots[1]), 0, int(slots[-1])}
    optional = np.array([k for k in slots if int(k) not in keep_always])
    n_drop = len(slots) - N_EPOCHS
    dropped = set(rng.choice(optional, size=n_drop, replace=False).tolist()) if n_drop else set()
    return [master + np.timedelta64(int(k) * REPEAT_DAYS, "D") for k in slots
            if int(k) not in dropped]


def _iso(t: np.datetime64) -> str:
    return str(np.datetime_as_string(np.datetime64(t, "ns"), unit="ns"))


def _product_toml(first_line_time: np.datetime64, near_range_time_s: float, heading_deg: float,
                  times: np.ndarray, positions: np.ndarray, velocities: np.ndarray,
                  date: str, baseline_m: float) -> str:
    out = io.StringIO()
    out.write(f"# Simulated ENVISAT ASAR IMS IS2 descending over Delft, {date}\n")
    out.write(f"# (samples/make_asar_experiment.py; perpendicular baseline {baseline_m:+.1f} m "
              "to the master)\n")
    out.write(f'sensor = "{SENSOR}"\n')
    out.write(f'first_line_time = "{_iso(first_line_time)}"\n')
    out.write(f"line_interval_s = {LINE_INTERVAL_S!r}\n")
    out.write(f"near_range_time_s = {near_range_time_s!r}\n")
    out.write(f"range_sampling_rate_hz = {RANGE_SAMPLING_RATE_HZ!r}\n")
    out.write(f"wavelength_m = {WAVELENGTH_M!r}\n")
    out.write('look_side = "right"\n')
    out.write(f"heading_deg = {heading_deg:.3f}\n")
    out.write(f"n_lines = {N_LINES}\n")
    out.write(f"n_pixels = {N_PIXELS}\n")
    for t, p, v in zip(times, positions, velocities, strict=True):
        out.write("\n[[state_vectors]]\n")
        out.write(f'time = "{_iso(t)}"\n')
        out.write(f"position_m = [{p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}]\n")
        out.write(f"velocity_m_s = [{v[0]:.7f}, {v[1]:.7f}, {v[2]:.7f}]\n")
    return out.getvalue()


def _read_products(texts: dict[str, str]) -> list[Any]:
    """The products exactly as ``read_toml_product`` reads the texts."""
    from pcassoc.sar.products.toml_product import read_toml_product

    products = []
    with tempfile.TemporaryDirectory() as folder:
        for name, text in texts.items():
            path = Path(folder) / Path(name).name
            path.write_text(text)
            products.append(read_toml_product(path))
    return products


def _ground_speed(product: Any, t: np.ndarray, xyz: np.ndarray) -> np.ndarray:
    from pcassoc.sar.positioning import ground_speed_m_s

    return ground_speed_m_s(product, t, xyz)


def surveyed_to_itrf(product: Any, lon: np.ndarray, lat: np.ndarray, h: np.ndarray,
                     frame: str = "ETRF2000") -> np.ndarray:
    """ECEF (ITRF2014 at the product's epoch) of surveyed plate-fixed coordinates."""
    return surveyed_heights_itrf(product, lon, lat, h, frame)[0]


def surveyed_heights_itrf(product: Any, lon: np.ndarray, lat: np.ndarray, h: np.ndarray,
                          frame: str = "ETRF2000") -> tuple[np.ndarray, np.ndarray]:
    """ECEF and ellipsoidal heights in ITRF2014 at the product's epoch (the orbit frame)."""
    from pcassoc.sar.calibration import surveyed_to_orbit_frame

    return surveyed_to_orbit_frame(lon, lat, h, product.first_line_time, frame)


def tide_ecef(product: Any, xyz: np.ndarray, stack_epochs: Sequence[np.datetime64]
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The solid-earth tide of points at the product's epoch *as the radar sees it*.

    Returns the displacement in ECEF that goes into the radar coordinates, and the full
    and the stack-mean displacement (ENU, m).  In "full" mode (before 2003-12-12) the
    radar sees the whole tide; in "deviation" mode the annotated timing already holds the
    mean tide over the stack (``stack_epochs``), so it sees ``tide − mean``.
    """
    from pcassoc.geodesy.ecef import ecef_to_geodetic
    from pcassoc.geodesy.enu import enu_rotation
    from pcassoc.sar.corrections import mean_solid_earth_tide_enu_m, solid_earth_tide_enu_m
    from pcassoc.sar.sensors import sensor_profile

    lon, lat, _ = ecef_to_geodetic(xyz)
    enu = solid_earth_tide_enu_m(lon, lat, product.first_line_time)
    mean = mean_solid_earth_tide_enu_m(lon, lat, list(stack_epochs))
    seen = enu
    if sensor_profile(product.sensor).correction_mode(product.first_line_time) == "deviation":
        seen = enu - mean
    return np.einsum("nji,nj->ni", enu_rotation(lon, lat), seen), enu, mean


@dataclass(frozen=True)
class ForwardPeak:
    """Noise-free annotated peak of targets and the pieces of its forward model."""

    line: np.ndarray
    pixel: np.ndarray
    zero_doppler_s: np.ndarray
    geometric_range_m: np.ndarray
    ground_speed_m_s: np.ndarray
    incidence_deg: np.ndarray
    model_delay_m: np.ndarray       # full mode: what radar_to_ecef removes
    delay_deviation_m: np.ndarray   # slant, never removed


def forward_peaks(product: Any, xyz_actual: np.ndarray, cross_range_m: np.ndarray,
                  reference_height_m: np.ndarray, zenith_deviation_m: float,
                  tec_tecu: float = TEC_TECU) -> ForwardPeak:
    """Annotated (line, pixel) of targets at ECEF ``xyz_actual`` (where they are at the
    epoch, tide included): the exact inverse of ``radar_to_ecef``'s chain with all
    corrections on (see the module doc)."""
    from pcassoc.constants import SPEED_OF_LIGHT_M_S
    from pcassoc.geodesy.ecef import ecef_to_geodetic
    from pcassoc.sar.corrections import (
        bistatic_azimuth_shift_s,
        ionospheric_slant_delay_m,
        lo_drift_scale,
        tropospheric_slant_delay_m,
    )
    from pcassoc.sar.covariance import look_angles
    from pcassoc.sar.cross_range_geocoding import geocode_with_cross_range
    from pcassoc.sar.geocoding import geo2rdr
    from pcassoc.sar.sensors import sensor_profile

    profile = sensor_profile(product.sensor)
    orbit = product.orbit
    epoch = product.first_line_time
    t_zd, r_geo = geo2rdr(orbit, xyz_actual)
    n = len(t_zd)
    cross = np.broadcast_to(np.asarray(cross_range_m, float), (n,)).copy()
    reference = np.broadcast_to(np.asarray(reference_height_m, float), (n,)).copy()
    full = profile.correction_mode(epoch) == "full"
    frequency = SPEED_OF_LIGHT_M_S / product.wavelength_m
    t1, r1 = t_zd.copy(), r_geo.copy()
    for _ in range(20):
        xyz1 = geocode_with_cross_range(orbit, t1, r1, cross, reference, product.look_side)
        speed = _ground_speed(product, t1, xyz1)
        _, lat, height = ecef_to_geodetic(xyz1)
        _, incidence = look_angles(orbit, t1, xyz1)
        deviation = zenith_deviation_m / np.cos(np.radians(incidence))
        model = np.zeros(n)
        if full:
            model = (tropospheric_slant_delay_m(incidence, lat, height)
                     + ionospheric_slant_delay_m(incidence, frequency, tec_tecu))
        r_new = r_geo - profile.range_calibration_m + model + deviation
        t_new = t_zd - profile.azimuth_calibration_m / speed
        change = max(np.abs(r_new - r1).max(), np.abs(t_new - t1).max() * 7e3)
        t1, r1 = t_new, r_new
        if change < 1e-9:
            break
    else:  # pragma: no cover - converges in 3-4 steps
        raise RuntimeError("forward model: the fixed point did not converge")
    scale = float(lo_drift_scale(epoch)) if profile.lo_drift else 1.0
    t_annotated = t1 + (bistatic_azimuth_shift_s(r1) if profile.bistatic_azimuth else 0.0)
    t0 = float(orbit.seconds(epoch))
    line = (t_annotated - t0) / (product.line_interval_s * scale)
    pixel = product.range_to_pixel(r1 / scale)
    return ForwardPeak(line, pixel, t_zd, r_geo, speed, incidence, model, deviation)


def cross_range_of(product: Any, xyz: np.ndarray, reference_height_m: float,
                   seen_at: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Cross range (m, positive up) of points relative to the reference height.

    By default at their own zero-Doppler (t, r), so that ``geocode_with_cross_range`` there
    returns them.  With ``seen_at = (t, r)`` (s after the orbit's reference time, m) it is
    the look-angle offset, × r, of the points from the reference surface seen at that
    (t, r), in its zero-Doppler plane: what PSI measures for a peak found at (t, r), since
    the reference phase is removed at the pixel where the peak is (cross_range_geocoding).
    """
    from pcassoc.sar.geocoding import geo2rdr, rdr2geo

    orbit = product.orbit
    t, r = geo2rdr(orbit, xyz) if seen_at is None else seen_at
    at_reference = rdr2geo(orbit, t, r, reference_height_m, product.look_side)
    position, velocity = orbit.interpolate(t)
    axis = velocity / np.linalg.norm(velocity, axis=1)[:, None]
    los_ref, los = at_reference - position, xyz - position
    los_ref -= np.einsum("ij,ij->i", los_ref, axis)[:, None] * axis  # zero-Doppler plane
    los -= np.einsum("ij,ij->i", los, axis)[:, None] * axis
    angle = np.arctan2(np.einsum("ij,ij->i", axis, np.cross(los_ref, los)),
                       np.einsum("ij,ij->i", los_ref, los))
    up = at_reference / np.linalg.norm(at_reference, axis=1)[:, None]
    lift = np.sign(np.einsum("ij,ij->i", np.cross(axis, los_ref), up))
    return lift * angle * r


# --------------------------------------------------------------------------- simulation


def _church_points() -> tuple[list[str], list[int], np.ndarray]:
    truth = json.loads(_DELFT_TRUTH.read_text())
    facets = {f["facet_id"]: f for f in truth["facets"]}
    ids, facet_ids, points = [], [], []
    for ps_id, facet_id, (x, y, z) in CHURCH_PS:
        facet = facets[facet_id]
        if facet["object_id"] != 0:
            raise RuntimeError(f"{ps_id}: facet {facet_id} is not on the church")
        normal = np.asarray(facet["normal"], float)
        if z is None:
            z = -(normal[0] * x + normal[1] * y + facet["offset_m"]) / normal[2]
        point = np.array([x, y, z])
        if abs(normal @ point + facet["offset_m"]) > 1e-3:
            raise RuntimeError(f"{ps_id}: point is not on facet {facet_id}")
        ids.append(ps_id)
        facet_ids.append(facet_id)
        points.append(point)
    return ids, facet_ids, np.array(points)


def _master_ps(master: Any, ids: Sequence[str], facet_ids: Sequence[int], rd_nap: np.ndarray,
               rng: np.random.Generator, scr_db_range: tuple[float, float],
               reference_height_m: float, zenith_deviation_m: float,
               stack_epochs: Sequence[np.datetime64]
               ) -> tuple[list[dict[str, Any]], list[dict[str, Any]], float]:
    """Radar-table rows and truth records of PS at RD New + NAP points, in the master.

    The same forward model as the CRs (tide as the radar sees it, delay deviation), with
    cross range relative to ``reference_height_m`` (orbit frame); SCR drawn uniformly in
    ``scr_db_range``, then Gaussian noise of σ = ``peak_position_sigma_px(SCR)`` in line
    and pixel and σ_c in cross range, in that order from ``rng``.  The cross range is the
    one seen from the *noisy* peak (:func:`cross_range_of` with ``seen_at``) plus its
    noise.  Returns the rows, the records and the mean ground speed of the footprint (m/s).
    """
    from pcassoc.constants import SPEED_OF_LIGHT_M_S
    from pcassoc.sar.covariance import look_angles
    from pcassoc.sar.cross_range import cross_range_sigma_m, phase_sigma_rad, scr_from_db
    from pcassoc.sar.peak import peak_position_sigma_px
    from pcassoc.sar.positioning import Corrections, radar_to_ecef

    n = len(ids)
    lon, lat, h = _rd_to_etrs89(rd_nap[:, 0], rd_nap[:, 1], rd_nap[:, 2])
    itrf = surveyed_to_itrf(master, lon, lat, h)
    tide, _, _ = tide_ecef(master, itrf, stack_epochs)
    cross_true = cross_range_of(master, itrf, reference_height_m)
    fwd = forward_peaks(master, itrf + tide, cross_true, reference_height_m,
                        zenith_deviation_m)
    scr_db = np.round(rng.uniform(*scr_db_range, n), 2)
    sigma_px = np.asarray(peak_position_sigma_px(scr_db, 128))
    range_spacing = SPEED_OF_LIGHT_M_S / (2.0 * RANGE_SAMPLING_RATE_HZ)
    sigma_r = sigma_px * range_spacing
    sigma_a = sigma_px * fwd.ground_speed_m_s * LINE_INTERVAL_S
    _, incidence = look_angles(master.orbit, fwd.zero_doppler_s, itrf + tide)
    sigma_c = cross_range_sigma_m(cross_true, fwd.geometric_range_m, PS_BASELINE_M,
                                  WAVELENGTH_M, phase_sigma_rad(scr_from_db(scr_db)),
                                  PS_BASELINE_SIGMA_M, PS_REFERENCE_HEIGHT_SIGMA_M,
                                  incidence).total_m
    noise = rng.normal(0.0, 1.0, (n, 3)) * np.column_stack([sigma_px, sigma_px, sigma_c])
    line = np.round(fwd.line + noise[:, 0], 6)
    pixel = np.round(fwd.pixel + noise[:, 1], 6)
    # the cross range PSI measures for the peak where it is found: relative to the
    # reference surface at the noisy pixel (corrected as pcassoc position corrects it),
    # plus its own noise; so peak noise moves the point along the line of sight and the
    # orbit only, as the covariance of pcassoc.sar.covariance has it
    seen = radar_to_ecef(master, line, pixel, cross_true + noise[:, 2], reference_height_m,
                         Corrections(tide_mean_epochs=tuple(stack_epochs)))
    cross_seen = cross_range_of(master, itrf, reference_height_m,
                                (seen.azimuth_time_s, seen.slant_range_m))
    rows, records = [], []
    for k, ps_id in enumerate(ids):
        rows.append({
            "id": ps_id,
            "line": float(line[k]),
            "pixel": float(pixel[k]),
            "cross_range_m": round(float(cross_seen[k] + noise[k, 2]), 4),
            "sigma_r_m": round(float(sigma_r[k]), 4),
            "sigma_a_m": round(float(sigma_a[k]), 4),
            "sigma_c_m": round(float(sigma_c[k]), 4),
            "truth_facet": int(facet_ids[k]),
            "scr_db": float(scr_db[k]),
            "reference_height_m": reference_height_m,
        })
        records.append({
            "id": ps_id, "facet_id": int(facet_ids[k]),
            "rd_nap_xyz_m": [round(float(v), 4) for v in rd_nap[k]],
            "etrs89_lon_lat_h": [float(lon[k]), float(lat[k]), float(h[k])],
            "itrf2014_xyz_m": [round(float(v), 4) for v in itrf[k]],
            "line_noise_free": round(float(fwd.line[k]), 6),
            "pixel_noise_free": round(float(fwd.pixel[k]), 6),
            "cross_range_true_m": round(float(cross_true[k]), 4),
            "cross_range_at_measured_peak_m": round(float(cross_seen[k]), 4),
            "noise_line_px": round(float(noise[k, 0]), 6),
            "noise_pixel_px": round(float(noise[k, 1]), 6),
            "noise_cross_range_m": round(float(noise[k, 2]), 4),
            "sigma_px": round(float(sigma_px[k]), 5),
            "incidence_deg": round(float(incidence[k]), 4),
        })
    return rows, records, float(np.mean(fwd.ground_speed_m_s))


@dataclass(frozen=True)
class ScenePoints:
    """Scene PS locations (RD New + NAP) with the truth they sit on."""

    ids: list[str]
    facet_ids: list[int]
    object_ids: list[int]
    surfaces: list[str]
    rd_nap: np.ndarray
    design: dict[str, Any]


def toward_sensor_rd(master: Any) -> np.ndarray:
    """(3,) unit vector from the scene centre towards the master's sensor, in RD New + NAP
    axes (east-ish, north-ish, up): from the orbit itself (zero Doppler at the centre)."""
    import pyproj

    from pcassoc.geodesy.crs import transformer
    from pcassoc.geodesy.ecef import ecef_to_geodetic, geodetic_to_ecef
    from pcassoc.sar.geocoding import geo2rdr

    lon, lat, h = (float(v[0]) for v in _rd_to_etrs89(*SCENE_CENTRE_RD))
    centre = geodetic_to_ecef(lon, lat, h)
    t, _ = geo2rdr(master.orbit, centre)
    sensor, _ = master.orbit.interpolate(t)
    unit = (sensor - centre) / np.linalg.norm(sensor - centre)
    ends = np.vstack([centre, centre + 100.0 * unit])
    g_lon, g_lat, g_h = ecef_to_geodetic(ends)
    to_rd = transformer(pyproj.CRS.from_epsg(4937), pyproj.CRS.from_epsg(7415))
    x, y, z = (np.asarray(v) for v in to_rd.transform(g_lon, g_lat, g_h))
    step = np.array([x[1] - x[0], y[1] - y[0], z[1] - z[0]])
    return step / np.linalg.norm(step)


def _in_plane_axes(normal: np.ndarray) -> np.ndarray:
    """(2, 3) orthonormal axes in the plane of ``normal``."""
    u = np.cross([0.0, 0.0, 1.0], normal)
    u = np.array([1.0, 0.0, 0.0]) if np.linalg.norm(u) < 1e-9 else u / np.linalg.norm(u)
    return np.stack([u, np.cross(normal, u)])


def _delft_parts(truth: dict[str, Any]) -> list[Any]:
    """The convex building parts that generated samples/delft (``make_delft``'s geometry,
    which its files do not hold), checked against its ``truth``."""
    scene = make_delft.build_scene(int(truth["seed"]))
    if scene.truth["facets"] != truth["facets"]:
        raise ValueError(f"{_DELFT_TRUTH}: not the facets make_delft.build_scene() makes; "
                         "regenerate the scene first (make sample)")
    return [part for building in scene.buildings for part in building.parts]


def _scene_points(toward: np.ndarray, rng: np.random.Generator, prefix: str = "S"
                  ) -> ScenePoints:
    """~180 PS over the sample scene seen from the sensor in direction ``toward`` (3,):
    on visible roofs, facades (also those without LiDAR points) and the ground, away from
    facet edges and out of radar shadow; ids ``prefix`` + 001…"""
    import shapely

    truth = json.loads(_DELFT_TRUTH.read_text())
    parts = _delft_parts(truth)
    facets = {f["facet_id"]: f for f in truth["facets"]}
    visible = {fid: float(np.asarray(f["normal"]) @ toward) for fid, f in facets.items()}
    chosen: list[tuple[int, np.ndarray]] = []
    counts: dict[str, int] = {}
    for surface, target in SCENE_PS_COUNTS.items():
        candidates = [fid for fid, f in facets.items() if f["surface"] == surface
                      and radar_shadow.facing(f["normal"], toward)]
        # PS density follows the area the radar sees (area · cos local incidence)
        weights = np.array([facets[fid]["area_m2"] * visible[fid] for fid in candidates])
        minimum = 2 if surface == "facade" else 1
        wanted = np.maximum(minimum, np.round(target * weights / weights.sum())).astype(int)
        for fid, n_wanted in zip(candidates, wanted, strict=True):
            facet = facets[fid]
            normal = np.asarray(facet["normal"], float)
            axes = _in_plane_axes(normal)
            shape = shapely.Polygon(np.asarray(facet["polygon"]) @ axes.T,
                                    [np.asarray(h) @ axes.T for h in facet["holes"]])
            shape = shape.buffer(-SCENE_PS_EDGE_MARGIN_M)
            if shape.is_empty:
                continue
            x0, y0, x1, y1 = shape.bounds
            origin = -float(facet["offset_m"]) * normal  # a point of the plane
            accepted = 0
            for _ in range(200 * int(n_wanted)):
                if accepted == n_wanted:
                    break
                a, b = rng.uniform(x0, x1), rng.uniform(y0, y1)
                if not shapely.contains_xy(shape, a, b):
                    continue
                point = origin + a * axes[0] + b * axes[1]
                if not radar_shadow.shadowed(parts, point, toward)[0]:
                    chosen.append((fid, point))
                    accepted += 1
            counts[surface] = counts.get(surface, 0) + accepted
    order = rng.permutation(len(chosen))
    chosen = [chosen[i] for i in order]
    facet_ids = [fid for fid, _ in chosen]
    no_lidar = sorted({fid for fid in facet_ids if facets[fid]["n_points"] == 0
                       and facets[fid]["surface"] == "facade"})
    design = {
        "description": "PS spread over samples/delft: on roofs, facades and ground that "
                       "face the sensor and are out of radar shadow, away from facet edges",
        "rng": "numpy.random.default_rng([seed, 5])",
        "toward_sensor_rd_unit": [round(float(v), 6) for v in toward],
        "toward_sensor_azimuth_deg": round(float(np.degrees(np.arctan2(toward[0], toward[1])))
                                           % 360.0, 3),
        "visible_if": f"facet normal . toward_sensor > {radar_shadow.FACING_COS} and the "
                      "ray from the point towards the sensor through no building part "
                      "(samples/radar_shadow.py)",
        "edge_margin_m": SCENE_PS_EDGE_MARGIN_M,
        "density": "per facet proportional to area_m2 * (normal . toward_sensor); at least "
                   "2 per visible facade, 1 per visible roof",
        "scr_db_range": list(SCENE_PS_SCR_DB_RANGE),
        "counts": counts,
        "facades_without_lidar_points": no_lidar,
    }
    return ScenePoints(
        ids=[f"{prefix}{k + 1:03d}" for k in range(len(chosen))], facet_ids=facet_ids,
        object_ids=[int(facets[fid]["object_id"]) for fid in facet_ids],
        surfaces=[facets[fid]["surface"] for fid in facet_ids],
        rd_nap=np.array([p for _, p in chosen]), design=design)


def _ground_nap(x: float, y: float) -> float:
    truth = json.loads(_DELFT_TRUTH.read_text())
    ground = next(f for f in truth["facets"] if f["surface"] == "ground")
    n = np.asarray(ground["normal"], float)
    return float(-(n[0] * x + n[1] * y + ground["offset_m"]) / n[2])


def simulate_experiment(seed: int = DEFAULT_SEED, *, peak_noise_px: float = CR_PEAK_NOISE_PX,
                        zenith_delay_sigma_m: float = ZENITH_DELAY_DEVIATION_SIGMA_M,
                        inclination_deg: float | None = None) -> Experiment:
    """Simulate the experiment (see the module doc); deterministic for a seed.

    Parameters
    ----------
    seed : int
    peak_noise_px : float
        1-sigma Gaussian noise of the CR peaks, pixels (line and pixel).
    zenith_delay_sigma_m : float
        1-sigma of the epoch-specific zenith delay deviation (clipped at ±6 cm).
    inclination_deg : float, optional
        Fix the inclination (e.g. ENVISAT's 98.55°); the heading at the scene then follows.
        Default: solved so that the heading at the scene is 196.2°.
    """
    from pcassoc.constants import SPEED_OF_LIGHT_M_S
    from pcassoc.geodesy.ecef import ecef_to_geodetic, geodetic_to_ecef
    from pcassoc.geodesy.plate import epoch_year
    from pcassoc.sar.corrections import lo_drift_ppm
    from pcassoc.sar.covariance import look_angles
    from pcassoc.sar.cross_range import cross_range_sigma_m, phase_sigma_rad, scr_from_db
    from pcassoc.sar.geocoding import geo2rdr
    from pcassoc.sar.peak import peak_position_sigma_px
    from pcassoc.sar.sensors import sensor_profile

    rng_epochs = np.random.default_rng([seed, 0])
    rng_baseline = np.random.default_rng([seed, 1])
    rng_delay = np.random.default_rng([seed, 2])
    rng_cr_noise = np.random.default_rng([seed, 3])
    rng_ps = np.random.default_rng([seed, 4])
    rng_scene = np.random.default_rng([seed, 5])
    profile = sensor_profile(SENSOR)

    # --- geometry: scene centre and master orbit
    lon_c, lat_c, h_c = (float(v[0]) for v in _rd_to_etrs89(*SCENE_CENTRE_RD))
    centre = geodetic_to_ecef(lon_c, lat_c, h_c)[0]
    master_orbit = design_master_orbit(centre, lon_c, lat_c, inclination_deg)
    s0, v0 = master_orbit.ecef(0.0)
    los = centre - s0[0]
    los /= np.linalg.norm(los)
    cross_dir = np.cross(los, v0[0] / np.linalg.norm(v0[0]))
    up_sat = s0[0] / np.linalg.norm(s0[0])
    if cross_dir @ up_sat < 0:
        cross_dir = -cross_dir
    p, q = master_orbit.plane()
    orbit_normal = np.cross(p, q)

    # --- corner reflectors: RD + NAP -> ETRS89 (surveyed, rounded like a survey report)
    cr_ids = [c[0] for c in CORNER_REFLECTORS_RD]
    lon, lat, h = _rd_to_etrs89(*(np.array([c[k] for c in CORNER_REFLECTORS_RD])
                                  for k in (1, 2, 3)))
    reflectors = {cid: (round(float(lo), 9), round(float(la), 9), round(float(hh), 4))
                  for cid, lo, la, hh in zip(cr_ids, lon, lat, h, strict=True)}
    cr_lon = np.array([reflectors[c][0] for c in cr_ids])
    cr_lat = np.array([reflectors[c][1] for c in cr_ids])
    cr_h = np.array([reflectors[c][2] for c in cr_ids])

    # --- church PS (the surveyed truth, ETRS89) and the reference height
    ps_ids, ps_facets, ps_rd = _church_points()
    ground_nap = _ground_nap(*CHURCH_CENTRE_RD)

    # --- epochs, baselines, delay deviations
    dates = _epoch_dates(rng_epochs)
    master_date = np.datetime64(MASTER_DATE, "D")
    baselines = rng_baseline.uniform(-MAX_BASELINE_M, MAX_BASELINE_M, len(dates))
    zenith_dev = np.clip(rng_delay.normal(0.0, zenith_delay_sigma_m, len(dates)),
                         -ZENITH_DELAY_DEVIATION_MAX_M, ZENITH_DELAY_DEVIATION_MAX_M)
    offsets = np.arange(-STATE_VECTOR_HALF_SPAN_S, STATE_VECTOR_HALF_SPAN_S + 1e-9,
                        STATE_VECTOR_STEP_S)
    texts: dict[str, str] = {}
    epoch_info: list[dict[str, Any]] = []
    for number, date in enumerate(dates):
        is_master = date == master_date
        b_perp = 0.0 if is_master else float(baselines[number])
        orbit = master_orbit if is_master else master_orbit.with_baseline(
            b_perp * float(cross_dir @ up_sat), b_perp * float(cross_dir @ orbit_normal))
        scene_time = np.datetime64(f"{date}T{SCENE_TIME_OF_DAY}", "ns")
        positions, velocities = orbit.ecef(offsets)
        times = scene_time + (offsets * 1e9).astype(np.int64).astype("timedelta64[ns]")
        # zero-Doppler time and range of the scene centre (Newton on the analytic orbit)
        t = 0.0
        for _ in range(20):
            (s,), (v,) = orbit.ecef(t)
            step = ((centre - s) @ v) / (v @ v)
            t += step
            if abs(step) < 1e-12:
                break
        (s,), (v,) = orbit.ecef(t)
        r_centre = float(np.linalg.norm(centre - s))
        heading, incidence, _, _ = _angles_at(centre, lon_c, lat_c, s, v)
        first_line = scene_time - np.timedelta64(int(round(SCENE_LINE * LINE_INTERVAL_S * 1e9)),
                                                 "ns")
        near_range = round(2.0 * r_centre / SPEED_OF_LIGHT_M_S
                           - SCENE_PIXEL / RANGE_SAMPLING_RATE_HZ, 12)
        name = f"products/asar_{str(date).replace('-', '')}.toml"
        texts[name] = _product_toml(first_line, near_range, heading, times, positions,
                                    velocities, str(date), b_perp)
        epoch_info.append({
            "date": str(date), "product": name, "master": bool(is_master),
            "first_line_time": _iso(first_line), "scene_time": _iso(scene_time),
            "correction_mode": profile.correction_mode(first_line),
            "lo_drift_ppm": round(float(lo_drift_ppm(first_line)), 6),
            "epoch_year": round(float(epoch_year(first_line)), 6),
            "perpendicular_baseline_drawn_m": round(b_perp, 3),
            "zenith_delay_deviation_m": round(float(zenith_dev[number]), 5),
            "scene_centre_incidence_deg": round(incidence, 4),
            "scene_centre_heading_deg": round(heading, 4),
            "scene_centre_slant_range_m": round(r_centre, 3),
        })
    zenith_dev = np.array([e["zenith_delay_deviation_m"] for e in epoch_info])
    products = _read_products(texts)
    master_index = next(i for i, e in enumerate(epoch_info) if e["master"])

    # realised perpendicular baselines at the scene centre, relative to the master
    t_m, _ = geo2rdr(products[master_index].orbit, centre[None])
    s_m, v_m = products[master_index].orbit.interpolate(t_m)
    l_m = (centre - s_m[0]) / np.linalg.norm(centre - s_m[0])
    c_m = np.cross(l_m, v_m[0] / np.linalg.norm(v_m[0]))
    c_m *= np.sign(c_m @ (s_m[0] / np.linalg.norm(s_m[0])))
    for info, product in zip(epoch_info, products, strict=True):
        t_e, _ = geo2rdr(product.orbit, centre[None])
        s_e, _ = product.orbit.interpolate(t_e)
        info["perpendicular_baseline_m"] = round(float((s_e[0] - s_m[0]) @ c_m), 3)

    # --- CR peaks, epoch by epoch
    cr_rows: list[dict[str, Any]] = []
    cr_truth: list[dict[str, Any]] = []
    incidences, headings = [], []
    stack_epochs = [p.first_line_time for p in products]
    for number, (info, product) in enumerate(zip(epoch_info, products, strict=True)):
        itrf, cr_h_itrf = surveyed_heights_itrf(product, cr_lon, cr_lat, cr_h)
        tide, tide_enu, tide_mean_enu = tide_ecef(product, itrf, stack_epochs)
        fwd = forward_peaks(product, itrf + tide, 0.0, cr_h_itrf, float(zenith_dev[number]))
        noise = rng_cr_noise.normal(0.0, peak_noise_px, (len(cr_ids), 2))
        t_true, _ = geo2rdr(product.orbit, itrf)
        heading, incidence = look_angles(product.orbit, t_true, itrf)
        incidences.append(incidence)
        headings.append(heading)
        for k, cid in enumerate(cr_ids):
            cr_rows.append({"epoch": info["date"], "product": info["product"], "cr_id": cid,
                            "line": float(fwd.line[k] + noise[k, 0]),
                            "pixel": float(fwd.pixel[k] + noise[k, 1])})
            cr_truth.append({
                "epoch": info["date"], "cr_id": cid,
                "line_noise_free": round(float(fwd.line[k]), 6),
                "pixel_noise_free": round(float(fwd.pixel[k]), 6),
                "line_noise_px": round(float(noise[k, 0]), 6),
                "pixel_noise_px": round(float(noise[k, 1]), 6),
                "slant_delay_deviation_m": round(float(fwd.delay_deviation_m[k]), 6),
                "model_delay_m": round(float(fwd.model_delay_m[k]), 6),
                "tide_enu_m": [round(float(v), 5) for v in tide_enu[k]],
                "tide_stack_mean_enu_m": [round(float(v), 5) for v in tide_mean_enu[k]],
                "itrf2014_xyz_m": [round(float(v), 4) for v in itrf[k]],
                "itrf2014_height_m": round(float(cr_h_itrf[k]), 4),
            })
    # the CSV carries 6 decimals: the noise-free values in truth are line - noise exactly
    for row, truth_row in zip(cr_rows, cr_truth, strict=True):
        row["line"] = round(row["line"], 6)
        row["pixel"] = round(row["pixel"], 6)
        truth_row["line_noise_px"] = round(row["line"] - truth_row["line_noise_free"], 6)
        truth_row["pixel_noise_px"] = round(row["pixel"] - truth_row["pixel_noise_free"], 6)
    incidences, headings = np.concatenate(incidences), np.concatenate(headings)

    # --- PS in the master: the church PS, then the scene PS (own rng stream)
    master = products[master_index]
    reference_lon, reference_lat, reference_h_etrs = (
        v[0] for v in _rd_to_etrs89(*CHURCH_CENTRE_RD, ground_nap))
    # the column carries the reference height in the orbit frame (ITRF at the master epoch)
    reference_height = round(float(surveyed_heights_itrf(
        master, np.array([reference_lon]), np.array([reference_lat]),
        np.array([reference_h_etrs]))[1][0]), 4)
    ps_rows, ps_truth, speed_master = _master_ps(
        master, ps_ids, ps_facets, ps_rd, rng_ps, PS_SCR_DB_RANGE, reference_height,
        float(zenith_dev[master_index]), stack_epochs)
    scene = _scene_points(toward_sensor_rd(master), rng_scene)
    scene_rows, scene_truth, _ = _master_ps(
        master, scene.ids, scene.facet_ids, scene.rd_nap, rng_scene, SCENE_PS_SCR_DB_RANGE,
        reference_height, float(zenith_dev[master_index]), stack_epochs)
    for row, record, object_id, surface in zip(scene_rows, scene_truth, scene.object_ids,
                                               scene.surfaces, strict=True):
        row["truth_object"] = record["object_id"] = object_id
        row["truth_surface"] = record["surface"] = surface

    master_info = epoch_info[master_index]
    truth = {
        "description": "simulated ENVISAT ASAR IS2 descending experiment over the Delft "
                       "sample scene (samples/make_asar_experiment.py)",
        "seed": seed,
        "sensor": SENSOR,
        "a_cal_m": profile.azimuth_calibration_m,
        "r_cal_m": profile.range_calibration_m,
        "master_epoch": master_info["date"],
        "master_product": master_info["product"],
        "n_epochs": len(epoch_info),
        "frames": {"surveyed": "ETRF2000 (ETRS89 from RDNAPTRANS2018, EPSG:7415 -> 4937)",
                   "orbit": "ITRF2014 at the epoch (WGS84 ellipsoid for geodetic "
                            "coordinates, as pcassoc.geodesy.ecef)"},
        "noise": {
            "cr_peak_sigma_px": peak_noise_px,
            "zenith_delay_deviation_sigma_m": zenith_delay_sigma_m,
            "zenith_delay_deviation_clip_m": ZENITH_DELAY_DEVIATION_MAX_M,
            "ps_peak_sigma": "peak_position_sigma_px(scr_db, 128) in line and pixel",
            "ps_cross_range_sigma": {"perpendicular_baseline_m": PS_BASELINE_M,
                                     "baseline_sigma_m": PS_BASELINE_SIGMA_M,
                                     "reference_height_sigma_m": PS_REFERENCE_HEIGHT_SIGMA_M},
        },
        "corrections_simulated": {
            "lo_drift": "annotated range/line times scaled by 1/(1+delta(first_line_time))",
            "bistatic": "annotated azimuth time = zero-Doppler time + r/c",
            "path_delay": "epoch zenith delay deviation / cos(incidence) added to the range "
                          "of every epoch; radar_to_ecef removes it only when given "
                          "Corrections(zenith_delay_deviation_m={date: epochs[i]."
                          "zenith_delay_deviation_m}), else it stays as range scatter; "
                          "full-mode epochs (before 2003-12-12) also carry the full "
                          "Saastamoinen standard-atmosphere + ionosphere "
                          f"({TEC_TECU} TECU) delay, which radar_to_ecef removes",
            "solid_earth_tide": "full-mode epochs: displacement at first_line_time added to "
                                "the ITRF position before geo2rdr; deviation-mode epochs: "
                                "displacement minus its mean over the 44 epochs of the "
                                "stack (the mean is in the annotated timing); radar_to_ecef "
                                "removes the same (pass tide_mean_epochs = the stack; "
                                "estimate_calibration does)",
            "reference_height": "CR forward model and PS cross range on ellipsoidal heights "
                                "in ITRF2014 at the epoch (the orbit frame)",
            "plate_motion": "ETRF2000 -> ITRF2014 at epoch_year(first_line_time)",
            "calibration": "measured r = r_geo - r_cal, t = t_zd - a_cal / v_ground",
            "epoch_of_time_dependent_terms": "product.first_line_time (as radar_to_ecef)",
        },
        "geometry": {
            "orbit_radius_m": ORBIT_RADIUS_M,
            "gm_m3_s2": GM_M3_S2,
            "earth_rotation_rad_s": EARTH_ROTATION_RAD_S,
            "inclination_deg": round(math.degrees(master_orbit.inclination_rad), 6),
            "node_longitude_at_scene_time_deg": round(math.degrees(master_orbit.node_rad), 6),
            "latitude_argument_at_scene_time_deg":
                round(math.degrees(master_orbit.latitude_argument_rad), 6),
            "pass": "descending", "look_side": "right",
            "scene_centre_rd_nap": list(SCENE_CENTRE_RD),
            "scene_centre_lon_lat_h": [lon_c, lat_c, h_c],
            "scene_centre_incidence_deg": master_info["scene_centre_incidence_deg"],
            "scene_centre_heading_deg": master_info["scene_centre_heading_deg"],
            "scene_centre_slant_range_m": master_info["scene_centre_slant_range_m"],
            "cr_incidence_deg_range": [round(float(incidences.min()), 4),
                                       round(float(incidences.max()), 4)],
            "cr_heading_deg_range": [round(float(headings.min()), 4),
                                     round(float(headings.max()), 4)],
            "ground_speed_m_s": round(speed_master, 2),
            "range_pixel_m": round(SPEED_OF_LIGHT_M_S / (2.0 * RANGE_SAMPLING_RATE_HZ), 4),
            "azimuth_pixel_m": round(speed_master * LINE_INTERVAL_S, 4),
            "state_vectors": f"every {STATE_VECTOR_STEP_S:g} s over "
                             f"+-{STATE_VECTOR_HALF_SPAN_S:g} s around the scene time",
            "perpendicular_baseline_m_range": [
                min(e["perpendicular_baseline_m"] for e in epoch_info),
                max(e["perpendicular_baseline_m"] for e in epoch_info)],
        },
        "ps_reference": {"rd_xy": list(CHURCH_CENTRE_RD), "ground_nap_m": round(ground_nap, 4),
                         "ellipsoidal_height_m": reference_height,
                         "ellipsoidal_height_frame": "ITRF2014 at the master epoch (the "
                                                     "orbit frame, as radar_to_ecef takes it)",
                         "etrs89_ellipsoidal_height_m": round(float(reference_h_etrs), 4)},
        "epochs": epoch_info,
        "corner_reflectors": [{"cr_id": c, "rd_nap": list(r[1:])}
                              for c, r in zip(cr_ids, CORNER_REFLECTORS_RD, strict=True)],
        "cr_peaks": cr_truth,
        "ps": ps_truth,
        "scene_ps_design": scene.design,
        "scene_ps": scene_truth,
    }
    epochs = [e["date"] for e in epoch_info]
    master = next(e["date"] for e in epoch_info if e["master"])
    geometry = truth["geometry"]
    deformation = _simulate_deformation(
        seed, epochs, master, toward_sensor_rd(products[master_index]),
        (geometry["range_pixel_m"], geometry["azimuth_pixel_m"]), ps_rows, scene_rows)
    truth["deformation"] = deformation.pop("truth")
    return Experiment(seed=seed, products=texts, sar_products=products,
                      epochs=epochs, reflectors=reflectors,
                      cr_peaks=cr_rows, ps_rows=ps_rows, scene_ps_rows=scene_rows, truth=truth,
                      **deformation)


def _simulate_deformation(seed: int, epochs: list[str], master: str, toward: np.ndarray,
                          pixel_m: tuple[float, float], ps_rows: list[dict[str, Any]],
                          scene_rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The daily temperature, the planted motion, the ``d_YYYYMMDD`` columns added to
    every PS row in place (see "Displacement series" in the module doc) and the ascending
    track (:mod:`ascending_track`; ``pixel_m`` the ASAR range and azimuth pixel);
    returns them by name, with the truth."""
    rng = np.random.default_rng([seed, 6])
    days = np.arange(np.datetime64(epochs[0]) - np.timedelta64(30, "D"),
                     np.datetime64(epochs[-1]) + np.timedelta64(31, "D"))
    day_of_year = (days - days.astype("datetime64[Y]")).astype(np.int64) + 1
    temperature = (TEMPERATURE_MEAN_DEGC + TEMPERATURE_AMPLITUDE_DEGC
                   * np.cos(2 * np.pi * (day_of_year - TEMPERATURE_PEAK_DAY) / 365.25)
                   + rng.normal(0.0, TEMPERATURE_NOISE_DEGC, len(days)))
    temperature = np.round(temperature, 1)
    objects = {o["object_id"]: o["kind"] for o in json.loads(_DELFT_TRUTH.read_text())["objects"]}
    motion = ascending_track.planted_motion(seed, objects)

    def thermal(obj: int) -> float:
        kind = "ground" if obj < 0 else "church" if objects.get(obj) == "church" else "building"
        return DEFORMATION_BY_KIND[kind]["thermal_m_per_degc"]

    def at(dates: list[str]) -> np.ndarray:
        return temperature[np.searchsorted(days, np.array(dates, dtype="datetime64[D]"))]

    # the master table holds church PS only
    columns = ascending_track.los_series(
        [*ps_rows, *scene_rows], lambda row: int(row.get("truth_object", 0)), toward, motion,
        thermal, epochs, master, at(epochs), DEFORMATION_NOISE_M, rng)
    asc_rows, asc_design = ascending_track.ascending_rows(
        seed, _scene_points, pixel_m, WAVELENGTH_M, PS_BASELINE_M, PS_BASELINE_SIGMA_M, PS_REFERENCE_HEIGHT_SIGMA_M,
        SCENE_PS_SCR_DB_RANGE, _ground_nap)
    asc_epochs = ascending_track.ascending_epochs(seed, epochs[0], epochs[-1])
    asc_columns = ascending_track.los_series(
        asc_rows, lambda row: int(row["truth_object"]),
        ascending_track.to_sensor(ascending_track.ASCENDING_INCIDENCE_DEG,
                                  ascending_track.ASCENDING_HEADING_DEG),
        motion, thermal, asc_epochs, asc_epochs[0], at(asc_epochs), DEFORMATION_NOISE_M,
        np.random.default_rng([seed, 10]))
    truth = {"rng": "numpy.random.default_rng([seed, 6]); ascending series [seed, 10]",
             "thermal_by_kind": {k: v["thermal_m_per_degc"]
                                 for k, v in DEFORMATION_BY_KIND.items()},
             "motion_m_per_yr": {str(k): list(v) for k, v in motion.items()},
             "descending_toward_sensor_rd": [round(float(v), 6) for v in toward],
             "noise_m": DEFORMATION_NOISE_M, "reference_epoch": master,
             "ascending": {**asc_design, "epochs": asc_epochs, "reference_epoch": asc_epochs[0]},
             "temperature_model_degc": {"mean": TEMPERATURE_MEAN_DEGC,
                                        "amplitude": TEMPERATURE_AMPLITUDE_DEGC,
                                        "peak_day_of_year": TEMPERATURE_PEAK_DAY,
                                        "daily_noise": TEMPERATURE_NOISE_DEGC},
             "church_annual_amplitude_m": round(
                 DEFORMATION_BY_KIND["church"]["thermal_m_per_degc"]
                 * TEMPERATURE_AMPLITUDE_DEGC, 6)}
    return {"temperature_rows": [{"date": str(day), "value": float(value)}
                                 for day, value in zip(days, temperature)],
            "series_columns": columns, "ascending_rows": asc_rows,
            "ascending_columns": asc_columns,
            "motion_rows": ascending_track.motion_rows(motion, objects), "truth": truth}


# --------------------------------------------------------------------------- output


def _csv_text(rows: list[dict[str, Any]], columns: Sequence[str]) -> str:
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([_format(row[c]) for c in columns])
    return out.getvalue()


def _format(value: Any) -> str:
    if isinstance(value, float):
        return repr(value)
    return str(value)


def experiment_files(exp: Experiment) -> dict[str, str]:
    """Relative path → text of every file of the experiment."""
    files = dict(exp.products)
    files["corner_reflectors.csv"] = _csv_text(
        [{"cr_id": c, "lon": v[0], "lat": v[1], "h": v[2], "frame": "ETRF2000"}
         for c, v in exp.reflectors.items()], ("cr_id", "lon", "lat", "h", "frame"))
    files["cr_peaks.csv"] = _csv_text(exp.cr_peaks, ("epoch", "product", "cr_id", "line",
                                                     "pixel"))
    files["ps_master_radar.csv"] = _csv_text(exp.ps_rows, PS_COLUMNS + exp.series_columns)
    files["ps_scene_radar.csv"] = _csv_text(
        exp.scene_ps_rows, PS_COLUMNS + ("truth_object", "truth_surface") + exp.series_columns)
    files["temperature.csv"] = _csv_text(exp.temperature_rows, ("date", "value"))
    files["ps_ascending.csv"] = _csv_text(
        exp.ascending_rows, ascending_track.ASCENDING_COLUMNS + exp.ascending_columns)
    files["object_motion.csv"] = _csv_text(exp.motion_rows, (
        "object_id", "kind", "east_m_per_yr", "north_m_per_yr", "up_m_per_yr"))
    files["truth.json"] = json.dumps(exp.truth, indent=1) + "\n"
    return files


def write_experiment(exp: Experiment, outdir: str | Path) -> dict[str, Path]:
    """Write the experiment's files under ``outdir``; returns relative name → path."""
    outdir = Path(outdir)
    written = {}
    for name, text in experiment_files(exp).items():
        path = outdir / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
        written[name] = path
    return written


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``python samples/make_asar_experiment.py OUTDIR [--seed N]``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("outdir", type=Path, help="folder for products/, CSV tables, truth")
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED)
    args = parser.parse_args(argv)
    exp = simulate_experiment(args.seed)
    paths = write_experiment(exp, args.outdir)
    size = sum(p.stat().st_size for p in paths.values())
    g = exp.truth["geometry"]
    print(f"{len(exp.products)} products, {len(exp.reflectors)} CRs, {len(exp.cr_peaks)} CR "
          f"peaks, {len(exp.ps_rows)} church PS, {len(exp.scene_ps_rows)} scene PS; incidence {g['scene_centre_incidence_deg']}°, "
          f"heading {g['scene_centre_heading_deg']}° (inclination {g['inclination_deg']:.3f}°); "
          f"wrote {len(paths)} files ({size / 1e6:.2f} MB) to {args.outdir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
