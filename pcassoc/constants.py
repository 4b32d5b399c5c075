"""Named constants shared across pcassoc: frames, LAS classes, surface kinds."""

from __future__ import annotations

from enum import IntEnum

#: Earth-centred, Earth-fixed Cartesian frame (WGS84 / ITRF realisation), metres.
ECEF_CRS = "EPSG:4978"
#: Geographic 3-D WGS84 (lon, lat, ellipsoidal height); RFC 7946 GeoJSON uses it.
WGS84_3D_CRS = "EPSG:4979"
#: Dutch RD New + NAP height, the frame of AHN tiles (which carry no CRS record).
RD_NAP_CRS = "EPSG:7415"

#: ASPRS LAS classification codes used by pcassoc.
LAS_CLASS_GROUND = 2
LAS_CLASS_BUILDING = 6

#: Speed of light in vacuum, m/s (exact).
SPEED_OF_LIGHT_M_S = 299_792_458.0

#: Default 1-sigma LiDAR point precision (the paper's value), metres.
DEFAULT_LIDAR_SIGMA_M = 0.1
#: Probability of the χ²₃ Mahalanobis gate a scatterer's candidates must pass by default.
DEFAULT_GATE_PROBABILITY = 0.999

#: rankings of the gated candidates (pcassoc.association.link), in their kernel codes' order
LINK_METHODS = ("bhattacharyya", "mahalanobis", "euclidean", "look")
#: what a link decides first: the gate's most probable object, or the best candidate
LINK_DECISIONS = ("object", "candidate")
#: the object decision's priors over surfaces: every square metre alike, or estimated
SURFACE_PRIORS = ("area", "estimated")
#: formats of scatterer tables and PS products (pcassoc.sar.ps_products)
PS_FORMATS = ("auto", "pcassoc", "depsi", "egms", "mapped")
#: the formats the links can be written in (pcassoc.export.links.write_links), and those
#: written unless the run names its own
LINK_FORMATS = ("csv", "geojson", "parquet", "gpkg", "ply", "ellipsoids")
DEFAULT_LINK_FORMATS = ("csv", "geojson", "parquet", "ply", "ellipsoids")
#: picture formats (pcassoc.plot.figures), chosen by the file suffix
PLOT_FORMATS = ("png", "svg")
#: default grid spacing of the member points sampled on city-model surfaces, metres
#: (pcassoc.facets.surfaces)
DEFAULT_MODEL_SPACING_M = 0.5
#: default 1-sigma accuracy of a city-model surface, metres (pcassoc.facets.surfaces)
DEFAULT_MODEL_SIGMA_M = 0.3


class Surface(IntEnum):
    """Kind of surface a facet represents (stored as a small integer code)."""

    OTHER = 0
    GROUND = 1
    ROOF = 2
    FACADE = 3
    #: the wall–ground junction: ground at a wall's foot and the wall's lowest strip,
    #: where the double bounce is (candidates only; it belongs to the wall's building)
    DIHEDRAL = 4
    #: the foot of a step in the ground (a curb): the street's own double bounce
    #: (candidates only; pcassoc.association.curbs)
    CURB = 5

    @property
    def label(self) -> str:
        """Lower-case name used in CSV and GeoJSON outputs."""
        return self.name.lower()

#: scipy cKDTree build options: unbalanced, uncompacted trees with 32-point leaves build
#: 3.2× faster than the defaults on 24 M LiDAR points here and query as fast (same results)
KDTREE_OPTIONS = {"leafsize": 32, "balanced_tree": False, "compact_nodes": False}
