"""The dense-street demo: building or street, against the practitioners' 2-D rule."""

from __future__ import annotations

import csv

import pytest

from conftest import REPO


@pytest.fixture(scope="module")
def street_run(tmp_path_factory):
    """pipelines/street_sample.toml, run once: (result, output folder)."""
    from pcassoc.pipeline import run_pipeline

    tmp_path = tmp_path_factory.mktemp("street")
    base = REPO / "pipelines"
    text = (base / "street_sample.toml").read_text()
    text = text.replace('"../', f'"{base}/../').replace(
        f'dir = "{base}/../out/street_sample"', f'dir = "{tmp_path / "out"}"')
    path = tmp_path / "street.toml"
    path.write_text(text)
    return run_pipeline(path), tmp_path / "out"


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
    the street, and overall pcassoc is ahead of the best buffer (measured 2026-12-17:
    92.7 % against 85.6 %, dihedrals 91.7 %, curbs 82.0 %; with other seeds of the
    generator 4.5–7 points ahead, dihedrals 88–95 %, curbs 76–82 %)."""
    result, _ = street_run
    table = kind_table(result.report)
    rules = [name for name in table if name.startswith("footprint-")]
    assert rules == ["footprint-1m", "footprint-2m", "footprint-3m"]
    ours = table["bhattacharyya"]
    best_rule = max(table[name]["all"] for name in rules)
    assert ours["all"] >= best_rule + 5.0
    assert ours["dihedral"] >= 90.0
    assert ours["curb"] >= 80.0
    assert ours["b/s"] >= max(table[name]["b/s"] for name in rules) + 5.0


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
