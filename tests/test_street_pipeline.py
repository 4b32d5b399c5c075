"""The dense-street demo: building or street, against the practitioners' 2-D rule."""

from __future__ import annotations

import csv

import pytest

from conftest import REPO


def _run_street(tmp_path_factory, name: str):
    """pipelines/<name>.toml, run once into a temporary folder: (result, output folder)."""
    from pcassoc.pipeline import run_pipeline

    tmp_path = tmp_path_factory.mktemp(name)
    base = REPO / "pipelines"
    text = (base / f"{name}.toml").read_text()
    text = text.replace('"../', f'"{base}/../').replace(
        f'dir = "{base}/../out/{name}"', f'dir = "{tmp_path / "out"}"')
    path = tmp_path / "street.toml"
    path.write_text(text)
    return run_pipeline(path), tmp_path / "out"


@pytest.fixture(scope="module")
def street_run(tmp_path_factory):
    """pipelines/street_sample.toml, run once."""
    return _run_street(tmp_path_factory, "street_sample")


@pytest.fixture(scope="module")
def street_footprints_run(tmp_path_factory):
    """pipelines/street_footprints.toml (the same street, with the houses' footprints)."""
    return _run_street(tmp_path_factory, "street_footprints")


def kind_table(report: str) -> dict[str, dict[str, float]]:
    """{method or rule: {kind: share %, 'all': …, 'b/s': …}} parsed from the report."""
    lines = report.splitlines()
    start = next(k for k, line in enumerate(lines) if line.startswith("right object per kind"))
    header = lines[start + 1].split()
    table = {}
    for line in lines[start + 2:]:
        if not line.startswith("  ") or line.strip().startswith("(scatterers)"):
            break
        name, *values = line.split()
        table[name] = dict(zip(header, map(float, values)))
    return table


def test_pcassoc_beats_the_2d_footprint_rule_on_the_dense_street(street_run):
    """The planted truth comes from the generator (its own radar visibility model), the
    2-D rule is scored on the same scatterers.  Dihedrals go to their building, curbs to
    the street, and building-or-street pcassoc is at least 8 points ahead of the best
    buffer (measured 2026-12-18 with the estimated surface densities and the curbs:
    95.4 % against 86.1 %, all objects 94.7 % against 85.6 %, dihedrals 98.3 %, curbs
    86.0 %; the generator's seeds 11–13, not this sample, 6.6–9.3 points ahead,
    dihedrals 92–97 %, curbs 82–94 %)."""
    result, _ = street_run
    table = kind_table(result.report)
    rules = [name for name in table if name.startswith("footprint-")]
    assert rules == ["footprint-1m", "footprint-2m", "footprint-3m"]
    ours = table["bhattacharyya"]
    best_rule = max(table[name]["all"] for name in rules)
    assert ours["all"] >= best_rule + 8.0
    assert ours["dihedral"] >= 90.0
    assert ours["curb"] >= 80.0
    assert ours["b/s"] >= max(table[name]["b/s"] for name in rules) + 8.0


def test_links_carry_the_object_evidence(street_run):
    result, _ = street_run
    rows = list(csv.DictReader(open(result.outputs["csv"])))
    linked = [r for r in rows if r["status"] == "linked"]
    assert {r["surface"] for r in linked} >= {"dihedral", "facade", "roof", "ground"}
    for r in linked:
        p = float(r["object_probability"])
        assert 0.0 < p <= 1.0 + 1e-9
        if r["competing_object_id"]:
            q = float(r["competing_object_probability"])
            # decided by object: the linked object is the most probable one
            assert q <= p + 1e-9
            assert r["object_ambiguous"] == ("1" if 2.0 * q >= p else "0")
            assert int(r["competing_object_id"]) != int(r["object_id"])
        else:
            assert r["object_ambiguous"] == "0" and abs(p - 1.0) < 1e-6
    # a dihedral is its building's
    assert all(int(r["object_id"]) >= 0 for r in linked if r["surface"] == "dihedral")
    assert sum(r["object_ambiguous"] == "1" for r in linked) > 10


