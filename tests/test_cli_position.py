"""pcassoc position on a real ENVISAT header: radar table in, positions and covariances out."""

from __future__ import annotations

import csv
import subprocess
import sys

import numpy as np
import pyproj
import pytest

from conftest import shared_file
from pcassoc.export.scatterers import GEOMETRY_COLUMNS, SCATTERER_COLUMNS
from pcassoc.geodesy.ecef import ecef_to_geodetic, geodetic_to_ecef
from pcassoc.geodesy.enu import enu_rotation
from pcassoc.sar.covariance import jacobian_from_angles, radar_covariance
from pcassoc.sar.products.envisat import read_envisat
from pcassoc.types import matrix_from_cov6

ENVISAT = ("sar/envisat_pyrosar/ASA_IMS_1PNESA20040703_205338_000000182028_00172_12250_"
           "00001672562030318361237.N1")


def _run(*args):
    return subprocess.run([sys.executable, "-m", "pcassoc", *map(str, args)],
                          capture_output=True, text=True)


def _covariances(rows):
    """(N, 3, 3) covariances of the written cxx … czz columns, m²."""
    return matrix_from_cov6(np.array([[float(r[k]) for k in SCATTERER_COLUMNS[4:]]
                                      for r in rows]))


def _enu_to_crs(xyz_crs, crs):
    """(N, 3, 3) ∂(x, y, z)/∂(e, n, u) of a 2-D projected CRS with ellipsoidal heights as
    z, by ±1 m steps along the local ENU axes (meridian convergence and scale included)."""
    to_geodetic = pyproj.Transformer.from_crs(crs, "EPSG:4326", always_xy=True)
    to_crs = pyproj.Transformer.from_crs("EPSG:4326", crs, always_xy=True)
    lon, lat = to_geodetic.transform(xyz_crs[:, 0], xyz_crs[:, 1])
    centre = geodetic_to_ecef(lon, lat, xyz_crs[:, 2])
    axes = enu_rotation(lon, lat)  # rows e, n, u in ECEF
    jacobian = np.empty((len(xyz_crs), 3, 3))
    for k in range(3):
        ends = []
        for sign in (1.0, -1.0):
            lon_k, lat_k, h_k = ecef_to_geodetic(centre + sign * axes[:, k, :])
            ends.append(np.column_stack([*to_crs.transform(lon_k, lat_k), h_k]))
        jacobian[:, :, k] = (ends[0] - ends[1]) / 2.0
    return jacobian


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
    header = list(rows[0])
    assert header[:13] == [*SCATTERER_COLUMNS, *GEOMETRY_COLUMNS]
    assert {r["look"] for r in rows} == {"right"}
    assert [r["id"] for r in rows] == [f"P{n}" for n in range(len(inner))]
    xyz = np.array([[float(r[k]) for k in "xyz"] for r in rows])
    truth = geodetic_to_ecef(g["lon"][inner], g["lat"][inner], g["height"][inner])
    assert np.linalg.norm(xyz - truth, axis=1).max() < 0.5
    cov = np.array([[float(r[k]) for k in ("cxx", "cyy", "czz")] for r in rows])
    # total variance is the trace of diag(σ_r², σ_a², σ_c²), whatever the frame
    assert cov.sum(axis=1) == pytest.approx(0.15**2 + 0.12**2 + 1.8**2, rel=1e-6)
    assert rows[0]["note"] == "tie"


def test_position_with_all_corrections_and_the_geometry_for_table_one(tmp_path):
    """All corrections on, UTM 33N (the Rome scene is far outside RD's area; ellipsoidal
    heights as z).  Then the link step's view: incidence_deg, heading_deg and look through
    Table I, applied to the input sigmas in local ENU and taken into the CRS's axes, give
    the written covariance.  The CRS's axes matter: the meridian convergence is −1.2° to
    −2.3° over this scene, and ignoring it makes a 3–5 % error.  The rest is not exact
    either: Table I takes the orbit velocity as horizontal, and here it has a vertical
    component τ ≈ 1.8e-3 at the target (tests/sar/test_covariance.py).  Measured relative
    Frobenius difference 0.85–1.13e-3, hence the 2e-3 bound; the rebuilt line of sight is
    1.7e-3 rad off."""
    path = shared_file(ENVISAT)
    table = tmp_path / "ps.csv"
    table.write_text("id,line,pixel,cross_range_m,sigma_r_m,sigma_a_m,sigma_c_m\n"
                     "A,15000.5,2500.25,12.0,0.15,0.12,1.8\n"
                     "B,3000,400,-30.0,0.15,0.12,1.8\n"
                     "C,24000,4800,60.0,0.12,0.12,1.8\n")
    out = tmp_path / "out.csv"
    result = _run("position", "--product", path, "--ps", table, "--out", out, "--crs",
                  "EPSG:32633", "--reference-height", "276.7")
    assert result.returncode == 0, result.stderr
    rows = list(csv.DictReader(open(out)))
    assert float(rows[0]["range_calibration_m"]) == pytest.approx(2.84)
    assert -20 < float(rows[0]["azimuth_bistatic_m"]) < -17
    written = _covariances(rows)
    xyz = np.array([[float(r[k]) for k in "xyz"] for r in rows])
    incidence = np.array([float(r["incidence_deg"]) for r in rows])
    heading = np.array([float(r["heading_deg"]) for r in rows])
    assert np.all((incidence > 15) & (incidence < 30)) and np.all((heading > 340) | (heading < 20))
    assert {r["look"] for r in rows} == {"right"}
    jac_enu = jacobian_from_angles(heading, incidence, rows[0]["look"])
    sigmas = [np.array([0.15, 0.15, 0.12]), np.full(3, 0.12), np.full(3, 1.8)]  # the input
    to_crs = _enu_to_crs(xyz, "EPSG:32633")
    rebuilt = to_crs @ radar_covariance(*sigmas, jac_enu) @ np.swapaxes(to_crs, 1, 2)
    relative = (np.linalg.norm(rebuilt - written, axis=(1, 2))
                / np.linalg.norm(written, axis=(1, 2)))
    assert relative.max() < 2e-3, relative
    unrotated = radar_covariance(*sigmas, jac_enu)  # ignoring the grid convergence
    assert (np.linalg.norm(unrotated - written, axis=(1, 2))
            / np.linalg.norm(written, axis=(1, 2))).min() > 10 * relative.max()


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


