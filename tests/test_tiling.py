"""Tiled runs: a 2×2 split equals the merged scene; schedulers, failures, resuming."""

from __future__ import annotations

import csv

import laspy
import numpy as np
import pytest

from conftest import REPO
from pcassoc.errors import PcassocError
from pcassoc.sar.covariance import jacobian_from_angles
from pcassoc.workflow import AssociationOptions, associate

SAMPLE = REPO / "samples" / "delft" / "delft_lidar.laz"
#: split lines on multiples of the reader's 16 m sort blocks and the facet rasters
SPLIT_X, SPLIT_Y = 84480.0, 447424.0


@pytest.fixture(scope="module")
def tiles(tmp_path_factory):
    """The sample scene cut into four LAS tiles at (SPLIT_X, SPLIT_Y)."""
    folder = tmp_path_factory.mktemp("tiles")
    las = laspy.read(SAMPLE)
    x, y = np.asarray(las.x), np.asarray(las.y)
    paths = []
    for name, mask in (("sw", (x < SPLIT_X) & (y < SPLIT_Y)), ("se", (x >= SPLIT_X) & (y < SPLIT_Y)),
                       ("nw", (x < SPLIT_X) & (y >= SPLIT_Y)), ("ne", (x >= SPLIT_X) & (y >= SPLIT_Y))):
        part = laspy.LasData(las.header)
        part.points = las.points[mask].copy()
        path = folder / f"tile_{name}.laz"
        part.write(path)
        paths.append(path)
    return paths


@pytest.fixture(scope="module")
def ps_table(tmp_path_factory):
    """~120 scatterers over the whole scene near roofs, walls and ground, Table I
    covariances, in every tile and close to the split lines."""
    import json

    truth = json.loads((REPO / "samples" / "delft" / "truth.json").read_text())
    rng = np.random.default_rng(11)
    jac = jacobian_from_angles(196.2, 24.2)[0]
    cov = jac @ np.diag([0.5, 0.3, 1.5]) ** 2 @ jac.T
    rows = []
    for facet in truth["facets"]:
        ring = np.asarray(facet["polygon"])
        count = 30 if facet["surface"] == "ground" else 2
        for _ in range(count):
            w = rng.dirichlet(np.ones(len(ring)))
            p = 0.5 * (w @ ring) + 0.5 * ring.mean(axis=0) + rng.multivariate_normal(np.zeros(3), cov)
            rows.append(p)
    folder = tmp_path_factory.mktemp("ps")
    path = folder / "ps.csv"
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["id", "x", "y", "z", "cxx", "cxy", "cxz", "cyy", "cyz", "czz"])
        terms = [cov[0, 0], cov[0, 1], cov[0, 2], cov[1, 1], cov[1, 2], cov[2, 2]]
        for k, p in enumerate(rows):
            writer.writerow([f"P{k:03d}", *(f"{v:.4f}" for v in p), *(f"{v:.8g}" for v in terms)])
    return path


@pytest.fixture(scope="module")
def merged(tiles, ps_table, tmp_path_factory):
    out = tmp_path_factory.mktemp("merged")
    return associate(tiles, ps_table, out, AssociationOptions())


def _csv(result):
    return result.outputs["csv"].read_text()


def test_split_equals_merged(tiles, ps_table, merged, tmp_path):
    from pcassoc.tiling import associate_tiles

    tiled = associate_tiles(tiles, ps_table, tmp_path / "tiled", AssociationOptions())
    rows = list(csv.DictReader(open(tiled.outputs["csv"])))
    assert len(rows) > 100 and sum(r["status"] == "linked" for r in rows) > 0.9 * len(rows)
    owners = {(float(r["ps_x"]) >= SPLIT_X, float(r["ps_y"]) >= SPLIT_Y) for r in rows}
    assert len(owners) == 4  # scatterers in every tile
    assert _csv(tiled) == _csv(merged)


