"""``pcassoc link`` with one table per track, as a user runs it: two EGMS L2b tables
(ascending and descending, written here from the documented columns) and two pcassoc
tables with ``d_YYYYMMDD`` series and the tracks' angles given per table.  Each building's
planted up and east velocity is recovered within three of the reported standard errors.

The planted motion, the lines of sight (from each track's incidence and heading) and the
series are made here, independently of pcassoc."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pyproj
import pytest

from cli_run import csv_rows, run_pcassoc
from laz_files import write_laz
from pcassoc.geodesy.crs import transformer
from pcassoc.sar.ps_products import EGMS_COLUMNS
RD_NAP = "EPSG:7415"

#: building centres in RD New (m); the boxes of _write_lidar_around, roofs at NAP 10 m
CENTRES = np.array([[121_040.0, 487_040.0], [121_120.0, 487_060.0], [121_070.0, 487_140.0]])
ROOF_M = 10.0
#: east, up velocity of each building, m/yr (north zero)
PLANTED = np.array([[0.0020, -0.0040], [-0.0015, -0.0010], [0.0, 0.0030]])
#: name -> (incidence, heading, first date); 12-day repeats
TRACKS = {"asc": (39.0, 348.0, "2019-01-04"), "dsc": (41.0, 192.0, "2019-01-09")}
N_EPOCHS, PER_ROOF, NOISE_M = 32, 5, 0.001


def _to_sensor(incidence_deg: float, heading_deg: float) -> np.ndarray:
    """Target → sensor (east, north, up) of a right-looking SAR."""
    theta, alpha = np.radians(incidence_deg), np.radians(heading_deg)
    return np.array([-np.sin(theta) * np.cos(alpha), np.sin(theta) * np.sin(alpha),
                     np.cos(theta)])


def _scatterers(track: str, rng: np.random.Generator):
    """Per roof PER_ROOF positions (RD + NAP) and their series (m) on the track's dates."""
    incidence, heading, first = TRACKS[track]
    dates = np.datetime64(first) + np.arange(N_EPOCHS) * np.timedelta64(12, "D")
    years = (dates - dates[0]) / np.timedelta64(1, "D") / 365.25
    a = _to_sensor(incidence, heading)
    xyz, series = [], []
    for (cx, cy), (east, up) in zip(CENTRES, PLANTED):
        for _ in range(PER_ROOF):
            xyz.append([cx + rng.uniform(-4, 4), cy + rng.uniform(-4, 4), ROOF_M])
            series.append((a[0] * east + a[2] * up) * years
                          + rng.normal(0.0, NOISE_M, N_EPOCHS))
    return np.array(xyz), np.array(series), dates


def _egms(folder: Path, track: str, rng: np.random.Generator) -> Path:
    """An EGMS L2b CSV of the track: the documented columns, heights WGS84 ellipsoidal,
    displacements in mm under YYYYMMDD."""
    incidence, heading, _ = TRACKS[track]
    xyz, series, dates = _scatterers(track, rng)
    # pcassoc's transformer: with the NSGI grids it carries (offline pyproj's NAP
    # heights are a ballpark tens of metres off)
    lon, lat, h = transformer(pyproj.CRS(RD_NAP), pyproj.CRS("EPSG:4979")).transform(*xyz.T)
    east, north = pyproj.Transformer.from_crs("EPSG:4326", "EPSG:3035",
                                              always_xy=True).transform(lon, lat)
    a = _to_sensor(incidence, heading)
    days = [str(d).replace("-", "") for d in dates]
    path = folder / f"EGMS_L2b_{track}.csv"
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow([*EGMS_COLUMNS, *days])
        for i in range(len(xyz)):
            values = {"pid": f"{track}{i:03d}", "mp_type": 0, "latitude": f"{lat[i]:.9f}",
                      "longitude": f"{lon[i]:.9f}", "easting": f"{east[i]:.2f}",
                      "northing": f"{north[i]:.2f}", "height": f"{h[i] - 41.0:.2f}",
                      "height_wgs84": f"{h[i]:.4f}", "line": 100 + i, "pixel": 200,
                      "rmse": 1.0, "temporal_coherence": 0.9, "amplitude_dispersion": 0.2,
                      "incidence_angle": incidence, "track_angle": heading - 180.0,
                      "los_east": f"{a[0]:.4f}", "los_north": f"{a[1]:.4f}",
                      "los_up": f"{a[2]:.4f}", "mean_velocity": 0.0, "mean_velocity_std": 0.1,
                      "acceleration": 0.0, "acceleration_std": 0.1, "seasonality": 0.0,
                      "seasonality_std": 0.1}
            writer.writerow([values.get(name, 0) for name in EGMS_COLUMNS]
                            + [f"{v * 1e3:.2f}" for v in series[i]])
    return path


