"""Association: link each scatterer N(μ, Q) to the most probable real-world point
(docs/method.md §4).

- :mod:`.candidates` — LiDAR points and facet members as Gaussians N(μ_i, Q_i);
- :mod:`.distances` — Bhattacharyya and Mahalanobis distances in plain NumPy (the reference);
- :mod:`.kernel` — the compiled gated search that ranks the candidates of every scatterer;
- :mod:`.link` — :func:`link`, the public entry point, and the baselines;
- :mod:`.vertical` — the check that the scatterers' heights fit the targets' datum;
- :mod:`.visibility` — which candidates a line of sight can see (backface, occlusion),
  and each facet's shadow and layover;
- :mod:`.visible_link` — :func:`link_visible`: linking under the visibility tests.

The visibility modules import open3d (for its ray caster) when first called.
"""

from __future__ import annotations

from .candidates import candidates_from
from .distances import bhattacharyya_distance, mahalanobis2
from .link import METHODS, link, link_masked
from .vertical import check_vertical
from .visibility import Occluders, facet_visibility, line_of_sight, visible_candidates
from .visible_link import link_visible

__all__ = ["METHODS", "Occluders", "bhattacharyya_distance", "candidates_from",
           "check_vertical", "facet_visibility", "line_of_sight", "link", "link_masked",
           "link_visible", "mahalanobis2", "visible_candidates"]
