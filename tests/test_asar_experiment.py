"""The simulated ENVISAT ASAR experiment (samples/make_asar_experiment.py).

The decisive test is the self-consistency of the forward model with ``radar_to_ecef``:
the simulated CR peaks, positioned with every correction but calibration (on the CR's
ITRF height, with the stack's mean tide), differ from the radar-coded tide-free ITRF
position by exactly (−a_cal / v_ground, −r_cal) plus the simulated delay deviation in
range (achieved: < 0.5 mm in azimuth, < 0.01 mm in range).
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import make_asar_experiment as mae
from pcassoc.geodesy.ecef import ecef_to_geodetic
from pcassoc.io.corner_reflectors import read_cr_peaks, read_reflectors
from pcassoc.io.radar_ps import read_radar_ps
from pcassoc.sar.calibration import CORRECTION_CHAIN, estimate_calibration, surveyed_to_orbit_frame
from pcassoc.sar.covariance import look_angles
from pcassoc.sar.geocoding import geo2rdr
from pcassoc.sar.positioning import Corrections, radar_to_ecef
from pcassoc.sar.products.toml_product import read_toml_product

TOLERANCE_M = 0.03


@pytest.fixture(scope="module")
def exp() -> mae.Experiment:
    return mae.simulate_experiment()


@pytest.fixture(scope="module")
def clean() -> mae.Experiment:
    """No peak noise and no delay deviation: radar_to_ecef must close exactly."""
    return mae.simulate_experiment(peak_noise_px=0.0, zenith_delay_sigma_m=0.0)


def _stack(exp: mae.Experiment) -> Corrections:
    """All corrections, the mean tide over the experiment's 44 epochs (as calibration)."""
    return Corrections(tide_mean_epochs=tuple(p.first_line_time for p in exp.sar_products))


def _reflectors(exp: mae.Experiment) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray]:
    ids = list(exp.reflectors)
    lon, lat, h = (np.array([exp.reflectors[c][k] for c in ids]) for k in range(3))
    return ids, lon, lat, h


