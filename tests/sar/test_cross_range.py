"""Cross range and its precision: geometry, the paper's figures, a planted-truth stack."""

from __future__ import annotations

import numpy as np
import pytest

from pcassoc.errors import InputError
from pcassoc.geodesy.ecef import ecef_to_geodetic
from pcassoc.geodesy.enu import enu_rotation
from pcassoc.sar.covariance import jacobian_from_geometry, look_angles
from pcassoc.sar.cross_range import (
    CrossRangeSigma,
    cross_range_from_height,
    cross_range_from_look_angle,
    cross_range_least_squares,
    cross_range_sigma_m,
    height_from_cross_range,
    phase_sigma_rad,
    scr_from_db,
)
from pcassoc.sar.geocoding import rdr2geo
from test_geocoding import _circular_orbit

# ENVISAT ASAR IS2 as in the paper
WAVELENGTH_M = 0.05623
SLANT_RANGE_M = 850e3
INCIDENCE_DEG = 24.2
B_PERP_M = 450.0


# --------------------------------------------------------------------------- geometry
@pytest.mark.parametrize(("r", "dtheta", "expected"), [
    (850e3, 0.0, 0.0),
    (850e3, 1e-4, 85.0),
    (800e3, -2e-4, -160.0),
])
def test_cross_range_from_look_angle_table(r, dtheta, expected):
    np.testing.assert_allclose(cross_range_from_look_angle(r, dtheta), [expected], atol=1e-9)


def test_cross_range_from_look_angle_is_vectorised():
    r = np.array([830e3, 850e3, 875e3])
    c = cross_range_from_look_angle(r, 1e-4)
    assert c.shape == (3,)
    np.testing.assert_allclose(c, r * 1e-4)


@pytest.mark.parametrize("side", ["right", "left"])
def test_height_offset_at_fixed_range_lies_along_cross_range(side):
    """Planted truth: a point raised by Δh at the same range and zero-Doppler time is
    ``Δh / sin θ`` away, along the upward cross-range axis, and ``r · Δθ`` from the look
    angle change at the sensor."""
    orbit = _circular_orbit()
    t = np.array([80.0, 120.0, 160.0])
    r = np.array([830e3, 850e3, 875e3])
    dh = np.array([50.0, -20.0, 120.0])
    ground = rdr2geo(orbit, t, r, 0.0, side)
    raised = rdr2geo(orbit, t, r, dh, side)
    _, incidence = look_angles(orbit, t, ground)
    c = cross_range_from_height(dh, incidence)

    offset = raised - ground
    np.testing.assert_allclose(np.linalg.norm(offset, axis=1), np.abs(c), rtol=2e-3)
    lon, lat, _ = ecef_to_geodetic(ground)
    offset_enu = np.einsum("nij,nj->ni", enu_rotation(lon, lat), offset)
    cross_axis = jacobian_from_geometry(orbit, t, ground)[:, :, 2]  # ENU, pointing up
    np.testing.assert_allclose(offset_enu, cross_axis * c[:, None], atol=2e-3 * np.abs(c).max())
    np.testing.assert_allclose(height_from_cross_range(c, incidence), dh, rtol=1e-12)

    sensor, _ = orbit.interpolate(t)
    los0 = (ground - sensor) / r[:, None]
    los1 = (raised - sensor) / r[:, None]
    dtheta = np.arccos(np.clip(np.einsum("ij,ij->i", los0, los1), -1, 1))
    np.testing.assert_allclose(cross_range_from_look_angle(r, dtheta), np.abs(c), rtol=2e-3)


def test_height_and_cross_range_round_trip():
    dh = np.linspace(-100, 300, 9)
    theta = np.linspace(18, 45, 9)
    np.testing.assert_allclose(
        height_from_cross_range(cross_range_from_height(dh, theta), theta), dh, atol=1e-12)


# --------------------------------------------------------------------------- phase
@pytest.mark.parametrize(("scr_db", "linear"), [(0.0, 1.0), (10.0, 10.0), (13.0, 19.9526),
                                                (-3.0, 0.501187)])
def test_scr_from_db_table(scr_db, linear):
    np.testing.assert_allclose(scr_from_db(scr_db), [linear], rtol=1e-5)


