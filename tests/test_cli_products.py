"""``pcassoc link`` on PS products, as a user runs it: the real DePSI export and an
EGMS-format CSV against LiDAR generated around their scatterers, the deformation tables,
the vertical check, a temperature series, and the options that do not fit the product
refused in one line before anything is written.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cli_run import csv_rows, run_many, run_pcassoc
from conftest import assert_one_line_error, shared_file
from laz_files import write_laz
from pcassoc.sar.ps_products import read_ps_product
from tests.sar.test_ps_products import EPOCHS, _egms_rows, _write_egms

DEPSI = "insar/depsi_stmtools/example.csv"
#: the Amsterdam track's geometry, given by the user (the export has none)
LOOK = ("--look-incidence", "39", "--look-heading", "192")
RD_NAP = "EPSG:7415"
#: the EGMS scatterers' series: a trend plus half a millimetre per degree of this
#: temperature at the four epochs (non-linear in time, so the detrended series keep it)
TEMPERATURE_C = np.array([2.0, 5.0, 1.0, 4.0])
TREND_MM_PER_EPOCH, THERMAL_MM_PER_C = -0.8, 0.5
DEFORMATION_FILES = ("objects.csv", "timeseries.csv", "scatterers_deformation.csv")




def _write_lidar_around(path: Path, xy: np.ndarray, rng: np.random.Generator,
                        ground_m: float = 1.0, roof_m: float = 9.0) -> Path:
    """A LAZ tile in RD New + NAP: a 1 m ground grid at NAP ``ground_m`` (± 0.5 m) over
    the scatterers' extent (+30 m), and a flat-roofed 12 m × 12 m box of height ``roof_m``
    (a wall every metre on its south side) under every 10th scatterer."""
    lo, hi = xy.min(axis=0) - 30.0, xy.max(axis=0) + 30.0
    gx, gy = np.meshgrid(np.arange(lo[0], hi[0], 1.0), np.arange(lo[1], hi[1], 1.0))
    parts = [np.column_stack([gx.ravel(), gy.ravel(),
                              ground_m + rng.uniform(-0.5, 0.5, gx.size)])]
    classes = [np.full(gx.size, 2)]
    side = np.arange(-6.0, 6.0, 1.0)
    for cx, cy in xy[::10]:
        rx, ry = np.meshgrid(cx + side, cy + side)
        box = [np.column_stack([rx.ravel(), ry.ravel(), np.full(rx.size, roof_m)])]
        for z in np.arange(ground_m + 1.0, roof_m, 1.0):
            box.append(np.column_stack([cx + side, np.full_like(side, cy - 6.0),
                                        np.full_like(side, z)]))
        parts += box
        classes.append(np.full(sum(len(b) for b in box), 6))
    return write_laz(path, np.vstack(parts), np.concatenate(classes), RD_NAP)


# --------------------------------------------------------------------------- DePSI (real)


@pytest.fixture(scope="module")
def depsi(tmp_path_factory):
    """The real DePSI export and a LAZ generated around its scatterers' RD positions."""
    path = shared_file(DEPSI)
    folder = tmp_path_factory.mktemp("depsi")
    # where the scatterers are, to build the LiDAR under them (the library's own reader;
    # the run below reads the product again, as a user's would)
    ps = read_ps_product(path, target_crs=RD_NAP, incidence_deg=39.0, heading_deg=192.0)
    lidar = _write_lidar_around(folder / "amsterdam.laz", ps.xyz[:, :2],
                                np.random.default_rng(11))
    return path, lidar, folder


@pytest.fixture(scope="module")
def depsi_run(depsi):
    path, lidar, folder = depsi
    out = folder / "out"
    result = run_pcassoc("link", "--ps", path, *LOOK, "--lidar", lidar, "--out", out)
    assert result.returncode == 0, result.stderr
    return result, out


