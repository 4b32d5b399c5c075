"""Generate a dense-street sample scene: terraced houses with roof overhangs, curbs and
street furniture, an AHN-like LiDAR cloud and ENVISAT-like PS with planted truth.

A Dutch street in RD New + NAP (EPSG:7415) near RD x 85 000, y 446 000 (ground NAP
≈ -0.5 m, a gentle slope): two rows of 8-10 terraced houses (each its own object,
``object_id`` 0 … N-1; neighbours share their party walls) face each other across a street
15 m wide from facade to facade.  Everything else (road, sidewalks, back yards, curbs,
poles and benches) is object -1, "street".  Run as a script to write the sample::

    python samples/make_street.py samples/street

which writes ``street_lidar.laz`` and ``truth.json`` (as ``make_delft.write_scene``
writes them), ``ps_street.csv`` (the PS table format of :mod:`pcassoc.sar.ps_table`) and
``footprints.geojson`` (the wall outlines).  Import it (``samples/`` is on ``sys.path`` in
the tests) for :func:`build_street`, :func:`plant_scatterers` and :func:`write_street`.

Geometry (``make_delft``'s convex parts)
----------------------------------------
The street runs at azimuth 18° (clockwise from north).  The *west row*'s street facades
face east-south-east (azimuth 108°), towards the sensor (which is at azimuth 103°, see
below); the *east row*'s street facades face away from it, and its back facades face the
sensor.  The east row shades the east sidewalk and the road next to it (radar shadow up
to ≈ 4 m in front of its facades).

A house is two parts: its walls (``make_delft.flat_block`` on the footprint, up to the
eave height, 5-10 m, neighbours at least 0.6 m apart) and its roof, a part standing on
the eave plane: a gabled prism (``make_delft.gabled_house``, ridge parallel to the street,
pitch 30-45°, with a 0.10 m fascia) or, for about a quarter of the houses, a flat slab
0.30 m thick.  The roof is 0.8 m wider than the house: it overhangs the street and back
walls by :data:`OVERHANG_M` (0.4 m), not the party walls.  The *footprint* is the wall
outline.  Faces are clipped against the house's own parts and its neighbours' (a party
wall keeps only the piece that shows above or behind the neighbour).  Truth surfaces:
walls and gable ends ``facade``, roof planes (overhang included) ``roof``, fascias and
every face of the furniture ``other``, road, sidewalks and yards ``ground``, curb faces
``other``.  The sidewalks and yards lie :data:`CURB_HEIGHT_M` (0.12 m) above the road;
houses stand on that level.  The curb runs 1.5-2.5 m in front of the facades, the offset
changing at each party wall (short jogs).  Furniture on the sidewalks, 0.6-2.5 m in front
of the facades: bollards (0.12 m square, 1 m high) every 2-3 m, lamp posts (0.18 m, 4 m)
every 10-14 m, two benches (1.8 m x 0.5 m, 0.45 m) per side.

LiDAR: roofs and ground on the jittered grid of ``make_delft.sample_planar_polygon``
(11-19 points/m² per facet), Gaussian noise of σ 0.05 m (truncated at 4 σ); no points on
walls, fascias or furniture sides, none on the ground under the roofs (overhangs
included: occluded from above) or under furniture.  Classes: 2 ground (road, sidewalk,
yard), 6 building (roofs), 1 furniture tops.  Each point has its ``truth_facet``.

Scatterers
----------
ENVISAT-like descending track, heading 193° and incidence 23° everywhere in the scene,
right-looking: the sensor is at azimuth 103° (heading - 90°), 67° above the horizon
(:func:`toward_sensor`, the reverse of ``pcassoc.association.visibility.line_of_sight``).
PS of seven kinds (``truth_kind``), each only where ``radar_shadow`` (the generators' own
optics: the surface faces the sensor, the ray to it runs through no house or furniture
part) sees it:

==============  ===========================================================================
``dihedral``    foot of a wall facing the sensor (n·u > 0.1), on the true wall 0.05 m
                above the sidewalk or yard
``facade``      windows and balconies on such walls, 1 m above the ground to the eave
``eave``        the outer edge of a roof, 0.4 m beyond the street or back wall
``roof``        roof planes, 0.3 m from their edges
``ground``      the road, more than 3 m from any wall
``curb``        the foot of a curb face facing the sensor, 0.05 m above the road
``furniture``   the foot of the sensor-facing side of a pole or bench (3 along a bench),
                and the head of a lamp post 0.3 m below its top
==============  ===========================================================================

For the feet the visibility is tested 0.02 m in front of the vertical face.  The
covariance is built in the radar frame (range along the line of sight, azimuth along
the flight direction, cross range perpendicular to both, upwards) as in
``make_asar_experiment._master_ps``: σ_r = σ_px × 7.80 m (the slant-range pixel
spacing), σ_a = σ_px × 4.04 m (the azimuth line spacing on the ground), σ_px =
``peak_position_sigma_px(SCR, 128)``, σ_c from ``cross_range_sigma_m`` (B⊥ 450 m,
σ_ε⊥ 0.15 m, σ_H,R 0.05 m, slant range 855 km, cross range relative to the street at
NAP -0.5 m); SCR uniform in 12-22 dB, dihedrals 18-26 dB.  The observed position is the
true one plus a draw from that covariance.  Medians of the committed sample (seed
20050412; 438 PS): σ_r 0.38 m, σ_a 0.20 m, σ_c 1.08 m (0.47-2.15 m); the cross-range
axis is 23° from the
horizontal, across the street, so the PS scatter mostly across it.

Random streams: ``default_rng([seed, k])`` with k = 0 the design (houses, curbs,
furniture, densities), 1 the LiDAR points, 2 the PS positions, 3 the SCR and noise of the
PS.  One seed gives byte-identical files.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.geometry.polygon import orient

sys.path.insert(0, str(Path(__file__).resolve().parent))  # its sibling generators
import make_asar_experiment  # noqa: E402
import make_delft  # noqa: E402
import radar_shadow  # noqa: E402
from make_delft import (  # noqa: E402
    Building,
    GroundPlane,
    Part,
    PlaneFrame,
    Scene,
    flat_block,
    gabled_house,
    sample_planar_polygon,
)

from pcassoc.constants import (  # noqa: E402
    LAS_CLASS_BUILDING,
    LAS_CLASS_GROUND,
    RD_NAP_CRS,
    SPEED_OF_LIGHT_M_S,
)

#: Seed of the committed sample.
DEFAULT_SEED = 20050412
#: RD New position of the street's centre line start (s = 0, t = 0), metres.
STREET_ORIGIN_RD = (85000.0, 446000.0)
#: Road height (NAP) at the origin, metres, and the terrain slope (dz/dx, dz/dy).
GROUND_NAP_M = -0.50
GROUND_SLOPE = (0.0006, -0.0004)
#: Direction of the street, clockwise from north, degrees.
STREET_AZIMUTH_DEG = 18.0
#: Facade line to facade line, metres.
STREET_WIDTH_M = 15.0
HOUSES_PER_ROW = (8, 10)
HOUSE_WIDTH_RANGE_M = (5.0, 7.0)
HOUSE_DEPTH_RANGE_M = (8.0, 11.0)
EAVE_HEIGHT_RANGE_M = (5.0, 10.0)
#: Neighbouring eave heights differ by at least this, metres.
NEIGHBOUR_MIN_STEP_M = 0.6
FLAT_ROOF_SHARE = 0.25
ROOF_PITCH_RANGE_DEG = (30.0, 45.0)
#: Roofs reach this far beyond the street and back walls, metres.
OVERHANG_M = 0.4
FASCIA_M = 0.10
FLAT_ROOF_SLAB_M = 0.30
CURB_HEIGHT_M = 0.12
CURB_OFFSET_RANGE_M = (1.5, 2.5)
#: Ground beyond the row ends and behind the deepest house, metres.
END_MARGIN_M = 6.0
YARD_MARGIN_M = 5.0
#: (name, side length m, height m) of the poles; benches are (length, depth, height).
BOLLARD = ("bollard", 0.12, 1.0)
LAMP_POST = ("lamp post", 0.18, 4.0)
BENCH_SIZE_M = (1.8, 0.5, 0.45)
BOLLARD_SPACING_RANGE_M = (2.0, 3.0)
LAMP_SPACING_RANGE_M = (10.0, 14.0)
BENCHES_PER_SIDE = 2
FURNITURE_SETBACK_M = 0.6          # nearest to a facade
FURNITURE_CURB_CLEARANCE_M = 0.2   # nearest to the curb
LIDAR_NOISE_SIGMA_M = 0.05
LAS_CLASS_FURNITURE = make_delft.LAS_CLASS_UNCLASSIFIED

HEADING_DEG = 193.0
INCIDENCE_DEG = 23.0
#: Slant-range pixel spacing (c / 2 f_s) and azimuth line spacing on the ground (the
#: simulated ASAR track's footprint speed 6 682 m/s times the line interval), metres.
RANGE_SPACING_M = SPEED_OF_LIGHT_M_S / (2.0 * make_asar_experiment.RANGE_SAMPLING_RATE_HZ)
AZIMUTH_SPACING_M = 6681.75 * make_asar_experiment.LINE_INTERVAL_S
#: Mean radius of the Earth at 52° N, metres (for the slant range of the incidence).
EARTH_RADIUS_M = 6.3649e6
PEAK_OVERSAMPLE = 128
SCR_DB_RANGE = (12.0, 22.0)
DIHEDRAL_SCR_DB_RANGE = (18.0, 26.0)
PS_COUNTS = {"dihedral": 60, "facade": 80, "eave": 60, "roof": 80, "ground": 60,
             "curb": 50, "furniture": 50}
PS_KINDS = tuple(PS_COUNTS)
#: Walls, curbs and furniture sides carry PS only when n · u exceeds this (not grazing).
PS_FACING_COS = 0.1
PS_EDGE_MARGIN_M = 0.3
FOOT_HEIGHT_M = 0.05
#: Feet are tested for visibility this far in front of their face, metres.
FOOT_PROBE_M = 0.02
GROUND_PS_WALL_DISTANCE_M = 3.0
PS_COLUMNS = ("id", "x", "y", "z", "cxx", "cxy", "cxz", "cyy", "cyz", "czz",
              "incidence_deg", "heading_deg", "truth_object", "truth_facet", "truth_kind",
              "true_x", "true_y", "true_z")


# --------------------------------------------------------------------------- frames


def _street_axes() -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors (2,) along the street (``s``) and across it (``t``, towards the east
    row), RD New axes."""
    az = math.radians(STREET_AZIMUTH_DEG)
    return np.array([math.sin(az), math.cos(az)]), np.array([math.cos(az), -math.sin(az)])


