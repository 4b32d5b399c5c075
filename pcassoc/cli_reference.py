"""The command-line reference (docs/cli-reference.md), made from the commands themselves.

    python -m pcassoc.cli_reference > docs/cli-reference.md

Every command, argument and option with its metavar, default and help, as ``--help``
shows them (:mod:`pcassoc.cli_help`'s metavars), so the reference cannot drift from the
code: the test suite compares the file with what this prints.
"""

from __future__ import annotations

import enum

__all__ = ["reference_markdown"]


def _default(param) -> str:
    value = param.default
    if getattr(param, "is_flag", False) or value is None or callable(value):
        return ""
    if isinstance(value, (list, tuple)):
        return " ".join(str(getattr(v, "value", v)) for v in value)
    if isinstance(value, enum.Enum):
        value = value.value
    return "" if value == "" else f"`{value}`"


def _cell(text: str) -> str:
    return " ".join(text.split()).replace("|", "\\|")


def _table(params) -> list[str]:
    rows = ["| option | value | default | meaning |", "|---|---|---|---|"]
    for param in params:
        names = ", ".join(f"`{n}`" for n in [*param.opts, *param.secondary_opts])
        value = f"`{param.metavar}`" if param.metavar else ""
        rows.append(f"| {names} | {_cell(value)} | {_cell(_default(param))} | "
                    f"{_cell(param.help or '')} |")
    return rows


def reference_markdown() -> str:
    """docs/cli-reference.md's text."""
    import typer

    from .cli import app
    from .cli_help import set_metavars

    root = set_metavars(typer.main.get_command(app))
    lines = ["# Command-line reference", "",
             "Made from the commands themselves by `python -m pcassoc.cli_reference` (the "
             "tests check that this file is what it prints). [cli.md](cli.md) has the "
             "synopsis, pipelines and the Python API.", "",
             "## `pcassoc`", "", _cell(root.help or ""), "",
             "Global options go before the command (`pcassoc -q link …`).", "",
             *_table(p for p in root.params if p.param_type_name == "option"), ""]
    for name in sorted(root.commands):
        command = root.commands[name]
        arguments = [p for p in command.params if p.param_type_name == "argument"]
        options = [p for p in command.params if p.param_type_name == "option"]
        usage = " ".join(["pcassoc", name, *(a.metavar for a in arguments), "[OPTIONS]"])
        lines += [f"## `pcassoc {name}`", "", f"`{usage}`", "",
                  *(line.strip() for line in (command.help or "").strip().splitlines()), ""]
        for argument in arguments:
            lines += [f"- `{argument.metavar}`: {_cell(argument.help or '')}"]
        if arguments:
            lines.append("")
        lines += [*_table(options), ""]
    return "\n".join(lines)


if __name__ == "__main__":
    print(reference_markdown(), end="")