def test_burst_products_take_line_pixel_burst_by_burst(tmp_path):
    """Line 3000 of the IW1 SLC lies in its second burst (lines 1501–3001): its time is
    that burst's annotated start plus 1499 lines, not t0 + 3000 lines (0.33 s later).
    The lone IW1 annotation lacks the IW2 mid-swath time: the bistatic term is not
    applied, and stderr and the table say so.  (The FM-rate term, which moves the time by
    microseconds at a burst edge, is off: this is about the line timing.)"""
    from pcassoc.sar.products import read_sentinel1

    annotation = shared_file("sar/s1_sarsen/s1a-iw1-slc-vv-20220104t170558-20220104t170623-"
                             "041314-04e951-004.xml")
    table = tmp_path / "ps.csv"
    table.write_text("id,line,pixel,height_m,sigma_r_m,sigma_a_m,sigma_c_m\n"
                     "A,3000,10000,20.0,0.1,0.5,1.0\n")
    result = _run("position", "--product", annotation, "--ps", table, "--out",
                  tmp_path / "o.csv", "--crs", "EPSG:32633", "--no-tide", "--no-troposphere",
                  "--no-ionosphere", "--no-fm-rate-mismatch")
    assert result.returncode == 0, result.stderr
    assert "the bistatic correction is not applied" in result.stderr
    row = next(csv.DictReader(open(tmp_path / "o.csv")))
    product = read_sentinel1(annotation)
    start = product.metadata["bursts"]["azimuth_time"][1]
    expected = start + np.timedelta64(int(round(1499 * product.line_interval_s * 1e9)), "ns")
    got = np.datetime64(row["azimuth_time"], "ns")
    assert abs((got - expected) / np.timedelta64(1, "us")) < 1.0
    assert row["skipped_corrections"].startswith("bistatic: mid_swath_range_time_s")


def test_per_epoch_atmosphere_tables_replace_the_models_and_are_named(tmp_path):
    """The sample's 2003-11-19 epoch (before ASAR's SWST update: path delays in full):
    a TEC table with 30 TECU triples the default 10 TECU's ionospheric shift (the delay
    is linear in TEC), a zenith delay replaces the standard atmosphere, and the table
    says which model each delay came from."""
    from pathlib import Path

    sample = Path(__file__).resolve().parents[1] / "samples" / "asar_delft"
    product = sample / "products" / "asar_20031119.toml"
    common = ["--product", product, "--ps", sample / "ps_master_radar.csv", "--crs",
              "EPSG:32631", "--no-tide"]
    assert _run("position", *common, "--out", tmp_path / "plain.csv").returncode == 0
    tec = tmp_path / "tec.csv"
    tec.write_text("date,value\n2003-11-19,30.0\n2003-12-24,12.0\n")
    ztd = tmp_path / "ztd.csv"
    ztd.write_text("date,value\n20031119,2.41\n")
    result = _run("position", *common, "--out", tmp_path / "given.csv", "--tec-table", tec,
                  "--zenith-delays", ztd)
    assert result.returncode == 0, result.stderr
    plain = next(csv.DictReader(open(tmp_path / "plain.csv")))
    given = next(csv.DictReader(open(tmp_path / "given.csv")))
    assert plain["ionosphere_model"] == "10 TECU (default)"
    assert given["ionosphere_model"] == "30 TECU (epoch table)"
    assert given["troposphere_model"].startswith("measured zenith delay 2.4100 m")
    assert float(given["range_ionosphere_m"]) == pytest.approx(
        3 * float(plain["range_ionosphere_m"]), abs=2e-4)
    tec.write_text("date,value\n2003-11-19,lots\n")
    bad = _run("position", *common, "--out", tmp_path / "bad.csv", "--tec-table", tec)
    assert bad.returncode == 1 and f"{tec}: row 2" in bad.stderr
    assert bad.stderr.count("\n") == 1 and not (tmp_path / "bad.csv").exists()
