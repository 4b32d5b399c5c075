import numpy as np
import pyproj
import pytest

from pcassoc.errors import CrsError
from pcassoc.geodesy.ecef import geodetic_to_ecef
from pcassoc.geodesy.frames import ecef_to_crs, is_plate_fixed_european
from pcassoc.geodesy.plate import itrf_to_etrf

DELFT = geodetic_to_ecef(4.3603, 52.0105, 48.5)


def test_rd_nap_output_applies_plate_motion():
    q = np.eye(3)[None] * 0.01
    rd, _ = ecef_to_crs(DELFT, q, pyproj.CRS("EPSG:7415"), 2007.15)
    # the same point taken as ETRS89 directly (no plate motion) is ≈ 0.45 m away
    x, y, z = pyproj.Transformer.from_crs("EPSG:4936", "EPSG:7415", always_xy=True).transform(
        *DELFT.T)
    shift = np.hypot(rd[0, 0] - x[0], rd[0, 1] - y[0])
    assert 0.35 < shift < 0.55
    etrf = itrf_to_etrf(DELFT, 2007.15)
    x2, y2, _ = pyproj.Transformer.from_crs("EPSG:4936", "EPSG:7415", always_xy=True).transform(
        *etrf.T)
    assert rd[0, 0] == pytest.approx(x2[0], abs=1e-6) and rd[0, 1] == pytest.approx(y2[0], abs=1e-6)


def test_covariance_follows_the_frame_change():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(3, 3))
    q = (a @ a.T)[None] * 0.01
    for code in ("EPSG:7415", "EPSG:4978", "EPSG:32631"):
        _, cov = ecef_to_crs(DELFT, q, pyproj.CRS(code), 2007.15)
        np.testing.assert_allclose(cov, np.swapaxes(cov, 1, 2), atol=1e-15)
        # conformal map projections and rotations keep the ellipsoid's size to ~1e-3
        np.testing.assert_allclose(np.linalg.eigvalsh(cov[0]), np.linalg.eigvalsh(q[0]),
                                   rtol=2e-3)


def test_geographic_output_is_refused_and_european_detection():
    with pytest.raises(CrsError, match="projected CRS in metres"):
        ecef_to_crs(DELFT, np.eye(3)[None], pyproj.CRS("EPSG:4326"), 2007.0)
    assert is_plate_fixed_european(pyproj.CRS("EPSG:7415"))
    assert is_plate_fixed_european(pyproj.CRS("EPSG:25831"))
    assert not is_plate_fixed_european(pyproj.CRS("EPSG:32631"))


def test_plate_frame_can_be_forced():
    q = np.eye(3)[None] * 0.01
    utm = pyproj.CRS("EPSG:25831")  # ETRS89 / UTM 31N: recognised, plate motion applied
    auto, _ = ecef_to_crs(DELFT, q, utm, 2007.15)
    itrf, _ = ecef_to_crs(DELFT, q, utm, 2007.15, plate_frame="ITRF")
    forced, _ = ecef_to_crs(DELFT, q, pyproj.CRS("EPSG:32631"), 2007.15, plate_frame="ETRF2000")
    assert 0.35 < np.hypot(*(auto - itrf)[0, :2]) < 0.55
    np.testing.assert_allclose(forced[0, :2], auto[0, :2], atol=0.01)
    with pytest.raises(CrsError, match="plate frame"):
        ecef_to_crs(DELFT, q, utm, 2007.15, plate_frame="NUVEL")
