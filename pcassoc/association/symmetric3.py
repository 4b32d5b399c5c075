"""Closed forms for a symmetric 3×3 matrix held as its six upper-triangle terms.

The terms are ``a b c d e f`` for | a b c ; b d e ; c e f | (the order of
:data:`pcassoc.types.COV6_TERMS`).  Compiled inline into the kernels that call them
(:mod:`.candidate_grid`, :mod:`.kernel`), one definition for both, so that a candidate's
ln|Q_i| and a pair's |Q + Q_i| come from the same operations in the same order.
"""

from __future__ import annotations

from .._numba import numba

__all__ = ["det6", "quad_inverse"]


@numba.njit(cache=True, inline="always")
def det6(a, b, c, d, e, f):
    """The determinant | a b c ; b d e ; c e f | (m⁶ for a covariance in m²)."""
    return a * (d * f - e * e) - b * (b * f - c * e) + c * (b * e - c * d)


@numba.njit(cache=True, inline="always")
def quad_inverse(a, b, c, d, e, f, det, x, y, z):
    """xᵀ S⁻¹ x for S = | a b c ; b d e ; c e f | of determinant ``det`` and x = (x, y, z),
    via the adjugate (dimensionless for S in m² and x in m)."""
    i00 = d * f - e * e
    i01 = c * e - b * f
    i02 = b * e - c * d
    i11 = a * f - c * c
    i12 = b * c - a * e
    i22 = a * d - b * b
    return (x * (i00 * x + i01 * y + i02 * z) + y * (i01 * x + i11 * y + i12 * z)
            + z * (i02 * x + i12 * y + i22 * z)) / det
