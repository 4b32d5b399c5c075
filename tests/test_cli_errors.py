"""Bad option values on the command line and in pipeline files: one line on stderr, the
right exit code, nothing written; and the -v / -vv log levels."""

from __future__ import annotations

import subprocess
import sys

import laspy
import numpy as np
import pytest

from conftest import REPO, assert_one_line_error

PCASSOC = [sys.executable, "-m", "pcassoc"]
SAMPLE = REPO / "samples" / "delft" / "delft_lidar.laz"
#: 60 m x 60 m in the south-west corner of the sample (row houses and ground).
CORNER = (84400.0, 447350.0, 84460.0, 447410.0)


def _run(*args, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([*PCASSOC, *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=120)


@pytest.fixture(scope="module")
def corner(tmp_path_factory):
    """A small LAS tile cut from the sample (keeps its header, CRS records and format)."""
    las = laspy.read(str(SAMPLE))
    x, y = np.asarray(las.x), np.asarray(las.y)
    keep = (x >= CORNER[0]) & (x <= CORNER[2]) & (y >= CORNER[1]) & (y <= CORNER[3])
    cut = laspy.LasData(las.header)
    cut.points = las.points[keep]
    path = tmp_path_factory.mktemp("corner") / "corner.las"
    cut.write(str(path))
    assert 10_000 < keep.sum() < len(keep) / 4
    return path


def test_negative_seed_is_one_line_exit_1(corner, tmp_path):
    out = tmp_path / "out"
    result = _run("facets", "--lidar", corner, "--out", out, "--seed", "-1")
    assert_one_line_error(result, "seed")
    assert not out.exists()


def test_negative_voxel_is_one_line_exit_1(corner, tmp_path):
    out = tmp_path / "out"
    result = _run("facets", "--lidar", corner, "--out", out, "--voxel", "-1")
    assert_one_line_error(result, "voxel")
    assert not out.exists()


def test_an_estimated_surface_prior_needs_the_object_decision(corner, tmp_path):
    out = tmp_path / "out"
    ps = tmp_path / "ps.csv"
    ps.write_text("id,x,y,z,cxx,cxy,cxz,cyy,cyz,czz\nA,84430,447380,1.0,1,0,0,1,0,1\n")
    result = _run("link", "--lidar", corner, "--ps", ps, "--out", out,
                  "--surface-prior", "estimated")
    assert_one_line_error(result, "surface-prior", "--decide object")
    assert not out.exists()


def test_unknown_covariance_model_is_a_usage_error(corner, tmp_path):
    out = tmp_path / "out"
    result = _run("facets", "--lidar", corner, "--out", out, "--covariance", "round")
    assert result.returncode == 2, (result.stdout, result.stderr)
    assert "Traceback" not in result.stderr
    assert "--covariance" in result.stderr and "round" in result.stderr
    assert not out.exists()


def test_unparseable_lidar_crs_is_one_line_exit_1(corner, tmp_path):
    out = tmp_path / "out"
    result = _run("facets", "--lidar", corner, "--out", out, "--lidar-crs", "NOTACRS")
    line = assert_one_line_error(result, "NOTACRS")
    assert "CRS" in line
    assert not out.exists()


def test_verbose_levels_succeed_and_log(corner, tmp_path):
    info = _run("-v", "facets", "--lidar", corner, "--out", tmp_path / "v")
    assert info.returncode == 0, info.stderr
    assert (tmp_path / "v" / "facets.csv").exists()
    info_lines = info.stderr.splitlines()
    assert any(line.startswith("INFO pcassoc.") for line in info_lines), info.stderr
    assert not any(line.startswith("DEBUG ") for line in info_lines), info.stderr
    debug = _run("-vv", "facets", "--lidar", corner, "--out", tmp_path / "vv")
    assert debug.returncode == 0, debug.stderr
    assert (tmp_path / "vv" / "facets.csv").exists()
    assert "Traceback" not in debug.stderr
    debug_lines = debug.stderr.splitlines()
    assert any(line.startswith("INFO pcassoc.") for line in debug_lines), debug.stderr
    assert any(line.startswith("DEBUG pcassoc.") for line in debug_lines), debug.stderr
    assert "wrote" in debug.stdout


def test_pipeline_with_a_negative_sigma_names_the_file_and_key(corner, tmp_path):
    pipeline = tmp_path / "bad_sigma.toml"
    pipeline.write_text(
        f'[lidar]\npaths = ["{corner}"]\nsigma_m = -1\n[output]\ndir = "out"\n'
    )
    result = _run("run", pipeline)
    assert_one_line_error(result, pipeline.name, "sigma_m")
    assert not (tmp_path / "out").exists()


def test_an_output_that_cannot_be_written_fails_before_any_work(corner, tmp_path):
    # a regular file where the output folder's parent should be: nothing can be made there
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    ps = tmp_path / "ps.csv"
    ps.write_text("id,x,y,z,cxx,cxy,cxz,cyy,cyz,czz\nP1,84430,447380,5,1,0,0,1,0,4\n")
    asar = REPO / "samples" / "asar_delft"
    runs = {
        "facets": ["facets", "--lidar", corner, "--out", blocker / "out"],
        "link": ["link", "--lidar", corner, "--ps", ps, "--ps-crs", "EPSG:7415",
                 "--out", blocker / "out"],
        "position": ["position", "--product", asar / "products" / "asar_20070221.toml",
                     "--ps", asar / "ps_master_radar.csv", "--crs", "EPSG:7415",
                     "--out", blocker / "ps.csv"],
        "calibrate": ["calibrate", "--reflectors", asar / "corner_reflectors.csv",
                      "--peaks", asar / "cr_peaks.csv", "--out", blocker / "cal.csv"],
    }
    for name, args in runs.items():
        result = _run(*args)
        line = assert_one_line_error(result, "--out", str(blocker))
        assert "not a folder" in line or "cannot be written" in line, (name, line)
        assert result.stdout == "", name  # refused before any step reported
    assert blocker.read_text() == "not a folder"


def test_no_building_facets_says_there_are_no_building_points(corner, tmp_path):
    las = laspy.read(str(corner))
    classes = np.asarray(las.classification)
    cut = laspy.LasData(las.header)
    cut.points = las.points[classes != 6]
    tile = tmp_path / "no_buildings.las"
    cut.write(str(tile))
    result = _run("facets", "--lidar", tile, "--out", tmp_path / "out")
    assert result.returncode == 0, result.stderr
    assert "0 buildings" in result.stdout
    counts = ", ".join(f"{c}: {n:,}" for c, n in zip(*np.unique(classes[classes != 6],
                                                                 return_counts=True)))
    assert (f"no building facets: the points read hold no class-6 (building) points (their "
            f"classes and point counts: {counts})") in result.stdout
    # with the buildings there, no such line
    whole = _run("facets", "--lidar", corner, "--out", tmp_path / "whole")
    assert whole.returncode == 0 and "no building facets" not in whole.stdout


@pytest.mark.parametrize("tiled", [False, True])
def test_scatterers_far_from_the_tiles_fail_before_any_work_with_the_distance(corner, tmp_path,
                                                                               tiled):
    # lon/lat degrees given as RD metres: the classic wrong CRS, ~450 km from the tile
    ps = tmp_path / "ps.csv"
    ps.write_text("id,x,y,z,cxx,cxy,cxz,cyy,cyz,czz\n"
                  "P1,4.3701,52.0102,5,1,0,0,1,0,4\nP2,4.3712,52.0109,6,1,0,0,1,0,4\n")
    header = laspy.open(str(corner)).header
    args = ["link", "--lidar", corner, "--lidar-crs", "EPSG:7415", "--ps", ps,
            "--ps-crs", "EPSG:7415", "--out", tmp_path / "out"]
    result = _run(*args, *(["--workers", "1"] if tiled else []))
    line = assert_one_line_error(result, str(ps), "no scatterer reaches the LiDAR tiles",
                                 "--ps-crs")
    nearest = np.hypot(header.mins[0] - 4.3712, header.mins[1] - 52.0109)
    assert f"the nearest lies {nearest:,.0f} m from their extent" in line
    assert f"x {header.mins[0]:.1f} … {header.maxs[0]:.1f}" in line
    assert "the scatterers span x 4.4 … 4.4, y 52.0 … 52.0" in line
    assert result.stdout == "" and not (tmp_path / "out").exists()
