"""links.parquet and links.gpkg written a batch of rows at a time, against the whole Arrow
table written by pyarrow and pyogrio in one call: the same bytes for a
Parquet file of one row group, the same columns, values and metadata for many row groups
(read back by pyarrow, the WKB by shapely), the same GeoPackage tables (read by sqlite3
and pyogrio)."""

from __future__ import annotations

import json
import math
import sqlite3

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pyogrio
import pyogrio.raw
import pytest
import shapely
from test_links_columnar import _random_links
from test_links_export import CASES, empty_links, make_links

from pcassoc.export import links_tables
from pcassoc.export.links import write_links
from pcassoc.formats.geoparquet import geo_metadata

MANY = 300_000


def _whole_table(links) -> pa.Table:
    """Every link in one Arrow table (what the batches are cut from; its columns and
    types are checked against links.csv in test_links_columnar)."""
    return links_tables.links_arrow_table(links)


def _write_whole_parquet(links, path) -> None:
    table = _whole_table(links)
    metadata = dict(table.schema.metadata or {})
    metadata[b"geo"] = json.dumps(geo_metadata("geometry", links.scatterers.xyz,
                                               links.crs)).encode()
    pq.write_table(table.replace_schema_metadata(metadata), path, compression="zstd")


def _write_whole_gpkg(links, path) -> None:
    pyogrio.write_arrow(_whole_table(links), str(path), layer="links", driver="GPKG",
                        geometry_name="geometry", geometry_type="Point Z",
                        crs=links.crs.to_wkt())


@pytest.fixture(scope="module")
def many():
    return _random_links(MANY, seed=11)


def _small_cases():
    cases = {name: make_links(crs, x0, y0) for name, (crs, x0, y0, _) in CASES.items()}
    cases["random"] = _random_links()
    cases["empty"] = empty_links()
    return cases


SMALL = _small_cases()


@pytest.mark.parametrize("name", sorted(SMALL))
def test_one_row_group_is_the_whole_table_writers_bytes(name, tmp_path):
    links = SMALL[name]
    path = write_links(links, tmp_path / "new", formats=["parquet"])["parquet"]
    _write_whole_parquet(links, tmp_path / "whole.parquet")
    assert pq.ParquetFile(path).metadata.num_row_groups == 1
    assert path.read_bytes() == (tmp_path / "whole.parquet").read_bytes()


def test_a_file_of_exactly_one_batch_is_the_whole_table_writers_bytes(tmp_path,
                                                                      monkeypatch):
    links = SMALL["random"]
    monkeypatch.setattr(links_tables, "ROWS_PER_BATCH", len(links))
    path = write_links(links, tmp_path / "new", formats=["parquet"])["parquet"]
    _write_whole_parquet(links, tmp_path / "whole.parquet")
    assert path.read_bytes() == (tmp_path / "whole.parquet").read_bytes()


def _same_parquet_content(path, reference) -> None:
    """Every column, value, type and metadata entry of the two files alike."""
    new, old = pq.read_table(path), pq.read_table(reference)
    assert new.schema.equals(old.schema, check_metadata=True)
    assert new.schema.metadata == old.schema.metadata
    assert pq.ParquetFile(path).metadata.metadata == pq.ParquetFile(reference).metadata.metadata
    assert new.num_rows == old.num_rows
    for name in old.column_names:
        assert new.column(name).combine_chunks().equals(old.column(name).combine_chunks()), name
        assert new.column(name).to_pylist() == old.column(name).to_pylist(), name


