"""Plate motion: ITRF2014 → ETRF2000 with PROJ's time-dependent Helmert."""

from __future__ import annotations

import datetime as dt

import numpy as np
import pytest

from pcassoc.errors import CrsError, InputError
from pcassoc.geodesy.ecef import geodetic_to_ecef
from pcassoc.geodesy.enu import enu_rotation
from pcassoc.geodesy.plate import (
    GEOCENTRIC_FRAME_EPSG,
    epoch_year,
    itrf_to_etrf,
    plate_velocity_enu_m_per_yr,
)

DELFT = (4.36, 52.01)


@pytest.fixture(scope="module")
def delft_xyz() -> np.ndarray:
    return geodetic_to_ecef(*DELFT, 0.0)


def _shift_enu(xyz: np.ndarray, year: float, **frames: str) -> np.ndarray:
    return enu_rotation(*DELFT)[0] @ (itrf_to_etrf(xyz, year, **frames) - xyz)[0]


def test_epsg_codes_are_the_geocentric_frames():
    import pyproj

    for name, code in GEOCENTRIC_FRAME_EPSG.items():
        crs = pyproj.CRS.from_epsg(code)
        assert crs.is_geocentric
        assert crs.name == name
    assert (GEOCENTRIC_FRAME_EPSG["ITRF2014"], GEOCENTRIC_FRAME_EPSG["ETRF2000"]) == (7789, 7930)
    assert GEOCENTRIC_FRAME_EPSG["ITRF2008"] == 5332


def test_shift_at_delft_in_2007_is_decimetres(delft_xyz):
    shift = _shift_enu(delft_xyz, 2007.0)
    horizontal = float(np.hypot(shift[0], shift[1]))
    print(f"ITRF2014 -> ETRF2000 at Delft, 2007.0: ENU {np.round(shift, 4)} m, "
          f"|horizontal| = {horizontal:.3f} m")
    assert 0.4 < float(np.linalg.norm(shift)) < 0.6
    assert abs(shift[2]) < 0.02  # the plate moves horizontally
    # ETRF lags behind the plate's ITRF motion (north-east): the shift points south-west
    assert shift[0] < 0 and shift[1] < 0


def test_frames_nearly_coincide_at_1989_not_2000(delft_xyz):
    # ETRFyy = ITRFyy at 1989.0 (EUREF), up to ETRF2000's (54, 51, −48) mm translation
    # from ITRF2000 and the few cm between ITRF2014 and ITRF2000
    at_1989 = float(np.linalg.norm(_shift_enu(delft_xyz, 1989.0)))
    at_2000 = float(np.linalg.norm(_shift_enu(delft_xyz, 2000.0)))
    print(f"|shift| at 1989.0 = {at_1989:.3f} m, at 2000.0 = {at_2000:.3f} m")
    assert at_1989 < 0.1
    assert 0.2 < at_2000 < 0.35  # eleven years of ≈ 2.4 cm/yr


def test_time_dependence_is_linear(delft_xyz):
    years = np.array([1995.0, 2000.0, 2005.0, 2010.0, 2015.0, 2020.0])
    shifts = np.stack([itrf_to_etrf(delft_xyz, y)[0] for y in years]) - delft_xyz
    slope, intercept = np.polyfit(years, shifts, 1)
    residual = shifts - (np.outer(years, slope) + intercept)
    assert np.abs(residual).max() < 1e-6
    assert float(np.linalg.norm(slope)) == pytest.approx(0.024, abs=0.005)


def test_per_point_epochs_match_scalar_epochs(delft_xyz):
    xyz = np.repeat(delft_xyz, 3, axis=0)
    years = np.array([2003.5, 2007.0, 2012.25])
    together = itrf_to_etrf(xyz, years)
    for k, year in enumerate(years):
        np.testing.assert_allclose(together[k], itrf_to_etrf(delft_xyz, year)[0], atol=1e-9)


def test_plate_velocity_in_the_netherlands():
    lon = np.array([4.36, 5.0, 6.5, 3.6])
    lat = np.array([52.01, 52.5, 53.2, 51.4])
    v = plate_velocity_enu_m_per_yr(lon, lat)
    speed = np.hypot(v[:, 0], v[:, 1])
    print(f"Eurasia in ITRF2014 at Delft: {np.round(v[0] * 1000, 2)} mm/yr (E, N, U), "
          f"{speed[0] * 100:.2f} cm/yr horizontal")
    np.testing.assert_allclose(speed, 0.025, atol=0.005)
    assert (v[:, 0] > 0).all() and (v[:, 1] > 0).all()  # north-east
    assert np.abs(v[:, 2]).max() < 0.002


