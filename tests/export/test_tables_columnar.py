"""The columnar writers of facets.csv / facets.geojson, the deformation tables and
model_objects.csv: byte for byte what the cell-by-cell writer (table_reference) made, on
tables full of awkward values (negative zero, NaN, infinities, huge and tiny magnitudes,
values next to a rounding tie, empty tables, non-ASCII and CSV-special names)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pyproj
import pytest
import table_reference as ref
from test_deformation import planted_links
from test_facets_export import CASES, empty_facets, make_facets

from pcassoc.constants import Surface
from pcassoc.deformation import object_deformation
from pcassoc.export import deformation as deformation_module
from pcassoc.export import facets_columns
from pcassoc.export.deformation import scatterer_columns, write_deformation
from pcassoc.export.facets import write_facets, write_facets_csv, write_facets_geojson
from pcassoc.export.model_objects import write_model_objects
from pcassoc.facets.surfaces import ModelTargets
from pcassoc.formats import text_columns as tc
from pcassoc.types import DisplacementSeries, Facets, Scatterers

AWKWARD_IDS = ["a,b", 'q"x', "é", "line\nbreak", "cr\rx", "", " sp ", "😀", "\\", "PS1"]


def _near_ties(rng, n: int, decimals: int, size: float) -> np.ndarray:
    """n values within a few units in the last place of (k + 1/2)·10^-decimals, below
    ``size`` in magnitude, both signs: where NumPy's rounding and Python's can part."""
    k = rng.integers(0, max(1, int(size * 10.0 ** decimals)), n)
    ties = (k + 0.5) / 10.0 ** decimals * rng.choice([-1.0, 1.0], n)
    return ties + rng.integers(-2, 3, n) * np.spacing(ties)


def _sprinkle(rng, values: np.ndarray, specials) -> np.ndarray:
    """``values`` with about a tenth of them replaced by the ``specials``."""
    out = np.array(values, dtype=np.float64)
    rows = rng.random(out.shape) < 0.1
    out[rows] = rng.choice(np.asarray(specials, dtype=np.float64), rows.sum())
    return out


_SPECIALS = [0.0, -0.0, np.nan, np.inf, -np.inf, 1e300, -1e305, 1e-300, -1e-13, 2.0**53 + 2,
             1e16, 5e-7, 0.0078125]


def _outline(rng, kind: int, x0: float, y0: float) -> np.ndarray:
    """An outline of one of nine shapes: none, a corner, a segment, clockwise and
    counter-clockwise polygons, a vertical facade, a closed ring, repeated corners, a
    sliver at the 1 cm width the writer tells lines from polygons by."""
    x, y, z = x0 + rng.uniform(-50, 50), y0 + rng.uniform(-50, 50), rng.uniform(-3, 40)
    if kind == 0:
        return np.zeros((0, 3))
    if kind == 1:
        return np.array([[x, y, z]])
    if kind == 2:
        return np.array([[x, y, z], [x + 3, y + 1, z]])
    n = int(rng.integers(3, 30))
    angle = np.sort(rng.uniform(0, 2 * np.pi, n))
    ring = np.column_stack([x + 5 * np.cos(angle), y + 5 * np.sin(angle), z + rng.normal(0, 1, n)])
    if kind == 3:
        return ring[::-1]
    if kind == 5:
        return np.array([[x, y, 0.0], [x + 9, y, -0.0], [x + 9, y, z], [x, y, z]])
    if kind == 6:
        return np.concatenate([ring, ring[:1]])
    if kind == 7:
        return np.repeat(ring, 2, axis=0)
    if kind == 8:
        width = rng.choice([0.0099, 0.0101])
        return np.array([[x, y, z], [x + 1, y, z], [x + 1, y + width, z], [x, y + width, z]])
    return ring


def awkward_facets(crs, x0: float, y0: float, m: int = 300, seed: int = 4,
                   big_ids: bool = False) -> Facets:
    """m facets of every outline shape and with awkward numbers; ``big_ids``: ids beyond
    the 32 bits of the PLY files."""
    rng = np.random.default_rng(seed)
    normal = rng.normal(size=(m, 3))
    normal[:, :2] = _near_ties(rng, 2 * m, 12, 0.5).reshape(m, 2)
    normal[::5, :2] = np.where(rng.random((len(normal[::5]), 2)) < 0.5, -0.0, 1e-13)
    normal[:, 2] = np.sqrt(1.0 - (normal[:, :2] ** 2).sum(axis=1)) * rng.choice([-1, 1], m)
    normal[::17] = [0.0, -0.0, -1.0]
    outlines = tuple(_outline(rng, i % 9, x0, y0) for i in range(m))
    members = rng.integers(0, m, 4 * m)
    members = members[(members % 9 != 0) | (members % 2 == 0)]  # some facets: neither
    point_xyz = np.column_stack([np.full(len(members), x0), np.full(len(members), y0),
                                 _sprinkle(rng, rng.normal(10, 5, len(members)), [-0.0, 0.0])])
    return Facets(
        facet_id=np.where(np.arange(m) == 3, 2**62 if big_ids else 2**31 - 1,
                          np.arange(m, dtype=np.int64) * 7919 - 40),
        object_id=rng.integers(-1, 50, m),
        surface=rng.integers(0, 4, m).astype(np.uint8),
        normal=normal,
        offset_m=_sprinkle(rng, -x0 * normal[:, 0] + _near_ties(rng, m, 6, 1e6), _SPECIALS),
        centroid=np.column_stack([_sprinkle(rng, x0 + _near_ties(rng, m, 6, 50), _SPECIALS),
                                  y0 + _near_ties(rng, m, 6, 50), _near_ties(rng, m, 6, 30)]),
        area_m2=_sprinkle(rng, np.abs(_near_ties(rng, m, 6, 500)), _SPECIALS),
        n_points=rng.integers(0, 2**40, m),
        rmse_m=_sprinkle(rng, np.abs(_near_ties(rng, m, 6, 0.1)), _SPECIALS),
        reconstructed=rng.random(m) < 0.3,
        outline=outlines,
        point_xyz=point_xyz,
        point_facet=members.astype(np.int64),
        point_cov=np.tile(np.eye(3) * 0.01, (len(members), 1, 1)),
        point_source=np.arange(len(members)),
        crs=pyproj.CRS.from_user_input(crs),
    )


def test_the_awkward_facets_are_awkward():
    facets = awkward_facets("EPSG:7415", 85000.0, 446000.0)
    values = facets.offset_m[np.isfinite(facets.offset_m)]
    # NumPy's rounding and Python's part on some of them: the writer must not copy NumPy
    assert any(np.round(v, 6) != round(v, 6) for v in values.tolist())
    assert np.signbit(facets.normal[facets.normal == 0]).any()


@pytest.fixture(params=sorted(CASES))
def facet_case(request):
    crs, x0, y0, _ = CASES[request.param]
    return awkward_facets(crs, x0, y0)


def test_facets_csv_and_geojson_are_the_cell_by_cell_writers_bytes(facet_case, tmp_path,
                                                                    monkeypatch):
    monkeypatch.setattr(facets_columns, "ROWS_PER_CHUNK", 37)
    monkeypatch.setattr(tc, "JOIN_ROWS", 11)
    paths = write_facets(facet_case, tmp_path)
    assert paths["csv"].read_bytes() == ref.facets_csv(facet_case).encode()
    text = paths["geojson"].read_bytes()
    assert text == ref.facets_geojson(facet_case).encode()
    kinds = {f["geometry"]["type"] if f["geometry"] else None
             for f in json.loads(text)["features"]}
    assert kinds == {None, "Point", "LineString", "Polygon"}


@pytest.mark.parametrize("name", sorted(CASES))
def test_the_single_file_writers_and_small_tables(name, tmp_path):
    crs, x0, y0, _ = CASES[name]
    for facets in (make_facets(crs, x0, y0), empty_facets(crs),
                   awkward_facets(crs, x0, y0, m=1, seed=9),
                   awkward_facets(crs, x0, y0, m=40, seed=5, big_ids=True)):
        csv_path = write_facets_csv(facets, tmp_path / "f.csv")
        assert csv_path.read_bytes() == ref.facets_csv(facets).encode()
        geojson = write_facets_geojson(facets, tmp_path / "f.geojson")
        assert geojson.read_bytes() == ref.facets_geojson(facets).encode()


# --------------------------------------------------------------------------- deformation


def _awkward_links(seed: int = 0):
    links, temperature, _ = planted_links(seed)
    n = len(links)
    ids = tuple(AWKWARD_IDS[i % len(AWKWARD_IDS)] + str(i // len(AWKWARD_IDS))
                for i in range(n))
    series = links.scatterers.series
    rng = np.random.default_rng(seed)
    values = series.displacement_m.copy()
    values[:, ::3] = _sprinkle(rng, _near_ties(rng, n * len(values[0, ::3]), 6, 0.01),
                               [-1e-9, -0.0, 1e-300, 1e5]).reshape(n, -1)
    scatterers = Scatterers(ids, links.scatterers.xyz, links.scatterers.cov,
                            series=DisplacementSeries(series.dates, values, series.source))
    fields = {name: getattr(links, name) for name in links.__dataclass_fields__}
    return type(links)(**{**fields, "scatterers": scatterers}), temperature


def _awkward_fit(rng, fit):
    params = fit.params.copy()
    params[:, 1] = _sprinkle(rng, _near_ties(rng, len(params), 6, 0.01),
                             [-1e-9, -0.0, np.nan, 1e300, -4e-7])
    return dataclasses.replace(fit, params=params, residual_rms_m=_sprinkle(
        rng, fit.residual_rms_m, [np.inf, -0.0, 1e-7, np.nan]))


def awkward_result(temperature: bool = True, seed: int = 0):
    links, series_temperature = _awkward_links(seed)
    result = object_deformation(links, series_temperature if temperature else None)
    rng = np.random.default_rng(seed + 1)
    g = len(result)
    return dataclasses.replace(
        result,
        member_velocity_m_per_yr=_sprinkle(rng, _near_ties(rng, g, 6, 0.01), _SPECIALS),
        member_velocity_std_m_per_yr=np.resize([-1e-9, np.nan, -0.0, 1e15, 2.5e-6], g),
        mean_series_m=_sprinkle(rng, result.mean_series_m, [-1e-9, -0.0, np.inf]),
        correlation=_sprinkle(rng, _near_ties(rng, g, 4, 1), [-0.0, np.nan, -4e-5]),
        mean_fit=_awkward_fit(rng, result.mean_fit),
        scatterer_fit=_awkward_fit(rng, result.scatterer_fit),
        scatterer_correlation=_sprinkle(rng, _near_ties(rng, len(links), 4, 1), [-0.0]),
        temperature_at_epochs=(None if result.temperature_at_epochs is None else
                               _near_ties(rng, len(result.dates), 4, 30)))


@pytest.mark.parametrize("temperature", [True, False])
def test_deformation_tables_are_the_cell_by_cell_writers_bytes(temperature, tmp_path,
                                                                monkeypatch):
    result = awkward_result(temperature)
    monkeypatch.setattr(deformation_module, "_ROWS_PER_CHUNK", 13)
    monkeypatch.setattr(tc, "JOIN_ROWS", 5)
    for scatterer_rows in (False, True):
        paths = write_deformation(result, tmp_path / str(scatterer_rows),
                                  scatterer_rows=scatterer_rows)
        assert paths["objects"].read_bytes() == ref.objects_csv(result).encode()
        assert paths["timeseries"].read_bytes() == ref.timeseries_csv(
            result, scatterer_rows).encode()
        assert paths["scatterers"].read_bytes() == ref.scatterers_csv(result).encode()
    assert {name: values.tolist() for name, values in scatterer_columns(result).items()} == \
        ref.scatterer_columns(result)
    assert "-0.000000" not in paths["objects"].read_text()  # the sign of a rounded -0 drops


def test_deformation_of_no_group_and_of_every_group_alike(tmp_path):
    links, _ = _awkward_links()
    fields = {name: getattr(links, name) for name in links.__dataclass_fields__}
    unlinked = type(links)(**{**fields, "status": np.full(len(links), "unlinked")})
    for result in (object_deformation(unlinked), awkward_result(seed=3)):
        paths = write_deformation(result, tmp_path, scatterer_rows=True)
        assert paths["objects"].read_bytes() == ref.objects_csv(result).encode()
        assert paths["timeseries"].read_bytes() == ref.timeseries_csv(result, True).encode()
        assert paths["scatterers"].read_bytes() == ref.scatterers_csv(result).encode()


# --------------------------------------------------------------------------- model


def test_model_objects_csv_is_the_csv_modules_bytes(tmp_path):
    names = {7 * i - 3: AWKWARD_IDS[i % len(AWKWARD_IDS)] + "Bldg" * (i % 3)
             for i in range(40)}
    for source in ('/data/Zürich, "LoD2".json', "model"):
        model = ModelTargets(empty_facets(), names, (), (), source)
        path = write_model_objects(model, tmp_path)
        assert path.read_bytes() == ref.model_objects_csv(model).encode()
    empty = ModelTargets(empty_facets(), {}, (), (), "x")
    assert write_model_objects(empty, tmp_path).read_bytes() == \
        ref.model_objects_csv(empty).encode()


def test_surface_labels_need_no_quoting():
    assert all(s.label.isalpha() for s in Surface)  # facets.csv writes them bare


def test_the_sliver_test_is_the_distinct_corner_count_of_numpy_unique():
    from pcassoc.export import facets as facets_module

    rng = np.random.default_rng(8)
    corners = np.array([[0.0, 0.0], [-0.0, 0.0], [1.0, 0.0], [1.0, 0.005], [0.0, 2.0],
                        [1.0, 2.0], [0.5, 1e-3]])
    for _ in range(3000):
        outline = corners[rng.integers(0, len(corners), rng.integers(0, 7))]
        assert facets_module._is_degenerate(outline) is ref._is_degenerate(outline), outline
