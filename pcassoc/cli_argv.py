"""The command line's arguments as the shell gives them, in the form the options take.

``pcassoc link --lidar tiles/*.laz`` reaches pcassoc as ``--lidar t1.laz t2.laz t3.laz``:
the shell has expanded the glob.  click's options take one value each (an option with a
variable number of values is not possible there), so the LAS/LAZ files after one
``--lidar`` are spread into one ``--lidar`` each before click parses them.  Only tokens
that name a LAS/LAZ file are taken, so a positional argument after the tiles (the run
folder of ``pcassoc plot``) stays one.
"""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["spread_tile_lists"]

#: The options that take LAS/LAZ tiles, repeated or several after one.
TILE_LIST_OPTIONS = ("--lidar",)
_TILE_SUFFIXES = (".las", ".laz")


def _is_tile(token: str) -> bool:
    return not token.startswith("-") and token.lower().endswith(_TILE_SUFFIXES)


def spread_tile_lists(argv: Sequence[str]) -> list[str]:
    """``argv`` with ``--lidar A B C`` (and ``--lidar=A B C``) written ``--lidar A --lidar
    B --lidar C``; everything else, and everything after ``--``, as it was.

    >>> spread_tile_lists(["link", "--lidar", "a.laz", "b.LAS", "--ps", "p.csv"])
    ['link', '--lidar', 'a.laz', '--lidar', 'b.LAS', '--ps', 'p.csv']
    >>> spread_tile_lists(["plot", "--lidar", "a.laz", "out/run"])
    ['plot', '--lidar', 'a.laz', 'out/run']
    """
    out: list[str] = []
    tokens = list(argv)
    i = 0
    while i < len(tokens):
        token = tokens[i]
        if token == "--":
            return out + tokens[i:]
        option = next((o for o in TILE_LIST_OPTIONS if token == o or token.startswith(o + "=")),
                      None)
        if option is None:
            out.append(token)
            i += 1
            continue
        if token == option:
            out.extend(tokens[i:i + 2])  # the option and its first value
            i += 2
        else:
            out.append(token)
            i += 1
        while i < len(tokens) and _is_tile(tokens[i]):
            out.extend([option, tokens[i]])
            i += 1
    return out