def test_phase_sigma_is_the_stated_formula_and_falls_with_scr():
    scr = scr_from_db(np.array([1.5, 13.0, 15.0, 19.0, 35.0]))
    sigma = phase_sigma_rad(scr)
    np.testing.assert_allclose(sigma, np.sqrt(2.0 / (2.0 * scr - 0.55)), rtol=1e-15)
    assert np.all(np.diff(sigma) < 0)


@pytest.mark.parametrize("bad_db", [1.0, 0.5, -10.0])
def test_phase_sigma_refuses_scr_at_or_below_one_db(bad_db):
    scr = scr_from_db(np.array([15.0, 20.0, bad_db]))
    with pytest.raises(InputError, match=r"scr: row 2 .*> 1 dB"):
        phase_sigma_rad(scr)


@pytest.mark.parametrize("bad", [np.nan, np.inf, 0.0, -5.0])
def test_phase_sigma_refuses_non_finite_or_non_positive(bad):
    with pytest.raises(InputError, match=r"scr: row 1"):
        phase_sigma_rad([30.0, bad])


# --------------------------------------------------------------------------- paper figures
def _paper_sigma(baseline_sigma_m=0.1, scr_db=15.0):
    c0 = cross_range_from_height(50.0, INCIDENCE_DEG)
    return cross_range_sigma_m(
        c0, SLANT_RANGE_M, B_PERP_M, WAVELENGTH_M, phase_sigma_rad(scr_from_db(scr_db)),
        baseline_sigma_m, reference_height_sigma_m=0.008,
        reference_incidence_deg=INCIDENCE_DEG)


def test_target_50_m_high_is_about_122_m_of_cross_range():
    np.testing.assert_allclose(cross_range_from_height(50.0, INCIDENCE_DEG), [121.97],
                               atol=0.01)


def test_paper_orbit_term_is_3_to_5_cm():
    low = _paper_sigma(0.10).orbit_m[0]
    high = _paper_sigma(0.20).orbit_m[0]
    np.testing.assert_allclose([low, high], [0.0271, 0.0542], atol=2e-4)
    assert 0.025 < low < high < 0.055


def test_paper_reference_term_is_about_2_cm():
    np.testing.assert_allclose(_paper_sigma().reference_m, [0.008 / np.sin(np.radians(24.2))])
    assert 0.018 < _paper_sigma().reference_m[0] < 0.022


@pytest.mark.parametrize("scr_db", [13.0, 15.0, 17.0, 19.0])
def test_paper_scr_term_dominates(scr_db):
    parts = _paper_sigma(0.20, scr_db)
    assert parts.scr_m[0] > 10 * max(parts.orbit_m[0], parts.reference_m[0])
    # λ r / (4π B⊥) · σ_φ: about 1.9 m at 13 dB down to 0.95 m at 19 dB for one baseline
    assert 0.9 < parts.scr_m[0] < 2.0


def test_total_is_root_sum_square_and_vectorised():
    n = 4
    parts = cross_range_sigma_m(
        np.array([0.0, 50.0, -120.0, 300.0]), np.full(n, SLANT_RANGE_M),
        np.array([450.0, -450.0, 200.0, 900.0]), WAVELENGTH_M,
        phase_sigma_rad(scr_from_db(np.array([13.0, 15.0, 17.0, 19.0]))), 0.15, 0.008, 24.2)
    assert isinstance(parts, CrossRangeSigma)
    for part in (parts.total_m, parts.orbit_m, parts.scr_m, parts.reference_m):
        assert part.shape == (n,)
    np.testing.assert_allclose(
        parts.total_m, np.sqrt(parts.orbit_m**2 + parts.scr_m**2 + parts.reference_m**2))
    assert parts.orbit_m[0] == 0.0  # at the reference point's cross range
    np.testing.assert_allclose(parts.orbit_m[1], 50.0 / 450.0 * 0.15)  # |B⊥| used


# --------------------------------------------------------------------------- stack
def _design(b_perp, r):
    return -4.0 * np.pi / WAVELENGTH_M * b_perp[None, :] / np.atleast_1d(r)[:, None]


