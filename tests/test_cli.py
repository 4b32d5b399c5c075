"""The pcassoc command as a user runs it: a real process, exit codes, outputs."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from conftest import REPO, shared_file
from pcassoc import __version__
from pcassoc._open3d import open3d

PCASSOC = [sys.executable, "-m", "pcassoc"]
SAMPLE = REPO / "samples" / "delft" / "delft_lidar.laz"


def _run(*args, cwd=None):
    return subprocess.run([*PCASSOC, *map(str, args)], capture_output=True, text=True, cwd=cwd)


def test_version_and_help_on_every_subcommand():
    result = _run("--version")
    assert result.returncode == 0 and result.stdout.strip() == f"pcassoc {__version__}"
    for command in ([], ["facets"], ["run"]):
        result = _run(*command, "--help")
        assert result.returncode == 0, result.stderr
        assert "Usage" in result.stdout


def test_usage_error_exits_2():
    result = _run("facets", "--out", "x")
    assert result.returncode == 2
    assert "--lidar" in result.stderr


def _check_outputs(out: Path, n_facets_min: int):
    csv_rows = (out / "facets.csv").read_text().splitlines()
    assert csv_rows[0].startswith("facet_id,object_id,surface,nx,ny,nz,d,")
    assert len(csv_rows) - 1 >= n_facets_min
    collection = json.loads((out / "facets.geojson").read_text())
    assert collection["type"] == "FeatureCollection" and "crs" not in collection
    for feature in collection["features"]:
        coords = np.array(feature["geometry"]["coordinates"][0]
                          if feature["geometry"]["type"] == "Polygon"
                          else feature["geometry"]["coordinates"], dtype=float)
        assert (np.abs(coords[:, 0]) <= 180).all() and (np.abs(coords[:, 1]) <= 90).all()
        if feature["geometry"]["type"] == "Polygon":
            assert (coords[0] == coords[-1]).all()
    cloud = open3d().io.read_point_cloud(str(out / "facet_points.ply"))
    mesh = trimesh.load(out / "facet_points.ply")
    assert len(cloud.points) == len(mesh.vertices) > 0
    leftovers = [p.name for p in out.iterdir() if p.name.startswith(".")]
    assert not leftovers, f"temporary files left: {leftovers}"


def test_facets_on_the_sample_tile(tmp_path):
    result = _run("facets", "--lidar", SAMPLE, "--out", tmp_path / "out")
    assert result.returncode == 0, result.stderr
    assert "reconstructed from roof outlines" in result.stdout
    _check_outputs(tmp_path / "out", 50)


def test_facets_on_a_real_ahn_tile(tmp_path):
    tile = shared_file("lidar/ahn_amsterdam/ahn_2397_9705.laz")
    missing_crs = _run("facets", "--lidar", tile, "--out", tmp_path / "out")
    assert missing_crs.returncode == 1
    assert missing_crs.stderr.count("\n") == 1 and "--lidar-crs" in missing_crs.stderr
    assert "Traceback" not in missing_crs.stderr
    assert not (tmp_path / "out").exists()
    result = _run("-q", "facets", "--lidar", tile, "--lidar-crs", "EPSG:7415", "--voxel", "0.25",
                  "--out", tmp_path / "out")
    assert result.returncode == 0, result.stderr
    assert result.stdout == ""
    _check_outputs(tmp_path / "out", 30)


@pytest.mark.parametrize("content", [b"not a point cloud", b""])
def test_bad_file_is_one_line_exit_1(tmp_path, content):
    bad = tmp_path / "bad.laz"
    bad.write_bytes(content)
    result = _run("facets", "--lidar", bad, "--out", tmp_path / "out")
    assert result.returncode == 1
    assert result.stderr.startswith("pcassoc: error: ") and result.stderr.count("\n") == 1
    assert str(bad) in result.stderr
    assert not (tmp_path / "out").exists()
    debug = _run("--debug", "facets", "--lidar", bad, "--out", tmp_path / "out")
    assert "Traceback" in debug.stderr


def test_run_the_sample_pipeline(tmp_path):
    pipeline = tmp_path / "p.toml"
    pipeline.write_text(
        f'[lidar]\npaths = ["{SAMPLE}"]\n[facets]\nseed = 3\n[output]\ndir = "out"\n'
    )
    result = _run("run", pipeline)
    assert result.returncode == 0, result.stderr
    assert "outputs are in" in result.stdout
    _check_outputs(tmp_path / "out", 50)


STREET = REPO / "samples" / "street"


def test_facets_with_footprints_writes_the_match(tmp_path):
    result = _run("facets", "--lidar", STREET / "street_lidar.laz", "--out", tmp_path / "f",
                  "--footprints", STREET / "footprints.geojson")
    assert result.returncode == 0, result.stderr
    assert "17 read, 17 with LiDAR building points" in result.stdout
    assert "58 on footprints" in result.stdout
    rows = (tmp_path / "f" / "footprints.csv").read_text().splitlines()
    assert rows[0] == "footprint_id,object_id,status,source" and len(rows) == 18


@pytest.mark.parametrize("extra, message", [
    (["--footprints-crs", "EPSG:28992"], "--footprints-layer/--footprints-crs/--footprints-id: "
     "give the footprints (--footprints FILE)"),
    (["--footprints", "{dir}/fp.csv"], "no CRS recorded"),
    (["--footprints", STREET / "footprints.geojson", "--footprints-layer", "panden"],
     "panden"),
])
def test_footprint_options_fail_in_one_line(tmp_path, extra, message):
    (tmp_path / "fp.csv").write_text('id,wkt\na,"POLYGON ((0 0, 1 0, 1 1, 0 0))"\n')
    args = [str(a).replace("{dir}", str(tmp_path)) for a in extra]
    result = _run("facets", "--lidar", STREET / "street_lidar.laz", "--out", tmp_path / "f",
                  *args)
    assert result.returncode == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], result.stderr
    assert not (tmp_path / "f").exists()
