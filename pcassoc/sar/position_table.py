"""``pcassoc position``: a radar-coordinate PS table to positions and covariances in a CRS.

For each scatterer: the correction chain (:mod:`pcassoc.sar.positioning`) gives its ECEF
position; its radar precision (σ_r, σ_a, σ_c) becomes a 3-D covariance through the
Jacobian of the actual geocoding (:func:`pcassoc.sar.covariance.jacobian_from_geocoding`);
both go to the output CRS with plate motion and the Jacobian of the frame change
(:mod:`pcassoc.geodesy.frames`).  The viewing geometry at each target (incidence, heading,
look side; :func:`pcassoc.sar.covariance.look_angles`) comes along, so that the
association step can rebuild the line of sight.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pyproj

from ..errors import InputError
from ..geodesy.ecef import ecef_to_geodetic
from ..geodesy.enu import enu_rotation
from ..geodesy.frames import ecef_to_crs
from ..geodesy.plate import epoch_year
from ..io.radar_ps import RadarScatterers
from .covariance import jacobian_from_geocoding, look_angles, radar_covariance
from .positioning import Corrections, radar_to_ecef
from .product import SarProduct
from .sensors import SensorProfile

__all__ = ["PositionedScatterers", "position_scatterers"]


@dataclass(frozen=True)
class PositionedScatterers:
    """N scatterers positioned in a CRS, with their viewing geometry and radar columns.

    Attributes
    ----------
    ids : list of N str
    xyz : (N, 3) float64
        Positions, metres in ``crs`` (a 2-D projected CRS gets ellipsoidal heights as z).
    cov : (N, 3, 3) float64
        Covariances in the axes of ``crs``, m².
    crs : pyproj.CRS
    line, pixel : (N,) float64
        Input image position.
    azimuth_time : (N,) datetime64[ns]
        Corrected zero-Doppler time.
    slant_range_m : (N,) float64
        Corrected one-way slant range, metres.
    range_shift_m, azimuth_shift_m : dict of str to (N,) float64
        How far each applied correction moved each scatterer, metres.
    extra : dict of str to (N,) str
        Input columns carried along.
    skipped : dict of str to str
        Corrections the sensor needs that the product did not allow, with the reason.
    models : dict of str to str
        What each path delay was computed from (``troposphere``, ``ionosphere``).
    incidence_deg : (N,) float64 or None
        Incidence at the target (ellipsoid normal to the direction to the sensor), degrees.
    heading_deg : (N,) float64 or None
        Heading of the orbit velocity at the target, clockwise from true (geodetic) north,
        degrees in [0, 360).  Not from the grid north of ``crs``: they differ by the
        meridian convergence.
    look_side : {"right", "left"} or None
        With the two angles, :func:`~pcassoc.sar.covariance.jacobian_from_angles` gives
        the line of sight and the Table-I covariance frame in local (east, north, up).
        :func:`position_scatterers` always fills the three; None leaves their columns
        out of the table.
    """

    ids: list[str]
    xyz: np.ndarray
    cov: np.ndarray
    crs: pyproj.CRS
    line: np.ndarray
    pixel: np.ndarray
    azimuth_time: np.ndarray
    slant_range_m: np.ndarray
    range_shift_m: dict
    azimuth_shift_m: dict
    extra: dict
    incidence_deg: np.ndarray | None = None
    heading_deg: np.ndarray | None = None
    look_side: str | None = None
    skipped: dict = field(default_factory=dict)
    models: dict = field(default_factory=dict)


def position_scatterers(
    product: SarProduct,
    scatterers: RadarScatterers,
    crs: pyproj.CRS,
    reference_height_m: float | None = None,
    corrections: Corrections = Corrections(),
    plate_frame: str = "auto",
    profile: SensorProfile | None = None,
) -> PositionedScatterers:
    """Position every scatterer of a radar table in ``crs`` (see the module doc).

    ``reference_height_m`` is the ellipsoidal height of the cross-range reference point
    in the orbit's frame (ITRF at the epoch); a ``reference_height_m`` column of the table
    takes precedence.  One of them is needed when the table gives cross range.
    ``profile`` overrides the product's sensor profile (e.g. with calibration offsets
    estimated by :func:`~pcassoc.sar.calibration.estimate_calibration`).
    ``plate_frame`` is passed to :func:`pcassoc.geodesy.frames.ecef_to_crs`.

    Examples
    --------
    The six church PS of the sample, from radar coordinates to RD New + NAP (without the
    solid-earth tide here, whose model takes seconds to load):

    >>> from pcassoc import Corrections, open_product, read_radar_ps
    >>> product = open_product("samples/asar_delft/products/asar_20070221.toml")
    >>> table = read_radar_ps("samples/asar_delft/ps_master_radar.csv")
    >>> ps = position_scatterers(product, table, pyproj.CRS("EPSG:7415"),
    ...                          corrections=Corrections(solid_earth_tide=False))
    >>> ps.ids[0], ps.xyz[0].round().tolist()  # metres, RD New + NAP
    ('PS1', [84443.0, 447448.0, 44.0])
    >>> np.sqrt(ps.cov[0].diagonal()).round(1).tolist()  # 1σ east, north, up, m
    [1.2, 0.4, 0.7]
    >>> sorted(ps.azimuth_shift_m)  # the corrections applied along track
    ['bistatic', 'calibration', 'lo_drift']
    """
    if scatterers.line is not None:
        line, pixel = scatterers.line, scatterers.pixel
    else:
        line = product.time_to_line(scatterers.azimuth_time)
        pixel = product.range_to_pixel(scatterers.slant_range_m)
    if scatterers.cross_range_m is not None:
        if scatterers.reference_height_m is not None:
            reference = scatterers.reference_height_m
        elif reference_height_m is not None:
            reference = reference_height_m
        else:
            raise InputError(
                f"{scatterers.source}: cross_range_m needs the reference point's height: a "
                "reference_height_m column or --reference-height (ellipsoidal, m)"
            )
        cross = scatterers.cross_range_m
    else:  # heights given: each scatterer on its own height, no cross-range turn
        cross, reference = np.zeros(len(line)), scatterers.height_m
    positions = radar_to_ecef(product, line, pixel, cross, reference, corrections, profile)
    jac_enu = jacobian_from_geocoding(product.orbit, positions.azimuth_time_s,
                                      positions.slant_range_m, cross, reference, product.look_side)
    cov_enu = radar_covariance(scatterers.sigma_r_m, scatterers.sigma_a_m, scatterers.sigma_c_m,
                               jac_enu)
    lon, lat, _ = ecef_to_geodetic(positions.xyz_ecef)
    rotation = enu_rotation(lon, lat)
    cov_ecef = np.swapaxes(rotation, 1, 2) @ cov_enu @ rotation
    xyz, cov = ecef_to_crs(positions.xyz_ecef, cov_ecef, crs,
                           float(epoch_year(product.first_line_time)), plate_frame)
    heading, incidence = look_angles(product.orbit, positions.azimuth_time_s, positions.xyz_ecef)
    return PositionedScatterers(
        ids=scatterers.ids, xyz=xyz, cov=cov, crs=crs, incidence_deg=incidence,
        heading_deg=heading, look_side=product.look_side, line=line, pixel=pixel,
        azimuth_time=product.orbit.datetimes(positions.azimuth_time_s),
        slant_range_m=positions.slant_range_m, range_shift_m=positions.range_shift_m,
        azimuth_shift_m=positions.azimuth_shift_m, extra=scatterers.extra,
        skipped=positions.skipped, models=positions.models,
    )
