"""The command line's run options, made from their declarations (:mod:`pcassoc.option_specs`).

:func:`with_run_options` adds one ``--flag`` per declared option to a typer command: its
type (a choice for options with choices), default and help come from the declaration,
and the command receives the values as one ``run_options`` dict (field → value, a
``--no-…`` flag already turned into its field's value) to pass to ``AssociationOptions``.
"""

from __future__ import annotations

import functools
import inspect
from enum import Enum
from typing import Annotated, Callable

import typer

from .option_specs import OPTION_SPECS, OptionSpec

__all__ = ["with_run_options"]


@functools.cache
def _choice_type(spec: OptionSpec) -> type[Enum]:
    """A str Enum of the spec's choices (typer shows and checks them as a choice)."""
    return Enum(spec.field.title().replace("_", ""), {c: c for c in spec.choices}, type=str)


def _parameter(spec: OptionSpec) -> inspect.Parameter:
    """The typer parameter of one option."""
    if spec.kind is bool:
        annotation, default = bool, (False if spec.negated else spec.default)
    elif spec.choices:
        annotation = _choice_type(spec)
        default = annotation(spec.default)
    else:
        annotation, default = spec.kind, spec.default
    option = typer.Option(spec.flag, help=spec.help)
    return inspect.Parameter(spec.parameter, inspect.Parameter.KEYWORD_ONLY, default=default,
                             annotation=Annotated[annotation, option])


def _value(spec: OptionSpec, given: object) -> object:
    """The field's value from what the command line gave."""
    if spec.kind is bool and spec.negated:
        return not given
    if isinstance(given, Enum):
        return given.value
    return given


def with_run_options(*fields: str) -> Callable[[Callable], Callable]:
    """Decorate a typer command (which takes ``run_options``) with the options of
    ``fields`` (default: every declared option), after its own parameters."""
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