def test_one_baseline_reduces_to_sigma_c_scr():
    sigma_phi = phase_sigma_rad(scr_from_db(np.array([13.0, 19.0])))
    c_true = np.array([10.0, -40.0])
    b = np.array([B_PERP_M])
    phase = _design(b, SLANT_RANGE_M) * c_true[:, None]
    c, sigma_c = cross_range_least_squares(phase, b, SLANT_RANGE_M, WAVELENGTH_M, sigma_phi)
    np.testing.assert_allclose(c, c_true, rtol=1e-12)
    single = cross_range_sigma_m(c_true, SLANT_RANGE_M, B_PERP_M, WAVELENGTH_M, sigma_phi,
                                 0.0, 0.0, INCIDENCE_DEG)
    np.testing.assert_allclose(sigma_c, single.scr_m, rtol=1e-12)
    assert np.all(single.orbit_m == 0) and np.all(single.reference_m == 0)


def test_stack_precision_formula():
    b = np.array([-700.0, -100.0, 250.0, 900.0])
    r = np.array([830e3, 875e3])
    sigma_phi = np.array([0.1, 0.3])
    _, sigma_c = cross_range_least_squares(np.zeros((2, 4)), b, r, WAVELENGTH_M, sigma_phi)
    expected = WAVELENGTH_M * r / (4 * np.pi) * sigma_phi / np.sqrt((b**2).sum())
    np.testing.assert_allclose(sigma_c, expected, rtol=1e-12)


def test_planted_stack_recovers_cross_range_and_its_spread():
    """K = 44 baselines uniform in ±1000 m, phase noise from SCR 15 dB: each scatterer is
    recovered within 3 σ and the spread over 500 trials matches the predicted σ_c."""
    rng = np.random.default_rng(20180611)
    k, trials = 44, 500
    b = rng.uniform(-1000.0, 1000.0, k)
    c_true = np.array([-150.0, -12.0, 0.0, 37.5, 260.0])
    r = np.array([832e3, 845e3, 850e3, 861e3, 874e3])
    sigma_phi = float(phase_sigma_rad(scr_from_db(15.0))[0])

    # trials as rows: scatterer i repeated 500 times
    c_rows = np.repeat(c_true, trials)
    r_rows = np.repeat(r, trials)
    phase = _design(b, r_rows) * c_rows[:, None] + rng.normal(0.0, sigma_phi,
                                                              (c_rows.size, k))
    c_hat, sigma_c = cross_range_least_squares(phase, b, r_rows, WAVELENGTH_M,
                                               np.full(c_rows.size, sigma_phi))
    assert c_hat.shape == sigma_c.shape == (c_rows.size,)

    first = np.arange(c_true.size) * trials  # one trial of each scatterer
    assert np.all(np.abs(c_hat[first] - c_true) < 3 * sigma_c[first])
    assert np.mean(np.abs(c_hat - c_rows) < 3 * sigma_c) > 0.99

    errors = (c_hat - c_rows).reshape(c_true.size, trials)
    predicted = sigma_c.reshape(c_true.size, trials)[:, 0]
    empirical = errors.std(axis=1, ddof=1)
    np.testing.assert_allclose(empirical, predicted, rtol=0.15)
    assert np.all(np.abs(errors.mean(axis=1)) < 4 * predicted / np.sqrt(trials))  # unbiased
    # the stack is far more precise than one 450 m baseline
    one = cross_range_sigma_m(c_true, r, B_PERP_M, WAVELENGTH_M, sigma_phi, 0.0, 0.0, 24.2)
    assert np.all(predicted < one.scr_m / 3)


def test_per_interferogram_sigmas_weight_the_estimate():
    b = np.array([-500.0, 200.0, 800.0])
    phase = _design(b, SLANT_RANGE_M) * 25.0
    same = cross_range_least_squares(phase, b, SLANT_RANGE_M, WAVELENGTH_M, [0.2])
    full = cross_range_least_squares(phase, b, SLANT_RANGE_M, WAVELENGTH_M,
                                     np.full((1, 3), 0.2))
    np.testing.assert_allclose(full, same, rtol=1e-12)
    # an interferogram with huge noise is effectively dropped
    noisy = phase.copy()
    noisy[0, 0] += 50.0
    c, sigma = cross_range_least_squares(noisy, b, SLANT_RANGE_M, WAVELENGTH_M,
                                         np.array([[1e6, 0.2, 0.2]]))
    np.testing.assert_allclose(c, [25.0], rtol=1e-6)
    sub = cross_range_least_squares(phase[:, 1:], b[1:], SLANT_RANGE_M, WAVELENGTH_M, [0.2])
    np.testing.assert_allclose(sigma, sub[1], rtol=1e-6)