def _to_rd(s: np.ndarray | float, t: np.ndarray | float) -> np.ndarray:
    """RD New x, y (..., 2) of street coordinates ``s`` (along), ``t`` (across), metres."""
    along, across = _street_axes()
    s, t = np.asarray(s, dtype=float), np.asarray(t, dtype=float)
    return np.asarray(STREET_ORIGIN_RD) + s[..., None] * along + t[..., None] * across


def toward_sensor(heading_deg: float = HEADING_DEG,
                  incidence_deg: float = INCIDENCE_DEG) -> np.ndarray:
    """(3,) unit vector from the ground towards a right-looking sensor, RD New + NAP axes.

    The sensor looks to ``heading + 90°``, so it stands at azimuth ``heading - 90°``,
    ``90° - incidence`` above the horizon.

    Examples
    --------
    >>> toward_sensor(196.2, 24.2).round(3).tolist()
    [0.394, -0.114, 0.912]
    """
    az = math.radians(heading_deg - 90.0)
    theta = math.radians(incidence_deg)
    return np.array([math.sin(theta) * math.sin(az), math.sin(theta) * math.cos(az),
                     math.cos(theta)])


def radar_axes(heading_deg: float = HEADING_DEG,
               incidence_deg: float = INCIDENCE_DEG) -> np.ndarray:
    """(3, 3) columns: unit range (away from the sensor), azimuth (flight direction) and
    cross range (perpendicular to both, upwards), RD New + NAP axes."""
    rng_axis = -toward_sensor(heading_deg, incidence_deg)
    h = math.radians(heading_deg)
    azimuth = np.array([math.sin(h), math.cos(h), 0.0])
    cross = np.cross(azimuth, rng_axis)
    cross *= np.sign(cross[2])
    return np.column_stack([rng_axis, azimuth, cross / np.linalg.norm(cross)])


