import numpy as np

from pcassoc.geodesy.ecef import ecef_to_geodetic
from pcassoc.geodesy.enu import enu_rotation
from pcassoc.sar.covariance import jacobian_from_geometry, look_angles
from pcassoc.sar.cross_range_geocoding import geocode_with_cross_range
from pcassoc.sar.geocoding import geo2rdr, rdr2geo
from test_geocoding import _circular_orbit


def test_zero_cross_range_is_the_reference_height_and_range_is_kept():
    orbit = _circular_orbit()
    t, r = np.array([100.0, 150.0]), np.array([840e3, 860e3])
    for side in ("right", "left"):
        base = geocode_with_cross_range(orbit, t, r, np.zeros(2), 5.0, side)
        np.testing.assert_allclose(base, rdr2geo(orbit, t, r, 5.0, side), atol=1e-6)
        lifted = geocode_with_cross_range(orbit, t, r, np.array([20.0, -20.0]), 5.0, side)
        t2, r2 = geo2rdr(orbit, lifted)
        np.testing.assert_allclose(r2, r, atol=1e-6)  # cross range keeps range and time
        np.testing.assert_allclose(t2, t, atol=1e-6)
        _, _, h = ecef_to_geodetic(lifted)
        _, incidence = look_angles(orbit, t, base)
        # c along the cross-range axis, tilted up by the incidence: Δh ≈ c · sin θ
        np.testing.assert_allclose(h - 5.0, np.array([20.0, -20.0]) * np.sin(np.radians(incidence)),
                                   atol=0.05)
        # and it moves along the geometric cross-range direction (positive c: up)
        jac = jacobian_from_geometry(orbit, t, base)
        lon, lat, _ = ecef_to_geodetic(base)
        moved_enu = np.einsum("nij,nj->ni", enu_rotation(lon, lat), lifted - base)
        moved_enu /= np.linalg.norm(moved_enu, axis=1)[:, None]
        along_cross = np.einsum("ni,ni->n", moved_enu, jac[:, :, 2])
        np.testing.assert_allclose(along_cross, [1.0, -1.0], atol=1e-3)
