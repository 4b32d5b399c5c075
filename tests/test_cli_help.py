"""One grammar for the command line: every command's help as a user reads it, each option
with help and a conventional metavar, one meaning per option name, enumerations as
choices."""

from __future__ import annotations

import re

import pytest
import typer

from cli_run import run_many
from pcassoc.cli import app
from pcassoc.cli_help import metavar_of, set_metavars

COMMAND = set_metavars(typer.main.get_command(app))
SUBCOMMANDS = sorted(COMMAND.commands)
#: Options whose help differs by command because what they name does: the output of
#: each command, and the scatterers in radar (position) or map coordinates (link).
_MEANING_BY_COMMAND = {"--out", "--ps", "--lidar"}


def _options():
    for name in SUBCOMMANDS:
        for param in COMMAND.commands[name].params:
            if param.param_type_name == "option":
                yield name, param


def test_every_command_has_help_without_type_names():
    runs = run_many({name or "pcassoc": [*([name] if name else []), "--help"]
                     for name in ["", *SUBCOMMANDS]})
    for name, result in runs.items():
        assert result.returncode == 0, f"{name}: {result.stderr}"
        assert "Usage" in result.stdout
        # typer's own metavars name Python types: <bool>, <str>, <list[Path]>, <path>
        assert not re.findall(r"<[a-z][a-zA-Z_\[\]]*>", result.stdout), name


def test_every_option_has_help_and_a_metavar():
    for command, param in _options():
        assert param.help and param.help.strip(), f"{command} {param.opts[0]}: no help"
        assert param.metavar is not None, f"{command} {param.opts[0]}"
        if getattr(param, "is_flag", False):
            assert param.metavar == "", f"{command} {param.opts[0]}: a flag shows no value"
        else:
            assert re.fullmatch(r"[A-Z][A-Z_=]*|\[[A-Za-z0-9_.|-]+\]", param.metavar), (
                f"{command} {param.opts[0]}: metavar {param.metavar!r}")


def test_an_option_name_means_one_thing_in_every_command():
    helps: dict[str, set[str]] = {}
    kinds: dict[str, set[str]] = {}
    for _, param in _options():
        helps.setdefault(param.opts[0], set()).add(param.help)
        kinds.setdefault(param.opts[0], set()).add(metavar_of(param))
    for name, texts in helps.items():
        if name not in _MEANING_BY_COMMAND:
            assert len(texts) == 1, f"{name}: {sorted(texts)}"
        assert len(kinds[name]) == 1, f"{name}: values {sorted(kinds[name])}"


@pytest.mark.parametrize("flag, choices", [
    ("--sensor", ["sentinel-1", "envisat", "ers"]),
    ("--ps-quality", ["coherence", "amplitude_dispersion"]),
    ("--egms-height", ["height_wgs84", "height"]),
    ("--ps-series-unit", ["mm", "m"]),
    ("--method", ["bhattacharyya", "mahalanobis", "euclidean", "look"]),
    ("--plot", ["png", "svg"]),
])
def test_enumerations_are_choices_with_one_spelling(flag, choices):
    metavars = {metavar_of(p) for _, p in _options() if p.opts[0] == flag}
    assert metavars == {"[" + "|".join(choices) + "]"}


def test_a_value_outside_the_choices_is_a_usage_error_naming_them():
    result = run_many({"bad": ["link", "--ps", "x.csv", "--out", "o", "--sensor", "asar"]})["bad"]
    assert result.returncode == 2
    assert "--sensor" in result.stderr and "sentinel-1" in result.stderr