def slant_range_m(incidence_deg: float = INCIDENCE_DEG) -> float:
    """Slant range (m) at ``incidence_deg`` from the simulated ASAR orbit radius over a
    spherical Earth (law of sines)."""
    theta = math.radians(incidence_deg)
    look = math.asin(EARTH_RADIUS_M * math.sin(theta) / make_asar_experiment.ORBIT_RADIUS_M)
    return make_asar_experiment.ORBIT_RADIUS_M * math.sin(theta - look) / math.sin(theta)


# --------------------------------------------------------------------------- design


@dataclass(frozen=True)
class House:
    """One terraced house in street coordinates: ``s0_m`` (start along the street),
    ``width_m``, ``depth_m``, ``eave_m`` (above the sidewalk level), ``roof``
    (``"gabled"`` or ``"flat"``), ``pitch_deg``, ``row`` (``"west"`` or ``"east"``),
    ``curb_offset_m`` (curb in front of its facade)."""

    row: str
    s0_m: float
    width_m: float
    depth_m: float
    eave_m: float
    roof: str
    pitch_deg: float
    curb_offset_m: float

    @property
    def side(self) -> float:
        """-1 for the west row (t < 0), +1 for the east row."""
        return -1.0 if self.row == "west" else 1.0

    @property
    def centre_st(self) -> tuple[float, float]:
        return (self.s0_m + self.width_m / 2,
                self.side * (STREET_WIDTH_M / 2 + self.depth_m / 2))


def _design_rows(rng: np.random.Generator) -> list[House]:
    """The houses of both rows, west row first."""
    houses = []
    for row, start in (("west", 0.0), ("east", round(float(rng.uniform(-2.0, 2.0)), 1))):
        n = int(rng.integers(HOUSES_PER_ROW[0], HOUSES_PER_ROW[1] + 1))
        s0, previous = start, None
        for _ in range(n):
            width = round(float(rng.uniform(*HOUSE_WIDTH_RANGE_M)), 1)
            depth = round(float(rng.uniform(*HOUSE_DEPTH_RANGE_M)), 1)
            eave = round(float(rng.uniform(*EAVE_HEIGHT_RANGE_M)), 1)
            while previous is not None and abs(eave - previous) < NEIGHBOUR_MIN_STEP_M:
                eave = round(float(rng.uniform(*EAVE_HEIGHT_RANGE_M)), 1)
            roof = "flat" if rng.random() < FLAT_ROOF_SHARE else "gabled"
            pitch = round(float(rng.uniform(*ROOF_PITCH_RANGE_DEG)), 1)
            curb = round(float(rng.uniform(*CURB_OFFSET_RANGE_M)), 1)
            houses.append(House(row, s0, width, depth, eave, roof, pitch, curb))
            s0, previous = round(s0 + width, 6), eave
    return houses


def _house_building(object_id: int, house: House, plinth: GroundPlane,
                    overhang_m: float = OVERHANG_M) -> Building:
    """The walls and roof parts of a house (see the module doc)."""
    centre = _to_rd(*house.centre_st)
    azimuth = math.atan2(*_street_axes()[0][::-1])  # counter-clockwise from east
    base = float(plinth.z(*centre))
    eave_z = base + house.eave_m
    walls = flat_block("walls", centre, house.width_m, house.depth_m, house.eave_m,
                       azimuth, base, plinth)
    on_eaves = GroundPlane(tuple(centre), eave_z, 0.0, 0.0)
    wide = house.depth_m + 2 * overhang_m
    if house.roof == "gabled":
        rise = wide / 2 * math.tan(math.radians(house.pitch_deg))
        roof = gabled_house("roof", centre, house.width_m, wide, FASCIA_M, FASCIA_M + rise,
                            azimuth, eave_z, on_eaves)
    else:
        roof = flat_block("roof", centre, house.width_m, wide, FLAT_ROOF_SLAB_M, azimuth,
                          eave_z, on_eaves)
    name = f"{house.row} row house {object_id + 1}"
    return Building(object_id, name, "house", (walls, roof))


def _curb_line(houses: Sequence[House], s_min: float, s_max: float) -> np.ndarray:
    """(K, 2) street coordinates (s, t) of one row's curb line from ``s_min`` to
    ``s_max``: each frontage at its own offset, jogs at the party walls."""
    side = houses[0].side
    t = [side * (STREET_WIDTH_M / 2 - h.curb_offset_m) for h in houses]
    points = [(s_min, t[0])]
    for k in range(1, len(houses)):
        points += [(houses[k].s0_m, t[k - 1]), (houses[k].s0_m, t[k])]
    points.append((s_max, t[-1]))
    return np.array(points)


def _curb_t_at(curb: np.ndarray, s: float) -> float:
    """The curb's t at ``s`` (the last segment starting at or before it)."""
    k = int(np.searchsorted(curb[:, 0], s, side="right")) - 1
    return float(curb[min(max(k, 0), len(curb) - 1), 1])


@dataclass(frozen=True)
class Furniture:
    """A pole or bench: its part and ``kind`` (``"bollard"``, ``"lamp post"``,
    ``"bench"``)."""

    kind: str
    part: Part


