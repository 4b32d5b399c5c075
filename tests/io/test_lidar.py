"""read_lidar against every real LAS/LAZ file in ../shared/data/lidar, and bad inputs;
reproject_points against a file pair holding the same points in two CRSs."""

from __future__ import annotations

import doctest
import logging
import struct
from typing import NamedTuple

import laspy
import numpy as np
import pyproj
import pytest

import pcassoc.geodesy.reproject
import pcassoc.io.lidar
from conftest import shared_file
from pcassoc import CrsError, InputError, LidarFileError, Points
from pcassoc.geodesy.reproject import reproject_points
from pcassoc.io import read_lidar


class Case(NamedTuple):
    """Expected outcome of reading one shared file."""

    n_points: int
    declared: str | None  # a piece of the CRS name the file declares; None: no usable CRS
    error: tuple[type, str] | None = None  # (class, regex) raised without a user CRS
    crs: str | None = None  # the CRS to pass so that it loads (None: it cannot load)
    header_lies: bool = False  # its points lie outside its header's bounds


NO_CRS = (CrsError, r"has no CRS record.*--lidar-crs")
NO_EPSG = (CrsError, r"names no EPSG CRS.*--lidar-crs")

# Every LAS/LAZ file in ../shared/data/lidar, with what read_lidar must do with it.
SHARED_FILES = {
    "ahn_amsterdam/ahn_2386_9702.laz": Case(43536, None, NO_CRS, "EPSG:7415"),
    "ahn_amsterdam/ahn_2397_9705.laz": Case(45345, None, NO_CRS, "EPSG:7415"),
    "laspy/1_4_w_evlr.las": Case(1000, "New Mexico Central (ftUS)"),
    "laspy/1_4_w_evlr.laz": Case(1000, "New Mexico Central (ftUS)"),
    "laspy/autzen.las": Case(106, "Oregon GIC Lambert (ft)"),
    "laspy/autzen_geo_proj.las": Case(106, "Oregon GIC Lambert (ft)"),
    "laspy/autzen_trim.laz": Case(110000, "NAD_1983_HARN_Lambert_Conformal_Conic"),
    "laspy/extra.laz": Case(1065, None, NO_CRS, "EPSG:2992"),
    "laspy/extrabytes.las": Case(1065, None, NO_CRS, "EPSG:2992"),
    # both records present: the WKT wins
    "laspy/file_with_both_wkt_and_geotiff_vlrs.las": Case(25408, "NAD83_2011_Nebraska_ft"),
    "laspy/fullwave.laz": Case(10750, "WGS 84 / UTM zone 23S"),
    # user-defined GeoTIFF keys (their parameters are those of RGF93 / CC45)
    "laspy/plane.laz": Case(28185, None, NO_EPSG, "EPSG:3945"),
    # compound WKT, kept as the file gives it (it says metres, but the values are the
    # feet of simple.las: a wrong record pcassoc cannot detect)
    "laspy/simple.copc.laz": Case(1065, "NAD83 / Oregon LCC (m) + NAVD88 height (ftUS)"),
    "laspy/simple.las": Case(1065, None, NO_CRS, "EPSG:2992"),
    "laspy/simple.laz": Case(1065, None, NO_CRS, "EPSG:2992"),
    "laspy/simple1_1.las": Case(1065, None, NO_CRS, "EPSG:2992"),
    # its GeoTIFF keys put 32632 in the unit key: no EPSG CRS; the true CRS is unknown;
    # its header bounds are 1000 times the data's
    "laspy/simple1_3.las": Case(999, None, NO_EPSG, "EPSG:32632", header_lies=True),
    "laspy/test1_4.las": Case(1000, "New Mexico Central (ftUS)"),
    "pdal/1.0_0.las": Case(1, "NAD83 / UTM zone 15N"),
    "pdal/1.2_1.las": Case(1, "NAD83 / UTM zone 15N"),
    "pdal/1.2_2.las": Case(1, "NAD83 / UTM zone 15N"),
    "pdal/autzen-utm.las": Case(1065, "NAD83 / UTM zone 10N"),
    "pdal/epsg_4326.las": Case(5380, "WGS 84", (CrsError, "geographic CRS"), None),
    "pdal/las_with_several_extra_byte_bloc.laz": Case(697721, "RGF93 / Lambert-93"),
    "pdal/mvk-thin.las": Case(6280, "NAD83 / Mississippi West"),
    # no CRS record and the true CRS is unknown: any projected CRS lets it load
    "pdal/sample_c.las": Case(14408, None, NO_CRS, "EPSG:32610"),
    "pdal/test_utm17.las": Case(10, "WGS 84 / UTM zone 17N"),
    # a WKT record holding just "''"
    "pdal/warsaw_small.las": Case(3000, None, (CrsError, r"CRS is unreadable.*--lidar-crs"),
                                  "EPSG:2180"),
}


