"""Per-object results back on the objects: two tracks of scatterers on the roofs of a
generated two-house CityJSON model, linked to it from the command line.  The CityJSON
written back opens with cjio and carries each house's up and east (within 3 standard
errors of the motion planted here); objects.gpkg opens with pyogrio, in the model's CRS,
with the houses' footprints (10 m × 8 m each, written here)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cli_run import run_pcassoc
from tests.facets.test_citymodel import HOUSE, HOUSE_FACES, ORIGIN, city_json, house_geometry

#: the second house stands 30 m east of the first
SHIFT = np.array([30.0, 0.0, 0.0])
#: east, up of each house, m/yr
PLANTED = {"house-1": (0.0015, -0.0030), "house-2": (-0.0010, 0.0010)}
TRACKS = {"asc": (39.0, 348.0, "2019-01-04"), "dsc": (41.0, 192.0, "2019-01-09")}


def _to_sensor(incidence_deg: float, heading_deg: float) -> np.ndarray:
    theta, alpha = np.radians(incidence_deg), np.radians(heading_deg)
    return np.array([-np.sin(theta) * np.cos(alpha), np.sin(theta) * np.sin(alpha),
                     np.cos(theta)])


def _model(path):
    second = [(kind, [i + len(HOUSE) for i in indices]) for kind, indices in HOUSE_FACES]
    objects = {"house-1": {"type": "Building", "geometry": [house_geometry("Solid", "2.2")]},
               "house-2": {"type": "Building",
                           "geometry": [house_geometry("Solid", "2.2", faces=second)]}}
    document = city_json("2.0", None, transform=False, objects=objects)
    document["vertices"] = np.vstack([HOUSE + ORIGIN, HOUSE + ORIGIN + SHIFT]).tolist()
    path.write_text(json.dumps(document))
    return path


def _table(path, track, rng):
    """Six scatterers on each house's roof slopes (z = 6 + 0.75 y on the south slope),
    their series (m) on the track's 12-day dates: the house's motion along the track's
    line of sight plus 1 mm noise."""
    incidence, heading, first = TRACKS[track]
    a = _to_sensor(incidence, heading)
    dates = np.datetime64(first) + np.arange(30) * np.timedelta64(12, "D")
    years = (dates - dates[0]) / np.timedelta64(1, "D") / 365.25
    lines = [",".join(["id", "x", "y", "z", "cxx", "cxy", "cxz", "cyy", "cyz", "czz",
                       *("d_" + str(d).replace("-", "") for d in dates)])]
    for name, shift in (("house-1", 0.0), ("house-2", SHIFT[0])):
        east, up = PLANTED[name]
        for k in range(6):
            y = rng.uniform(0.5, 3.5)
            x, z = ORIGIN[0] + shift + rng.uniform(1.0, 9.0), ORIGIN[2] + 6.0 + 0.75 * y
            series = (a[0] * east + a[2] * up) * years + rng.normal(0.0, 0.001, len(dates))
            lines.append(",".join([f"{name}-{k}", f"{x:.3f}", f"{ORIGIN[1] + y:.3f}",
                                   f"{z:.3f}", "0.04", "0", "0", "0.04", "0", "0.04",
                                   *(f"{v:.6f}" for v in series)]))
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("objects")
    rng = np.random.default_rng(3)
    model = _model(folder / "houses.city.json")
    asc, dsc = _table(folder / "asc.csv", "asc", rng), _table(folder / "dsc.csv", "dsc", rng)
    out = folder / "out"
    result = run_pcassoc("link", "--citymodel", model, "--ps", asc, "--ps", dsc,
                         "--look-incidence", "39", "--look-heading", "348",
                         "--look-incidence", "41", "--look-heading", "192", "--out", out)
    assert result.returncode == 0, result.stderr
    return out


def _cjio_view(path) -> dict:
    """What cjio reads of the CityJSON ``path``: its version, EPSG code, vertices and each
    city object's attributes.  In a process of its own: importing cjio rebinds the json
    module's float formatting to 6 decimals for the whole process."""
    import ast
    import subprocess
    import sys

    code = ("import sys; from cjio import cityjson; m = cityjson.reader(open(sys.argv[1])); "
            "print(repr({'version': m.get_version(), 'epsg': m.get_epsg(), "
            "'vertices': m.j['vertices'], 'attributes': {k: o.get('attributes', {}) "
            "for k, o in m.j['CityObjects'].items()}}))")
    done = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True,
                          text=True, check=True)
    return ast.literal_eval(done.stdout)


def test_the_city_model_written_back_opens_with_cjio_and_carries_the_motion(run):
    model = _cjio_view(run / "objects.city.json")
    assert model["version"] == "2.0" and model["epsg"] == 7415
    for name, (east, up) in PLANTED.items():
        attributes = model["attributes"][name]
        assert attributes["pcassoc_n_tracks"] == 2 and attributes["pcassoc_tracks"] == "asc, dsc"
        assert abs(attributes["pcassoc_up_velocity_m_per_yr"] - up) < \
            3 * attributes["pcassoc_up_velocity_se_m_per_yr"]
        assert abs(attributes["pcassoc_east_velocity_m_per_yr"] - east) < \
            3 * attributes["pcassoc_east_velocity_se_m_per_yr"]
        assert "pcassoc_tracks_chi2" not in attributes  # two tracks: no value, no attribute
    # the rest of the model is as it was
    source = json.loads((run.parent / "houses.city.json").read_text())
    assert model["vertices"] == source["vertices"]


def test_the_object_layer_opens_with_pyogrio_in_the_model_s_crs(run):
    import pyogrio

    info = pyogrio.read_info(run / "objects.gpkg", layer="objects")
    assert info["crs"] == "EPSG:7415" and info["features"] == 2
    assert info["geometry_type"] == "MultiPolygon"
    _, geometry, fields = pyogrio.raw.read(run / "objects.gpkg", layer="objects")[1:]
    columns = dict(zip(info["fields"], fields))
    assert columns["n_tracks"].tolist() == [2, 2]
    import shapely

    shapes = shapely.from_wkb(geometry)
    np.testing.assert_allclose(shapely.area(shapes), [80.0, 80.0], rtol=0.01)
    np.testing.assert_allclose(shapely.get_coordinates(shapely.centroid(shapes)),
                               [ORIGIN[:2] + (5.0, 4.0), ORIGIN[:2] + SHIFT[:2] + (5.0, 4.0)],
                               atol=0.05)
