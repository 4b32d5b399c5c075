"""The declared options: the command line, pipeline files and Python defaults agree."""

from __future__ import annotations

import dataclasses
import inspect
import typing
from enum import Enum
from pathlib import Path

import pytest
import typer.main

from pcassoc.cli import app
from pcassoc.errors import ConfigError, InputError
from pcassoc.facets.surfaces import DEFAULT_MODEL_SIGMA_M, DEFAULT_SPACING_M
from pcassoc.io.lidar import read_lidar
from pcassoc.io.series_columns import SeriesColumns
from pcassoc.option_specs import LINK_SPECS, OPTION_SPECS, flag_spec, spec_at
from pcassoc.pipeline import (PS_TABLE_SCALARS, _PATH_KEYS, _SCHEMA, _check_values, load_pipeline,
                              run_option_values, run_pipeline)
from pcassoc.plot.figures import PLOT_FORMATS
from pcassoc.run_options import AssociationOptions, CityModel, FootprintSource
from pcassoc.sar import ps_products
from pcassoc.tiling import associate_tiles
from pcassoc.workflow import associate

_COMMANDS = typer.main.get_command(app).commands
_LINK = {p.opts[0]: p for p in _COMMANDS["link"].params}
_IDS = [s.field for s in OPTION_SPECS]
_ALL = (*OPTION_SPECS, *LINK_SPECS)
_FLAGGED = [s for s in _ALL if s.flag is not None]
_KEYED = [s for s in _ALL if s.section is not None]
#: a declared kind's TOML value types (a path is a string)
_TOML = {bool: (bool,), float: (int, float), int: (int,), str: (str,), Path: (str,),
         dict: (dict,)}
#: where the composite options go, by their declared owner
_DATACLASSES = {"CityModel": CityModel, "FootprintSource": FootprintSource,
                "SeriesColumns": SeriesColumns, "AssociationOptions": AssociationOptions}
_FUNCTIONS = {"associate": associate, "associate_tiles": associate_tiles,
              "read_lidar": read_lidar, "read_ps_product": ps_products.read_ps_product}
_READERS = (ps_products.read_depsi, ps_products.read_egms, ps_products.read_mapped_table)


def _name(option):
    return option.flag or f"{option.section}.{option.key}"


def _plain(value):
    return value.value if isinstance(value, Enum) else value


def _python_default(option):
    """The default of the option where its value goes (None: not given, the owner's own
    default applies)."""
    if option.owner in _DATACLASSES:
        fields = {f.name: f for f in dataclasses.fields(_DATACLASSES[option.owner])}
        default = fields[option.field].default
        return None if default is dataclasses.MISSING else default
    if option.owner == "AssociationOptions.look_angles_deg":
        return AssociationOptions().look_angles_deg
    if option.owner == "AssociationOptions.facets":
        return AssociationOptions().facets is not None
    parameters = inspect.signature(_FUNCTIONS[option.owner]).parameters
    if option.field not in parameters:  # read_ps_product's **options, for its readers
        defaults = {inspect.signature(r).parameters[option.field].default for r in _READERS
                    if option.field in inspect.signature(r).parameters}
        assert defaults, option.field
        return option.default if option.default in defaults else None
    default = parameters[option.field].default
    return None if default is inspect.Parameter.empty else default


def _other_value(option):
    """A valid value other than the default (a list of one for a repeatable option)."""
    if option.multiple:
        return [next(c for c in option.choices if c not in option.default)]
    if option.kind is bool:
        return not option.default
    if option.choices:
        return next(c for c in option.choices if c != option.default)
    return option.default * 0.5 if option.default else 0.25


def _invalid_value(option):
    if option.multiple:
        return ["nonsense"]
    if option.kind is bool:
        return "yes"
    if option.choices:
        return "nonsense"
    return (option.minimum - 1.0) if option.minimum is not None else float("nan")


@pytest.mark.parametrize("option", OPTION_SPECS, ids=_IDS)
def test_the_python_default_is_the_declared_one(option):
    fields = {f.name: f for f in dataclasses.fields(AssociationOptions)}
    assert option.field in fields
    assert getattr(AssociationOptions(), option.field) == option.default


@pytest.mark.parametrize("option", _ALL, ids=_name)
def test_the_python_default_is_the_declared_one_where_the_value_goes(option):
    assert _python_default(option) == option.default


@pytest.mark.parametrize("option", _FLAGGED, ids=_name)
def test_the_command_line_offers_it_with_the_declared_default_and_help(option):
    param = _LINK[option.flag]
    assert param.help == option.help
    repeated = option.multiple or option.kind is dict
    assert (param.multiple, param.required) == (repeated, option.required)
    if option.kind is bool:
        assert param.default is (False if option.negated else option.default)
    else:
        assert _plain(param.default) == (None if repeated else option.default)
    annotation = param.type_descriptor.annotation
    if repeated:
        (annotation,) = typing.get_args(annotation)
    if option.choices:
        assert tuple(e.value for e in annotation) == option.choices
    else:  # a table is given as repeated KEY=VALUE strings
        assert annotation is (str if option.kind is dict else option.kind)


_FOOTPRINT_FLAGS = ("--footprints", "--footprints-layer", "--footprints-crs", "--footprints-id")


