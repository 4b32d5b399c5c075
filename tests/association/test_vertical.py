"""The vertical-datum check: planted scenes shifted by the geoid must be refused."""

from __future__ import annotations

import numpy as np
import pyproj
import pytest

from pcassoc.association.vertical import check_vertical, vertical_offsets
from pcassoc.errors import InputError
from pcassoc.types import Points, Scatterers
from tests.conftest import one_line

RD = pyproj.CRS("EPSG:7415")


def _scene(rng: np.random.Generator) -> tuple[Points, Scatterers]:
    """A 100 m × 100 m ground at NAP 1 m with a 12 m high 20 m × 20 m box, and 60 PS on
    the ground, the walls and the roof."""
    gx, gy = np.meshgrid(np.arange(0.0, 100.0, 1.0), np.arange(0.0, 100.0, 1.0))
    ground = np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, 1.0)])
    rx, ry = np.meshgrid(np.arange(40.0, 60.0, 1.0), np.arange(40.0, 60.0, 1.0))
    roof = np.column_stack([rx.ravel(), ry.ravel(), np.full(rx.size, 13.0)])
    xyz = np.vstack([ground, roof]) + [84_000.0, 447_000.0, 0.0]
    n = len(xyz)
    points = Points(xyz, np.r_[np.full(len(ground), 2), np.full(len(roof), 6)].astype(np.uint8),
                    np.full(n, 0.1), np.zeros(n, np.int32), (), RD)
    ps_xy = rng.uniform(20.0, 80.0, (60, 2))
    ps_z = rng.uniform(1.0, 13.0, 60)
    ps = Scatterers(tuple(f"PS{i}" for i in range(60)),
                    np.column_stack([ps_xy + [84_000.0, 447_000.0], ps_z]),
                    np.tile(np.diag([1.0, 1.0, 0.5]) ** 2, (60, 1, 1)), crs=RD,
                    source="planted.csv")
    return points, ps


def _shifted(ps: Scatterers, dz_m: float) -> Scatterers:
    return Scatterers(ps.ids, ps.xyz + [0.0, 0.0, dz_m], ps.cov, crs=ps.crs, source=ps.source)


def test_heights_in_the_lidar_datum_pass():
    points, ps = _scene(np.random.default_rng(3))
    result = check_vertical(ps, points)
    assert result.plausible and result.n_compared == 60
    assert abs(result.median_above_top_m) <= result.tolerance_m
    assert 0.0 <= result.median_above_bottom_m <= 12.0
    assert "60 of 60 scatterers compared" in result.summary()


def test_ellipsoidal_heights_against_nap_are_refused_naming_the_cause():
    points, ps = _scene(np.random.default_rng(3))
    with pytest.raises(InputError) as err:
        check_vertical(_shifted(ps, 43.0), points)
    one_line(err, "planted.csv", "above the highest", "ellipsoidal heights read as NAP",
             "43 m", "--ps-crs", "EPSG:4979", "EPSG:7415", "height_wgs84")


def test_nap_heights_read_as_ellipsoidal_are_refused():
    points, ps = _scene(np.random.default_rng(3))
    with pytest.raises(InputError) as err:
        check_vertical(_shifted(ps, -43.0), points)
    one_line(err, "below the lowest", "NAP / EGM (gravity-related) heights read as ellipsoidal")


def test_warning_instead_of_refusal_returns_the_offsets():
    points, ps = _scene(np.random.default_rng(3))
    result = check_vertical(_shifted(ps, 43.0), points, refuse=False)
    assert not result.plausible
    assert result.median_above_top_m == pytest.approx(
        np.median(ps.xyz[:, 2] + 43.0 - np.where(
            (np.abs(ps.xyz[:, 0] - 84_050) < 20) & (np.abs(ps.xyz[:, 1] - 447_050) < 20),
            13.0, 1.0)), abs=12.0)
    assert result.share_above_top == 1.0


