"""The known-motion table (pcassoc.motion_truth): bad tables refused in one line naming
the file, row and column; the comparison against values written here."""

from __future__ import annotations

import numpy as np
import pytest

from pcassoc.errors import InputError
from pcassoc.motion_truth import motion_truth_report, read_motion_truth


@pytest.mark.parametrize("text, message", [
    ("object_id,east_m_per_yr\n1,0.001\n", "missing column\\(s\\) up_m_per_yr"),
    ("object_id,east_m_per_yr,up_m_per_yr\nA,0.001,0.002\n",
     "row 2, column object_id: expected an integer id, got 'A'"),
    ("object_id,east_m_per_yr,up_m_per_yr\n1,0.001,nan\n", "row 2, column up_m_per_yr"),
    ("object_id,east_m_per_yr,up_m_per_yr\n1,0.001,0.0\n1,0.0,0.0\n",
     "row 3: object 1 appears twice"),
])
def test_bad_tables_are_one_line_errors(tmp_path, text, message):
    path = tmp_path / "motion.csv"
    path.write_text(text)
    with pytest.raises(InputError, match=message) as caught:
        read_motion_truth(path)
    assert str(path) in str(caught.value) and "\n" not in str(caught.value)


def test_a_table_reads_with_its_extra_columns(tmp_path):
    path = tmp_path / "motion.csv"
    path.write_text("object_id,kind,east_m_per_yr,north_m_per_yr,up_m_per_yr\n"
                    "-1,ground,0.0,0.0,-0.0022\n3,house,0.0012,0.0,-0.0017\n")
    assert read_motion_truth(path) == {-1: (0.0, -0.0022), 3: (0.0012, -0.0017)}


def test_the_report_matches_each_object_to_its_true_object_and_gives_z(tmp_path):
    from tests.deformation.test_object_motion import PLANTED, _motion

    result = _motion(tmp_path, {"asc": ("2019-01-03", 12), "dsc": ("2019-01-08", 12)},
                     np.random.default_rng(5))
    # the scatterers' true objects: the buildings of the test scene, numbered 10, 11, 12
    true = np.asarray(result.links.object_id) + 10
    known = {10 + b: (e, u) for b, (e, _, u) in PLANTED.items()}
    text = motion_truth_report(result, true, known)
    lines = text.splitlines()
    assert lines[-1] == "  within 3 standard errors: up 3 of 3, east 3 of 3"
    for b, (east, _, up) in PLANTED.items():
        row = next(line for line in lines if line.startswith(f"    object {b} "))
        assert row.split()[2] == str(10 + b)
        assert f"({1e3 * up:+5.2f})" in row and f"({1e3 * east:+5.2f})" in row
    # a known motion that is wrong by 10 standard errors shows as such
    g = result.object_rows()[0]
    off = {**known, 10: (known[10][0], known[10][1] + 10 * result.motion.up_se_m_per_yr[g])}
    assert "up 2 of 3" in motion_truth_report(result, true, off)
