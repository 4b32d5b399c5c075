"""pcassoc.sar.ps_table: positioned-scatterer tables (CSV / Parquet) to Scatterers."""

from __future__ import annotations

import csv
import dataclasses

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pa_parquet
import pyproj
import pytest

from conftest import one_line
from pcassoc.errors import CrsError, InputError
from pcassoc.export.scatterers import write_scatterers_csv
from pcassoc.geodesy.crs import transformer
from pcassoc.geodesy.ecef import ecef_to_geodetic, geodetic_to_ecef
from pcassoc.geodesy.enu import enu_rotation
from pcassoc.sar.ps_table import read_ps_table
from pcassoc.sar.covariance import jacobian_from_angles, radar_covariance
from pcassoc.sar.position_table import PositionedScatterers
from pcassoc.types import COV6_COLUMNS, COV6_TERMS

COV_HEADER = ["id", "x", "y", "z", *COV6_COLUMNS, "name"]
COV_ROWS = [
    ["007", "85000.5", "447000.25", "3.5", "0.04", "0.01", "0.002", "0.09", "-0.003", "1.2",
     "nave"],
    ["PS2", "85010", "447020", "12", "0.5", "0", "0", "0.5", "0", "0.5", "tower"],
    ["PS3", "85020", "447040", "0", "1", "0.2", "0.1", "2", "0.3", "3", ""],
]
RADAR_HEADER = ["id", "x", "y", "z", "sigma_r", "sigma_a", "sigma_c", "incidence_deg",
                "heading_deg", "look"]
RADAR_ROWS = [
    ["a", "0", "0", "0", "0.15", "0.12", "1.8", "24.2", "196.2", "right"],
    ["b", "1", "2", "3", "0.12", "0.12", "1.8", "41.0", "350.0", " Left"],
    ["c", "4", "5", "6", "0.2", "0.1", "0.5", "33.0", "10.0", "RIGHT"],
]


def write_csv(path, header, rows):
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(header)
        writer.writerows(rows)
    return path


def cov_from_rows(rows, start=4):
    values = np.array([[float(v) for v in row[start:start + 6]] for row in rows])
    cov = np.empty((len(rows), 3, 3))
    for k, (i, j) in enumerate(COV6_TERMS):
        cov[:, i, j] = cov[:, j, i] = values[:, k]
    return cov


def sample_covariance_check(mean, cov, draw, move, rng, n=200_000, tolerance=0.02):
    """Draw n samples of N(mean, cov) with ``draw``, map them with ``move`` and compare
    their covariance with ``cov`` (relative Frobenius norm)."""
    samples = move(draw(n, rng))
    sampled = np.cov(samples, rowvar=False)
    assert np.linalg.norm(sampled - cov) / np.linalg.norm(cov) < tolerance
    np.testing.assert_allclose(samples.mean(axis=0), mean, atol=0.05)


# --- the two covariance forms -------------------------------------------------------------

def test_cov6_form_is_read_as_is_with_extra_columns(tmp_path):
    path = write_csv(tmp_path / "ps.csv", COV_HEADER, COV_ROWS)
    ps = read_ps_table(path, crs="EPSG:28992", target_crs="EPSG:28992")
    assert ps.ids == ("007", "PS2", "PS3")
    np.testing.assert_array_equal(ps.xyz, [[85000.5, 447000.25, 3.5], [85010, 447020, 12],
                                           [85020, 447040, 0]])
    np.testing.assert_array_equal(ps.cov, cov_from_rows(COV_ROWS))
    assert ps.look is None
    assert list(ps.extra) == ["name"] and ps.extra["name"].tolist() == ["nave", "tower", ""]
    assert ps.crs.equals(pyproj.CRS("EPSG:28992")) and ps.source == str(path)


def test_crs_defaults_to_the_target(tmp_path):
    path = write_csv(tmp_path / "ps.txt", COV_HEADER, COV_ROWS)
    ps = read_ps_table(path, target_crs="EPSG:28992")
    assert ps.crs.equals(pyproj.CRS("EPSG:28992"))
    np.testing.assert_array_equal(ps.cov, cov_from_rows(COV_ROWS))


