"""Per-object east and up from two and three tracks read as separate tables, each with its
own dates: the planted motion of every building recovered, the reported standard errors
the spread over noise realisations, one track and alike tracks said, disagreement flagged.

The expected values come from the planted motion and the geometry written here, not from
pcassoc: target → sensor vectors from the incidence and heading of a right-looking SAR."""

from __future__ import annotations

import numpy as np
import pytest

from pcassoc import Candidates, link, object_deformation
from pcassoc.constants import Surface
from pcassoc.run_options import AssociationOptions, PsTable
from pcassoc.workflow import read_scatterers

#: east, north, up velocity of each building, m/yr (north 0: what the model assumes)
PLANTED = {0: (0.0015, 0.0, -0.0030), 1: (-0.0010, 0.0, -0.0005), 2: (0.0, 0.0, 0.0020)}
#: (incidence, heading) of the tracks, degrees
TRACKS = {"asc": (39.0, 348.0), "dsc": (41.0, 192.0), "asc2": (34.0, 350.0)}
CENTRES = {0: (0.0, 0.0), 1: (100.0, 0.0), 2: (0.0, 100.0)}
ROOF_Z = 10.0
NOISE_M = 0.001
PER_BUILDING = 6


def _to_sensor(incidence_deg: float, heading_deg: float) -> np.ndarray:
    theta, alpha = np.radians(incidence_deg), np.radians(heading_deg)
    return np.array([-np.sin(theta) * np.cos(alpha), np.sin(theta) * np.sin(alpha),
                     np.cos(theta)])


def _roofs() -> Candidates:
    grid = np.stack(np.meshgrid(np.arange(-4.0, 5.0, 2.0), np.arange(-4.0, 5.0, 2.0)),
                    -1).reshape(-1, 2)
    xyz, obj = [], []
    for b, (x, y) in CENTRES.items():
        xyz.append(np.column_stack([grid + (x, y), np.full(len(grid), ROOF_Z)]))
        obj.append(np.full(len(grid), b))
    xyz, obj = np.concatenate(xyz), np.concatenate(obj)
    n = len(xyz)
    return Candidates(xyz, np.tile([0.01, 0.0, 0.0, 0.01, 0.0, 0.01], (n, 1)), obj.copy(),
                      obj.copy(), np.full(n, Surface.ROOF, np.uint8), np.arange(n))


def _table(folder, track: str, dates: np.ndarray, rng: np.random.Generator,
           ids: str = "P") -> PsTable:
    incidence, heading = TRACKS[track]
    a = _to_sensor(incidence, heading)
    years = (dates - dates[0]) / np.timedelta64(1, "D") / 365.25
    header = ("id,x,y,z,sigma_r,sigma_a,sigma_c,incidence_deg,heading_deg,"
              + ",".join("d_" + str(d).replace("-", "") for d in dates))
    lines = [header]
    k = 0
    for b, (x, y) in CENTRES.items():
        los = a @ np.array(PLANTED[b])
        for _ in range(PER_BUILDING):
            d = los * years + rng.normal(0.0, NOISE_M, len(dates))
            px, py = x + rng.uniform(-3, 3), y + rng.uniform(-3, 3)
            lines.append(f"{ids}{k},{px:.3f},{py:.3f},{ROOF_Z},0.5,0.5,0.5,{incidence},"
                         f"{heading}," + ",".join(f"{v:.6f}" for v in d))
            k += 1
    path = folder / f"{track}.csv"
    path.write_text("\n".join(lines) + "\n")
    return PsTable(path)


def _dates(first: str, step_days: int, n: int) -> np.ndarray:
    return np.datetime64(first) + np.arange(n) * np.timedelta64(step_days, "D")


def _motion(tmp_path, tracks, rng, seasonal=True):
    tables = [_table(tmp_path, t, _dates(first, step, 40), rng)
              for t, (first, step) in tracks.items()]
    scatterers = read_scatterers(tables, AssociationOptions(facets=None), None)
    return object_deformation(link(scatterers, _roofs()), seasonal=seasonal)


def _all_rows(result):
    """The first 'all' row of each building: (object id -> row)."""
    rows = {}
    for g in range(len(result)):
        if result.surface[g] == "all":
            rows.setdefault(int(result.object_id[g]), g)
    return rows


def test_each_building_s_planted_up_and_east_are_recovered_within_three_errors(tmp_path):
    rng = np.random.default_rng(5)
    result = _motion(tmp_path, {"asc": ("2019-01-03", 12), "dsc": ("2019-01-08", 12)}, rng)
    motion = result.motion
    assert set(result.track) == {"asc", "dsc"}
    for b, g in _all_rows(result).items():
        east, _, up = PLANTED[b]
        assert motion.n_tracks[g] == 2 and motion.note[g] == ""
        assert abs(motion.up_m_per_yr[g] - up) < 3 * motion.up_se_m_per_yr[g]
        assert abs(motion.east_m_per_yr[g] - east) < 3 * motion.east_se_m_per_yr[g]
        # two tracks: no redundancy, so no test of agreement
        assert np.isnan(motion.chi2[g]) and motion.tracks_disagree[g] == ""
    # every row of one (object, surface) carries the same answer
    rows = np.flatnonzero((result.object_id == 0) & (result.surface == "all"))
    assert len(rows) == 2 and motion.up_m_per_yr[rows[0]] == motion.up_m_per_yr[rows[1]]


