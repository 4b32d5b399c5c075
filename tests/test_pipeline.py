"""Pipeline files: validation errors name the key and the file."""

from __future__ import annotations

import pytest

from conftest import REPO
from pcassoc.errors import ConfigError
from pcassoc.pipeline import load_pipeline

GOOD = '[lidar]\npaths = ["a.laz"]\n[output]\ndir = "out"\n'


@pytest.mark.parametrize("text, message", [
    (GOOD + "[extra]\nx = 1\n", "unknown section \\[extra\\]"),
    ('[lidar]\npaths = ["a.laz"]\ncrss = "EPSG:7415"\n[output]\ndir = "o"\n',
     "unknown key lidar.crss"),
    ('[lidar]\npaths = ["a.laz"]\n', "missing section \\[output\\]"),
    ('[lidar]\n[output]\ndir = "o"\n', "missing key lidar.paths"),
    ('[lidar]\npaths = "a.laz"\n[output]\ndir = "o"\n', "lidar.paths must be list"),
    (GOOD + "[facets]\nseed = 1.5\n", "facets.seed must be int"),
    (GOOD + "[facets]\nreconstruct_facades = 1\n", "facets.reconstruct_facades must be bool"),
    (GOOD + "[downsample]\nvoxel_m = true\n", "downsample.voxel_m must be"),
    (GOOD + '[facets]\ncovariance = "round"\n', None),
    ("[lidar\n", "not valid TOML"),
    ('[lidar]\npaths = []\n[output]\ndir = "o"\n', "non-empty list"),
])
def test_bad_pipeline_files(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    if message is None:  # valid syntax; the value is checked when the stage is built
        load_pipeline(path)
        return
    with pytest.raises(ConfigError, match=message) as caught:
        load_pipeline(path)
    assert str(path) in str(caught.value)


def test_paths_resolve_relative_to_the_file():
    config = load_pipeline(REPO / "pipelines" / "delft_sample.toml")
    assert config["lidar"]["paths"] == [str(REPO / "samples" / "delft" / "delft_lidar.laz")]
    assert config["output"]["dir"] == str(REPO / "out" / "delft_sample")


def test_bad_stage_value_is_a_config_error(tmp_path):
    from pcassoc.pipeline import run_pipeline

    sample = REPO / "samples" / "delft" / "delft_lidar.laz"
    path = tmp_path / "p.toml"
    path.write_text(f'[lidar]\npaths = ["{sample}"]\n[facets]\ncovariance = "round"\n'
                    '[output]\ndir = "out"\n')
    with pytest.raises(ConfigError, match="covariance"):
        run_pipeline(path)
    assert not (tmp_path / "out").exists()
