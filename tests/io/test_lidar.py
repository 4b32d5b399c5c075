"""read_lidar against every real LAS/LAZ file in ../shared/data/lidar, and bad inputs."""

from __future__ import annotations

import shutil

import laspy
import numpy as np
import pyproj
import pytest

from conftest import shared_file
from pcassoc import CrsError, InputError, LidarFileError, read_lidar
from pcassoc.geodesy import reproject_points

# expected outcome of read_lidar(file) without a user CRS: "ok", or the error class and a
# piece of its message
EXPECTED = {
    "ahn_amsterdam/ahn_2386_9702.laz": (CrsError, "--lidar-crs"),
    "ahn_amsterdam/ahn_2397_9705.laz": (CrsError, "--lidar-crs"),
    "laspy/1_4_w_evlr.las": "ok",
    "laspy/1_4_w_evlr.laz": "ok",
    "laspy/autzen.las": "ok",
    "laspy/autzen_geo_proj.las": "ok",
    "laspy/autzen_trim.laz": "ok",
    "laspy/extra.laz": (CrsError, "no coordinate system record"),
    "laspy/extrabytes.las": (CrsError, "no coordinate system record"),
    "laspy/file_with_both_wkt_and_geotiff_vlrs.las": "ok",
    "laspy/fullwave.laz": "ok",
    "laspy/plane.laz": (CrsError, "no coordinate system record"),
    "laspy/simple.copc.laz": "ok",
    "laspy/simple.las": (CrsError, "no coordinate system record"),
    "laspy/simple.laz": (CrsError, "no coordinate system record"),
    "laspy/simple1_1.las": (CrsError, "no coordinate system record"),
    "laspy/simple1_3.las": (CrsError, "no coordinate system record"),
    "laspy/test1_4.las": "ok",
    "pdal/1.0_0.las": "ok",
    "pdal/1.2_1.las": "ok",
    "pdal/1.2_2.las": "ok",
    "pdal/autzen-utm.las": "ok",
    "pdal/epsg_4326.las": (CrsError, "geographic"),
    "pdal/las_with_several_extra_byte_bloc.laz": "ok",
    "pdal/mvk-thin.las": "ok",
    "pdal/sample_c.las": (CrsError, "no coordinate system record"),
    "pdal/test_utm17.las": "ok",
    "pdal/warsaw_small.las": (CrsError, "cannot be read"),
}


def test_the_table_covers_every_shared_lidar_file(shared_data):
    present = {str(p.relative_to(shared_data / "lidar"))
               for p in (shared_data / "lidar").glob("*/*.la[sz]")}
    assert present == set(EXPECTED)


@pytest.mark.parametrize("relative", sorted(EXPECTED))
def test_every_shared_file_loads_or_fails_clearly(relative):
    path = shared_file(f"lidar/{relative}")
    expected = EXPECTED[relative]
    if expected == "ok":
        points = read_lidar(path)
        with laspy.open(path) as reader:
            assert len(points) == reader.header.point_count
        assert points.xyz.dtype == np.float64 and np.isfinite(points.xyz).all()
        assert points.crs is not None
    else:
        error, message = expected
        with pytest.raises(error, match=message) as caught:
            read_lidar(path)
        assert str(path) in str(caught.value)
        # with the user's CRS, every file whose only problem is the CRS loads
        if "geographic" not in message:
            assert len(read_lidar(path, crs="EPSG:32610")) > 0


@pytest.mark.parametrize("las, laz", [
    ("laspy/simple.las", "laspy/simple.laz"),
    ("laspy/1_4_w_evlr.las", "laspy/1_4_w_evlr.laz"),
    ("laspy/extrabytes.las", "laspy/extra.laz"),
])
def test_las_and_laz_twins_are_identical(las, laz):
    a = read_lidar(shared_file(f"lidar/{las}"), crs="EPSG:2992")
    b = read_lidar(shared_file(f"lidar/{laz}"), crs="EPSG:2992")
    np.testing.assert_array_equal(a.xyz, b.xyz)
    np.testing.assert_array_equal(a.classification, b.classification)


def test_first_point_of_simple_las():
    points = read_lidar(shared_file("lidar/laspy/simple.las"), crs="EPSG:2992")
    np.testing.assert_allclose(points.xyz[0], [637012.24, 849028.31, 431.66], atol=1e-9)


def test_bounds_come_from_the_data_not_the_header():
    path = shared_file("lidar/laspy/simple1_3.las")
    with laspy.open(path) as reader:
        assert reader.header.mins[0] < -1e8  # the header is wrong
    x = read_lidar(path, crs="EPSG:32610").xyz[:, 0]
    assert x.min() == pytest.approx(-235434.5, abs=1.0)
    assert x.max() == pytest.approx(-234935.8, abs=1.0)


