"""The tile index on generated 2 × 2 tiles (bounds, owners, halos, sources), header bounds
checked at read time, and the spatial sort: global, stable, the same in a halo read as in
the merged read."""

from __future__ import annotations

import doctest
import struct

import laspy
import numpy as np
import pyproj
import pytest

import pcassoc.io.tile_index
from pcassoc import CrsError, InputError, LidarFileError
from pcassoc.io import TileIndex, index_tiles, read_lidar
from pcassoc.io.lidar import SORT_BLOCK, _block_order

CRS = pyproj.CRS("EPSG:28992")
#: Tile grid: not a multiple of the sort block, so blocks straddle tile edges.
ORIGIN = (155005.0, 463005.0)
TILE_M = 37.0
SCALE = 0.001
#: Byte offsets of max x, min x, max y, min y, max z, min z in every LAS header.
BOUNDS_AT = {"xmax": 179, "xmin": 187, "ymax": 195, "ymin": 203, "zmax": 211, "zmin": 219}


def _cloud(n=6000, seed=3):
    """Synthetic (n, 3) points over the 2 × 2 grid, on the millimetre grid of the files."""
    rng = np.random.default_rng(seed)
    xy = np.array(ORIGIN) + rng.uniform(0.0, 2 * TILE_M, (n, 2))
    z = rng.uniform(0.0, 20.0, n)
    return np.round(np.column_stack([xy, z]) / SCALE) * SCALE


def _write(path, xyz, classes=None, point_format=3, crs=CRS):
    header = laspy.LasHeader(point_format=point_format,
                             version="1.4" if point_format >= 6 else "1.2")
    header.scales = [SCALE] * 3
    header.offsets = [ORIGIN[0], ORIGIN[1], 0.0]
    header.add_crs(crs)
    las = laspy.LasData(header)
    las.x, las.y, las.z = xyz.T
    las.classification = np.arange(len(xyz)) % 7 if classes is None else classes
    las.write(path, laz_backend=laspy.LazBackend.Lazrs if path.suffix == ".laz" else None)
    return path


def _set_header_bounds(path, **bounds):
    """Overwrite some header bounds (as a writer storing wrong or nominal bounds would)."""
    data = bytearray(path.read_bytes())
    for name, value in bounds.items():
        struct.pack_into("<d", data, BOUNDS_AT[name], value)
    path.write_bytes(bytes(data))