# --------------------------------------------------------------------------- bad inputs
def _good_stack():
    b = np.array([-300.0, 100.0, 450.0])
    return np.zeros((2, 3)), b, np.array([850e3, 851e3]), WAVELENGTH_M, np.array([0.1, 0.2])


@pytest.mark.parametrize(("position", "change", "pattern"), [
    (0, lambda a: np.where(np.arange(6).reshape(2, 3) == 5, np.nan, a),
     r"phase_rad: row 1, column 2 must be finite"),
    (0, lambda a: a[0], r"phase_rad: expected shape \(N, K\)"),
    (1, lambda b: np.zeros(3), r"perpendicular_baselines_m: all baselines are 0 m"),
    (1, lambda b: b[:2], r"perpendicular_baselines_m: expected shape \(3,\)"),
    (1, lambda b: np.array([1.0, np.nan, 2.0]), r"perpendicular_baselines_m: row 1"),
    (2, lambda r: np.array([850e3, 851e3, 852e3]), r"slant_range_m: expected shape \(2,\)"),
    (2, lambda r: np.array([850e3, np.nan]), r"slant_range_m: row 1 must be finite"),
    (2, lambda r: np.array([850e3, -1.0]), r"slant_range_m: row 1 must be > 0"),
    (3, lambda lam: -0.05, r"wavelength_m: row 0 must be > 0"),
    (4, lambda s: np.array([0.1, 0.2, 0.3]), r"phase_sigma_rad: expected shape \(2,\) or"),
    (4, lambda s: np.array([0.1, 0.0]), r"phase_sigma_rad: row 1, column 0 must be > 0"),
    (4, lambda s: np.ones((3, 2)), r"phase_sigma_rad: expected shape"),
])
def test_least_squares_bad_inputs(position, change, pattern):
    args = list(_good_stack())
    args[position] = change(args[position])
    with pytest.raises(InputError, match=pattern):
        cross_range_least_squares(*args)


def test_sigma_bad_inputs():
    good = dict(cross_range_m=[10.0, 20.0], slant_range_m=850e3, perpendicular_baseline_m=450.0,
                wavelength_m=WAVELENGTH_M, phase_sigma_rad=[0.1, 0.2], baseline_sigma_m=0.1,
                reference_height_sigma_m=0.008, reference_incidence_deg=24.2)
    cases = [
        ({"perpendicular_baseline_m": [450.0, 0.0]}, r"perpendicular_baseline_m: row 1 .*non-zero"),
        ({"cross_range_m": [10.0, np.nan]}, r"cross_range_m: row 1 must be finite"),
        ({"phase_sigma_rad": [0.1, 0.2, 0.3]}, r"shape mismatch: .*phase_sigma_rad \(3,\)"),
        ({"reference_incidence_deg": 95.0}, r"reference_incidence_deg: row 0 must be in"),
        ({"baseline_sigma_m": -0.1}, r"baseline_sigma_m: row 0 must be >= 0"),
        ({"wavelength_m": [0.05, 0.06]}, r"wavelength_m: expected one value"),
    ]
    for change, pattern in cases:
        with pytest.raises(InputError, match=pattern):
            cross_range_sigma_m(**{**good, **change})


@pytest.mark.parametrize(("func", "args", "pattern"), [
    (cross_range_from_look_angle, ([850e3, 851e3], [1e-4, np.nan]),
     r"look_angle_change_rad: row 1"),
    (cross_range_from_look_angle, ([850e3, 851e3], [1e-4, 1e-4, 1e-4]), r"shape mismatch"),
    (cross_range_from_look_angle, ([0.0], [1e-4]), r"slant_range_m: row 0 must be > 0"),
    (cross_range_from_height, ([10.0, np.nan], 24.2), r"relative_height_m: row 1"),
    (cross_range_from_height, ([10.0], 0.0), r"incidence_deg: row 0 must be in \(0, 90\)"),
    (cross_range_from_height, ([10.0], "steep"), r"incidence_deg: expected numbers"),
    (scr_from_db, ([15.0, np.nan],), r"scr_db: row 1"),
])
def test_geometry_bad_inputs(func, args, pattern):
    with pytest.raises(InputError, match=pattern):
        func(*args)


def test_input_error_is_a_value_error():
    with pytest.raises(ValueError):
        phase_sigma_rad(1.0)