def test_the_table_covers_every_shared_lidar_file(shared_data):
    present = {p.relative_to(shared_data / "lidar").as_posix()
               for p in (shared_data / "lidar").glob("*/*.la[sz]")}
    assert present == set(SHARED_FILES)


@pytest.mark.parametrize("relative", sorted(SHARED_FILES))
def test_every_shared_file_loads_or_fails_clearly(relative):
    path = shared_file(f"lidar/{relative}")
    case = SHARED_FILES[relative]
    if case.error is None:
        points = read_lidar(path)
        assert case.declared in points.crs.name
    else:
        error, message = case.error
        with pytest.raises(error, match=message) as caught:
            read_lidar(path)
        assert str(path) in str(caught.value)
        if case.crs is None:
            return
        if case.header_lies:
            with pytest.raises(LidarFileError, match="beyond the header's") as caught:
                read_lidar(path, crs=case.crs)
            assert str(path) in str(caught.value)
        points = read_lidar(path, crs=case.crs, check_header_bounds=not case.header_lies)
        assert points.crs.equals(pyproj.CRS(case.crs))
    assert len(points) == case.n_points
    assert points.xyz.dtype == np.float64 and np.isfinite(points.xyz).all()
    assert points.classification.dtype == np.uint8
    np.testing.assert_array_equal(points.tile, 0)
    assert points.tiles == (str(path),)
    np.testing.assert_array_equal(points.sigma_m, 0.1)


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
    points = read_lidar(shared_file("lidar/laspy/simple.las"), crs="EPSG:2992",
                        spatial_sort=False)
    np.testing.assert_allclose(points.xyz[0], [637012.24, 849028.31, 431.66], rtol=0,
                               atol=1e-9)


def test_a_lying_header_is_refused_and_read_on_request():
    path = shared_file("lidar/laspy/simple1_3.las")
    with laspy.open(path) as reader:
        assert reader.header.mins[0] < -1e8  # the header is wrong by a factor 1000
    # tiles are selected by their headers: a wrong one is an error naming the bound
    with pytest.raises(LidarFileError, match=r"x = -234935\.841, beyond the header's "
                       r"xmax = -234935841\.0.*check_header_bounds=False") as caught:
        read_lidar(path, crs="EPSG:32632")
    assert str(path) in str(caught.value)
    x = read_lidar(path, crs="EPSG:32632", check_header_bounds=False).xyz[:, 0]
    assert x.min() == pytest.approx(-235434.5, abs=0.1)
    assert x.max() == pytest.approx(-234935.8, abs=0.1)


def test_a_feet_crs_keeps_feet():
    points = read_lidar(shared_file("lidar/laspy/1_4_w_evlr.las"), spatial_sort=False)
    assert points.crs.axis_info[0].unit_name == "US survey foot"
    with laspy.open(shared_file("lidar/laspy/1_4_w_evlr.las")) as reader:
        first = reader.read_points(1)
    np.testing.assert_array_equal(points.xyz[0], [first.x[0], first.y[0], first.z[0]])


def test_formats_6_to_10_keep_the_full_8_bit_class():
    points = read_lidar(shared_file("lidar/pdal/las_with_several_extra_byte_bloc.laz"),
                        classes=[65, 6])
    assert set(np.unique(points.classification)) == {6, 65}


def test_copc_reads_as_plain_laz_with_its_compound_crs():
    copc = read_lidar(shared_file("lidar/laspy/simple.copc.laz"))
    plain = read_lidar(shared_file("lidar/laspy/simple.las"), crs="EPSG:2992")
    assert copc.crs.is_compound
    # COPC reorders the points into its octree, with another scale and offset: compare
    # as sorted sets, to the last bit of the 0.01 scale
    np.testing.assert_allclose(copc.xyz[np.lexsort(copc.xyz.T)],
                               plain.xyz[np.lexsort(plain.xyz.T)], rtol=0, atol=1e-6)