def test_depsi_links_with_modelled_sigmas(depsi_run):
    result, out = depsi_run
    assert "Traceback" not in result.stderr
    rows = csv_rows(out / "links.csv")
    assert len(rows) == 2500
    assert sum(r["status"] == "linked" for r in rows) > 0.9 * len(rows)
    # the covariances come from the precision model, and the table says so
    assert {"sigma_r_m", "sigma_a_m", "sigma_c_m", "sigma_source"} <= set(rows[0])
    assert {r["sigma_source"] for r in rows} <= {"modelled:coherence",
                                                 "modelled:coherence;scr_floor"}
    for row in rows[:50]:
        # the ENU variance of the modelled sigmas, the trace kept through RD's rotation
        sigmas = [float(row[f"sigma_{k}_m"]) for k in "rac"]
        trace = sum(float(row[f"ps_c{k}"]) for k in ("xx", "yy", "zz"))
        assert trace == pytest.approx(sum(s * s for s in sigmas), rel=1e-3)
    # ellipsoidal ≈ 48 m became NAP: the positions are near the generated ground
    assert 0.0 < np.median([float(r["ps_z"]) for r in rows]) < 10.0
    # the L<line>P<pixel> ids, in the export's order
    assert rows[0]["ps_id"].startswith("L") and "P" in rows[0]["ps_id"]


def test_depsi_report_names_the_vertical_check_and_every_output(depsi_run):
    result, out = depsi_run
    assert "vertical check: 2500 of 2500 scatterers compared" in result.stdout
    assert "deformation: 2500 series of 11 epochs" in result.stdout
    for name in ("links.csv", *DEFORMATION_FILES):
        assert f"wrote {out / name}" in result.stdout


def test_depsi_deformation_tables_agree_with_the_links(depsi_run):
    _, out = depsi_run
    links = csv_rows(out / "links.csv")
    per_ps = csv_rows(out / "scatterers_deformation.csv")
    assert [r["ps_id"] for r in per_ps] == [r["ps_id"] for r in links]
    for mine, link in zip(per_ps, links):
        assert (mine["status"], mine["object_id"]) == (link["status"], link["object_id"])
        assert int(mine["n_epochs"]) <= 11
    velocity = np.array([float(r["velocity_m_per_yr"]) for r in per_ps])
    assert np.isfinite(velocity).all() and np.abs(velocity).max() < 0.5  # metres a year
    objects = csv_rows(out / "objects.csv")
    everything = [r for r in objects if r["surface"] == "all"]
    # each linked scatterer is a member of one object's 'all' row (no building: -1)
    linked = [r for r in links if r["status"] == "linked"]
    assert sum(int(r["n_scatterers"]) for r in everything) == len(linked)
    for row in everything:
        members = [r for r in linked if r["object_id"] == row["object_id"]]
        assert int(row["n_scatterers"]) == len(members)
    series = csv_rows(out / "timeseries.csv")
    dates = sorted({r["date"] for r in series})
    assert len(dates) == 11 and dates[0] == "2016-03-27" and dates[-1] == "2016-07-15"


def test_depsi_heights_declared_nap_fail_naming_the_vertical_datum(depsi):
    path, lidar, folder = depsi
    out = folder / "out_as_nap"
    # the user's mistake: the ellipsoidal pnt_height declared as ETRS89 + NAP height
    result = run_pcassoc("-q", "link", "--ps", path, *LOOK, "--lidar", lidar, "--out", out,
                  "--ps-crs", "EPSG:4258+5709", "--no-facets")
    assert_one_line_error(result, "example.csv", "implausible scatterer heights",
                          "ellipsoidal heights read as NAP", "--ps-crs")
    assert not out.exists()


# --------------------------------------------------------------------------- EGMS


@pytest.fixture(scope="module")
def egms(tmp_path_factory):
    """An EGMS L2b CSV (40 PS in Amsterdam, four epochs whose series follow
    TEMPERATURE_C), the temperature CSV and a LAZ generated around the PS."""
    folder = tmp_path_factory.mktemp("egms")
    rows, rd = _egms_rows(np.random.default_rng(5))
    series_mm = TREND_MM_PER_EPOCH * np.arange(len(EPOCHS)) + THERMAL_MM_PER_C * TEMPERATURE_C
    for row in rows:
        row.update({day: f"{value:.2f}" for day, value in zip(EPOCHS, series_mm)})
    product = _write_egms(folder / "EGMS_L2b_088_0297_IW2_VV_2019_2023_1.csv", rows)
    temperature = folder / "temperature.csv"
    temperature.write_text("date,value\n" + "".join(
        f"{day},{value}\n" for day, value in zip(EPOCHS, TEMPERATURE_C)))
    lidar = _write_lidar_around(folder / "amsterdam.laz", rd[:, :2], np.random.default_rng(2),
                                roof_m=10.0)
    return product, temperature, lidar, folder