def _pcassoc_table(folder: Path, track: str, rng: np.random.Generator) -> Path:
    """A pcassoc table of the track: RD + NAP positions, covariances, ``d_YYYYMMDD`` (m);
    no angles (the command line gives them)."""
    xyz, series, dates = _scatterers(track, rng)
    days = ["d_" + str(d).replace("-", "") for d in dates]
    path = folder / f"{track}.csv"
    lines = [",".join(["id", "x", "y", "z", "cxx", "cxy", "cxz", "cyy", "cyz", "czz", *days])]
    for i, p in enumerate(xyz):
        lines.append(",".join([f"P{i}", *(f"{v:.3f}" for v in p), "0.25", "0", "0", "0.25",
                               "0", "0.25", *(f"{v:.6f}" for v in series[i])]))
    path.write_text("\n".join(lines) + "\n")
    return path


def _write_lidar(path: Path, rng: np.random.Generator) -> Path:
    """A LAZ tile in RD New + NAP: ground (class 2) at NAP 0 ± 0.1 m on a 1 m grid, and a
    flat-roofed 16 m × 16 m box (class 6) of height ROOF_M at each centre, its roof and
    four walls scanned every 0.4 m."""
    lo, hi = CENTRES.min(axis=0) - 40.0, CENTRES.max(axis=0) + 40.0
    gx, gy = np.meshgrid(np.arange(lo[0], hi[0], 1.0), np.arange(lo[1], hi[1], 1.0))
    inside = np.zeros(gx.size, bool)
    for cx, cy in CENTRES:
        inside |= (np.abs(gx.ravel() - cx) <= 8.0) & (np.abs(gy.ravel() - cy) <= 8.0)
    parts = [np.column_stack([gx.ravel(), gy.ravel(), rng.normal(0.0, 0.05, gx.size)])[~inside]]
    n_ground = len(parts[0])
    side = np.arange(-8.0, 8.0 + 1e-9, 0.4)
    heights = np.arange(0.4, ROOF_M, 0.4)
    for cx, cy in CENTRES:
        rx, ry = np.meshgrid(cx + side, cy + side)
        parts.append(np.column_stack([rx.ravel(), ry.ravel(), np.full(rx.size, ROOF_M)]))
        sx, sz = np.meshgrid(side, heights)
        for fixed, along_x in ((cy - 8.0, True), (cy + 8.0, True), (cx - 8.0, False),
                               (cx + 8.0, False)):
            if along_x:
                parts.append(np.column_stack([cx + sx.ravel(), np.full(sx.size, fixed),
                                              sz.ravel()]))
            else:
                parts.append(np.column_stack([np.full(sx.size, fixed), cy + sx.ravel(),
                                              sz.ravel()]))
    xyz = np.vstack(parts)
    classes = np.full(len(xyz), 6, np.uint8)
    classes[:n_ground] = 2
    return write_laz(path, xyz, classes, RD_NAP)


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    folder = tmp_path_factory.mktemp("tracks")
    return folder, _write_lidar(folder / "roofs.laz", np.random.default_rng(1))


def _check_buildings(out: Path, tracks: set[str]) -> None:
    links = csv_rows(out / "links.csv")
    assert {r["track"] for r in links} == tracks
    objects = [r for r in csv_rows(out / "objects.csv") if r["surface"] == "all"
               and r["object_id"] != "-1"]
    assert {r["track"] for r in objects} == tracks
    found = {}
    for row in objects:
        assert row["n_tracks"] == "2" and row["motion_note"] == "", row
        xy = np.array([float(row["x"]), float(row["y"])])
        b = int(np.argmin(np.hypot(*(CENTRES - xy).T)))
        found[b] = row
        east, up = PLANTED[b]
        se_e, se_u = float(row["east_velocity_se_m_per_yr"]), float(row["up_velocity_se_m_per_yr"])
        assert 0 < se_u < 0.001 and 0 < se_e < 0.002
        assert abs(float(row["up_velocity_m_per_yr"]) - up) < 3 * se_u
        assert abs(float(row["east_velocity_m_per_yr"]) - east) < 3 * se_e
    assert sorted(found) == [0, 1, 2]


def test_two_egms_l2b_tables_give_each_building_its_up_and_east(scene):
    folder, lidar = scene
    rng = np.random.default_rng(7)
    asc, dsc = _egms(folder, "asc", rng), _egms(folder, "dsc", rng)
    out = folder / "out_egms"
    result = run_pcassoc("-q", "link", "--ps", asc, "--ps", dsc, "--lidar", lidar,
                         "--out", out)
    assert result.returncode == 0, result.stderr
    _check_buildings(out, {"EGMS_L2b_asc", "EGMS_L2b_dsc"})
    # each track's rows of the long table carry its track, on its own dates only
    rows = [r for r in csv_rows(out / "timeseries.csv") if r["track"] == "EGMS_L2b_asc"]
    assert {r["date"] for r in rows if r["displacement_m"]} == {
        str(np.datetime64("2019-01-04") + np.timedelta64(12 * k, "D")) for k in range(N_EPOCHS)}