def _split(xyz):
    """{(row, col): points} of the 2 × 2 grid, half-open cells."""
    col = np.clip(((xyz[:, 0] - ORIGIN[0]) // TILE_M).astype(int), 0, 1)
    row = np.clip(((xyz[:, 1] - ORIGIN[1]) // TILE_M).astype(int), 0, 1)
    return {(r, c): xyz[(row == r) & (col == c)] for r in (0, 1) for c in (0, 1)}


@pytest.fixture()
def grid(tmp_path):
    """Four tiles ``tile_{row}_{col}.las`` (index 2 row + col); their points by tile."""
    folder = tmp_path / "tiles"
    folder.mkdir()
    parts = _split(_cloud())
    paths = []
    for (row, col), xyz in sorted(parts.items()):
        paths.append(_write(folder / f"tile_{row}_{col}.las", xyz))
    (folder / "notes.txt").write_text("not a tile")
    return folder, paths, [parts[key] for key in sorted(parts)]


def _nominal(paths):
    """Give the tiles their nominal grid cells as header bounds (data inside them)."""
    for number, path in enumerate(paths):
        row, col = divmod(number, 2)
        x0, y0 = ORIGIN[0] + col * TILE_M, ORIGIN[1] + row * TILE_M
        _set_header_bounds(path, xmin=x0, xmax=x0 + TILE_M, ymin=y0, ymax=y0 + TILE_M,
                           zmin=0.0, zmax=20.0)


# --- the index ------------------------------------------------------------------------

def test_index_of_a_folder_holds_each_header(grid):
    folder, paths, parts = grid
    index = index_tiles(folder)
    assert index.paths == tuple(str(p) for p in paths)  # by name; notes.txt left out
    assert index.crs.equals(CRS) and len(index) == 4
    np.testing.assert_array_equal(index.point_count, [len(p) for p in parts])
    for number, xyz in enumerate(parts):
        expected = np.concatenate([xyz.min(axis=0), xyz.max(axis=0)])
        np.testing.assert_allclose(index.header_bounds[number], expected, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(index.bounds, index.header_bounds[:, [0, 1, 3, 4]])
    assert index.bounds.shape == (4, 4) and index.bounds.dtype == np.float64


def test_sources_folder_glob_and_list(grid):
    folder, paths, _ = grid
    by_folder = index_tiles(folder)
    assert index_tiles(str(folder / "tile_*.las")).paths == by_folder.paths
    assert index_tiles(folder / "tile_[01]_*.las").paths == by_folder.paths
    # a list keeps its order; patterns and files mix
    assert index_tiles([paths[3], paths[0]]).paths == (str(paths[3]), str(paths[0]))
    assert index_tiles([str(folder / "tile_0_*.las"), paths[3]]).paths == (
        str(paths[0]), str(paths[1]), str(paths[3]))
    with pytest.raises(InputError, match="listed twice"):
        index_tiles([folder, paths[1]])
    with pytest.raises(InputError, match="matches no file"):
        index_tiles(str(folder / "*.laz"))
    (folder / "empty").mkdir()
    with pytest.raises(InputError, match="without any"):
        index_tiles(folder / "empty")
    with pytest.raises(InputError, match="index_tiles: expected at least one"):
        index_tiles([])
    with pytest.raises(LidarFileError, match="no such file"):
        index_tiles(folder / "absent.las")
    # the header checks of read_lidar: a tile in another CRS
    other = _write(folder / "other.las", np.array([[155010.0, 463010.0, 1.0]]),
                   crs=pyproj.CRS("EPSG:32631"))
    with pytest.raises(CrsError, match="different CRSs") as caught:
        index_tiles(folder)
    assert str(other) in str(caught.value)
    assert index_tiles(folder, crs="EPSG:28992").crs.equals(CRS)  # the given CRS wins


def test_owner_of_half_open_cells_and_edge_ties(grid):
    _, paths, _ = grid
    _nominal(paths)
    index = index_tiles(paths)
    (x0, y0), t = ORIGIN, TILE_M
    cases = [
        ((x0 + 1, y0 + 1), 0),
        ((x0 + t, y0 + 1), 1),          # the shared edge x = x0 + t belongs to [x0 + t, ...)
        ((x0 + 1, y0 + t), 2),
        ((x0 + t, y0 + t), 3),          # the shared corner
        ((x0, y0), 0),
        ((x0 + 2 * t, y0 + 1), 1),      # outer right edge: in no cell, nearest (distance 0)
        ((x0 + 2 * t, y0 + 2 * t), 3),  # outer corner
        ((x0 - 5, y0 + t + 1), 2),      # outside, to the left of tile 2
        ((x0 + t + 0.5, y0 - 100), 1),  # far below tile 1
        ((x0 + t, y0 - 1), 0),          # below, as near tile 0 as tile 1: the lower index
    ]
    xy = np.array([c[0] for c in cases])
    np.testing.assert_array_equal(index.owner_of(xy), [c[1] for c in cases])
    assert index.owner_of(np.column_stack([xy, np.zeros(len(xy))])).tolist() == [
        c[1] for c in cases]
    assert index.owner_of(xy[1]) == 1 and isinstance(index.owner_of(xy[1]), int)
    assert index.owner_of(np.empty((0, 2))).shape == (0,)
    # every point of the survey has exactly the owner of its half-open cell
    cloud = _cloud(20000, seed=9)
    col = ((cloud[:, 0] - x0) // t).clip(0, 1).astype(int)
    row = ((cloud[:, 1] - y0) // t).clip(0, 1).astype(int)
    np.testing.assert_array_equal(index.owner_of(cloud[:, :2]), 2 * row + col)
    for bad in ([[1.0, np.nan]], [[1.0, 2.0, 3.0, 4.0]]):
        with pytest.raises(InputError, match="owner_of"):
            index.owner_of(bad)


def test_overlapping_tiles_go_to_the_lower_index_gaps_to_the_nearest():
    bounds = np.array([[0, 0, 0, 10, 10, 1], [9, 0, 0, 20, 10, 1], [20.5, 0, 0, 30, 10, 1.0]])
    index = TileIndex(("a", "b", "c"), bounds, np.array([1, 1, 1]), CRS)
    xy = [[9.5, 5], [10, 5], [20.1, 5], [20.4, 5], [25, 5], [9, 5]]
    # 9.5 and 9 in both a and b: a; 20.1 in the gap, nearer b; 20.4 nearer c
    np.testing.assert_array_equal(index.owner_of(xy), [0, 1, 1, 2, 2, 0])


def test_tiles_intersecting_and_neighbours_with_a_halo(grid):
    _, paths, _ = grid
    index = index_tiles(paths)  # data bounds: gaps of about a millimetre between tiles
    b = index.bounds
    assert index.tiles_intersecting(b[0]).tolist() == [0]
    assert index.neighbours(0, 0.0).tolist() == [0]
    assert index.neighbours(3, 1.0).tolist() == [0, 1, 2, 3]
    assert index.tiles_intersecting((b[1, 0], b[1, 1], b[1, 0], b[1, 1])).tolist() == [1]
    assert index.tiles_intersecting((0, 0, 1, 1)).tolist() == []
    assert index.halo_bbox(1, 2.0) == (b[1, 0] - 2, b[1, 1] - 2, b[1, 2] + 2, b[1, 3] + 2)
    # a row of three tiles: the halo reaches the next one, not the one after
    row = TileIndex(("a", "b", "c"),
                    np.array([[0, 0, 0, 10, 10, 1], [10, 0, 0, 20, 10, 1],
                              [20, 0, 0, 30, 10, 1.0]]), np.array([1, 1, 1]), CRS)
    # closed bounds, as read_lidar's bbox: a box touching a tile's edge includes it
    assert row.tiles_intersecting((10, 0, 10, 0)).tolist() == [0, 1]
    assert row.tiles_intersecting((10.001, 2, 12, 3)).tolist() == [1]
    assert row.tiles_intersecting((30, 10, 31, 11)).tolist() == [2]
    assert row.tiles_intersecting((30.1, 10, 31, 11)).tolist() == []
    assert row.neighbours(0, 5.0).tolist() == [0, 1]
    assert row.neighbours(0, 10.0).tolist() == [0, 1, 2]
    assert row.neighbours(1, 0.5).tolist() == [0, 1, 2]
    for i, halo, message in [(4, 1.0, "0 … 3"), (1.5, 1.0, "tile index"),
                             (0, -1.0, ">= 0"), (0, np.inf, ">= 0"), (0, "far", "distance")]:
        with pytest.raises(InputError, match=message):
            index.neighbours(i, halo)


@pytest.mark.parametrize("bounds, message", [
    (np.zeros((2, 4)), r"shape \(2, 6\)"),
    (np.array([[1, 0, 0, 0, 1, 1], [0, 0, 0, 1, 1, 1.0]]), "tile 0 .a."),
    (np.array([[0, 0, 0, 1, 1, 1], [0, 0, 0, 1, np.nan, 1]]), "tile 1 .b."),
])
def test_tile_index_validates_its_columns(bounds, message):
    with pytest.raises(InputError, match=message):
        TileIndex(("a", "b"), bounds, np.array([1, 1]), CRS)
    with pytest.raises(InputError, match="at least one tile"):
        TileIndex((), np.empty((0, 6)), np.empty(0, np.int64), CRS)


def test_an_unusable_header_bound_is_refused_by_the_index(grid):
    _, paths, _ = grid
    _set_header_bounds(paths[2], xmin=1e6, xmax=-1e6)
    with pytest.raises(LidarFileError, match="header bounds") as caught:
        index_tiles(paths)
    assert str(paths[2]) in str(caught.value)


# --- header bounds at read time -------------------------------------------------------

@pytest.mark.parametrize("suffix", [".las", ".laz"])
@pytest.mark.parametrize("bound, shift_steps, refused", [
    ("xmax", -0.4, False), ("xmax", -0.6, True), ("xmin", 0.6, True), ("ymax", -3, True),
    ("zmin", 0.6, True), ("zmax", -0.4, False), ("xmax", 1000, False),  # wide is allowed
])
def test_points_outside_the_header_bounds_are_refused(tmp_path, suffix, bound, shift_steps,
                                                      refused):
    xyz = _cloud(500)
    path = _write(tmp_path / f"tile{suffix}", xyz, point_format=6)
    axis = "xyz".index(bound[0])
    edge = xyz[:, axis].max() if bound.endswith("max") else xyz[:, axis].min()
    _set_header_bounds(path, **{bound: edge + shift_steps * SCALE})
    index = index_tiles(path)  # the index trusts the header
    assert index.header_bounds[0, axis + (3 if bound.endswith("max") else 0)] == pytest.approx(
        edge + shift_steps * SCALE, abs=1e-9)
    if not refused:
        assert len(read_lidar(path)) == 500
        return
    with pytest.raises(LidarFileError, match=f"beyond the header's {bound}") as caught:
        read_lidar(path, bbox=index.bounds[0])  # the whole tile is checked, not the box
    assert str(path) in str(caught.value)
    assert len(read_lidar(path, check_header_bounds=False)) == 500


def test_a_lying_tile_among_several_is_named(grid):
    _, paths, parts = grid
    _set_header_bounds(paths[1], ymax=parts[1][:, 1].max() - 1.0)
    with pytest.raises(LidarFileError, match="ymax") as caught:
        read_lidar(paths)
    assert str(paths[1]) in str(caught.value) and str(paths[0]) not in str(caught.value)


# --- the spatial sort -----------------------------------------------------------------

def _interleave(i, j):
    """Morton code of non-negative block numbers, bit by bit (the reference)."""
    code = np.zeros(len(i), dtype=np.uint64)
    for bit in range(32):
        code |= ((i >> bit) & 1).astype(np.uint64) << np.uint64(2 * bit)
        code |= ((j >> bit) & 1).astype(np.uint64) << np.uint64(2 * bit + 1)
    return code


def _reference_order(xy, block=SORT_BLOCK):
    i = np.floor(xy[:, 0] / block).astype(np.int64) + 2**31
    j = np.floor(xy[:, 1] / block).astype(np.int64) + 2**31
    return np.lexsort((np.arange(len(xy)), _interleave(i, j)))


@pytest.mark.parametrize("case", ["tile", "negative", "far apart", "many blocks", "one"])
def test_block_order_is_a_stable_global_morton_order(case):
    rng = np.random.default_rng(5)
    xy = {
        "tile": lambda: 155000 + rng.uniform(0, 500, (20000, 2)),
        "negative": lambda: rng.uniform(-300, 300, (20000, 2)),
        "far apart": lambda: np.concatenate([rng.uniform(0, 100, (5000, 2)),
                                             rng.uniform(9e6, 9.0001e6, (5000, 2))]),
        "many blocks": lambda: rng.uniform(0, 16 * 600, (200000, 2)),  # > 65 536 blocks
        "one": lambda: np.array([[3.0, 4.0]]),
    }[case]()
    xy = np.round(xy, 3)
    xy[::7] = np.floor(xy[::7] / SORT_BLOCK) * SORT_BLOCK  # points on block edges
    order = _block_order(xy)
    np.testing.assert_array_equal(order, _reference_order(xy))


def test_halo_read_orders_every_block_as_the_merged_read(grid):
    _, paths, _ = grid
    index = index_tiles(paths)
    merged = read_lidar(paths)
    merged_source = np.array(merged.tiles)[merged.tile]
    halo = 6.0
    for tile in range(len(index)):
        box = index.halo_bbox(tile, halo)
        near = index.neighbours(tile, halo)
        part = read_lidar([paths[k] for k in near], bbox=box)
        assert part.tiles == tuple(str(paths[k]) for k in near)
        x, y = merged.xyz[:, 0], merged.xyz[:, 1]
        inside = (x >= box[0]) & (x <= box[2]) & (y >= box[1]) & (y <= box[3])
        # the same points in the same order, from the same files
        np.testing.assert_array_equal(part.xyz, merged.xyz[inside])
        np.testing.assert_array_equal(np.array(part.tiles)[part.tile], merged_source[inside])
        # and block by block, for the blocks wholly inside the box
        blocks = np.floor(part.xyz[:, :2] / SORT_BLOCK)
        lo = np.ceil(np.array(box[:2]) / SORT_BLOCK)
        hi = np.floor(np.array(box[2:]) / SORT_BLOCK) - 1
        whole = np.unique(blocks[((blocks >= lo) & (blocks <= hi)).all(axis=1)], axis=0)
        assert len(whole) >= 4
        merged_blocks = np.floor(merged.xyz[:, :2] / SORT_BLOCK)
        for block in whole:
            mine = part.xyz[(blocks == block).all(axis=1)]
            theirs = merged.xyz[(merged_blocks == block).all(axis=1)]
            np.testing.assert_array_equal(mine, theirs)
    # some blocks straddle tiles: their points come tile after tile, each in file order
    straddling = [b for b in np.unique(merged_blocks, axis=0)
                  if len(np.unique(merged.tile[(merged_blocks == b).all(axis=1)])) > 1]
    assert straddling


def test_sorted_points_are_the_file_points_permuted(grid):
    _, paths, parts = grid
    unsorted = read_lidar(paths, spatial_sort=False)
    np.testing.assert_allclose(unsorted.xyz, np.concatenate(parts), rtol=0, atol=1e-9)
    np.testing.assert_array_equal(unsorted.tile, np.repeat(np.arange(4), [len(p) for p in parts]))
    files = [laspy.read(p) for p in paths]
    np.testing.assert_array_equal(unsorted.classification,
                                  np.concatenate([np.asarray(f.classification) for f in files]))
    ordered = read_lidar(paths)
    order = _block_order(unsorted.xyz)
    for name in ("xyz", "classification", "tile", "sigma_m"):
        np.testing.assert_array_equal(getattr(ordered, name), getattr(unsorted, name)[order])
    assert not np.array_equal(order, np.arange(len(order)))
    # filtering commutes with the sort (a stable sort on a global key)
    sixes = read_lidar(paths, classes=[6])
    np.testing.assert_array_equal(sixes.xyz, ordered.xyz[ordered.classification == 6])


def test_docstring_examples():
    result = doctest.testmod(pcassoc.io.tile_index, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0


def owners_by_brute_force(bounds, xy):
    """Each point's owner, every point against every tile: the lowest tile whose half-open
    box holds it, else the tile whose closed box is nearest (the lowest on a tie)."""
    owner = []
    for x, y in xy:
        inside = [k for k, (x0, y0, x1, y1) in enumerate(bounds)
                  if x0 <= x < x1 and y0 <= y < y1]
        if inside:
            owner.append(inside[0])
            continue
        d2 = [max(x0 - x, x - x1, 0.0) ** 2 + max(y0 - y, y - y1, 0.0) ** 2
              for x0, y0, x1, y1 in bounds]
        owner.append(int(np.argmin(d2)))
    return owner


@pytest.mark.parametrize("layout", ["grid", "irregular"])
def test_owner_of_is_every_tile_against_every_point(layout, monkeypatch):
    # tiles of a grid with gaps and some missing, or of random sizes that overlap; points
    # inside, on edges, in gaps and far outside; looked up a few points at a time too
    rng = np.random.default_rng(21 if layout == "grid" else 22)
    if layout == "grid":
        i, j = np.meshgrid(np.arange(9), np.arange(7))
        keep = rng.random(i.size) < 0.8
        x0, y0 = (i.ravel()[keep] * 50.0 + 1e5), (j.ravel()[keep] * 50.0 + 4e5)
        gap = rng.choice([0.0, 0.0, 0.5], size=len(x0))
        b = np.column_stack([x0, y0, x0 + 50.0 - gap, y0 + 50.0 - gap])
    else:
        low = rng.uniform(0, 400, (60, 2))
        b = np.column_stack([low, low + rng.uniform(5, 90, (60, 2))]) + [1e5, 4e5, 1e5, 4e5]
    rng.shuffle(b)
    header = np.column_stack([b[:, :2], np.zeros(len(b)), b[:, 2:], np.ones(len(b))])
    index = TileIndex(tuple(f"t{k}.laz" for k in range(len(b))), header,
                      np.ones(len(b), dtype=np.int64), CRS)
    lo, hi = b[:, :2].min(axis=0), b[:, 2:].max(axis=0)
    xy = np.vstack([rng.uniform(lo - 80, hi + 80, (3000, 2)),
                    b[rng.integers(len(b), size=300)][:, [0, 1]],   # lower-left corners
                    b[rng.integers(len(b), size=300)][:, [2, 3]],   # upper-right corners
                    np.column_stack([b[:40, 2], rng.uniform(lo[1], hi[1], 40)])])
    expected = owners_by_brute_force(b.tolist(), xy.tolist())
    np.testing.assert_array_equal(index.owner_of(xy), expected)
    monkeypatch.setattr(pcassoc.io.tile_index, "_NEAREST_BATCH", 7)
    np.testing.assert_array_equal(index.owner_of(xy), expected)