def test_a_truth_footprint_that_is_no_polygon_is_refused(tmp_path):
    import json

    from conftest import one_line
    from pcassoc.errors import InputError
    from pcassoc.evaluation import load_truth_scene

    scene = json.loads((REPO / "samples" / "street" / "truth.json").read_text())
    scene["footprints"][3]["polygon"] = scene["footprints"][3]["polygon"][:2]
    path = tmp_path / "truth.json"
    path.write_text(json.dumps(scene))
    with pytest.raises(InputError) as error:
        load_truth_scene(path)
    assert one_line(error) == (f"{path}: footprint 3 (object 3): expected a polygon of at "
                               "least three finite (x, y) points")


def _within(links_csv, distance_m: float = 1.0) -> dict[str, float]:
    """Share (%) of links within ``distance_m`` of their true phase centre (the
    generator's), per kind and 'all'."""
    import numpy as np

    rows = list(csv.DictReader(open(links_csv)))
    near = np.array([r["status"] == "linked" and sum(
        (float(r[a]) - float(r[f"true_{a}"])) ** 2 for a in "xyz") <= distance_m ** 2
        for r in rows])
    kinds = np.array([r["truth_kind"] for r in rows])
    out = {k: 100.0 * near[kinds == k].mean() for k in set(kinds.tolist())}
    out["all"] = 100.0 * near.mean()
    return out


def test_footprints_put_each_house_on_its_own_and_its_walls_at_their_feet(
        street_run, street_footprints_run):
    """Given the footprints the 2-D rule uses, each house is an object with walls on its
    footprint (measured 2026-12-18: 95.0 % right object against 85.6 % for the best
    buffer, 94.7 % without footprints, building or street 95.9 %, dihedrals 95 %, curbs
    88 %; links within 1 m of the true phase centre 78.3 % against 76.3 %, facades 89 %
    against 85 %; within 0.5 m 50.0 % against 40.6 %, facades 59 % against 19 %, dihedrals
    83 % against 63 %; over 21 generated streets, benchmarks/street_seeds.py, +1.7 ± 0.4
    and +9.6 ± 0.5 points)."""
    result, out = street_footprints_run
    rows = list(csv.DictReader(open(out / "footprints.csv")))
    assert len(rows) == 17 and {r["status"] for r in rows} == {"walls"}
    assert "17 read, 17 with LiDAR building points" in result.report
    with_fp, without = kind_table(result.report), kind_table(street_run[0].report)
    rules = [name for name in with_fp if name.startswith("footprint-")]
    best_rule = max(with_fp[name]["all"] for name in rules)
    assert with_fp["bhattacharyya"]["all"] >= without["bhattacharyya"]["all"]
    assert with_fp["bhattacharyya"]["all"] >= best_rule + 8.0
    assert with_fp["bhattacharyya"]["b/s"] >= max(with_fp[n]["b/s"] for n in rules) + 8.0
    assert with_fp["bhattacharyya"]["dihedral"] >= 90.0
    assert with_fp["bhattacharyya"]["curb"] >= 85.0
    near_fp, near = _within(out / "links.csv"), _within(street_run[1] / "links.csv")
    assert near_fp["all"] > near["all"] + 1.5
    assert near_fp["facade"] > near["facade"] + 3.0 and near_fp["facade"] >= 88.0
    # the walls' 0.4 m shows within 0.5 m: facades and dihedrals where they stand
    near_fp, near = (_within(out / "links.csv", 0.5),
                     _within(street_run[1] / "links.csv", 0.5))
    assert near_fp["all"] > near["all"] + 6.0
    assert near_fp["facade"] > near["facade"] + 25.0
    assert near_fp["dihedral"] > near["dihedral"] + 10.0
    # links name one of the 17 houses (or the street)
    linked = [r for r in csv.DictReader(open(out / "links.csv")) if r["status"] == "linked"]
    assert {int(r["object_id"]) for r in linked} <= set(range(17)) | {-1}
    assert len({int(r["object_id"]) for r in linked} - {-1}) == 17

