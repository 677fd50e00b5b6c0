"""Octahedral unfolding of the unit sphere onto the square ``[-1, 1]²`` (DESIGN §Pipeline 3).

Upper half (z ≥ 0) keeps ``(x, y)`` of ``p / |p|₁``; the lower half folds out to
``((1-|y|)·s(x), (1-|x|)·s(y))`` with ``s(t) = +1 for t ≥ 0 else -1`` — never ``np.sign``,
which sends 0 to 0 and breaks the seams.
"""

import numpy as np


def _s(t):
    return np.where(t >= 0, 1.0, -1.0)


def sphere_to_square(P):
    """Unfold sphere points.

    Parameters
    ----------
    P : (k, 3) float
        Points on (or radially projected onto) the unit sphere; must be non-zero.

    Returns
    -------
    UV : (k, 2) float64 in ``[-1, 1]²``.
    """
    P = np.asarray(P, dtype=np.float64)
    Q = P / np.abs(P).sum(axis=1, keepdims=True)
    x, y, z = Q[:, 0], Q[:, 1], Q[:, 2]
    lower = z < 0
    u = np.where(lower, (1 - np.abs(y)) * _s(x), x)
    v = np.where(lower, (1 - np.abs(x)) * _s(y), y)
    return np.stack([u, v], axis=1)


def square_to_sphere(UV):
    """Inverse of :func:`sphere_to_square`: ``(k, 2)`` square points → ``(k, 3)`` unit vectors."""
    UV = np.asarray(UV, dtype=np.float64)
    u, v = UV[:, 0], UV[:, 1]
    z = 1 - np.abs(u) - np.abs(v)
    lower = z < 0
    x = np.where(lower, (1 - np.abs(v)) * _s(u), u)
    y = np.where(lower, (1 - np.abs(u)) * _s(v), v)
    P = np.stack([x, y, z], axis=1)
    return P / np.linalg.norm(P, axis=1, keepdims=True)


def pixel_square_coordinates(size):
    """Square coordinates of every pixel of a ``size × size`` image, row-major.

    Pixel ``(row, col)`` sits at ``(u, v) = (-1 + 2·col/(size-1), -1 + 2·row/(size-1))``.

    Returns
    -------
    UV : (size², 2) float64
    """
    t = np.linspace(-1.0, 1.0, size)
    v, u = np.meshgrid(t, t, indexing="ij")
    return np.stack([u.ravel(), v.ravel()], axis=1)


def check_image_size(size):
    """Raise ValueError unless ``size = 2^k + 1`` with ``3 ≤ size ≤ 4097``."""
    if not isinstance(size, (int, np.integer)) or size < 3 or size > 4097 or (size - 1) & (size - 2):
        raise ValueError(f"geometry image size must be 2^k + 1 between 3 and 4097 (e.g. 129, 257, 513), got {size}")
