"""``pcassoc link --citymodel`` and pipelines with ``[citymodel]``, as a user runs them:
real CityJSON files (Zürich with its CRS, Den Haag without) as the only targets,
scatterers planted on their surfaces with Sentinel-1-like error ellipsoids; a generated
house beside the Delft sample's LiDAR buildings; the combinations refused in one line.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from cli_run import csv_rows, run_pcassoc
from conftest import REPO, assert_one_line_error, shared_file
from pcassoc.facets.citymodel import read_citymodel
from pcassoc.sar.covariance import jacobian_from_angles, radar_covariance
from tests.facets.test_citymodel import HOUSE, city_json, house_geometry

SAMPLE = REPO / "samples" / "delft" / "delft_lidar.laz"
ZURICH = "citymodels/cjio/zurich_subset_lod2.json"
DEN_HAAG = "citymodels/cjio/DH_01_subs.city.json"
#: a descending Sentinel-1 track and the scatterers' 1-sigma range, azimuth, cross range
HEADING_DEG, INCIDENCE_DEG = 196.2, 24.2
SIGMA_RAC_M = (0.5, 0.3, 1.5)
COV6 = ("cxx", "cxy", "cxz", "cyy", "cyz", "czz")
#: where the generated house stands in the sample tile: open ground (RD New + NAP)
HOUSE_ORIGIN = np.array([84405.0, 447470.0, 0.45])
#: sample scatterers on the LiDAR's own buildings (tests/test_cli_link.py: b56, h20)
ON_LIDAR = [("b56", 84520.0, 447475.0, 12.75), ("h20", 84420.2, 447385.0, 8.45)]




def _write_table(path: Path, ids, xyz: np.ndarray, cov: np.ndarray, extras=None) -> Path:
    """A pcassoc table: id, x, y, z, cxx..czz (and extra columns {name: values})."""
    extras = extras or {}
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["id", "x", "y", "z", *COV6, *extras])
        for k, ps_id in enumerate(ids):
            c = cov[k]
            writer.writerow([ps_id, *(f"{v:.4f}" for v in xyz[k]),
                             *(f"{v:.8g}" for v in (c[0, 0], c[0, 1], c[0, 2], c[1, 1],
                                                    c[1, 2], c[2, 2])),
                             *(values[k] for values in extras.values())])
    return path


def _plant(path: Path, model_file: Path, crs: str | None, n: int, seed: int) -> Path:
    """``n`` scatterers on member points of distinct walls and roofs (≥ 20 m²) of the city
    model, displaced by their own radar error (seeded), with the truth: the model's
    object id (CityJSON root) and the surface."""
    model = read_citymodel(model_file, crs)
    facets = model.facets
    labels = facets.surface_labels()
    rng = np.random.default_rng(seed)
    eligible = np.flatnonzero(np.isin(labels, ["roof", "facade"]) & (facets.area_m2 >= 20.0))
    chosen = rng.choice(eligible, size=min(n, len(eligible)), replace=False)
    starts = np.concatenate([[0], np.cumsum(facets.n_points)])
    jacobian = jacobian_from_angles(np.full(len(chosen), HEADING_DEG),
                                    np.full(len(chosen), INCIDENCE_DEG))
    cov = radar_covariance(*SIGMA_RAC_M, jacobian)
    true_xyz = np.array([facets.point_xyz[rng.integers(starts[f], starts[f + 1])]
                         for f in chosen])
    noise = np.einsum("nij,nj->ni", np.linalg.cholesky(cov), rng.normal(size=(len(chosen), 3)))
    return _write_table(path, [f"C{k:02d}" for k in range(len(chosen))], true_xyz + noise, cov,
                        {"truth_object": [model.object_names[int(facets.object_id[f])]
                                          for f in chosen],
                         "truth_surface": labels[chosen].tolist()})


def _model_names(out: Path) -> dict[int, str]:
    return {int(r["object_id"]): r["model_object"] for r in csv_rows(out / "model_objects.csv")}


def _share_on_the_true_object(out: Path) -> float:
    names = _model_names(out)
    rows = csv_rows(out / "links.csv")
    assert all(r["status"] == "linked" for r in rows), [r for r in rows
                                                       if r["status"] != "linked"]
    return np.mean([names.get(int(r["object_id"])) == r["truth_object"] for r in rows])


# --------------------------------------------------------------------------- Zürich


@pytest.fixture(scope="module")
def zurich_run(tmp_path_factory):
    """40 scatterers on Zürich's walls and roofs linked to the model alone (no LiDAR)."""
    path = shared_file(ZURICH)
    folder = tmp_path_factory.mktemp("zurich")
    table = _plant(folder / "ps.csv", path, None, 40, seed=7)
    out = folder / "out"
    result = run_pcassoc("link", "--citymodel", path, "--ps", table, "--out", out)
    assert result.returncode == 0, result.stderr
    return result, path, out


