"""The command line's help in the conventions of Unix tools: metavars that say what a value
is (``DIR``, ``CRS``, ``FLOAT``, ``[png|svg]``), none on flags.

typer shows each option's Python type instead (``<bool>``, ``<list[Path]>``, ``<str>``),
which reads as a programming detail.  :func:`set_metavars` gives every option and
argument of the command tree that names none a metavar from its click type and name, so
a new option follows the convention without declaring one.
"""

from __future__ import annotations

from pathlib import Path
from typing import get_args, get_origin

__all__ = ["metavar_of", "set_metavars"]

#: Metavars by the option's name, where the type alone says too little.
_BY_NAME = {"--out": "PATH", "--lidar": "TILE", "--ps": "FILE", "--scheduler": "ADDRESS",
            "--workers": "N", "--plot-ps": "ID", "--ps-column": "KEY=COLUMN",
            "--ps-series": "REGEX", "--stack": "ID"}


def _kind(param) -> tuple[str, tuple]:
    """("flag" | "choice" | "path" | "float" | "int" | "text", choices) of a parameter:
    from typer's type descriptor where there is one (typer with its own click), else
    from the click type."""
    if getattr(param, "is_flag", False) or getattr(param, "count", False):
        return "flag", ()
    descriptor = getattr(param, "type_descriptor", None)
    if descriptor is not None:
        if descriptor.is_choice:
            return "choice", tuple(getattr(c, "value", c) for c in descriptor.choices or ())
        annotation = descriptor.annotation
        element = get_args(annotation)[0] if get_origin(annotation) is list else annotation
        if descriptor.is_path or element is Path:
            return "path", ()
        return {float: "float", int: "int"}.get(element, "text"), ()
    # click's own types, told apart by name (importing click would cost every start-up)
    kind = param.type
    if getattr(kind, "choices", None) is not None:
        return "choice", tuple(kind.choices)
    if type(kind).__name__ == "Path":
        return "path", ()
    return {"float": "float", "integer": "int"}.get(getattr(kind, "name", ""), "text"), ()


def metavar_of(param) -> str:
    """The metavar of ``param`` ('' for a flag): its name's (:data:`_BY_NAME`), else one
    from its type and name.

    >>> import typer
    >>> from pcassoc.cli import app
    >>> link = typer.main.get_command(app).commands["link"]
    >>> sorted((p.opts[0], metavar_of(p)) for p in link.params
    ...        if p.opts[0] in ("--lidar-crs", "--no-facets", "--gate", "--decide"))
    ... # doctest: +NORMALIZE_WHITESPACE
    [('--decide', '[object|candidate]'), ('--gate', 'FLOAT'), ('--lidar-crs', 'CRS'),
     ('--no-facets', '')]
    """
    kind, choices = _kind(param)
    if kind == "flag":
        return ""
    if kind == "choice":
        return "[" + "|".join(str(c) for c in choices) + "]"
    names = [n for n in param.opts if n.startswith("--")]
    name = names[0] if names else ""
    if name in _BY_NAME:
        return _BY_NAME[name]
    if kind == "path":
        return "FILE"
    if kind == "float":
        return "DEG" if name.endswith(("-deg", "-incidence", "-heading")) else "FLOAT"
    if kind == "int":
        return "N"
    if name.endswith("-crs") or name == "--crs":
        return "CRS"
    return "TEXT"


def set_metavars(command):
    """``command`` (and its subcommands) with a metavar on every option that has none."""
    for param in command.params:
        if param.metavar is not None:
            continue
        if param.param_type_name == "option":
            param.metavar = metavar_of(param)
        else:
            # an argument's name (RUN_DIR, PIPELINE) says what it is: no type beside it
            param.metavar = param.name.upper()
            if hasattr(param, "display_type_rich"):
                param.display_type_rich = lambda ctx=None: None
    help_option = command.get_help_option

    def blank_help_option(ctx, _made=help_option):
        option = _made(ctx)
        if option is not None:
            option.metavar = ""
        return option

    command.get_help_option = blank_help_option
    for sub in getattr(command, "commands", {}).values():
        set_metavars(sub)
    return command
