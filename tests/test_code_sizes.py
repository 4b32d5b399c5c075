"""Sizes a person can hold: no module of pcassoc over 600 lines, no function over 100.

A compiled kernel may be longer when splitting it would cost the compiler its view of
the loop (named in ``KERNELS`` with the reason beside it in the code)."""

from __future__ import annotations

import ast

from conftest import REPO

MAX_MODULE_LINES = 600
MAX_FUNCTION_LINES = 100
#: module path → compiled functions allowed to be longer
KERNELS = {"pcassoc/association/kernel.py": {"_search_kernel"}}


def _modules():
    return sorted((REPO / "pcassoc").rglob("*.py"))


def test_no_module_is_over_600_lines():
    big = {str(p.relative_to(REPO)): n for p in _modules()
           if (n := len(p.read_text().splitlines())) > MAX_MODULE_LINES}
    assert not big, big


def test_no_function_is_over_100_lines_outside_the_kernels():
    long = {}
    for path in _modules():
        name = str(path.relative_to(REPO))
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                lines = node.end_lineno - node.lineno + 1
                if lines > MAX_FUNCTION_LINES and node.name not in KERNELS.get(name, ()):
                    long[f"{name}:{node.lineno} {node.name}"] = lines
    assert not long, long