def test_two_pcassoc_tables_with_their_angles_given_per_table(scene):
    folder, lidar = scene
    rng = np.random.default_rng(8)
    asc, dsc = _pcassoc_table(folder, "asc", rng), _pcassoc_table(folder, "dsc", rng)
    out = folder / "out_pcassoc"
    angles = ["--look-incidence", "39", "--look-heading", "348",
              "--look-incidence", "41", "--look-heading", "192"]
    result = run_pcassoc("link", "--ps", asc, "--ps", dsc, *angles, "--lidar", lidar,
                         "--out", out)
    assert result.returncode == 0, result.stderr
    # the ids P0 … of both tables collide: each gets its track, said once
    assert result.stderr.count("appear in more than one table") == 1
    assert {r["ps_id"].split(":")[0] for r in csv_rows(out / "links.csv")} == {"asc", "dsc"}
    _check_buildings(out, {"asc", "dsc"})


def test_angles_given_neither_once_nor_per_table_are_refused(scene):
    folder, lidar = scene
    rng = np.random.default_rng(9)
    tables = [_pcassoc_table(folder, t, rng) for t in TRACKS]
    result = run_pcassoc("link", "--ps", tables[0], "--ps", tables[1], "--ps", tables[0],
                         "--look-incidence", "39", "--look-heading", "348",
                         "--look-incidence", "41", "--look-heading", "192",
                         "--lidar", lidar, "--out", folder / "never", "--no-facets")
    assert result.returncode != 0
    assert "given 2 times for 3 --ps tables" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert not (folder / "never").exists()


def test_one_track_gives_no_decomposition_and_says_why(scene):
    folder, lidar = scene
    table = _pcassoc_table(folder, "asc", np.random.default_rng(10))
    out = folder / "out_one"
    result = run_pcassoc("link", "--ps", table, "--look-incidence", "39", "--look-heading",
                         "348", "--lidar", lidar, "--out", out)
    assert result.returncode == 0, result.stderr
    assert "east and up: none: every object is seen by one track" in result.stdout
    rows = csv_rows(out / "objects.csv")
    assert "track" not in rows[0] and {r["motion_note"] for r in rows} == {"one track"}
    assert {r["up_velocity_m_per_yr"] for r in rows} == {""}


def test_two_tracks_alike_are_refused_with_the_condition_number(scene):
    folder, lidar = scene
    rng = np.random.default_rng(12)
    one, two = folder / "one", folder / "two"
    one.mkdir(), two.mkdir()
    tables = [_pcassoc_table(one, "asc", rng), _pcassoc_table(two, "asc", rng)]
    tables = [tables[0].rename(one / "asc_a.csv"), tables[1].rename(two / "asc_b.csv")]
    out = folder / "out_alike"
    result = run_pcassoc("link", "--ps", tables[0], "--ps", tables[1],
                         "--look-incidence", "39", "--look-heading", "348",
                         "--look-incidence", "40", "--look-heading", "349",
                         "--lidar", lidar, "--out", out)
    assert result.returncode == 0, result.stderr
    assert "lines of sight too alike (condition number" in result.stdout
    rows = [r for r in csv_rows(out / "objects.csv") if r["object_id"] != "-1"]
    assert all(r["motion_note"].startswith("lines of sight too alike (condition number ")
               and float(r["motion_condition_number"]) > 10 and r["up_velocity_m_per_yr"] == ""
               for r in rows)


def test_a_north_prior_widens_the_errors_by_its_stated_shift(scene):
    """--north-sigma σ_n adds σ_n² (shift)² to each variance, the shift being what a
    north motion of 1 m/yr moves the estimate by (north_shift_*): checked on the file."""
    folder, lidar = scene
    rng = np.random.default_rng(13)
    asc, dsc = _pcassoc_table(folder, "asc", rng), _pcassoc_table(folder, "dsc", rng)
    angles = ["--look-incidence", "39", "--look-heading", "348",
              "--look-incidence", "41", "--look-heading", "192"]
    runs = {}
    for sigma in ("0", "0.002"):
        out = folder / f"out_north_{sigma}"
        result = run_pcassoc("-q", "link", "--ps", asc, "--ps", dsc, *angles, "--lidar", lidar,
                             "--out", out, "--north-sigma", sigma)
        assert result.returncode == 0, result.stderr
        runs[sigma] = [r for r in csv_rows(out / "objects.csv") if r["surface"] == "all"]
    for plain, prior in zip(runs["0"], runs["0.002"]):
        assert plain["up_velocity_m_per_yr"] == prior["up_velocity_m_per_yr"]
        for axis in ("up", "east"):
            se0 = float(plain[f"{axis}_velocity_se_m_per_yr"])
            shift = float(plain[f"north_shift_{axis}"])
            expected = np.sqrt(se0 ** 2 + (0.002 * shift) ** 2)
            assert float(prior[f"{axis}_velocity_se_m_per_yr"]) == pytest.approx(expected,
                                                                                  abs=2e-6)
    assert any(abs(float(r["north_shift_up"])) > 0.05 for r in runs["0"])
