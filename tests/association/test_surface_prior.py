"""pcassoc.association.surface_prior: the densities EM finds against the ones the scatterers
were drawn with."""

from __future__ import annotations

import numpy as np
import pytest

from pcassoc.association.link import gate_chi2
from pcassoc.association.surface_prior import estimate_surface_density
from pcassoc.constants import Surface
from pcassoc.types import Candidates, Scatterers


def scene(seed=3, strip=120, ground=120, sigma_m=0.25):
    """Candidates every 0.25 m on a 30 m × 30 m ground, the strip 0 ≤ x < 0.5 m of it a
    dihedral; scatterers drawn uniformly on each part (``strip`` on 15 m², ``ground`` on
    the other 885 m²), then moved by isotropic noise of ``sigma_m``."""
    rng = np.random.default_rng(seed)
    x, y = np.meshgrid(np.arange(-15.0, 15.0, 0.25) + 0.125, np.arange(0.0, 30.0, 0.25) + 0.125)
    xyz = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    on_strip = (xyz[:, 0] >= 0.0) & (xyz[:, 0] < 0.5)
    surface = np.where(on_strip, Surface.DIHEDRAL, Surface.GROUND).astype(np.uint8)
    n = len(xyz)
    cov6 = np.tile([1e-4, 0, 0, 1e-4, 0, 1e-4], (n, 1)).astype(float)
    candidates = Candidates(xyz, cov6, np.zeros(n, np.int64), np.full(n, -1, np.int64),
                            surface, np.arange(n), area_m2=np.full(n, 0.0625))
    at_strip = np.column_stack([rng.uniform(0.0, 0.5, strip), rng.uniform(0, 30, strip)])
    elsewhere = []
    while len(elsewhere) < ground:
        p = rng.uniform([-15.0, 0.0], [15.0, 30.0])
        if not 0.0 <= p[0] < 0.5:
            elsewhere.append(p)
    truth = np.vstack([at_strip, np.array(elsewhere)])
    noisy = np.column_stack([truth, np.zeros(len(truth))]) + rng.normal(0, sigma_m,
                                                                        (len(truth), 3))
    cov = np.repeat((sigma_m**2 * np.eye(3))[None], len(truth), axis=0)
    return Scatterers(tuple(f"P{k}" for k in range(len(truth))), noisy, cov), candidates


def test_em_recovers_the_density_the_scatterers_were_drawn_with():
    """120 scatterers on the 15 m² strip and 120 on 885 m² of ground: the strip holds
    (120 / 15) / (120 / 885) = 59 times as many per m²."""
    scatterers, candidates = scene()
    density = estimate_surface_density(scatterers, candidates, gate_chi2(0.999))
    assert density[Surface.GROUND] == 1.0
    assert density[Surface.DIHEDRAL] == pytest.approx(59.0, rel=0.25)
    assert density[Surface.ROOF] == 1.0  # a kind the candidates do not have


def test_the_same_input_gives_the_same_densities():
    scatterers, candidates = scene(strip=60, ground=200)
    first = estimate_surface_density(scatterers, candidates, gate_chi2(0.999))
    again = estimate_surface_density(scatterers, candidates, gate_chi2(0.999))
    np.testing.assert_array_equal(first, again)
    # fewer on the strip, a lower density: (60 / 15) / (200 / 885) = 17.7
    assert first[Surface.DIHEDRAL] == pytest.approx(17.7, rel=0.3)