def test_sigma_form_is_table_i(tmp_path):
    path = write_csv(tmp_path / "ps.csv", RADAR_HEADER, RADAR_ROWS)
    ps = read_ps_table(path)  # no CRS: x, y, z are east, north, up
    values = np.array([[float(v) for v in row[4:9]] for row in RADAR_ROWS])
    sigma, incidence, heading = values[:, :3], values[:, 3], values[:, 4]
    jacobian = jacobian_from_angles(heading, incidence, "right")
    jacobian[1] = jacobian_from_angles(heading[1], incidence[1], "left")[0]
    expected = jacobian @ (sigma[:, :, None] ** 2 * np.eye(3)) @ np.swapaxes(jacobian, 1, 2)
    np.testing.assert_allclose(ps.cov, expected, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(ps.cov, radar_covariance(*sigma.T, jacobian), rtol=1e-12)
    np.testing.assert_allclose(ps.look, jacobian[:, :, 0], atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(ps.look, axis=1), 1.0)
    assert (ps.look[:, 2] < 0).all()  # from the sensor down to the target
    assert ps.extra == {} and ps.crs is None


def test_sigma_columns_with_m_suffix_and_default_right_look(tmp_path):
    header = [name + "_m" if name.startswith("sigma") else name for name in RADAR_HEADER[:-1]]
    path = write_csv(tmp_path / "ps.csv", header, [row[:-1] for row in RADAR_ROWS])
    ps = read_ps_table(path)
    right = jacobian_from_angles([196.2, 350.0, 10.0], [24.2, 41.0, 33.0], "right")
    np.testing.assert_allclose(ps.look, right[:, :, 0], atol=1e-15)


def test_look_in_a_projected_crs_turns_by_the_meridian_convergence(tmp_path):
    # Zeeland, 1.8° west of Amersfoort: grid north of RD New is ≈ 1.4° off true north
    rows = [["a", "30000", "390000", "2", "0.15", "0.12", "1.8", "24.2", "196.2", "right"]]
    path = write_csv(tmp_path / "ps.csv", RADAR_HEADER, rows)
    ps = read_ps_table(path, crs="EPSG:28992", target_crs="EPSG:28992")
    enu = jacobian_from_angles(196.2, 24.2)[0, :, 0]
    turn = np.degrees(np.arctan2(ps.look[0, 0], ps.look[0, 1]) - np.arctan2(enu[0], enu[1]))
    to_bessel = transformer(pyproj.CRS("EPSG:28992"), pyproj.CRS("EPSG:4289"))
    lon, lat = to_bessel.transform(30000, 390000)
    convergence = pyproj.Proj("EPSG:28992").get_factors(lon, lat).meridian_convergence
    assert abs(convergence) > 1.0
    assert abs(abs(turn) - abs(convergence)) < 1e-3
    assert abs(ps.look[0, 2] - enu[2]) < 1e-4  # RD scale k ≈ 1 + 3e-5: horizontal grows
    # the ellipsoid keeps its shape (RD's scale differs from 1 by < 1e-4)
    cov_enu = radar_covariance(0.15, 0.12, 1.8, jacobian_from_angles(196.2, 24.2))
    np.testing.assert_allclose(np.linalg.eigvalsh(ps.cov), np.linalg.eigvalsh(cov_enu), rtol=5e-4)


# --- frames ---------------------------------------------------------------------------

LONLAT_ROWS = [  # Delft (the paper's church), Groningen, Maastricht
    ["delft", "4.3571", "52.0116", "48.0", "0.15", "0.12", "1.8", "24.2", "196.2", "right"],
    ["groningen", "6.5665", "53.2194", "45.0", "0.12", "0.12", "1.8", "38.0", "345.0", "left"],
    ["maastricht", "5.6909", "50.8514", "90.0", "0.2", "0.16", "2.4", "30.0", "15.0", "right"],
]
LONLAT_HEADER = ["id", "lon", "lat", "h", *RADAR_HEADER[4:]]


def test_lon_lat_h_to_rd_nap_matches_sampling(tmp_path):
    path = write_csv(tmp_path / "ps.csv", LONLAT_HEADER, LONLAT_ROWS)
    ps = read_ps_table(path, target_crs="EPSG:7415")
    assert ps.crs.equals(pyproj.CRS("EPSG:7415"))
    to_rd = transformer(pyproj.CRS("EPSG:4979"), pyproj.CRS("EPSG:7415"))
    rng = np.random.default_rng(7415)
    for i, row in enumerate(LONLAT_ROWS):
        lon, lat, h, s_r, s_a, s_c, incidence, heading = map(float, row[1:9])
        jacobian = jacobian_from_angles(heading, incidence, row[9])
        cov_enu = radar_covariance(s_r, s_a, s_c, jacobian)[0]
        np.testing.assert_allclose(ps.xyz[i], to_rd.transform(lon, lat, h), atol=1e-6)
        origin = geodetic_to_ecef(lon, lat, h)[0]
        rotation = enu_rotation(lon, lat)[0]  # ECEF -> ENU

        def to_target(enu):  # ENU offsets (m) at the point -> RD New + NAP, exactly
            g_lon, g_lat, g_h = ecef_to_geodetic(origin + enu @ rotation)
            return np.column_stack(to_rd.transform(g_lon, g_lat, g_h))

        sample_covariance_check(
            ps.xyz[i], ps.cov[i],
            lambda n, rng: rng.multivariate_normal(np.zeros(3), cov_enu, size=n),
            to_target, rng)
        # the exact linearisation (ENU -> ECEF -> RD New + NAP) agrees to 1e-4
        exact = np.column_stack([(to_target(step[None]) - to_target(-step[None]))[0] / 2
                                 for step in np.eye(3)])
        np.testing.assert_allclose(ps.cov[i], exact @ cov_enu @ exact.T, rtol=0,
                                   atol=1e-4 * np.abs(cov_enu).max())
        # the line of sight: a point 10 m further along it, transformed
        ahead = to_target(10.0 * jacobian[0, :, 0][None])[0] - ps.xyz[i]
        np.testing.assert_allclose(ps.look[i], ahead / np.linalg.norm(ahead), atol=1e-5)


def test_lon_lat_h_with_enu_covariance_equals_sigma_form(tmp_path):
    radar = read_ps_table(write_csv(tmp_path / "radar.csv", LONLAT_HEADER, LONLAT_ROWS),
                          target_crs="EPSG:7415")
    rows = []
    for row in LONLAT_ROWS:
        s_r, s_a, s_c, incidence, heading = map(float, row[4:9])
        cov = radar_covariance(s_r, s_a, s_c, jacobian_from_angles(heading, incidence, row[9]))[0]
        rows.append(row[:4] + [repr(float(cov[i, j])) for i, j in COV6_TERMS])
    enu = read_ps_table(write_csv(tmp_path / "enu.csv", ["id", "lon", "lat", "h", *COV6_COLUMNS],
                                  rows), crs="EPSG:4326", target_crs="EPSG:7415")
    np.testing.assert_allclose(enu.xyz, radar.xyz, atol=1e-9)
    np.testing.assert_allclose(enu.cov, radar.cov, rtol=1e-9, atol=1e-15)
    assert enu.look is None


def test_projected_to_projected_covariance_matches_sampling(tmp_path):
    path = write_csv(tmp_path / "ps.csv", COV_HEADER, COV_ROWS)
    source, target = "EPSG:7415", "EPSG:25831+5709"  # RD New + NAP -> UTM 31N + NAP
    ps = read_ps_table(path, crs=source, target_crs=target)
    move = transformer(pyproj.CRS(source), pyproj.CRS(target))
    rng = np.random.default_rng(31)
    for i, cov in enumerate(cov_from_rows(COV_ROWS)):
        mean = np.array([float(v) for v in COV_ROWS[i][1:4]])
        np.testing.assert_allclose(ps.xyz[i], move.transform(*mean), atol=1e-6)
        sample_covariance_check(
            ps.xyz[i], ps.cov[i],
            lambda n, rng: rng.multivariate_normal(mean, cov, size=n),
            lambda xyz: np.column_stack(move.transform(*xyz.T)), rng)
        # UTM and RD axes differ by a rotation of ≈ 2.5° here: the terms must not be copied
    assert not np.allclose(ps.cov, cov_from_rows(COV_ROWS), rtol=1e-3)


def test_jacobians_shared_within_a_cell_match_per_scatterer_ones(tmp_path):
    # COV_ROWS lie within one 100 m cell: one Jacobian serves all three
    together = read_ps_table(write_csv(tmp_path / "all.csv", COV_HEADER, COV_ROWS),
                             crs="EPSG:7415", target_crs="EPSG:25831+5709")
    for i, row in enumerate(COV_ROWS):
        alone = read_ps_table(write_csv(tmp_path / f"{i}.csv", COV_HEADER, [row]),
                              crs="EPSG:7415", target_crs="EPSG:25831+5709")
        np.testing.assert_allclose(together.cov[i], alone.cov[0], rtol=0,
                                   atol=1e-5 * np.abs(alone.cov[0]).max())
        np.testing.assert_array_equal(together.xyz[i], alone.xyz[0])


# --- formats --------------------------------------------------------------------------

def test_parquet_equals_csv(tmp_path):
    header = RADAR_HEADER + ["note"]
    rows = [row + [f"n{i}"] for i, row in enumerate(RADAR_ROWS)]
    from_csv = read_ps_table(write_csv(tmp_path / "ps.csv", header, rows), crs="EPSG:28992")
    columns = {name: [row[k] for row in rows] for k, name in enumerate(header)}
    table = pa.table({name: (values if name in ("id", "look", "note")
                             else [float(v) for v in values])
                      for name, values in columns.items()})
    pa_parquet.write_table(table, tmp_path / "ps.parquet")
    from_parquet = read_ps_table(tmp_path / "ps.parquet", crs="EPSG:28992")
    assert from_parquet.ids == from_csv.ids
    for name in ("xyz", "cov", "look"):
        np.testing.assert_array_equal(getattr(from_parquet, name), getattr(from_csv, name))
    assert from_parquet.extra["note"].tolist() == from_csv.extra["note"].tolist()


def test_parquet_integer_ids_and_numeric_extra_become_text(tmp_path):
    table = pa.table({"id": [10, 11], "x": [1.0, 2.0], "y": [3.0, 4.0], "z": [0, 1],
                      **{name: [1.0, 1.0] if name in ("cxx", "cyy", "czz") else [0.0, 0.0]
                         for name in COV6_COLUMNS},
                      "scr_db": [13.5, None]})
    pa_parquet.write_table(table, tmp_path / "ps.pq")
    ps = read_ps_table(tmp_path / "ps.pq")
    assert ps.ids == ("10", "11")
    assert ps.extra["scr_db"].tolist() == ["13.5", ""]
    np.testing.assert_array_equal(ps.cov, np.broadcast_to(np.eye(3), (2, 3, 3)))


def _positioned(n, rng, **geometry):
    axes = rng.normal(size=(n, 3, 3))
    return PositionedScatterers(
        ids=[f"PS{i}" for i in range(n)],
        xyz=np.array([85000.0, 447000.0, 2.0]) + rng.normal(size=(n, 3)) * 10,
        cov=axes @ np.swapaxes(axes, 1, 2) + 0.01 * np.eye(3), crs=pyproj.CRS("EPSG:7415"),
        line=np.arange(n) + 0.5, pixel=np.arange(n) * 2.0,
        azimuth_time=np.array(["2007-02-21T21:34:56.123456"] * n, dtype="datetime64[ns]"),
        slant_range_m=np.full(n, 850_000.0), range_shift_m={"troposphere": np.full(n, 2.4)},
        azimuth_shift_m={"bistatic": np.full(n, -0.1)},
        extra={"scr_db": [str(13 + 2 * i) for i in range(n)]}, **geometry)


def test_position_output_reads_back(tmp_path):
    positioned = _positioned(4, np.random.default_rng(3))
    path = write_scatterers_csv(positioned, tmp_path / "scatterers.csv")
    ps = read_ps_table(path, crs="EPSG:7415", target_crs="EPSG:7415")
    assert ps.ids == tuple(positioned.ids)
    np.testing.assert_allclose(ps.xyz, positioned.xyz, atol=5e-5)
    np.testing.assert_allclose(ps.cov, positioned.cov, rtol=1e-7)
    assert set(ps.extra) == {"line", "pixel", "azimuth_time", "slant_range_m",
                             "range_troposphere_m", "azimuth_bistatic_m", "scr_db"}
    assert ps.extra["scr_db"].tolist() == ["13", "15", "17", "19"]
    assert ps.extra["azimuth_time"][0].startswith("2007-02-21T21:34:56.123456")
    assert ps.look is None


def test_a_skipped_correction_is_written_on_every_row(tmp_path):
    positioned = dataclasses.replace(_positioned(3, np.random.default_rng(5)), skipped={
        "bistatic": "rank, pri not in the product metadata"})
    path = write_scatterers_csv(positioned, tmp_path / "scatterers.csv")
    ps = read_ps_table(path, crs="EPSG:7415", target_crs="EPSG:7415")
    assert ps.extra["skipped_corrections"].tolist() == [
        "bistatic: rank, pri not in the product metadata"] * 3
    # nothing skipped: no such column
    plain = write_scatterers_csv(_positioned(3, np.random.default_rng(5)), tmp_path / "p.csv")
    assert "skipped_corrections" not in plain.read_text().splitlines()[0]


def test_position_output_with_geometry_gives_the_line_of_sight(tmp_path):
    n = 4
    positioned = _positioned(n, np.random.default_rng(4), incidence_deg=np.full(n, 24.2),
                             heading_deg=np.full(n, 196.2), look_side="right")
    path = write_scatterers_csv(positioned, tmp_path / "scatterers.csv")
    ps = read_ps_table(path, crs="EPSG:7415", target_crs="EPSG:7415")
    np.testing.assert_allclose(ps.cov, positioned.cov, rtol=1e-7)  # cxx … czz, as written
    assert not {"incidence_deg", "heading_deg", "look"} & set(ps.extra)
    np.testing.assert_allclose(np.linalg.norm(ps.look, axis=1), 1.0)
    # true-north heading, seen in RD's grid axes: turned by the meridian convergence (≈ 0.6°)
    enu = jacobian_from_angles(196.2, 24.2)[0, :, 0]
    turn = np.degrees(np.arccos(np.clip(ps.look @ enu, -1, 1)))
    assert ((turn > 0.3) & (turn < 1.0)).all()
    # the same table in UTM 31N + NAP: positions, covariances and look all move
    utm = read_ps_table(path, crs="EPSG:7415", target_crs="EPSG:25831+5709")
    assert utm.crs.equals(pyproj.CRS("EPSG:25831+5709"))
    np.testing.assert_allclose(np.linalg.eigvalsh(utm.cov), np.linalg.eigvalsh(ps.cov),
                               rtol=1e-3)
    assert not np.allclose(utm.look, ps.look, atol=1e-3)


# --- bad inputs -------------------------------------------------------------------------

def _cov_rows(**changes):
    """COV_ROWS with {(row, column): value} changes, row 0 = the first data row."""
    rows = [list(row) for row in COV_ROWS]
    for (row, column), value in changes.get("cells", {}).items():
        rows[row][COV_HEADER.index(column)] = value
    return rows


def _radar_rows(cells):
    rows = [list(row) for row in RADAR_ROWS]
    for (row, column), value in cells.items():
        rows[row][RADAR_HEADER.index(column)] = value
    return rows


BAD_COV_CELLS = [
    ({(1, "x"): "abc"}, ("row 3, column x", "'abc'")),
    ({(0, "y"): ""}, ("row 2, column y", "expected a number")),
    ({(2, "z"): "nan"}, ("row 4, column z", "finite")),
    ({(1, "cxx"): "inf"}, ("row 3, column cxx", "finite")),
    ({(2, "id"): "007"}, ("row 4, column id", "duplicate id '007'", "first at row 2")),
    ({(1, "id"): ""}, ("row 3, column id", "empty id")),
    ({(1, "czz"): "0"}, ("row 3, column cxx, cxy, cxz, cyy, cyz, czz", "positive definite")),
    ({(2, "cxy"): "5"}, ("row 4, column cxx", "positive definite", "smallest eigenvalue -")),
]


@pytest.mark.parametrize("cells, parts", BAD_COV_CELLS)
def test_bad_values_name_row_and_column(tmp_path, cells, parts):
    path = write_csv(tmp_path / "ps.csv", COV_HEADER, _cov_rows(cells=cells))
    with pytest.raises(InputError) as err:
        read_ps_table(path)
    one_line(err, str(path), *parts)


BAD_RADAR_CELLS = [
    ({(1, "sigma_c"): "0"}, ("row 3, column sigma_c", "> 0 m")),
    ({(0, "sigma_r"): "-0.1"}, ("row 2, column sigma_r", "> 0 m")),
    ({(2, "incidence_deg"): "0"}, ("row 4, column incidence_deg", "(0, 90)")),
    ({(0, "incidence_deg"): "95"}, ("row 2, column incidence_deg", "(0, 90)")),
    ({(1, "heading_deg"): "n/a"}, ("row 3, column heading_deg", "'n/a'")),
    ({(1, "look"): "up"}, ("row 3, column look", "right or left", "'up'")),
]


@pytest.mark.parametrize("cells, parts", BAD_RADAR_CELLS)
def test_bad_radar_values_name_row_and_column(tmp_path, cells, parts):
    path = write_csv(tmp_path / "ps.csv", RADAR_HEADER, _radar_rows(cells))
    with pytest.raises(InputError) as err:
        read_ps_table(path)
    one_line(err, str(path), *parts)


@pytest.mark.parametrize("header, parts", [
    ([n for n in COV_HEADER if n != "czz"], ("missing column(s) czz", "expected id, x, y, z")),
    ([n for n in COV_HEADER if n != "id"], ("missing column(s) id",)),
    ([n for n in COV_HEADER if n != "z"], ("missing column(s) z", "lon, lat, h")),
    ([n for n in COV_HEADER if not n.startswith("c")], ("missing column(s) cxx", "sigma_r")),
])
def test_missing_columns_are_listed(tmp_path, header, parts):
    rows = [[v for name, v in zip(COV_HEADER, row) if name in header] for row in COV_ROWS]
    path = write_csv(tmp_path / "ps.csv", header, rows)
    with pytest.raises(InputError) as err:
        read_ps_table(path)
    one_line(err, str(path), *parts)


def test_sigmas_without_angles_are_missing_columns(tmp_path):
    header = RADAR_HEADER[:7]
    path = write_csv(tmp_path / "ps.csv", header, [row[:7] for row in RADAR_ROWS])
    with pytest.raises(InputError) as err:
        read_ps_table(path)
    one_line(err, "missing column(s) incidence_deg, heading_deg")


@pytest.mark.parametrize("content, parts", [
    ("", ("the file is empty", "header row")),
    (",".join(COV_HEADER) + "\n", ("the table has no rows",)),
    (",".join(COV_HEADER) + "\n" + ",".join(COV_ROWS[0]) + "\n1,2,3\n",
     ("row 3", "expected 11 fields", "got 3")),
    ("id,x,y,z,x\n", ("row 1", "x appear more than once")),
    ("id,x,y,z,lon,lat,h,cxx,cxy,cxz,cyy,cyz,czz\n", ("both x, y, z and lon, lat, h",)),
    ("id,x,y,z,sigma_r,sigma_r_m,sigma_a,sigma_c,incidence_deg,heading_deg\n",
     ("both sigma_r and sigma_r_m",)),
])
def test_bad_files(tmp_path, content, parts):
    path = tmp_path / "ps.csv"
    path.write_text(content)
    with pytest.raises(InputError) as err:
        read_ps_table(path)
    one_line(err, str(path), *parts)


def test_unknown_format_and_missing_file(tmp_path):
    with pytest.raises(InputError) as err:
        read_ps_table(tmp_path / "ps.xlsx")
    one_line(err, "unknown table format '.xlsx'", "Parquet")
    with pytest.raises(InputError) as err:
        read_ps_table(tmp_path / "absent.csv")
    one_line(err, "absent.csv: no such file")
    (tmp_path / "junk.parquet").write_text("not parquet")
    with pytest.raises(InputError) as err:
        read_ps_table(tmp_path / "junk.parquet")
    one_line(err, "not a readable Parquet table")


def test_parquet_rows_count_from_one(tmp_path):
    table = pa.table({"id": ["a", "b"], "x": ["1", "oops"], "y": [0.0, 0.0], "z": [0.0, None],
                      **{name: [1.0, 1.0] for name in COV6_COLUMNS}})
    pa_parquet.write_table(table, tmp_path / "ps.parquet")
    with pytest.raises(InputError) as err:
        read_ps_table(tmp_path / "ps.parquet")
    one_line(err, "row 2, column x", "'oops'")


def test_rd_coordinates_declared_geographic(tmp_path):
    path = write_csv(tmp_path / "ps.csv", COV_HEADER, COV_ROWS)
    with pytest.raises(CrsError) as err:
        read_ps_table(path, crs="EPSG:4326", target_crs="EPSG:7415")
    one_line(err, str(path), "row 2, column y", "447000.25 is not a latitude",
             "projected")


def test_coordinates_the_transformation_cannot_hold(tmp_path):
    rows = [list(row) for row in LONLAT_ROWS]
    rows[1][1:3] = ["100.0", "10.0"]  # Thailand: outside the RDNAPTRANS grids
    path = write_csv(tmp_path / "ps.csv", LONLAT_HEADER, rows)
    with pytest.raises(CrsError) as err:
        read_ps_table(path, target_crs="EPSG:7415")
    one_line(err, str(path), "row 3, column lon, lat, h", "cannot be transformed")


@pytest.mark.parametrize("kwargs, parts", [
    ({"crs": "EPSG:28992", "target_crs": "EPSG:4326"}, ("geographic", "target_crs")),
    ({"crs": "EPSG:4326"}, ("geographic", "target_crs")),
    ({"crs": "EPSG:28992", "target_crs": "EPSG:4978"}, ("not projected",)),
    ({"crs": "EPSG:28992", "target_crs": "EPSG:7415"}, ("height datum is unknown",)),
    ({"target_crs": "not a crs"}, ("not a CRS pyproj understands",)),
])
def test_unusable_crs(tmp_path, kwargs, parts):
    rows = [list(row) for row in COV_ROWS]
    if kwargs.get("crs") == "EPSG:4326":
        for row in rows:
            row[1:3] = ["4.36", "52.0"]
    path = write_csv(tmp_path / "ps.csv", COV_HEADER, rows)
    with pytest.raises(CrsError) as err:
        read_ps_table(path, **kwargs)
    one_line(err, str(path), *parts)


def test_lon_lat_columns_with_a_projected_crs(tmp_path):
    path = write_csv(tmp_path / "ps.csv", LONLAT_HEADER, LONLAT_ROWS)
    with pytest.raises(CrsError) as err:
        read_ps_table(path, crs="EPSG:28992")
    one_line(err, "lon, lat, h columns need a geographic CRS")


# --- size -------------------------------------------------------------------------------

def test_a_large_table_reads_vectorised(tmp_path):
    n = 200_000
    rng = np.random.default_rng(0)
    data = {"id": np.char.add("PS", np.arange(n).astype(str)),
            "lon": 4.3 + rng.random(n) * 0.1, "lat": 52.0 + rng.random(n) * 0.1,
            "h": rng.random(n) * 50, "sigma_r_m": np.full(n, 0.15), "sigma_a_m": np.full(n, 0.12),
            "sigma_c_m": np.full(n, 1.8), "incidence_deg": np.full(n, 24.2),
            "heading_deg": np.full(n, 196.2)}
    pa_parquet.write_table(pa.table(data), tmp_path / "big.parquet")
    ps = read_ps_table(tmp_path / "big.parquet", target_crs="EPSG:7415")
    assert len(ps) == n and np.isfinite(ps.cov).all() and ps.ids[-1] == f"PS{n - 1}"


# --- displacement series ----------------------------------------------------------------

def test_displacement_columns_become_the_series(tmp_path):
    header = COV_HEADER + ["d_20070221", "d_20061004"]  # out of date order on purpose
    rows = [row + values for row, values in zip(COV_ROWS, [["0", "-0.002"], ["0", ""],
                                                           ["0.0015", "0.003"]])]
    ps = read_ps_table(write_csv(tmp_path / "ps.csv", header, rows))
    assert ps.series.dates.tolist() == [np.datetime64("2006-10-04"),
                                        np.datetime64("2007-02-21")]
    np.testing.assert_array_equal(ps.series.displacement_m,
                                  [[-0.002, 0.0], [np.nan, 0.0], [0.003, 0.0015]])
    assert "d_20070221" not in ps.extra and "name" in ps.extra
    assert read_ps_table(write_csv(tmp_path / "plain.csv", COV_HEADER, COV_ROWS)).series is None


@pytest.mark.parametrize("column, value, parts", [
    ("d_20071341", "0.001", ("d_20071341", "YYYYMMDD")),
    ("d_20070221", "abc", ("row 2", "d_20070221")),
])
def test_bad_displacement_columns(tmp_path, column, value, parts):
    rows = [row + [value] for row in COV_ROWS]
    path = write_csv(tmp_path / "ps.csv", COV_HEADER + [column], rows)
    with pytest.raises(InputError) as err:
        read_ps_table(path)
    one_line(err, str(path), *parts)
