"""Error ellipsoids: the geometric Jacobian, Table I, and the paper's CR4 case."""

from __future__ import annotations

import numpy as np
import pytest

from pcassoc.errors import InputError
from pcassoc.sar.covariance import (
    ellipsoid_axes,
    jacobian_from_angles,
    jacobian_from_geometry,
    look_angles,
    radar_covariance,
)
from pcassoc.sar.geocoding import rdr2geo
from test_geocoding import _circular_orbit


@pytest.mark.parametrize("side", ["right", "left"])
def test_geometric_jacobian_matches_table_one(side):
    orbit = _circular_orbit(inclination_deg=98.0)
    t = np.array([60.0, 120.0, 200.0])
    xyz = rdr2geo(orbit, t, np.array([820e3, 850e3, 880e3]), 10.0, side)
    geometric = jacobian_from_geometry(orbit, t, xyz)
    # orthonormal: a rotation of (r, a, c) into (e, n, h)
    np.testing.assert_allclose(geometric @ np.swapaxes(geometric, 1, 2),
                               np.broadcast_to(np.eye(3), (3, 3, 3)), atol=1e-12)
    heading, incidence = look_angles(orbit, t, xyz)
    table = jacobian_from_angles(heading, incidence, side)
    # the zero-Doppler azimuth axis is tilted from horizontal by the orbit's radial motion
    # only; elsewhere Table I and the geometry agree
    np.testing.assert_allclose(geometric, table, atol=2e-3)


def test_cr4_ellipsoid_axes_through_the_real_jacobian():
    # paper: sigma_r = 0.15 m, sigma_r : sigma_a : sigma_c = 1 : 0.8 : 12; IS2 geometry
    orbit = _circular_orbit()
    t = np.array([120.0])
    xyz = rdr2geo(orbit, t, np.array([850e3]), 0.0)
    jac = jacobian_from_geometry(orbit, t, xyz)
    q = radar_covariance(0.15, 0.8 * 0.15, 12 * 0.15, jac)
    axes, directions = ellipsoid_axes(q)
    np.testing.assert_allclose(axes[0], [1.8, 0.15, 0.12], rtol=1e-9)
    # the cigar lies along cross range: perpendicular to the line of sight, tilted up by
    # the incidence angle
    _, incidence = look_angles(orbit, t, xyz)
    major = directions[0, :, 0] * np.sign(directions[0, 2, 0])
    assert np.degrees(np.arcsin(major[2])) == pytest.approx(incidence[0], abs=1e-3)
    assert abs(major @ jac[0, :, 0]) < 1e-9
    np.testing.assert_allclose(q, np.swapaxes(q, 1, 2), atol=1e-15)


def test_bad_sigmas_name_the_row():
    jac = jacobian_from_angles([196.2, 196.2], [24.2, 24.2])
    with pytest.raises(InputError, match="row 1"):
        radar_covariance([0.1, -0.1], 0.1, 1.0, jac)
    with pytest.raises(InputError, match="look_side"):
        jacobian_from_angles(196.2, 24.2, "up")