def _place_furniture(rng: np.random.Generator, houses: Sequence[House], curb: np.ndarray,
                     s_min: float, s_max: float, plinth: GroundPlane) -> list[Furniture]:
    """Lamp posts, benches and bollards on one row's sidewalk, clear of each other."""
    side = houses[0].side
    azimuth = math.atan2(*_street_axes()[0][::-1])
    placed: list[tuple[float, float, str, float, float, float]] = []  # s, t, kind, l, w, h

    def free(s: float, half_m: float) -> bool:
        return all(abs(s - q[0]) > half_m + q[3] / 2 + 0.4 for q in placed)

    def depth_at(s: float, half_depth_m: float) -> float | None:
        """A distance from the facade line for an object of half depth at ``s``."""
        room = abs(_curb_t_at(curb, s) - side * STREET_WIDTH_M / 2)
        lo = FURNITURE_SETBACK_M + half_depth_m
        hi = min(room - FURNITURE_CURB_CLEARANCE_M, 2.5) - half_depth_m
        return None if hi < lo else float(rng.uniform(lo, hi))

    s = s_min + 2.0 + float(rng.uniform(0.0, 4.0))
    while s < s_max - 2.0:  # lamp posts
        d = depth_at(s, LAMP_POST[1] / 2)
        if d is not None:
            placed.append((s, d, LAMP_POST[0], LAMP_POST[1], LAMP_POST[1], LAMP_POST[2]))
        s += float(rng.uniform(*LAMP_SPACING_RANGE_M))
    benches = 0
    for _ in range(50):
        if benches == BENCHES_PER_SIDE:
            break
        s = float(rng.uniform(s_min + 4.0, s_max - 4.0))
        length, depth, height = BENCH_SIZE_M
        d = depth_at(s, depth / 2)
        if d is not None and free(s, length / 2) and \
                abs(_curb_t_at(curb, s - length / 2) - _curb_t_at(curb, s + length / 2)) < 1e-9:
            placed.append((s, d, "bench", length, depth, height))
            benches += 1
    s = s_min + 1.0 + float(rng.uniform(0.0, 1.0))
    while s < s_max - 1.0:  # bollards, near the curb
        room = abs(_curb_t_at(curb, s) - side * STREET_WIDTH_M / 2)
        d = min(room - FURNITURE_CURB_CLEARANCE_M, 2.5) - BOLLARD[1] / 2 \
            - float(rng.uniform(0.0, 0.15))
        if free(s, BOLLARD[1] / 2) and d >= FURNITURE_SETBACK_M + BOLLARD[1] / 2:
            placed.append((s, d, BOLLARD[0], BOLLARD[1], BOLLARD[1], BOLLARD[2]))
        s += float(rng.uniform(*BOLLARD_SPACING_RANGE_M))
    out = []
    for s, d, kind, length, depth, height in sorted(placed):
        centre = _to_rd(s, side * (STREET_WIDTH_M / 2 - d))
        out.append(Furniture(kind, flat_block(kind, centre, length, depth, height, azimuth,
                                              float(plinth.z(*centre)), plinth)))
    return out


# --------------------------------------------------------------------------- facets


@dataclass(frozen=True, eq=False)
class Facet:
    """One truth facet while the scene is built.

    Attributes
    ----------
    object_id : int
    part : str
    surface : str
        ``"roof"``, ``"facade"``, ``"ground"`` or ``"other"``.
    role : str
        What it is: ``"wall"``, ``"gable"``, ``"fascia"``, ``"roof"``, ``"road"``,
        ``"sidewalk"``, ``"yard"``, ``"curb"``, ``"furniture side"``, ``"furniture top"``.
    frame : make_delft.PlaneFrame
    polygon_uv : shapely.Polygon
        The facet in ``frame``'s in-plane coordinates, metres.
    foot : GroundPlane or None
        The ground a vertical face stands on (walls, curbs, furniture sides).
    las_class : int or None
        ASPRS class of its LiDAR points; None: not seen from above (no points).
    top_m : float
        Highest z of the facet's parent wall (eave height for walls), metres.
    """

    object_id: int
    part: str
    surface: str
    role: str
    frame: PlaneFrame
    polygon_uv: Polygon
    foot: GroundPlane | None
    las_class: int | None
    top_m: float = math.inf

    def ring_xyz(self) -> np.ndarray:
        """(K, 3) exterior ring, metres."""
        return self.frame.to_3d(np.asarray(self.polygon_uv.exterior.coords)[:-1])


def _house_facets(building: Building, neighbours: Iterable[Building],
                  plinth: GroundPlane) -> list[Facet]:
    """Exterior facets of a house, clipped against its own parts and its neighbours'."""
    own = building.parts
    probe = Building(building.object_id, building.name, building.kind,
                     own + tuple(p for n in neighbours for p in n.parts))
    along = np.array([*_street_axes()[0], 0.0])
    top = float(own[0].faces[0].vertices[:, 2].max())  # the walls' top: the eave plane
    out = []
    for part, face, poly in probe.exterior_faces():
        if not any(part is p for p in own):
            continue
        if part is own[0]:
            if face.surface == "roof":  # the walls' top, under the roof part
                raise RuntimeError(f"{building.name}: the top of its walls is exposed")
            out.append(Facet(building.object_id, "walls", "facade", "wall", face.frame, poly,
                             plinth, None, top))
        elif face.surface == "roof":
            out.append(Facet(building.object_id, "roof", "roof", "roof", face.frame, poly,
                             None, LAS_CLASS_BUILDING))
        elif abs(face.frame.normal @ along) > 0.99:
            out.append(Facet(building.object_id, "roof", "facade", "gable", face.frame, poly,
                             None, None))
        else:
            out.append(Facet(building.object_id, "roof", "other", "fascia", face.frame, poly,
                             None, None))
    return out


def _ground_facet(name: str, role: str, plane: GroundPlane, xy: Polygon) -> Facet:
    """A horizontal-ish facet of ``plane`` over the plan-view polygon ``xy``."""
    frame = plane.frame()
    to_uv = lambda ring: frame.to_2d(plane.at(np.asarray(ring.coords)[:-1]))  # noqa: E731
    poly = orient(Polygon(to_uv(xy.exterior), [to_uv(r) for r in xy.interiors]), 1.0)
    return Facet(-1, name, "ground", role, frame, poly, None, LAS_CLASS_GROUND)


def _curb_facets(curb_st: np.ndarray, ground: GroundPlane, road_xy: Polygon,
                 row: str) -> list[Facet]:
    """The vertical curb faces along a curb line, each facing the road."""
    out = []
    xy = _to_rd(curb_st[:, 0], curb_st[:, 1])
    for p0, p1 in zip(xy[:-1], xy[1:]):
        if np.linalg.norm(p1 - p0) < 1e-6:
            continue
        ring = np.vstack([ground.at(np.array([p0, p1])),
                          ground.at(np.array([p1, p0])) + [0.0, 0.0, CURB_HEIGHT_M]])
        frame = PlaneFrame.from_ring(ring)
        probe = (p0 + p1) / 2 + 0.05 * frame.normal[:2]
        if not shapely.contains_xy(road_xy, *probe):
            ring = ring[::-1]
            frame = PlaneFrame.from_ring(ring)
        poly = orient(Polygon(frame.to_2d(ring)), 1.0)
        out.append(Facet(-1, f"curb {row}", "other", "curb", frame, poly, ground, None))
    return out


