"""pcassoc position on a real ENVISAT header: radar table in, positions and covariances out."""

from __future__ import annotations

import csv
import subprocess
import sys

import numpy as np
import pytest

from conftest import shared_file
from pcassoc.geodesy.ecef import geodetic_to_ecef
from pcassoc.sar.products.envisat import read_envisat

ENVISAT = ("sar/envisat_pyrosar/ASA_IMS_1PNESA20040703_205338_000000182028_00172_12250_"
           "00001672562030318361237.N1")


def _run(*args):
    return subprocess.run([sys.executable, "-m", "pcassoc", *map(str, args)],
                          capture_output=True, text=True)


def test_position_tie_points_without_corrections_lands_on_them(tmp_path):
    path = shared_file(ENVISAT)
    product = read_envisat(path)
    g = product.geolocation_grid()
    inner = np.flatnonzero((g["line"] > 100) & (g["line"] < g["line"].max() - 100))[:20]
    table = tmp_path / "ps.csv"
    with open(table, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["id", "line", "pixel", "height_m", "sigma_r_m", "sigma_a_m", "sigma_c_m",
                         "note"])
        for n, i in enumerate(inner):
            writer.writerow([f"P{n}", g["line"][i], g["pixel"][i], g["height"][i], 0.15, 0.12,
                             1.8, "tie"])
    out = tmp_path / "out.csv"
    result = _run("position", "--product", path, "--ps", table, "--out", out, "--crs",
                  "EPSG:4978", "--no-lo-drift", "--no-bistatic", "--no-troposphere",
                  "--no-ionosphere", "--no-tide", "--no-calibration")
    assert result.returncode == 0, result.stderr
    rows = list(csv.DictReader(open(out)))
    assert [r["id"] for r in rows] == [f"P{n}" for n in range(len(inner))]
    xyz = np.array([[float(r[k]) for k in "xyz"] for r in rows])
    truth = geodetic_to_ecef(g["lon"][inner], g["lat"][inner], g["height"][inner])
    assert np.linalg.norm(xyz - truth, axis=1).max() < 0.5
    cov = np.array([[float(r[k]) for k in ("cxx", "cyy", "czz")] for r in rows])
    # total variance is the trace of diag(σ_r², σ_a², σ_c²), whatever the frame
    assert cov.sum(axis=1) == pytest.approx(0.15**2 + 0.12**2 + 1.8**2, rel=1e-6)
    assert rows[0]["note"] == "tie"


def test_position_with_all_corrections_in_rd_nap(tmp_path):
    path = shared_file(ENVISAT)
    table = tmp_path / "ps.csv"
    table.write_text("id,line,pixel,cross_range_m,sigma_r_m,sigma_a_m,sigma_c_m\n"
                     "A,15000.5,2500.25,12.0,0.15,0.12,1.8\n")
    out = tmp_path / "out.csv"
    # the Rome scene is far outside RD's area: the frame change still has to be refused or
    # done; use UTM 33N (ellipsoidal heights) for this scene
    result = _run("position", "--product", path, "--ps", table, "--out", out, "--crs",
                  "EPSG:32633", "--reference-height", "276.7")
    assert result.returncode == 0, result.stderr
    row = next(csv.DictReader(open(out)))
    assert float(row["range_calibration_m"]) == pytest.approx(2.84)
    assert -20 < float(row["azimuth_bistatic_m"]) < -17


@pytest.mark.parametrize("content, message", [
    ("id,line,pixel,sigma_r_m,sigma_a_m,sigma_c_m\nA,1,2,0.1,0.1,1\n", "cross_range_m or a height_m"),
    ("id,line,pixel,cross_range_m,sigma_r_m,sigma_a_m,sigma_c_m\nA,1,x,0,0.1,0.1,1\n",
     "row 2, column pixel"),
    ("id,line,pixel,cross_range_m,sigma_r_m,sigma_a_m\nA,1,2,0,0.1,0.1\n", "sigma_c_m"),
])
def test_bad_tables_are_one_line_errors(tmp_path, content, message):
    table = tmp_path / "ps.csv"
    table.write_text(content)
    result = _run("position", "--product", shared_file(ENVISAT), "--ps", table, "--out",
                  tmp_path / "o.csv")
    assert result.returncode == 1
    assert message in result.stderr and result.stderr.count("\n") == 1
    assert not (tmp_path / "o.csv").exists()


def test_cross_range_needs_a_reference_height(tmp_path):
    table = tmp_path / "ps.csv"
    table.write_text("id,line,pixel,cross_range_m,sigma_r_m,sigma_a_m,sigma_c_m\n"
                     "A,15000.5,2500.25,12.0,0.15,0.12,1.8\n")
    result = _run("position", "--product", shared_file(ENVISAT), "--ps", table, "--out",
                  tmp_path / "o.csv", "--crs", "EPSG:32633")
    assert result.returncode == 1 and "reference" in result.stderr
    assert result.stderr.count("\n") == 1


def test_burst_products_refuse_line_pixel(tmp_path):
    annotation = shared_file("sar/s1_sarsen/s1a-iw1-slc-vv-20220104t170558-20220104t170623-"
                             "041314-04e951-004.xml")
    table = tmp_path / "ps.csv"
    table.write_text("id,line,pixel,height_m,sigma_r_m,sigma_a_m,sigma_c_m\n"
                     "A,3000,10000,20.0,0.1,0.5,1.0\n")
    result = _run("position", "--product", annotation, "--ps", table, "--out",
                  tmp_path / "o.csv", "--crs", "EPSG:32633")
    assert result.returncode == 1 and "azimuth_time,slant_range_m" in result.stderr
