"""The package as pip sees it: metadata, ranges, the tested versions, licence and citation."""

from __future__ import annotations

import email
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest
import yaml
from packaging.requirements import Requirement
from packaging.specifiers import SpecifierSet
from packaging.utils import canonicalize_name
from packaging.version import Version

ROOT = Path(__file__).resolve().parents[1]
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]


def _requirements() -> list[Requirement]:
    extras = PROJECT["optional-dependencies"]
    return [Requirement(r) for r in PROJECT["dependencies"] + extras["test"] + extras["tide"]]


def _constraints() -> dict[str, Version]:
    pins = {}
    for number, line in enumerate((ROOT / "constraints.txt").read_text().splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if line:
            requirement = Requirement(line)
            (spec,) = requirement.specifier
            assert spec.operator == "==", f"constraints.txt:{number}: not a pin: {line}"
            pins[canonicalize_name(requirement.name)] = Version(spec.version)
    return pins


@pytest.mark.parametrize("python", ["3.11", "3.12", "3.13"])
def test_supported_pythons_are_allowed(python):
    assert Version(python) in SpecifierSet(PROJECT["requires-python"])
    assert f"Programming Language :: Python :: {python}" in PROJECT["classifiers"]


def test_ranges_not_pins_and_the_tested_versions_inside_them():
    pins = _constraints()
    for requirement in _requirements():
        operators = {spec.operator for spec in requirement.specifier}
        assert "==" not in operators and "~=" not in operators, str(requirement)
        assert ">=" in operators, f"{requirement}: no lower bound"
        name = canonicalize_name(requirement.name)
        assert name in pins, f"{requirement.name} is not in constraints.txt"
        assert requirement.specifier.contains(pins[name], prereleases=True), (
            f"constraints.txt's {requirement.name} {pins[name]} is outside {requirement}")


def test_licence_and_citation():
    assert PROJECT["license"] == "MIT"
    assert (ROOT / "LICENSE").read_text().startswith("MIT License")
    citation = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert citation["cff-version"] == "1.2.0" and citation["type"] == "software"
    assert citation["version"] == PROJECT["version"] and citation["license"] == "MIT"
    dois = [reference.get("doi") for reference in citation["references"]]
    assert "10.1109/TGRS.2018.2844108" in dois


@pytest.mark.slow
def test_a_wheel_builds_without_warnings_and_carries_the_metadata(tmp_path):
    # pip's own build (an isolated environment with the build-system's setuptools), of a
    # copy: setuptools writes build/ into the tree it builds
    source = tmp_path / "source"
    shutil.copytree(ROOT, source, ignore=shutil.ignore_patterns(
        ".venv", ".git", "out", "build", "dist", "*.egg-info", "__pycache__", ".cache",
        ".pytest_cache"))
    wheels = tmp_path / "wheels"
    done = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-w", str(wheels), str(source)],
        capture_output=True, text=True, check=True)
    assert "deprecat" not in (done.stdout + done.stderr).lower()
    (wheel,) = wheels.glob("pcassoc-*.whl")
    with zipfile.ZipFile(wheel) as archive:
        names = archive.namelist()
        metadata = email.message_from_bytes(
            archive.read(next(n for n in names if n.endswith(".dist-info/METADATA"))))
    assert metadata["License-Expression"] == "MIT"
    assert metadata["Requires-Python"] == PROJECT["requires-python"]
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names)
    # the package data a non-editable install needs: the RD New + NAP grids
    assert any(n.startswith("pcassoc/geodesy/grids/") and n.endswith(".gsb") for n in names)