def _furniture_facets(piece: Furniture, plinth: GroundPlane) -> list[Facet]:
    out = []
    top = float(piece.part.faces[0].vertices[:, 2].max())
    for _, face, poly in Building(-1, piece.kind, "furniture", (piece.part,)).exterior_faces():
        if face.surface == "roof":
            out.append(Facet(-1, piece.kind, "other", "furniture top", face.frame, poly, None,
                             LAS_CLASS_FURNITURE))
        else:
            out.append(Facet(-1, piece.kind, "other", "furniture side", face.frame, poly,
                             plinth, None, top))
    return out


# --------------------------------------------------------------------------- scene


@dataclass(frozen=True, eq=False)
class Street:
    """The street scene: the LiDAR scene and what planting scatterers needs.

    Attributes
    ----------
    scene : make_delft.Scene
        Points, classes, truth facets and the truth JSON (``buildings``: the houses).
    facets : tuple of Facet
        In ``facet_id`` order.
    parts : tuple of make_delft.Part
        Every solid (house walls and roofs, furniture): the occluders of the radar.
    footprints : tuple of shapely.Polygon
        Wall outlines, by object id.
    roof_outlines : tuple of shapely.Polygon
        Roof outlines (overhang included), by object id.
    ground : GroundPlane
        The road level.
    """

    scene: Scene
    facets: tuple[Facet, ...]
    parts: tuple[Part, ...]
    footprints: tuple[Polygon, ...]
    roof_outlines: tuple[Polygon, ...]
    ground: GroundPlane


def _ring(points: np.ndarray) -> list[list[float]]:
    return make_delft._ring(points)


def build_street(seed: int = DEFAULT_SEED, overhang_m: float = OVERHANG_M) -> Street:
    """The street scene (see the module doc), deterministic for ``seed``; the roofs
    overhang the street and back walls by ``overhang_m`` (0: not at all).

    Examples
    --------
    >>> street = build_street()
    >>> sorted({f["surface"] for f in street.scene.truth["facets"]})
    ['facade', 'ground', 'other', 'roof']
    """
    rng_design = np.random.default_rng([seed, 0])
    rng_points = np.random.default_rng([seed, 1])
    ground = GroundPlane(STREET_ORIGIN_RD, GROUND_NAP_M, *GROUND_SLOPE)
    plinth = GroundPlane(STREET_ORIGIN_RD, GROUND_NAP_M + CURB_HEIGHT_M, *GROUND_SLOPE)
    houses = _design_rows(rng_design)
    if not (math.isfinite(overhang_m) and 0.0 <= overhang_m <= 2.0):
        raise ValueError(f"overhang: expected 0-2 m, got {overhang_m}")
    buildings = [_house_building(k, h, plinth, overhang_m) for k, h in enumerate(houses)]
    rows = {row: [k for k, h in enumerate(houses) if h.row == row] for row in ("west", "east")}
    s_min = min(h.s0_m for h in houses) - END_MARGIN_M
    s_max = max(h.s0_m + h.width_m for h in houses) + END_MARGIN_M
    t_max = STREET_WIDTH_M / 2 + max(h.depth_m for h in houses) + YARD_MARGIN_M
    curbs = {row: _curb_line([houses[k] for k in ks], s_min, s_max) for row, ks in rows.items()}
    footprints = [orient(Polygon(b.parts[0].footprint), 1.0) for b in buildings]
    roof_outlines = [orient(Polygon(b.parts[1].footprint), 1.0) for b in buildings]

    def plan(st: np.ndarray) -> Polygon:
        return orient(Polygon(_to_rd(st[:, 0], st[:, 1])), 1.0)

    road = plan(np.vstack([curbs["west"], curbs["east"][::-1]]))
    facets: list[Facet] = [_ground_facet("road", "road", ground, road)]
    furniture: list[Furniture] = []
    for row, side in (("west", -1.0), ("east", 1.0)):
        facade_t = side * STREET_WIDTH_M / 2
        sidewalk = plan(np.vstack([[[s_min, facade_t], [s_max, facade_t]], curbs[row][::-1]]))
        yard = shapely.difference(
            plan(np.array([[s_min, facade_t], [s_max, facade_t], [s_max, side * t_max],
                           [s_min, side * t_max]])),
            shapely.union_all([footprints[k] for k in rows[row]]), grid_size=1e-6)
        facets.append(_ground_facet(f"sidewalk {row}", "sidewalk", plinth, sidewalk))
        facets.append(_ground_facet(f"yard {row}", "yard", plinth, orient(yard, 1.0)))
    for row, ks in rows.items():
        for i, k in enumerate(ks):
            neighbours = [buildings[ks[j]] for j in (i - 1, i + 1) if 0 <= j < len(ks)]
            facets += _house_facets(buildings[k], neighbours, plinth)
    for row, ks in rows.items():
        facets += _curb_facets(curbs[row], ground, road, row)
        pieces = _place_furniture(rng_design, [houses[k] for k in ks], curbs[row], s_min,
                                  s_max, plinth)
        furniture += pieces
        for piece in pieces:
            facets += _furniture_facets(piece, plinth)

    density = rng_design.uniform(*make_delft.ROOF_DENSITY_RANGE_PER_M2, len(facets))
    occluded = shapely.union_all(roof_outlines + [Polygon(p.part.footprint) for p in furniture])
    chunks, ids, classes, records = [], [], [], []
    for fid, facet in enumerate(facets):
        pts = np.empty((0, 3))
        if facet.las_class is not None:
            pts = sample_planar_polygon(rng_points, facet.polygon_uv, facet.frame,
                                        float(density[fid]), LIDAR_NOISE_SIGMA_M)
            if facet.surface == "ground":  # seen from above: nothing under roofs, furniture
                pts = pts[~shapely.contains_xy(occluded, pts[:, 0], pts[:, 1])]
        chunks.append(pts)
        ids.append(np.full(len(pts), fid, np.int32))
        classes.append(np.full(len(pts), facet.las_class or 0, np.uint8))
        poly = facet.polygon_uv
        records.append({
            "facet_id": fid, "object_id": facet.object_id, "part": facet.part,
            "surface": facet.surface, "role": facet.role,
            "normal": [float(c) for c in facet.frame.normal],
            "offset_m": float(facet.frame.offset_m),
            "polygon": _ring(facet.ring_xyz()),
            "holes": [_ring(facet.frame.to_3d(np.asarray(r.coords)[:-1]))
                      for r in poly.interiors],
            "area_m2": round(float(poly.area), 4), "n_points": len(pts),
            "point_density_per_m2": float(density[fid]) if facet.las_class is not None
            else 0.0,
            "noise_sigma_m": LIDAR_NOISE_SIGMA_M,
        })
    xyz, tid, cls = np.concatenate(chunks), np.concatenate(ids), np.concatenate(classes)
    corners = _to_rd(np.array([s_min, s_max, s_max, s_min]),
                     np.array([-t_max, -t_max, t_max, t_max]))
    bounds = [float(v) for v in (*corners.min(axis=0), *corners.max(axis=0))]
    # scan-line order as in make_delft: rows 0.5 m apart, alternating direction
    row_index = np.floor((xyz[:, 1] - bounds[1]) / make_delft.SCAN_LINE_SPACING_M).astype(np.int64)
    order = np.lexsort((np.where(row_index % 2 == 0, xyz[:, 0], -xyz[:, 0]), row_index))
    objects = [{
        "object_id": b.object_id, "name": b.name, "kind": "house", "row": h.row,
        "roof": h.roof, "width_m": h.width_m, "depth_m": h.depth_m, "eave_m": h.eave_m,
        "pitch_deg": h.pitch_deg if h.roof == "gabled" else None,
        "curb_offset_m": h.curb_offset_m,
        "footprint": _ring(np.asarray(f.exterior.coords)[:-1]),
        "roof_outline": _ring(np.asarray(r.exterior.coords)[:-1]),
    } for b, h, f, r in zip(buildings, houses, footprints, roof_outlines)]
    truth = {
        "crs": RD_NAP_CRS, "seed": int(seed), "bounds_m": bounds,
        "las_truth_dimension": make_delft.TRUTH_DIMENSION,
        "classes": {"1": "street furniture (tops)", "2": "ground (road, sidewalk, yard)",
                    "6": "building (roofs)"},
        "noise": f"Gaussian, sigma {LIDAR_NOISE_SIGMA_M} m along the normal and 0.3 sigma "
                 "in-plane, truncated at 4 sigma",
        "street": {"origin_rd_m": list(STREET_ORIGIN_RD), "azimuth_deg": STREET_AZIMUTH_DEG,
                   "width_m": STREET_WIDTH_M, "overhang_m": overhang_m,
                   "curb_height_m": CURB_HEIGHT_M, "road_nap_m_at_origin": GROUND_NAP_M,
                   "facing_the_sensor": "west row street facades, east row back facades"},
        "objects": objects,
        "footprints": [{"object_id": b.object_id,
                        "polygon": [r[:2] for r in _ring(np.asarray(f.exterior.coords)[:-1])]}
                       for b, f in zip(buildings, footprints)],
        "furniture": [{"kind": p.kind, "footprint": _ring(p.part.footprint)} for p in furniture],
        "facets": records,
    }
    parts = tuple(p for b in buildings for p in b.parts) + tuple(p.part for p in furniture)
    return Street(Scene(xyz[order], cls[order], tid[order], truth, tuple(buildings)),
                  tuple(facets), parts, tuple(footprints), tuple(roof_outlines), ground)