def test_split_equals_merged_with_voxel_downsampling(tiles, ps_table, tmp_path):
    """Voxels are anchored at the CRS origin, so each tile (with its halo) downsamples
    like the merged scene."""
    from pcassoc.tiling import associate_tiles

    options = AssociationOptions(voxel_m=0.5)
    merged = associate(tiles, ps_table, tmp_path / "merged", options)
    tiled = associate_tiles(tiles, ps_table, tmp_path / "tiled", options)
    assert _csv(tiled) == _csv(merged)


def test_links_into_a_tile_without_scatterers_keep_their_ids(tiles, ps_table, merged,
                                                           tmp_path):
    """Scatterers of the north-east tile only: links to buildings and ground cells whose
    canonical (south-west-most) cell lies in a neighbour, which runs no job, still get
    facet and object ids."""
    from pcassoc.tiling import associate_tiles

    rows = list(csv.reader(open(ps_table)))
    ne = [r for r in rows[1:] if float(r[1]) >= SPLIT_X and float(r[2]) >= SPLIT_Y]
    table = tmp_path / "ne.csv"
    with open(table, "w", newline="") as handle:
        csv.writer(handle).writerows([rows[0], *ne])
    tiled = list(csv.DictReader(open(associate_tiles(tiles, table, tmp_path / "ne",
                                                     AssociationOptions()).outputs["csv"])))
    whole = {r["ps_id"]: r for r in csv.DictReader(open(merged.outputs["csv"]))}
    assert len(tiled) == len(ne) > 20
    for row in tiled:
        reference = whole[row["ps_id"]]
        # the same link as in the merged scene; numbered (not -1) wherever it is numbered
        assert (row["x"], row["y"], row["z"], row["surface"]) == \
            (reference["x"], reference["y"], reference["z"], reference["surface"])
        for name in ("facet_id", "object_id"):
            assert (row[name] == "-1") == (reference[name] == "-1"), (row["ps_id"], name)


def test_two_local_workers_give_the_same_bytes(tiles, ps_table, merged, tmp_path):
    from pcassoc.tiling import associate_tiles

    result = associate_tiles(tiles, ps_table, tmp_path / "dask", AssociationOptions(),
                             workers=2)
    for name in ("csv", "geojson", "ply"):
        assert result.outputs[name].read_bytes() == merged.outputs[name].read_bytes(), name