def test_simple_reprojected_to_utm_matches_autzen_utm():
    # file order: the blocks of the spatial sort differ between the two CRSs
    simple = read_lidar(shared_file("lidar/laspy/simple.las"), crs="EPSG:2992",
                        spatial_sort=False)
    utm = read_lidar(shared_file("lidar/pdal/autzen-utm.las"), spatial_sort=False)
    moved = reproject_points(simple, "EPSG:26910")
    assert moved.crs.equals(pyproj.CRS("EPSG:26910")) and len(moved) == len(utm) == 1065
    # the same points in the same order: compare point by point
    error = np.abs(moved.xyz - utm.xyz).max(axis=0)
    horizontal = np.hypot(*(moved.xyz[:, :2] - utm.xyz[:, :2]).T).max()
    assert horizontal < 0.02, f"max horizontal error {horizontal:.4f} m (per axis {error[:2]})"
    assert error[2] < 0.002, f"max vertical error {error[2]:.4f} m (z ft -> m)"
    np.testing.assert_array_equal(moved.classification, simple.classification)


def test_the_datum_trap_is_refused_not_applied():
    # read as EPSG:2994 (NAD83(HARN)), the only offline route to NAD83 is a ballpark
    # (≈ 1 m off): refused
    harn = read_lidar(shared_file("lidar/laspy/simple.las"), crs="EPSG:2994")
    with pytest.raises(CrsError, match="ballpark"):
        reproject_points(harn, "EPSG:26910")


def _cloud(xyz, crs):
    xyz = np.atleast_2d(np.asarray(xyz, dtype=np.float64))
    n = len(xyz)
    return Points(xyz, np.full(n, 2, np.uint8), np.full(n, 0.1), np.zeros(n, np.int32),
                  ("t.las",), None if crs is None else pyproj.CRS(crs))


def test_reproject_heights_rules():
    xyz = [637012.24, 849028.31, 100.0]
    # compound -> compound: PROJ converts the vertical unit (US survey foot -> metre)
    both = reproject_points(_cloud(xyz, "EPSG:2992+6360"), "EPSG:26910+5703")
    assert both.xyz[0, 2] == pytest.approx(100 * 1200 / 3937, abs=1e-9)
    # compound -> 2-D: rescaled, datum kept
    down = reproject_points(_cloud(xyz, "EPSG:2992+6360"), "EPSG:26910")
    assert down.xyz[0, 2] == pytest.approx(100 * 1200 / 3937, abs=1e-9)
    # 2-D -> compound: the datum of the heights is unknown
    with pytest.raises(CrsError, match="no vertical part"):
        reproject_points(_cloud(xyz, "EPSG:2992"), "EPSG:26910+5703")
    # 2-D metres -> 2-D feet: z follows the horizontal unit
    back = reproject_points(_cloud([494428.615, 4877455.589, 30.48], "EPSG:26910"),
                            "EPSG:2992")
    assert back.xyz[0, 2] == pytest.approx(100.0, abs=1e-9)
    same = _cloud(xyz, "EPSG:2992")
    assert reproject_points(same, "EPSG:2992") is same


def test_reproject_refusals():
    with pytest.raises(CrsError, match="no CRS"):
        reproject_points(_cloud([1.0, 2.0, 3.0], None), "EPSG:26910")
    with pytest.raises(CrsError, match="geographic"):
        reproject_points(_cloud([637012.24, 849028.31, 1.0], "EPSG:2992"), "EPSG:4326")
    with pytest.raises(CrsError, match="not a CRS"):
        reproject_points(_cloud([637012.24, 849028.31, 1.0], "EPSG:2992"), "EPSG:0")


def test_ahn_tiles_merge_with_a_given_crs():
    a = shared_file("lidar/ahn_amsterdam/ahn_2386_9702.laz")
    b = shared_file("lidar/ahn_amsterdam/ahn_2397_9705.laz")
    with pytest.raises(CrsError, match="--lidar-crs EPSG:7415") as caught:
        read_lidar([a, b])
    assert str(a) in str(caught.value)
    points = read_lidar([a, b], crs="EPSG:7415")
    alone = [read_lidar(p, crs="EPSG:7415") for p in (a, b)]
    assert points.tiles == (str(a), str(b))
    np.testing.assert_array_equal(np.bincount(points.tile), [43536, 45345])
    for number, tile in enumerate(alone):
        np.testing.assert_array_equal(points.xyz[points.tile == number], tile.xyz)
    assert points.crs.equals(pyproj.CRS("EPSG:7415")) and points.crs.is_compound
    assert set(np.unique(points.classification)) == {1, 2, 6}
    # 50 m x 50 m tiles in RD New: the bounds come out of the data
    extent = np.ptp(points.xyz[points.tile == 0, :2], axis=0)
    assert np.all((extent > 49) & (extent < 53))


