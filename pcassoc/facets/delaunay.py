"""Planar Delaunay triangulation, compiled: the sweep-hull method, checked before use.

The alpha outlines (:mod:`pcassoc.facets.outline`) triangulate ~10⁴ small point sets per
square kilometre; scipy's Qhull spends ~3 µs a point there, mostly on the general
d-dimensional machinery and its per-call set-up.  No maintained library of this field
offers a faster 2-D Delaunay under a permissive licence (Shewchuk's Triangle forbids
commercial use), so this module holds one: the sweep-hull method (points added in order
of distance from a seed triangle's circumcentre to a hull kept as a linked list with an
angular hash, each new triangle made Delaunay by edge flips), as published by Sinclair
(2010, "S-hull") and used by delaunator.

Its predicates are plain floating point.  So every triangulation is verified before it is
returned: every triangle counter-clockwise, every interior edge locally Delaunay (within
a rounding bound), the hull convex, the triangle count that of a triangulation of all
distinct points.  A valid, locally Delaunay triangulation is the Delaunay triangulation,
so what passes is what Qhull gives, up to the choice of diagonal among cocircular points;
what fails (collinear input, near-degenerate sets) returns None and the caller uses Qhull.
"""

from __future__ import annotations

import math

import numpy as np

from .._numba import numba

__all__ = ["delaunay"]

#: Relative rounding bound of the verifying in-circle test (a multiple of the unit
#: round-off of the determinant's permanent, as in Shewchuk's error bounds).
_INCIRCLE_SLACK = 1e-10


