"""The front page and the docs: size, the sections a new user looks for, links that resolve,
and no development history in the project's files."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")), ROOT / "samples" / "README.md"]
_LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
_FENCE = re.compile(r"^(```|~~~).*?^\1", re.S | re.M)


def _slug(heading: str) -> str:
    """GitHub's anchor of a Markdown heading: lower case, punctuation dropped (hyphens and
    underscores kept), spaces to hyphens."""
    text = re.sub(r"[`*_]{1,2}(?=\S)|(?<=\S)[`*_]{1,2}", "", heading.strip().lower())
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", text)
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def _anchors(page: Path) -> set[str]:
    text = _FENCE.sub("", page.read_text())
    seen: dict[str, int] = {}
    anchors = set()
    for heading in re.findall(r"^#{1,6}\s+(.+?)\s*#*\s*$", text, re.M):
        slug = _slug(heading)
        count = seen.get(slug, 0)
        anchors.add(slug if count == 0 else f"{slug}-{count}")
        seen[slug] = count + 1
    return anchors


def test_the_front_page_is_short_with_the_sections_a_new_user_looks_for():
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 300
    headings = set(re.findall(r"^## (.+)$", readme, re.M))
    assert {"Installation", "Quick start", "Citation"} <= headings


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(page):
    text = _FENCE.sub("", page.read_text())
    broken = []
    for target in _LINK.findall(text):
        if re.match(r"[a-z][a-z0-9+.-]*:", target) or target.startswith("<"):
            continue  # a URL (or an autolink), not a file of the project
        path, _, anchor = target.partition("#")
        file = (page.parent / path).resolve() if path else page
        if not file.exists():
            broken.append(f"{target}: no file {file.relative_to(ROOT) if ROOT in file.parents else file}")
        elif anchor and file.suffix == ".md" and anchor not in _anchors(file):
            broken.append(f"{target}: no heading with the anchor #{anchor}")
    assert not broken, f"{page.relative_to(ROOT)}: " + "; ".join(broken)


def test_the_anchor_rule_on_known_headings():
    # GitHub's anchors, written out by hand for three headings of the docs
    assert _slug("Walls on building footprints") == "walls-on-building-footprints"
    assert _slug("Building or street?") == "building-or-street"
    assert _slug("`pcassoc link`: the options") == "pcassoc-link-the-options"


_HISTORY = re.compile(
    r"\bissues? #?\d+\b|\bwork ?logs?\b|\b(this|previous|last|earlier|next) session\b", re.I)


def test_no_file_of_the_project_carries_development_history():
    files = [ROOT / "README.md", ROOT / "Makefile", ROOT / "pyproject.toml"]
    for folder, pattern in (("docs", "*.md"), ("pcassoc", "*.py"), ("pipelines", "*.toml"),
                            ("samples", "*"), ("benchmarks", "*.py")):
        files += [f for f in (ROOT / folder).rglob(pattern)
                  if f.is_file() and f.suffix in {".md", ".py", ".toml", ".txt", ""}
                  and "__pycache__" not in f.parts]
    found = [f"{f.relative_to(ROOT)}:{n}: {line.strip()[:80]}"
             for f in files for n, line in enumerate(f.read_text(errors="replace").splitlines(), 1)
             if _HISTORY.search(line)]
    assert not found, "\n".join(found)


def test_the_cli_reference_is_what_the_commands_say():
    # the file is generated: this guards against its drifting from the code, and says how
    # to bring it back
    from pcassoc.cli_reference import reference_markdown

    assert (ROOT / "docs" / "cli-reference.md").read_text() == reference_markdown(), (
        "docs/cli-reference.md is stale: python -m pcassoc.cli_reference > "
        "docs/cli-reference.md")


@pytest.mark.slow
def test_the_readmes_demo_output_is_what_the_demo_prints(tmp_path):
    import subprocess
    import sys

    text = (ROOT / "README.md").read_text()
    block = text[text.index("```text\n$ make demo\n"):]
    block = block[:block.index("```\n", 8)].splitlines()[3:]  # after the two command lines
    done = subprocess.run([sys.executable, "-m", "pcassoc", "run",
                           str(ROOT / "pipelines" / "delft_sample.toml")],
                          capture_output=True, text=True, cwd=ROOT, check=True)

    def normal(lines):
        # where the outputs went and how long the rays took differ from run to run
        return [re.sub(r"rays in [0-9.]+ s", "rays in T s",
                       re.sub(r"\S*/out/delft_sample", "OUT", line)) for line in lines]

    assert normal(done.stdout.splitlines()) == normal(block)
