"""Row-wise vector helpers for (m, 3) arrays, faster than their numpy counterparts."""

import numpy as np


def cross(a, b):
    """Row-wise cross product of (m, 3) arrays (about twice as fast as ``np.cross``)."""
    return np.stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1], a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
                     a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]], axis=1)