def test_zurich_scatterers_link_to_their_buildings_without_lidar(zurich_run):
    result, path, out = zurich_run
    assert "Traceback" not in result.stderr
    assert _share_on_the_true_object(out) >= 0.9
    rows = csv_rows(out / "links.csv")
    # the links are on the model's surfaces, in its CRS (CH1903+ / LV95: x ≈ 2.68e6)
    assert all(2.6e6 < float(r["x"]) < 2.7e6 and float(r["mahalanobis2"]) < 16.27 for r in rows)
    surfaces = [r["surface"] == r["truth_surface"] for r in rows]
    assert np.mean(surfaces) >= 0.6  # roofs and walls meet at the eaves: some swap


def test_zurich_model_objects_and_report(zurich_run):
    result, path, out = zurich_run
    document = json.loads(path.read_text())
    roots = {name for name, item in document["CityObjects"].items() if not item.get("parents")}
    names = _model_names(out)
    assert sorted(names) == list(range(len(names)))  # no LiDAR: the model's ids from 0
    assert set(names.values()) <= roots and len(names) == 49
    assert {r["source"] for r in csv_rows(out / "model_objects.csv")} == {str(path)}
    # the vertical check ran against the model's surface points, and passed
    assert "vertical check: 40 of 40 scatterers compared" in result.stdout
    assert "city model" in result.stdout and "49 objects" in result.stdout
    assert f"wrote {out / 'model_objects.csv'}" in result.stdout
    assert not (out / "facets.csv").exists()  # only with --write-facets


# --------------------------------------------------------------------------- Den Haag


def test_den_haag_needs_its_crs_and_links_with_it(tmp_path):
    path = shared_file(DEN_HAAG)
    out = tmp_path / "out"
    table = _plant(tmp_path / "ps.csv", path, "EPSG:7415", 8, seed=3)
    refused = run_pcassoc("-q", "link", "--citymodel", path, "--ps", table, "--out", out)
    assert_one_line_error(refused, "DH_01_subs.city.json", "no CRS", "--citymodel-crs")
    assert not out.exists()
    result = run_pcassoc("-q", "link", "--citymodel", path, "--citymodel-crs", "EPSG:7415",
                  "--ps", table, "--out", out)
    assert result.returncode == 0, result.stderr
    assert _share_on_the_true_object(out) >= 0.75
    assert len(_model_names(out)) == 4


# --------------------------------------------------------------------------- with LiDAR


@pytest.fixture(scope="module")
def house(tmp_path_factory):
    """A generated LOD2 house (CityJSON 2.0, EPSG:7415) on open ground of the sample."""
    folder = tmp_path_factory.mktemp("house")
    document = city_json("2.0", house_geometry("Solid", "2.2"), transform=False)
    document["vertices"] = (HOUSE + HOUSE_ORIGIN).tolist()
    path = folder / "house.city.json"
    path.write_text(json.dumps(document))
    return path


def _house_table(path: Path, with_lidar_buildings: bool) -> Path:
    """Two scatterers on the house's east gable wall (x = origin + 10 m), and the
    sample's two on LiDAR buildings; an anisotropic ~0.5 m covariance."""
    planted = [("m1", *(HOUSE_ORIGIN + [10.2, 3.0, 2.55])),
               ("m2", *(HOUSE_ORIGIN + [10.1, 5.5, 4.05]))]
    if with_lidar_buildings:
        planted += ON_LIDAR
    cov = np.tile(np.array([[0.30, 0.05, 0.02], [0.05, 0.20, 0.01], [0.02, 0.01, 0.25]]),
                  (len(planted), 1, 1))
    return _write_table(path, [p[0] for p in planted], np.array([p[1:] for p in planted]), cov)


def test_lidar_and_city_model_objects_do_not_collide(house, tmp_path):
    out = tmp_path / "out"
    table = _house_table(tmp_path / "ps.csv", with_lidar_buildings=True)
    result = run_pcassoc("-q", "link", "--lidar", SAMPLE, "--citymodel", house, "--ps", table,
                  "--out", out, "--write-facets")
    assert result.returncode == 0, result.stderr
    names = _model_names(out)
    assert list(names.values()) == ["house-1"]
    facets = csv_rows(out / "facets.csv")
    model_ids = set(names)
    lidar_ids = {int(f["object_id"]) for f in facets} - model_ids - {-1}
    assert lidar_ids, "no LiDAR buildings"
    # the model's objects are numbered after the LiDAR's: no id means two buildings
    assert min(model_ids) == max(lidar_ids) + 1
    # the house's facets are all in facets.csv: 7 surfaces of one object
    assert sum(int(f["object_id"]) in model_ids for f in facets) == 7
    by_id = {r["ps_id"]: r for r in csv_rows(out / "links.csv")}
    for ps_id in ("m1", "m2"):
        assert by_id[ps_id]["status"] == "linked"
        assert int(by_id[ps_id]["object_id"]) in model_ids
        assert by_id[ps_id]["surface"] == "facade"
    lidar_links = {int(by_id[ps_id]["object_id"]) for ps_id, *_ in ON_LIDAR}
    assert lidar_links <= lidar_ids and len(lidar_links) == 2


