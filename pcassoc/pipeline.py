"""Declarative TOML pipelines, executed by ``pcassoc run``.

A pipeline file names its inputs and the options of each stage; paths are relative to
the file.  Every key is validated before anything runs: an unknown key, a missing key or
a wrong type is one :class:`~pcassoc.errors.ConfigError` naming the key and the file.

Example (``pipelines/delft_sample.toml``)::

    [lidar]
    paths = ["../samples/delft/delft_lidar.laz"]
    crs = "EPSG:7415"          # optional: overrides the files' own CRS
    sigma_m = 0.1              # optional

    [downsample]
    voxel_m = 0.0              # 0: off

    [facets]                   # optional: any FacetParams field
    seed = 0

    [output]
    dir = "../out/delft_sample"
"""

from __future__ import annotations

import dataclasses
import logging
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .constants import DEFAULT_LIDAR_SIGMA_M
from .errors import ConfigError
from .export import write_facets
from .facets import FacetParams, WallParams, extract_facets, voxel_downsample
from .io import read_lidar
from .report import facets_summary

__all__ = ["PipelineResult", "load_pipeline", "run_pipeline"]

log = logging.getLogger(__name__)

_NUMBER = (int, float)

#: section -> key -> (accepted types, required)
_SCHEMA: dict[str, dict[str, tuple[tuple[type, ...], bool]]] = {
    "lidar": {
        "paths": ((list,), True),
        "crs": ((str,), False),
        "classes": ((list,), False),
        "sigma_m": (_NUMBER, False),
    },
    "downsample": {"voxel_m": (_NUMBER, False)},
    "facets": {
        f.name: ((bool,) if f.type in ("bool", bool) else (str,) if f.type in ("str", str)
                 else (int,) if f.type in ("int", int) else _NUMBER, False)
        for f in dataclasses.fields(FacetParams) if f.name != "walls"
    },
    # lidar_sigma_m is derived from the points' own precision ([lidar] sigma_m)
    "walls": {f.name: (_NUMBER, False) for f in dataclasses.fields(WallParams)
              if f.name != "lidar_sigma_m"},
    "output": {"dir": ((str,), True)},
}
_REQUIRED_SECTIONS = ("lidar", "output")


@dataclass(frozen=True)
class PipelineResult:
    """What a pipeline run produced: output files and a printable report."""

    outputs: dict[str, Path]
    report: str


def load_pipeline(path: str | Path) -> dict[str, Any]:
    """Read and validate a pipeline file; paths are resolved relative to it."""
    path = Path(path)
    try:
        with open(path, "rb") as handle:
            config = tomllib.load(handle)
    except FileNotFoundError:
        raise ConfigError(f"{path}: pipeline file not found") from None
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{path}: not valid TOML ({error})") from None
    for section in config:
        if section not in _SCHEMA:
            raise ConfigError(
                f"{path}: unknown section [{section}]; expected one of {', '.join(_SCHEMA)}"
            )
    for section in _REQUIRED_SECTIONS:
        if section not in config:
            raise ConfigError(f"{path}: missing section [{section}]")
    for section, values in config.items():
        if not isinstance(values, dict):
            raise ConfigError(f"{path}: {section} must be a [section] table")
        schema = _SCHEMA[section]
        for key, value in values.items():
            if key not in schema:
                raise ConfigError(
                    f"{path}: unknown key {section}.{key}; expected one of {', '.join(schema)}"
                )
            types, _ = schema[key]
            if isinstance(value, bool) and bool not in types or not isinstance(value, types):
                names = " or ".join(t.__name__ for t in types)
                raise ConfigError(
                    f"{path}: {section}.{key} must be {names}, got {type(value).__name__} "
                    f"{value!r}"
                )
        for key, (_, required) in schema.items():
            if required and key not in values:
                raise ConfigError(f"{path}: missing key {section}.{key}")
    lidar_paths = config["lidar"]["paths"]
    if not lidar_paths or not all(isinstance(p, str) for p in lidar_paths):
        raise ConfigError(f"{path}: lidar.paths must be a non-empty list of file paths")
    sigma = config["lidar"].get("sigma_m", DEFAULT_LIDAR_SIGMA_M)
    if not (math.isfinite(sigma) and sigma > 0):
        raise ConfigError(f"{path}: lidar.sigma_m must be a precision > 0 m, got {sigma}")
    classes = config["lidar"].get("classes", [])
    if not all(isinstance(c, int) and not isinstance(c, bool) and 0 <= c <= 255
               for c in classes):
        raise ConfigError(f"{path}: lidar.classes must be ASPRS class codes 0-255, got {classes}")
    voxel = config.get("downsample", {}).get("voxel_m", 0.0)
    if not (math.isfinite(voxel) and voxel >= 0):
        raise ConfigError(f"{path}: downsample.voxel_m must be >= 0 m, got {voxel}")
    base = path.resolve().parent
    config["lidar"]["paths"] = [str((base / p).resolve()) for p in lidar_paths]
    config["output"]["dir"] = str((base / config["output"]["dir"]).resolve())
    return config


def run_pipeline(path: str | Path, *, progress: bool = False) -> PipelineResult:
    """Run a pipeline file end to end; see the module doc for its format."""
    config = load_pipeline(path)
    # build every stage's options before reading anything: a bad value fails fast
    try:
        params = FacetParams(
            **config.get("facets", {}), walls=WallParams(**config.get("walls", {}))
        )
    except (ValueError, TypeError) as error:
        raise ConfigError(f"{path}: [facets]/[walls]: {error}") from None
    lidar = config["lidar"]
    points = read_lidar(
        lidar["paths"],
        crs=lidar.get("crs"),
        classes=lidar.get("classes"),
        sigma_m=float(lidar.get("sigma_m", DEFAULT_LIDAR_SIGMA_M)),
        progress=progress,
    )
    voxel_m = float(config.get("downsample", {}).get("voxel_m", 0.0))
    points = voxel_downsample(points, voxel_m)
    facets = extract_facets(points, params, progress=progress)
    outputs = write_facets(facets, config["output"]["dir"])
    report = facets_summary(facets)
    return PipelineResult(outputs, report)