# --------------------------------------------------------------------------- scatterers


@dataclass(frozen=True)
class PlantedScatterers:
    """Planted PS: ``ids`` (N,), ``kind`` (N,), ``facet_id`` (N,), ``object_id`` (N,),
    ``true_xyz`` (N, 3) m, ``xyz`` (N, 3) m observed, ``cov`` (N, 3, 3) m² (RD New + NAP
    axes), ``scr_db`` (N,), ``sigma_rac_m`` (N, 3): σ range, azimuth, cross range."""

    ids: tuple[str, ...]
    kind: np.ndarray
    facet_id: np.ndarray
    object_id: np.ndarray
    true_xyz: np.ndarray
    xyz: np.ndarray
    cov: np.ndarray
    scr_db: np.ndarray
    sigma_rac_m: np.ndarray


def _facing_cos(facet: Facet, u: np.ndarray) -> float:
    return float(facet.frame.normal @ u)


def _eave_edges(facet: Facet, footprint: Polygon, overhang_m: float
                ) -> list[tuple[np.ndarray, np.ndarray]]:
    """Edges (p0, p1) of a roof facet's ring that run along its eave: level, along the
    street (the street and back sides: the party walls have no eaves), both ends and the
    middle ``overhang_m`` outside the wall outline (on it, without overhang)."""
    ring = facet.ring_xyz()
    along = _street_axes()[0]
    out = []
    for p0, p1 in zip(ring, np.roll(ring, -1, axis=0)):
        probes = shapely.points(np.array([p0[:2], p1[:2], (p0[:2] + p1[:2]) / 2]))
        direction = (p1[:2] - p0[:2]) / max(float(np.linalg.norm(p1[:2] - p0[:2])), 1e-12)
        if (not shapely.contains(footprint, probes).any()  # not the ridge, inside
                and np.allclose(shapely.distance(footprint.exterior, probes), overhang_m,
                                atol=1e-6)
                and abs(p0[2] - p1[2]) < 1e-6 and abs(float(direction @ along)) > 0.99):
            out.append((p0, p1))
    return out


