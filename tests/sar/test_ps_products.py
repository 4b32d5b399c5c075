"""Readers of PS products (DePSI, EGMS, mapped tables): real DePSI export, EGMS-format
CSVs written from the documented columns, planted LiDAR scenes, bad inputs."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pa_parquet
import pyproj
import pytest

from pcassoc.association import candidates_from, link
from pcassoc.association.vertical import check_vertical
from pcassoc.errors import InputError
from pcassoc.geodesy.crs import transformer
from pcassoc.sar.ps_products import (
    EGMS_COLUMNS,
    SeriesColumns,
    detect_format,
    read_depsi,
    read_egms,
    read_mapped_table,
    read_ps_product,
)
from pcassoc.sar.covariance import jacobian_from_angles, radar_covariance
from pcassoc.sar.precision import modelled_sigmas, scr_from_amplitude_dispersion, sensor_precision
from pcassoc.types import Points
from pcassoc.workflow import AssociationOptions, associate_points
from tests.conftest import one_line, shared_file

DEPSI = "insar/depsi_stmtools/example.csv"
RD_NAP = pyproj.CRS("EPSG:7415")
#: the Amsterdam track's geometry given by the user (the export has none)
LOOK = {"incidence_deg": 39.0, "heading_deg": 345.0}


def _lidar_around(xy: np.ndarray, rng: np.random.Generator, ground_m: float = 1.0,
                  roof_m: float = 9.0) -> Points:
    """A 1 m ground grid at NAP ``ground_m`` (± 0.5 m) over the PS extent (+30 m), with a
    box of roof height ``roof_m`` (walls every 1 m) under every 10th PS."""
    lo, hi = xy.min(axis=0) - 30.0, xy.max(axis=0) + 30.0
    gx, gy = np.meshgrid(np.arange(lo[0], hi[0], 1.0), np.arange(lo[1], hi[1], 1.0))
    parts = [np.column_stack([gx.ravel(), gy.ravel(),
                              ground_m + rng.uniform(-0.5, 0.5, gx.size)])]
    s = np.arange(-6.0, 6.0, 1.0)
    for cx, cy in xy[::10]:
        rx, ry = np.meshgrid(cx + s, cy + s)
        parts.append(np.column_stack([rx.ravel(), ry.ravel(), np.full(rx.size, roof_m)]))
        for z in np.arange(ground_m, roof_m, 1.0):
            parts.append(np.column_stack([cx + s, np.full_like(s, cy - 6.0), np.full_like(s, z)]))
    xyz = np.vstack(parts)
    n = len(xyz)
    return Points(xyz, np.full(n, 2, np.uint8), np.full(n, 0.1), np.zeros(n, np.int32), (),
                  RD_NAP)


# ------------------------------------------------------------------ DePSI (real export)
def test_depsi_example_reads_with_ids_series_and_nap_heights():
    path = shared_file(DEPSI)
    ps = read_depsi(path, target_crs="EPSG:7415", **LOOK)
    assert len(ps) == 2500 and ps.crs.equals(RD_NAP)
    line = ps.extra["pnt_line"].astype(int)
    pixel = ps.extra["pnt_pixel"].astype(int)
    assert list(ps.ids) == [f"L{a:08d}P{b:08d}" for a, b in zip(line, pixel)]
    assert len(ps.series.dates) == 11
    assert str(ps.series.dates[0]) == "2016-03-27" and str(ps.series.dates[-1]) == "2016-07-15"
    assert (ps.series.displacement_m[:, 0] == 0).all()
    assert np.abs(ps.series.displacement_m).max() < 0.02  # metres, not millimetres
    # ellipsoidal ≈ 48 m becomes NAP through RDNAPTRANS (the geoid is ≈ 43 m here)
    median_nap = float(np.median(ps.xyz[:, 2]))
    assert 0.0 < median_nap < 10.0
    # pnt_height is consumed as the position; the DEM heights are carried along
    assert "pnt_height" not in ps.extra and "pnt_demheight" in ps.extra
    assert set(ps.extra["sigma_source"]) <= {"modelled:coherence",
                                             "modelled:coherence;scr_floor"}
    assert not any(name.startswith(("a_", "h2ph_", "d_")) for name in ps.extra)
    # the covariance is the modelled sigmas through Table I
    row = 0
    sigmas = [float(ps.extra[n][row]) for n in ("sigma_r_m", "sigma_a_m", "sigma_c_m")]
    enu = radar_covariance(*sigmas, jacobian_from_angles(345.0, 39.0))[0]
    assert np.trace(ps.cov[row]) == pytest.approx(np.trace(enu), rel=1e-3)


def test_depsi_example_links_and_passes_the_vertical_check(tmp_path):
    path = shared_file(DEPSI)
    ps = read_ps_product(path, target_crs="EPSG:7415", sensor="sentinel-1", **LOOK)
    points = _lidar_around(ps.xyz[:, :2], np.random.default_rng(11))
    check = check_vertical(ps, points)
    assert check.plausible and check.n_compared == len(ps)
    result = associate_points(points, ps, tmp_path,
                              AssociationOptions(facets=None, ellipsoids=False))
    assert (result.links.status == "linked").sum() > 0.9 * len(ps)
    with open(result.outputs["csv"], newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert {"sigma_r_m", "sigma_a_m", "sigma_c_m", "sigma_source"} <= set(rows[0])
    assert rows[0]["sigma_source"].startswith("modelled:coherence")


def test_depsi_heights_fed_as_nap_fail_the_vertical_check_naming_the_cause():
    path = shared_file(DEPSI)
    # the user's mistake: ellipsoidal heights declared as ETRS89 + NAP height
    as_nap = read_depsi(path, crs="EPSG:4258+5709", target_crs="EPSG:7415", **LOOK)
    assert np.median(as_nap.xyz[:, 2]) > 40.0
    points = _lidar_around(as_nap.xyz[:, :2], np.random.default_rng(11))
    with pytest.raises(InputError) as err:
        check_vertical(as_nap, points)
    one_line(err, "example.csv", "ellipsoidal heights read as NAP", "--ps-crs", "EPSG:4979")


def test_depsi_amplitude_dispersion_quality_uses_the_amplitudes():
    path = shared_file(DEPSI)
    ps = read_depsi(path, quality="amplitude_dispersion", **LOOK, target_crs="EPSG:7415")
    assert ps.extra["sigma_source"][0].startswith("modelled:amplitude_dispersion")


def _depsi_csv(path: Path, rows: list[dict]) -> Path:
    names = ["", "pnt_id", "pnt_lat", "pnt_lon", "pnt_line", "pnt_pixel", "pnt_height",
             "pnt_enscoh", "d_20160327", "d_20160407", "a_20160327", "a_20160407",
             "a_20160418"]
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, names)
        writer.writeheader()
        for i, row in enumerate(rows):
            full = {"": i, "pnt_id": f"L{3234 + i:08d}P{6283:08d}", "pnt_lat": 52.3455,
                    "pnt_lon": 4.9116, "pnt_line": 3234 + i, "pnt_pixel": 6283,
                    "pnt_height": 44.0, "pnt_enscoh": 0.9, "d_20160327": 0.0,
                    "d_20160407": 0.001, "a_20160327": 1.0, "a_20160407": 1.1,
                    "a_20160418": 0.9}
            full.update(row)
            writer.writerow(full)
    return path


def test_depsi_id_that_disagrees_with_its_line_is_refused(tmp_path):
    path = _depsi_csv(tmp_path / "depsi.csv", [{}, {"pnt_line": 4000}])
    with pytest.raises(InputError) as err:
        read_depsi(path, **LOOK)
    one_line(err, "depsi.csv", "row 3", "pnt_line", "id 'L00003235P00006283' says", "4000")
    assert "np.str_" not in str(err.value)


@pytest.mark.parametrize("change, parts", [
    ({"pnt_id": "PS17"}, ("row 2", "pnt_id", "L<line>P<pixel>", "got 'PS17'")),
    ({"pnt_enscoh": "nan"}, ("row 2", "pnt_enscoh", "finite")),
    ({"pnt_lat": ""}, ("row 2", "pnt_lat", "expected a number")),
])
def test_depsi_bad_values(tmp_path, change, parts):
    path = _depsi_csv(tmp_path / "depsi.csv", [change])
    with pytest.raises(InputError) as err:
        read_depsi(path, target_crs="EPSG:7415", **LOOK)
    one_line(err, "depsi.csv", *parts)


def test_depsi_needs_the_angles_and_valid_date_columns(tmp_path):
    path = _depsi_csv(tmp_path / "depsi.csv", [{}])
    with pytest.raises(InputError) as err:
        read_depsi(path)
    one_line(err, "no line of sight", "--look-incidence")
    text = path.read_text().replace("d_20160407", "d_20161307")
    bad = tmp_path / "bad_date.csv"
    bad.write_text(text)
    with pytest.raises(InputError) as err:
        read_depsi(bad, **LOOK)
    one_line(err, "bad_date.csv", "d_20161307", "YYYYMMDD")
    bad.write_text(path.read_text().replace("d_20160407", "d_2016047"))
    with pytest.raises(InputError) as err:
        read_depsi(bad, **LOOK)
    one_line(err, "d_2016047", "d_YYYYMMDD")
    bad.write_text(path.read_text().replace("pnt_enscoh", "coherence"))
    with pytest.raises(InputError) as err:
        read_depsi(bad, **LOOK)
    one_line(err, "missing column(s) pnt_enscoh", "DePSI")


# ------------------------------------------------------------------ EGMS (written here)
HEADING_DEG, INCIDENCE_DEG = 190.0, 35.0  # a descending Sentinel-1 track
EPOCHS = ("20190103", "20190109", "20190115", "20190121")


def _egms_rows(rng: np.random.Generator, n: int = 40) -> tuple[list[dict], np.ndarray]:
    """n PS on NAP heights 1 … 9 m in Amsterdam (RD), written as EGMS attributes."""
    rd = np.column_stack([121_000 + rng.uniform(0, 200, n), 487_000 + rng.uniform(0, 200, n),
                          rng.uniform(1.0, 9.0, n)])
    lon, lat, h = transformer(RD_NAP, pyproj.CRS("EPSG:4979")).transform(*rd.T)
    laea_e, laea_n = transformer(pyproj.CRS("EPSG:4326"), pyproj.CRS("EPSG:3035")).transform(
        lon, lat)
    to_sensor = -jacobian_from_angles(HEADING_DEG, INCIDENCE_DEG)[0][:, 0]
    rows = []
    for i in range(n):
        row = {"pid": f"3ODTn5TN{i:02d}", "mp_type": 0, "latitude": f"{lat[i]:.9f}",
               "longitude": f"{lon[i]:.9f}", "easting": f"{laea_e[i]:.2f}",
               "northing": f"{laea_n[i]:.2f}", "height": f"{h[i] - 41.0:.1f}",
               "height_wgs84": f"{h[i]:.4f}", "line": 456 + i, "pixel": 124,
               "rmse": 2.5, "temporal_coherence": 0.85,
               "amplitude_dispersion": f"{rng.uniform(0.1, 0.4):.2f}",
               "incidence_angle": f"{INCIDENCE_DEG:.2f}", "track_angle": 8.23,
               "los_east": f"{to_sensor[0]:.3f}", "los_north": f"{to_sensor[1]:.3f}",
               "los_up": f"{to_sensor[2]:.3f}", "mean_velocity": -1.2,
               "mean_velocity_std": 0.3, "acceleration": 0.1, "acceleration_std": 0.05,
               "seasonality": 2.0, "seasonality_std": 0.4}
        row.update({day: f"{k * -0.8:.1f}" for k, day in enumerate(EPOCHS)})
        rows.append(row)
    return rows, rd


def _write_egms(path: Path, rows: list[dict], names: list[str] | None = None) -> Path:
    names = names or [*EGMS_COLUMNS, *EPOCHS]
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, names, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    return path


def test_egms_csv_links_with_the_precision_models_sigmas(tmp_path):
    rows, rd = _egms_rows(np.random.default_rng(5))
    rows[3]["mp_type"] = 400  # a distributed scatterer: left out by default
    path = _write_egms(tmp_path / "EGMS_L2b_088_0297_IW2_VV_2019_2023_1.csv", rows)
    assert detect_format(path) == "egms"
    ps = read_ps_product(path, target_crs="EPSG:7415")
    assert len(ps) == len(rows) - 1 and "3ODTn5TN03" not in ps.ids
    kept = [r for r in rows if r["mp_type"] == 0]
    # heights: height_wgs84 through RDNAPTRANS back to the planted NAP heights
    assert ps.xyz == pytest.approx(np.delete(rd, 3, axis=0), abs=0.01)
    # sigmas: exactly what the precision model gives for D_A, the incidence and 3 ifgs
    expected = modelled_sigmas(
        scr_from_amplitude_dispersion([float(r["amplitude_dispersion"]) for r in kept]),
        sensor_precision("sentinel-1"), INCIDENCE_DEG, len(EPOCHS) - 1)
    for name, values in (("sigma_r_m", expected.sigma_r_m), ("sigma_a_m", expected.sigma_a_m),
                         ("sigma_c_m", expected.sigma_c_m)):
        assert ps.extra[name].astype(float) == pytest.approx(values, rel=1e-5)
    assert set(ps.extra["sigma_source"]) == {"modelled:amplitude_dispersion"}
    # heading from the LOS vector: the look is the planted range direction
    assert ps.look[0] == pytest.approx(jacobian_from_angles(HEADING_DEG, INCIDENCE_DEG)[0][:, 0],
                                       abs=0.01)
    assert ps.series.displacement_m[0] == pytest.approx([0.0, -0.0008, -0.0016, -0.0024])
    assert "track_angle" in ps.extra and "height" in ps.extra  # carried along
    points = _lidar_around(ps.xyz[:, :2], np.random.default_rng(2), roof_m=10.0)
    assert check_vertical(ps, points).plausible
    links = link(ps, candidates_from(points))
    assert (links.status == "linked").sum() >= 0.9 * len(ps)


def test_egms_parquet_and_keep_ds(tmp_path):
    rows, _ = _egms_rows(np.random.default_rng(6), n=5)
    rows[0]["mp_type"] = 400
    table = pa.table({name: [r[name] for r in rows] for name in [*EGMS_COLUMNS, *EPOCHS]})
    path = tmp_path / "egms.parquet"
    pa_parquet.write_table(table, path)
    ps = read_egms(path, keep_ds=True, target_crs="EPSG:7415", quality="coherence")
    assert len(ps) == 5 and ps.extra["sigma_source"][0] == "modelled:coherence"


def test_egms_rounded_coherence_of_one_is_capped_and_zero_refused(tmp_path):
    rows, _ = _egms_rows(np.random.default_rng(6), n=3)
    rows[0]["temporal_coherence"] = "1.00"
    path = _write_egms(tmp_path / "egms.csv", rows)
    ps = read_egms(path, quality="coherence", target_crs="EPSG:7415")
    capped = modelled_sigmas(np.array([1 / (-2 * np.log(0.995)) + 0.275]),
                             sensor_precision("sentinel-1"), INCIDENCE_DEG, len(EPOCHS) - 1)
    assert float(ps.extra["sigma_r_m"][0]) == pytest.approx(capped.sigma_r_m[0], rel=1e-5)
    rows[1]["temporal_coherence"] = "0.00"
    path = _write_egms(tmp_path / "egms.csv", rows)
    with pytest.raises(InputError) as err:
        read_egms(path, quality="coherence", target_crs="EPSG:7415")
    one_line(err, "egms.csv", "row 3", "temporal_coherence", "(0, 1)")


def test_egms_orthometric_heights_need_the_egm2008_grid_or_read(tmp_path):
    rows, rd = _egms_rows(np.random.default_rng(6), n=2)
    for row in rows:  # EGM2008 heights are ≈ 41 m below the ellipsoid here (planted)
        row["height"] = f"{float(row['height_wgs84']) - 41.0:.1f}"
    path = _write_egms(tmp_path / "egms.csv", rows)
    try:
        ps = read_egms(path, height="height", target_crs="EPSG:7415")
    except InputError as error:  # PROJ without the EGM2008 grid: refused, never ballpark
        assert "\n" not in str(error)
        assert "egms.csv" in str(error) and "EGM2008" in str(error)
    else:  # with the grid: EGM2008 and NAP heights agree to decimetres in Amsterdam
        assert ps.xyz[:, 2] == pytest.approx(rd[:, 2] + 0.0, abs=2.5)
        assert "height_wgs84" in ps.extra


@pytest.mark.parametrize("edit, parts", [
    (lambda rows, names: (rows, [n for n in names if n != "los_up"]),
     ("missing column(s) los_up", "EGMS")),
    (lambda rows, names: (rows, [*names[:-1], "20191301"]), ("'20191301'", "YYYYMMDD")),
    (lambda rows, names: (rows, [*names, "2019-01-27"]), ("'2019-01-27'", "epoch column")),
    (lambda rows, names: ([{**rows[0], "amplitude_dispersion": "NaN"}, *rows[1:]], names),
     ("row 2", "amplitude_dispersion", "finite")),
    (lambda rows, names: ([{**rows[0], "los_up": "-0.819"}, *rows[1:]], names),
     ("row 2", "los_up", "> 0")),
    (lambda rows, names: ([{**rows[0], "los_east": "0.9"}, *rows[1:]], names),
     ("row 2", "unit vector")),
    (lambda rows, names: ([{**rows[0], "incidence_angle": "43.00"}, *rows[1:]], names),
     ("row 2", "incidence_angle", "disagrees")),
    (lambda rows, names: ([{**rows[0], "pid": rows[1]["pid"]}, *rows[1:]], names),
     ("row 3", "pid", "duplicate id")),
])
def test_egms_bad_inputs_are_one_line_errors(tmp_path, edit, parts):
    rows, _ = _egms_rows(np.random.default_rng(5), n=4)
    rows, names = edit(rows, [*EGMS_COLUMNS, *EPOCHS])
    for row in rows:
        row.setdefault("2019-01-27", "0.0")
        row.setdefault("20191301", "0.0")
    path = _write_egms(tmp_path / "egms.csv", rows, names)
    with pytest.raises(InputError) as err:
        read_egms(path, target_crs="EPSG:7415")
    one_line(err, "egms.csv", *parts)


# ------------------------------------------------------------------ mapped tables
def _mapped_csv(path: Path) -> Path:
    path.write_text("PS_ID,E,N,H,SR,SA,SC,INC,HEAD,v_20200101,v_20200113,NOTE\n"
                    "A,84400,447400,10,0.3,2.0,4.0,39,345,0,1.5,roof\n"
                    "B,84410,447410,3,0.4,2.5,5.0,39,345,0,,wall\n")
    return path


MEASURED = {"id": "PS_ID", "x": "E", "y": "N", "z": "H", "sigma_r": "SR", "sigma_a": "SA",
            "sigma_c": "SC", "incidence_deg": "INC", "heading_deg": "HEAD"}


def test_mapped_table_with_measured_sigmas_and_series(tmp_path):
    path = _mapped_csv(tmp_path / "ps.csv")
    ps = read_mapped_table(path, MEASURED, series=SeriesColumns(r"v_(?P<date>\d{8})", "mm"),
                           crs="EPSG:7415")
    expected = radar_covariance([0.3, 0.4], [2.0, 2.5], [4.0, 5.0],
                                jacobian_from_angles([345.0, 345.0], [39.0, 39.0]))
    # ENU → RD New turns the ellipsoid by the meridian convergence (≈ 1°) and scales it
    # by RD's 0.9999 at most: the axes' lengths are kept
    assert np.linalg.eigvalsh(ps.cov) == pytest.approx(np.linalg.eigvalsh(expected), rel=1e-3)
    assert list(ps.extra["sigma_source"]) == ["measured", "measured"]
    assert list(ps.extra["NOTE"]) == ["roof", "wall"] and "SR" not in ps.extra
    assert ps.series.displacement_m[0].tolist() == [0.0, 0.0015]
    assert np.isnan(ps.series.displacement_m[1, 1])  # an empty epoch is missing, not 0


def test_mapped_parquet_with_a_quality_and_height_precision(tmp_path):
    table = pa.table({"PS_ID": ["A", "B"], "LON": [4.91, 4.92], "LAT": [52.34, 52.35],
                      "HGT": [45.0, 50.0], "COH": [0.9, 0.95], "SIGH": [1.0, 2.0]})
    path = tmp_path / "ps.parquet"
    pa_parquet.write_table(table, path)
    ps = read_ps_product(path, "mapped", target_crs="EPSG:7415", sensor="ers",
                         incidence_deg=23.0, heading_deg=193.0,
                         columns={"id": "PS_ID", "lon": "LON", "lat": "LAT", "h": "HGT",
                                  "coherence": "COH", "height_sigma": "SIGH"})
    assert ps.extra["sigma_c_m"].astype(float) == pytest.approx(
        np.array([1.0, 2.0]) / np.sin(np.radians(23.0)), rel=1e-5)
    assert set(ps.extra["sigma_source"]) == {"modelled:coherence;sigma_c:height_sigma"}


@pytest.mark.parametrize("mapping, kwargs, parts", [
    ({**MEASURED, "colour": "NOTE"}, {}, ("unknown key(s) colour",)),
    ({k: v for k, v in MEASURED.items() if k != "z"}, {}, ("missing key(s) z",)),
    ({**MEASURED, "z": "HEIGHT"}, {}, ("missing column(s) HEIGHT", "column mapping")),
    ({k: v for k, v in MEASURED.items() if k != "sigma_c"}, {}, ("sigma_r, sigma_a, sigma_c",)),
    ({"id": "PS_ID", "x": "E", "y": "N", "z": "H", "scr_db": "SR"}, {"sensor": "ers"},
     ("no line of sight",)),
    ({"id": "PS_ID", "x": "E", "y": "N", "z": "H", "scr_db": "SR", "incidence_deg": "INC",
      "heading_deg": "HEAD"}, {}, ("needs the sensor", "--sensor")),
    (MEASURED, {"series": SeriesColumns(r"w_(\d{8})")}, ("no column matches",)),
])
def test_mapped_bad_mappings(tmp_path, mapping, kwargs, parts):
    path = _mapped_csv(tmp_path / "ps.csv")
    with pytest.raises(InputError) as err:
        read_mapped_table(path, mapping, crs="EPSG:7415", **kwargs)
    one_line(err, *parts)


def test_read_ps_product_detects_formats_and_refuses_stray_options(tmp_path):
    path = tmp_path / "table.csv"
    path.write_text("id,x,y,z,sigma_r,sigma_a,sigma_c,incidence_deg,heading_deg\n"
                    "PS1,84400,447400,10,0.15,0.12,1.8,24.2,196.2\n")
    assert detect_format(path) == "pcassoc"
    assert len(read_ps_product(path)) == 1
    with pytest.raises(InputError) as err:
        read_ps_product(path, incidence_deg=30.0)
    one_line(err, "incidence_deg", "do not apply to a pcassoc table")
    with pytest.raises(InputError) as err:
        read_ps_product(path, "shapefile")
    one_line(err, "expected one of auto, pcassoc, depsi, egms, mapped")
    other = tmp_path / "other.csv"
    other.write_text("a,b\n1,2\n")
    with pytest.raises(InputError) as err:
        read_ps_product(other)
    one_line(err, "other.csv", "not a known PS product")
    rows, _ = _egms_rows(np.random.default_rng(5), n=2)
    egms = _write_egms(tmp_path / "egms.csv", rows)
    with pytest.raises(InputError) as err:
        read_ps_product(egms, keep_dss=True)
    one_line(err, "keep_dss", "egms")
