"""``pcassoc link --visibility`` as a user runs it: on the real CityJSON files of
../shared/data (skipped when absent) with the track's angles for a table without them, on
the LiDAR sample (the facets occlude), and the combinations refused in one line."""

from __future__ import annotations

import pytest

from cli_run import csv_rows, run_pcassoc
from conftest import REPO, assert_one_line_error, shared_file
from tests.test_cli_citymodel import DEN_HAAG, ZURICH, _plant

SAMPLE = REPO / "samples" / "delft" / "delft_lidar.laz"
LOOK = ("--look-incidence", "24.2", "--look-heading", "196.2")
ROTTERDAM = "citymodels/cjio/rotterdam_subset.json"


@pytest.mark.parametrize("model, crs", [
    (ZURICH, None),
    # the two without a CRS: in `make test-slow` (the CI suite is near its 10 minutes)
    pytest.param(DEN_HAAG, "EPSG:7415", marks=pytest.mark.slow),
    pytest.param(ROTTERDAM, "EPSG:7415", marks=pytest.mark.slow)])
def test_city_models_link_with_visibility(tmp_path, model, crs):
    path = shared_file(model)
    table = _plant(tmp_path / "ps.csv", path, crs, 25, seed=3)  # cxx..czz: no angles
    out = tmp_path / "out"
    args = ["link", "--citymodel", path, "--ps", table, "--out", out, "--visibility", *LOOK]
    if crs:
        args += ["--citymodel-crs", crs]
    result = run_pcassoc(*args)
    assert result.returncode == 0, result.stderr
    assert "visibility:" in result.stdout and "face away" in result.stdout
    rows = csv_rows(out / "links.csv")
    assert len(rows) == 25 and sum(r["status"] == "linked" for r in rows) >= 20
    assert {r["visibility_decided"] for r in rows} <= {"0", "1"}


def test_lidar_only_run_with_visibility(tmp_path):
    table = tmp_path / "ps.csv"
    # a roof and a facade scatterer of the sample with their angles (pcassoc table)
    table.write_text("id,x,y,z,sigma_r,sigma_a,sigma_c,incidence_deg,heading_deg\n"
                     "b56,84520.0,447475.0,12.75,0.5,0.3,1.5,24.2,196.2\n"
                     "h20,84420.2,447385.0,8.45,0.5,0.3,1.5,24.2,196.2\n")
    out = tmp_path / "out"
    result = run_pcassoc("link", "--lidar", SAMPLE, "--ps", table, "--out", out,
                         "--visibility")
    assert result.returncode == 0, result.stderr
    assert "hidden by facets" in result.stdout
    rows = csv_rows(out / "links.csv")
    assert [r["status"] for r in rows] == ["linked", "linked"]
    assert "visibility_decided" in rows[0]
    # per track and facet: what it observes (shadow, layover), for planning
    facets = csv_rows(out / "facet_visibility.csv")
    assert len(facets) == len(csv_rows(out / "facets.csv")) if (out / "facets.csv").exists() \
        else len(facets) > 50
    facades = [f for f in facets if f["surface"] == "facade"]
    shadowed = [f for f in facades if f["in_shadow"] == "1"]
    assert 0 < len(shadowed) < len(facades)  # the walls facing away from the sensor
    assert all(f["facing"] == "0" or f["n_visible"] == "0" for f in shadowed)
    assert all(0.0 <= float(f["observable_share"]) <= 1.0 for f in facets if f["observable_share"])


def _one_scatterer(tmp_path):
    """A table of one scatterer on the sample's church roof, and an output folder."""
    table = tmp_path / "ps.csv"
    table.write_text("id,x,y,z,cxx,cxy,cxz,cyy,cyz,czz\n"
                     "a,84520.0,447475.0,12.75,1,0,0,1,0,1\n")
    return table, tmp_path / "out"


def test_visibility_without_a_line_of_sight_is_one_line(tmp_path):
    table, out = _one_scatterer(tmp_path)
    result = run_pcassoc("link", "--lidar", SAMPLE, "--ps", table, "--out", out,
                         "--visibility")
    assert_one_line_error(result, "line of sight", "--look-incidence")
    assert not out.exists()
    half = run_pcassoc("link", "--lidar", SAMPLE, "--ps", table, "--out", out,
                       "--look-incidence", "24.2")
    assert_one_line_error(half, "--look-heading", "both")


@pytest.mark.slow  # a Dask cluster from the CLI (~15 s); the library path is in test_tiling
def test_visibility_on_a_tiled_run(tmp_path):
    # --workers makes the run tiled (one Dask worker): each tile's facets occlude
    table, out = _one_scatterer(tmp_path)
    result = run_pcassoc("link", "--lidar", SAMPLE, "--ps", table, "--out", out,
                         "--visibility", *LOOK, "--workers", "1")
    assert result.returncode == 0, result.stderr
    assert "line-of-sight tests changed" in result.stdout + result.stderr
    header = (out / "links.csv").read_text().splitlines()[0].split(",")
    assert "visibility_decided" in header