def _candidates(street: Street, kind: str, rng: np.random.Generator, u: np.ndarray,
                count: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``count`` candidate PS of ``kind``: (facet ids (M,), points (M, 3) m, visibility
    probes (M, 3) m), before the visibility test."""
    facets = street.facets
    walls = shapely.union_all(street.footprints)
    fids, points, probes = [], [], []

    def pick(pool: list[int], weights: list[float]) -> int:
        w = np.asarray(weights, dtype=float)
        return pool[int(rng.choice(len(pool), p=w / w.sum()))]

    if kind in ("dihedral", "facade", "roof", "ground", "curb"):
        role = {"dihedral": "wall", "facade": "wall", "roof": "roof", "ground": "road",
                "curb": "curb"}[kind]
        minimum = PS_FACING_COS if kind in ("dihedral", "facade", "curb") else \
            radar_shadow.FACING_COS
        pool = [k for k, f in enumerate(facets) if f.role == role
                and _facing_cos(f, u) > minimum]
        weights = [facets[k].polygon_uv.area * _facing_cos(facets[k], u) for k in pool]
        if kind in ("dihedral", "curb"):  # along the foot: weight by length
            weights = [facets[k].polygon_uv.length for k in pool]
        for _ in range(50 * count):
            if len(points) == count:
                break
            k = pick(pool, weights)
            f = facets[k]
            inner = f.polygon_uv.buffer(-PS_EDGE_MARGIN_M) if kind not in ("dihedral", "curb") \
                else f.polygon_uv
            if inner.is_empty:
                continue
            u0, v0, u1, v1 = inner.bounds
            if kind in ("dihedral", "curb"):
                a = rng.uniform(u0 + PS_EDGE_MARGIN_M, u1 - PS_EDGE_MARGIN_M)
                p = f.frame.to_3d(np.array([a, 0.0]))  # frame.u is horizontal on walls
                p[2] = float(f.foot.z(p[0], p[1])) + FOOT_HEIGHT_M
            else:
                p = f.frame.to_3d(np.array([rng.uniform(u0, u1), rng.uniform(v0, v1)]))
            if not shapely.contains_xy(f.polygon_uv, *f.frame.to_2d(p)) or \
                    (kind != "dihedral" and kind != "curb"
                     and not shapely.contains_xy(inner, *f.frame.to_2d(p))):
                continue
            if kind == "facade" and not (float(f.foot.z(p[0], p[1])) + 1.0 <= p[2] <= f.top_m):
                continue
            if kind == "ground" and shapely.distance(walls, shapely.Point(p[:2])) \
                    <= GROUND_PS_WALL_DISTANCE_M:
                continue
            fids.append(k)
            points.append(p)
            probes.append(p + FOOT_PROBE_M * f.frame.normal)
    elif kind == "eave":
        pool, edges = [], []
        for k, f in enumerate(facets):
            if f.role == "roof" and _facing_cos(f, u) > radar_shadow.FACING_COS:
                for edge in _eave_edges(f, street.footprints[f.object_id],
                                        street.scene.truth["street"]["overhang_m"]):
                    pool.append(k)
                    edges.append(edge)
        lengths = [float(np.linalg.norm(e[1] - e[0])) for e in edges]
        for _ in range(count):
            j = int(rng.choice(len(edges), p=np.asarray(lengths) / sum(lengths)))
            p0, p1 = edges[j]
            a = rng.uniform(PS_EDGE_MARGIN_M, lengths[j] - PS_EDGE_MARGIN_M) / lengths[j]
            p = p0 + a * (p1 - p0)
            fids.append(pool[j])
            points.append(p)
            probes.append(p + FOOT_PROBE_M * facets[pool[j]].frame.normal)
    elif kind == "furniture":
        for k, f in enumerate(facets):
            if f.role != "furniture side" or _facing_cos(f, u) <= PS_FACING_COS:
                continue
            u0, _, u1, _ = f.polygon_uv.bounds
            spots = [0.25, 0.5, 0.75] if f.part == "bench" else [0.5]
            for a in spots:
                p = f.frame.to_3d(np.array([u0 + a * (u1 - u0), 0.0]))
                heights = [float(f.foot.z(p[0], p[1])) + FOOT_HEIGHT_M]
                if f.part == LAMP_POST[0]:
                    heights.append(f.top_m - 0.3)
                for z in heights:
                    q = np.array([p[0], p[1], z])
                    fids.append(k)
                    points.append(q)
                    probes.append(q + FOOT_PROBE_M * f.frame.normal)
    else:
        raise ValueError(f"unknown PS kind {kind!r}; expected one of {', '.join(PS_KINDS)}")
    return (np.array(fids, dtype=np.int64), np.array(points).reshape(-1, 3),
            np.array(probes).reshape(-1, 3))


def plant_scatterers(street: Street, seed: int = DEFAULT_SEED) -> PlantedScatterers:
    """PS of every kind where the radar sees them, with noise from their covariance.

    Candidates of each kind are drawn (from ``default_rng([seed, 2])``) in 3x the wanted
    number, tested with ``radar_shadow`` (facing and not shadowed by any part), and the
    first :data:`PS_COUNTS` visible ones are kept; then all are shuffled and numbered
    ``S001 …``.  SCR, sigmas and noise come from ``default_rng([seed, 3])``.
    """
    from pcassoc.sar.cross_range import (
        cross_range_from_height,
        cross_range_sigma_m,
        phase_sigma_rad,
        scr_from_db,
    )
    from pcassoc.sar.peak import peak_position_sigma_px

    rng = np.random.default_rng([seed, 2])
    u = toward_sensor()
    kinds, fids, points = [], [], []
    for kind, wanted in PS_COUNTS.items():
        fid, xyz, probe = _candidates(street, kind, rng, u, 3 * wanted)
        normals = np.array([street.facets[k].frame.normal for k in fid]).reshape(-1, 3)
        seen = radar_shadow.facing(normals, u) & ~radar_shadow.shadowed(street.parts, probe, u)
        keep = np.flatnonzero(seen)[:wanted]
        kinds += [kind] * len(keep)
        fids.append(fid[keep])
        points.append(xyz[keep])
    order = rng.permutation(len(kinds))
    kind = np.array(kinds, dtype=object)[order]
    fid = np.concatenate(fids)[order]
    true_xyz = np.concatenate(points)[order]
    n = len(kind)

    rng_noise = np.random.default_rng([seed, 3])
    scr_db = np.where(kind == "dihedral", rng_noise.uniform(*DIHEDRAL_SCR_DB_RANGE, n),
                      rng_noise.uniform(*SCR_DB_RANGE, n)).round(2)
    sigma_px = np.asarray(peak_position_sigma_px(scr_db, PEAK_OVERSAMPLE))
    cross0 = cross_range_from_height(true_xyz[:, 2] - GROUND_NAP_M, INCIDENCE_DEG)
    sigma_c = cross_range_sigma_m(
        cross0, slant_range_m(), make_asar_experiment.PS_BASELINE_M,
        make_asar_experiment.WAVELENGTH_M, phase_sigma_rad(scr_from_db(scr_db)),
        make_asar_experiment.PS_BASELINE_SIGMA_M,
        make_asar_experiment.PS_REFERENCE_HEIGHT_SIGMA_M, INCIDENCE_DEG).total_m
    sigma = np.column_stack([sigma_px * RANGE_SPACING_M, sigma_px * AZIMUTH_SPACING_M, sigma_c])
    axes = radar_axes()
    scaled = axes[None, :, :] * sigma[:, None, :]                  # (N, 3, 3) J diag(σ)
    cov = np.round(scaled @ np.swapaxes(scaled, 1, 2), 8)
    noise = np.einsum("nij,nj->ni", scaled, rng_noise.standard_normal((n, 3)))
    object_id = np.array([street.facets[k].object_id for k in fid], dtype=np.int64)
    return PlantedScatterers(
        ids=tuple(f"S{k + 1:03d}" for k in range(n)), kind=kind, facet_id=fid,
        object_id=object_id, true_xyz=true_xyz.round(4), xyz=(true_xyz + noise).round(4),
        cov=cov, scr_db=scr_db, sigma_rac_m=sigma.round(4))


# --------------------------------------------------------------------------- files


@dataclass(frozen=True)
class StreetPaths:
    """Files written by :func:`write_street`."""

    lidar: Path
    truth: Path
    ps: Path
    footprints: Path


def _write_ps_csv(ps: PlantedScatterers, path: Path) -> Path:
    """The PS table (:data:`PS_COLUMNS`) with pyarrow."""
    import pyarrow as pa
    import pyarrow.csv as pa_csv

    c = ps.cov
    columns = {
        "id": list(ps.ids), "x": ps.xyz[:, 0], "y": ps.xyz[:, 1], "z": ps.xyz[:, 2],
        "cxx": c[:, 0, 0], "cxy": c[:, 0, 1], "cxz": c[:, 0, 2], "cyy": c[:, 1, 1],
        "cyz": c[:, 1, 2], "czz": c[:, 2, 2],
        "incidence_deg": np.full(len(ps.ids), INCIDENCE_DEG),
        "heading_deg": np.full(len(ps.ids), HEADING_DEG),
        "truth_object": ps.object_id, "truth_facet": ps.facet_id,
        "truth_kind": ps.kind.astype(str).tolist(),
        "true_x": ps.true_xyz[:, 0], "true_y": ps.true_xyz[:, 1], "true_z": ps.true_xyz[:, 2],
    }
    table = pa.table({name: columns[name] for name in PS_COLUMNS})
    pa_csv.write_csv(table, path, pa_csv.WriteOptions(quoting_style="needed"))
    return path


def footprints_geojson(truth: dict[str, Any]) -> dict[str, Any]:
    """The ``footprints`` of a street truth as a GeoJSON FeatureCollection in EPSG:7415
    (named in a ``crs`` member), one closed counter-clockwise Polygon per house."""
    return {
        "type": "FeatureCollection",
        "name": "street_footprints",
        "crs": {"type": "name", "properties": {"name": "urn:ogc:def:crs:EPSG::7415"}},
        "features": [{
            "type": "Feature",
            "properties": {"object_id": f["object_id"]},
            "geometry": {"type": "Polygon", "coordinates": [f["polygon"] + f["polygon"][:1]]},
        } for f in truth["footprints"]],
    }


def write_street(street: Street, ps: PlantedScatterers, outdir: str | Path) -> StreetPaths:
    """Write ``street_lidar.laz``, ``truth.json`` (with a ``ps`` record per scatterer),
    ``ps_street.csv`` and ``footprints.geojson`` into ``outdir``, byte-deterministic."""
    out = Path(outdir)
    truth = dict(street.scene.truth)
    truth["ps"] = {
        "geometry": {"heading_deg": HEADING_DEG, "incidence_deg": INCIDENCE_DEG,
                     "look": "right",
                     "toward_sensor_rd_unit": [round(float(v), 6) for v in toward_sensor()],
                     "range_spacing_m": round(RANGE_SPACING_M, 4),
                     "azimuth_spacing_m": round(AZIMUTH_SPACING_M, 4),
                     "slant_range_m": round(slant_range_m(), 1)},
        "visible_if": "facet normal . toward_sensor > 0 and the ray from the point (feet: "
                      f"{FOOT_PROBE_M} m in front of the face) through no part "
                      "(samples/radar_shadow.py)",
        "counts": {k: int((ps.kind == k).sum()) for k in PS_KINDS},
        "scatterers": [{"id": i, "kind": str(k), "facet_id": int(f), "scr_db": float(s),
                        "sigma_r_m": float(r[0]), "sigma_a_m": float(r[1]),
                        "sigma_c_m": float(r[2])}
                       for i, k, f, s, r in zip(ps.ids, ps.kind, ps.facet_id, ps.scr_db,
                                                ps.sigma_rac_m)],
    }
    scene = Scene(street.scene.xyz, street.scene.classification, street.scene.truth_facet,
                  truth, street.scene.buildings)
    paths = make_delft.write_scene(scene, out, stem="street")
    ps_path = _write_ps_csv(ps, out / "ps_street.csv")
    geojson = out / "footprints.geojson"
    geojson.write_text(json.dumps(footprints_geojson(truth), indent=1) + "\n")
    return StreetPaths(paths.lidar, paths.truth, ps_path, geojson)


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``python samples/make_street.py OUTDIR [--seed N] [--overhang M]``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("outdir", type=Path, help="folder for the four files")
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED)
    parser.add_argument("--overhang", type=float, default=OVERHANG_M,
                        help=f"roof overhang over the street and back walls, metres "
                             f"(default {OVERHANG_M})")
    args = parser.parse_args(argv)
    street = build_street(args.seed, args.overhang)
    ps = plant_scatterers(street, args.seed)
    paths = write_street(street, ps, args.outdir)
    counts = {k: int((ps.kind == k).sum()) for k in PS_KINDS}
    median = np.median(ps.sigma_rac_m, axis=0)
    print(f"{len(street.scene.xyz)} points, {len(street.footprints)} houses, "
          f"{len(street.facets)} facets; {len(ps.ids)} PS {counts}; median sigma "
          f"range {median[0]:.2f} m, azimuth {median[1]:.2f} m, cross range {median[2]:.2f} m")
    for path in (paths.lidar, paths.truth, paths.ps, paths.footprints):
        print(f"wrote {path} ({path.stat().st_size / 1e3:.0f} kB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