def test_a_failed_tile_stops_the_run_or_is_reported(tiles, ps_table, tmp_path):
    from pcassoc.tiling import associate_tiles

    broken = tmp_path / tiles[1].name
    broken.write_bytes(tiles[1].read_bytes()[: tiles[1].stat().st_size // 2])
    sources = [tiles[0], broken, tiles[2], tiles[3]]
    with pytest.raises(PcassocError) as err:
        associate_tiles(sources, ps_table, tmp_path / "stop", AssociationOptions())
    assert broken.name in str(err.value) and "--keep-going" in str(err.value)
    assert not (tmp_path / "stop" / "links.csv").exists()
    result = associate_tiles(sources, ps_table, tmp_path / "going", AssociationOptions(),
                             keep_going=True)
    assert f"failed: {broken}" in result.report
    rows = list(csv.DictReader(open(result.outputs["csv"])))
    assert len(rows) == len(list(csv.DictReader(open(ps_table))))  # every scatterer reported


def test_a_rerun_skips_finished_tiles(tiles, ps_table, merged, tmp_path, monkeypatch):
    import pcassoc.tiling as tiling

    out = tmp_path / "resume"
    tiling.associate_tiles(tiles, ps_table, out, AssociationOptions())

    def must_not_run(*args, **kwargs):
        raise AssertionError("a finished tile was computed again")

    monkeypatch.setattr(tiling, "run_tile_job", must_not_run)
    again = tiling.associate_tiles(tiles, ps_table, out, AssociationOptions())
    assert _csv(again) == _csv(merged)


def test_split_equals_merged_with_visibility(tiles, ps_table, tmp_path):
    """The occluders of a tile are its facets and points with the halo, in a local frame
    anchored on the CRS's 1024 m grid: the same rays, the same links as the merged
    scene (the sample's track: incidence 24.2°, heading 196.2°)."""
    from pcassoc.tiling import associate_tiles

    options = AssociationOptions(visibility=True, look_angles_deg=(24.2, 196.2))
    merged = associate(tiles, ps_table, tmp_path / "merged", options)
    tiled = associate_tiles(tiles, ps_table, tmp_path / "tiled", options, workers=None)
    rows = list(csv.DictReader(open(tiled.outputs["csv"])))
    assert sum(r["visibility_decided"] == "1" for r in rows) > 0  # the tests did decide
    assert _csv(tiled) == _csv(merged)


def _split_street(tmp_path) -> tuple[list, float]:
    """The dense street's LiDAR cut into two tiles at its median y: (paths, split y)."""
    las = laspy.read(REPO / "samples" / "street" / "street_lidar.laz")
    y = np.asarray(las.y)
    split = float(np.median(y))
    paths = []
    for name, mask in (("south", y < split), ("north", y >= split)):
        part = laspy.LasData(las.header)
        part.points = las.points[mask].copy()
        paths.append(tmp_path / f"street_{name}.laz")
        part.write(paths[-1])
    return paths, split


def test_split_street_with_footprints_equals_merged(tmp_path):
    """With footprints, each house is its footprint's object in both tiles; the houses
    the cut runs through are whole in the tile that owns them (the halo)."""
    from pcassoc.tiling import associate_tiles
    from pcassoc.workflow import FootprintSource

    street = REPO / "samples" / "street"
    paths, split = _split_street(tmp_path)
    options = AssociationOptions(decide="object",
                                 footprints=FootprintSource(street / "footprints.geojson"))
    table = street / "ps_street.csv"
    merged = associate(paths, table, tmp_path / "merged", options)
    tiled = associate_tiles(paths, table, tmp_path / "tiled", options)
    rows = list(csv.DictReader(open(tiled.outputs["csv"])))
    objects = {int(r["object_id"]) for r in rows if r["status"] == "linked"} - {-1}
    assert len(objects) == 17  # one per house, on both sides of the cut
    assert {float(r["ps_y"]) >= split for r in rows if int(r["object_id"] or -1) >= 0} \
        == {False, True}
    assert _csv(tiled) == _csv(merged)
    # without footprints the houses of a row are one object: the footprints did count
    plain = associate_tiles(paths, table, tmp_path / "plain", AssociationOptions(decide="object"))
    assert len({int(r["object_id"]) for r in csv.DictReader(open(plain.outputs["csv"]))
                if r["status"] == "linked"} - {-1}) < 17


def test_split_street_equals_merged_with_dihedrals_and_object_evidence(tmp_path):
    """The dense street cut into two tiles along its length: the dihedral links keep
    their building (the candidate's object, not its ground facet's) and the object
    evidence is the merged run's, byte for byte."""
    from pcassoc.tiling import associate_tiles

    street = REPO / "samples" / "street"
    paths, split = _split_street(tmp_path)
    options = AssociationOptions(decide="object")
    table = street / "ps_street.csv"
    merged = associate(paths, table, tmp_path / "merged", options)
    tiled = associate_tiles(paths, table, tmp_path / "tiled", options)
    rows = list(csv.DictReader(open(tiled.outputs["csv"])))
    dihedral = [r for r in rows if r["surface"] == "dihedral"]
    assert len(dihedral) > 30 and all(int(r["object_id"]) >= 0 for r in dihedral)
    assert {float(r["ps_y"]) >= split for r in dihedral} == {False, True}
    assert sum(r["competing_object_id"] != "" for r in rows) > 100
    assert _csv(tiled) == _csv(merged)


def test_estimated_surface_densities_are_the_scenes_in_a_tiled_run(tiles, ps_table,
                                                                  tmp_path, caplog):
    """With the estimated surface prior, a tiled run estimates the densities once over
    every tile (those without scatterers too) and links like the merged run: scatterers
    of the north-east tile only, the same bytes; estimated per tile, they would not be."""
    import logging

    from pcassoc.tiling import associate_tiles

    rows = list(csv.reader(open(ps_table)))
    ne = [r for r in rows[1:] if float(r[1]) >= SPLIT_X and float(r[2]) >= SPLIT_Y]
    table = tmp_path / "ne.csv"
    with open(table, "w", newline="") as handle:
        csv.writer(handle).writerows([rows[0], *ne])
    options = AssociationOptions(decide="object", curbs=True, surface_prior="estimated")
    with caplog.at_level(logging.INFO, logger="pcassoc"):
        merged = associate(tiles, table, tmp_path / "merged", options)
        tiled = associate_tiles(tiles, table, tmp_path / "tiled", options)
    densities = [line.split(": ", 1)[1] for line in caplog.messages
                 if line.startswith("surface densities relative to ground")]
    assert len(densities) == 2 and densities[0] == densities[1]
    assert "(4 tiles)" in caplog.text  # every tile counted its area
    for name in ("csv", "geojson"):
        assert tiled.outputs[name].read_bytes() == merged.outputs[name].read_bytes(), name


def test_the_tile_cache_is_data_and_matches_its_run(tiles, ps_table, merged, tmp_path,
                                                    monkeypatch, caplog):
    """Cached tiles are npz files read without pickle; a re-run with other options or by
    another pcassoc version computes the tiles again (and gives that run's links)."""
    import logging
    import zipfile

    import pcassoc.tile_cache as tile_cache
    import pcassoc.tiling as tiling

    out = tmp_path / "cached"
    tiling.associate_tiles(tiles, ps_table, out, AssociationOptions())
    files = sorted((out / tile_cache.CACHE_DIR).iterdir())
    assert files and all(f.suffix == ".npz" for f in files)
    for f in files:  # numpy arrays only: no member needs pickle to load
        with zipfile.ZipFile(f) as archive:
            assert all(name.endswith(".npy") for name in archive.namelist())
        with np.load(f, allow_pickle=False) as data:
            assert all(data[name].dtype != object for name in data.files)
    computed = []
    real = tiling.run_tile_job

    def counted(job, *args, **kwargs):
        computed.append(job.number)
        return real(job, *args, **kwargs)

    monkeypatch.setattr(tiling, "run_tile_job", counted)
    other = AssociationOptions(method="mahalanobis")
    again = tiling.associate_tiles(tiles, ps_table, out, other)
    assert len(computed) == len(files)  # another option: every tile again
    assert _csv(again) == _csv(associate(tiles, ps_table, tmp_path / "m2", other))
    assert len(list((out / tile_cache.CACHE_DIR).iterdir())) == len(files)  # replaced
    computed.clear()
    monkeypatch.setattr(tile_cache, "_pcassoc_version", lambda: "99.0")
    with caplog.at_level(logging.INFO, logger="pcassoc.tile_cache"):
        tiling.associate_tiles(tiles, ps_table, out, other)
    assert len(computed) == len(files)  # another version: again
    computed.clear()
    tiling.associate_tiles(tiles, ps_table, out, other)
    assert computed == []  # the same run: none
    # a file that claims this run's key but was made from other options is not trusted
    key_file = sorted((out / tile_cache.CACHE_DIR).iterdir())[0]
    forged = tmp_path / "forged"
    tiling.associate_tiles(tiles, ps_table, forged, AssociationOptions())
    source = sorted((forged / tile_cache.CACHE_DIR).iterdir())[0]
    key_file.write_bytes(source.read_bytes())
    computed.clear()
    with caplog.at_level(logging.INFO, logger="pcassoc.tile_cache"):
        tiling.associate_tiles(tiles, ps_table, out, other)
    assert computed == [int(key_file.name.split("-")[1])]
    assert "its options differ from this run's" in caplog.text


_COMBINATIONS = [
    pytest.param(visibility, voxel, decision, footprints,
                 id=f"vis{int(visibility)}-voxel{voxel}-{decision}-fp{int(footprints)}")
    for visibility in (False, True) for voxel in (0.0, 0.2)
    for decision in ("candidate", "object") for footprints in (False, True)]


@pytest.mark.slow
@pytest.mark.parametrize("visibility, voxel, decision, footprints", _COMBINATIONS)
def test_every_tiled_option_combination_gives_the_merged_bytes(visibility, voxel, decision,
                                                               footprints, tmp_path):
    """The dense street cut in two, linked tiled and merged with each combination of
    visibility, voxels, the object decision (with curbs and the estimated surface prior)
    and footprints: every output file the same bytes."""
    from pcassoc.tiling import associate_tiles
    from pcassoc.workflow import FootprintSource

    street = REPO / "samples" / "street"
    paths, _ = _split_street(tmp_path)
    extra = (dict(decide="object", curbs=True, surface_prior="estimated")
             if decision == "object" else {})
    options = AssociationOptions(
        visibility=visibility, voxel_m=voxel,
        footprints=FootprintSource(street / "footprints.geojson") if footprints else None,
        **extra)
    table = street / "ps_street.csv"
    merged = associate(paths, table, tmp_path / "merged", options)
    tiled = associate_tiles(paths, table, tmp_path / "tiled", options)
    names = {"csv", "geojson", "ply", "ellipsoids"}
    assert names <= set(merged.outputs) and names <= set(tiled.outputs)
    for name in sorted(names):
        assert tiled.outputs[name].read_bytes() == merged.outputs[name].read_bytes(), name


#: two generated LOD2 houses (CityJSON) on open ground of the Delft sample: one inside the
#: north-west tile, one across the cut between the two southern tiles
MODEL_ORIGINS = (np.array([84405.0, 447470.0, 0.45]), np.array([84475.0, 447400.0, 0.45]))


@pytest.fixture(scope="module")
def city_model(tmp_path_factory):
    import json

    from tests.facets.test_citymodel import HOUSE, HOUSE_FACES, city_json, house_geometry

    objects = {}
    for k in range(len(MODEL_ORIGINS)):
        faces = [(kind, [i + len(HOUSE) * k for i in indices]) for kind, indices in HOUSE_FACES]
        objects[f"house-{k + 1}"] = {"type": "Building",
                                     "geometry": [house_geometry("Solid", "2.2", faces)]}
    document = city_json("2.0", None, transform=False, objects=objects)
    document["vertices"] = np.concatenate([HOUSE + o for o in MODEL_ORIGINS]).tolist()
    path = tmp_path_factory.mktemp("model") / "houses.city.json"
    path.write_text(json.dumps(document))
    return path


@pytest.fixture(scope="module")
def scored_table(ps_table, tmp_path_factory):
    """The 2×2 scene's scatterers with their true object (the truth scene's facet they
    were drawn on) and six more on the model houses' gable walls (true object -1: not
    in the truth scene), all with a descending track's angles."""
    import json

    truth = json.loads((REPO / "samples" / "delft" / "truth.json").read_text())
    counts = [30 if f["surface"] == "ground" else 2 for f in truth["facets"]]
    objects = np.repeat([f["object_id"] for f in truth["facets"]], counts)
    rows = list(csv.reader(open(ps_table)))
    header, body = rows[0], rows[1:]
    assert len(body) == len(objects)
    cov = [float(v) for v in body[0][4:10]]
    for k, origin in enumerate(MODEL_ORIGINS):
        for j, offset in enumerate(([10.2, 3.0, 2.5], [10.1, 5.5, 4.0], [-0.2, 4.0, 3.0])):
            body.append([f"M{k}{j}", *(f"{v:.4f}" for v in origin + offset),
                         *(f"{v:.8g}" for v in cov)])
    objects = np.concatenate([objects, np.full(3 * len(MODEL_ORIGINS), -1)])
    path = tmp_path_factory.mktemp("scored") / "ps_scored.csv"
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow([*header, "true_object"])
        writer.writerows([*row, int(o)] for row, o in zip(body, objects))
    return path


def _truth_lines(report: str) -> list[str]:
    lines = report.splitlines()
    first = next(k for k, line in enumerate(lines) if line.startswith("against the planted"))
    return lines[first:]


_TILED_2X2 = [
    pytest.param(visibility, voxel, model, baselines,
                 id=f"vis{int(visibility)}-voxel{voxel}-model{int(model)}-base{int(baselines)}")
    for visibility in (False, True) for voxel in (0.0, 0.5)
    for model in (False, True) for baselines in (False, True)]


@pytest.mark.slow
@pytest.mark.parametrize("visibility, voxel, model, baselines", _TILED_2X2)
def test_every_option_combination_tiled_2x2_gives_the_merged_bytes(
        tiles, scored_table, city_model, visibility, voxel, model, baselines, tmp_path):
    """The sample cut 2×2, linked tiled and merged with each combination of visibility,
    voxels, a city model (one house inside a tile, one across a cut) and baselines
    scored against the truth: every output file the same bytes, and the same scores."""
    from pcassoc.run_options import CityModel, Truth
    from pcassoc.tiling import associate_tiles

    extra = {}
    if visibility:
        extra["look_angles_deg"] = (24.2, 196.2)
    if model:
        extra["citymodel"] = CityModel(city_model)
    if baselines:
        extra.update(compare=("mahalanobis", "euclidean"),
                     truth=Truth(REPO / "samples" / "delft" / "truth.json",
                                 object_column="true_object"))
    options = AssociationOptions(visibility=visibility, voxel_m=voxel, **extra)
    merged = associate(tiles, scored_table, tmp_path / "merged", options)
    tiled = associate_tiles(tiles, scored_table, tmp_path / "tiled", options)
    names = {"csv", "geojson", "ply", "ellipsoids"} | ({"model_objects"} if model else set())
    assert names <= set(merged.outputs) and names <= set(tiled.outputs)
    for name in sorted(names):
        assert tiled.outputs[name].read_bytes() == merged.outputs[name].read_bytes(), name
    rows = list(csv.DictReader(open(tiled.outputs["csv"])))
    if model:  # the houses' scatterers reached the model's two objects
        model_ids = {int(r["object_id"]) for r in csv.DictReader(
            open(tiled.outputs["model_objects"]))}
        reached = {int(r["object_id"]) for r in rows
                   if r["ps_id"].startswith("M") and r["status"] == "linked"}
        assert reached == model_ids and len(model_ids) == 2
    if baselines:
        truth = _truth_lines(tiled.report)
        assert truth == _truth_lines(merged.report)
        assert sum(method in line for line in truth
                   for method in ("mahalanobis", "euclidean")) == (4 if visibility else 2)


def test_two_tracks_tiled_give_the_merged_bytes(tiles, tmp_path):
    """The sample's ascending table and a copy of it seen from a descending track (other
    angles, dates six days later, the same ids): tiled and merged runs write the same
    links, objects and series, with their track columns."""
    from pcassoc.tiling import associate_tiles
    from pcassoc.workflow import PsTable

    source = REPO / "samples" / "asar_delft" / "ps_ascending.csv"
    with open(source, newline="") as handle:
        header, *rows = list(csv.reader(handle))
    shifted = [("d_" + str(np.datetime64(f"{h[2:6]}-{h[6:8]}-{h[8:10]}") + 6).replace("-", "")
                if h.startswith("d_") else h) for h in header]
    angles = {header.index("incidence_deg"): "24.2", header.index("heading_deg"): "196.2"}
    descending = tmp_path / "descending.csv"
    with open(descending, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(shifted)
        writer.writerows([[angles.get(k, v) for k, v in enumerate(row)] for row in rows])
    tables = [PsTable(source, track="ascending"), PsTable(descending, track="descending")]
    options = AssociationOptions()
    merged = associate(tiles, tables, tmp_path / "merged", options)
    tiled = associate_tiles(tiles, tables, tmp_path / "tiled", options)
    objects = list(csv.DictReader(open(merged.outputs["objects"])))
    assert {r["track"] for r in objects} == {"ascending", "descending"}
    assert any(r["n_tracks"] == "2" and r["up_velocity_m_per_yr"] for r in objects)
    # GeoParquet too, whose object probabilities keep every bit: their sums over a
    # gate's candidates, in another order in a tile, do not depend on the order
    for name in ("csv", "geojson", "parquet", "ply", "objects", "timeseries", "scatterers"):
        assert tiled.outputs[name].read_bytes() == merged.outputs[name].read_bytes(), name
