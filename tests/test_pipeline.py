"""Pipeline files: validation errors name the key and the file."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import REPO
from pcassoc.errors import ConfigError
from pcassoc.pipeline import load_pipeline

GOOD = '[lidar]\npaths = ["a.laz"]\n[output]\ndir = "out"\n'


@pytest.mark.parametrize("text, message", [
    (GOOD + "[extra]\nx = 1\n", "unknown section \\[extra\\]"),
    ('[lidar]\npaths = ["a.laz"]\ncrss = "EPSG:7415"\n[output]\ndir = "o"\n',
     "unknown key lidar.crss"),
    ('[lidar]\npaths = ["a.laz"]\n', "missing section \\[output\\]"),
    ('[lidar]\n[output]\ndir = "o"\n', "missing key lidar.paths"),
    ('[lidar]\npaths = "a.laz"\n[output]\ndir = "o"\n', "lidar.paths must be list"),
    (GOOD + "[facets]\nseed = 1.5\n", "facets.seed must be int"),
    (GOOD + "[facets]\nreconstruct_facades = 1\n", "facets.reconstruct_facades must be bool"),
    (GOOD + "[downsample]\nvoxel_m = true\n", "downsample.voxel_m must be"),
    (GOOD + '[facets]\ncovariance = "round"\n', None),
    ("[lidar\n", "not valid TOML"),
    ('[lidar]\npaths = []\n[output]\ndir = "o"\n', "non-empty list"),
    (GOOD + '[[ps]]\npath = "a.csv"\n[[ps]]\npath = "b.csv"\nlook = 3\n',
     "unknown key ps\\[1\\].look"),
    (GOOD + '[[ps]]\npath = "a.csv"\n[[ps]]\ntrack = "b"\n', "missing key ps\\[1\\].path"),
    (GOOD + '[[ps]]\npath = "a.csv"\nincidence_deg = 30\n', "incidence_deg needs its pair"),
    (GOOD + '[radar]\nproduct = "p.toml"\nps = ["a.csv"]\ncorrections = {tides = false}\n',
     "unknown key radar.corrections.tides"),
    (GOOD + '[radar]\nproduct = "p.toml"\nps = ["a.csv"]\ncorrections = {bistatic = 0}\n',
     "radar.corrections.bistatic must be true or false"),
    (GOOD + '[radar]\nproduct = "p.toml"\nps = "a.csv"\n', "radar.ps must be list"),
    (GOOD + '[calibration]\nreflectors = "r.csv"\npeaks = "p.csv"\n', "needs a \\[radar\\]"),
    (GOOD + '[ps]\npath = "a.csv"\n[link]\nmethod = "closest"\n', "link.method: expected"),
    (GOOD + '[ps]\npath = "a.csv"\n[link]\ncompare = ["euclid"]\n', "link.compare: expected"),
    (GOOD + '[ps]\npath = "a.csv"\n[link]\ngate = 1.5\n', r"link.gate: expected a probability in \(0, 1\)"),
    (GOOD + '[ps]\npath = "a.csv"\n[truth]\nscene = "t.json"\n', "exactly one of"),
    (GOOD + '[link]\ngate = 0.99\n', "need scatterers"),
    # a facets-only pipeline would leave these out without a word
    (GOOD + '[citymodel]\npath = "house.city.json"\n', "\\[citymodel\\] need scatterers"),
    (GOOD + '[plots]\nformats = ["png"]\n[view]\n', "\\[plots\\]/\\[view\\] need scatterers"),
    (GOOD + '[ps]\n', "missing key ps.path"),
    (GOOD + '[radar]\nproduct = "p.toml"\nps = ["a.csv"]\ntide_model = "iers"\n',
     "radar.tide_model: expected one of pytmd, pysolid"),
    (GOOD + '[footprints]\nsigma_m = "small"\n',
     "footprints.sigma_m must be"),
])
def test_bad_pipeline_files(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    if message is None:  # valid syntax; the value is checked when the stage is built
        load_pipeline(path)
        return
    with pytest.raises(ConfigError, match=message) as caught:
        load_pipeline(path)
    assert str(path) in str(caught.value)


def test_paths_resolve_relative_to_the_file():
    config = load_pipeline(REPO / "pipelines" / "delft_sample.toml")
    assert config["lidar"]["paths"] == [str(REPO / "samples" / "delft" / "delft_lidar.laz")]
    assert config["output"]["dir"] == str(REPO / "out" / "delft_sample")
    assert config["radar"]["ps"][0] == str(REPO / "samples" / "asar_delft" / "ps_master_radar.csv")
    assert config["truth"]["scene"] == str(REPO / "samples" / "delft" / "truth.json")


@pytest.fixture(scope="module")
def sample_run(tmp_path_factory):
    """The demo's pipeline, run once for the tests below: (result, output folder)."""
    from pcassoc.pipeline import run_pipeline

    tmp_path = tmp_path_factory.mktemp("sample")
    text = (REPO / "pipelines" / "delft_sample.toml").read_text()
    base = REPO / "pipelines"
    text = text.replace('"../', f'"{base}/../').replace(f'dir = "{base}/../out/delft_sample"',
                                                         f'dir = "{tmp_path / "out"}"')
    path = tmp_path / "sample.toml"
    path.write_text(text)
    return run_pipeline(path), tmp_path / "out"


