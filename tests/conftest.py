"""Shared fixtures: the real third-party files in ../shared/data (skipped when absent)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("PCASSOC_SHARED_DATA", REPO.parent / "shared" / "data"))

# samples/ is not a package that gets installed; its generator is imported by path.
sys.path.insert(0, str(REPO / "samples"))


def shared_file(relative: str) -> Path:
    """Path of a file in ../shared/data, or skip the test when it is not there."""
    path = SHARED_DATA / relative
    if not path.exists():
        pytest.skip(f"real test data not available: {path} (a clone without ../shared/)")
    return path


@pytest.fixture
def shared_data() -> Path:
    """The ../shared/data folder; skips the test when it is absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"real test data not available: {SHARED_DATA} (a clone without ../shared/)")
    return SHARED_DATA


def one_line(err: pytest.ExceptionInfo, *parts: str) -> str:
    """The error's message, checked to be one line containing every part."""
    message = str(err.value)
    assert "\n" not in message
    for part in parts:
        assert part in message, message
    return message


def assert_one_line_error(result, *words: str) -> str:
    """A ``pcassoc`` run (subprocess.CompletedProcess) that failed with exit 1 and one
    ``pcassoc: error:`` line on stderr containing every word; returns that line."""
    assert result.returncode == 1, (result.stdout, result.stderr)
    assert "Traceback" not in result.stderr
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("pcassoc: error:"), lines[0]
    for word in words:
        assert word in lines[0], f"{word!r} not in {lines[0]!r}"
    return lines[0]


def doppler_toml(history) -> str:
    """The product's Doppler history as a TOML [doppler] table (after every other key)."""
    table = history.to_mapping()
    lines = ["[doppler]"] + [f"{k} = {table[k]!r}" for k in
                             ("steering_rate_rad_s", "chirp_rate_hz_s", "first_range_time_s")]
    for burst in table["bursts"]:
        lines += ["[[doppler.bursts]]", f'mid_time = "{burst["mid_time"]}"']
        lines += [f"{k} = {burst[k]!r}" for k in ("dc_t0_s", "dc_coefficients", "fm_t0_s",
                                                   "fm_coefficients")]
    return "\n".join(lines) + "\n"