def _detrended_correlation(days: np.ndarray, values: np.ndarray, driver: np.ndarray) -> float:
    """Pearson r of the residuals of a least-squares line through (days, values) with
    ``driver`` (the definition in docs/method.md, computed here independently)."""
    design = np.column_stack([np.ones_like(days), days])
    residual = values - design @ np.linalg.lstsq(design, values, rcond=None)[0]
    return float(np.corrcoef(residual, driver)[0, 1])


def test_egms_with_a_temperature_gives_its_correlation(egms):
    product, temperature, lidar, folder = egms
    out = folder / "out"
    result = run_pcassoc("link", "--ps", product, "--lidar", lidar, "--out", out,
                  "--temperature", temperature)
    assert result.returncode == 0, result.stderr
    assert "vertical check: 40 of 40 scatterers compared" in result.stdout
    links = csv_rows(out / "links.csv")
    assert len(links) == 40 and sum(r["status"] == "linked" for r in links) >= 36
    assert set(r["sigma_source"] for r in links) == {"modelled:amplitude_dispersion"}
    days = np.array([0.0, 6.0, 12.0, 18.0])  # 3, 9, 15, 21 January 2019
    series_mm = TREND_MM_PER_EPOCH * np.arange(4) + THERMAL_MM_PER_C * TEMPERATURE_C
    expected = _detrended_correlation(days, series_mm, TEMPERATURE_C)
    assert expected > 0.5
    objects = csv_rows(out / "objects.csv")
    assert objects, "no object rows"
    for row in objects:
        # every member has the same series, so every object's mean series does too
        assert float(row["temperature_correlation"]) == pytest.approx(expected, abs=2e-3)
        assert row["temperature_n_epochs"] == "4"
    per_ps = csv_rows(out / "scatterers_deformation.csv")
    assert all(float(r["temperature_correlation"]) == pytest.approx(expected, abs=2e-3)
               for r in per_ps)
    # the temperature is carried into the long table beside each epoch
    first = [r for r in csv_rows(out / "timeseries.csv") if r["ps_id"] == ""][:4]
    assert [float(r["temperature"]) for r in first] == TEMPERATURE_C.tolist()


def _pcassoc_table(folder: Path) -> Path:
    """A pcassoc table (no displacement series) near the generated EGMS scene."""
    path = folder / "table.csv"
    path.write_text("id,x,y,z,sigma_r,sigma_a,sigma_c,incidence_deg,heading_deg\n"
                    "PS1,121100,487100,5,0.15,0.12,1.8,24.2,196.2\n")
    return path


# each case: (folder of the egms fixture) -> (options, words the error line must name)
def _temperature_without_series(folder):
    return (["--ps", _pcassoc_table(folder), "--temperature", folder / "temperature.csv"],
            ["table.csv", "temperature", "no displacement series"])


def _temperature_outside_the_epochs(folder):
    old = folder / "old_temperature.csv"
    old.write_text("date,value\n2018-01-01,1.0\n2018-02-01,2.0\n")
    return (["--temperature", old], ["old_temperature.csv", "cover none of the displacement"])


def _temperature_missing(folder):
    return (["--temperature", folder / "no_such.csv"], ["no_such.csv", "no such temperature"])


def _look_angle_with_egms(folder):
    # EGMS gives its own line of sight per scatterer
    return (["--look-incidence", "30", "--look-heading", "190"],
            ["EGMS_L2b", "its own line of sight", "EGMS los_*", "--look-incidence"])


def _depsi_format_on_a_pcassoc_table(folder):
    return (["--ps", _pcassoc_table(folder), "--ps-format", "depsi", "--look-incidence", "39",
             "--look-heading", "192"], ["table.csv", "missing column", "DePSI"])


def _look_side_with_egms(folder):
    return (["--look-side", "left"], ["EGMS_L2b", "--look-side", "do not apply", "egms"])


def _lod_without_citymodel(folder):
    return (["--lod", "2.2"], ["--lod", "--citymodel"])


def _egms_height_on_a_pcassoc_table(folder):
    return (["--ps", _pcassoc_table(folder), "--egms-height", "height"],
            ["table.csv", "--egms-height", "pcassoc table"])