def _inflation(dof: int) -> float:
    """E[max(X / dof, 1)], X ~ χ²(dof): the mean of max(s², σ²) / σ², s² a sample variance
    of dof degrees of freedom of a variance σ² (the track error's floor, module doc of
    pcassoc.deformation.object_motion)."""
    from scipy import integrate, stats

    chi2 = stats.chi2(dof)
    return float(chi2.cdf(dof) + integrate.quad(lambda x: x / dof * chi2.pdf(x), dof,
                                                np.inf)[0])


def _spread_and_errors(tmp_path, tracks, rng, realisations):
    """The rms of the east and up errors against the planted motion and the rms of the
    reported standard errors, pooled over the three buildings (one geometry, one noise:
    the same expected errors)."""
    errors, variances = [], []
    for k in range(realisations):
        folder = tmp_path / str(k)
        folder.mkdir()
        result = _motion(folder, tracks, rng, seasonal=False)
        m = result.motion
        for b, g in _all_rows(result).items():
            errors.append([m.east_m_per_yr[g] - PLANTED[b][0], m.up_m_per_yr[g] - PLANTED[b][2]])
            variances.append([m.east_se_m_per_yr[g] ** 2, m.up_se_m_per_yr[g] ** 2])
    errors, variances = np.array(errors), np.array(variances)
    assert (np.abs(errors.mean(axis=0)) < 3 * np.sqrt((errors ** 2).mean(axis=0)
                                                     / len(errors))).all()  # unbiased
    return np.sqrt((errors ** 2).mean(axis=0)), np.sqrt(variances.mean(axis=0))


def test_the_reported_errors_are_the_spread_over_noise_realisations(tmp_path):
    # six members per track differing by noise alone: each track's error, max(s², σ²)/6,
    # exceeds σ²/6 on average by _inflation(5) (1.244), independent of the weights
    spread, reported = _spread_and_errors(
        tmp_path, {"asc": ("2019-01-03", 12), "dsc": ("2019-01-08", 12)},
        np.random.default_rng(21), 200)
    # 600 draws: the spread and the mean reported variance each to about ±3 % (1 sigma)
    np.testing.assert_allclose(reported, spread * np.sqrt(_inflation(PER_BUILDING - 1)),
                               rtol=0.12)


def test_three_tracks_weigh_the_tracks_and_their_errors_are_the_spread(tmp_path):
    # three tracks: the estimate depends on the weights (two tracks' would not)
    spread, reported = _spread_and_errors(
        tmp_path, {"asc": ("2019-01-03", 12), "dsc": ("2019-01-08", 12),
                   "asc2": ("2019-01-05", 12)}, np.random.default_rng(33), 150)
    np.testing.assert_allclose(reported, spread * np.sqrt(_inflation(PER_BUILDING - 1)),
                               rtol=0.15)


def test_one_track_gives_no_decomposition_and_says_why(tmp_path):
    rng = np.random.default_rng(2)
    table = _table(tmp_path, "asc", _dates("2019-01-03", 12, 40), rng)
    scatterers = read_scatterers([table], AssociationOptions(facets=None), None)
    result = object_deformation(link(scatterers, _roofs()))
    assert "track" not in scatterers.extra and not any(result.track)
    assert (result.motion.n_tracks == 1).all() and (result.motion.note == "one track").all()
    assert np.isnan(result.motion.up_m_per_yr).all()


def test_alike_lines_of_sight_are_refused_with_the_condition_number(tmp_path):
    rng = np.random.default_rng(3)
    TRACKS["asc_twin"] = (40.0, 349.0)
    try:
        result = _motion(tmp_path, {"asc": ("2019-01-03", 12),
                                    "asc_twin": ("2019-01-05", 12)}, rng)
    finally:
        del TRACKS["asc_twin"]
    g = _all_rows(result)[0]
    assert result.motion.note[g].startswith("lines of sight too alike (condition number")
    assert np.isnan(result.motion.up_m_per_yr[g]) and result.motion.condition[g] > 10