def test_classes_bbox_and_sigma_by_class():
    path = shared_file("lidar/ahn_amsterdam/ahn_2386_9702.laz")
    box = (119300.0, 485100.0, 119325.0, 485125.0)
    points = read_lidar(path, crs="EPSG:7415", classes=[2, 6], bbox=box,
                        sigma_by_class={6: 0.05})
    everything = read_lidar(path, crs="EPSG:7415")
    xyz, cls = everything.xyz, everything.classification
    inside = ((xyz[:, 0] >= box[0]) & (xyz[:, 0] <= box[2]) & (xyz[:, 1] >= box[1])
              & (xyz[:, 1] <= box[3]) & np.isin(cls, [2, 6]))
    assert 0 < len(points) < len(everything)
    np.testing.assert_array_equal(points.xyz, xyz[inside])
    np.testing.assert_array_equal(points.sigma_m[points.classification == 6], 0.05)
    np.testing.assert_array_equal(points.sigma_m[points.classification == 2], 0.1)
    with pytest.raises(InputError, match="no points left"):
        read_lidar(path, crs="EPSG:7415", classes=[17])
    with pytest.raises(InputError, match="no points left"):
        read_lidar(path, crs="EPSG:7415", bbox=(0, 0, 1, 1))


def test_tiles_in_different_crss_name_both_files():
    a = shared_file("lidar/laspy/autzen.las")
    b = shared_file("lidar/pdal/autzen-utm.las")
    with pytest.raises(CrsError, match="different CRSs") as caught:
        read_lidar([a, b])
    assert str(a) in str(caught.value) and str(b) in str(caught.value)
    # a tile without a CRS in a mixed list is named as such
    simple = shared_file("lidar/laspy/simple.las")
    with pytest.raises(CrsError, match="has no CRS record") as caught:
        read_lidar([b, simple])
    assert str(simple) in str(caught.value)


def test_a_given_crs_overrides_the_file_and_says_so(caplog):
    path = shared_file("lidar/pdal/autzen-utm.las")
    with caplog.at_level(logging.WARNING, logger="pcassoc.io.tile_index"):
        points = read_lidar(path, crs="EPSG:32610")
    assert points.crs.to_epsg() == 32610
    assert "using the given CRS" in caplog.text


def test_progress_bar_goes_to_stderr(capsys):
    path = shared_file("lidar/pdal/autzen-utm.las")
    read_lidar(path)
    assert capsys.readouterr() == ("", "")
    read_lidar(path, progress=True)
    out, err = capsys.readouterr()
    assert out == "" and "reading LiDAR" in err


# --- generated files -----------------------------------------------------------------

def _write_las(path, n=100, compressed=False, point_format=3, version="1.2", classes=2):
    header = laspy.LasHeader(point_format=point_format, version=version)
    header.scales = [0.001] * 3
    header.offsets = [85000.0, 446000.0, 0.0]
    header.add_crs(pyproj.CRS("EPSG:28992"))
    las = laspy.LasData(header)
    rng = np.random.default_rng(0)
    las.x = 85000 + rng.random(n) * 10
    las.y = 446000 + rng.random(n) * 10
    las.z = rng.random(n)
    las.classification = np.broadcast_to(np.asarray(classes, np.uint8), (n,))
    las.write(path, laz_backend=laspy.LazBackend.Lazrs if compressed else None)
    return path


@pytest.mark.parametrize("compressed", [False, True])
def test_generated_file_round_trips(tmp_path, compressed):
    path = _write_las(tmp_path / ("ok.laz" if compressed else "ok.las"), n=300,
                      compressed=compressed, point_format=6, version="1.4",
                      classes=np.arange(300) % 256)
    points = read_lidar(path, spatial_sort=False)
    assert len(points) == 300 and points.crs.to_epsg() == 28992
    np.testing.assert_array_equal(points.classification, np.arange(300) % 256)
    assert points.xyz[:, 0].min() >= 85000 and points.xyz[:, 0].max() <= 85010


@pytest.mark.parametrize("name, content, message", [
    ("notes.las", b"x,y,z\n1,2,3\n", "not a LAS/LAZ file.*LASF"),
    ("random.laz", np.random.default_rng(1).bytes(4000), "not a LAS/LAZ file.*LASF"),
    ("empty.las", b"", "not a LAS/LAZ file"),
    ("header_only.las", b"LASF" + bytes(100), "truncated"),
])
def test_not_a_las_file(tmp_path, name, content, message):
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(LidarFileError, match=message) as caught:
        read_lidar(path)
    assert str(path) in str(caught.value)