def test_velocity_is_the_rate_of_the_shift(delft_xyz):
    # the ITRF velocity of a plate-fixed point: minus the rate of the ITRF→ETRF shift
    v = plate_velocity_enu_m_per_yr(*DELFT, epoch_year=2010.0)[0]
    rate = _shift_enu(delft_xyz, 2011.0) - _shift_enu(delft_xyz, 2010.0)
    np.testing.assert_allclose(v, -rate, atol=1e-5)


@pytest.mark.parametrize("year", [1995.0, 2007.0, 2021.3])
def test_round_trip_closes(delft_xyz, year):
    forward = itrf_to_etrf(delft_xyz, year)
    back = itrf_to_etrf(forward, year, source="ETRF2000", target="ITRF2014")
    assert np.abs(back - delft_xyz).max() < 1e-3
    assert np.abs(back - delft_xyz).max() < 1e-6  # in fact exact to numerical precision


def test_other_frames_and_epsg_input(delft_xyz):
    by_name = itrf_to_etrf(delft_xyz, 2007.0, source="ITRF2008", target="ETRF2000")
    by_code = itrf_to_etrf(delft_xyz, 2007.0, source="EPSG:5332", target="EPSG:7930")
    np.testing.assert_allclose(by_name, by_code, atol=1e-9)
    # ITRF2008 and ITRF2014 differ by millimetres, so their ETRF2000 results nearly agree
    np.testing.assert_allclose(by_name, itrf_to_etrf(delft_xyz, 2007.0), atol=0.02)


def test_ensembles_and_non_geocentric_frames_are_refused(delft_xyz):
    with pytest.raises(CrsError, match="ensemble"):
        itrf_to_etrf(delft_xyz, 2007.0, target="EPSG:4936")  # ETRS89 (ensemble)
    with pytest.raises(CrsError, match="geocentric"):
        itrf_to_etrf(delft_xyz, 2007.0, target="EPSG:7931")  # ETRF2000 geographic 3-D
    with pytest.raises(CrsError):
        itrf_to_etrf(delft_xyz, 2007.0, target="not a frame")


@pytest.mark.parametrize(
    ("xyz", "year", "message"),
    [
        (np.zeros((2, 2)), 2007.0, "shape"),
        (np.full((1, 3), np.nan), 2007.0, "non-finite"),
        (np.ones((1, 3)) * 6.4e6, 1.2e9, "decimal years"),
        (np.ones((2, 3)) * 6.4e6, [2007.0, 2008.0, 2009.0], "epoch_year"),
    ],
)
def test_bad_inputs(xyz, year, message):
    with pytest.raises(InputError, match=message):
        itrf_to_etrf(xyz, year)


@pytest.mark.parametrize(
    ("epoch", "expected"),
    [
        (np.datetime64("2007-01-01"), 2007.0),
        (np.datetime64("2007-07-02T12:00"), 2007.5),          # 365-day year
        (np.datetime64("2008-07-02T00:00"), 2008.5),          # 366-day year
        (dt.datetime(2007, 2, 21), 2007 + 51 / 365),
        (dt.datetime(2007, 1, 1, 1, tzinfo=dt.timezone(dt.timedelta(hours=1))), 2007.0),
        ("2020-12-31T23:59:59", 2020 + (366 * 86400 - 1) / (366 * 86400)),
    ],
)
def test_epoch_year(epoch, expected):
    assert epoch_year(epoch) == pytest.approx(expected, abs=1e-12)
    assert isinstance(epoch_year(epoch), float)


def test_epoch_year_is_vectorised():
    times = np.array(["2000-01-01", "2010-07-02T12:00", "2024-01-01"], dtype="datetime64[ns]")
    np.testing.assert_allclose(epoch_year(times), [2000.0, 2010.5, 2024.0])
    assert epoch_year(times.reshape(3, 1)).shape == (3, 1)
    with pytest.raises(InputError, match="epoch"):
        epoch_year("not a time")
