"""Several LAS/LAZ files after one --lidar (what the shell gives for ``--lidar tiles/*.laz``)."""

from __future__ import annotations

import laspy
import numpy as np

from cli_run import run_pcassoc
from conftest import REPO
from pcassoc.cli_argv import spread_tile_lists

SAMPLE = REPO / "samples" / "delft" / "delft_lidar.laz"


def test_the_files_after_one_option_become_one_option_each():
    assert spread_tile_lists(["link", "--lidar", "a.laz", "B.LAZ", "c.las", "--out", "o"]) == [
        "link", "--lidar", "a.laz", "--lidar", "B.LAZ", "--lidar", "c.las", "--out", "o"]
    assert spread_tile_lists(["facets", "--lidar=a.laz", "b.laz"]) == [
        "facets", "--lidar=a.laz", "--lidar", "b.laz"]
    # the first value is the option's whatever it is (a folder, a quoted glob)
    assert spread_tile_lists(["facets", "--lidar", "tiles", "a.laz"]) == [
        "facets", "--lidar", "tiles", "--lidar", "a.laz"]
    # a positional argument after the tiles, another option, and what follows "--"
    assert spread_tile_lists(["plot", "--lidar", "a.laz", "out/run"]) == [
        "plot", "--lidar", "a.laz", "out/run"]
    assert spread_tile_lists(["link", "--lidar", "a.laz", "--ps", "p.laz"]) == [
        "link", "--lidar", "a.laz", "--ps", "p.laz"]
    assert spread_tile_lists(["x", "--", "--lidar", "a.laz", "b.laz"]) == [
        "x", "--", "--lidar", "a.laz", "b.laz"]


def _split_tile(folder):
    """The sample tile cut into three tiles by x, written as LAZ files."""
    las = laspy.read(SAMPLE)
    edges = np.quantile(las.x, [1 / 3, 2 / 3])
    part = np.searchsorted(edges, las.x)
    folder.mkdir()
    paths = []
    for k in range(3):
        tile = laspy.LasData(las.header)
        tile.points = las.points[part == k]
        paths.append(folder / f"t{k}.laz")
        tile.write(paths[-1])
    return paths


def test_facets_take_tiles_after_one_option_repeated_options_and_a_quoted_glob(tmp_path):
    paths = _split_tile(tmp_path / "tiles")
    runs = {
        "spread": ["-q", "facets", "--lidar", *paths, "--out", tmp_path / "spread"],
        "repeated": ["-q", "facets", *[a for p in paths for a in ("--lidar", p)],
                     "--out", tmp_path / "repeated"],
        "glob": ["-q", "facets", "--lidar", f"{tmp_path / 'tiles'}/*.laz",
                 "--out", tmp_path / "glob"],
    }
    for name, args in runs.items():
        result = run_pcassoc(*args)
        assert result.returncode == 0, f"{name}: {result.stderr}"
    expected = (tmp_path / "repeated" / "facets.csv").read_bytes()
    assert len(expected.splitlines()) > 50
    for name in ("spread", "glob"):
        assert (tmp_path / name / "facets.csv").read_bytes() == expected, name


def test_link_takes_tiles_after_one_option_as_it_takes_repeated_options(tmp_path):
    paths = _split_tile(tmp_path / "tiles")
    las = laspy.read(SAMPLE)
    ground = np.flatnonzero(np.asarray(las.classification) == 2)[::20000][:12]
    x, y, z = (np.asarray(getattr(las, c))[ground] for c in "xyz")
    table = tmp_path / "ps.csv"
    rows = ["id,x,y,z,cxx,cxy,cxz,cyy,cyz,czz"] + [
        f"g{k},{x[k]:.3f},{y[k]:.3f},{z[k] + 0.3:.3f},0.25,0,0,0.25,0,1"
        for k in range(len(ground))]
    table.write_text("\n".join(rows) + "\n")
    common = ["--ps", table, "--ps-crs", "EPSG:7415", "--lidar-crs", "EPSG:7415",
              "--no-facets", "--formats", "csv"]
    spread = run_pcassoc("-q", "link", "--lidar", *paths, *common, "--out", tmp_path / "a")
    assert spread.returncode == 0, spread.stderr
    repeated = run_pcassoc("-q", "link", *[a for p in paths for a in ("--lidar", p)], *common,
                           "--out", tmp_path / "b")
    assert repeated.returncode == 0, repeated.stderr
    links = (tmp_path / "a" / "links.csv").read_bytes()
    assert links == (tmp_path / "b" / "links.csv").read_bytes()
    assert links.count(b",linked,") == len(ground)