@pytest.mark.parametrize("compressed", [False, True])
@pytest.mark.parametrize("keep", [0.5, 0.1, 0.9])
def test_truncated_file(tmp_path, compressed, keep):
    source = _write_las(tmp_path / ("full.laz" if compressed else "full.las"), n=5000,
                        compressed=compressed)
    cut = tmp_path / ("cut.laz" if compressed else "cut.las")
    data = source.read_bytes()
    cut.write_bytes(data[: int(len(data) * keep)])
    with pytest.raises(LidarFileError) as caught:
        read_lidar(cut)
    assert str(cut) in str(caught.value)


def test_truncated_at_a_record_boundary(tmp_path):
    source = _write_las(tmp_path / "full.las", n=1000)
    with laspy.open(source) as reader:
        end = reader.header.offset_to_point_data + 400 * reader.header.point_format.size
    cut = tmp_path / "cut.las"
    cut.write_bytes(source.read_bytes()[:end])
    with pytest.raises(LidarFileError, match="truncated.*1000 points"):
        read_lidar(cut)


def test_corrupt_header_counts_fail_fast(tmp_path):
    """A huge VLR count once made laspy allocate without bound (lazrs aborts)."""
    for compressed in (False, True):
        source = _write_las(tmp_path / f"src{compressed:d}.la{'z' if compressed else 's'}",
                            compressed=compressed)
        data = bytearray(source.read_bytes())
        struct.pack_into("<I", data, 100, 1_200_000_000)  # number of VLRs
        bad = tmp_path / f"bad{compressed:d}.laz"
        bad.write_bytes(bytes(data))
        with pytest.raises(LidarFileError, match="variable-length records cannot fit"):
            read_lidar(bad)
    data = bytearray((tmp_path / "src0.las").read_bytes())
    data[25] = 9  # LAS 1.9
    (tmp_path / "v19.las").write_bytes(bytes(data))
    with pytest.raises(LidarFileError, match=r"version 1\.9"):
        read_lidar(tmp_path / "v19.las")


def test_empty_tile_missing_file_and_folder(tmp_path):
    empty = _write_las(tmp_path / "empty.las", n=0)
    with pytest.raises(LidarFileError, match="contains no points") as caught:
        read_lidar([_write_las(tmp_path / "full.las"), empty])
    assert str(empty) in str(caught.value)
    with pytest.raises(LidarFileError, match="no such file") as caught:
        read_lidar(tmp_path / "absent.laz")
    assert "absent.laz" in str(caught.value)
    with pytest.raises(LidarFileError, match="not a regular file"):
        read_lidar(tmp_path)


@pytest.mark.parametrize("kwargs, message", [
    ({"paths": []}, "at least one"),
    ({"sigma_m": 0.0}, "sigma_m"),
    ({"sigma_m": float("nan")}, "sigma_m"),
    ({"sigma_by_class": {6: -1.0}}, "class 6"),
    ({"sigma_by_class": {300: 0.1}}, "0 … 255"),
    ({"classes": [2, 300]}, "0 … 255"),
    ({"classes": [2.5]}, "integers"),
    ({"bbox": (10, 0, 0, 10)}, "xmin <= xmax"),
    ({"bbox": (0, 0, 10)}, r"\(xmin, ymin, xmax, ymax\)"),
    ({"crs": "not a crs"}, "not a CRS"),
    ({"crs": "EPSG:4326"}, "geographic"),
])
def test_bad_arguments(tmp_path, kwargs, message):
    arguments = {"paths": _write_las(tmp_path / "ok.las"), **kwargs}
    with pytest.raises(InputError, match=message):
        read_lidar(**arguments)


def test_a_tile_listed_twice_is_an_error(tmp_path):
    path = _write_las(tmp_path / "ok.las")
    with pytest.raises(InputError, match="listed twice"):
        read_lidar([path, str(path)])


@pytest.mark.parametrize("module", [pcassoc.io.lidar, pcassoc.geodesy.reproject])
def test_docstring_examples(module):
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0


def test_one_core_decodes_laz_on_one_thread_to_the_same_points(tmp_path):
    # a Dask worker's job (one_core) must not start lazrs's parallel decoder, whose threads
    # would compete with the sibling workers; the points are the same either way
    from pcassoc.io.tile_index import _laz_backend
    from pcassoc.parallel import on_one_core, one_core

    path = _write_las(tmp_path / "t.laz", n=5000, compressed=True)
    everywhere = read_lidar(path)
    assert laspy.LazBackend.LazrsParallel in _laz_backend() or \
        laspy.LazBackend.LazrsParallel not in laspy.LazBackend.detect_available()
    with one_core():
        assert on_one_core() and _laz_backend() == (laspy.LazBackend.Lazrs,)
        alone = read_lidar(path)
    assert not on_one_core()
    np.testing.assert_array_equal(alone.xyz, everywhere.xyz)
