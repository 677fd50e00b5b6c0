"""Shapes the benchmarks (and the tests) generate."""

import numpy as np


def icosahedron():
    """The regular icosahedron: corners (12, 3) at distance √(1 + φ²) from the origin, and
    outward counter-clockwise triangles (20, 3)."""
    t = (1 + 5 ** 0.5) / 2
    V = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t], [0, -1, -t], [0, 1, -t],
                  [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]], dtype=float)
    F = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2],
                  [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5],
                  [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]])
    return V, F


def icosphere(subdivisions=2):
    """Unit icosphere, outward counter-clockwise triangles."""
    V, F = icosahedron()
    V /= np.linalg.norm(V, axis=1, keepdims=True)
    for _ in range(subdivisions):
        n = len(V)
        V, F = split_four(V, F)
        V[n:] /= np.linalg.norm(V[n:], axis=1, keepdims=True)
    return V, F


def split_four(V, F):
    """Each triangle split in four at its edge midpoints: ``V`` followed by the midpoints, and
    the new faces, oriented as the old."""
    edges = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    unique, inverse = np.unique(edges, axis=0, return_inverse=True)
    m = len(F)
    a, b, c = (len(V) + inverse.reshape(3, m)).reshape(3, m)
    V = np.vstack([V, V[unique].mean(axis=1)])
    F = np.concatenate([np.stack([F[:, 0], a, c], 1), np.stack([F[:, 1], b, a], 1),
                        np.stack([F[:, 2], c, b], 1), np.stack([a, b, c], 1)])
    return V, F