def test_simple_reprojected_to_utm_matches_autzen_utm():
    simple = read_lidar(shared_file("lidar/laspy/simple.las"), crs="EPSG:2992")
    utm = read_lidar(shared_file("lidar/pdal/autzen-utm.las"))
    moved = reproject_points(simple, "EPSG:26910")
    error = np.abs(moved.xyz - utm.xyz).max(axis=0)
    assert error[:2].max() < 0.02, f"horizontal error {error[:2]} m"
    assert error[2] < 0.002, f"vertical error {error[2]} m (z ft -> m)"
    # the datum trap: read as EPSG:2994 (NAD83(HARN)), the offline route to NAD83 is a
    # ballpark (≈ 1 m off): refused, not applied silently
    harn = read_lidar(shared_file("lidar/laspy/simple.las"), crs="EPSG:2994")
    with pytest.raises(CrsError, match="ballpark"):
        reproject_points(harn, "EPSG:26910")


def test_ahn_tiles_with_a_given_crs_merge():
    a = shared_file("lidar/ahn_amsterdam/ahn_2386_9702.laz")
    b = shared_file("lidar/ahn_amsterdam/ahn_2397_9705.laz")
    points = read_lidar([a, b], crs="EPSG:7415")
    assert len(points) == 43536 + 45345
    assert points.tiles == (str(a), str(b))
    np.testing.assert_array_equal(np.bincount(points.tile), [43536, 45345])
    assert points.crs.equals(pyproj.CRS("EPSG:7415"))
    assert set(np.unique(points.classification)) == {1, 2, 6}


def test_classes_bbox_and_sigma_by_class():
    path = shared_file("lidar/ahn_amsterdam/ahn_2386_9702.laz")
    points = read_lidar(path, crs="EPSG:7415", classes=[2, 6],
                        bbox=(119300, 485100, 119325, 485125), sigma_by_class={6: 0.05})
    assert set(np.unique(points.classification)) <= {2, 6}
    assert points.xyz[:, 0].max() <= 119325 and points.xyz[:, 1].min() >= 485100
    np.testing.assert_array_equal(points.sigma_m[points.classification == 6], 0.05)
    np.testing.assert_array_equal(points.sigma_m[points.classification == 2], 0.1)
    with pytest.raises(InputError, match="no points left"):
        read_lidar(path, crs="EPSG:7415", classes=[17])


def test_tiles_in_different_crss_are_an_error():
    a = shared_file("lidar/pdal/autzen-utm.las")
    b = shared_file("lidar/pdal/test_utm17.las")
    with pytest.raises(CrsError, match="different CRSs") as caught:
        read_lidar([a, b])
    assert str(a) in str(caught.value) and str(b) in str(caught.value)


def test_warsaw_with_a_user_crs_loads():
    assert len(read_lidar(shared_file("lidar/pdal/warsaw_small.las"), crs="EPSG:2180")) == 3000


def _write_las(path, n=100, compressed=False):
    header = laspy.LasHeader(point_format=3, version="1.2")
    header.scales = [0.001] * 3
    header.offsets = [1000.0, 2000.0, 0.0]
    header.add_crs(pyproj.CRS("EPSG:28992"))
    las = laspy.LasData(header)
    rng = np.random.default_rng(0)
    las.x = 1000 + rng.random(n) * 10
    las.y = 2000 + rng.random(n) * 10
    las.z = rng.random(n)
    las.classification = np.full(n, 2, np.uint8)
    las.write(path, laz_backend=laspy.LazBackend.Lazrs if compressed else None)
    return path


def test_generated_file_round_trips(tmp_path):
    points = read_lidar(_write_las(tmp_path / "ok.las"))
    assert len(points) == 100 and points.crs.to_epsg() == 28992


@pytest.mark.parametrize("name, content, message", [
    ("notes.las", b"x,y,z\n1,2,3\n", "not a LAS/LAZ file"),
    ("random.laz", bytes(range(256)) * 10, "not a LAS/LAZ file"),
])
def test_not_a_las_file(tmp_path, name, content, message):
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(LidarFileError, match=message) as caught:
        read_lidar(path)
    assert str(path) in str(caught.value)


@pytest.mark.parametrize("compressed", [False, True])
def test_truncated_file(tmp_path, compressed):
    source = _write_las(tmp_path / ("full.laz" if compressed else "full.las"), n=5000,
                        compressed=compressed)
    cut = tmp_path / ("cut.laz" if compressed else "cut.las")
    data = source.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(LidarFileError) as caught:
        read_lidar(cut)
    assert str(cut) in str(caught.value)


def test_empty_tile_and_missing_file(tmp_path):
    empty = _write_las(tmp_path / "empty.las", n=0)
    with pytest.raises(LidarFileError, match="contains no points"):
        read_lidar(empty)
    with pytest.raises(LidarFileError, match="no such file"):
        read_lidar(tmp_path / "absent.laz")


def test_copc_reads_as_plain_laz():
    copc = read_lidar(shared_file("lidar/laspy/simple.copc.laz"))
    plain = read_lidar(shared_file("lidar/laspy/simple.las"), crs="EPSG:2992")
    assert len(copc) == len(plain)
    # COPC reorders points into its octree: compare as sorted sets
    order_a = np.lexsort(copc.xyz.T)
    order_b = np.lexsort(plain.xyz.T)
    np.testing.assert_allclose(copc.xyz[order_a], plain.xyz[order_b], atol=1e-6)
