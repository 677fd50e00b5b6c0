"""Row-wise vector helpers for (m, 3) arrays, faster than their numpy counterparts."""

import numpy as np


def cross_columns(a, b):
    """Cross products of the columns of (3, k) arrays (component first, so each is a (k,) row)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def cross(a, b):
    """Row-wise cross product of (m, 3) arrays (about twice as fast as ``np.cross``). Written
    out rather than through :func:`cross_columns`, whose (3, m) result would cost one more
    copy (8 % of the call on 29k rows)."""
    return np.stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1], a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
                     a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]], axis=1)
