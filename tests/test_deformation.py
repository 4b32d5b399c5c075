"""Deformation model: planted velocity, amplitude and phase recovered within their standard
errors; the standard errors checked against the scatter of many noisy fits; fall-backs for
short series; temperature files; correlation; per-object aggregation of a planted scene."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import one_line, shared_file
from pcassoc.constants import Surface
from pcassoc.deformation import chunks as chunks_module
from pcassoc.deformation import (
    DAYS_PER_YEAR,
    MODEL_LINEAR,
    MODEL_NONE,
    MODEL_SEASONAL,
    SEASON_EPOCH,
    TemperatureSeries,
    fit_displacement,
    object_deformation,
    pearson_correlation,
    read_temperature_csv,
)
from pcassoc.errors import InputError
from pcassoc.types import DisplacementSeries, Links, Scatterers

#: 4 years of Sentinel-1-like epochs, every 12 days.
DATES = np.arange("2016-01-03", "2020-01-03", 12, dtype="datetime64[D]")


def _tau(dates: np.ndarray) -> np.ndarray:
    """Years since 2000-01-01, the calendar phase of the model."""
    return (dates - SEASON_EPOCH).astype(np.float64) / DAYS_PER_YEAR


def _years(dates: np.ndarray) -> np.ndarray:
    return (dates - dates[0]).astype(np.float64) / DAYS_PER_YEAR


def simulate(n: int, *, velocity=-0.003, amplitude=0.004, phase_deg=200.0, offset=0.001,
             noise=0.0015, missing=0.15, seed=0, dates=DATES) -> np.ndarray:
    """(n, T) planted series: linear + annual term peaking at phase_deg, white noise,
    a random ``missing`` fraction of NaN epochs per series."""
    rng = np.random.default_rng(seed)
    clean = (offset + velocity * _years(dates)
             + amplitude * np.cos(2 * np.pi * _tau(dates) - np.radians(phase_deg)))
    values = clean + noise * rng.standard_normal((n, len(dates)))
    values[rng.random(values.shape) < missing] = np.nan
    return values


def test_fit_recovers_planted_model_within_its_standard_errors():
    values = simulate(1, seed=3)
    fit = fit_displacement(DATES, values)
    assert fit.model.tolist() == [MODEL_SEASONAL]
    assert fit.n_epochs[0] == np.isfinite(values).sum() < len(DATES)
    assert fit.reference_date == DATES[0]
    for estimate, se, truth in ((fit.velocity_m_per_yr, fit.velocity_se_m_per_yr, -0.003),
                                (fit.amplitude_m, fit.amplitude_se_m, 0.004),
                                (fit.phase_deg, fit.phase_se_deg, 200.0),
                                (fit.offset_m, np.sqrt(fit.cov[:, 0, 0]), 0.001)):
        assert 0 < se[0] and abs(estimate[0] - truth) < 4 * se[0], (estimate, se, truth)
    assert fit.peak_day_of_year[0] == pytest.approx(1 + fit.phase_deg[0] / 360 * 365.25)
    # the residual RMS is the noise level
    assert fit.residual_rms_m[0] == pytest.approx(0.0015, rel=0.15)


def test_fit_matches_lstsq_on_each_series_nan_pattern():
    values = simulate(7, seed=1, missing=0.3)
    values[2, :40] = np.nan  # a different span
    fit = fit_displacement(DATES, values)
    angle = 2 * np.pi * _tau(DATES)
    design = np.column_stack([np.ones(len(DATES)), _years(DATES), np.sin(angle), np.cos(angle)])
    for row in range(len(values)):
        use = np.isfinite(values[row])
        params, rss, *_ = np.linalg.lstsq(design[use], values[row, use], rcond=None)
        np.testing.assert_allclose(fit.params[row], params, rtol=1e-9, atol=1e-12)
        variance = rss[0] / (use.sum() - 4)
        np.testing.assert_allclose(
            fit.cov[row], variance * np.linalg.inv(design[use].T @ design[use]), rtol=1e-8)
        np.testing.assert_allclose(fit.residual_rms_m[row], np.sqrt(rss[0] / use.sum()))
        model = design @ params
        np.testing.assert_allclose(fit.model_m(DATES, [row])[0], model, atol=1e-12)


def test_standard_errors_match_the_scatter_of_independent_fits():
    # 400 independent noise draws (and NaN patterns) of one truth: the stated errors must
    # be the spread of the estimates, and the z-scores unit-normal
    truth = {"velocity": -0.003, "amplitude": 0.004, "phase": 200.0}
    fit = fit_displacement(DATES, simulate(400, seed=11))
    assert (fit.model == MODEL_SEASONAL).all()
    for estimate, se, value in ((fit.velocity_m_per_yr, fit.velocity_se_m_per_yr,
                                 truth["velocity"]),
                                (fit.amplitude_m, fit.amplitude_se_m, truth["amplitude"]),
                                (fit.phase_deg, fit.phase_se_deg, truth["phase"])):
        assert np.std(estimate) == pytest.approx(np.mean(se), rel=0.12)
        z = (estimate - value) / se
        assert abs(np.mean(z)) < 0.2 and np.std(z) == pytest.approx(1.0, abs=0.12)


def test_phase_and_peak_day_follow_the_calendar():
    dates = np.arange("2015-01-01", "2018-01-01", 6, dtype="datetime64[D]")
    peak = np.datetime64("2015-07-20")  # day of year 201
    days = (dates - peak).astype(np.float64)
    fit = fit_displacement(dates, 0.003 * np.cos(2 * np.pi * days / DAYS_PER_YEAR)[None])
    # the 365.25-day cycle anchored at 2000-01-01 puts the 2015 peak within a day of 201
    assert fit.peak_day_of_year[0] == pytest.approx(201, abs=1.0)
    assert fit.amplitude_m[0] == pytest.approx(0.003, rel=1e-9)
    assert fit.velocity_m_per_yr[0] == pytest.approx(0.0, abs=1e-12)
    dense = np.arange("2015-01-01", "2016-01-01", dtype="datetime64[D]")
    assert abs(dense[np.argmax(fit.model_m(dense)[0])] - peak) <= np.timedelta64(1, "D")


def test_short_series_fall_back_to_linear_or_none():
    values = simulate(5, missing=0.0, seed=2)
    values[1, 30:] = np.nan                       # 30 epochs over < 1 year: linear
    values[2, 4:] = np.nan                        # 4 epochs: too few for the annual term
    values[2, 2] = np.nan
    values[3, 2:] = np.nan                        # 2 epochs: nothing
    values[4] = np.nan                            # no epoch at all
    fit = fit_displacement(DATES, values)
    assert fit.model.tolist() == [MODEL_SEASONAL, MODEL_LINEAR, MODEL_LINEAR, MODEL_NONE,
                                  MODEL_NONE]
    assert fit.n_epochs.tolist() == [len(DATES), 30, 3, 2, 0]
    assert np.isfinite(fit.velocity_se_m_per_yr[:3]).all()
    assert np.isnan(fit.amplitude_m[1:]).all() and np.isnan(fit.phase_deg[1:]).all()
    assert np.isnan(fit.params[3:]).all() and np.isnan(fit.residual_rms_m[3:]).all()
    assert np.isnan(fit.model_m(DATES, [3])).all()
    linear_only = fit_displacement(DATES, values, seasonal=False)
    assert linear_only.model.tolist()[:3] == [MODEL_LINEAR] * 3
    # the linear model of row 1 equals a straight-line fit of its epochs
    use = np.isfinite(values[1])
    slope, intercept = np.polyfit(_years(DATES)[use], values[1, use], 1)
    assert fit.velocity_m_per_yr[1] == pytest.approx(slope, rel=1e-9)
    assert fit.offset_m[1] == pytest.approx(intercept, rel=1e-9)


def test_too_few_epochs_and_bad_shapes_are_one_line_errors():
    with pytest.raises(InputError) as err:
        fit_displacement(DATES[:2], np.zeros((3, 2)), source="egms.csv")
    one_line(err, "egms.csv", "2 epoch(s)", "at least 3")
    with pytest.raises(InputError) as err:
        fit_displacement(DATES, np.zeros((3, 5)))
    one_line(err, f"(N, {len(DATES)})", "(3, 5)")


def test_chunked_fit_equals_one_chunk(monkeypatch):
    values = simulate(50, seed=5, missing=0.4)
    whole = fit_displacement(DATES, values)
    monkeypatch.setattr(chunks_module, "CELLS_PER_CHUNK", 7 * len(DATES))
    chunked = fit_displacement(DATES, values)
    np.testing.assert_array_equal(whole.model, chunked.model)
    np.testing.assert_allclose(whole.params, chunked.params, rtol=1e-12)
    np.testing.assert_allclose(whole.cov, chunked.cov, rtol=1e-12)


# --------------------------------------------------------------------------- temperature


def test_read_temperature_csv_dates_gaps_and_order(tmp_path):
    path = tmp_path / "debilt.csv"
    path.write_text("station,date,value\nDB,20200103,4.5\n\nDB,2020-01-01,2.0\n"
                    "DB,2020-01-02,\nDB,2020-01-04,NaN\nDB,2020-01-02,-1.25\n")
    series = read_temperature_csv(path)
    assert series.dates.astype(str).tolist() == ["2020-01-01", "2020-01-02", "2020-01-03"]
    assert series.value.tolist() == [2.0, -1.25, 4.5]
    assert series.source == str(path)
    at = series.at(np.array(["2019-12-31", "2020-01-01", "2020-01-02", "2020-01-03",
                             "2020-01-04"], dtype="datetime64[D]"))
    np.testing.assert_allclose(at, [np.nan, 2.0, -1.25, 4.5, np.nan])
    # linear in time between the dates
    assert series.at(np.array(["2020-01-02T12:00"], dtype="datetime64[s]"))[0] == \
        pytest.approx(1.625)


@pytest.mark.parametrize("text, parts", [
    ("date,value\n2020-01-01,1\n2020-13-01,2\n", ["row 3", "'2020-13-01'", "YYYYMMDD"]),
    ("date,value\n2020-01-01,1\n2020/01/02,2\n", ["row 3", "'2020/01/02'"]),
    ("date,value\n2020-01-01,1\n2020-01-02,warm\n", ["row 3", "'warm'", "finite number"]),
    ("date,value\n2020-01-01,1\n2020-01-02,inf\n", ["row 3", "'inf'"]),
    ("date,value\n2020-01-01,1\n2020-01-02,2,3\n", ["row 3", "expected 2 fields"]),
    ("date,value\n2020-01-01,1\n2020-01-02,2\n20200101,3\n", ["rows 2 and 4", "given twice"]),
    ("day,temp\n2020-01-01,1\n", ["row 1", "date,value", "day,temp"]),
    ("", ["row 1", "empty file"]),
    ("date,value\n2020-01-01,1\n", ["1 dated value(s)", "at least 2"]),
])
def test_bad_temperature_csv_is_a_one_line_error(tmp_path, text, parts):
    path = tmp_path / "temperature.csv"
    path.write_text(text)
    with pytest.raises(InputError) as err:
        read_temperature_csv(path)
    one_line(err, str(path), *parts)


def test_missing_temperature_file(tmp_path):
    with pytest.raises(InputError) as err:
        read_temperature_csv(tmp_path / "nope.csv")
    one_line(err, "nope.csv", "no such temperature file")


def test_pearson_correlation_matches_numpy_and_skips_gaps():
    rng = np.random.default_rng(4)
    x = rng.standard_normal((6, 40))
    y = x[0] * 0.5 + rng.standard_normal(40)
    r, n = pearson_correlation(x, y)
    expected = [np.corrcoef(row, y)[0, 1] for row in x]
    np.testing.assert_allclose(r, expected, rtol=1e-12)
    assert n.tolist() == [40] * 6
    x[1, :10] = np.nan
    y_gap = y.copy()
    y_gap[-5:] = np.nan
    r, n = pearson_correlation(x[:2], y_gap)
    assert n.tolist() == [35, 25]
    assert r[1] == pytest.approx(np.corrcoef(x[1, 10:35], y[10:35])[0, 1], rel=1e-12)
    r, n = pearson_correlation(np.array([[1.0, 1.0, 1.0], [1.0, 2.0, np.nan]]),
                               np.array([1.0, 2.0, 3.0]))
    assert np.isnan(r).all() and n.tolist() == [3, 2]


# --------------------------------------------------------------------------- objects


def planted_links(seed: int = 0) -> tuple[Links, TemperatureSeries, dict]:
    """Links of a planted scene with displacement series and a temperature record.

    Object 7 (a church): 12 roof and 8 facade scatterers moving with the temperature
    (thermal expansion: 3 mm amplitude, in phase with it), 1 mm/yr subsidence; ground
    (object -1): 15 scatterers with 2 mm/yr uplift and noise only; 5 unlinked scatterers
    (seasonal, but not members of any object).  Noise 1 mm, 10 % missing epochs.
    """
    rng = np.random.default_rng(seed)
    dates = DATES
    days = np.arange("2015-06-01", "2020-06-01", dtype="datetime64[D]")
    # daily temperature: annual cycle peaking on 20 July, weather noise
    t_days = (days - np.datetime64("2015-07-20")).astype(np.float64)
    temperature = TemperatureSeries(
        days, 10.0 + 8.0 * np.cos(2 * np.pi * t_days / DAYS_PER_YEAR)
        + 0.5 * rng.standard_normal(len(days)), "planted temperature")
    seasonal = 0.003 * (temperature.at(dates) - 10.0) / 8.0
    kinds = ([(7, Surface.ROOF, "linked")] * 12 + [(7, Surface.FACADE, "linked")] * 8
             + [(-1, Surface.GROUND, "linked")] * 15 + [(-1, Surface.OTHER, "unlinked")] * 5)
    n = len(kinds)
    object_id = np.array([k[0] for k in kinds], dtype=np.int64)
    surface = np.array([k[1] for k in kinds], dtype=np.uint8)
    status = np.array([k[2] for k in kinds])
    church = object_id == 7
    velocity = np.where(church, -0.001, 0.002)
    signal = velocity[:, None] * _years(dates) + np.where(
        church | (status == "unlinked"), 1.0, 0.0)[:, None] * seasonal
    values = signal + 0.001 * rng.standard_normal((n, len(dates)))
    values[rng.random(values.shape) < 0.1] = np.nan
    ids = tuple(f"PS{i:03d}" for i in range(n))
    xyz = np.column_stack([85000 + np.arange(n), np.full(n, 446000.0), np.full(n, 5.0)])
    scatterers = Scatterers(ids, xyz, np.tile(np.eye(3), (n, 1, 1)),
                            series=DisplacementSeries(dates, values, "planted series"))
    linked = status == "linked"
    minus = np.full(n, -1, dtype=np.int64)
    links = Links(scatterers, "bhattacharyya", 0.99, status,
                  np.where(linked, "", "no_candidate_in_gate"), np.where(linked, 0, -1), minus,
                  np.where(linked[:, None], xyz, np.nan), np.where(linked, 0, -1),
                  np.where(linked, object_id, -1), np.where(linked, surface, 0).astype(np.uint8),
                  np.zeros(n), np.zeros(n), np.full(n, np.nan), np.ones(n, dtype=np.int64))
    return links, temperature, {"velocity": velocity, "values": values}


def test_church_moves_with_temperature_and_ground_does_not():
    links, temperature, truth = planted_links()
    result = object_deformation(links, temperature)
    assert list(zip(result.object_id.tolist(), result.surface.tolist())) == [
        (-1, "all"), (-1, "ground"), (7, "all"), (7, "roof"), (7, "facade")]
    assert result.n_scatterers.tolist() == [15, 15, 20, 12, 8]
    church, ground = 2, 0
    assert result.correlation[church] > 0.9
    assert abs(result.correlation[ground]) < 0.3
    assert result.correlation_n[church] == len(DATES)
    assert (result.correlation[3:] > 0.9).all()
    fit = result.mean_fit
    assert fit.model.tolist() == [MODEL_SEASONAL] * 5
    # the church's mean series: 3 mm annual amplitude peaking around day 201, -1 mm/yr
    assert abs(fit.amplitude_m[church] - 0.003) < 4 * fit.amplitude_se_m[church]
    assert abs(fit.peak_day_of_year[church] - 201) < 4 * fit.phase_se_deg[church] * 365.25 / 360 + 1
    assert abs(fit.velocity_m_per_yr[church] + 0.001) < 4 * fit.velocity_se_m_per_yr[church]
    assert fit.amplitude_m[ground] < 4 * fit.amplitude_se_m[ground]
    assert abs(fit.velocity_m_per_yr[ground] - 0.002) < 4 * fit.velocity_se_m_per_yr[ground]
    # every linked church scatterer correlates on its own too; the unlinked ones are fitted
    members = np.flatnonzero(result.object_group == church)
    assert np.median(result.scatterer_correlation[members]) > 0.6
    assert (result.scatterer_correlation_n > 0).all()
    assert (result.surface_group[35:] == -1).all() and (result.object_group[35:] == -1).all()


def test_group_statistics_match_a_direct_computation():
    links, temperature, truth = planted_links(seed=1)
    result = object_deformation(links, temperature)
    values = truth["values"]
    velocity = result.scatterer_fit.velocity_m_per_yr
    for g in range(len(result)):
        rows = np.flatnonzero((result.surface_group == g) | (result.object_group == g))
        expected_ids = links.object_id[rows]
        assert (expected_ids == result.object_id[g]).all()
        np.testing.assert_allclose(result.mean_series_m[g], np.nanmean(values[rows], axis=0),
                                   rtol=1e-12)
        assert result.mean_count[g].tolist() == np.isfinite(values[rows]).sum(axis=0).tolist()
        assert result.member_velocity_m_per_yr[g] == pytest.approx(np.mean(velocity[rows]))
        assert result.member_velocity_std_m_per_yr[g] == pytest.approx(
            np.std(velocity[rows], ddof=1))
        assert result.member_velocity_se_m_per_yr[g] == pytest.approx(
            np.std(velocity[rows], ddof=1) / np.sqrt(len(rows)))
        assert result.n_fitted[g] == len(rows)
        # the members' mean velocity agrees with the truth within its standard error
        assert abs(result.member_velocity_m_per_yr[g] - truth["velocity"][rows[0]]) < \
            4 * result.member_velocity_se_m_per_yr[g]


def test_without_temperature_and_with_a_path(tmp_path):
    links, temperature, _ = planted_links()
    result = object_deformation(links)
    assert result.temperature is None and result.temperature_at_epochs is None
    assert np.isnan(result.correlation).all() and (result.correlation_n == 0).all()
    path = tmp_path / "t.csv"
    path.write_text("date,value\n" + "".join(
        f"{d},{v:.3f}\n" for d, v in zip(temperature.dates.astype(str), temperature.value)))
    from_file = object_deformation(links, path)
    assert from_file.correlation[2] == pytest.approx(
        object_deformation(links, temperature).correlation[2], abs=1e-3)


def test_object_deformation_refusals():
    links, temperature, _ = planted_links()
    plain = Links(**{**links.__dict__, "scatterers": Scatterers(
        links.scatterers.ids, links.scatterers.xyz, links.scatterers.cov, source="ps.csv")})
    with pytest.raises(InputError) as err:
        object_deformation(plain)
    one_line(err, "ps.csv", "no displacement series")
    old = TemperatureSeries(np.array(["1990-01-01", "1991-01-01"], dtype="datetime64[D]"),
                            np.array([1.0, 2.0]), "old.csv")
    with pytest.raises(InputError) as err:
        object_deformation(links, old)
    one_line(err, "old.csv", "cover none of the displacement epochs")


def test_no_linked_member_gives_an_empty_table():
    links, _, _ = planted_links()
    unlinked = Links(**{**links.__dict__, "status": np.full(len(links), "unlinked")})
    result = object_deformation(unlinked)
    assert len(result) == 0 and result.mean_series_m.shape == (0, len(DATES))
    assert len(result.scatterer_fit) == len(links)


@pytest.mark.shared_data
def test_real_depsi_series_are_too_short_for_the_annual_term():
    # 11 epochs over 4 months (d_* in metres): every fit falls back to the linear model,
    # and its residuals are at the millimetre level of PS noise
    import csv

    path = shared_file("insar/depsi_stmtools/example.csv")
    with open(path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    columns = [name for name in rows[0] if name.startswith("d_")]
    dates = np.array([f"{c[2:6]}-{c[6:8]}-{c[8:10]}" for c in columns], dtype="datetime64[D]")
    values = np.array([[float(row[c]) for c in columns] for row in rows])
    fit = fit_displacement(dates, values)
    assert (fit.model == MODEL_LINEAR).all() and (fit.n_epochs == 11).all()
    assert np.isnan(fit.amplitude_m).all()
    assert 0.0005 < np.median(fit.residual_rms_m) < 0.005
    assert np.isfinite(fit.velocity_se_m_per_yr).all()


def test_fit_does_not_depend_on_the_thread_count():
    import os
    import subprocess
    import sys

    code = (
        "import hashlib, numpy as np\n"
        "from test_deformation import DATES, simulate\n"
        "from pcassoc.deformation import fit_displacement\n"
        "fit = fit_displacement(DATES, simulate(1000, seed=9, missing=0.2))\n"
        "print(hashlib.sha256(fit.params.tobytes() + fit.cov.tobytes()).hexdigest())\n")
    digests = set()
    for threads in (1, 2):
        env = {k: v for k, v in os.environ.items()
               if k not in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
        env["OMP_NUM_THREADS"] = str(threads)
        env["PYTHONPATH"] = os.pathsep.join([os.path.dirname(__file__),
                                             env.get("PYTHONPATH", "")])
        done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                              text=True, timeout=120)
        assert done.returncode == 0, done.stderr
        digests.add(done.stdout.strip())
    assert len(digests) == 1
