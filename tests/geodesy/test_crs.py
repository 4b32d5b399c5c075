"""CRS parsing, the projected-CRS rule, accurate-only cached transformers and to_wgs84."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pyproj
import pytest

from pcassoc.errors import CrsError, InputError
from pcassoc.geodesy.crs import crs_from_user_input, require_projected, to_wgs84, transformer

RD = pyproj.CRS("EPSG:28992")
RD_NAP = pyproj.CRS("EPSG:7415")
UTM31 = pyproj.CRS("EPSG:32631")
#: The NSGI grids PROJ needs for an accurate RD New + NAP -> WGS84 (RDNAPTRANS 2018).
NSGI_GRIDS = ("nl_nsgi_rdtrans2018.tif", "nl_nsgi_nlgeo2018.tif")


def _nsgi_grids_reachable() -> bool:
    """True when PROJ could do RD + NAP accurately (network on, or the grids installed)."""
    if pyproj.network.is_network_enabled():
        return True
    folders = [Path(pyproj.datadir.get_data_dir()), Path(pyproj.datadir.get_user_data_dir())]
    folders += [Path(p) for p in os.environ.get("PROJ_DATA", "").split(os.pathsep) if p]
    return any((folder / grid).exists() for folder in folders for grid in NSGI_GRIDS)


# ---------------------------------------------------------------- crs_from_user_input

@pytest.mark.parametrize("value", ["EPSG:28992", "epsg:28992", RD.to_wkt(), RD.to_json()])
def test_crs_from_user_input_parses(value):
    assert crs_from_user_input(value).equals(RD)


def test_crs_from_user_input_passes_a_crs_through():
    assert crs_from_user_input(RD_NAP) is RD_NAP


@pytest.mark.parametrize("value", ["NOTACRS", "EPSG:999999", "", 12.5, None])
def test_crs_from_user_input_garbage_names_where(value):
    with pytest.raises(CrsError, match=r"^--lidar-crs: ") as caught:
        crs_from_user_input(value, where="--lidar-crs")
    assert isinstance(caught.value, InputError) and isinstance(caught.value, ValueError)


# ---------------------------------------------------------------- require_projected

def test_require_projected_refuses_geographic():
    with pytest.raises(CrsError, match="geographic") as caught:
        require_projected(pyproj.CRS("EPSG:4326"), "tile.laz")
    assert "tile.laz" in str(caught.value)


@pytest.mark.parametrize("crs", [RD, RD_NAP, UTM31, UTM31.to_3d()],
                         ids=["rd", "rd+nap compound", "utm", "utm 3d"])
def test_require_projected_accepts_projected(crs):
    require_projected(crs, "tile.laz")


# ---------------------------------------------------------------- transformer

def test_transformer_refuses_a_ballpark_route():
    # NAD83(HARN) -> NAD83 needs NOAA grids that are not available offline: PROJ offers a
    # ballpark (about 1 m off), which pcassoc refuses rather than applies
    with pytest.raises(CrsError, match="ballpark"):
        transformer(pyproj.CRS("EPSG:2994"), pyproj.CRS("EPSG:26910"))


def test_rd_nap_route_uses_the_shipped_nsgi_grids():
    route = transformer(RD_NAP, pyproj.CRS("EPSG:4979"))
    assert "ballpark" not in route.description.lower()
    assert "Amersfoort to ETRS89 (9)" in route.description
    assert "ETRS89 to NAP height (2)" in route.description


def test_accurate_transformer_round_trips():
    forward = transformer(UTM31, pyproj.CRS("EPSG:4326"))
    backward = transformer(pyproj.CRS("EPSG:4326"), UTM31)
    x = np.array([500000.0, 612345.678, 400000.0])
    y = np.array([5800000.0, 5712345.678, 5900000.0])
    lon, lat = forward.transform(x, y)
    # always_xy: longitude first, near the zone's central meridian 3° E
    np.testing.assert_allclose(lon[0], 3.0, atol=1e-12)
    assert (np.abs(lon - 3.0) < 3.0).all() and (np.abs(lat - 52.0) < 1.5).all()
    x_back, y_back = backward.transform(lon, lat)
    np.testing.assert_allclose(x_back, x, rtol=0, atol=1e-6)
    np.testing.assert_allclose(y_back, y, rtol=0, atol=1e-6)
    x_inv, y_inv = forward.transform(lon, lat, direction="INVERSE")
    np.testing.assert_allclose(x_inv, x, rtol=0, atol=1e-6)
    np.testing.assert_allclose(y_inv, y, rtol=0, atol=1e-6)


def test_transformers_are_cached_for_equal_crss():
    first = transformer(pyproj.CRS("EPSG:32631"), pyproj.CRS("EPSG:4326"))
    second = transformer(pyproj.CRS.from_wkt(UTM31.to_wkt()), pyproj.CRS("EPSG:4326"))
    assert first is second
    assert transformer(RD, pyproj.CRS("EPSG:4326")) is not first


# ---------------------------------------------------------------- to_wgs84

def test_to_wgs84_rd_nap_gives_ellipsoidal_heights():
    xyz = np.array([[84500.0, 447400.0, 5.0], [84510.0, 447410.0, 30.0]])
    lonlat, height = to_wgs84(xyz, RD_NAP)
    # Delft: lon 4.36° E, lat 52.01° N; the quasi-geoid lies ≈ 43.5 m above the ellipsoid
    np.testing.assert_allclose(lonlat[0], [4.36032, 52.01048], atol=1e-5)
    np.testing.assert_allclose(height - xyz[:, 2], 43.505, atol=0.01)


def test_to_wgs84_of_a_3d_utm_keeps_ellipsoidal_heights():
    crs = UTM31.to_3d()
    xyz = np.array([[500000.0, 5800000.0, 5.0], [500100.0, 5800100.0, 17.5],
                    [499900.0, 5799900.0, -3.25]])
    lonlat, height = to_wgs84(xyz, crs)
    assert height is not None
    # WGS 84 / UTM over the WGS 84 ellipsoid: the height does not change
    np.testing.assert_allclose(height, xyz[:, 2], rtol=0, atol=1e-9)
    np.testing.assert_allclose(lonlat[0], [3.0, 52.35], atol=0.01)
    lonlat_2d, none = to_wgs84(xyz, UTM31)
    assert none is None
    np.testing.assert_allclose(lonlat_2d, lonlat, rtol=0, atol=1e-12)
