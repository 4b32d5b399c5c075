"""The chain from points to links: what it keeps in memory while it links."""

import ctypes
import gc
import weakref
from pathlib import Path

import numpy as np
import pytest

from pcassoc import chain
from pcassoc.io import read_lidar
from pcassoc.run_options import AssociationOptions
from pcassoc.workflow import read_scatterers

STREET = Path(__file__).parents[1] / "samples" / "street"


def test_the_facets_are_gone_before_the_link_unless_kept(monkeypatch):
    # their members are as large as the candidates: the link's grid must not sit beside them
    watched, alive_at_link = [], []
    extract, link = chain.extract_facets, chain.link

    def extract_watched(*args, **kwargs):
        facets = extract(*args, **kwargs)
        watched.append(weakref.ref(facets))
        return facets

    def link_looking(*args, **kwargs):
        gc.collect()
        alive_at_link.append(watched[-1]() is not None)
        return link(*args, **kwargs)

    monkeypatch.setattr(chain, "extract_facets", extract_watched)
    monkeypatch.setattr(chain, "link", link_looking)
    options = AssociationOptions()
    points = read_lidar([STREET / "street_lidar.laz"])
    scatterers = read_scatterers(STREET / "ps_street.csv", options, points.crs)
    dropped = chain.link_scene(points, scatterers, options, keep_facets=False, processes=1)
    kept = chain.link_scene(points, scatterers, options, keep_facets=True, processes=1)
    assert alive_at_link == [False, True]
    assert dropped.facets is None and len(kept.facets)
    assert np.array_equal(dropped.links.candidate, kept.links.candidate)


def _resident_kib() -> int:
    with open("/proc/self/status") as status:
        return next(int(line.split()[1]) for line in status if line.startswith("VmRSS:"))


def test_the_free_heap_goes_back_to_the_system():
    # arrays below glibc's mmap threshold come from the heap; with every tenth one kept,
    # the rest stays resident after it is freed until the heap is trimmed
    try:
        ctypes.CDLL(None).malloc_trim
        _resident_kib()
    except (AttributeError, OSError, TypeError):
        pytest.skip("glibc's malloc_trim and /proc/self/status needed")
    chain._release_free_heap()
    arrays = [np.ones(12_000) for _ in range(2_000)]  # 96 kB each, 192 MB in all
    kept = arrays[::10]
    del arrays
    before = _resident_kib()
    chain._release_free_heap()
    released = before - _resident_kib()
    assert released > 0.5 * 0.9 * 192_000_000 / 1024  # half the freed nine tenths, KiB
    assert all(float(a.sum()) == 12_000.0 for a in kept)
