"""Pictures and the 3-D page from the command line: ``pcassoc link --plot --view
--write-facets`` on the Delft sample, ``pcassoc plot`` and ``pcassoc view`` redrawing its
output folder, a tiled run with pictures, and the picture options refused in one line
before anything is written.
"""

from __future__ import annotations

import base64
import csv
import json
import re
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import laspy
import numpy as np
import pytest

from cli_run import csv_rows, run_pcassoc
from conftest import REPO, assert_one_line_error
from pcassoc.plot.scene import Scene

SAMPLE = REPO / "samples" / "delft" / "delft_lidar.laz"
#: (id, x, y, z) a few decimetres off facets of samples/delft/truth.json (RD New + NAP),
#: as in tests/test_cli_link.py: church nave and tower roofs, the block's roof and west
#: wall, a house roof, the street
NEAR = [("r7", 84456.3, 447444.2, 19.2), ("t12", 84438.5, 447445.3, 44.2),
        ("b56", 84520.0, 447475.0, 12.75), ("b55", 84504.8, 447475.0, 6.7),
        ("h20", 84420.2, 447385.0, 8.45), ("g0", 84480.0, 447420.0, 0.6)]
#: an anisotropic covariance (m², RD axes), about 0.5 m 1-sigma
COV_VALUES = (0.30, 0.05, 0.02, 0.20, 0.01, 0.25)
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: x of the tiles' split: the sample cut into a west and an east tile
SPLIT_X = 84480.0




def _table(path: Path) -> Path:
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["id", "x", "y", "z", "cxx", "cxy", "cxz", "cyy", "cyz", "czz"])
        writer.writerows([[*scatterer, *COV_VALUES] for scatterer in NEAR])
    return path


def _page_data(path: Path) -> dict:
    """The data block of a view.html (the page's own JSON, as its script reads it)."""
    text = path.read_text()
    assert "<script src=" not in text  # self-contained: plotly.js is inlined
    match = re.search(r'<script type="application/json" id="pcassoc-data">(.*?)</script>',
                      text, re.S)
    assert match, f"{path}: no data block"
    return json.loads(match.group(1))


def _typed(block: dict) -> np.ndarray:
    """A plotly typed array ({'dtype', 'bdata'}: base64 little-endian) as numpy."""
    return np.frombuffer(base64.b64decode(block["bdata"]), dtype=np.dtype(block["dtype"]))


def _assert_png(path: Path) -> None:
    assert path.read_bytes()[:8] == PNG_SIGNATURE, path
    assert path.stat().st_size > 5_000, path  # a drawn figure, not an empty canvas


@pytest.fixture(scope="module")
def pictured(tmp_path_factory):
    """The sample linked with pictures, the page and the facets: (result, out)."""
    folder = tmp_path_factory.mktemp("pictured")
    out = folder / "out"
    result = run_pcassoc("link", "--lidar", SAMPLE, "--ps", _table(folder / "ps.csv"), "--out", out,
                  "--plot", "png", "--plot-ps", "b55", "--view", "--write-facets")
    assert result.returncode == 0, result.stderr
    return result, out


def test_link_writes_pictures_page_and_facets(pictured):
    result, out = pictured
    assert "Traceback" not in result.stderr
    _assert_png(out / "plots" / "map_objects.png")
    _assert_png(out / "plots" / "ellipsoid_b55.png")
    # the one asked for, and no others (the default 'most ambiguous' views are replaced)
    assert sorted(p.name for p in (out / "plots").iterdir()) == ["ellipsoid_b55.png",
                                                                  "map_objects.png"]
    for name in ("facets.csv", "facets.geojson", "facets.ply", "facet_points.ply",
                 "view.html", "links.csv"):
        assert (out / name).is_file(), name
        assert f"wrote {out / name}" in result.stdout
    assert f"pictures: 2 files in {out / 'plots'}" in result.stdout


def test_the_page_holds_the_links(pictured):
    _, out = pictured
    data = _page_data(out / "view.html")
    links = csv_rows(out / "links.csv")
    assert data["ids"] == [r["ps_id"] for r in links]
    assert _typed(data["object_id"]).tolist() == [int(r["object_id"]) for r in links]
    assert _typed(data["linked"]).tolist() == [int(r["status"] == "linked") for r in links]