def test_many_row_groups_hold_the_whole_tables_content(many, tmp_path):
    path = write_links(many, tmp_path / "new", formats=["parquet"])["parquet"]
    reference = tmp_path / "whole.parquet"
    _write_whole_parquet(many, reference)
    groups = [pq.ParquetFile(p).metadata.num_row_groups for p in (path, reference)]
    assert groups == [math.ceil(MANY / links_tables.ROWS_PER_BATCH), 1]
    _same_parquet_content(path, reference)
    # the points and the bbox, from the scatterers themselves
    table = pq.read_table(path, columns=["geometry"])
    coords = shapely.get_coordinates(shapely.from_wkb(table.column("geometry").to_numpy(
        zero_copy_only=False)), include_z=True)
    np.testing.assert_array_equal(coords, many.scatterers.xyz)
    geo = json.loads(pq.read_schema(path).metadata[b"geo"])["columns"]["geometry"]
    xyz = many.scatterers.xyz
    assert geo["bbox"] == [*xyz.min(axis=0), *xyz.max(axis=0)]


@pytest.mark.parametrize("rows_per_batch", [1, 7, 2999])
def test_small_batches_hold_the_whole_tables_content(rows_per_batch, tmp_path, monkeypatch):
    links = SMALL["random"] if rows_per_batch > 1 else SMALL["rd_nap"]
    monkeypatch.setattr(links_tables, "ROWS_PER_BATCH", rows_per_batch)
    path = write_links(links, tmp_path / "new", formats=["parquet"])["parquet"]
    reference = tmp_path / "whole.parquet"
    _write_whole_parquet(links, reference)
    assert pq.ParquetFile(path).metadata.num_row_groups == math.ceil(len(links) /
                                                                     rows_per_batch)
    _same_parquet_content(path, reference)


def _same_gpkg_content(path, reference) -> None:
    """The same tables (their SQL), the same rows in each (the time of writing,
    ``gpkg_contents.last_change``, left out), the same layer read by pyogrio."""
    connection = sqlite3.connect(path)
    try:
        connection.execute("ATTACH DATABASE ? AS reference", (str(reference),))
        schemas = [dict(connection.execute(f"SELECT name, sql FROM {db}.sqlite_master"))
                   for db in ("main", "reference")]
        assert schemas[0] == schemas[1]
        tables = connection.execute(
            "SELECT name FROM sqlite_master WHERE type = 'table'").fetchall()
        assert len(tables) > 5
        for (table,) in tables:
            names = [row[1] for row in connection.execute(f'PRAGMA table_info("{table}")')
                     if row[1] != "last_change"]
            counts = [connection.execute(f'SELECT count(*) FROM {db}."{table}"').fetchone()
                      for db in ("main", "reference")]
            alike = " AND ".join(f'a."{name}" IS b."{name}"' for name in names)
            same = connection.execute(
                f'SELECT count(*) FROM main."{table}" AS a JOIN reference."{table}" AS b '
                f'ON a.rowid = b.rowid WHERE {alike}').fetchone()
            assert counts[0] == counts[1] == same, table
    finally:
        connection.close()
    infos = [{key: np.asarray(value).tolist() for key, value in
              pyogrio.read_info(p, layer="links").items()} for p in (path, reference)]
    assert infos[0] == infos[1]
    (_, table), (_, expected) = (pyogrio.raw.read_arrow(p, layer="links", return_fids=True)
                                 for p in (path, reference))
    assert table.equals(expected)


def test_the_geopackage_of_many_batches_holds_the_whole_tables_layer(many, tmp_path):
    path = write_links(many, tmp_path / "new", formats=["gpkg"])["gpkg"]
    reference = tmp_path / "whole.gpkg"
    _write_whole_gpkg(many, reference)
    _same_gpkg_content(path, reference)
    assert pyogrio.read_info(path, layer="links")["features"] == MANY


@pytest.mark.parametrize("name", ["rd_nap", "empty"])
def test_a_small_geopackage_holds_the_whole_tables_layer(name, tmp_path, monkeypatch):
    monkeypatch.setattr(links_tables, "ROWS_PER_BATCH", 4)
    links = SMALL[name]
    path = write_links(links, tmp_path / "new", formats=["gpkg"])["gpkg"]
    reference = tmp_path / "whole.gpkg"
    _write_whole_gpkg(links, reference)
    _same_gpkg_content(path, reference)
