"""Time-series picture: valid, non-blank PNG and SVG files, the panels and curves asked
for, reproducible bytes, and one-line errors."""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree

import numpy as np
import pytest
from matplotlib.image import imread

from conftest import one_line
from pcassoc.deformation import object_deformation
from pcassoc.errors import InputError
from pcassoc.plot.timeseries import object_timeseries_figure, plot_object_timeseries
from test_deformation import DATES, planted_links


@pytest.fixture(scope="module")
def result():
    links, temperature, _ = planted_links()
    return object_deformation(links, temperature)


def test_png_is_valid_and_not_blank(tmp_path, result):
    path = plot_object_timeseries(result, tmp_path / "series.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    pixels = imread(path)
    assert pixels.ndim == 3 and pixels.shape[0] > 500 and pixels.shape[1] > 1000
    # a drawn picture, not a white page: many distinct colours and real contrast
    rgb = pixels[..., :3]
    assert rgb.std() > 0.05
    assert len(np.unique((rgb.reshape(-1, 3) * 255).astype(np.uint8), axis=0)) > 50
    assert [p.name for p in tmp_path.iterdir()] == ["series.png"]


def test_svg_is_valid_and_reproducible(tmp_path, result):
    a = plot_object_timeseries(result, tmp_path / "a.svg")
    b = plot_object_timeseries(result, tmp_path / "b.svg")
    root = ElementTree.parse(a).getroot()
    assert root.tag.endswith("svg")
    assert len(root.findall(".//{http://www.w3.org/2000/svg}path")) > 100
    assert a.read_bytes() == b.read_bytes()


def test_panels_curves_and_member_cap(result):
    figure = object_timeseries_figure(result, max_objects=1, max_members=5)
    axes = [ax for ax in figure.axes if ax.get_ylabel().startswith("LOS")]
    twins = [ax for ax in figure.axes if ax.get_ylabel() == "temperature (°C)"]
    assert len(axes) == 1 and len(twins) == 1
    ax = axes[0]
    # the object with most members is the church (20): 5 members, the legend proxy,
    # the mean dots and the model line
    assert ax.get_title(loc="left").startswith("object 7 (all, 5 of 20 scatterers shown)")
    assert "r(T) = 0.99" in ax.get_title(loc="left")
    lines = ax.get_lines()
    assert len(lines) == 5 + 1 + 2
    mean = lines[-2]
    np.testing.assert_allclose(mean.get_ydata(), result.mean_series_m[2] * 1000)
    model = lines[-1]
    assert len(model.get_xdata()) > len(DATES)
    # the model line reaches the fitted amplitude around the trend
    assert np.ptp(model.get_ydata()) > 2 * result.mean_fit.amplitude_m[2] * 1000
    no_temperature = object_timeseries_figure(result, object_ids=[-1, 7], temperature=False,
                                              surface="all")
    assert len(no_temperature.axes) == 2
    assert no_temperature.axes[0].get_title(loc="left").startswith("ground / no object")


def test_surface_rows_and_errors(tmp_path, result):
    figure = object_timeseries_figure(result, surface="facade")
    assert [ax.get_title(loc="left")[:22] for ax in figure.axes
            if ax.get_ylabel().startswith("LOS")] == ["object 7 (facade, 8 sc"]
    with pytest.raises(InputError) as err:
        object_timeseries_figure(result, object_ids=[3])
    one_line(err, "object(s) [3]", "[-1, 7]")
    with pytest.raises(InputError) as err:
        plot_object_timeseries(result, tmp_path / "series.pdf")
    one_line(err, "png, svg", "'.pdf'")
    with pytest.raises(InputError) as err:
        object_timeseries_figure(result, surface="roofs")
    one_line(err, "expected one of all, other, ground, roof, facade", "'roofs'")
    links, _, _ = planted_links()
    unlinked = type(links)(**{**links.__dict__, "status": np.full(len(links), "unlinked")})
    with pytest.raises(InputError) as err:
        object_timeseries_figure(object_deformation(unlinked))
    one_line(err, "nothing to draw", "'all'")
    assert list(tmp_path.iterdir()) == []