def test_plot_and_view_redraw_the_output_folder(pictured):
    _, out = pictured
    svg = out / "svg"
    result = run_pcassoc("plot", out, "--plot", "svg", "--out", svg, "--plot-ps", "t12")
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in svg.iterdir()) == ["ellipsoid_t12.svg", "map_objects.svg"]
    for path in svg.iterdir():
        root = ElementTree.parse(path).getroot()  # well-formed SVG
        assert root.tag.endswith("svg")
        assert f"wrote {path}" in result.stdout
    page = out / "v2.html"
    result = run_pcassoc("view", out, "--out", page)
    assert result.returncode == 0, result.stderr
    redrawn, first = _page_data(page), _page_data(out / "view.html")
    # the same scatterers and links, read back from links.csv and facets.ply
    assert redrawn["ids"] == first["ids"]
    for key in ("object_id", "facet_id", "linked"):
        assert _typed(redrawn[key]).tolist() == _typed(first[key]).tolist(), key


def test_plot_and_view_draw_a_facets_only_run_and_a_redraw_keeps_the_crs(pictured, tmp_path):
    _, out = pictured
    facets_only = tmp_path / "facets_run"
    result = run_pcassoc("-q", "facets", "--lidar", SAMPLE, "--out", facets_only)
    assert result.returncode == 0, result.stderr
    drawn = run_pcassoc("plot", facets_only)
    assert drawn.returncode == 0, drawn.stderr
    _assert_png(facets_only / "plots" / "map_objects.png")
    viewed = run_pcassoc("view", facets_only)
    assert viewed.returncode == 0 and (facets_only / "view.html").stat().st_size > 0
    # links.csv and links.ply alone (no facets written): the CRS comes from links.ply
    bare = tmp_path / "bare"
    bare.mkdir()
    for name in ("links.csv", "links.ply"):
        (bare / name).write_bytes((out / name).read_bytes())
    scene = Scene.from_output_dir(bare)
    assert scene.crs is not None and scene.crs.to_epsg() == 7415


def test_plot_of_a_folder_without_a_run_is_one_line(tmp_path):
    result = run_pcassoc("plot", tmp_path / "nothing")
    assert_one_line_error(result, "nothing", "not a folder", "links.csv")


@pytest.mark.parametrize("options, words", [
    (["--plot", "png", "--plot-ps", "nope"], ["--plot-ps", "'nope'", "ps.csv"]),
    (["--plot-ps", "b55"], ["plot-ps", "--plot png"]),
])
def test_bad_picture_options_are_one_line_and_write_nothing(tmp_path, options, words):
    out = tmp_path / "out"
    result = run_pcassoc("-q", "link", "--lidar", SAMPLE, "--ps", _table(tmp_path / "ps.csv"),
                  "--out", out, "--no-facets", *options)
    assert_one_line_error(result, *words)
    assert not out.exists()


@pytest.mark.slow  # ~13 s: two tiles, three runs
def test_tiled_run_draws_the_links(tmp_path):
    las = laspy.read(SAMPLE)
    x = np.asarray(las.x)
    tiles = []
    for name, mask in (("west", x < SPLIT_X), ("east", x >= SPLIT_X)):
        part = laspy.LasData(las.header)
        part.points = las.points[mask].copy()
        part.write(tmp_path / f"{name}.laz")
        tiles += ["--lidar", tmp_path / f"{name}.laz"]
    out = tmp_path / "out"
    result = run_pcassoc("link", *tiles, "--ps", _table(tmp_path / "ps.csv"), "--out", out,
                  "--plot", "png", "--view")
    assert result.returncode == 0, result.stderr
    assert "2 tiles, 2 with scatterers" in result.stdout
    links = csv_rows(out / "links.csv")
    assert all(r["status"] == "linked" for r in links)
    _assert_png(out / "plots" / "map_objects.png")
    # the default views: the most ambiguous linked scatterers, one file each
    views = sorted((out / "plots").glob("ellipsoid_*.png"))
    assert 1 <= len(views) <= len(NEAR)
    assert {p.stem.removeprefix("ellipsoid_") for p in views} <= {r["ps_id"] for r in links}
    # the page of a tiled run: the links without facets
    data = _page_data(out / "view.html")
    assert _typed(data["object_id"]).tolist() == [int(r["object_id"]) for r in links]
