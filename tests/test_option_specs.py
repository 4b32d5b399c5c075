"""The declared run options: the command line, pipeline files and Python defaults agree."""

from __future__ import annotations

import dataclasses

import pytest
import typer.main

from pcassoc.cli import app
from pcassoc.errors import ConfigError, InputError
from pcassoc.option_specs import OPTION_SPECS
from pcassoc.pipeline import _SCHEMA, _check_values, run_option_values
from pcassoc.run_options import AssociationOptions

_LINK = {p.opts[0]: p for p in typer.main.get_command(app).commands["link"].params}
_IDS = [s.field for s in OPTION_SPECS]


def _other_value(option):
    """A valid value other than the default."""
    if option.kind is bool:
        return not option.default
    if option.choices:
        return next(c for c in option.choices if c != option.default)
    return option.default * 0.5 if option.default else 0.25


def _invalid_value(option):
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


@pytest.mark.parametrize("option", OPTION_SPECS, ids=_IDS)
def test_the_command_line_offers_it_with_the_declared_default_and_help(option):
    param = _LINK[option.flag]
    assert param.help == option.help
    default = param.default.value if hasattr(param.default, "value") else param.default
    assert default == (False if option.negated else option.default)
    if option.choices:
        assert tuple(e.value for e in param.type_descriptor.annotation) == option.choices


@pytest.mark.parametrize("option", OPTION_SPECS, ids=_IDS)
def test_a_pipeline_file_gives_it_under_its_key(option):
    types, required = _SCHEMA[option.section][option.key]
    assert not required and (bool in types) == (option.kind is bool)
    value = _other_value(option)
    config = {option.section: {option.key: value}}
    if option.field == "surface_prior":  # an estimated prior weighs the object decision
        config["link"]["decide"] = "object"
    options = AssociationOptions(**run_option_values(config))
    assert getattr(options, option.field) == value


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
    flags = [s.flag for s in OPTION_SPECS]
    assert len(set(flags)) == len(flags) and set(flags) <= set(_LINK)
    keys = [(s.section, s.key) for s in OPTION_SPECS]
    assert len(set(keys)) == len(keys)
