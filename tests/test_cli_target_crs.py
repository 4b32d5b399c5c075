"""Tiles in feet: refused with the option that fixes it, and reprojected with --target-crs
to a metric CRS (heights scaled from feet), for facets and links alike."""

from __future__ import annotations

import csv

import laspy
import numpy as np
import pyproj
import pytest

from cli_run import csv_rows, run_pcassoc
from conftest import assert_one_line_error

FOOT_M = 0.3048  # the international foot of EPSG:2992
ORIGIN_FT = (637000.0, 849000.0)
#: a flat roof of 20 m x 10 m at 36 m over ground at 30 m, in metres from the corner
ROOF = (20.0, 40.0, 25.0, 35.0, 36.0)


@pytest.fixture(scope="module")
def feet_tile(tmp_path_factory):
    """Ground and a flat-roofed block in EPSG:2992 (Oregon Lambert, international feet;
    a 2-D CRS, so the heights are feet too, the LAS convention)."""
    rng = np.random.default_rng(4)
    x0, x1, y0, y1, roof_z = ROOF
    ground = rng.uniform(0.0, 50.0, (20000, 2))
    under = ((ground[:, 0] > x0) & (ground[:, 0] < x1) & (ground[:, 1] > y0)
             & (ground[:, 1] < y1))
    ground = ground[~under]
    roof = np.column_stack([rng.uniform(x0, x1, 2000), rng.uniform(y0, y1, 2000)])
    xy = np.concatenate([ground, roof])
    z = np.concatenate([np.full(len(ground), 30.0), np.full(len(roof), roof_z)])
    z += rng.normal(0.0, 0.02, len(z))
    header = laspy.LasHeader(point_format=3, version="1.2")
    header.add_crs(pyproj.CRS("EPSG:2992"))
    header.scales, header.offsets = [0.01, 0.01, 0.01], [*ORIGIN_FT, 0.0]
    las = laspy.LasData(header)
    las.x = ORIGIN_FT[0] + xy[:, 0] / FOOT_M
    las.y = ORIGIN_FT[1] + xy[:, 1] / FOOT_M
    las.z = z / FOOT_M
    las.classification = np.concatenate([np.full(len(ground), 2), np.full(len(roof), 6)])
    path = tmp_path_factory.mktemp("feet") / "feet.las"
    las.write(str(path))
    return path


def _roof_centre_utm() -> np.ndarray:
    x0, x1, y0, y1, _ = ROOF
    east_ft = ORIGIN_FT[0] + (x0 + x1) / 2 / FOOT_M
    north_ft = ORIGIN_FT[1] + (y0 + y1) / 2 / FOOT_M
    to_utm = pyproj.Transformer.from_crs("EPSG:2992", "EPSG:26910", always_xy=True)
    return np.array(to_utm.transform(east_ft, north_ft))


def test_tiles_in_feet_are_refused_naming_the_option(feet_tile, tmp_path):
    result = run_pcassoc("facets", "--lidar", feet_tile, "--out", tmp_path / "out")
    assert_one_line_error(result, "Oregon", "not metres", "--target-crs")
    assert not (tmp_path / "out").exists()
    result = run_pcassoc("facets", "--lidar", feet_tile, "--target-crs", "EPSG:2992",
                         "--out", tmp_path / "out")
    assert_one_line_error(result, "--target-crs", "not in metres")


def test_facets_of_feet_tiles_reprojected_to_utm(feet_tile, tmp_path):
    out = tmp_path / "out"
    result = run_pcassoc("-q", "facets", "--lidar", feet_tile, "--target-crs", "EPSG:26910",
                         "--out", out)
    assert result.returncode == 0, result.stderr
    rows = csv_rows(out / "facets.csv")
    (roof,) = [r for r in rows if r["surface"] == "roof"]
    # the planted roof: 200 m² (sampled by random points, the outline a little inside),
    # 36 m up (feet scaled to metres), where pyproj puts its centre in UTM 10N
    assert 185.0 < float(roof["area_m2"]) <= 200.0
    assert float(roof["cz"]) == pytest.approx(36.0, abs=0.05)
    centre = np.array([float(roof["cx"]), float(roof["cy"])])
    assert np.hypot(*(centre - _roof_centre_utm())) < 0.5


def test_a_scatterer_on_the_roof_links_to_it_in_the_target_crs(feet_tile, tmp_path):
    x, y = _roof_centre_utm()
    table = tmp_path / "ps.csv"
    with open(table, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["id", "x", "y", "z", "cxx", "cxy", "cxz", "cyy", "cyz", "czz"])
        writer.writerow(["on_roof", x + 0.3, y - 0.2, 36.4, 0.25, 0, 0, 0.25, 0, 1.0])
    out = tmp_path / "out"
    result = run_pcassoc("-q", "link", "--lidar", feet_tile, "--target-crs", "EPSG:26910",
                         "--ps", table, "--ps-crs", "EPSG:26910", "--out", out)
    assert result.returncode == 0, result.stderr
    (link,) = csv_rows(out / "links.csv")
    assert (link["status"], link["surface"]) == ("linked", "roof")
    assert float(link["z"]) == pytest.approx(36.0, abs=0.1)
    tiled = run_pcassoc("link", "--lidar", feet_tile, "--target-crs", "EPSG:26910", "--ps",
                        table, "--ps-crs", "EPSG:26910", "--out", tmp_path / "t", "--workers", "1")
    assert_one_line_error(tiled, "--target-crs", "tiled runs")