@pytest.mark.parametrize("command, flags", [
    ("run", ("--workers", "--scheduler", "--keep-going", *_FOOTPRINT_FLAGS)),
    ("facets", ("--out", "--lidar-crs", *_FOOTPRINT_FLAGS)),
    ("plot", ("--lidar-crs",)),
    ("view", ("--lidar-crs",)),
])
def test_the_other_commands_take_the_same_declared_options(command, flags):
    params = {p.opts[0]: p for p in _COMMANDS[command].params}
    for flag in flags:
        ours, links = params[flag], _LINK[flag]
        assert ((ours.help, ours.default, ours.required, ours.multiple)
                == (links.help, links.default, links.required, links.multiple))


@pytest.mark.parametrize("option", _KEYED, ids=_name)
def test_a_pipeline_file_has_its_key_with_the_declared_type(option):
    types, required = _SCHEMA[option.section][option.key]
    if option.section == "ps" and option.key in PS_TABLE_SCALARS:
        # one per table in [ps] / [[ps]]: the command line repeats them, one per track
        assert option.multiple and types == _TOML[option.kind]
    else:
        assert types == ((list,) if option.multiple else _TOML[option.kind])
    assert required == (option.required or option.required_key)
    assert ((option.section, option.key) in _PATH_KEYS) == (option.kind is Path)


@pytest.mark.parametrize("option", OPTION_SPECS, ids=_IDS)
def test_a_pipeline_file_gives_it_under_its_key(option):
    types, required = _SCHEMA[option.section][option.key]
    assert not required and (bool in types) == (option.kind is bool)
    value = _other_value(option)
    config = {option.section: {option.key: value}}
    if option.field == "surface_prior":  # an estimated prior weighs the object decision
        config["link"]["decide"] = "object"
    options = AssociationOptions(**run_option_values(config))
    assert getattr(options, option.field) == (tuple(value) if option.multiple else value)


@pytest.mark.parametrize("option", OPTION_SPECS, ids=_IDS)
def test_a_bad_value_is_refused_by_name_everywhere(option, tmp_path):
    bad = _invalid_value(option)
    with pytest.raises(InputError, match=f"^{option.label}: expected"):
        AssociationOptions(**{option.field: bad})
    config = {"lidar": {"paths": ["a.laz"]}, "output": {"dir": "out"},
              option.section: {option.key: bad}}
    config.setdefault("lidar", {})["paths"] = ["a.laz"]
    with pytest.raises(ConfigError, match=f": {option.section}.{option.key}: expected"):
        _check_values(tmp_path / "p.toml", config)


def test_every_declared_flag_is_a_command_line_option_once():
    flags = [s.flag for s in _FLAGGED]
    assert len(set(flags)) == len(flags) and set(flags) <= set(_LINK)
    keys = [(s.section, s.key) for s in _KEYED]
    assert len(set(keys)) == len(keys)


def test_every_option_of_link_is_declared():
    # --seed is a FacetParams field, declared there ([facets] seed in pipelines)
    assert set(_LINK) - {s.flag for s in _FLAGGED} == {"--seed"}


def test_the_tile_options_have_the_same_defaults_in_pipelines():
    parameters = inspect.signature(run_pipeline).parameters
    for option in (flag_spec("--workers"), flag_spec("--scheduler"), flag_spec("--keep-going")):
        assert parameters[option.field].default == option.default


@pytest.mark.parametrize("section, key, bad, expected", [
    ("link", "compare", ["look", "nearest"],
     "link.compare: expected one of bhattacharyya, mahalanobis, euclidean, look, got "
     "'nearest'"),
    ("plots", "formats", ["png", "jpg"], "plots.formats: expected png or svg, got 'jpg'"),
])
def test_a_bad_item_of_a_declared_list_is_refused_by_key(section, key, bad, expected, tmp_path):
    config = {"lidar": {"paths": ["a.laz"]}, "ps": {"path": "ps.csv"}, "output": {"dir": "out"},
              section: {key: bad}}
    with pytest.raises(ConfigError, match=f": {expected}$"):
        _check_values(tmp_path / "p.toml", config)


def test_a_pipeline_gives_the_city_model_and_footprints_their_declared_keys(tmp_path):
    from pcassoc.pipeline import _association_options

    path = tmp_path / "p.toml"
    path.write_text('[lidar]\npaths = ["a.laz"]\nfootprints = "bag.gpkg"\n'
                    'footprints_id = "identificatie"\n[citymodel]\npath = "city.json"\n'
                    'spacing_m = 1\n[ps]\npath = "ps.csv"\n[output]\ndir = "out"\n')
    options = _association_options(path, load_pipeline(path), None)
    assert options.citymodel == CityModel(str(tmp_path / "city.json"), spacing_m=1.0)
    assert options.footprints == FootprintSource(str(tmp_path / "bag.gpkg"),
                                                 id_column="identificatie")
    path.write_text(path.read_text().replace("spacing_m = 1", "spacing_m = 0"))
    with pytest.raises(ConfigError, match="citymodel spacing_m: expected a length > 0 m, "
                                          "got 0.0$"):
        _association_options(path, load_pipeline(path), None)