def truth_tables(report: str) -> dict[str, dict[str, tuple[float, float, bool, bool]]]:
    """The report's scores against the planted truth, parsed here from its text:
    {table label: {method: (right object %, right facet %, marked best on each)}}."""
    lines = report.splitlines()
    start = next(k for k, line in enumerate(lines) if line.startswith("against the planted"))
    tables: dict[str, dict[str, tuple[float, float, bool, bool]]] = {}
    label = ""
    for line in lines[start + 1:]:
        if not line.startswith("  "):
            break
        if line.strip().endswith(":"):
            label = line.strip()[:-1]
            continue
        method, rest = line.split(None, 1)
        obj, facet = rest.split("right object")[1].split("right facet")
        (obj_share, obj_mark), (facet_share, facet_mark) = (
            v.split("%") for v in (obj, facet))
        tables.setdefault(label, {})[method] = (float(obj_share), float(facet_share),
                                                obj_mark.strip() == "*",
                                                facet_mark.strip() == "*")
    return tables


def test_the_sample_pipeline_end_to_end(sample_run):
    """The demo: calibrate, position, facets, link, report against the planted truth."""
    import csv

    result, out = sample_run
    assert {"calibration", "positioned_ps_master_radar", "positioned_ps_scene_radar", "csv",
            "geojson", "ply", "ellipsoids"} <= set(result.outputs)
    assert "a_cal = 1.5" in result.report and "r_cal = 2.8" in result.report
    rows = list(csv.DictReader(open(result.outputs["csv"])))
    # [link] visibility = true: a scatterer whose gate holds only hidden candidates stays
    # unlinked with its reason (one, low in a 2 m alley whose walls are reconstructed at
    # the eaves); the tests decide a few links
    # the descending track's 194 (positioned here) and the ascending track's 191
    assert len(rows) == 385
    assert sum(r["track"] == "descending" for r in rows) == 194
    unlinked = [r for r in rows if r["status"] != "linked"]
    assert len(unlinked) <= 2
    assert all(r["reason"] == "no_visible_candidate_in_gate" for r in unlinked)
    assert "visibility:" in result.report and "hidden by facets" in result.report
    assert 1 <= sum(r["visibility_decided"] == "1" for r in rows) <= 20
    church = [r for r in rows if r["ps_id"].startswith("PS")]
    assert len(church) == 6 and len({r["object_id"] for r in church}) == 1
    assert int(church[0]["object_id"]) >= 0
    # [plots] and [view]: the pictures and the page, named among the outputs
    for name in ("plots/map_objects.png", "plots/ellipsoid_PS1.png", "view.html",
                 "facets.ply", "plots/map_motion.png", "objects.gpkg"):
        assert (out / name).is_file(), name
        assert out / name in result.outputs.values(), name
    assert (out / "plots" / "map_objects.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the 3-D page tells the two tracks apart: a marker symbol each, named in its legend
    page = (out / "view.html").read_text()
    assert '"name":"track descending"' in page and '"name":"track ascending"' in page
    # [deformation]: the planted finding — the church (its object) moves with the seasons,
    # in step with the temperature; the ground subsides without a seasonal term
    objects = {(r["object_id"], r["surface"]): r
               for r in csv.DictReader(open(out / "objects.csv"))}
    church_object = objects[(church[0]["object_id"], "all")]
    assert float(church_object["amplitude_m"]) == pytest.approx(0.0019, abs=0.0003)
    assert 190 <= float(church_object["peak_day_of_year"]) <= 215
    assert float(church_object["temperature_correlation"]) > 0.9
    ground = objects[("-1", "all")]
    assert float(ground["velocity_m_per_yr"]) == pytest.approx(-0.002, abs=0.0003)
    assert abs(float(ground["temperature_correlation"])) < 0.3


def test_the_sample_recovers_each_building_s_planted_up_and_east(sample_run):
    """Two tracks (descending in radar coordinates, ascending positioned): every object's
    up and east in objects.csv within 3 of its standard errors of the motion planted in
    samples/asar_delft/object_motion.csv.  Each object found is matched here to the true
    object most of its scatterers' truth_facet belong to (samples/delft/truth.json)."""
    import csv
    from collections import Counter

    result, out = sample_run
    assert "east and up" in result.report and "within 3 standard errors" in result.report
    facet_object = {f["facet_id"]: f["object_id"] for f in json.loads(
        (REPO / "samples" / "delft" / "truth.json").read_text())["facets"]}
    links = list(csv.DictReader(open(out / "links.csv")))
    assert {r["track"] for r in links} == {"descending", "ascending"}
    votes: dict[str, Counter] = {}
    for r in links:
        if r["status"] == "linked":
            votes.setdefault(r["object_id"], Counter())[facet_object[int(r["truth_facet"])]] += 1
    planted = {int(r["object_id"]): (float(r["east_m_per_yr"]), float(r["up_m_per_yr"]))
               for r in csv.DictReader(open(REPO / "samples" / "asar_delft" /
                                            "object_motion.csv"))}
    rows = {r["object_id"]: r for r in csv.DictReader(open(out / "objects.csv"))
            if r["surface"] == "all"}
    assert len(rows) == 9  # eight buildings and the ground
    for object_id, row in rows.items():
        true = votes[object_id].most_common(1)[0][0]
        east, up = planted[true]
        assert row["n_tracks"] == "2" and row["motion_note"] == ""
        for value, se, known in ((row["up_velocity_m_per_yr"], row["up_velocity_se_m_per_yr"],
                                  up), (row["east_velocity_m_per_yr"],
                                        row["east_velocity_se_m_per_yr"], east)):
            assert 0 < float(se) < 0.0005, row
            assert abs(float(value) - known) <= 3 * float(se), (object_id, true, row)


def test_the_sample_s_church_dilates_upwards_with_the_seasons(sample_run):
    """The planted thermal dilation is vertical (0.25 mm/°C on the church): the tracks'
    annual terms combined give an up amplitude of 0.25 mm/°C times the temperature's
    annual amplitude at the epochs (fitted here by least squares), peaking in July, and
    hardly any east."""
    import csv

    _, out = sample_run
    temperature = list(csv.DictReader(open(REPO / "samples" / "asar_delft" /
                                           "temperature.csv")))
    day = np.array([np.datetime64(r["date"]) for r in temperature])
    value = np.array([float(r["value"]) for r in temperature])
    tau = (day - np.datetime64("2000-01-01")) / np.timedelta64(1, "D") / 365.25
    design = np.column_stack([np.ones(len(tau)), np.sin(2 * np.pi * tau),
                              np.cos(2 * np.pi * tau)])
    _, a_s, a_c = np.linalg.lstsq(design, value, rcond=None)[0]
    expected = 0.00025 * np.hypot(a_s, a_c)
    links = list(csv.DictReader(open(out / "links.csv")))
    church = next(r["object_id"] for r in links if r["ps_id"] == "PS1")
    row = next(r for r in csv.DictReader(open(out / "objects.csv"))
               if r["object_id"] == church and r["surface"] == "all")
    assert abs(float(row["up_amplitude_m"]) - expected) < 3 * float(row["up_amplitude_se_m"]) \
        + 0.00005, (row["up_amplitude_m"], expected)
    assert 190 <= float(row["up_peak_day_of_year"]) <= 215
    assert float(row["east_amplitude_m"]) < 0.15 * float(row["up_amplitude_m"])


def test_the_sample_compares_all_four_methods_on_the_same_candidates(sample_run):
    """With visibility on, the report scores every method under the same visibility
    tests and again without them, labelled; the best of each column is marked, so a
    baseline that wins (Mahalanobis on the right facet, here) shows it."""
    result, _ = sample_run
    tables = truth_tables(result.report)
    methods = {"bhattacharyya", "mahalanobis", "euclidean", "look"}
    assert set(tables) == {"with visibility", "without visibility"}
    for label, shares in tables.items():
        assert set(shares) == methods, label
        for column in (0, 1):
            best = max(v[column] for v in shares.values())
            marked = {m for m, v in shares.items() if v[2 + column]}
            assert marked == {m for m, v in shares.items() if v[column] == best}, (label,
                                                                                   column)
        bhattacharyya = shares["bhattacharyya"]
        assert bhattacharyya[0] >= 95.0, label
        assert bhattacharyya[0] >= max(shares[m][0] for m in methods - {"bhattacharyya"})
        assert bhattacharyya[1] >= 93.0, label
    # the filter changes every method's links, not only the main method's
    for method in methods:
        assert tables["with visibility"][method] != tables["without visibility"][method]


def test_the_sample_page_renders_in_a_browser(sample_run, tmp_path):
    """A headless Chromium screenshot of the sample's page: not blank, and the scene's
    colours (the church's links and the ground's facets) drawn in the 3-D area.  Skipped,
    with the reason, where no browser is installed."""
    import numpy as np
    from PIL import Image

    from tests.plot.test_html_view import run_chromium

    _, out = sample_run
    png = tmp_path / "view.png"
    result = run_chromium((out / "view.html").as_uri(), f"--screenshot={png}",
                          timeout_s=180.0)
    assert png.is_file(), result.stderr[-2000:]
    rgb = np.asarray(Image.open(png).convert("RGB")).astype(np.int64)
    plot_area = rgb[120:760, 100:800]
    assert plot_area.std() > 10.0
    distinct = len(np.unique(plot_area.reshape(-1, 3) // 16, axis=0))
    assert distinct > 50, distinct  # a drawn scene, not a blank page or a lone message


def test_bad_stage_value_is_a_config_error(tmp_path):
    from pcassoc.pipeline import run_pipeline

    sample = REPO / "samples" / "delft" / "delft_lidar.laz"
    path = tmp_path / "p.toml"
    path.write_text(f'[lidar]\npaths = ["{sample}"]\n[facets]\ncovariance = "round"\n'
                    '[output]\ndir = "out"\n')
    with pytest.raises(ConfigError, match="covariance"):
        run_pipeline(path)
    assert not (tmp_path / "out").exists()


def test_ps_section_of_a_mapped_table_becomes_reader_options():
    from pcassoc.io.series_columns import SeriesColumns
    from pcassoc.pipeline import _ps_reader_options

    options = _ps_reader_options({"path": "own.csv", "format": "mapped", "sensor": "ers",
                                  "columns": {"id": "PS_ID", "lat": "LAT"},
                                  "series": r"D(\d{8})", "series_unit": "m"})
    assert options == {"sensor": "ers", "columns": {"id": "PS_ID", "lat": "LAT"},
                       "series": SeriesColumns(r"D(\d{8})", "m")}


def test_ps_look_angles_come_in_pairs(tmp_path):
    from pcassoc.pipeline import run_pipeline

    sample = REPO / "samples" / "delft" / "delft_lidar.laz"
    path = tmp_path / "p.toml"
    path.write_text(f'[lidar]\npaths = ["{sample}"]\n[ps]\npath = "ps.csv"\n'
                    f'incidence_deg = 24.2\n[output]\ndir = "{tmp_path / "out"}"\n')
    with pytest.raises(ConfigError, match="incidence_deg needs its pair") as err:
        run_pipeline(path)
    assert str(err.value).count(str(path)) == 1
    assert not (tmp_path / "out").exists()