def _epoch_peaks(exp: mae.Experiment, date: str, ids: list[str], noise_free: bool = True
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    truth = {(t["epoch"], t["cr_id"]): t for t in exp.truth["cr_peaks"]}
    rows = {r["cr_id"]: r for r in exp.cr_peaks if r["epoch"] == date}
    t = [truth[(date, c)] for c in ids]
    line = np.array([rows[c]["line"] - (k["line_noise_px"] if noise_free else 0.0)
                     for c, k in zip(ids, t)])
    pixel = np.array([rows[c]["pixel"] - (k["pixel_noise_px"] if noise_free else 0.0)
                      for c, k in zip(ids, t)])
    deviation = np.array([k["slant_delay_deviation_m"] for k in t])
    return line, pixel, deviation


def test_deterministic(exp):
    again = mae.simulate_experiment()
    assert mae.experiment_files(again) == mae.experiment_files(exp)
    other = mae.simulate_experiment(seed=1)
    assert mae.experiment_files(other)["cr_peaks.csv"] != mae.experiment_files(exp)["cr_peaks.csv"]


def test_epochs_and_files(exp, tmp_path):
    dates = np.array(exp.epochs, dtype="datetime64[D]")
    assert len(dates) == 44
    assert np.all(np.diff(dates).astype(int) % 35 == 0)
    assert str(dates[0])[:7] == "2003-11" and str(dates[-1])[:7] == "2008-06"
    assert exp.truth["master_epoch"] == "2007-02-21" and "2007-02-21" in exp.epochs
    modes = [e["correction_mode"] for e in exp.truth["epochs"]]
    assert modes[0] == "full" and modes.count("full") == 1  # only 2003-11-19 < 2003-12-12
    paths = mae.write_experiment(exp, tmp_path)
    assert sum(p.stat().st_size for p in paths.values()) < 1e6
    assert len(list((tmp_path / "products").glob("asar_*.toml"))) == 44
    product = read_toml_product(tmp_path / exp.truth["master_product"])
    assert product.sensor == "ENVISAT-ASAR" and product.look_side == "right"
    assert product.line_interval_s == mae.LINE_INTERVAL_S
    assert len(product.orbit.time_s) == 33 and np.allclose(np.diff(product.orbit.time_s), 5.0)
    assert read_reflectors(tmp_path / "corner_reflectors.csv") == exp.reflectors
    peaks = read_cr_peaks(tmp_path / "cr_peaks.csv")
    assert len(peaks) == 44 * 5 and all(p.exists() for p, _, _, _ in peaks)
    ps = read_radar_ps(tmp_path / "ps_master_radar.csv")
    assert len(ps.ids) == 6 and ps.cross_range_m is not None
    assert set(ps.extra) >= {"truth_facet", "scr_db"}
    scr = np.array(ps.extra["scr_db"], dtype=float)
    assert np.all((scr >= 13.0) & (scr <= 19.0))


def test_geometry(exp):
    ids, lon, lat, h = _reflectors(exp)
    assert abs(exp.truth["geometry"]["inclination_deg"] - 98.5) < 2.5
    for info, product in zip(exp.truth["epochs"], exp.sar_products):
        itrf = mae.surveyed_to_itrf(product, lon, lat, h)
        t, r = geo2rdr(product.orbit, itrf)
        heading, incidence = look_angles(product.orbit, t, itrf)
        assert np.all(np.abs(incidence - 24.2) < 0.3), (info["date"], incidence)
        assert np.all(np.abs(heading - 196.2) < 0.3), (info["date"], heading)
        position, velocity = product.orbit.interpolate(t)
        assert np.all(velocity[:, 2] < 0)  # descending
        right = np.einsum("ij,ij->i", np.cross(velocity, position), itrf - position)
        assert np.all(right > 0)  # right-looking
        assert abs(info["perpendicular_baseline_m"]) <= 610.0
        line = product.time_to_line(product.orbit.datetimes(t))
        pixel = product.range_to_pixel(r)
        assert np.all(np.abs(line - 15000) < 400) and np.all(np.abs(pixel - 2500) < 100)
        assert abs(product.heading_deg - 196.2) < 0.3


def test_radar_coordinates_close_without_calibration(exp):
    """(t, r) with calibration off = geo2rdr(tide-free ITRF) − (a_cal / v, r_cal) + delay."""
    ids, lon, lat, h = _reflectors(exp)
    a_cal, r_cal = exp.truth["a_cal_m"], exp.truth["r_cal_m"]
    worst_a = worst_r = 0.0
    off = dataclasses.replace(_stack(exp), calibration=False)
    for date, product in zip(exp.epochs, exp.sar_products):
        line, pixel, deviation = _epoch_peaks(exp, date, ids)
        itrf, h_itrf = mae.surveyed_heights_itrf(product, lon, lat, h)
        t_true, r_true = geo2rdr(product.orbit, itrf)
        speed = mae._ground_speed(product, t_true, itrf)
        got = radar_to_ecef(product, line, pixel, np.zeros(len(ids)), h_itrf, off)
        residual_a = (got.azimuth_time_s - t_true) * speed + a_cal
        residual_r = got.slant_range_m - r_true + r_cal - deviation
        worst_a = max(worst_a, np.abs(residual_a).max())
        worst_r = max(worst_r, np.abs(residual_r).max())
    assert worst_a < TOLERANCE_M and worst_r < TOLERANCE_M
    assert worst_a < 1e-3 and worst_r < 1e-4  # what is achieved: sub-millimetre


def test_all_corrections_recover_tide_free_itrf(clean):
    """No noise, no deviation: radar_to_ecef recovers the tide-free ITRF position.

    The reference height must be the CR's height in the orbit's frame (ITRF at the epoch,
    ``surveyed_to_orbit_frame``): the surveyed ETRF2000 height differs by ≈ 7 mm, which
    moves the point ≈ 1.7 cm along its range circle.  Without the stack's epochs the mean
    tide comes from a synthetic same-pass stack, 1-4 mm off the 44-epoch mean here: on a
    fixed height that moves the point up to ≈ 1 cm (1 / sin θ times the range error)."""
    ids, lon, lat, h = _reflectors(clean)
    worst = worst_etrf = worst_same_pass = 0.0
    for date, product in zip(clean.epochs, clean.sar_products):
        line, pixel, deviation = _epoch_peaks(clean, date, ids)
        assert np.all(deviation == 0.0)
        itrf, h_itrf = surveyed_to_orbit_frame(lon, lat, h, product.first_line_time)
        got = radar_to_ecef(product, line, pixel, np.zeros(len(ids)), h_itrf, _stack(clean))
        worst = max(worst, np.linalg.norm(got.xyz_ecef - itrf, axis=1).max())
        etrf = radar_to_ecef(product, line, pixel, np.zeros(len(ids)), h, _stack(clean))
        worst_etrf = max(worst_etrf, np.linalg.norm(etrf.xyz_ecef - itrf, axis=1).max())
        same_pass = radar_to_ecef(product, line, pixel, np.zeros(len(ids)), h_itrf)
        worst_same_pass = max(worst_same_pass,
                              np.linalg.norm(same_pass.xyz_ecef - itrf, axis=1).max())
    assert worst < 2e-3
    assert 0.01 < worst_etrf < 0.03
    assert worst_same_pass < 0.015


def test_noise_shows_as_scatter(exp):
    """With the measured (noisy) peaks the offsets scatter as the simulated noise says."""
    ids, lon, lat, h = _reflectors(exp)
    da, dr = [], []
    for date, product in zip(exp.epochs, exp.sar_products):
        line, pixel, _ = _epoch_peaks(exp, date, ids, noise_free=False)
        itrf = mae.surveyed_to_itrf(product, lon, lat, h)
        t_true, r_true = geo2rdr(product.orbit, itrf)
        speed = mae._ground_speed(product, t_true, itrf)
        got = radar_to_ecef(product, line, pixel, np.zeros(len(ids)), h,
                            Corrections(calibration=False))
        da.append((t_true - got.azimuth_time_s) * speed)
        dr.append(r_true - got.slant_range_m)
    da, dr = np.concatenate(da), np.concatenate(dr)
    geometry = exp.truth["geometry"]
    assert abs(da.mean() - 1.58) < 0.03 and abs(dr.mean() - 2.84) < 0.05
    assert 0.7 < da.std() / (0.02 * geometry["azimuth_pixel_m"]) < 1.3
    assert 0.7 < dr.std() / (0.02 * geometry["range_pixel_m"]) < 1.3


def test_ps_recover_church_points(clean):
    master = clean.sar_products[clean.epochs.index(clean.truth["master_epoch"])]
    ps = clean.truth["ps"]
    line = np.array([p["line_noise_free"] for p in ps])
    pixel = np.array([p["pixel_noise_free"] for p in ps])
    cross = np.array([p["cross_range_true_m"] for p in ps])
    itrf = np.array([p["itrf2014_xyz_m"] for p in ps])
    got = radar_to_ecef(master, line, pixel, cross, clean.truth["ps_reference"][
        "ellipsoidal_height_m"], _stack(clean))
    assert np.linalg.norm(got.xyz_ecef - itrf, axis=1).max() < 2e-3
    rows = {r["id"]: r for r in clean.ps_rows}
    for p in ps:
        assert rows[p["id"]]["truth_facet"] == p["facet_id"]
        assert rows[p["id"]]["sigma_c_m"] > rows[p["id"]]["sigma_r_m"] > rows[p["id"]][
            "sigma_a_m"] > 0


def test_calibration_estimator_recovers_offsets(exp):
    calibration = pytest.importorskip("pcassoc.sar.calibration")
    products = exp.sar_products
    index = {d: i for i, d in enumerate(exp.epochs)}
    peaks = [(index[r["epoch"]], r["cr_id"], r["line"], r["pixel"]) for r in exp.cr_peaks]
    result = calibration.estimate_calibration(products, exp.reflectors, peaks)
    assert abs(result.azimuth_offset_m - 1.58) < 0.03
    assert abs(result.range_offset_m - 2.84) < 0.05


def test_pcassoc_calibrate_recovers_the_planted_offsets(tmp_path):
    """The command on the committed simulated experiment: within 2 cm."""
    import subprocess
    import sys

    from conftest import REPO

    folder = REPO / "samples" / "asar_delft"
    out = tmp_path / "calibration.csv"
    result = subprocess.run(
        [sys.executable, "-m", "pcassoc", "calibrate", "--reflectors",
         folder / "corner_reflectors.csv", "--peaks", folder / "cr_peaks.csv", "--out", out],
        capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    words = result.stdout.replace(",", " ").split()
    a_cal = float(words[words.index("a_cal") + 2])
    r_cal = float(words[words.index("r_cal") + 2])
    assert abs(a_cal - 1.58) < 0.02 and abs(r_cal - 2.84) < 0.02, result.stdout
    assert len(out.read_text().splitlines()) == 1 + 220


def test_committed_sample_matches_the_generator(tmp_path):
    """samples/asar_delft is what the generator writes (regenerate after changing the
    correction chain: `python samples/make_asar_experiment.py samples/asar_delft`)."""
    from conftest import REPO

    mae.write_experiment(mae.simulate_experiment(), tmp_path)
    for name in ("cr_peaks.csv", "ps_master_radar.csv", "ps_scene_radar.csv",
                 "corner_reflectors.csv"):
        assert (tmp_path / name).read_text() == (REPO / "samples" / "asar_delft" / name).read_text(), name


def test_known_delay_deviations_remove_the_range_scatter():
    """Deviation mode with the epochs' measured zenith delay deviations (here the planted
    ones of truth.json): the range scatter they cause goes, the offsets stay."""
    noisy_delay = mae.simulate_experiment(peak_noise_px=0.0)
    index = {d: i for i, d in enumerate(noisy_delay.epochs)}
    peaks = [(index[r["epoch"]], r["cr_id"], r["line"], r["pixel"])
             for r in noisy_delay.cr_peaks]
    products, reflectors = noisy_delay.sar_products, noisy_delay.reflectors
    unknown = estimate_calibration(products, reflectors, peaks)
    measured = {e["date"]: e["zenith_delay_deviation_m"] for e in noisy_delay.truth["epochs"]}
    known = estimate_calibration(products, reflectors, peaks,
                                 Corrections(zenith_delay_deviation_m=measured))
    assert 0.01 < unknown.range_sigma_m < 0.04  # ≈ 2 cm / cos 24°
    assert known.range_sigma_m < 1e-3 and known.azimuth_sigma_m < 1e-3
    assert abs(known.range_offset_m - 2.84) < 1e-3 and abs(known.azimuth_offset_m - 1.58) < 1e-3


def test_pcassoc_calibrate_writes_the_epoch_table(tmp_path):
    import csv
    import subprocess
    import sys

    from conftest import REPO

    folder = REPO / "samples" / "asar_delft"
    table = tmp_path / "epochs.csv"
    result = subprocess.run(
        [sys.executable, "-m", "pcassoc", "calibrate", "--reflectors",
         folder / "corner_reflectors.csv", "--peaks", folder / "cr_peaks.csv", "--out",
         tmp_path / "calibration.csv", "--epoch-table", table],
        capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert "left out" in result.stdout and "bistatic" in result.stdout
    rows = list(csv.DictReader(table.open()))
    assert len(rows) == 44 * (1 + len(CORRECTION_CHAIN))
    bistatic = [r for r in rows if r["left_out"] == "bistatic"]
    assert all(18.0 < -float(r["azimuth_mean_m"]) < 19.6 for r in bistatic)
    assert {r["correction_mode"] for r in rows} == {"full", "deviation"}


# --------------------------------------------------------------- PS over the whole scene


def _delft_truth() -> dict:
    return json.loads(mae._DELFT_TRUTH.read_text())


def test_scene_ps_cover_every_kind_of_surface(exp):
    facets = {f["facet_id"]: f for f in _delft_truth()["facets"]}
    rows, truth = exp.scene_ps_rows, exp.truth["scene_ps"]
    assert 150 <= len(rows) <= 200 and len(truth) == len(rows)
    surfaces = [r["truth_surface"] for r in rows]
    assert surfaces.count("roof") >= 40 and surfaces.count("facade") >= 50
    assert surfaces.count("ground") >= 30
    assert {r["truth_object"] for r in rows} == {-1, *range(8)}  # every building, ground
    without_lidar = {r["truth_facet"] for r in rows
                     if facets[r["truth_facet"]]["n_points"] == 0}
    assert len(without_lidar) >= 4  # facades LiDAR never saw carry PS too
    assert sorted(without_lidar) == exp.truth["scene_ps_design"]["facades_without_lidar_points"]
    for row, record in zip(rows, truth):
        facet = facets[row["truth_facet"]]
        assert row["id"] == record["id"]
        assert row["truth_object"] == facet["object_id"] == record["object_id"]
        assert row["truth_surface"] == facet["surface"] == record["surface"]
        assert row["sigma_c_m"] > row["sigma_r_m"] > row["sigma_a_m"] > 0
        assert 12.0 <= row["scr_db"] <= 22.0
        assert row["reference_height_m"] == exp.truth["ps_reference"]["ellipsoidal_height_m"]
        point = np.array(record["rd_nap_xyz_m"])
        assert abs(np.asarray(facet["normal"]) @ point + facet["offset_m"]) < 1e-3


def test_scene_ps_face_the_sensor_and_are_not_in_shadow(exp):
    """Checked from the orbit, apart from the generator: the direction to the sensor at
    each PS (east-south-east, ≈ 66° up) against its facet's normal, and no building's
    walls (below their eaves) on the ray towards it."""
    import shapely

    from pcassoc.geodesy.enu import enu_rotation

    delft = _delft_truth()
    facets = {f["facet_id"]: f for f in delft["facets"]}
    master = exp.sar_products[exp.epochs.index(exp.truth["master_epoch"])]
    records = exp.truth["scene_ps"]
    itrf = np.array([r["itrf2014_xyz_m"] for r in records])
    t, _ = geo2rdr(master.orbit, itrf)
    sensor, _ = master.orbit.interpolate(t)
    lon, lat, _ = ecef_to_geodetic(itrf)
    toward = np.einsum("nij,nj->ni", enu_rotation(lon, lat), sensor - itrf)
    toward /= np.linalg.norm(toward, axis=1)[:, None]
    azimuth = np.degrees(np.arctan2(toward[:, 0], toward[:, 1])) % 360.0
    assert np.all(np.abs(azimuth - 106.2) < 1.0)  # heading 196.2° − 90°: ESE
    normals = np.array([facets[r["facet_id"]]["normal"] for r in records])
    # RD grid axes are within ≈ 1.3° of east/north here
    assert np.all(np.einsum("ij,ij->i", normals, toward) > 0.02)
    prisms = []
    for o in delft["objects"]:
        for part in o["parts"]:
            eaves = min(v[2] for f in delft["facets"] if f["object_id"] == o["object_id"]
                        and f["part"] == part["name"] and f["surface"] == "roof"
                        for v in f["polygon"])
            prisms.append((shapely.Polygon(part["footprint"]).buffer(-0.05), eaves))
    steps = np.arange(0.5, 130.0, 0.25)
    for record, direction in zip(records, toward):
        ray = np.array(record["rd_nap_xyz_m"]) + steps[:, None] * direction
        for prism, eaves in prisms:
            inside = shapely.contains_xy(prism, ray[:, 0], ray[:, 1]) & (ray[:, 2] < eaves)
            assert not inside.any(), record["id"]


def test_scene_ps_positions_agree_with_their_ellipsoids(exp, clean, tmp_path):
    """Positioned like the demo does (``position_scatterers``, RD New + NAP), the noisy
    PS scatter about their true RD + NAP points exactly as their covariances say: each
    squared Mahalanobis distance is the sum of that PS's squared normalised noise draws
    (line, pixel, cross range), so their mean is ≈ 3 (chi-squared, 3 degrees of freedom)."""
    import pyproj

    from pcassoc.io.radar_ps import read_radar_ps
    from pcassoc.sar.position_table import position_scatterers

    master = exp.sar_products[exp.epochs.index(exp.truth["master_epoch"])]
    records = exp.truth["scene_ps"] + exp.truth["ps"]
    truth = np.array([r["rd_nap_xyz_m"] for r in records])
    paths = mae.write_experiment(exp, tmp_path)
    xyz, cov = [], []
    for name in ("ps_scene_radar.csv", "ps_master_radar.csv"):
        got = position_scatterers(master, read_radar_ps(paths[name]),
                                  pyproj.CRS.from_epsg(7415), corrections=_stack(exp))
        xyz.append(got.xyz)
        cov.append(got.cov)
    error = np.concatenate(xyz) - truth
    d2 = np.einsum("ni,nij,nj->n", error, np.linalg.inv(np.concatenate(cov)), error)
    rows = {r["id"]: r for r in exp.scene_ps_rows + exp.ps_rows}
    z2 = np.array([(r["noise_line_px"] / r["sigma_px"]) ** 2
                   + (r["noise_pixel_px"] / r["sigma_px"]) ** 2
                   + (r["noise_cross_range_m"] / rows[r["id"]]["sigma_c_m"]) ** 2
                   for r in records])
    np.testing.assert_allclose(d2, z2, rtol=0.05, atol=0.05)  # + the cm delay deviation
    assert 2.4 < d2.mean() < 3.6
    # noise-free: the true points themselves, to the millimetre
    ps = clean.truth["scene_ps"]
    cross = np.array([p["cross_range_true_m"] for p in ps])
    exact = radar_to_ecef(master, np.array([p["line_noise_free"] for p in ps]),
                          np.array([p["pixel_noise_free"] for p in ps]), cross,
                          clean.truth["ps_reference"]["ellipsoidal_height_m"], _stack(clean))
    itrf = np.array([p["itrf2014_xyz_m"] for p in ps])
    assert np.linalg.norm(exact.xyz_ecef - itrf, axis=1).max() < 2e-3