def test_wide_vertical_ellipsoids_widen_the_tolerance():
    points, ps = _scene(np.random.default_rng(3))
    wide = Scatterers(ps.ids, ps.xyz + [0, 0, 43.0], np.tile(np.diag([1.0, 1.0, 20.0**2]),
                                                              (60, 1, 1)), crs=RD)
    result = check_vertical(wide, points)
    assert result.tolerance_m == pytest.approx(60.0) and result.plausible


def test_no_lidar_around_decides_nothing():
    points, ps = _scene(np.random.default_rng(3))
    far = Scatterers(ps.ids, ps.xyz + [5_000.0, 0, 100.0], ps.cov, crs=RD)
    result = check_vertical(far, points)
    assert result.n_compared == 0 and result.plausible
    assert np.isnan(vertical_offsets(far, points)[0]).all()


def test_local_surface_is_the_neighbourhood_not_the_tile():
    points, ps = _scene(np.random.default_rng(3))
    one = Scatterers(("P",), np.array([[84_005.0, 447_005.0, 3.0]]), np.eye(3)[None], crs=RD)
    top, bottom = vertical_offsets(one, points, radius_m=5.0)
    assert top[0] == pytest.approx(2.0) and bottom[0] == pytest.approx(2.0)  # roof not near


def test_crs_mismatch_and_bad_parameters():
    points, ps = _scene(np.random.default_rng(3))
    other = Scatterers(ps.ids, ps.xyz, ps.cov, crs=pyproj.CRS("EPSG:28992"), source="x.csv")
    with pytest.raises(InputError) as err:
        check_vertical(other, points)
    one_line(err, "x.csv", "LiDAR's CRS")
    with pytest.raises(InputError) as err:
        check_vertical(ps, points, radius_m=0.0)
    one_line(err, "radius")
    with pytest.raises(InputError) as err:
        check_vertical(ps, points, tolerance_m=np.nan)
    one_line(err, "tolerance")


def test_the_local_top_and_bottom_are_the_brute_force_ones_on_a_tile_and_a_region(monkeypatch):
    # every LiDAR point in the 3 × 3 cells of radius_m around a scatterer's cell, found
    # by a loop here; the dense table of a tile and the sort of a regional extent alike
    import pcassoc.association.vertical as vertical

    rng = np.random.default_rng(8)
    xyz = np.column_stack([rng.uniform(0, 95, (3000, 2)), rng.normal(5, 3, 3000)])
    points = Points(xyz, np.full(3000, 2, np.uint8), np.full(3000, 0.1),
                    np.zeros(3000, np.int32))
    ps_xyz = np.column_stack([rng.uniform(-15, 110, (200, 2)), rng.normal(6, 3, 200)])
    ps = Scatterers(tuple(f"P{k}" for k in range(200)), ps_xyz, np.tile(np.eye(3), (200, 1, 1)))
    origin = xyz[:, :2].min(axis=0)
    cell = np.floor((xyz[:, :2] - origin) / 10.0)
    expected_top, expected_bottom = np.full(200, np.nan), np.full(200, np.nan)
    for k, own in enumerate(np.floor((ps_xyz[:, :2] - origin) / 10.0)):
        near = (np.abs(cell - own) <= 1).all(axis=1)
        if near.any():
            expected_top[k] = ps_xyz[k, 2] - xyz[near, 2].max()
            expected_bottom[k] = ps_xyz[k, 2] - xyz[near, 2].min()
    assert np.isnan(expected_top).sum() > 10 and np.isfinite(expected_top).sum() > 100
    for dense_cells in (1 << 24, 0):
        monkeypatch.setattr(vertical, "_MAX_DENSE_CELLS", dense_cells)
        top, bottom = vertical_offsets(ps, points, radius_m=10.0)
        np.testing.assert_array_equal(top, expected_top)
        np.testing.assert_array_equal(bottom, expected_bottom)