def test_three_tracks_test_their_agreement_and_flag_a_track_that_disagrees(tmp_path):
    rng = np.random.default_rng(8)
    tracks = {"asc": ("2019-01-03", 12), "dsc": ("2019-01-08", 12),
              "asc2": ("2019-01-05", 12)}
    result = _motion(tmp_path, tracks, rng)
    g = _all_rows(result)[1]
    assert result.motion.n_tracks[g] == 3 and result.motion.tracks_disagree[g] == "no"
    # a track whose building 1 moves 5 mm/yr more along its line of sight
    tables = [_table(tmp_path, t, _dates(first, step, 40), rng)
              for t, (first, step) in tracks.items()]
    scatterers = read_scatterers(tables, AssociationOptions(facets=None), None)
    asc2 = np.asarray(scatterers.extra["track"]) == "asc2"
    years = ((scatterers.series.dates - scatterers.series.dates[0])
             / np.timedelta64(1, "D") / 365.25)
    on_1 = asc2 & (np.hypot(*(scatterers.xyz[:, :2] - CENTRES[1]).T) < 6)
    scatterers.series.displacement_m[on_1] += 0.005 * years
    result = object_deformation(link(scatterers, _roofs()))
    g = _all_rows(result)[1]
    assert result.motion.tracks_disagree[g] == "yes" and result.motion.p_value[g] < 0.01
    assert result.motion.tracks_disagree[_all_rows(result)[0]] == "no"


def test_colliding_ids_get_their_track_as_prefix_and_dates_are_merged(tmp_path, caplog):
    rng = np.random.default_rng(4)
    a = _table(tmp_path, "asc", _dates("2019-01-03", 12, 5), rng)
    d = _table(tmp_path, "dsc", _dates("2019-01-08", 12, 5), rng)
    with caplog.at_level("WARNING"):
        scatterers = read_scatterers([a, d], AssociationOptions(facets=None), None)
    assert scatterers.ids[0] == "asc:P0" and scatterers.ids[-1] == f"dsc:P{3 * PER_BUILDING - 1}"
    assert sum("more than one table" in r.message for r in caplog.records) == 1
    series = scatterers.series
    assert len(series.dates) == 10
    asc = np.asarray(scatterers.extra["track"]) == "asc"
    # each track's values at its own dates only
    own = np.isin(series.dates, _dates("2019-01-03", 12, 5))
    assert np.isfinite(series.displacement_m[asc][:, own]).all()
    assert np.isnan(series.displacement_m[asc][:, ~own]).all()
    assert np.isnan(series.displacement_m[~asc][:, own]).all()


def test_two_tables_with_one_stem_need_track_names(tmp_path):
    rng = np.random.default_rng(4)
    (tmp_path / "a").mkdir(), (tmp_path / "b").mkdir()
    one = _table(tmp_path / "a", "asc", _dates("2019-01-03", 12, 5), rng)
    two = _table(tmp_path / "b", "asc", _dates("2019-01-08", 12, 5), rng)
    from pcassoc.errors import InputError

    with pytest.raises(InputError, match="track name"):
        read_scatterers([one, two], AssociationOptions(facets=None), None)
    named = read_scatterers([PsTable(one.path, track="A"), PsTable(two.path, track="B")],
                            AssociationOptions(facets=None), None)
    assert sorted(set(named.extra["track"])) == ["A", "B"]


def test_tables_that_cannot_be_told_apart_or_combined_are_refused(tmp_path):
    from pcassoc.errors import InputError

    rng = np.random.default_rng(6)
    asc = _table(tmp_path, "asc", _dates("2019-01-03", 12, 5), rng)
    dsc = _table(tmp_path, "dsc", _dates("2019-01-08", 12, 5), rng)
    options = AssociationOptions(facets=None)
    # a table without a line of sight: east and up cannot be told apart with it
    bare = tmp_path / "bare.csv"
    head, *rows = [line.split(",") for line in dsc.path.read_text().splitlines()]
    covariance = ["0.25", "0", "0", "0.25", "0", "0.25"]
    bare.write_text("\n".join(",".join(r[:4] + c + r[9:]) for r, c in zip(
        [head, *rows], [["cxx", "cxy", "cxz", "cyy", "cyz", "czz"]] + [covariance] * len(rows)))
        + "\n")
    with pytest.raises(InputError, match="bare.csv: no line of sight"):
        read_scatterers([asc, PsTable(bare)], options, None)
    # a table whose own track column names the other table's track
    tracked = tmp_path / "tracked.csv"
    head, *rows = dsc.path.read_text().splitlines()
    tracked.write_text("\n".join([head + ",track", *(r + ",asc" for r in rows)]) + "\n")
    with pytest.raises(InputError, match="tracked.csv: its track column names 'asc'"):
        read_scatterers([asc, PsTable(tracked)], options, None)
    # an id of a table that is what another shared id becomes
    clash = tmp_path / "clash.csv"
    head, first, *rows = dsc.path.read_text().splitlines()
    # P0 is in both tables, so the ascending one's becomes asc:P0, which this one holds
    clash.write_text("\n".join([head, first, *rows, "asc:" + first]) + "\n")
    with pytest.raises(InputError, match="scatterer id 'asc:P0': a table holds it"):
        read_scatterers([asc, PsTable(clash, track="dsc")], options, None)
    # one table named: its track column, nothing else changes
    one = read_scatterers([PsTable(asc.path, track="A")], options, None)
    assert set(one.extra["track"]) == {"A"} and one.ids[0] == "P0"
