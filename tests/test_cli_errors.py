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