def delaunay(uv: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Delaunay triangles of planar points, or None where the result could not be verified.

    Parameters
    ----------
    uv : (N, 2) float64
        Points, metres (centred, for precision).

    Returns
    -------
    simplices, neighbors : (T, 3) int32 each, or None
        Vertex rows of each counter-clockwise triangle, and the triangle across the edge
        opposite each vertex (-1 on the hull), as scipy's ``Delaunay.simplices`` and
        ``.neighbors``.  Points equal to another (bit for bit) are left out, as Qhull
        leaves them out.  None for fewer than 3 distinct points, collinear points, or a
        triangulation that fails its verification.

    Examples
    --------
    >>> import numpy as np
    >>> simplices, neighbors = delaunay(np.array([[0.0, 0], [1, 0], [0, 1], [1, 1.1]]))
    >>> len(simplices), int((neighbors >= 0).sum())
    (2, 2)
    """
    uv = np.ascontiguousarray(uv, dtype=np.float64)
    if uv.ndim != 2 or uv.shape[1] != 2 or len(uv) < 3:
        return None
    triangles, halfedges, n_triangles, ok = _sweep(uv)
    if not ok:
        return None
    triangles, halfedges = triangles[: 3 * n_triangles], halfedges[: 3 * n_triangles]
    if not _verified(uv, triangles, halfedges):
        return None
    simplices = triangles.reshape(-1, 3)
    # the triangle across the edge opposite corner k is the twin of halfedge k + 1
    twins = halfedges.reshape(-1, 3)[:, [1, 2, 0]]
    neighbors = np.where(twins >= 0, twins // 3, -1).astype(np.int32)
    return simplices, neighbors


@numba.njit(cache=True, nogil=True, inline="always")
def _orient(uv, a, b, c):
    """Twice the signed area of (a, b, c): > 0 counter-clockwise."""
    return ((uv[b, 0] - uv[a, 0]) * (uv[c, 1] - uv[a, 1])
            - (uv[b, 1] - uv[a, 1]) * (uv[c, 0] - uv[a, 0]))


@numba.njit(cache=True, nogil=True, inline="always")
def _incircle(uv, a, b, c, d):
    """(determinant, its permanent): determinant > 0 when d is inside the circle through
    the counter-clockwise a, b, c."""
    adx, ady = uv[a, 0] - uv[d, 0], uv[a, 1] - uv[d, 1]
    bdx, bdy = uv[b, 0] - uv[d, 0], uv[b, 1] - uv[d, 1]
    cdx, cdy = uv[c, 0] - uv[d, 0], uv[c, 1] - uv[d, 1]
    alift, blift, clift = adx * adx + ady * ady, bdx * bdx + bdy * bdy, cdx * cdx + cdy * cdy
    det = (alift * (bdx * cdy - cdx * bdy) + blift * (cdx * ady - adx * cdy)
           + clift * (adx * bdy - bdx * ady))
    permanent = (alift * (abs(bdx * cdy) + abs(cdx * bdy))
                 + blift * (abs(cdx * ady) + abs(adx * cdy))
                 + clift * (abs(adx * bdy) + abs(bdx * ady)))
    return det, permanent


@numba.njit(cache=True, nogil=True, inline="always")
def _link(halfedges, a, b):
    halfedges[a] = b
    if b != -1:
        halfedges[b] = a


@numba.njit(cache=True, nogil=True, inline="always")
def _add(triangles, halfedges, t, i, j, k, twin_ij, twin_jk, twin_ki):
    """Triangle (i, j, k) at slots t..t+2, its halfedges linked to the given twins."""
    triangles[t], triangles[t + 1], triangles[t + 2] = i, j, k
    _link(halfedges, t, twin_ij)
    _link(halfedges, t + 1, twin_jk)
    _link(halfedges, t + 2, twin_ki)


@numba.njit(cache=True, nogil=True, inline="always")
def _pseudo_angle(dx, dy):
    """A monotone stand-in for atan2(dy, dx), in [0, 1)."""
    p = dx / (abs(dx) + abs(dy))
    return (3.0 - p if dy > 0 else 1.0 + p) / 4.0


@numba.njit(cache=True, nogil=True)
def _seed(uv):
    """Three points of a small non-degenerate triangle near the centre, counter-clockwise
    (-1, -1, -1 when every point lies on one line)."""
    n = len(uv)
    cx = 0.5 * (uv[:, 0].min() + uv[:, 0].max())
    cy = 0.5 * (uv[:, 1].min() + uv[:, 1].max())
    i0, i1, i2 = -1, -1, -1
    best = math.inf
    for i in range(n):
        d = (uv[i, 0] - cx) ** 2 + (uv[i, 1] - cy) ** 2
        if d < best:
            i0, best = i, d
    best = math.inf
    for i in range(n):
        d = (uv[i, 0] - uv[i0, 0]) ** 2 + (uv[i, 1] - uv[i0, 1]) ** 2
        if 0.0 < d < best:
            i1, best = i, d
    if i1 < 0:
        return -1, -1, -1
    best = math.inf
    for i in range(n):
        r = _circumradius2(uv, i0, i1, i)
        if r < best:
            i2, best = i, r
    if i2 < 0:
        return -1, -1, -1
    if _orient(uv, i0, i1, i2) < 0:
        i1, i2 = i2, i1
    return i0, i1, i2


@numba.njit(cache=True, nogil=True)
def _circumradius2(uv, a, b, c):
    """Squared circumradius of (a, b, c); inf when they are collinear."""
    bx, by = uv[b, 0] - uv[a, 0], uv[b, 1] - uv[a, 1]
    cx, cy = uv[c, 0] - uv[a, 0], uv[c, 1] - uv[a, 1]
    cross = bx * cy - by * cx
    if cross == 0.0:
        return math.inf
    b2, c2 = bx * bx + by * by, cx * cx + cy * cy
    ox = (cy * b2 - by * c2) / (2.0 * cross)
    oy = (bx * c2 - cx * b2) / (2.0 * cross)
    r = ox * ox + oy * oy
    return r if math.isfinite(r) else math.inf


@numba.njit(cache=True, nogil=True)
def _sweep(uv):
    """(triangles (3 T_max,) int32, halfedges (3 T_max,) int32, T, ok) of the sweep.

    Halfedge ``h`` runs from ``triangles[h]`` to the next corner of triangle ``h // 3``;
    ``halfedges[h]`` is its twin (-1 on the hull).  The hull is counter-clockwise;
    ``hull_tri[v]`` is the halfedge of the hull edge that starts at hull vertex ``v``.
    """
    n = len(uv)
    size = 3 * max(2 * n - 5, 1)
    triangles = np.full(size, -1, dtype=np.int32)
    halfedges = np.full(size, -1, dtype=np.int32)
    i0, i1, i2 = _seed(uv)
    if i0 < 0:
        return triangles, halfedges, 0, False
    # the circumcentre of the seed triangle: the sweep's origin
    bx, by = uv[i1, 0] - uv[i0, 0], uv[i1, 1] - uv[i0, 1]
    cx, cy = uv[i2, 0] - uv[i0, 0], uv[i2, 1] - uv[i0, 1]
    cross = bx * cy - by * cx
    b2, c2 = bx * bx + by * by, cx * cx + cy * cy
    ox = uv[i0, 0] + (cy * b2 - by * c2) / (2.0 * cross)
    oy = uv[i0, 1] + (bx * c2 - cx * b2) / (2.0 * cross)
    distance = np.empty(n)
    for i in range(n):
        distance[i] = (uv[i, 0] - ox) ** 2 + (uv[i, 1] - oy) ** 2
    order = np.argsort(distance, kind="mergesort")

    hull_next = np.full(n, -1, dtype=np.int32)
    hull_prev = np.full(n, -1, dtype=np.int32)
    hull_tri = np.full(n, -1, dtype=np.int32)
    hash_size = max(int(math.ceil(math.sqrt(n))), 1)
    hull_hash = np.full(hash_size, -1, dtype=np.int32)
    stack = np.empty(size, dtype=np.int32)

    hull_next[i0], hull_next[i1], hull_next[i2] = i1, i2, i0
    hull_prev[i0], hull_prev[i1], hull_prev[i2] = i2, i0, i1
    for v in (i0, i1, i2):
        key = int(_pseudo_angle(uv[v, 0] - ox, uv[v, 1] - oy) * hash_size) % hash_size
        hull_hash[key] = v
    triangles[0], triangles[1], triangles[2] = i0, i1, i2
    hull_tri[i0], hull_tri[i1], hull_tri[i2] = 0, 1, 2
    n_triangles = 1
    flips_left = 64 * n + 64  # a stop for rounding-induced cycles (never reached on good data)

    previous = -1
    for k in range(n):
        p = order[k]
        if previous >= 0 and uv[p, 0] == uv[previous, 0] and uv[p, 1] == uv[previous, 1]:
            continue  # a duplicate: one copy is triangulated
        previous = p
        if p == i0 or p == i1 or p == i2:
            continue
        key = int(_pseudo_angle(uv[p, 0] - ox, uv[p, 1] - oy) * hash_size) % hash_size
        start = -1
        for j in range(hash_size):
            s = hull_hash[(key + j) % hash_size]
            if s != -1 and hull_next[s] != s:
                start = s
                break
        if start < 0:
            return triangles, halfedges, n_triangles, False
        start = hull_prev[start]
        e = start
        while _orient(uv, e, hull_next[e], p) >= 0:  # until an edge p sees from outside
            e = hull_next[e]
            if e == start:
                e = -1
                break
        if e < 0:
            # p on or inside the hull (a duplicate of a seed within rounding, or the
            # predicates disagree): not a triangulation of every point
            if (uv[p, 0] == uv[i0, 0] and uv[p, 1] == uv[i0, 1]) or \
               (uv[p, 0] == uv[i1, 0] and uv[p, 1] == uv[i1, 1]) or \
               (uv[p, 0] == uv[i2, 0] and uv[p, 1] == uv[i2, 1]):
                continue
            return triangles, halfedges, n_triangles, False

        n_triangles, flips_left = _attach(uv, p, e, start, triangles, halfedges, hull_next,
                                          hull_prev, hull_tri, stack, n_triangles, flips_left)
        if flips_left < 0:
            return triangles, halfedges, n_triangles, False
        e = hull_prev[p]
        hull_hash[int(_pseudo_angle(uv[p, 0] - ox, uv[p, 1] - oy) * hash_size) % hash_size] = p
        hull_hash[int(_pseudo_angle(uv[e, 0] - ox, uv[e, 1] - oy) * hash_size) % hash_size] = e
    return triangles, halfedges, n_triangles, True


@numba.njit(cache=True, nogil=True)
def _attach(uv, p, e, start, triangles, halfedges, hull_next, hull_prev, hull_tri, stack,
            n_triangles, flips_left):
    """Join the outside point ``p`` to the hull edges it sees, from the edge at ``e``
    (``start``: where the search for it began), each new triangle made Delaunay, and ``p``
    put on the hull.  Returns (triangles made so far, flips left; -1: failed)."""
    size = len(triangles)
    nxt = hull_next[e]
    if 3 * n_triangles + 3 > size:
        return n_triangles, -1
    t = 3 * n_triangles
    _add(triangles, halfedges, t, e, p, nxt, -1, -1, hull_tri[e])
    n_triangles += 1
    hull_tri[e], hull_tri[p] = t, t + 1
    flips_left = _legalize(uv, triangles, halfedges, hull_tri, stack, t + 2, flips_left)
    if flips_left < 0:
        return n_triangles, -1

    n_ = nxt
    while True:  # forward along the hull while p sees the edge
        q = hull_next[n_]
        if _orient(uv, n_, q, p) >= 0:
            break
        if 3 * n_triangles + 3 > size:
            return n_triangles, -1
        t = 3 * n_triangles
        _add(triangles, halfedges, t, n_, p, q, hull_tri[p], -1, hull_tri[n_])
        n_triangles += 1
        hull_tri[p] = t + 1
        flips_left = _legalize(uv, triangles, halfedges, hull_tri, stack, t + 2, flips_left)
        if flips_left < 0:
            return n_triangles, -1
        hull_next[n_] = n_  # removed from the hull
        n_ = q
    if e == start:
        while True:  # and backward
            z = hull_prev[e]
            if _orient(uv, z, e, p) >= 0:
                break
            if 3 * n_triangles + 3 > size:
                return n_triangles, -1
            t = 3 * n_triangles
            _add(triangles, halfedges, t, z, p, e, -1, hull_tri[e], hull_tri[z])
            n_triangles += 1
            hull_tri[z] = t
            flips_left = _legalize(uv, triangles, halfedges, hull_tri, stack, t + 2,
                                   flips_left)
            if flips_left < 0:
                return n_triangles, -1
            hull_next[e] = e
            e = z
    hull_prev[p], hull_next[e] = e, p
    hull_prev[n_], hull_next[p] = p, n_
    return n_triangles, flips_left


@numba.njit(cache=True, nogil=True)
def _legalize(uv, triangles, halfedges, hull_tri, stack, first, flips_left):
    """Flip edges until every edge opposite the new point is locally Delaunay.

    Each halfedge ``a`` on the stack runs u -> v in a triangle (u, v, p) whose third
    corner p is the point just added.  If the far corner q of the triangle across is
    inside the circle through (u, v, p), the diagonal u-v becomes p-q; the edges u-q and
    q-v, now opposite p, are checked in turn.  Returns the flips left of the budget.
    """
    top = 0
    stack[top] = first
    top += 1
    while top > 0:
        top -= 1
        a = stack[top]
        b = halfedges[a]
        if b == -1:
            continue
        a0, b0 = a - a % 3, b - b % 3
        al, ar = a0 + (a + 1) % 3, a0 + (a + 2) % 3   # v -> p, p -> u
        bn, bp = b0 + (b + 1) % 3, b0 + (b + 2) % 3   # u -> q, q -> v
        u, v, p, q = triangles[a], triangles[al], triangles[ar], triangles[bp]
        det, _ = _incircle(uv, u, v, p, q)
        if det <= 0.0:
            continue
        flips_left -= 1
        if flips_left < 0:
            return flips_left
        # (u, q, p) in a's triangle, keeping p -> u at ar; (v, p, q) in b's, keeping
        # q -> v at bp
        triangles[al] = q
        triangles[bn] = p
        twin_vp, twin_uq = halfedges[al], halfedges[bn]
        _link(halfedges, a, twin_uq)   # u -> q
        _link(halfedges, b, twin_vp)   # v -> p
        _link(halfedges, al, bn)       # q -> p and p -> q
        if twin_uq == -1:
            hull_tri[u] = a
        if twin_vp == -1:
            hull_tri[v] = b
        if top + 2 > len(stack):
            return -1
        stack[top] = bp
        stack[top + 1] = a
        top += 2
    return flips_left


@numba.njit(cache=True, nogil=True)
def _verified(uv, triangles, halfedges):
    """True when the triangles are a Delaunay triangulation of every distinct point."""
    n_triangles = len(triangles) // 3
    n = len(uv)
    used = np.zeros(n, dtype=np.bool_)
    hull_edges = 0
    for h in range(len(triangles)):
        used[triangles[h]] = True
        twin = halfedges[h]
        if twin == -1:
            hull_edges += 1
            continue
        if halfedges[twin] != h:
            return False
        h0 = h - h % 3
        hn, hp = h0 + (h + 1) % 3, h0 + (h + 2) % 3
        if triangles[twin] != triangles[hn]:
            return False
        t0 = twin - twin % 3
        q = triangles[t0 + (twin + 2) % 3]
        det, permanent = _incircle(uv, triangles[h], triangles[hn], triangles[hp], q)
        if det > _INCIRCLE_SLACK * permanent:
            return False
    for t in range(n_triangles):
        if not _orient(uv, triangles[3 * t], triangles[3 * t + 1], triangles[3 * t + 2]) > 0:
            return False
    # hull convex: at each hull vertex, the next hull edge turns left (or goes straight)
    for h in range(len(triangles)):
        if halfedges[h] != -1:
            continue
        h0 = h - h % 3
        a, b = triangles[h], triangles[h0 + (h + 1) % 3]
        # the hull edge that starts at b: walk around b through interior edges
        g = h0 + (h + 1) % 3
        steps = 0
        while halfedges[g] != -1:
            twin = halfedges[g]
            g = twin - twin % 3 + (twin + 1) % 3
            steps += 1
            if steps > n_triangles:
                return False
        c = triangles[g - g % 3 + (g + 1) % 3]
        if _orient(uv, a, b, c) < 0:
            return False
    # Euler: a triangulation of m points with h on the hull has 2m - 2 - h triangles
    distinct = 0
    for i in range(n):
        distinct += used[i]
    if n_triangles != 2 * distinct - 2 - hull_edges:
        return False
    return True