BAD = {
    "temperature_without_series": _temperature_without_series,
    "temperature_outside_the_epochs": _temperature_outside_the_epochs,
    "temperature_missing": _temperature_missing,
    "look_incidence_with_egms": _look_angle_with_egms,
    "depsi_format_on_a_pcassoc_table": _depsi_format_on_a_pcassoc_table,
    "look_side_with_egms": _look_side_with_egms,
    "lod_without_citymodel": _lod_without_citymodel,
    "egms_height_on_a_pcassoc_table": _egms_height_on_a_pcassoc_table,
}


@pytest.fixture(scope="module")
def bad_runs(egms):
    """Every case of BAD, a few processes at a time: {case: (result, words, out)}."""
    product, _, lidar, folder = egms
    jobs = {}
    for name, make in BAD.items():
        options, words = make(folder)
        out = folder / f"out_{name}"
        # a case with its own --ps reads that table alone (several --ps are tracks)
        ps = [] if "--ps" in options else ["--ps", product]
        jobs[name] = (["-q", "link", *ps, "--lidar", lidar, "--out", out, *options], words,
                      out)
    results = run_many({name: args for name, (args, _, _) in jobs.items()})
    return {name: (results[name], words, out) for name, (_, words, out) in jobs.items()}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_product_options_are_one_line_and_write_nothing(bad_runs, case):
    result, words, out = bad_runs[case]
    assert_one_line_error(result, *words)
    assert not out.exists()



def test_unknown_look_side_is_a_usage_error(egms):
    product, _, lidar, folder = egms
    out = folder / "out_look_side"
    result = run_pcassoc("link", "--ps", product, "--lidar", lidar, "--out", out,
                         "--look-side", "up")
    assert result.returncode == 2, (result.stdout, result.stderr)
    assert "Traceback" not in result.stderr
    assert "--look-side" in result.stderr and "'up'" in result.stderr
    assert not out.exists()


# --------------------------------------------------------------------------- mapped


def test_a_mapped_table_links_with_its_series(egms, tmp_path):
    """The EGMS scene as somebody's own CSV: other column names, the series in mm under
    D<date>; read through --ps-format mapped and --ps-column / --ps-series."""
    _, _, lidar, _ = egms
    rows, _ = _egms_rows(np.random.default_rng(5))
    table = tmp_path / "own.csv"
    with open(table, "w") as handle:
        handle.write("PS_ID,LAT,LON,H_ELL,DA,INC,LE,LN,LU," + ",".join(f"D{d}" for d in EPOCHS)
                     + "\n")
        for row in rows:
            handle.write(",".join([row["pid"], row["latitude"], row["longitude"],
                                   row["height_wgs84"], row["amplitude_dispersion"],
                                   row["incidence_angle"], row["los_east"], row["los_north"],
                                   row["los_up"], *(row[d] for d in EPOCHS)]) + "\n")
    out = tmp_path / "out"
    mapping = ["id=PS_ID", "lat=LAT", "lon=LON", "h=H_ELL", "amplitude_dispersion=DA",
               "incidence_deg=INC", "los_east=LE", "los_north=LN", "los_up=LU"]
    result = run_pcassoc("link", "--ps", table, "--lidar", lidar, "--out", out,
                         "--ps-format", "mapped",
                         *(a for m in mapping for a in ("--ps-column", m)),
                         "--ps-series", r"D(\d{8})", "--ps-series-unit", "mm",
                         "--sensor", "sentinel-1")
    assert result.returncode == 0, result.stderr
    links = csv_rows(out / "links.csv")
    assert [r["ps_id"] for r in links] == [r["pid"] for r in rows]
    assert sum(r["status"] == "linked" for r in links) >= 36
    assert set(r["sigma_source"] for r in links) == {"modelled:amplitude_dispersion"}
    series = csv_rows(out / "timeseries.csv")
    assert {r["date"] for r in series} == {f"{d[:4]}-{d[4:6]}-{d[6:]}" for d in EPOCHS}
    # a malformed KEY=COLUMN is one line
    bad = run_pcassoc("link", "--ps", table, "--lidar", lidar, "--out", tmp_path / "bad",
                      "--ps-format", "mapped", "--ps-column", "PS_ID")
    assert_one_line_error(bad, "--ps-column", "KEY=COLUMN")
    assert not (tmp_path / "bad").exists()