# --------------------------------------------------------------------------- pipeline


def test_pipeline_with_a_city_model_and_no_lidar(house, tmp_path):
    table = _house_table(tmp_path / "ps.csv", with_lidar_buildings=False)
    pipeline = tmp_path / "model.toml"
    pipeline.write_text(f'[citymodel]\npath = "{house}"\nspacing_m = 0.5\nsigma_m = 0.2\n'
                        '[ps]\npath = "ps.csv"\n'
                        '[link]\nvertical_tolerance_m = 5.0\n'
                        '[output]\ndir = "out"\n')
    result = run_pcassoc("-q", "run", pipeline)
    assert result.returncode == 0, result.stderr
    out = tmp_path / "out"
    assert _model_names(out) == {0: "house-1"}
    rows = csv_rows(out / "links.csv")
    assert [r["ps_id"] for r in rows] == ["m1", "m2"]
    assert all(r["status"] == "linked" and r["object_id"] == "0" and r["surface"] == "facade"
               for r in rows)
    # the members' covariance is the model's sigma_m across the wall: the link's point is
    # on the wall's plane x = origin + 10 m
    assert all(float(r["x"]) == pytest.approx(HOUSE_ORIGIN[0] + 10.0, abs=1e-3) for r in rows)


def test_pipeline_with_a_city_model_and_no_lidar_refuses_workers(house, tmp_path):
    table = _house_table(tmp_path / "ps.csv", with_lidar_buildings=False)
    pipeline = tmp_path / "model.toml"
    pipeline.write_text(f'[citymodel]\npath = "{house}"\n[ps]\npath = "{table}"\n'
                        '[output]\ndir = "out"\n')
    result = run_pcassoc("-q", "run", pipeline, "--workers", "1")
    assert_one_line_error(result, "model.toml", "[citymodel]", "--workers")
    assert not (tmp_path / "out").exists()


def test_link_with_a_city_model_and_no_lidar_refuses_workers(house, tmp_path):
    out = tmp_path / "out"
    table = _house_table(tmp_path / "ps.csv", with_lidar_buildings=False)
    result = run_pcassoc("-q", "link", "--citymodel", house, "--ps", table, "--out", out,
                         "--workers", "1")
    assert_one_line_error(result, "--workers", "city model")
    assert not out.exists()


def test_link_with_a_city_model_and_lidar_runs_on_workers(house, tmp_path):
    """Tile by tile on a Dask worker, the LiDAR and the model give the single run's links
    and model objects."""
    table = _house_table(tmp_path / "ps.csv", with_lidar_buildings=True)
    common = ("--lidar", SAMPLE, "--citymodel", house, "--ps", table, "--no-ellipsoids")
    single = run_pcassoc("-q", "link", *common, "--out", tmp_path / "single")
    tiled = run_pcassoc("-q", "link", *common, "--out", tmp_path / "tiled", "--workers", "1")
    assert single.returncode == 0 and tiled.returncode == 0, tiled.stderr
    for name in ("links.csv", "model_objects.csv"):
        assert (tmp_path / "tiled" / name).read_bytes() == \
            (tmp_path / "single" / name).read_bytes(), name
    assert list(_model_names(tmp_path / "tiled").values()) == ["house-1"]


def test_a_city_model_of_another_country_is_refused_before_linking(tmp_path):
    """A Zürich model (LV95) with scatterers of the Delft sample (RD New + NAP): the
    scatterers, moved into LV95, lie hundreds of kilometres from the model."""
    document = city_json("2.0", house_geometry("Solid", "2.2"), transform=False)
    document["vertices"] = (HOUSE + np.array([2683000.0, 1248000.0, 400.0])).tolist()
    document["metadata"] = {"referenceSystem": "https://www.opengis.net/def/crs/EPSG/0/2056"}
    model = tmp_path / "zurich.city.json"
    model.write_text(json.dumps(document))
    table = _house_table(tmp_path / "ps.csv", with_lidar_buildings=False)
    out = tmp_path / "out"
    # without --ps-crs the table is read in the model's CRS: RD numbers taken as LV95
    result = run_pcassoc("link", "--citymodel", model, "--ps", table, "--out", out)
    line = assert_one_line_error(result, "no scatterer reaches the city model", "--ps-crs",
                                 "CH1903+ / LV95")
    assert "m from their extent (x 2683000.0" in line
    assert not out.exists()
    # with it, the missing offline route between the two CRSs is said at once
    result = run_pcassoc("link", "--citymodel", model, "--ps", table, "--ps-crs", "EPSG:7415",
                         "--out", out)
    assert_one_line_error(result, "no accurate transformation", "LV95")
    assert not out.exists()
