"""The command line's options, made from their declarations (:mod:`pcassoc.option_specs`).

:func:`with_run_options` adds one ``--flag`` per declared run option to a typer command: its
type (a choice for options with choices), default and help come from the declaration,
and the command receives the values as one ``run_options`` dict (field → value, a
``--no-…`` flag already turned into its field's value) to pass to ``AssociationOptions``.

:func:`with_declared_options` gives a command's own parameters, named like declared flags
(``ps_format`` for ``--ps-format``), their option from the declaration: the command lists
the names, the declaration says the rest.
"""

from __future__ import annotations

import functools
import inspect
from enum import Enum
from typing import Annotated, Callable, Optional

import typer

from .option_specs import OPTION_SPECS, OptionSpec

__all__ = ["choice_type", "with_declared_options", "with_run_options"]


@functools.cache
def choice_type(spec: OptionSpec) -> type[Enum]:
    """A str Enum of the spec's choices (typer shows and checks them as a choice), named
    after its parameter (``PsFormat`` for ``--ps-format``)."""
    name = (spec.parameter or spec.field).title().replace("_", "")
    return Enum(name, {c: c for c in spec.choices}, type=str)


def _parameter(spec: OptionSpec) -> inspect.Parameter:
    """The typer parameter of one option (without a default when it is required)."""
    annotation = choice_type(spec) if spec.choices else spec.kind
    if spec.kind is bool:
        default = False if spec.negated else spec.default
    elif spec.required:
        default = inspect.Parameter.empty
        if spec.multiple:  # repeatable, at least once
            annotation = list[annotation]
    elif spec.multiple or spec.kind is dict:
        # repeated; a table is repeated KEY=VALUE strings (a TOML table in pipelines)
        annotation = Optional[list[str if spec.kind is dict else annotation]]
        default = None  # typer's "not given" of a repeatable option
    elif spec.default is None:
        annotation, default = Optional[annotation], None
    else:
        default = annotation(spec.default) if spec.choices else spec.default
    option = typer.Option(spec.flag, help=spec.help)
    return inspect.Parameter(spec.parameter, inspect.Parameter.KEYWORD_ONLY, default=default,
                             annotation=Annotated[annotation, option])


def _plain(given: object) -> object:
    """A command-line value with its choices as their strings."""
    if isinstance(given, Enum):
        return given.value
    if isinstance(given, list):
        return [_plain(item) for item in given]
    return given


def _value(spec: OptionSpec, given: object) -> object:
    """The field's value from what the command line gave."""
    if spec.kind is bool and spec.negated:
        return not given
    return _plain(given)


def with_run_options(*fields: str) -> Callable[[Callable], Callable]:
    """Decorate a typer command (which takes ``run_options``) with the options of
    ``fields`` (default: every declared run option), after its own parameters."""
    specs = [s for s in OPTION_SPECS if not fields or s.field in fields]

    def decorate(command: Callable) -> Callable:
        own = [p for name, p in inspect.signature(command, eval_str=True).parameters.items()
               if name != "run_options"]

        @functools.wraps(command)
        def run(**given):
            values = {s.field: _value(s, given.pop(s.parameter)) for s in specs}
            return command(**given, run_options=values)

        run.__signature__ = inspect.Signature(own + [_parameter(s) for s in specs])
        return run

    return decorate


def with_declared_options(*specs: OptionSpec) -> Callable[[Callable], Callable]:
    """Decorate a typer command whose parameters include one per spec, named like its
    flag (``--ps-format``: ``ps_format``; written bare, keyword-only): each becomes the
    declared option (type, default, help, choices).  The command receives the values as
    typer parses them, choices as their strings (raw: ``no_facets`` is True when given)."""
    by_name = {s.parameter: s for s in specs}

    def decorate(command: Callable) -> Callable:
        signature = inspect.signature(command, eval_str=True)
        missing = sorted(set(by_name) - set(signature.parameters))
        if missing:
            raise TypeError(f"{command.__name__}: no parameter for {', '.join(missing)}")
        # keyword-only, all: a declared option's default then need not precede the others'
        parameters = [_parameter(by_name[name]) if name in by_name
                      else p.replace(kind=inspect.Parameter.KEYWORD_ONLY)
                      for name, p in signature.parameters.items()]

        @functools.wraps(command)
        def run(**given):
            return command(**{name: _plain(value) if name in by_name else value
                              for name, value in given.items()})

        run.__signature__ = signature.replace(parameters=parameters)
        return run

    return decorate
