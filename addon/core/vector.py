"""Vector helpers for (m, 3) rows and (3, k) columns, faster than their numpy counterparts.

Column form (component first, each component a contiguous (k,) row) is what per-triangle
arithmetic wants: numpy works on strided (m, 3) columns several times slower per element.
"""

import numpy as np


def corner_columns(Pt, corners):
    """The corners of triangles as three (3, m) arrays, from transposed points ``Pt`` (3, n) and
    transposed triangles ``corners`` (3, m)."""
    return Pt[:, corners[0]], Pt[:, corners[1]], Pt[:, corners[2]]


def dot_columns(a, b):
    """Dot products of the columns of (3, k) arrays → (k,)."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross_columns(a, b):
    """Cross products of the columns of (3, k) arrays (component first, so each is a (k,) row)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def cross(a, b):
    """Row-wise cross product of (m, 3) arrays (about twice as fast as ``np.cross``). Written
    out rather than through :func:`cross_columns`, whose (3, m) result would cost one more
    copy (8 % of the call on 29k rows)."""
    return np.stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1], a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
                     a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]], axis=1)


def dot(a, b):
    """``a · b`` of two (k,) float arrays, without BLAS: OpenBLAS splits a dot product longer
    than 10,000 over its threads, so its result depends on their number (the horse took 43
    trust-region steps with one BLAS thread and 49 with two; the map is now the same bits)."""
    return float(np.einsum("i,i->", a, b))
