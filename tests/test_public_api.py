"""The public API: every name of ``pcassoc.__all__`` resolves and shows a runnable example,
the Python examples of the README and docs import from ``pcassoc`` alone, and ``import
pcassoc`` stays light."""

from __future__ import annotations

import ast
import enum
import inspect
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import pcassoc

REPO = Path(__file__).resolve().parents[1]
DOCS = (REPO / "README.md", *sorted((REPO / "docs").glob("*.md")))

#: a fenced block: its indent, its info string and its text
FENCE = re.compile(r"^(?P<indent>[ \t]*)```(?P<info>[^\n`]*)\n(?P<body>.*?)^(?P=indent)```",
                   re.MULTILINE | re.DOTALL)
#: blocks of advanced material, which may import the deeper modules
ADVANCED = "python-advanced"

def _documented() -> list[str]:
    """The public functions and classes (not errors, enums or constants)."""
    names = []
    for name in pcassoc.__all__:
        value = getattr(pcassoc, name)
        if isinstance(value, type) and issubclass(value, (BaseException, enum.Enum)):
            continue
        if inspect.isclass(value) or inspect.isfunction(value):
            names.append(name)
    return names


def _python_blocks() -> list[tuple[str, int, str, str]]:
    """(file, line, info string, code) of every ```python block of the README and docs."""
    blocks = []
    for path in DOCS:
        text = path.read_text()
        for match in FENCE.finditer(text):
            info = match["info"].strip()
            if info.split(" ")[0] in ("python", "py", ADVANCED):
                line = text.count("\n", 0, match.start()) + 1
                blocks.append((path.name, line, info, textwrap.dedent(match["body"])))
    return blocks


def _deep_uses(code: str) -> list[str]:
    """What a block takes from pcassoc other than its public names: imports of a
    submodule, names ``from pcassoc import`` that are not public, ``pcassoc.<sub>``."""
    public = set(pcassoc.__all__)
    found = []
    tree = ast.parse(code)
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [f"import {a.name}" for a in node.names if a.name.startswith("pcassoc.")]
        elif isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "pcassoc":
            if node.module != "pcassoc":
                found.append(f"from {node.module} import …")
            else:
                found += [f"from pcassoc import {a.name}" for a in node.names
                          if a.name not in public]
        elif (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
              and node.value.id == "pcassoc" and node.attr not in public):
            found.append(f"pcassoc.{node.attr}")
    return found


def test_the_public_api_is_a_deliberate_few_dozen_names():
    assert 35 <= len(pcassoc.__all__) <= 50, len(pcassoc.__all__)
    assert len(set(pcassoc.__all__)) == len(pcassoc.__all__)
    assert set(pcassoc.__all__) <= set(dir(pcassoc))


@pytest.mark.parametrize("name", pcassoc.__all__)
def test_every_public_name_resolves(name):
    assert getattr(pcassoc, name) is not None


@pytest.mark.parametrize("name", _documented())
def test_every_public_function_and_class_has_a_doctested_example(name):
    doc = inspect.getdoc(getattr(pcassoc, name)) or ""
    section = re.search(r"^Examples\n-{8,}\n(?P<body>.*?)(?=^\S[^\n]*\n-{3,}\n|\Z)", doc,
                        re.MULTILINE | re.DOTALL)
    assert section, f"pcassoc.{name}: no Examples section in its docstring"
    assert re.search(r"^>>> ", section["body"], re.MULTILINE), (
        f"pcassoc.{name}: its Examples section has no >>> line")


def test_the_docs_have_python_examples():
    assert any(info == "python" for _, _, info, _ in _python_blocks())


@pytest.mark.parametrize("block", _python_blocks(),
                         ids=lambda block: f"{block[0]}:{block[1]}")
def test_docs_examples_import_from_pcassoc_alone(block):
    name, line, info, code = block
    if info == ADVANCED:
        pytest.skip(f"{name}:{line}: advanced material")
    deep = _deep_uses(code)
    assert not deep, f"{name}:{line}: {', '.join(deep)} (use the names of pcassoc.__all__)"


def test_import_pcassoc_loads_no_numba():
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_THREADING_LAYER")}
    code = ("import sys, pcassoc\n"
            "dir(pcassoc), pcassoc.__all__, pcassoc.InputError, pcassoc.Surface\n"
            "print(sorted(m for m in ('numba', 'open3d', 'pyproj', 'dask') if m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, timeout=300, cwd=REPO)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"
