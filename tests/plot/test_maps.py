"""Link maps and write_plots: colours by object and velocity, the files written, non-blank,
reproducible, and bad requests refused before anything is written."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.image import imread

from conftest import one_line
from plot_run import run  # noqa: F401  (the fixture)
from pcassoc.constants import Surface
from pcassoc.errors import InputError
from pcassoc.export.palette import link_colours
from pcassoc.plot.maps import link_map, write_link_map, write_plots
from pcassoc.plot.scene import Scene


@pytest.fixture(scope="module")
def scene(run):
    return Scene.from_results(run.links, run.facets, run.points, max_points=20_000,
                              candidates=run.candidates)


def test_object_map_colours_like_links_ply(run, scene):
    figure = link_map(scene)
    ax = figure.axes[0]
    assert "6 of 7 scatterers linked; 1 outside the map" in ax.get_title()
    filled = next(c for c in ax.collections if len(c.get_offsets()) == 6)
    linked = scene.linked
    np.testing.assert_allclose(filled.get_offsets(), scene.link_xyz[linked, :2])
    codes = np.asarray(run.links.surface)
    expected = link_colours(run.links.object_id, codes, linked)[linked] / 255.0
    np.testing.assert_allclose(filled.get_facecolors()[:, :3], expected)
    # roofs and ground filled, facades as lines
    assert sum(f == "roof" for f in scene.facet_surface) > 0
    assert Surface.FACADE.label in set(scene.facet_surface)


def test_velocity_map_is_centred_on_zero_in_mm_per_yr(scene):
    figure = link_map(scene, colour_by="velocity")
    colour_bar = figure.axes[-1]
    assert "mm/yr" in colour_bar.get_ylabel()
    filled = next(c for c in figure.axes[0].collections if len(c.get_offsets()) == 6)
    low, high = filled.norm.vmin, filled.norm.vmax
    assert low == -high
    assert high == pytest.approx(np.nanmax(np.abs(scene.velocity_m_per_yr)) * 1e3)
    np.testing.assert_allclose(filled.get_array(), scene.velocity_m_per_yr[scene.linked] * 1e3)


def test_map_without_velocities_or_with_a_bad_colour_is_refused(run, scene):
    bare = Scene.from_results(run.links, velocity_m_per_yr=None, max_points=0)
    no_velocity = Scene(**{**{n: getattr(bare, n) for n in bare.__dataclass_fields__},
                           "velocity_m_per_yr": None})
    with pytest.raises(InputError) as caught:
        link_map(no_velocity, colour_by="velocity")
    one_line(caught, "no velocities")
    with pytest.raises(InputError) as caught:
        link_map(scene, colour_by="height")
    one_line(caught, "object, velocity", "'height'")


def test_map_png_and_svg_are_non_blank_and_reproducible(scene, tmp_path):
    for suffix in ("png", "svg"):
        a = write_link_map(scene, tmp_path / f"a.{suffix}")
        b = write_link_map(scene, tmp_path / f"b.{suffix}")
        assert a.read_bytes() == b.read_bytes()
    assert imread(tmp_path / "a.png")[..., :3].var() > 0


def test_write_plots_default_views_and_formats(scene, tmp_path):
    paths = write_plots(scene, tmp_path / "plots", formats=("png", "svg"))
    ambiguous = [str(scene.ps_id[r]) for r in scene.most_ambiguous(4)]
    names = ["map_objects", "map_velocity", *(f"ellipsoid_{i}" for i in ambiguous)]
    assert [p.name for p in paths] == [f"{n}.{f}" for n in names for f in ("png", "svg")]
    assert sorted(p.name for p in (tmp_path / "plots").iterdir()) == sorted(p.name
                                                                              for p in paths)
    for path in paths:
        if path.suffix == ".png":
            assert imread(path)[..., :3].var() > 0
    # the most ambiguous first: the linked ones with a runner-up, smallest margin first
    margins = scene.margin[scene.most_ambiguous(4)]
    finite = margins[np.isfinite(margins)]
    assert len(finite) and (np.diff(finite) >= 0).all()


def test_write_plots_named_scatterers_and_time_series(run, scene, tmp_path):
    from pcassoc.deformation import object_deformation

    paths = write_plots(scene, tmp_path, ps_ids=["far", "g0"],
                        deformation=object_deformation(run.links))
    assert [p.name for p in paths] == ["map_objects.png", "map_velocity.png",
                                       "ellipsoid_far.png", "ellipsoid_g0.png",
                                       "timeseries.png"]


def test_write_plots_refuses_bad_requests_before_writing(scene, tmp_path):
    with pytest.raises(InputError) as caught:
        write_plots(scene, tmp_path / "p", ps_ids=["r7", "nope"])
    one_line(caught, "'nope'")
    with pytest.raises(InputError) as caught:
        write_plots(scene, tmp_path / "p", formats=("pdf",))
    one_line(caught, "'pdf'")
    assert not (tmp_path / "p").exists()


def test_the_object_map_has_a_key_beside_the_map(run, scene):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    figure = link_map(scene)
    canvas = FigureCanvasAgg(figure)
    canvas.draw()  # the layout places the legend
    ax = figure.axes[0]
    legend = ax.get_legend()
    renderer = canvas.get_renderer()
    assert not legend.get_window_extent(renderer).overlaps(ax.get_window_extent(renderer))
    labels = [t.get_text() for t in legend.get_texts()]
    linked = scene.linked
    objects = sorted({int(o) for o in np.asarray(run.links.object_id)[linked] if o >= 0})
    assert objects and all(f"object {o}" in labels for o in objects)
    # each object's id is written on the map too
    written = {t.get_text() for t in ax.texts}
    assert {str(o) for o in objects} <= written
